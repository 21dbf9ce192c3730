//! Running a scenario to disk: expand, compute in batches on a backend, append each finished
//! batch to the run store (so an interrupted run loses at most one batch and resumes where it
//! stopped), then write `realisations.csv`, the summaries and `manifest.toml` atomically. Library
//! code here never prints: what happens is reported to a [`Progress`].

#[macro_use]
mod macros {
    /// Return `RunError::Refused` with a formatted message.
    macro_rules! refuse {
    ($($t:tt)*) => {
        return Err($crate::run::RunError::Refused(format!($($t)*)))
    };
}
}

pub mod merge;
pub mod shard;
pub mod store;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::backend::{Backend, BackendError};
use crate::io::{fingerprint, write_atomic, ReadError, Sources, WriteError};
use crate::model::synthesis;
use crate::outcome::Outcome;
use crate::progress::{self, Progress};
use crate::report::rows as report;
use crate::report::{ReportError, RunExporter, RunResults};
use crate::scenario::matrix::Realisation;
use crate::scenario::{Scenario, ScenarioError};
use crate::stats::summary::{summarise, Summary, SummaryStore};
pub use shard::Shard;
use store::PartialFile;

pub struct RunOptions {
    pub out: PathBuf,
    pub seeds: Option<u32>,
    /// Discard partial results of an earlier, interrupted run (and finished results of another
    /// campaign) in `out` instead of resuming or refusing.
    pub fresh: bool,
    /// Run only this shard of the matrix, into `out/shard-I-of-N` (merge with [`merge::merge`]).
    pub shard: Option<Shard>,
    /// Set (by a signal handler) to stop after the batch in flight is on disk.
    pub stop: Option<Arc<AtomicBool>>,
    /// Batches are sized to take about this long (s), so a kill loses at most about this much
    /// work; the backend's preferred batch is the most.
    pub commit_seconds: f64,
    /// The most realisations handed to the backend at once (default: the backend's preferred
    /// batch); lower it for a GPU with little memory, or to commit more often.
    pub max_batch: Option<usize>,
    /// What a whole run writes besides `realisations.csv` and `manifest.toml` (default: the
    /// report's summary files and design report; `study::run_exporters` adds the sweep tables).
    pub exporters: Vec<Box<RunExporter>>,
}

impl RunOptions {
    /// Defaults: the campaign's seeds, resume, the whole matrix, batches of about 10 s.
    pub fn new(out: impl Into<PathBuf>) -> Self {
        Self {
            out: out.into(),
            seeds: None,
            fresh: false,
            shard: None,
            stop: None,
            commit_seconds: 10.0,
            max_batch: None,
            exporters: crate::report::run_exporters(),
        }
    }

    /// The folder this run writes: `out`, or the shard's folder inside it.
    pub fn folder(&self) -> PathBuf {
        self.shard.map_or(self.out.clone(), |s| s.folder(&self.out))
    }
}

/// Why a run, a resume or a merge could not go on. Every message says its cause once and what to
/// do.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Refused before any work (the output folder, a resume of other inputs, shards that do not
    /// belong together, bad flags): the message names the fix.
    #[error("{0}")]
    Refused(String),
    #[error(transparent)]
    Read(#[from] ReadError),
    #[error(transparent)]
    Write(#[from] WriteError),
    #[error(transparent)]
    Report(#[from] ReportError),
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error(transparent)]
    Interrupted(#[from] Interrupted),
    /// The backend failed; the finished batches are kept.
    #[error("{cause}; {done} of {total} realisations are finished and kept in {}: rerun the same command to resume (or with --backend cpu)", .partial.display())]
    Backend {
        cause: BackendError,
        done: usize,
        total: usize,
        partial: PathBuf,
    },
    /// A study's own failure while its shards were merged.
    #[error("{0}")]
    Study(String),
    /// The run store (partial file, journal, manifest) could not be read or written.
    #[error("run store: {0}")]
    Store(String),
}

macro_rules! store_error {
    ($($t:ty),*) => {$(
        impl From<$t> for RunError {
            fn from(e: $t) -> Self {
                Self::Store(e.to_string())
            }
        }
    )*};
}
store_error!(std::io::Error, csv::Error, toml::ser::Error, serde_json::Error);

impl<W> From<csv::IntoInnerError<W>> for RunError {
    fn from(e: csv::IntoInnerError<W>) -> Self {
        Self::Store(e.error().to_string())
    }
}

/// Turn a failure (an error, or a missing value) into a [`RunError::Refused`] whose message
/// `what()` names what was being done (and, for an error, its cause after a colon).
pub trait OrRefuse<T> {
    fn or_refuse(self, what: impl FnOnce() -> String) -> Result<T, RunError>;
}

impl<T, E: std::fmt::Display> OrRefuse<T> for Result<T, E> {
    fn or_refuse(self, what: impl FnOnce() -> String) -> Result<T, RunError> {
        self.map_err(|e| RunError::Refused(format!("{}: {e}", what())))
    }
}

impl<T> OrRefuse<T> for Option<T> {
    fn or_refuse(self, what: impl FnOnce() -> String) -> Result<T, RunError> {
        self.ok_or_else(|| RunError::Refused(what()))
    }
}

/// The run stopped on request (SIGINT/SIGTERM) with its finished work on disk.
#[derive(Debug, thiserror::Error)]
#[error("stopped: {kept} of {total} {what} are finished and kept in {}; rerun the same command to resume", .partial.display())]
pub struct Interrupted {
    pub kept: usize,
    pub total: usize,
    /// What was counted: realisations, or a capability study's units.
    pub what: &'static str,
    pub partial: PathBuf,
}

/// What a run did.
#[derive(Clone, Debug)]
pub struct RunReport {
    pub out: PathBuf,
    pub computed: usize,
    pub resumed: usize,
    pub wall_seconds: f64,
    pub realisation_steps_per_second: f64,
    pub summary: Summary,
}

/// `manifest.toml`: what a finished run (or shard) was, read back by `merge` and by the output
/// folder check.
#[derive(Serialize, Deserialize, Clone, Debug)]
pub struct Manifest {
    /// What wrote it: absent for a run, `capability` for a capability study.
    #[serde(default)]
    pub kind: Option<String>,
    pub dpmc_version: String,
    pub campaign_name: String,
    /// The campaign file (absolute where it could be resolved).
    pub campaign_path: String,
    pub campaign_hash: String,
    pub backend: String,
    pub seeds_per_condition: u32,
    /// With `--target-ci`: the seeds each condition used (in matrix order), and the target.
    pub seeds_by_condition: Option<Vec<u32>>,
    pub target_ci: Option<(f64, Vec<String>)>,
    /// With `--target-ci`: whether each condition met the target (false: it stopped at the seed
    /// cap short of it).
    #[serde(default)]
    pub target_met_by_condition: Option<Vec<bool>>,
    /// `I/N` for a shard; absent for a whole run.
    #[serde(default)]
    pub shard: Option<String>,
    pub conditions: usize,
    /// Realisations in this output, and in the whole matrix.
    pub realisations: usize,
    #[serde(default)]
    pub matrix_realisations: usize,
    /// Realisations that diverged (kept in realisations.csv with NaN, out of the statistics).
    #[serde(default)]
    pub diverged_realisations: usize,
    pub resumed_realisations: usize,
    pub wall_seconds: f64,
    pub steps_per_realisation: u64,
    pub realisation_steps_per_second: f64,
    /// Backend faults met and what was done about them (retries, CPU fallback).
    #[serde(default)]
    pub backend_events: Vec<String>,
    pub finished_unix_s: u64,
    pub sources: BTreeMap<String, String>,
    /// SHA-256 seals of the result files a shard hands to `merge` (checked there).
    #[serde(default)]
    pub seals: Vec<store::Seal>,
}

impl Manifest {
    pub const NAME: &'static str = "manifest.toml";

    /// The manifest of work on `scenario` from `sources` with `seeds`, on `backend` (its
    /// description) in `wall` seconds; the counts and events are for the caller to fill in.
    pub fn new(
        scenario: &Scenario,
        sources: &Sources,
        seeds: u32,
        shard: Option<Shard>,
        backend: String,
        wall: f64,
    ) -> Self {
        Self {
            kind: None,
            dpmc_version: env!("CARGO_PKG_VERSION").into(),
            campaign_name: scenario.name.clone(),
            campaign_path: sources.origin.clone(),
            campaign_hash: run_fingerprint(sources, seeds, shard),
            backend,
            seeds_per_condition: seeds,
            seeds_by_condition: None,
            target_ci: None,
            target_met_by_condition: None,
            shard: shard.map(|s| s.to_string()),
            conditions: scenario.cases.len(),
            realisations: 0,
            matrix_realisations: 0,
            diverged_realisations: 0,
            resumed_realisations: 0,
            wall_seconds: wall,
            steps_per_realisation: scenario.settings.total_steps(),
            realisation_steps_per_second: 0.0,
            backend_events: Vec::new(),
            finished_unix_s: unix_now(),
            sources: sources.texts.iter().cloned().collect(),
            seals: Vec::new(),
        }
    }

    /// Read the file `name` of the shard folder `dir` and check it against this manifest's seal
    /// of it: its bytes, or a refusal naming the file and the lines that changed.
    pub fn read_sealed(&self, dir: &Path, name: &str) -> Result<Vec<u8>, RunError> {
        let path = dir.join(name);
        let bytes = crate::io::read_input_bytes(&path).or_refuse(|| format!("cannot read {}", path.display()))?;
        let Some(seal) = self.seals.iter().find(|s| s.file == name) else {
            refuse!(
                "{}: its manifest.toml holds no seal (SHA-256) of {name}, so it cannot be checked; rerun that shard with this dpmc and --fresh, then merge",
                dir.display()
            );
        };
        seal.verify(&path, &bytes)?;
        Ok(bytes)
    }

    /// Write it into `dir` (atomically, stamped now).
    pub fn write(mut self, dir: &Path) -> Result<(), RunError> {
        self.finished_unix_s = unix_now();
        write_atomic(&dir.join(Self::NAME), toml::to_string(&self)?.as_bytes())?;
        Ok(())
    }

    /// The manifest in `dir`, if there is one.
    pub fn read(dir: &Path) -> Result<Option<Self>, RunError> {
        let path = dir.join(Self::NAME);
        match crate::io::read_input(&path) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(cause) => Err(ReadError { path, cause }.into()),
            Ok(text) => toml::from_str(&text).map(Some).map_err(|e| {
                RunError::Refused(format!(
                    "{}: not a dpmc manifest ({e}); remove the folder or choose another --out",
                    path.display()
                ))
            }),
        }
    }
}

pub(crate) fn run_fingerprint(sources: &Sources, seeds: u32, shard: Option<Shard>) -> String {
    let mut parts: Vec<&[u8]> = sources.texts.iter().map(|(_, t)| t.as_bytes()).collect();
    let seed_bytes = seeds.to_le_bytes();
    parts.push(&seed_bytes);
    parts.push(env!("CARGO_PKG_VERSION").as_bytes());
    let shard_text = shard.map(|s| s.to_string()).unwrap_or_default();
    if shard.is_some() {
        parts.push(shard_text.as_bytes());
    }
    format!("{:016x}", fingerprint(&parts))
}

/// Refuse to write into a folder holding the finished results of another campaign (unless
/// `fresh`): a second campaign run without `--out` must not overwrite the first one's results.
pub(crate) fn check_out_folder(dir: &Path, name: &str, origin: &str, fresh: bool) -> Result<(), RunError> {
    if fresh {
        return Ok(());
    }
    let Some(m) = Manifest::read(dir)? else { return Ok(()) };
    if m.campaign_name != name || m.campaign_path != origin {
        refuse!(
            "{} holds the finished results of campaign `{}` ({}); this is campaign `{name}` ({origin}). Choose another --out (the default is results/<campaign name>), or rerun with --fresh to replace them",
            dir.display(),
            m.campaign_name,
            m.campaign_path
        );
    }
    Ok(())
}

/// The folder a run writes (a shard's inside `--out`), checked before anything is simulated:
/// a shard folder and the exporters' `plots/` are real folders, not links out of `--out`, and
/// the folder holds no other campaign's results.
fn prepare_folder(scenario: &Scenario, sources: &Sources, opts: &RunOptions) -> Result<PathBuf, RunError> {
    let dir = opts.folder();
    if opts.shard.is_some() {
        crate::io::create_output_subdir(&dir)?;
    }
    crate::io::check_output_subdir(&dir.join("plots"))?;
    check_out_folder(&dir, &scenario.name, &sources.origin, opts.fresh)?;
    Ok(dir)
}

/// The default output folder of a campaign: `results/<campaign name>`.
pub fn default_out(campaign_name: &str) -> PathBuf {
    let safe: String = campaign_name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    Path::new("results").join(if safe.is_empty() { "campaign".into() } else { safe })
}

/// Run a scenario's realisations (`opts.seeds`, or the scenario's, per case) and write the
/// outputs; `sources` are the inputs the results depend on (the fingerprint of a resume).
pub fn run(
    scenario: &Scenario,
    sources: &Sources,
    backend: &dyn Backend,
    opts: &RunOptions,
    progress: &dyn Progress,
) -> Result<RunReport, RunError> {
    let seeds = opts.seeds.unwrap_or(scenario.seeds);
    let matrix = scenario.realisations(seeds)?;
    run_rounds(scenario, sources, &matrix, seeds, backend, opts, progress, None)
}

/// Convergence by seeds (`run --target-ci`): per condition, seeds are added in their fixed order,
/// `step` at a time, until every named statistic's 95% half-width is at most `rel` of its
/// |mean|, or the campaign's `seeds` (the cap) are used.
#[derive(Clone, Debug)]
pub struct Target {
    pub rel: f64,
    /// Summary statistics judged: `SUMMARY_METRICS` names or `radius_max_mean_m`.
    pub stats: Vec<String>,
    /// Seeds per condition at the first look, and the step.
    pub start: u32,
    pub step: u32,
}

impl Target {
    /// The statistics judged by default: magnitudes, whose means are not zero by symmetry.
    pub const DEFAULT_STATS: [&'static str; 3] = ["mean_force_n", "sd_position_m", "radius_max_mean_m"];

    /// A judged statistic's mean and 95% half-width in a condition's summary.
    fn mean_half(c: &crate::stats::summary::CaseSummary, name: &str) -> (f64, f64) {
        if name == "radius_max_mean_m" {
            (c.watch_circle.mean_m, c.watch_circle.mean_ci95_m)
        } else {
            c.metric(name).map_or((f64::NAN, f64::NAN), |e| (e.mean, e.ci95))
        }
    }

    fn met(&self, c: &crate::stats::summary::CaseSummary) -> bool {
        self.stats.iter().all(|name| {
            let (mean, half) = Self::mean_half(c, name);
            half.is_finite() && half <= self.rel * mean.abs()
        })
    }

    /// Seeds per condition the target needs, from a pilot summary of `c` (its means and 95%
    /// half-widths at `c`'s seed count): the most any judged statistic needs; `None` where a
    /// statistic's mean is zero or its half-width unknown.
    pub fn seeds_needed(&self, c: &crate::stats::summary::CaseSummary) -> Option<u32> {
        let n = c.seeds as f64;
        let mut most = 2;
        for name in &self.stats {
            let (mean, half) = Self::mean_half(c, name);
            let t = statrs::distribution::StudentsT::new(0.0, 1.0, n - 1.0).ok()?;
            let sd = half * n.sqrt() / statrs::distribution::ContinuousCDF::inverse_cdf(&t, 0.975);
            most = most.max(crate::stats::seeds_for_half_width(sd, self.rel * mean.abs())?);
        }
        Some(most)
    }

    /// A statistic name it cannot judge, if any.
    pub fn unknown_stat(&self) -> Option<&str> {
        self.stats
            .iter()
            .find(|n| {
                n.as_str() != "radius_max_mean_m" && !crate::stats::summary::SUMMARY_METRICS.iter().any(|(m, _)| m == n)
            })
            .map(String::as_str)
    }
}

/// Run a scenario to a target precision: at most `cap` seeds per condition (see [`Target`]).
pub fn run_to_target(
    scenario: &Scenario,
    sources: &Sources,
    backend: &dyn Backend,
    opts: &RunOptions,
    target: &Target,
    cap: u32,
    progress: &dyn Progress,
) -> Result<RunReport, RunError> {
    if let Some(n) = target.unknown_stat() {
        refuse!(
            "--ci-stat {n}: not a summary statistic; use one of {} or radius_max_mean_m",
            crate::stats::summary::SUMMARY_METRICS
                .iter()
                .map(|(m, _)| *m)
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    if opts.shard.is_some() {
        refuse!(
            "--target-ci cannot run as shards: the seeds a condition needs are decided over all of its seeds. Run the target once without --shard, then shard a run with that many --seeds"
        );
    }
    let matrix = scenario.realisations(cap)?;
    let mut sources = sources.clone();
    sources.texts.push((
        "target".into(),
        format!(
            "rel {} stats {:?} start {} step {}",
            target.rel, target.stats, target.start, target.step
        ),
    ));
    run_rounds(scenario, &sources, &matrix, cap, backend, opts, progress, Some(target))
}

/// The bytes of signal tables a run keeps for reuse by the cases that share a sea, for records
/// of `steps` steps: the backend runs those cases one after the other (`Backend::arrange`), so a
/// lane block's seeds with and without gusts are what must be held; room for four tables a
/// seed of a block of 8 (a 3-hour model-scale record's table is 2.3 MB: 75 MB), within 16-512 MiB.
fn run_shared_bytes(steps: u64) -> usize {
    let table = steps as usize * std::mem::size_of::<[f64; synthesis::SIGNALS]>();
    (4 * 8 * table).clamp(16 << 20, synthesis::SHARED_BYTES)
}

/// Compute the unfinished realisations of `matrix` (all of them, or round by round to a
/// target), appending each batch to the run store, then write every output.
#[allow(clippy::too_many_arguments)]
fn run_rounds(
    scenario: &Scenario,
    sources: &Sources,
    matrix: &[Realisation],
    seeds: u32,
    backend: &dyn Backend,
    opts: &RunOptions,
    progress: &dyn Progress,
    target: Option<&Target>,
) -> Result<RunReport, RunError> {
    let dir = prepare_folder(scenario, sources, opts)?;
    let hash = run_fingerprint(sources, seeds, opts.shard);
    let mine: Vec<Realisation> = match opts.shard {
        Some(s) => matrix.iter().filter(|r| s.holds(r)).copied().collect(),
        None => matrix.to_vec(),
    };
    let Resumed {
        mut partial,
        mut store,
        mut finished,
        rows: resumed,
    } = resume(scenario, sources, matrix, &dir, &hash, opts.fresh)?;
    let mut done = resumed;
    // Seeds in use per case: all of them, or a target's first look (grown round by round).
    let mut active: Vec<u32> = vec![target.map_or(seeds, |t| t.start.clamp(1, seeds)); scenario.cases.len()];
    let todo_of = |active: &[u32], finished: &[bool]| -> Vec<Realisation> {
        let mut todo: Vec<Realisation> = mine
            .iter()
            .filter(|r| !finished[r.index as usize] && r.seed < active[r.case])
            .copied()
            .collect();
        backend.arrange(scenario, &mut todo);
        todo
    };
    // Cases that differ only in method, wind, current or gains simulate the same seas: made
    // once and shared while they are in use (content-keyed, so the results are the same bits).
    let _seas = (scenario.cases.len() > 1)
        .then(|| synthesis::share_signals_within(run_shared_bytes(scenario.settings.total_steps())));
    let mut todo = todo_of(&active, &finished);
    progress.planned(&progress::Plan {
        name: scenario.name.clone(),
        cases: scenario.cases.len(),
        seeds,
        realisations: mine.len(),
        resumed,
        backend: backend.describe(),
        shard: opts.shard.map(|s| s.to_string()),
    });
    let start = Instant::now();
    let mut computed = 0usize;
    let most = opts
        .max_batch
        .unwrap_or(usize::MAX)
        .min(backend.preferred_batch())
        .max(1);
    // The first batch is small, so that its timing sizes the rest.
    let mut size = most.min(most.div_ceil(16).max(16));
    loop {
        let mut pos = 0;
        while pos < todo.len() {
            if opts.stop.as_ref().is_some_and(|s| s.load(Ordering::SeqCst)) {
                return Err(Interrupted {
                    kept: done,
                    total: mine.len(),
                    what: "realisations",
                    partial: partial.path.clone(),
                }
                .into());
            }
            let batch = &todo[pos..(pos + size).min(todo.len())];
            let t0 = Instant::now();
            let outcomes = backend
                .run(scenario, batch, &|n| progress.advanced(n))
                .map_err(|cause| RunError::Backend {
                    cause,
                    done,
                    total: mine.len(),
                    partial: partial.path.clone(),
                })?;
            let rows: Vec<(Realisation, Outcome)> = batch.iter().copied().zip(outcomes).collect();
            partial.append(scenario, &rows)?;
            let n = Resumed::keep(&mut store, &mut finished, &rows);
            computed += n;
            done += n;
            pos += batch.len();
            let per_second = batch.len() as f64 / t0.elapsed().as_secs_f64().max(1e-6);
            size = ((per_second * opts.commit_seconds) as usize).clamp(1, most);
        }
        let Some(t) = target else { break };
        // Judged on the seeds in use only, so a resumed run decides as a clean one.
        let summary = store.summary(scenario, &|c, s| s < active[c]);
        let mut grew = false;
        for c in &summary.cases {
            if !t.met(c) && active[c.case] < seeds {
                active[c.case] = (active[c.case] + t.step.max(1)).min(seeds);
                grew = true;
            }
        }
        if !grew {
            break;
        }
        todo = todo_of(&active, &finished);
    }
    // Only the seeds in use count (a resumed target run may hold more of some case).
    let in_use = |r: &Realisation| finished[r.index as usize] && r.seed < active[r.case];
    let summary = store.summary(scenario, &|c, s| s < active[c]);
    drop(store);
    let target_met = target.map(|t| target_met(&summary, &active, t, seeds, progress));
    let wall = start.elapsed().as_secs_f64();
    let steps = scenario.settings.warmup_steps() + scenario.settings.record_steps();
    let rate = computed as f64 * steps as f64 / wall.max(1e-9);
    let mut manifest = Manifest {
        seeds_by_condition: target.map(|_| active.clone()),
        target_met_by_condition: target_met,
        target_ci: target.map(|t| (t.rel, t.stats.clone())),
        realisations: matrix.iter().filter(|r| in_use(r)).count(),
        matrix_realisations: matrix.len(),
        resumed_realisations: resumed,
        realisation_steps_per_second: rate,
        backend_events: backend.events(),
        ..Manifest::new(scenario, sources, seeds, opts.shard, backend.describe(), wall)
    };
    manifest
        .seals
        .push(partial.write_sorted(&dir.join("realisations.csv"), matrix, &in_use)?);
    finish_outputs(scenario, &summary, &dir, manifest, &opts.exporters)?;
    partial.remove()?;
    let report = RunReport {
        out: dir,
        computed,
        resumed,
        wall_seconds: wall,
        realisation_steps_per_second: rate,
        summary,
    };
    progress.finished(&progress::Done {
        out: report.out.clone(),
        computed,
        wall_seconds: wall,
        realisation_steps_per_second: rate,
        diverged: report.summary.diverged.len(),
    });
    Ok(report)
}

/// What a run starts from: its partial file, what the summary needs of the rows already finished
/// (the rows themselves stay on disk), which realisations they are, and how many.
struct Resumed {
    partial: PartialFile,
    store: SummaryStore,
    finished: Vec<bool>,
    rows: usize,
}

impl Resumed {
    /// Take finished rows into the summary store and the finished flags; returns their count.
    fn keep(store: &mut SummaryStore, finished: &mut [bool], rows: &[(Realisation, Outcome)]) -> usize {
        for (r, o) in rows {
            finished[r.index as usize] = true;
            store.push(r, o);
        }
        rows.len()
    }
}

/// Open the run store in `dir`: the rows of an interrupted run with the same fingerprint
/// `hash`, or (unless `fresh`) those of a finished run of the same inputs (a resubmitted shard,
/// a repeated command), which are reused, not recomputed.
fn resume(
    scenario: &Scenario,
    sources: &Sources,
    matrix: &[Realisation],
    dir: &Path,
    hash: &str,
    fresh: bool,
) -> Result<Resumed, RunError> {
    let (mut partial, rows) = PartialFile::open(dir, hash, &sources.texts, scenario, matrix, fresh)?;
    let mut store = SummaryStore::new(scenario);
    let mut finished = vec![false; matrix.len()];
    let mut resumed = Resumed::keep(&mut store, &mut finished, &rows);
    drop(rows);
    if resumed == 0 && !fresh {
        if let Some(m) = Manifest::read(dir)?.filter(|m| m.campaign_hash == hash) {
            let text = std::fs::read_to_string(dir.join("realisations.csv")).unwrap_or_default();
            let rows = store::rows_of_csv(&text, matrix)?;
            if rows.len() == m.realisations {
                partial.append(scenario, &rows)?;
                resumed = Resumed::keep(&mut store, &mut finished, &rows);
            }
        }
    }
    Ok(Resumed {
        partial,
        store,
        finished,
        rows: resumed,
    })
}

/// Whether each condition met `target` with its `active` seeds (false: it stopped at the cap
/// `seeds` short of it), told to `progress` in one line.
fn target_met(summary: &Summary, active: &[u32], t: &Target, seeds: u32, progress: &dyn Progress) -> Vec<bool> {
    let met: Vec<bool> = summary.cases.iter().map(|c| t.met(c)).collect();
    let short: Vec<String> = summary
        .cases
        .iter()
        .zip(&met)
        .filter(|(_, m)| !**m)
        .map(|(c, _)| format!("{} ({} seeds)", c.case, active[c.case]))
        .collect();
    progress.message(&if short.is_empty() {
        format!("--target-ci {}: met in all {} conditions", t.rel, met.len())
    } else {
        format!(
            "--target-ci {}: met in {} of {} conditions; not met at the seed cap {seeds} in conditions {} (raise --max-seeds)",
            t.rel,
            met.len() - short.len(),
            met.len(),
            short.join(", ")
        )
    });
    met
}

/// Write a finished run's outputs into `dir`: `realisations.csv` (every row, in matrix order),
/// and, for a whole run (not a shard), what `exporters` write; `manifest.toml` last, so its
/// presence means the rest is complete.
pub fn write_outputs(
    scenario: &Scenario,
    rows: &mut [(Realisation, Outcome)],
    dir: &Path,
    mut manifest: Manifest,
    exporters: &[Box<RunExporter>],
) -> Result<Summary, RunError> {
    rows.sort_by_key(|(r, _)| r.index);
    let table = report::realisations_csv(scenario, rows)?;
    write_atomic(&dir.join("realisations.csv"), &table)?;
    manifest.seals.push(store::Seal::of("realisations.csv", &table));
    let summary = summarise(scenario, rows);
    finish_outputs(scenario, &summary, dir, manifest, exporters)?;
    Ok(summary)
}

/// The rest of a finished run's outputs, after `realisations.csv`: for a whole run (not a
/// shard), what `exporters` write from `summary`; `manifest.toml` last.
fn finish_outputs(
    scenario: &Scenario,
    summary: &Summary,
    dir: &Path,
    mut manifest: Manifest,
    exporters: &[Box<RunExporter>],
) -> Result<(), RunError> {
    if manifest.shard.is_none() {
        let results = RunResults { scenario, summary };
        for e in exporters {
            e.write(&results, dir)?;
        }
    }
    manifest.diverged_realisations = summary.diverged.len();
    manifest.write(dir)
}

fn unix_now() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0)
}

//! Running a scenario to disk: expand, compute in batches on a backend, append each finished
//! batch to the run store (so an interrupted run loses at most one batch and resumes where it
//! stopped), then write `realisations.csv`, the summaries and `manifest.toml` atomically. Library
//! code here never prints: what happens is reported to a [`Monitor`].

pub mod store;

use std::path::PathBuf;
use std::time::Instant;

use serde::Serialize;

use crate::backend::Backend;
use crate::campaign::Campaign;
use crate::matrix::Realisation;
use crate::outcome::Outcome;
use crate::report;
use crate::scenario::Scenario;
use crate::summary::{exporters, summarise, Summary};
use store::{fingerprint, write_atomic, PartialFile};

pub struct RunOptions {
    pub out: PathBuf,
    pub seeds: Option<u32>,
    /// Discard partial results of an earlier, interrupted run instead of resuming.
    pub fresh: bool,
}

/// What a run is about to do.
#[derive(Clone, Debug)]
pub struct RunPlan {
    pub name: String,
    pub cases: usize,
    pub seeds: u32,
    pub realisations: usize,
    pub resumed: usize,
    pub backend: String,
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

/// Told what a run does, as it does it (the command line shows a progress bar).
pub trait Monitor: Sync {
    fn planned(&self, _plan: &RunPlan) {}
    fn advanced(&self, _realisations: u64) {}
    fn finished(&self, _report: &RunReport) {}
}

/// A monitor that ignores everything.
pub struct Silent;
impl Monitor for Silent {}

/// The inputs a run's results depend on, beyond the scenario: named source texts (campaign
/// file, vessel file...) that go into the fingerprint and the manifest.
#[derive(Clone, Debug)]
pub struct Sources {
    pub origin: String,
    pub texts: Vec<(String, String)>,
}

impl Campaign {
    /// The campaign's source texts.
    pub fn sources(&self) -> Sources {
        Sources {
            origin: self.path.display().to_string(),
            texts: vec![
                ("campaign_file".into(), self.text.clone()),
                ("vessel_file".into(), self.vessel_text.clone()),
            ],
        }
    }
}

#[derive(Serialize)]
struct Manifest<'a> {
    dpmc_version: &'a str,
    campaign_name: &'a str,
    campaign_path: &'a str,
    campaign_hash: &'a str,
    backend: String,
    seeds_per_condition: u32,
    /// With `--target-ci`: the seeds each condition used (in matrix order), and the target.
    seeds_by_condition: Option<Vec<u32>>,
    target_ci: Option<(f64, Vec<String>)>,
    conditions: usize,
    realisations: usize,
    resumed_realisations: usize,
    wall_seconds: f64,
    steps_per_realisation: u64,
    realisation_steps_per_second: f64,
    finished_unix_s: u64,
    sources: std::collections::BTreeMap<&'a str, &'a str>,
}

fn run_fingerprint(sources: &Sources, seeds: u32) -> String {
    let mut parts: Vec<&[u8]> = sources.texts.iter().map(|(_, t)| t.as_bytes()).collect();
    let seed_bytes = seeds.to_le_bytes();
    parts.push(&seed_bytes);
    parts.push(env!("CARGO_PKG_VERSION").as_bytes());
    format!("{:016x}", fingerprint(&parts))
}

/// Run a campaign file's scenario and write the outputs.
pub fn run(
    campaign: &Campaign,
    backend: &dyn Backend,
    opts: &RunOptions,
    monitor: &dyn Monitor,
) -> anyhow::Result<RunReport> {
    let seeds = opts.seeds.unwrap_or(campaign.scenario.seeds);
    let matrix = campaign.realisations(seeds)?;
    run_scenario(
        &campaign.scenario,
        &campaign.sources(),
        &matrix,
        seeds,
        backend,
        opts,
        monitor,
    )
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

    fn met(&self, c: &crate::summary::CaseSummary) -> bool {
        self.stats.iter().all(|name| {
            let (mean, half) = if name == "radius_max_mean_m" {
                (c.watch_circle.mean_m, c.watch_circle.mean_ci95_m)
            } else {
                c.metric(name).map_or((f64::NAN, f64::NAN), |e| (e.mean, e.ci95))
            };
            half.is_finite() && half <= self.rel * mean.abs()
        })
    }

    /// A statistic name it cannot judge, if any.
    pub fn unknown_stat(&self) -> Option<&str> {
        self.stats
            .iter()
            .find(|n| n.as_str() != "radius_max_mean_m" && !crate::summary::SUMMARY_METRICS.iter().any(|(m, _)| m == n))
            .map(String::as_str)
    }
}

/// Run a campaign to a target precision: at most `cap` seeds per condition (see [`Target`]).
pub fn run_to_target(
    campaign: &Campaign,
    backend: &dyn Backend,
    opts: &RunOptions,
    target: &Target,
    cap: u32,
    monitor: &dyn Monitor,
) -> anyhow::Result<RunReport> {
    if let Some(n) = target.unknown_stat() {
        anyhow::bail!(
            "--ci-stat {n}: not a summary statistic; use one of {} or radius_max_mean_m",
            crate::summary::SUMMARY_METRICS
                .iter()
                .map(|(m, _)| *m)
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let matrix = campaign.realisations(cap)?;
    let mut sources = campaign.sources();
    sources.texts.push((
        "target".into(),
        format!(
            "rel {} stats {:?} start {} step {}",
            target.rel, target.stats, target.start, target.step
        ),
    ));
    run_rounds(
        &campaign.scenario,
        &sources,
        &matrix,
        cap,
        backend,
        opts,
        monitor,
        Some(target),
    )
}

/// Run `matrix` (realisations of `scenario` with `seeds` per case) and write the outputs.
pub fn run_scenario(
    scenario: &Scenario,
    sources: &Sources,
    matrix: &[Realisation],
    seeds: u32,
    backend: &dyn Backend,
    opts: &RunOptions,
    monitor: &dyn Monitor,
) -> anyhow::Result<RunReport> {
    run_rounds(scenario, sources, matrix, seeds, backend, opts, monitor, None)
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
    monitor: &dyn Monitor,
    target: Option<&Target>,
) -> anyhow::Result<RunReport> {
    let hash = run_fingerprint(sources, seeds);
    let (mut partial, mut done) = PartialFile::open(&opts.out, &hash, scenario, matrix, opts.fresh)?;
    let resumed = done.len();
    let mut finished = vec![false; matrix.len()];
    for (r, _) in &done {
        finished[r.index as usize] = true;
    }
    // Seeds in use per case: all of them, or a target's first look (grown round by round).
    let mut active: Vec<u32> = vec![target.map_or(seeds, |t| t.start.clamp(1, seeds)); scenario.cases.len()];
    let todo_of = |active: &[u32], finished: &[bool]| -> Vec<Realisation> {
        matrix
            .iter()
            .filter(|r| !finished[r.index as usize] && r.seed < active[r.condition])
            .copied()
            .collect()
    };
    let mut todo = todo_of(&active, &finished);
    monitor.planned(&RunPlan {
        name: scenario.name.clone(),
        cases: scenario.cases.len(),
        seeds,
        realisations: matrix.len(),
        resumed,
        backend: backend.describe(),
    });
    let start = Instant::now();
    let mut computed = 0usize;
    loop {
        for batch in todo.chunks(backend.preferred_batch().max(1)) {
            let outcomes = backend.run(scenario, batch, &|n| monitor.advanced(n))?;
            let rows: Vec<(Realisation, Outcome)> = batch.iter().copied().zip(outcomes).collect();
            for (r, _) in &rows {
                finished[r.index as usize] = true;
            }
            partial.append(scenario, &rows)?;
            computed += rows.len();
            done.extend(rows);
        }
        let Some(t) = target else { break };
        // Judged on the seeds in use only, so a resumed run decides as a clean one.
        let in_use: Vec<(Realisation, Outcome)> = done
            .iter()
            .filter(|(r, _)| r.seed < active[r.condition])
            .cloned()
            .collect();
        let summary = summarise(scenario, &in_use);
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
    done.retain(|(r, _)| r.seed < active[r.condition]);
    let wall = start.elapsed().as_secs_f64();
    done.sort_by_key(|(r, _)| r.index);
    write_atomic(
        &opts.out.join("realisations.csv"),
        &report::realisations_csv(scenario, &done)?,
    )?;
    let summary = summarise(scenario, &done);
    for e in exporters() {
        write_atomic(&opts.out.join(e.file_name()), &e.export(&summary)?)?;
    }
    crate::design_report::write(scenario, &summary, &opts.out)?;
    let sweep = crate::sweep::points_of(scenario);
    if !sweep.is_empty() {
        crate::sweep::write(&summary, &sweep, &opts.out)?;
    }
    let steps = scenario.settings.warmup_steps() + scenario.settings.record_steps();
    let rate = computed as f64 * steps as f64 / wall.max(1e-9);
    let manifest = Manifest {
        dpmc_version: env!("CARGO_PKG_VERSION"),
        campaign_name: &scenario.name,
        campaign_path: &sources.origin,
        campaign_hash: &hash,
        backend: backend.describe(),
        seeds_per_condition: seeds,
        seeds_by_condition: target.map(|_| active.clone()),
        target_ci: target.map(|t| (t.rel, t.stats.clone())),
        conditions: scenario.cases.len(),
        realisations: done.len(),
        resumed_realisations: resumed,
        wall_seconds: wall,
        steps_per_realisation: steps,
        realisation_steps_per_second: rate,
        finished_unix_s: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0),
        sources: sources.texts.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect(),
    };
    write_atomic(&opts.out.join("manifest.toml"), toml::to_string(&manifest)?.as_bytes())?;
    partial.remove()?;
    let report = RunReport {
        out: opts.out.clone(),
        computed,
        resumed,
        wall_seconds: wall,
        realisation_steps_per_second: rate,
        summary,
    };
    monitor.finished(&report);
    Ok(report)
}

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
    let hash = run_fingerprint(sources, seeds);
    let (mut partial, mut done) = PartialFile::open(&opts.out, &hash, scenario, matrix, opts.fresh)?;
    let resumed = done.len();
    let mut finished = vec![false; matrix.len()];
    for (r, _) in &done {
        finished[r.index as usize] = true;
    }
    let todo: Vec<Realisation> = matrix.iter().filter(|r| !finished[r.index as usize]).copied().collect();
    monitor.planned(&RunPlan {
        name: scenario.name.clone(),
        cases: scenario.cases.len(),
        seeds,
        realisations: matrix.len(),
        resumed,
        backend: backend.describe(),
    });
    let start = Instant::now();
    for batch in todo.chunks(backend.preferred_batch().max(1)) {
        let outcomes = backend.run(scenario, batch, &|n| monitor.advanced(n))?;
        let rows: Vec<(Realisation, Outcome)> = batch.iter().copied().zip(outcomes).collect();
        partial.append(scenario, &rows)?;
        done.extend(rows);
    }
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
    let computed = done.len() - resumed;
    let rate = computed as f64 * steps as f64 / wall.max(1e-9);
    let manifest = Manifest {
        dpmc_version: env!("CARGO_PKG_VERSION"),
        campaign_name: &scenario.name,
        campaign_path: &sources.origin,
        campaign_hash: &hash,
        backend: backend.describe(),
        seeds_per_condition: seeds,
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

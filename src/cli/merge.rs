//! `dpmc merge SHARDS --out DIR`: the shards of a run or of a capability study into the single
//! run's (or study's) files.

use std::path::PathBuf;

use super::args::MergeArgs;
use dpmc::run::merge::{kind_of, merge, shard_dirs, RunShards};
use dpmc::run::Manifest;
use dpmc::study::capability::{self, CapabilityShards};

/// The campaign path recorded in the first finished shard's manifest.
fn recorded_campaign(shards: &[PathBuf]) -> anyhow::Result<PathBuf> {
    for d in shard_dirs(shards)? {
        if let Some(m) = Manifest::read(&d)? {
            return Ok(PathBuf::from(m.campaign_path));
        }
    }
    anyhow::bail!("no finished shard found to read the campaign from; pass --campaign FILE")
}

pub fn run(a: MergeArgs) -> super::Done {
    let path = match a.campaign {
        Some(p) => p,
        None => recorded_campaign(&a.shards)?,
    };
    let c = super::load(&path, &a.effects)?;
    let is_study = kind_of(&a.shards)?.as_deref() == Some(capability::KIND);
    if is_study && a.calibration.calibration.is_some() {
        bail!("--calibration: a calibrated capability study is not sharded (each draw is its own study in draw-NN/, resumable). Fix: drop --calibration, or merge each draw's shards on its own");
    }
    if !is_study && a.no_transients {
        bail!("--no-transients: these shards hold a run, not a capability study. Fix: drop --no-transients");
    }
    let (c, discrepancy) = super::calibrated(c, &a.calibration)?;
    let m = if is_study {
        let plan = super::capability::plan_with(&c, a.no_transients)?;
        merge(&a.shards, &[&CapabilityShards { plan: &plan }], &a.out)?
    } else {
        let runs = RunShards {
            scenario: &c.scenario,
            sources: c.sources(),
            exporters: dpmc::study::run_exporters_with(discrepancy),
        };
        merge(&a.shards, &[&runs], &a.out)?
    };
    eprintln!(
        "dpmc: merged {} shards ({} realisations) of `{}` into {}",
        m.shards,
        m.realisations,
        c.scenario.name,
        m.out.display()
    );
    Ok(())
}

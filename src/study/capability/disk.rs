//! A capability study on disk: run to a folder with every finished unit journaled (so a stopped
//! or killed study resumes), and its shards merged by `dpmc merge`.

use std::path::Path;

use super::{merge, run_resumable, write, Capability, CapabilityError, HeadingResult, Plan, Resume};
use crate::backend::Backend;
use crate::io::{write_atomic, Sources};
use crate::progress::Progress;
use crate::run::merge::{merged_manifest, MergeKind, ShardDir};
use crate::run::store::Journal;
use crate::run::{Interrupted, Manifest, OrRefuse, RunError, Shard};

/// The manifest `kind` of a capability study.
pub const KIND: &str = "capability";

/// The journal of a capability study in progress: one finished unit (a [`HeadingResult`] as
/// JSON) per line.
pub const JOURNAL: &str = "capability.partial.jsonl";

/// Run a study (or `shard` of it) into `out` (a shard into `out/shard-I-of-N`) as `dpmc
/// capability` does: every finished (configuration, heading) unit is journaled as it closes, so
/// an interrupted study (`stop`, a kill) resumes where it stopped with the same result; a
/// journal of other inputs is refused (`fresh` discards it). Writes `capability.json` (and for a
/// whole study the CSV, Markdown and polars) and `manifest.toml`; returns the study.
#[allow(clippy::too_many_arguments)]
pub fn run_to_disk(
    plan: &Plan,
    backend: &dyn Backend,
    progress: &dyn Progress,
    shard: Option<Shard>,
    out: &Path,
    fresh: bool,
    stop: Option<&std::sync::atomic::AtomicBool>,
) -> Result<Capability, RunError> {
    let dir = shard.map_or(out.to_path_buf(), |s| s.folder(out));
    if shard.is_some() {
        crate::io::create_output_subdir(&dir)?;
    }
    let sources = &plan.sources;
    crate::run::check_out_folder(&dir, &plan.origin.name, &sources.origin, fresh)?;
    let start = std::time::Instant::now();
    let fingerprint = format!(
        "capability-{}",
        crate::run::run_fingerprint(sources, plan.spec.seeds, shard)
    );
    let (mut journal, done) = Journal::open(&dir, JOURNAL, &fingerprint, &sources.texts, fresh, |body| {
        let done: Vec<HeadingResult> = body.lines().filter_map(|l| serde_json::from_str(l).ok()).collect();
        let mut kept = Vec::new();
        for r in &done {
            kept.extend(serde_json::to_vec(r)?);
            kept.push(b'\n');
        }
        Ok((done, kept))
    })?;
    if !done.is_empty() {
        progress.message(&format!(
            "resuming: {} units already finished in {}",
            done.len(),
            journal.path.display()
        ));
    }
    let resumed: u64 = done.iter().map(|r| r.realisations).sum();
    let resumed_steps: u64 = done.iter().map(|r| r.realisations * plan.steps_of(r.config)).sum();
    let path = journal.path.clone();
    let mut record = |r: &HeadingResult| -> std::io::Result<()> {
        let mut line = serde_json::to_vec(r)?;
        line.push(b'\n');
        journal.append(&line)
    };
    let study = match run_resumable(
        plan,
        backend,
        progress,
        shard,
        Resume {
            done,
            record: Some(&mut record),
            stop,
        },
    ) {
        Ok(s) => s,
        Err(CapabilityError::Stopped { kept, total }) => {
            return Err(Interrupted {
                kept,
                total,
                what: "(configuration, heading) units",
                partial: path,
            }
            .into())
        }
        Err(e) => return Err(RunError::Study(e.to_string())),
    };
    let mut seals = Vec::new();
    if shard.is_some() {
        let bytes = serde_json::to_vec_pretty(&study)?;
        write_atomic(&dir.join("capability.json"), &bytes)?;
        seals.push(crate::run::store::Seal::of("capability.json", &bytes));
    } else {
        write(&study, &dir, &plan.title())?;
    }
    let mut manifest = Manifest::new(
        plan.origin,
        sources,
        plan.spec.seeds,
        shard,
        backend.describe(),
        start.elapsed().as_secs_f64(),
    );
    manifest.kind = Some(KIND.into());
    manifest.realisations = study.realisations as usize;
    manifest.resumed_realisations = resumed as usize;
    // Transients run longer records (the failure window added), so the steps are counted per
    // unit; `steps_per_realisation` is the intact record's.
    manifest.steps_per_realisation = plan.scenario.settings.total_steps();
    let steps: u64 = study
        .results
        .iter()
        .map(|r| r.realisations * plan.steps_of(r.config))
        .sum();
    manifest.realisation_steps_per_second =
        steps.saturating_sub(resumed_steps) as f64 / start.elapsed().as_secs_f64().max(1e-9);
    manifest.backend_events = backend.events();
    manifest.seals = seals;
    manifest.write(&dir)?;
    journal.remove()?;
    Ok(study)
}
/// The shards of a capability study (`capability --shard`), merged into the single study's
/// files.
pub struct CapabilityShards<'a> {
    pub plan: &'a Plan<'a>,
}

impl MergeKind for CapabilityShards<'_> {
    fn kind(&self) -> Option<&str> {
        Some(KIND)
    }

    fn sources(&self) -> &Sources {
        &self.plan.sources
    }

    fn merge(&self, shards: &[ShardDir], out: &Path) -> Result<usize, RunError> {
        let parts = shards
            .iter()
            .map(|s| {
                let path = s.dir.join("capability.json");
                let bytes = s.manifest.read_sealed(&s.dir, "capability.json")?;
                serde_json::from_slice::<Capability>(&bytes)
                    .or_refuse(|| format!("{}: not a dpmc capability result", path.display()))
            })
            .collect::<Result<Vec<_>, RunError>>()?;
        let study = merge(&parts, &self.plan.units()).map_err(|e| RunError::Refused(format!("cannot merge: {e}")))?;
        write(&study, out, &self.plan.title())?;
        let mut manifest = merged_manifest(shards, &self.plan.sources, self.plan.origin);
        manifest.realisations = study.realisations as usize;
        manifest.write(out)?;
        Ok(study.results.len())
    }
}

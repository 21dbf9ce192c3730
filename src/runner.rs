//! Running a campaign to disk: expand, compute in chunks on a backend, append each finished chunk
//! to `realisations.partial.csv` (so an interrupted run loses at most one chunk and resumes where
//! it stopped), then write `realisations.csv`, `summary.csv` and `manifest.toml` atomically.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use crate::backend::Backend;
use crate::campaign::Campaign;
use crate::matrix::{expand, Realisation};
use crate::model::sim::Outcome;
use crate::report;

pub struct RunOptions {
    pub out: PathBuf,
    pub seeds: Option<u32>,
    /// Discard partial results of an earlier, interrupted run instead of resuming.
    pub fresh: bool,
    pub progress: bool,
}

#[derive(Serialize)]
struct Manifest<'a> {
    dpmc_version: &'a str,
    campaign_name: &'a str,
    campaign_path: String,
    campaign_hash: String,
    backend: String,
    seeds_per_condition: u32,
    conditions: usize,
    realisations: usize,
    resumed_realisations: usize,
    wall_seconds: f64,
    steps_per_realisation: u64,
    realisation_steps_per_second: f64,
    finished_unix_s: u64,
    campaign_file: &'a str,
    vessel_file: &'a str,
}

/// FNV-1a 64-bit: a stable fingerprint of what the results depend on.
pub fn fingerprint(parts: &[&[u8]]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in parts {
        for b in p.iter().chain(&[0xff]) {
            h ^= *b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

fn campaign_hash(c: &Campaign, seeds: u32) -> String {
    format!(
        "{:016x}",
        fingerprint(&[
            c.text.as_bytes(),
            c.vessel_text.as_bytes(),
            &seeds.to_le_bytes(),
            env!("CARGO_PKG_VERSION").as_bytes()
        ])
    )
}

/// Rows already finished by an interrupted run with the same fingerprint.
fn read_partial(path: &Path, hash: &str, matrix: &[Realisation]) -> anyhow::Result<Vec<(Realisation, Outcome)>> {
    let mut text = std::fs::read_to_string(path)?;
    // A row cut short by an interruption is dropped and recomputed.
    if !text.ends_with('\n') {
        text.truncate(text.rfind('\n').map_or(0, |i| i + 1));
    }
    let first = text.lines().next().unwrap_or("");
    if first.trim() != format!("# dpmc partial {hash}") {
        bail!(
            "{} holds partial results of a different campaign, seed count or dpmc version; rerun with --fresh to discard them, or choose another --out",
            path.display()
        );
    }
    let mut rdr = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .flexible(true)
        .from_reader(text.as_bytes());
    let width = report::realisation_header().len();
    let mut rows = Vec::new();
    for rec in rdr.records() {
        let Ok(rec) = rec else { continue };
        if rec.len() != width {
            continue;
        }
        let Ok(index) = rec[0].parse::<u64>() else { continue };
        let Some(r) = matrix.get(index as usize) else { continue };
        let vals: Result<Vec<f64>, _> = (7..rec.len()).map(|i| rec[i].parse::<f64>()).collect();
        if let Ok(v) = vals {
            rows.push((*r, report::outcome_from_values(&v)));
        }
    }
    Ok(rows)
}

/// Run `campaign` on `backend` and write the outputs. Returns the summary CSV text.
pub fn run(campaign: &Campaign, backend: &dyn Backend, opts: &RunOptions) -> anyhow::Result<String> {
    let seeds = opts.seeds.unwrap_or(campaign.spec.campaign.seeds);
    if seeds == 0 {
        bail!("--seeds must be at least 1");
    }
    let matrix = expand(campaign, seeds)?;
    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("cannot create output folder {}", opts.out.display()))?;
    let hash = campaign_hash(campaign, seeds);
    let partial_path = opts.out.join("realisations.partial.csv");
    let mut done: Vec<(Realisation, Outcome)> = Vec::new();
    if partial_path.exists() && !opts.fresh {
        done = read_partial(&partial_path, &hash, &matrix)?;
    }
    let resumed = done.len();
    let mut finished = vec![false; matrix.len()];
    for (r, _) in &done {
        finished[r.index as usize] = true;
    }
    // Rewrite the partial file with exactly the rows kept, then append.
    {
        let mut w = csv::WriterBuilder::new().from_writer(Vec::new());
        w.write_record(report::realisation_header())?;
        for (r, o) in &done {
            w.write_record(report::realisation_record(campaign, r, o))?;
        }
        let mut bytes = format!("# dpmc partial {hash}\n").into_bytes();
        bytes.extend(w.into_inner()?);
        report::write_atomic(&partial_path, &bytes)?;
    }
    let todo: Vec<Realisation> = matrix.iter().filter(|r| !finished[r.index as usize]).copied().collect();
    eprintln!(
        "dpmc: campaign `{}`: {} conditions x {seeds} seeds = {} realisations ({} already done) on {}",
        campaign.spec.campaign.name,
        campaign.conditions.len(),
        matrix.len(),
        resumed,
        backend.describe()
    );
    let bar = if opts.progress {
        ProgressBar::new(matrix.len() as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} realisations  {per_sec}  elapsed {elapsed}  left {eta}")
            .unwrap(),
    );
    bar.set_position(resumed as u64);
    let start = Instant::now();
    let mut partial = std::fs::OpenOptions::new().append(true).open(&partial_path)?;
    let chunk = backend.preferred_batch().max(1);
    for batch in todo.chunks(chunk) {
        let outcomes = backend.run(campaign, batch, &|n| bar.inc(n))?;
        let mut w = csv::WriterBuilder::new().has_headers(false).from_writer(Vec::new());
        for (r, o) in batch.iter().zip(&outcomes) {
            w.write_record(report::realisation_record(campaign, r, o))?;
            done.push((*r, *o));
        }
        partial.write_all(&w.into_inner()?)?;
        partial.sync_data()?;
    }
    bar.finish_and_clear();
    let wall = start.elapsed().as_secs_f64();
    done.sort_by_key(|(r, _)| r.index);
    report::write_atomic(
        &opts.out.join("realisations.csv"),
        &report::realisations_csv(campaign, &done)?,
    )?;
    let summary = report::summary_csv(campaign, &done)?;
    report::write_atomic(&opts.out.join("summary.csv"), &summary)?;
    let steps = campaign.settings.warmup_steps() + campaign.settings.record_steps();
    let computed = done.len() - resumed;
    let manifest = Manifest {
        dpmc_version: env!("CARGO_PKG_VERSION"),
        campaign_name: &campaign.spec.campaign.name,
        campaign_path: campaign.path.display().to_string(),
        campaign_hash: hash,
        backend: backend.describe(),
        seeds_per_condition: seeds,
        conditions: campaign.conditions.len(),
        realisations: done.len(),
        resumed_realisations: resumed,
        wall_seconds: wall,
        steps_per_realisation: steps,
        realisation_steps_per_second: computed as f64 * steps as f64 / wall.max(1e-9),
        finished_unix_s: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0),
        campaign_file: &campaign.text,
        vessel_file: &campaign.vessel_text,
    };
    report::write_atomic(&opts.out.join("manifest.toml"), toml::to_string(&manifest)?.as_bytes())?;
    std::fs::remove_file(&partial_path)?;
    eprintln!(
        "dpmc: {} realisations in {:.1} s ({:.3e} realisation-steps/s); wrote {}",
        computed,
        wall,
        computed as f64 * steps as f64 / wall.max(1e-9),
        opts.out.display()
    );
    Ok(String::from_utf8(summary)?)
}

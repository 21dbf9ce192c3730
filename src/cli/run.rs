//! `dpmc run`: a campaign (or one shard of it) to disk, optionally to a target precision and
//! checked against a baseline.

use super::args::RunArgs;
use super::progress::{stop_flag, CliProgress};
use dpmc::report::summary::{MarkdownSummary, SummaryExporter};
use dpmc::run::{self as runner, RunOptions, Target};

pub fn run(a: RunArgs) -> super::Done {
    let path = match a.campaign {
        Some(p) => p,
        None => super::builtin::default_campaign()?,
    };
    let campaign = super::load(&path, &a.effects)?;
    let (campaign, discrepancy) = super::calibrated(campaign, &a.calibration)?;
    let out = a.out.unwrap_or_else(|| runner::default_out(&campaign.scenario.name));
    if out.is_file() {
        bail!(
            "--out {}: is a file, not a folder. Fix: give a folder for the results (it is made if missing)",
            out.display()
        );
    }
    let shard = super::shard(a.shard.as_deref())?;
    if shard.is_some() && a.baseline.is_some() {
        bail!("--baseline compares a whole run: merge the shards (dpmc merge), then dpmc compare BASE MERGED");
    }
    // Every input path is checked before any simulation: a run must not finish to fail on it.
    if let Some(base) = &a.baseline {
        let summary = base.join("summary.csv");
        if std::fs::File::open(&summary).is_err() {
            bail!(
                "--baseline {}: cannot read {}. Fix: give a finished run's output folder (it has summary.csv)",
                base.display(),
                summary.display()
            );
        }
    }
    let start = a.seeds.unwrap_or(campaign.scenario.seeds);
    if let Some(index) = a.trace {
        if a.trace_every == 0 {
            bail!("--trace-every 0: give 1 or more (the trace keeps every N-th step)");
        }
        return trace(&campaign.scenario, start, index, a.trace_every, &out);
    }
    let cap = a.max_seeds.max(start);
    // The matrix is checked against the campaign's guard first (the error names its key).
    campaign.realisations(if a.target_ci.is_some() { cap } else { start })?;
    let backend = a.engine.backend()?;
    let opts = RunOptions {
        seeds: a.seeds,
        fresh: a.fresh,
        shard,
        stop: Some(stop_flag()?),
        exporters: dpmc::study::run_exporters_with(discrepancy),
        ..RunOptions::new(out.clone())
    };
    let (scenario, sources) = (&campaign.scenario, campaign.sources());
    let progress = CliProgress::new();
    let report = match a.target_ci {
        None => runner::run(scenario, &sources, backend.as_ref(), &opts, &progress)?,
        Some(rel) => {
            if !(rel > 0.0 && rel.is_finite()) {
                bail!("--target-ci {rel}: give a positive fraction, e.g. 0.05");
            }
            let target = Target {
                rel,
                stats: if a.ci_stats.is_empty() {
                    Target::DEFAULT_STATS.iter().map(|s| s.to_string()).collect()
                } else {
                    a.ci_stats
                },
                start,
                step: start,
            };
            runner::run_to_target(scenario, &sources, backend.as_ref(), &opts, &target, cap, &progress)?
        }
    };
    if a.print {
        print!("{}", String::from_utf8(MarkdownSummary.export(&report.summary)?)?);
    }
    if let Some(base) = a.baseline {
        super::compare::check(
            &base,
            &out,
            &[],
            dpmc::study::regression::DEFAULT_REL_TOL,
            &[],
            None,
            a.allow_missing,
        )?;
    }
    Ok(())
}

/// `run --trace INDEX`: one realisation's time series to `out/trace-INDEX.csv`.
fn trace(
    scenario: &dpmc::scenario::Scenario,
    seeds: u32,
    index: u64,
    every: usize,
    out: &std::path::Path,
) -> super::Done {
    let matrix = scenario.realisations(seeds)?;
    let Some(r) = matrix.get(index as usize) else {
        bail!(
            "--trace {index}: the matrix has {} realisations (0 to {}) with {seeds} seeds per condition. Fix: give an index of realisations.csv",
            matrix.len(),
            matrix.len().saturating_sub(1)
        );
    };
    let (outcome, tr) = scenario.trace(r, every);
    dpmc::io::create_dir(out)?;
    let path = out.join(format!("trace-{index}.csv"));
    dpmc::io::write_atomic(&path, &dpmc::report::trace::to_csv(&tr)?)?;
    let labels = &scenario.cases[r.case].labels;
    eprintln!(
        "dpmc: wrote {} ({} rows): realisation {index}, {} at {} deg, {}, seed {}; mean |F| {:.4} N, position SD {:.4} m",
        path.display(),
        tr.t.len(),
        labels.method,
        labels.wave_heading_deg,
        labels.environment,
        r.seed,
        dpmc::outcome::mean_force_magnitude(&outcome),
        outcome.sd_position
    );
    Ok(())
}

//! The calibration workflows to disk, as `dpmc validate`, `dpmc twin` and `dpmc diagnose` run
//! them (the counterparts of `capability::run_to_disk`): measured data loaded and filtered,
//! compared or diagnosed on a backend, and written as CSV, JSON, Markdown and plots.
//! docs/physics.md section 10.

use std::path::{Path, PathBuf};

use super::compare::{self, CompareError, Comparison};
use super::diagnose::{self, Diagnosis};
use super::measured::{self, DataScale, Item, MeasuredError, Quantity, Uncertainties};
use super::memo::Memo;
use super::{damping, decay, decay_fit, twin};
use crate::backend::Backend;
use crate::io::{write_atomic, WriteError};
use crate::progress::Progress;
use crate::report::plot::markdown_links;
use crate::report::ReportError;
use crate::scenario::effects::Applied;
use crate::scenario::Scenario;

/// Why a calibration workflow could not finish.
#[derive(Debug, thiserror::Error)]
pub enum WorkflowError {
    #[error(transparent)]
    Measured(#[from] MeasuredError),
    #[error(transparent)]
    Compare(#[from] CompareError),
    #[error(transparent)]
    Report(#[from] ReportError),
    #[error(transparent)]
    Write(#[from] WriteError),
    /// A bad argument: the message names it and the fix.
    #[error("{0}")]
    Invalid(String),
    /// The calibrated campaign could not be made from the named effects.
    #[error("cannot make the calibrated campaign: {0}")]
    Calibrated(String),
}

impl From<serde_json::Error> for WorkflowError {
    fn from(e: serde_json::Error) -> Self {
        Self::Report(e.into())
    }
}

impl From<crate::report::plot::PlotError> for WorkflowError {
    fn from(e: crate::report::plot::PlotError) -> Self {
        Self::Report(e.into())
    }
}

/// First wave seed of the fresh-seed rerun after a diagnosis (disjoint from the fit's seeds).
pub const FRESH_SEED_OFFSET: u32 = 50_000;

/// Measured data: the items of a long-format file and their uncertainties.
#[derive(Clone, Debug)]
pub struct Data {
    pub measured: PathBuf,
    pub items: Vec<Item>,
    pub uncertainties: Uncertainties,
}

impl Data {
    /// The items of `measured` (long format) at `scale`, with the uncertainties of
    /// `uncertainty` (default: `uncertainty.csv` beside the measured file), only of
    /// `quantities` (mean_fx, mean_fy, mean_force, sd_position, mean_heading; all when empty).
    pub fn load(
        measured: &Path,
        uncertainty: Option<&Path>,
        scale: DataScale,
        quantities: &[String],
    ) -> Result<Self, WorkflowError> {
        let unc_path = uncertainty
            .map(Path::to_path_buf)
            .unwrap_or_else(|| measured.parent().unwrap_or(Path::new(".")).join("uncertainty.csv"));
        let uncertainties = Uncertainties::load(&unc_path)?;
        let mut items = measured::load(measured, &uncertainties, scale, false)?;
        if let Some(q) = quantities.iter().find(|q| Quantity::parse(q).is_none()) {
            return Err(WorkflowError::Invalid(format!(
                "--quantity {q}: use mean_fx, mean_fy, mean_force, sd_position or mean_heading"
            )));
        }
        if !quantities.is_empty() {
            items.retain(|i| quantities.iter().any(|q| q == i.quantity.name()));
        }
        Ok(Self {
            measured: measured.to_path_buf(),
            items,
            uncertainties,
        })
    }

    /// The items that have a case in `scenario`.
    pub fn keep_cases_of(&mut self, scenario: &Scenario) {
        self.items.retain(|i| compare::case_of(scenario, i).is_ok());
    }
}

/// "model" or "full": the scale the plots label.
fn scale_label(s: &Scenario) -> &'static str {
    if s.to_full_scale.length > 1.0 {
        "model"
    } else {
        "full"
    }
}

/// The comparison of `scenario` with the data on `seeds`.
pub fn comparison(
    scenario: &Scenario,
    data: &Data,
    seeds: &[u32],
    backend: &dyn Backend,
) -> Result<Comparison, WorkflowError> {
    let sim = compare::simulate(scenario, &data.items, seeds, backend, &|_| {})?;
    Ok(compare::compare(&data.items, &sim, &data.uncertainties))
}

/// `dpmc validate`: compare `scenario` with the data item by item into `out`
/// (`validation.csv`, `validation.md` with the decay tests when a `decay.csv` lies beside the
/// measured file, and the S-against-D plots); returns the Markdown.
pub fn validate_to_disk(
    scenario: &Scenario,
    data: &Data,
    seeds: &[u32],
    backend: &dyn Backend,
    out: &Path,
    title: &str,
) -> Result<String, WorkflowError> {
    let cmp = comparison(scenario, data, seeds, backend)?;
    crate::io::create_dir(out)?;
    write_atomic(&out.join("validation.csv"), &compare::to_csv(&cmp)?)?;
    let mut md = compare::to_markdown(&cmp, title);
    let decay_file = data.measured.parent().unwrap_or(Path::new(".")).join("decay.csv");
    if decay_file.exists() {
        let decays = decay::decay_tests(scenario, &decay_file)?;
        md += &decay::to_markdown(&decays);
        md += &decay_fit::to_markdown(&decay_fit::fit_hypotheses(scenario, &decays));
        let misfit = |s: &Scenario, method: Option<&str>| -> Result<(f64, usize), WorkflowError> {
            Ok(comparison(s, data, seeds, backend)?.sum_z2(|i| method.is_none_or(|m| i.method == m)))
        };
        md += &decay::verdicts_markdown(&decay::items_verdicts(scenario, &decays, &misfit)?);
        md += &damping::to_markdown(scenario, &damping::damping_budget(scenario, 0));
    }
    let plots = compare::plots(&cmp, out, "validation", scale_label(scenario))?;
    md += &markdown_links(&plots, out);
    write_atomic(&out.join("validation.md"), md.as_bytes())?;
    Ok(md)
}

/// `dpmc twin`: simulated statistics of the data's items on `seeds` (with measurement noise
/// drawn from `noise_seed` when given) written in the measured format to `path`. `campaign_seed`
/// labels the sea in the file.
pub fn twin_to_disk(
    scenario: &Scenario,
    items: &[Item],
    seeds: &[u32],
    noise_seed: Option<u32>,
    backend: &dyn Backend,
    path: &Path,
) -> Result<(), WorkflowError> {
    let values = twin::twin_values(scenario, items, seeds, backend, noise_seed)?;
    let sea = format!(
        "campaign seed {} wave seeds {}-{}",
        scenario.settings.campaign_seed,
        seeds.first().copied().unwrap_or(0),
        seeds.last().copied().unwrap_or(0)
    );
    write_atomic(path, &twin::to_csv(items, &values, &sea)?)?;
    Ok(())
}

/// A basin-like twin (one record per item, see [`twin::basin_values`]) written to `path`.
pub fn basin_twin_to_disk(
    scenario: &Scenario,
    items: &[Item],
    unc: &super::measured::Uncertainties,
    first_seed: u32,
    noise_seed: Option<u32>,
    backend: &dyn Backend,
    path: &Path,
) -> Result<(), WorkflowError> {
    let values = twin::basin_values(scenario, items, unc, first_seed, noise_seed, backend)?;
    write_atomic(path, &twin::basin_csv(items, &values)?)?;
    Ok(())
}

/// How a diagnosis on disk survives interruption: its simulated realisations are journaled in
/// the output folder (`diagnosis.partial`, see [`super::memo::Memo`]); a rerun of the same
/// command resumes from it unless `fresh`; once `stop` is set the diagnosis stops at its next
/// evaluation with what it kept.
#[derive(Clone, Copy, Default)]
pub struct Durable<'a> {
    pub fresh: bool,
    pub stop: Option<&'a std::sync::atomic::AtomicBool>,
}

/// What `dpmc diagnose` found and showed.
pub struct Diagnosed {
    pub diagnosis: Diagnosis,
    /// Mean z^2 on fresh seeds of the base and of the calibrated campaign.
    pub gap_before: f64,
    pub gap_after: f64,
    pub markdown: String,
}

/// `dpmc diagnose`: find the gap, name the effects, add them, show the gap shrink. The
/// diagnosis runs on `seeds`; `calibrate` turns the named effects into a runnable campaign file
/// (written as `calibrated.toml`) and its scenario (a campaign's `Campaign::calibrated`), which
/// is rerun beside the base on as many fresh seeds to show the gap shrink. Writes
/// `diagnosis.json`, `diagnosis.md` and the before/after plots into `out`.
#[allow(clippy::too_many_arguments)]
pub fn diagnose_to_disk(
    scenario: &Scenario,
    data: &Data,
    seeds: &[u32],
    backend: &dyn Backend,
    calibrate: &dyn Fn(&[Applied]) -> Result<(String, Scenario), String>,
    out: &Path,
    title: &str,
    durable: Durable,
    progress: &dyn Progress,
) -> Result<Diagnosed, WorkflowError> {
    let opts = diagnose::Options {
        seeds: seeds.to_vec(),
        ..Default::default()
    };
    crate::io::create_dir(out)?;
    let memo = Memo::journaled(out, &backend.describe(), durable.fresh, durable.stop).map_err(CompareError::Store)?;
    if !memo.is_empty() {
        progress.message(&format!(
            "resuming: {} simulated realisations read back from {}",
            memo.len(),
            out.join(Memo::JOURNAL).display()
        ));
    }
    let d = diagnose::diagnose_with(
        scenario,
        &data.items,
        &data.uncertainties,
        backend,
        &opts,
        &memo,
        progress,
    )?;
    let effects: Vec<Applied> = d.effects.iter().map(|f| f.applied.clone()).collect();
    let (text, calibrated) = calibrate(&effects).map_err(WorkflowError::Calibrated)?;
    write_atomic(&out.join("calibrated.toml"), text.as_bytes())?;
    // Rerun with fresh seeds, base and calibrated, to show the gap shrink.
    let fresh: Vec<u32> = (FRESH_SEED_OFFSET..FRESH_SEED_OFFSET + seeds.len() as u32).collect();
    progress.message("rerunning the base and calibrated campaigns on fresh seeds");
    let fresh_comparison = |s: &Scenario| -> Result<Comparison, WorkflowError> {
        let per_seed = memo.simulate_seeds(s, &data.items, &fresh, backend)?;
        let sim: Vec<_> = per_seed.iter().map(|v| compare::mean_sd_n(v)).collect();
        Ok(compare::compare(&data.items, &sim, &data.uncertainties))
    };
    let before = fresh_comparison(scenario)?;
    let after = fresh_comparison(&calibrated)?;
    let mut json = serde_json::to_value(&d)?;
    json["fresh_seeds"] = serde_json::json!({ "gap_before": before.chi2, "gap_after": after.chi2 });
    // The decay periods beside the stationkeeping items, when a decay.csv lies beside them.
    let decay_file = data.measured.parent().unwrap_or(Path::new(".")).join("decay.csv");
    let decay_md = if decay_file.exists() {
        let decays = decay::decay_tests(scenario, &decay_file)?;
        let hypotheses = decay_fit::fit_hypotheses(scenario, &decays);
        json["decay_periods"] = serde_json::json!({ "periods": &decays, "hypotheses": &hypotheses });
        decay::to_markdown(&decays) + &decay_fit::to_markdown(&hypotheses)
    } else {
        String::new()
    };
    write_atomic(&out.join("diagnosis.json"), &serde_json::to_vec_pretty(&json)?)?;
    let mut md = diagnose::to_markdown(&d, title);
    md += &format!(
        "\n## Rerun of `calibrated.toml` with fresh seeds\n\nGap mean(z^2): {:.2} before, {:.2} after.\n",
        before.chi2, after.chi2
    );
    md += &decay_md;
    let scale = scale_label(scenario);
    let mut plots = compare::plot_z(&before, &after, &out.join("gap-before-after"))?;
    plots.extend(compare::plots(&before, out, "before", scale)?);
    plots.extend(compare::plots(&after, out, "after", scale)?);
    md += &markdown_links(&plots, out);
    write_atomic(&out.join("diagnosis.md"), md.as_bytes())?;
    memo.finish().map_err(|cause| crate::io::WriteError {
        path: out.join(Memo::JOURNAL),
        cause,
    })?;
    Ok(Diagnosed {
        diagnosis: d,
        gap_before: before.chi2,
        gap_after: after.chi2,
        markdown: md,
    })
}

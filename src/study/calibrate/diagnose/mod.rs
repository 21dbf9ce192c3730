//! The missing-effect workflow (docs/physics.md section 10): find where simulation and
//! measurement disagree, name the effect from the library that explains it, add it, and show the
//! gap shrink. Three stages that never mix, in order: the environment on the methods that measure
//! the load directly (the moorings' items), propulsion on the DP force items against the
//! moorings' load, control on the DP position-SD items, each with the stages before it as
//! calibrated. Each stage is judged on one likelihood (`likelihood`: a generalised
//! least-squares misfit whose covariance holds the measurement, the one-record scatter, the
//! Monte Carlo error and the shared systematic errors of `nuisance`) by a rule calibrated by
//! simulation (`naming`). Every candidate is judged on the same seeds (common random numbers).
//!
//! The parts, in the order of the data: `candidates` -> `likelihood` + `nuisance` -> `fit` ->
//! `stage` (the rule, ranking and greedy naming) -> `intervals`, `families`, `detectability`
//! -> `report`.

mod candidates;
mod detectability;
mod families;
mod fit;
mod intervals;
mod likelihood;
pub mod naming;
mod nuisance;
mod report;
mod stage;
#[cfg(test)]
mod tests;

use std::collections::BTreeMap;

use crate::backend::Backend;
use crate::progress::Progress;
use crate::scenario::effects::{Applied, Stage};
use crate::scenario::{Method, Scenario};

use super::compare::{CompareError, Comparison};
use super::measured::{Item, Quantity, Uncertainties};
use super::memo::Memo;

pub use candidates::{candidates, family_size, Candidate};
pub use detectability::Detectability;
pub use families::{rivals, Family, Rival, FAMILY_AICC, FAMILY_COS, RIVAL_AICC};
pub use nuisance::{Inconsistency, INCONSISTENT_SIGMA};
pub use report::{discrepancy, to_markdown, Discrepancy};
pub use stage::SCREEN_MARGIN;

/// Settings of a diagnosis.
#[derive(Clone, Debug)]
pub struct Options {
    /// Seeds every candidate is simulated with, at first; more are added (the next ones in
    /// order) until the Monte Carlo error is at most `mc_fraction` of every item's other
    /// uncertainty, up to `max_seeds`.
    pub seeds: Vec<u32>,
    pub mc_fraction: f64,
    pub max_seeds: usize,
    /// A candidate must lower QAICc by at least this much to be ranked, refined and pooled.
    pub min_aicc_gain: f64,
    /// Grid points of the coarse scan before the golden-section refinement.
    pub grid: usize,
    /// Golden-section iterations.
    pub refine: usize,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            seeds: (0..8).collect(),
            mc_fraction: 1.0 / 3.0,
            max_seeds: 24,
            min_aicc_gain: 4.0,
            grid: 7,
            refine: 10,
        }
    }
}

/// A fitted candidate.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Fit {
    pub candidate: String,
    pub stage: Stage,
    #[serde(flatten)]
    pub applied: Applied,
    /// The generalised least-squares misfit Q = r' V^-1 r of the stage's items before and after
    /// (the names keep the file format: `chi2_*`), and the number of items.
    pub chi2_before: f64,
    pub chi2_after: f64,
    pub items: usize,
    pub k: usize,
    /// QAICc(baseline) - QAICc(fit), misfits divided by the stage's overdispersion: positive is
    /// better; the scale of the ranking, families and rivals.
    pub aicc_gain: f64,
    /// The fall's p-value (chi-square of the candidate's response rank, after the stage's
    /// overdispersion) and the stage's critical p: named where p <= critical p.
    pub p_value: f64,
    pub critical_p: f64,
    pub span_rank: usize,
    /// 95% Wald intervals per fitted parameter (generalised least squares).
    pub interval: BTreeMap<String, [f64; 2]>,
    /// The fitted parameters in the order of `covariance`.
    pub free: Vec<String>,
    /// The covariance of the fitted parameters in their search scale
    /// ([`crate::scenario::effects::Param::to_unit`]: 0 to 1 over the bounds, log for scale
    /// factors), the distribution `run --calibration` draws from; empty where the items do not
    /// constrain the fit or no interval was computed.
    pub covariance: Vec<Vec<f64>>,
    /// 95% profile-likelihood intervals per fitted parameter (`intervals::profile_interval`).
    pub profile_interval: BTreeMap<String, [f64; 2]>,
    /// A second optimum of a multi-parameter fit that fits alike (its Q / c within 2 of the
    /// best's) elsewhere in the parameter space, with its Q; empty when there is none.
    pub alternative: BTreeMap<String, f64>,
    pub alternative_chi2: f64,
    /// Held-out headings whose misfit the fit (made without them) lowered, of those tried, and
    /// the total fall of the held-out misfits.
    pub loho_improved: usize,
    pub loho_tried: usize,
    pub loho_fall: f64,
    pub supported: bool,
    /// Whether the fit was refined after its grid; false: screened out, its grid could not
    /// reach support (see [`SCREEN_MARGIN`]), and its values are the grid's best point.
    pub refined: bool,
}

/// One stage's rule and gap, as judged.
#[derive(Clone, Debug, serde::Serialize)]
pub struct StageSummary {
    pub stage: Stage,
    pub items: usize,
    /// Q at the stage's start and end, the end's degrees of freedom, and whether the end is
    /// beyond what a correct model leaves (`naming::gap_significant`).
    pub misfit_before: f64,
    pub misfit_after: f64,
    pub dof_after: usize,
    pub gap_significant: bool,
    /// The overdispersion (1: not estimated) and its degrees of freedom.
    pub overdispersion: f64,
    pub overdispersion_dof: usize,
    /// The critical p of the stage's largest fall, and the candidates' response ranks.
    pub critical_p: f64,
    pub spans: BTreeMap<String, usize>,
    /// The smallest p of the stage's candidates each fitted alone from the stage's start, and
    /// its family-wise adjusted p under the rule's linear-Gaussian null (`naming::adjusted_p`;
    /// uniform on data with no effect where that null holds: the parametric bootstrap's check).
    pub smallest_p: f64,
    pub adjusted_p: f64,
    /// The shared errors in the stage's covariance.
    pub nuisance: Vec<String>,
}

/// The outcome of a diagnosis.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Diagnosis {
    /// `named`, `none`, `unexplained` or `inconsistent input`.
    pub verdict: String,
    pub effects: Vec<Fit>,
    /// Every candidate tried, per stage, best first.
    pub ranking: Vec<Fit>,
    /// Pairs of candidates whose signatures on the items are nearly parallel (|cos| > 0.95).
    pub confounded: Vec<(String, String, f64)>,
    /// Candidates that fit about equally with correlated signatures: named together.
    pub families: Vec<Family>,
    /// Candidates that fit as well as a named one but change the items differently (neither its
    /// family nor confounded with it): the items cannot choose between them.
    pub rivals: Vec<Rival>,
    /// Per candidate parameter and side, the smallest size the stage's items could name.
    pub detectability: Vec<Detectability>,
    /// Shared errors the residuals ask far more of than their stated uncertainty, in stages
    /// with a gap left.
    pub inconsistent: Vec<Inconsistency>,
    /// What each stage's residuals, after its names, ask of every shared error (each alone,
    /// its prior left out): e.g. the Hs factor each heading's runs would need.
    pub input_estimates: Vec<Inconsistency>,
    pub stages: Vec<StageSummary>,
    /// The family-wise false-naming rate and false-`unexplained` rate of the rule.
    pub family_alpha: f64,
    pub gap_alpha: f64,
    /// The seeds the diagnosis ran on (after the Monte Carlo rule) and the largest ratio of an
    /// item's Monte Carlo error to its other uncertainty with them.
    pub seeds: usize,
    pub monte_carlo_ratio: f64,
    /// The uncertainty file's facility floor: forces (N) and positions (m), model scale.
    pub facility_floor: [f64; 2],
    /// mean(z^2) of the per-item z, all items, before and after (the reported comparison).
    pub gap_before: f64,
    pub gap_after: f64,
    /// Per stage, Q / n before and after.
    pub gap_before_by_stage: BTreeMap<String, f64>,
    pub gap_after_by_stage: BTreeMap<String, f64>,
    /// Explanations that were not named, and why.
    pub partial: Vec<String>,
    /// Per quantity, what the named effects leave unexplained after the fit.
    pub discrepancy: Vec<Discrepancy>,
    pub before: Comparison,
    pub after: Comparison,
}

/// Items a stage is judged on.
fn stage_keep(stage: Stage) -> impl Fn(&Item) -> bool {
    move |it: &Item| match stage {
        Stage::Environment => Method::is_mooring(&it.method),
        Stage::Propulsion => Method::is_dp(&it.method) && it.quantity != Quantity::SdPosition,
        Stage::Control => Method::is_dp(&it.method) && it.quantity == Quantity::SdPosition,
    }
}

/// Run the workflow. `progress` is told what is being fitted.
pub fn diagnose(
    base: &Scenario,
    items: &[Item],
    unc: &Uncertainties,
    backend: &dyn Backend,
    opts: &Options,
    progress: &dyn Progress,
) -> Result<Diagnosis, CompareError> {
    diagnose_with(base, items, unc, backend, opts, &Memo::new(), progress)
}

/// The seeds the diagnosis runs on: `opts.seeds`, then the next ones until every item's Monte
/// Carlo error (sd / sqrt N) is at most `opts.mc_fraction` of its other uncertainty
/// (measurement, floor, one record), at most `opts.max_seeds`; and that ratio with them.
fn seeds_for(cmp: &Comparison, opts: &Options) -> (Vec<u32>, f64) {
    let n0 = opts.seeds.len().max(1);
    let ratio = |n: usize| -> f64 {
        cmp.items
            .iter()
            .map(|r| {
                let sd = r.u_monte_carlo * (n0 as f64).sqrt();
                let other = (r.u_measurement.powi(2) + r.u_record.powi(2)).sqrt().max(1e-300);
                sd / (n as f64).sqrt() / other
            })
            .fold(0.0, f64::max)
    };
    let mut n = n0;
    while ratio(n) > opts.mc_fraction && n < opts.max_seeds.max(n0) {
        n += 1;
    }
    let mut seeds = opts.seeds.clone();
    let mut next = seeds.iter().copied().max().map_or(0, |s| s + 1);
    while seeds.len() < n {
        seeds.push(next);
        next += 1;
    }
    (seeds, ratio(n))
}

/// [`diagnose`] with the realisations kept in `memo` (journaled to disk by the workflow, so an
/// interrupted diagnosis resumes). The result does not depend on what `memo` held before.
pub fn diagnose_with(
    base: &Scenario,
    items: &[Item],
    unc: &Uncertainties,
    backend: &dyn Backend,
    opts: &Options,
    memo: &Memo,
    progress: &dyn Progress,
) -> Result<Diagnosis, CompareError> {
    // Every candidate that leaves the waves alone simulates the same seas: transform them once.
    let _share = crate::model::synthesis::share_signals();
    let mut ev = likelihood::Evaluator {
        base,
        items,
        unc,
        backend,
        seeds: opts.seeds.clone(),
        memo,
        evaluations: Default::default(),
        progress,
        load_reference: Default::default(),
        frozen_scatter: Default::default(),
        stage: Default::default(),
    };
    let all: Vec<usize> = (0..items.len()).collect();
    let (seeds, monte_carlo_ratio) = seeds_for(&ev.run(&[], &all)?, opts);
    if seeds.len() > ev.seeds.len() {
        progress.message(&format!(
            "{} seeds: the Monte Carlo error at most {:.2} of each item's other uncertainty",
            seeds.len(),
            monte_carlo_ratio
        ));
    }
    ev.seeds = seeds;
    let moorings: Vec<usize> = (0..items.len())
        .filter(|&i| Method::is_mooring(&items[i].method))
        .collect();
    let before = ev.run(&[], &all)?;
    let active: Vec<Stage> = Stage::ALL
        .into_iter()
        .filter(|s| items.iter().any(stage_keep(*s)))
        .collect();
    let mut acc = Judged::default();
    for &stage in &active {
        let idx: Vec<usize> = all.iter().copied().filter(|&i| stage_keep(stage)(&items[i])).collect();
        if stage == Stage::Propulsion {
            ev.set_load_reference(&acc.fixed, &moorings)?;
        }
        judge_stage(&ev, stage, idx, active.len(), opts, &mut acc)?;
    }
    *ev.load_reference.borrow_mut() = None;
    *ev.stage.borrow_mut() = None;
    ev.frozen_scatter.borrow_mut().clear();
    ev.freeze(&all, &before);
    let after = ev.run(&acc.fixed, &all)?;
    let significant_left = acc.stages.iter().any(|s| s.gap_significant);
    let verdict = if significant_left && acc.inconsistent.iter().any(|i| i.explains_gap) {
        "inconsistent input"
    } else if significant_left {
        "unexplained"
    } else if acc.chosen.is_empty() {
        "none"
    } else {
        "named"
    };
    Ok(Diagnosis {
        verdict: verdict.to_string(),
        effects: acc.chosen,
        ranking: acc.ranking,
        confounded: acc.confounded,
        families: acc.families,
        rivals: acc.rivals,
        detectability: acc.detectability,
        inconsistent: acc.inconsistent,
        input_estimates: acc.input_estimates,
        stages: acc.stages,
        family_alpha: naming::FAMILY_ALPHA,
        gap_alpha: naming::GAP_ALPHA,
        seeds: ev.seeds.len(),
        monte_carlo_ratio,
        facility_floor: [unc.facility_force_n, unc.facility_position_m],
        gap_before: before.chi2,
        gap_after: after.chi2,
        gap_before_by_stage: acc.gap_before_by_stage,
        gap_after_by_stage: acc.gap_after_by_stage,
        partial: acc.partial,
        discrepancy: discrepancy(&after, items, base.to_full_scale),
        before,
        after,
    })
}

/// What the stages have judged so far: the named fits and their effects, and every finding.
#[derive(Default)]
struct Judged {
    chosen: Vec<Fit>,
    fixed: Vec<Applied>,
    ranking: Vec<Fit>,
    confounded: Vec<(String, String, f64)>,
    partial: Vec<String>,
    gap_before_by_stage: BTreeMap<String, f64>,
    gap_after_by_stage: BTreeMap<String, f64>,
    families: Vec<Family>,
    rivals: Vec<Rival>,
    detectability: Vec<Detectability>,
    inconsistent: Vec<Inconsistency>,
    input_estimates: Vec<Inconsistency>,
    stages: Vec<StageSummary>,
}

/// One stage on its items `idx` (of `stages` in the diagnosis): its covariance and rule from
/// its start, the ranking, detectability, greedy naming, families and rivals, and its gap
/// after, with the inputs judged where a gap is left; into `acc`.
fn judge_stage(
    ev: &likelihood::Evaluator,
    stage: Stage,
    idx: Vec<usize>,
    stages: usize,
    opts: &Options,
    acc: &mut Judged,
) -> Result<(), CompareError> {
    let n = idx.len();
    ev.frozen_scatter.borrow_mut().clear();
    let (start, start_seeds) = ev.run_seeds(&acc.fixed, &idx)?;
    ev.freeze(&idx, &start);
    let nuisance = nuisance::columns(ev, &idx, &acc.fixed, &start)?;
    let v = ev.stage_covariance(&idx, &start, &start_seeds, &nuisance);
    *ev.stage.borrow_mut() = Some(likelihood::StageCovariance::new(idx.clone(), v, nuisance));
    let e0 = ev.whiten(&idx, &start);
    let s0: f64 = e0.iter().map(|e| e * e).sum();
    acc.gap_before_by_stage.insert(stage.name().to_string(), s0 / n as f64);
    let rule = stage::calibrate_rule(ev, stage, &idx, &acc.fixed, &e0, stages, opts)?;
    let st = stage::StageFit {
        ev,
        stage,
        idx: idx.clone(),
        opts,
        rule,
    };
    let mut current = s0;
    let stage_fixed = acc.fixed.clone();
    let ranked = st.rank(&acc.fixed, &start, s0)?;
    acc.confounded
        .extend(families::confounded_pairs(&ranked.fits, &ranked.signatures, opts));
    acc.detectability.extend(st.detectability(&stage_fixed, &e0)?);
    st.greedy(
        &ranked.fits,
        &mut acc.fixed,
        &mut acc.chosen,
        &mut current,
        &mut acc.partial,
    )?;
    let stage_families = st.families(&ranked, &stage_fixed, &acc.chosen, &start)?;
    acc.rivals.extend(rivals(
        stage,
        &ranked.fits,
        &acc.chosen,
        &stage_families,
        &acc.confounded,
    ));
    acc.families.extend(stage_families);
    // The gap after is judged with the covariance of the fitted model (a named effect changes
    // the scatter of the records and the items' sensitivity to the inputs).
    if acc.chosen.iter().any(|f| f.stage == stage) {
        let (fitted, fitted_seeds) = ev.run_seeds(&acc.fixed, &idx)?;
        let nuisance = nuisance::columns(ev, &idx, &acc.fixed, &fitted)?;
        let v = ev.stage_covariance(&idx, &fitted, &fitted_seeds, &nuisance);
        *ev.stage.borrow_mut() = Some(likelihood::StageCovariance::new(idx.clone(), v, nuisance));
    }
    let end = ev.run(&acc.fixed, &idx)?;
    let s_end: f64 = ev.whiten(&idx, &end).iter().map(|e| e * e).sum();
    acc.gap_after_by_stage
        .insert(stage.name().to_string(), s_end / n as f64);
    let named: Vec<String> = acc
        .chosen
        .iter()
        .filter(|f| f.stage == stage)
        .map(|f| f.candidate.clone())
        .collect();
    let k_named: usize = acc.chosen.iter().filter(|f| f.stage == stage).map(|f| f.k).sum();
    let dof = n.saturating_sub(k_named);
    let significant = naming::gap_significant(s_end, dof, stages);
    let cov = ev.stage.borrow();
    let cov = cov.as_ref().expect("set above");
    let labels: Vec<String> = end
        .items
        .iter()
        .map(|r| format!("{} {} wind, {} seas, {}", r.method, r.wind, r.wave_heading, r.quantity))
        .collect();
    let r: Vec<f64> = end.items.iter().map(|r| r.error).collect();
    let u: Vec<f64> = end.items.iter().map(|r| r.u).collect();
    let estimates = nuisance::inconsistencies(stage, &cov.nuisance, &cov.v, &r, &labels, &u, dof, stages);
    if significant {
        acc.inconsistent
            .extend(estimates.iter().filter(|i| i.beyond_prior).cloned());
    }
    acc.input_estimates.extend(estimates);
    if significant {
        acc.partial.push(format!(
            "the {} stage's misfit is beyond what a correct model leaves{} (Q {:.1} on {dof} degrees of freedom, {n} items)",
            stage.name(),
            if named.is_empty() {
                String::new()
            } else {
                format!(" after {}", named.join(" + "))
            },
            s_end
        ));
    }
    let smallest_p = ranked.fits.iter().map(|f| f.p_value).fold(1.0, f64::min);
    acc.stages.push(StageSummary {
        stage,
        items: n,
        misfit_before: s0,
        misfit_after: s_end,
        dof_after: dof,
        gap_significant: significant,
        overdispersion: st.rule.scale.0,
        overdispersion_dof: st.rule.scale.1,
        critical_p: st.rule.critical_p,
        spans: st.rule.spans.iter().map(|(l, u)| (l.clone(), u.ncols())).collect(),
        smallest_p,
        adjusted_p: naming::adjusted_p(&st.rule.null, smallest_p),
        nuisance: cov.nuisance.names.clone(),
    });
    acc.ranking.extend(ranked.fits);
    Ok(())
}

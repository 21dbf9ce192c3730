//! One stage of the diagnosis: its rule (calibrated on its own items), the ranking of every
//! candidate fitted alone, and the greedy naming of at most two (docs/physics.md section 10).

use nalgebra::{DMatrix, DVector};

use crate::scenario::effects::{Applied, Stage};

use super::super::compare::{CompareError, Comparison};
use super::super::search;
use super::candidates::{applied, candidates, free_params, values_of, Candidate};
use super::families::{relative_change, Ranked};
use super::fit::{fit_values, grid_axes, grid_points, second_basin_window, with_misfit, with_residuals};
use super::intervals::{profile_interval, wald_intervals};
use super::likelihood::Evaluator;
use super::naming::{
    chi2_sf, critical_p, null_smallest_p, order_key, overdispersion, per_stage, qaicc_gain, span, FAMILY_ALPHA,
};
use super::{Fit, Options};

/// How far (QAICc units) below the ranking threshold, or below the best candidate's reach less
/// [`super::families::FAMILY_AICC`], a candidate's grid may be (by the parabolic estimate of what
/// refinement could still gain, [`search::Scan::attainable`]) and still be refined.
pub const SCREEN_MARGIN: f64 = 2.0;

/// A stage's calibrated rule: per candidate its whitened response span at the no-effect value,
/// the critical p of the stage's largest fall, and the stage's overdispersion.
pub(super) struct StageRule {
    pub spans: Vec<(String, DMatrix<f64>)>,
    pub critical_p: f64,
    /// The linear-Gaussian null draws of the smallest p, sorted (`naming::null_smallest_p`).
    pub null: Vec<f64>,
    /// (c, degrees of freedom it was estimated on; 0: not estimated, c = 1).
    pub scale: (f64, usize),
}

impl StageRule {
    pub fn rank_of(&self, label: &str) -> usize {
        self.spans
            .iter()
            .find(|s| s.0 == label)
            .map_or(1, |s| s.1.ncols().max(1))
    }

    /// The p-value of a fall `fall` in Q by candidate `label` (the fall over c, chi-square of
    /// the span's rank).
    pub fn p_value(&self, label: &str, fall: f64) -> f64 {
        chi2_sf(fall / self.scale.0, self.rank_of(label))
    }
}

/// One stage: its items, the rule and the options.
pub(super) struct StageFit<'e, 'a> {
    pub ev: &'e Evaluator<'a>,
    pub stage: Stage,
    pub idx: Vec<usize>,
    pub opts: &'e Options,
    pub rule: StageRule,
}

/// The whitened change of the stage's items from `e0` when candidate `c` is at search-scale
/// point `t` (on top of `fixed`).
fn response(
    ev: &Evaluator,
    c: &Candidate,
    fixed: &[Applied],
    idx: &[usize],
    e0: &[f64],
    t: &[f64],
) -> Result<DVector<f64>, CompareError> {
    let e = ev.residuals(&applied(c, &values_of(c, t), fixed), idx)?;
    Ok(DVector::from_iterator(e.len(), e.iter().zip(e0).map(|(a, b)| a - b)))
}

/// The whitened response span of candidate `c` at its no-effect value: per parameter the
/// central secant to the neighbouring grid points (already simulated by the scan), or, for a
/// candidate with a direction (a current, whose load vanishes with its speed), the changes at
/// the first grid step of its other parameters for each of the direction's grid points, the
/// directions kept above 10% of the largest singular value.
pub(super) fn response_span(
    ev: &Evaluator,
    c: &Candidate,
    fixed: &[Applied],
    idx: &[usize],
    e0: &[f64],
    opts: &Options,
) -> Result<DMatrix<f64>, CompareError> {
    let params = free_params(c);
    let t0: Vec<f64> = params.iter().map(|p| p.to_unit(p.neutral)).collect();
    let axes = grid_axes(c, opts);
    let step = 1.0 / (grid_points(c.free.len(), opts) - 1).max(1) as f64;
    let mut cols = Vec::new();
    if let Some(pj) = params.iter().position(|p| p.periodic) {
        let mut t = t0.clone();
        for j in (0..params.len()).filter(|&j| j != pj) {
            t[j] = if t0[j] + step <= 1.0 {
                t0[j] + step
            } else {
                t0[j] - step
            };
        }
        let points = axes[pj].points;
        for g in 0..points {
            t[pj] = g as f64 / points as f64;
            cols.push(response(ev, c, fixed, idx, e0, &t)?);
        }
        return Ok(span(&cols, 0.1));
    }
    for j in 0..params.len() {
        let (a, b) = ((t0[j] - step).max(0.0), (t0[j] + step).min(1.0));
        let at = |x: f64| {
            let mut t = t0.clone();
            t[j] = x;
            response(ev, c, fixed, idx, e0, &t)
        };
        cols.push((at(b)? - at(a)?) / (b - a));
    }
    Ok(span(&cols, 1e-6))
}

/// The rule of a stage on the items `idx` from the start's whitened residuals `e0`: every
/// candidate's span, the stage's overdispersion from the global linear model, and the
/// critical p at the stage's share of [`FAMILY_ALPHA`] (`stages` stages in the diagnosis).
pub(super) fn calibrate_rule(
    ev: &Evaluator,
    stage: Stage,
    idx: &[usize],
    fixed: &[Applied],
    e0: &[f64],
    stages: usize,
    opts: &Options,
) -> Result<StageRule, CompareError> {
    let mut spans = Vec::new();
    for c in candidates(stage) {
        ev.progress.message(&format!(
            "{} stage: response of {} for the rule",
            stage.name(),
            c.label()
        ));
        spans.push((c.label(), response_span(ev, &c, fixed, idx, e0, opts)?));
    }
    let columns: Vec<DVector<f64>> = spans
        .iter()
        .flat_map(|(_, u)| (0..u.ncols()).map(move |j| u.column(j).clone_owned()))
        .collect();
    let union = if columns.is_empty() {
        DMatrix::zeros(idx.len(), 0)
    } else {
        DMatrix::from_columns(&columns)
    };
    let scale = overdispersion(e0, &union);
    let alpha = per_stage(FAMILY_ALPHA, stages);
    let mats: Vec<DMatrix<f64>> = spans.iter().map(|s| s.1.clone()).collect();
    // The rule's draws are seeded by the stage alone: the same thresholds every run.
    let null = null_smallest_p(&mats, 0x5eed_0000 + stage as u64);
    Ok(StageRule {
        spans,
        critical_p: critical_p(&null, alpha),
        null,
        scale,
    })
}

impl StageFit<'_, '_> {
    fn n(&self) -> usize {
        self.idx.len()
    }

    fn gain(&self, s0: f64, k0: usize, s1: f64, k1: usize) -> f64 {
        qaicc_gain(s0, k0, s1, k1, self.n(), self.rule.scale.0)
    }

    /// Fit every candidate of the stage alone on top of `fixed`, from the stage's start
    /// (`start`, misfit `s0`): the ranking, best first (near-ties keep the library's order), and
    /// each fit's signature (its change per item in units of u) and size (median relative change
    /// of the items, percent) for the confounding and family checks.
    pub fn rank(&self, fixed: &[Applied], start: &Comparison, s0: f64) -> Result<Ranked, CompareError> {
        let (ev, stage, idx, opts, n) = (self.ev, self.stage, &self.idx, self.opts, self.n());
        let mut fits: Vec<(usize, Fit)> = Vec::new();
        let mut signatures: Vec<(String, Vec<f64>)> = Vec::new();
        let mut sizes = Vec::new();
        // Every candidate's grid first; then only those that could reach support (or a family
        // of the best) are refined: the rest cannot, and keep their grid's best point.
        let cands = candidates(stage);
        let mut scans = Vec::new();
        for c in &cands {
            ev.progress.message(&format!(
                "{} stage: scanning {} ({} evaluations so far)",
                stage.name(),
                c.label(),
                ev.evaluations.get()
            ));
            scans.push(with_residuals(ev, c, fixed, idx, |r| {
                search::scan(r, &grid_axes(c, opts))
            })?);
        }
        let reach: Vec<f64> = scans
            .iter()
            .zip(&cands)
            .map(|(sc, c)| self.gain(s0, 0, sc.attainable(), c.free.len()))
            .collect();
        let best_reach = reach.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        for (ci, c) in cands.into_iter().enumerate() {
            let k = c.free.len();
            let floor = opts.min_aicc_gain - SCREEN_MARGIN;
            let refined = reach[ci] > floor
                || (best_reach > floor && reach[ci] > best_reach - super::families::FAMILY_AICC - SCREEN_MARGIN);
            let optima = if refined {
                ev.progress.message(&format!(
                    "{} stage: fitting {} ({} evaluations so far)",
                    stage.name(),
                    c.label(),
                    ev.evaluations.get()
                ));
                let alike = second_basin_window(&scans[ci], n);
                with_misfit(ev, &c, fixed, idx, |m| {
                    search::refine(m, &scans[ci], if k == 1 { 1 } else { 2 }, alike, 2, opts.refine)
                })?
                .into_iter()
                .map(|(t, v)| (values_of(&c, &t), v))
                .collect()
            } else {
                let b = scans[ci].local_minima()[0];
                vec![(values_of(&c, &scans[ci].point(b)), scans[ci].values[b])]
            };
            let (x, s) = optima[0].clone();
            let gain = self.gain(s0, 0, s, k);
            let od = self.rule.scale.0;
            let (alternative, alternative_chi2) = match optima.get(1) {
                // Only for a candidate that helps, and an optimum that is an effect at all.
                Some((x2, s2))
                    if (s2 - s) / od < 2.0
                        && gain > opts.min_aicc_gain
                        && self.gain(s0, 0, *s2, k) > opts.min_aicc_gain =>
                {
                    (
                        c.free.iter().map(|p| p.to_string()).zip(x2.iter().copied()).collect(),
                        *s2,
                    )
                }
                _ => (Default::default(), f64::NAN),
            };
            let app = applied(&c, &x, fixed).pop().unwrap();
            let fitted = ev.run(&applied(&c, &x, fixed), idx)?;
            signatures.push((
                c.label(),
                fitted
                    .items
                    .iter()
                    .zip(&start.items)
                    .map(|(a, b)| (a.simulated - b.simulated) / a.u)
                    .collect(),
            ));
            sizes.push((c.label(), relative_change(start, &fitted)));
            fits.push((
                ci,
                Fit {
                    candidate: c.label(),
                    stage,
                    applied: app,
                    chi2_before: s0,
                    chi2_after: s,
                    items: n,
                    k,
                    aicc_gain: gain,
                    p_value: self.rule.p_value(&c.label(), s0 - s),
                    critical_p: self.rule.critical_p,
                    span_rank: self.rule.rank_of(&c.label()),
                    interval: Default::default(),
                    free: c.free.iter().map(|p| p.to_string()).collect(),
                    covariance: Vec::new(),
                    profile_interval: Default::default(),
                    alternative,
                    alternative_chi2,
                    loho_improved: 0,
                    loho_tried: 0,
                    loho_fall: f64::NAN,
                    supported: false,
                    refined,
                },
            ));
        }
        fits.sort_by_key(|(ci, f)| order_key(f.aicc_gain, *ci));
        Ok(Ranked {
            fits: fits.into_iter().map(|(_, f)| f).collect(),
            signatures,
            sizes,
        })
    }

    /// Leave one heading out: refit from scratch (grid and refinement) without each heading and
    /// judge the fit on the heading left out; recorded in `fit`: the headings whose own misfit
    /// fell, and the total fall of the held-out misfits.
    fn leave_one_heading_out(&self, c: &Candidate, fixed: &[Applied], fit: &mut Fit) -> Result<(), CompareError> {
        let (ev, stage, idx, opts, items) = (self.ev, self.stage, &self.idx, self.opts, self.ev.items);
        let headings: Vec<String> = {
            let mut h: Vec<String> = idx.iter().map(|&i| items[i].wave_heading.clone()).collect();
            h.sort();
            h.dedup();
            h
        };
        fit.loho_fall = 0.0;
        if headings.len() > 1 {
            for h in &headings {
                let train: Vec<usize> = idx.iter().copied().filter(|&i| &items[i].wave_heading != h).collect();
                let test: Vec<usize> = idx.iter().copied().filter(|&i| &items[i].wave_heading == h).collect();
                ev.progress
                    .message(&format!("{} stage: leave out {h} for {}", stage.name(), c.label()));
                let (xh, _) = fit_values(ev, c, fixed, &train, opts)?;
                let before_h = ev.misfit(fixed, &test)?;
                let after_h = ev.misfit(&applied(c, &xh, fixed), &test)?;
                fit.loho_tried += 1;
                fit.loho_fall += before_h - after_h;
                if after_h < before_h {
                    fit.loho_improved += 1;
                }
            }
        }
        Ok(())
    }

    /// Whether a fit is named: its fall passes the stage's calibrated critical p, and its
    /// intervals (Wald and profile) exclude the no-effect value. A fit that is not is listed in
    /// `partial` and loses its support.
    #[allow(clippy::too_many_arguments)]
    fn distinct(
        &self,
        c: &Candidate,
        fixed: &[Applied],
        x: &[f64],
        s: f64,
        fit: &mut Fit,
        partial: &mut Vec<String>,
    ) -> Result<bool, CompareError> {
        let (ev, stage, idx) = (self.ev, self.stage, &self.idx);
        fit.p_value = self.rule.p_value(&c.label(), fit.chi2_before - s);
        if fit.p_value > self.rule.critical_p {
            partial.push(format!(
                "{} lowers the {} misfit by {:.1} (p = {:.2e}) but not beyond what the largest fall of the stage's {} \
                 candidates reaches on data with no effect (critical p {:.2e}, family-wise {:.0}% over the stages)",
                fit.candidate,
                stage.name(),
                fit.chi2_before - s,
                fit.p_value,
                self.rule.spans.len(),
                self.rule.critical_p,
                100.0 * FAMILY_ALPHA
            ));
            return Ok(false);
        }
        ev.progress
            .message(&format!("{} stage: intervals of {}", stage.name(), c.label()));
        let wald = wald_intervals(ev, c, fixed, idx, x, self.rule.scale)?;
        for (p, iv) in c.free.iter().zip(&wald.intervals) {
            fit.interval.insert(p.to_string(), *iv);
        }
        fit.covariance = wald.covariance.clone();
        for (j, p) in c.free.iter().enumerate() {
            let iv = profile_interval(ev, c, fixed, idx, x, s, &wald, self.rule.scale, j)?;
            fit.profile_interval.insert(p.to_string(), iv);
        }
        // An effect whose every interval holds its no-effect value is not told apart from its
        // absence: never a name without support.
        let distinct = c.free.iter().any(|p| {
            let q = c.effect.params.iter().find(|q| q.name == *p).unwrap();
            let excludes = |iv: &[f64; 2]| !q.interval_holds(*iv, q.neutral);
            excludes(&fit.interval[*p]) && fit.profile_interval.get(*p).is_none_or(excludes)
        });
        if !distinct {
            partial.push(format!(
                "{} lowers the {} gap but its 95% interval holds the no-effect value ({})",
                fit.candidate,
                stage.name(),
                fit.interval
                    .iter()
                    .map(|(k, [a, b])| match fit.profile_interval.get(k) {
                        Some([pa, pb]) => format!("{k} {a:.3} to {b:.3}, profile {pa:.3} to {pb:.3}"),
                        None => format!("{k} {a:.3} to {b:.3}"),
                    })
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
            return Ok(false);
        }
        Ok(true)
    }

    /// The QAICc gain candidate `c` could reach on top of `fixed` (misfit `current` with
    /// `k_before` parameters) if the items responded linearly along its signature: the whitened
    /// residuals' least squares along its response span. Where this cannot reach the ranking
    /// threshold the refit is not tried.
    fn reach_on_top(
        &self,
        c: &Candidate,
        fixed: &[Applied],
        current: f64,
        k_before: usize,
    ) -> Result<f64, CompareError> {
        let Some((_, u)) = self.rule.spans.iter().find(|(l, _)| *l == c.label()) else {
            return Ok(f64::INFINITY);
        };
        if c.free.len() > 1 || u.ncols() == 0 {
            // Several parameters may turn on top: always refitted.
            return Ok(f64::INFINITY);
        }
        let e = DVector::from_vec(self.ev.residuals(fixed, &self.idx)?);
        let fall = (u.transpose() * &e).norm_squared();
        Ok(self.gain(current, k_before, (current - fall).max(0.0), k_before + c.free.len()))
    }

    /// Greedy: the best supported candidate of the ranking `fits`, then at most one more
    /// refitted on top of it. A candidate that fails the leave-one-heading-out check or the
    /// naming test is listed in `partial` and the next one is tried. The named fits go to
    /// `chosen` and their effects to `fixed`; `current` is the stage's misfit Q.
    pub fn greedy(
        &self,
        fits: &[Fit],
        fixed: &mut Vec<Applied>,
        chosen: &mut Vec<Fit>,
        current: &mut f64,
        partial: &mut Vec<String>,
    ) -> Result<(), CompareError> {
        let (ev, stage, idx, opts) = (self.ev, self.stage, &self.idx, self.opts);
        let cands = candidates(stage);
        for round in 0..2 {
            let mut pool: Vec<(usize, Vec<f64>, f64, f64)> = Vec::new();
            let k_before = chosen.iter().filter(|f| f.stage == stage).map(|f| f.k).sum::<usize>();
            for (ci, c) in cands.iter().enumerate() {
                // One variant per effect (e.g. not drift_scale(value) on top of drift_scale(surge,sway)).
                if chosen.iter().any(|f| f.applied.name == c.effect.name) {
                    continue;
                }
                let (x, s) = if round == 0 {
                    let f = fits.iter().find(|f| f.candidate == c.label()).unwrap();
                    (
                        c.free.iter().map(|p| f.applied.parameters[*p]).collect::<Vec<_>>(),
                        f.chi2_after,
                    )
                } else {
                    if !fits
                        .iter()
                        .any(|f| f.candidate == c.label() && f.aicc_gain > opts.min_aicc_gain)
                    {
                        continue;
                    }
                    if self.reach_on_top(c, fixed, *current, k_before)? < opts.min_aicc_gain - SCREEN_MARGIN {
                        continue;
                    }
                    ev.progress
                        .message(&format!("{} stage: refitting {} on top", stage.name(), c.label()));
                    fit_values(ev, c, fixed, idx, opts)?
                };
                let gain = self.gain(*current, k_before, s, k_before + c.free.len());
                if gain > opts.min_aicc_gain {
                    pool.push((ci, x, s, gain));
                }
            }
            pool.sort_by_key(|p| order_key(p.3, p.0));
            let mut picked = false;
            for (ci, x, s, gain) in pool {
                let c = &cands[ci];
                let mut fit = fits.iter().find(|f| f.candidate == c.label()).unwrap().clone();
                fit.applied = applied(c, &x, fixed).pop().unwrap();
                fit.chi2_before = *current;
                fit.chi2_after = s;
                fit.aicc_gain = gain;
                if !self.distinct(c, fixed, &x, s, &mut fit, partial)? {
                    continue;
                }
                self.leave_one_heading_out(c, fixed, &mut fit)?;
                fit.supported = fit.loho_tried == 0 || (fit.loho_fall > 0.0 && 2 * fit.loho_improved >= fit.loho_tried);
                if !fit.supported {
                    partial.push(format!(
                        "{} lowers the {} gap but fails the leave-one-heading-out check ({} of {} held-out headings \
                         improved, their misfit fell by {:.1} in all)",
                        fit.candidate,
                        stage.name(),
                        fit.loho_improved,
                        fit.loho_tried,
                        fit.loho_fall
                    ));
                    continue;
                }
                *current = s;
                fixed.push(fit.applied.clone());
                chosen.push(fit);
                picked = true;
                break;
            }
            if !picked {
                break;
            }
        }
        Ok(())
    }
}

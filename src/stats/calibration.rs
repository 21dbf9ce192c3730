//! The calibration's uncertainty in a run's statistics (docs/physics.md section 14): for a scenario
//! built by `scenario::calibration::Calibration::scenario` (the point values as draw 0, then draws
//! 1..=n of the fitted effects on the same seeds), each statistic of each case at the point values
//! with its sampling interval, its spread over the draws, and the interval of sampling and
//! calibration together; with a model discrepancy, the predictive interval too.
//!
//! The calibration's standard deviation of a statistic S is the sample SD of S over the draws
//! (common seeds make the sea's part of S nearly the same in every draw, so the spread is the
//! parameters'); it does not shrink with more seeds. Each side of the sampling interval is widened
//! in quadrature: lo = S0 - sqrt((S0 - lo_s)^2 + (1.96 sd_cal)^2 [+ (1.96 sd_d)^2]), so the
//! interval is never narrower than the sampling one and equals it when the draws do not move S.

use crate::scenario::calibration::{draw_of, MetricDiscrepancy};
use crate::scenario::{CaseLabels, Scenario};
use crate::stats::summary::{CaseSummary, Summary};

/// One statistic of one case, with and without the calibration's uncertainty.
#[derive(Clone, Debug, serde::Serialize, PartialEq)]
pub struct CalibratedStat {
    /// The case at the point values (its index in the scenario) and its labels.
    pub case: usize,
    pub labels: CaseLabels,
    pub stat: String,
    pub unit: String,
    /// At the point values, with its 95% sampling interval.
    pub point: f64,
    pub sampling: [f64; 2],
    /// The statistic under each draw (same seeds), their mean and SD.
    pub draws: Vec<f64>,
    pub draws_mean: f64,
    pub calibration_sd: f64,
    /// 95%: sampling and calibration together.
    pub combined: [f64; 2],
    /// The model discrepancy's SD (campaign units) where the diagnosis measured one for this
    /// statistic, and the predictive interval with it.
    pub discrepancy_sd: Option<f64>,
    pub predictive: [f64; 2],
}

/// The statistics of a case with their 95% sampling intervals: every summary metric (mean over
/// seeds, Student-t), the watch circle's mean radius, and its Gumbel MPM and P90 (bootstrap).
fn statistics(c: &CaseSummary) -> Vec<(String, String, f64, [f64; 2])> {
    let mut v: Vec<(String, String, f64, [f64; 2])> = c
        .metrics
        .iter()
        .map(|m| {
            (
                m.name.clone(),
                m.unit.clone(),
                m.mean,
                [m.mean - m.ci95, m.mean + m.ci95],
            )
        })
        .collect();
    let w = &c.watch_circle;
    v.push((
        "radius_max_mean_m".into(),
        "m".into(),
        w.mean_m,
        [w.mean_m - w.mean_ci95_m, w.mean_m + w.mean_ci95_m],
    ));
    let e = &c.extremes;
    v.push(("radius_max_mpm_m".into(), "m".into(), e.mpm_m, e.mpm_ci95_m));
    v.push(("radius_max_p90_m".into(), "m".into(), e.p90_m, e.p90_ci95_m));
    v
}

/// Sample SD of the draws (|S1 - S0| for one draw).
fn spread(point: f64, draws: &[f64]) -> f64 {
    match draws.len() {
        0 => 0.0,
        1 => (draws[0] - point).abs(),
        _ if draws.iter().all(|&x| x == draws[0]) => 0.0,
        n => {
            let m = draws.iter().sum::<f64>() / n as f64;
            (draws.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        }
    }
}

/// Widen `[lo, hi]` about `x` by the SDs `extra` in quadrature (95%: 1.96 each).
fn widened(x: f64, [lo, hi]: [f64; 2], extra: &[f64]) -> [f64; 2] {
    let add: f64 = extra.iter().map(|s| (1.96 * s).powi(2)).sum();
    if add == 0.0 {
        return [lo, hi];
    }
    [x - ((x - lo).powi(2) + add).sqrt(), x + ((hi - x).powi(2) + add).sqrt()]
}

/// Whether `scenario` carries calibration draws.
pub fn is_calibrated(scenario: &Scenario) -> bool {
    scenario.cases.iter().any(|c| draw_of(&c.params).is_some())
}

/// The calibrated statistics of every case at the point values, in case order; empty for a
/// scenario without draws. `discrepancy` is stated at full scale and converted to the scenario's.
pub fn table(scenario: &Scenario, summary: &Summary, discrepancy: &[MetricDiscrepancy]) -> Vec<CalibratedStat> {
    let point_cases = scenario.cases.iter().filter(|c| draw_of(&c.params) == Some(0)).count();
    if point_cases == 0 {
        return Vec::new();
    }
    let to_campaign = scenario.to_full_scale.inverse();
    let by_case = |i: usize| summary.cases.iter().find(|c| c.case == i);
    let mut out = Vec::new();
    for c in 0..point_cases {
        let Some(s0) = by_case(c) else { continue };
        // Draw j of case c is case j * point_cases + c (Calibration::scenario's order).
        let copies: Vec<&CaseSummary> = (1..)
            .map(|j| j * point_cases + c)
            .take_while(|&i| i < scenario.cases.len())
            .filter(|&i| draw_of(&scenario.cases[i].params).is_some() && scenario.cases[i].labels == s0.labels)
            .filter_map(by_case)
            .collect();
        let per_draw: Vec<Vec<(String, String, f64, [f64; 2])>> = copies.iter().map(|d| statistics(d)).collect();
        for (k, (stat, unit, point, sampling)) in statistics(s0).into_iter().enumerate() {
            let draws: Vec<f64> = per_draw.iter().filter_map(|d| d.get(k).map(|s| s.2)).collect();
            let sd = spread(point, &draws);
            let disc = discrepancy.iter().find(|d| d.metric == stat).map(|d| {
                if d.force {
                    to_campaign.force(d.sd_full_scale)
                } else {
                    to_campaign.length(d.sd_full_scale)
                }
            });
            out.push(CalibratedStat {
                case: c,
                labels: s0.labels.clone(),
                unit,
                point,
                sampling,
                draws_mean: if draws.is_empty() {
                    point
                } else {
                    draws.iter().sum::<f64>() / draws.len() as f64
                },
                calibration_sd: sd,
                combined: widened(point, sampling, &[sd]),
                predictive: widened(point, sampling, &[sd, disc.unwrap_or(0.0)]),
                discrepancy_sd: disc,
                draws,
                stat,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn widening_is_in_quadrature_and_never_narrows() {
        assert_eq!(widened(1.0, [0.5, 2.0], &[0.0]), [0.5, 2.0]);
        let w = widened(1.0, [0.7, 1.4], &[0.2]);
        let s = 1.96 * 0.2;
        assert!((w[0] - (1.0 - (0.09f64 + s * s).sqrt())).abs() < 1e-12);
        assert!((w[1] - (1.0 + (0.16f64 + s * s).sqrt())).abs() < 1e-12);
        assert!(w[0] < 0.7 && w[1] > 1.4);
    }

    #[test]
    fn spread_is_the_sample_sd_of_the_draws() {
        assert_eq!(spread(3.0, &[]), 0.0);
        assert_eq!(spread(3.0, &[3.5]), 0.5);
        assert!((spread(0.0, &[1.0, 2.0, 3.0]) - 1.0).abs() < 1e-12);
    }
}

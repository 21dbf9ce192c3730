//! A calibration with its uncertainty (docs/physics.md section 14): the effects a diagnosis named,
//! each with the covariance of its fitted parameters, and the scenario that carries that
//! uncertainty into a run: the point values (draw 0) and `n` Latin-hypercube draws from the
//! fitted distribution, every draw on the same wave seeds.
//!
//! The draws are an outer (epistemic) loop around the seas (the aleatory inner loop): the vessel
//! has one true value of each parameter, so a draw is shared by every seed of its copy of the
//! cases, and the spread of a statistic over the draws is the calibration's contribution to its
//! uncertainty, which does not average out with more seeds (two-loop sampling: Helton & Johnson
//! 2011, Reliab. Eng. Syst. Saf. 96; Latin hypercube: McKay, Beckman & Conover 1979).

use nalgebra::{DMatrix, SymmetricEigen};
use statrs::distribution::{ContinuousCDF, Normal};

use super::effects::{apply_all, Applied};
use super::Scenario;
use crate::rng::{latin_hypercube, Stream};

/// The case parameter that numbers the calibration draws: 0 the point values, 1.. the draws.
pub const DRAW_PARAM: &str = "calibration_draw";

/// A named effect at its fitted values, with the covariance of its fitted parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct CalibratedEffect {
    /// The point values (every parameter of the effect).
    pub point: Applied,
    /// The fitted parameters, in the order of `covariance`.
    pub free: Vec<String>,
    /// Covariance in the parameters' search scale (`Param::to_unit`: 0 to 1 over the bounds, log
    /// for scale factors), free x free; zeros for no spread.
    pub covariance: Vec<Vec<f64>>,
}

/// What the named effects leave unexplained for one summary metric: a standard deviation at
/// full scale (N or m), added in quadrature to that metric's predictive interval.
#[derive(Clone, Debug, PartialEq)]
pub struct MetricDiscrepancy {
    /// The summary metric (`mean_fx_n`, `sd_position_m`, ...).
    pub metric: String,
    pub sd_full_scale: f64,
    /// A force (Froude L^3 r) or a length (L).
    pub force: bool,
}

/// The calibration of a run: effects with their spread, and the model discrepancy.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// Where it came from (the diagnosis file), for the outputs.
    pub source: String,
    pub effects: Vec<CalibratedEffect>,
    pub discrepancy: Vec<MetricDiscrepancy>,
}

impl Calibration {
    /// The effects at their point values.
    pub fn point(&self) -> Vec<Applied> {
        self.effects.iter().map(|e| e.point.clone()).collect()
    }

    /// The number of fitted parameters over all effects.
    pub fn dimensions(&self) -> usize {
        self.effects.iter().map(|e| e.free.len()).sum()
    }

    /// `n` draws of the effects: a Latin hypercube in the unit cube of every fitted parameter
    /// (keyed to `seed`, [`Stream::Calibration`]), mapped to standard normal quantiles and through
    /// each effect's covariance square root (V sqrt(max(lambda, 0)) of its eigendecomposition,
    /// so a zero or singular covariance is allowed), in the search scale, then to values clamped
    /// to the bounds. A parameter the draw does not move keeps its point value exactly. Effects
    /// are independent of each other (the diagnosis fits them one at a time).
    pub fn draws(&self, n: usize, seed: u64) -> Vec<Vec<Applied>> {
        let cube = latin_hypercube(n, self.dimensions(), seed, Stream::Calibration);
        let normal = Normal::standard();
        let roots: Vec<DMatrix<f64>> = self.effects.iter().map(|e| sqrt_psd(&e.covariance)).collect();
        cube.iter()
            .map(|u| {
                let z: Vec<f64> = u.iter().map(|&p| normal.inverse_cdf(p)).collect();
                let mut at = 0;
                self.effects
                    .iter()
                    .zip(&roots)
                    .map(|(e, root)| {
                        let k = e.free.len();
                        let dz = &z[at..at + k];
                        at += k;
                        let mut a = e.point.clone();
                        let lib = e.point.effect();
                        for (i, name) in e.free.iter().enumerate() {
                            let shift: f64 = (0..k).map(|j| root[(i, j)] * dz[j]).sum();
                            if shift == 0.0 {
                                continue;
                            }
                            let p = lib.params.iter().find(|p| p.name == name).expect("checked on load");
                            let x = a.parameters[name.as_str()];
                            a.parameters.insert(name.clone(), p.from_unit(p.to_unit(x) + shift));
                        }
                        a
                    })
                    .collect()
            })
            .collect()
    }

    /// `base` with the point values (cases tagged `calibration_draw` 0) followed by `n` copies,
    /// one per draw (tagged 1..=n), each on the same seeds: (n + 1) x the cases, in that order.
    pub fn scenario(&self, base: &Scenario, n: usize) -> Scenario {
        let point = apply_all(base, &self.point()).tagged(DRAW_PARAM, 0.0);
        self.draws(n, base.settings.campaign_seed)
            .iter()
            .enumerate()
            .fold(point, |s, (j, d)| {
                s.merged_with(&apply_all(base, d).tagged(DRAW_PARAM, (j + 1) as f64))
            })
    }
}

/// A square root R of a symmetric positive semi-definite matrix (R R' = C), negative
/// eigenvalues (round-off) set to zero.
fn sqrt_psd(c: &[Vec<f64>]) -> DMatrix<f64> {
    let k = c.len();
    if k == 0 || c.iter().flatten().all(|&v| v == 0.0) {
        return DMatrix::zeros(k, k);
    }
    let m = DMatrix::from_fn(k, k, |i, j| 0.5 * (c[i][j] + c[j][i]));
    let eig = SymmetricEigen::new(m);
    let s = DMatrix::from_diagonal(&eig.eigenvalues.map(|l| l.max(0.0).sqrt()));
    &eig.eigenvectors * s
}

/// The draw number of a case (its [`DRAW_PARAM`]), if it has one.
pub fn draw_of(params: &[(String, f64)]) -> Option<usize> {
    params.iter().find(|(n, _)| n == DRAW_PARAM).map(|(_, v)| *v as usize)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn thrust(value: f64, var: f64) -> Calibration {
        Calibration {
            source: "test".into(),
            effects: vec![CalibratedEffect {
                point: Applied::new("thrust_efficiency", &[("value", value)]).unwrap(),
                free: vec!["value".into()],
                covariance: vec![vec![var]],
            }],
            discrepancy: Vec::new(),
        }
    }

    #[test]
    fn zero_spread_draws_are_the_point_values_exactly() {
        let c = thrust(0.933, 0.0);
        for d in c.draws(8, 7) {
            assert_eq!(d, c.point());
        }
    }

    #[test]
    fn draws_follow_the_stated_distribution() {
        // Search-scale sd 0.02 about the point: the draws' sd in that scale is 0.02 (the LHS
        // strata of 400 draws pin it within a few percent) and their mean the point's.
        let (value, sd) = (0.9, 0.02);
        let c = thrust(value, sd * sd);
        let p = c.effects[0].point.effect().params[0];
        let t: Vec<f64> = c
            .draws(400, 11)
            .iter()
            .map(|d| p.to_unit(d[0].parameters["value"]))
            .collect();
        let mean = t.iter().sum::<f64>() / t.len() as f64;
        let var = t.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (t.len() - 1) as f64;
        assert!((mean - p.to_unit(value)).abs() < 0.002, "{mean}");
        assert!((var.sqrt() / sd - 1.0).abs() < 0.05, "{}", var.sqrt());
    }

    #[test]
    fn correlated_parameters_keep_their_correlation() {
        let cov = vec![vec![0.01, 0.008], vec![0.008, 0.01]];
        let c = Calibration {
            source: "test".into(),
            effects: vec![CalibratedEffect {
                point: Applied::new("drift_scale", &[("surge", 1.0), ("sway", 1.0)]).unwrap(),
                free: vec!["surge".into(), "sway".into()],
                covariance: cov,
            }],
            discrepancy: Vec::new(),
        };
        let e = c.effects[0].point.effect();
        let unit = |d: &Vec<Applied>, n: &str| {
            e.params
                .iter()
                .find(|p| p.name == n)
                .unwrap()
                .to_unit(d[0].parameters[n])
        };
        let draws = c.draws(500, 3);
        let (a, b): (Vec<f64>, Vec<f64>) = draws.iter().map(|d| (unit(d, "surge"), unit(d, "sway"))).unzip();
        let m = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let (ma, mb) = (m(&a), m(&b));
        let cab = a.iter().zip(&b).map(|(x, y)| (x - ma) * (y - mb)).sum::<f64>();
        let caa = a.iter().map(|x| (x - ma).powi(2)).sum::<f64>();
        let cbb = b.iter().map(|y| (y - mb).powi(2)).sum::<f64>();
        let rho = cab / (caa * cbb).sqrt();
        assert!((rho - 0.8).abs() < 0.05, "{rho}");
    }
}

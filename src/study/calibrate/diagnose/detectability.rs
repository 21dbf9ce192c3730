//! Detectability: per candidate parameter and side, the smallest size the stage's items could
//! name, from the same calibrated test that names (docs/physics.md section 10,
//! "Detectability"): the noncentrality lambda = |U'd|^2 / c of the whitened change d it makes
//! (U the candidate's response span, c the stage's overdispersion, the shared errors in the
//! covariance), and the power P(chi2_r(lambda) > q*) of the critical fall q* at the stage's
//! critical p; the limit is where the power reaches [`POWER`].

use nalgebra::DVector;

use crate::scenario::effects::{Applied, Stage};

use super::super::compare::CompareError;
use super::candidates::{applied, candidates, neutral_values, Candidate};
use super::fit::grid_points;
use super::naming::{chi2_isf, ncx2_sf, POWER};
use super::stage::StageFit;
use super::Options;

/// The smallest size of one candidate parameter the stage's items could name with 80% power,
/// searched from the no-effect value toward `toward` (one row per side of the no-effect value).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Detectability {
    pub stage: Stage,
    pub candidate: String,
    pub parameter: String,
    pub neutral: f64,
    pub toward: f64,
    /// None: not detectable anywhere between the no-effect value and `toward`.
    pub smallest: Option<f64>,
    pub unit: String,
}

/// The points (fraction of the way from no effect to the bound `far`, search-scale t) where
/// the detectability of a parameter is evaluated: for a one-parameter candidate the points of
/// its ranking grid on that side (already simulated: the memo serves them), else 5, 15, 40 and
/// 100% of the way.
fn steps(c: &Candidate, t0: f64, far: f64, opts: &Options) -> Vec<(f64, f64)> {
    if c.free.len() == 1 && (far - t0).abs() > 1e-12 {
        let g = grid_points(1, opts);
        let h = 1.0 / (g - 1).max(1) as f64;
        let mut steps: Vec<(f64, f64)> = (0..g)
            .map(|i| i as f64 * h)
            .map(|t| ((t - t0) / (far - t0), t))
            .filter(|&(f, _)| f > 1e-9 && f <= 1.0 + 1e-9)
            .collect();
        steps.sort_by(|a, b| a.0.total_cmp(&b.0));
        if !steps.is_empty() {
            return steps;
        }
    }
    [0.05, 0.15, 0.4, 1.0]
        .iter()
        .map(|&f| (f, t0 + f * (far - t0)))
        .collect()
}

/// The noncentrality at which the test of rank `r` at critical fall `q` has [`POWER`]
/// (bisection; the power rises with lambda).
fn lambda_at_power(q: f64, r: usize) -> f64 {
    let (mut lo, mut hi) = (0.0, 1.0);
    while ncx2_sf(q, r, hi) < POWER {
        hi *= 2.0;
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if ncx2_sf(q, r, mid) < POWER {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

impl StageFit<'_, '_> {
    /// The detectability of every candidate parameter of the stage, both sides of its no-effect
    /// value (a side only where the range extends there), from the stage's start on top of
    /// `fixed` (whitened residuals `e0`).
    pub fn detectability(&self, fixed: &[Applied], e0: &[f64]) -> Result<Vec<Detectability>, CompareError> {
        let (ev, stage, idx) = (self.ev, self.stage, &self.idx);
        let mut out = Vec::new();
        let c_scale = self.rule.scale.0;
        let e0v = DVector::from_column_slice(e0);
        for c in candidates(stage) {
            let span = self.rule.spans.iter().find(|s| s.0 == c.label()).map(|s| s.1.clone());
            let r = span.as_ref().map_or(1, |u| u.ncols().max(1));
            let q = chi2_isf(self.rule.critical_p, r);
            let needed = lambda_at_power(q, r).sqrt();
            for name in &c.free {
                let p = c.effect.params.iter().find(|q| q.name == *name).unwrap();
                if p.periodic {
                    continue;
                }
                let t0 = p.to_unit(p.neutral);
                for far in [0.0, 1.0] {
                    if (far - t0).abs() < 1e-9 {
                        continue;
                    }
                    ev.progress.message(&format!(
                        "{} stage: detectability of {}.{name}",
                        stage.name(),
                        c.effect.name
                    ));
                    let j = c.free.iter().position(|q| q == name).unwrap();
                    let mut prev = (0.0, 0.0);
                    let mut smallest = None;
                    for (frac, t) in steps(&c, t0, far, self.opts) {
                        let mut values = neutral_values(&c);
                        values[j] = p.from_unit(t);
                        let e = DVector::from_vec(ev.residuals(&applied(&c, &values, fixed), idx)?);
                        let d = e - &e0v;
                        let along = match &span {
                            Some(u) if u.ncols() > 0 => (u.transpose() * &d).norm_squared(),
                            _ => d.norm_squared(),
                        };
                        let root = (along / c_scale).sqrt();
                        if root >= needed {
                            let w = (needed - prev.1) / (root - prev.1).max(1e-12);
                            let t_cross = t0 + (prev.0 + w * (frac - prev.0)) * (far - t0);
                            smallest = Some(p.from_unit(t_cross));
                            break;
                        }
                        prev = (frac, root);
                    }
                    out.push(Detectability {
                        stage,
                        candidate: c.label(),
                        parameter: name.to_string(),
                        neutral: p.neutral,
                        toward: p.from_unit(far),
                        smallest,
                        unit: p.unit.to_string(),
                    });
                }
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_noncentrality_at_80_percent_power_matches_the_normal_case() {
        // One degree of freedom at 5%: (1.96 + 0.84)^2 = 7.85.
        let l = lambda_at_power(chi2_isf(0.05, 1), 1);
        assert!((l - 7.849).abs() < 0.02, "{l}");
        // More degrees of freedom need more.
        assert!(lambda_at_power(chi2_isf(0.05, 2), 2) > l);
    }
}

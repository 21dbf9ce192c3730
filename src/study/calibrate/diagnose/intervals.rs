//! The 95% intervals of a fitted candidate (docs/physics.md section 10, "Intervals"): Wald
//! intervals from the generalised least-squares covariance, c (J'J)^-1 with J the whitened
//! residuals' Jacobian (the stage's covariance already holds every shared error, so no sandwich
//! correction is needed), and profile-likelihood intervals, where Q / c minimised over the other
//! parameters rises by the chi-square(1) quantile (c not estimated) or F(1, nu) (c estimated
//! on nu degrees of freedom).

use nalgebra::DMatrix;

use crate::scenario::effects::Applied;

use super::super::compare::CompareError;
use super::super::search;
use super::candidates::{applied, free_params, Candidate};
use super::fit::with_misfit;
use super::likelihood::Evaluator;
use super::naming::profile_rise;

/// Wald intervals per parameter, and the covariance of the fitted parameters in their search
/// scale (k x k; empty where J'J is singular: the items do not constrain the fit).
pub(super) struct Wald {
    pub intervals: Vec<[f64; 2]>,
    pub covariance: Vec<Vec<f64>>,
}

/// The Wald intervals of candidate `c` fitted at `x` on `idx`: J by central differences of the
/// whitened residuals in the search scale (step 0.03, one-sided at a bound), covariance
/// c (J'J)^-1 with `scale` = (c, its degrees of freedom), half-width the root of
/// [`profile_rise`] (1.96, or Student's t where c is estimated). A parameter the items do not
/// constrain gets its whole range (a direction not bounded within half a turn: every direction).
pub(super) fn wald_intervals(
    ev: &Evaluator,
    c: &Candidate,
    fixed: &[Applied],
    idx: &[usize],
    x: &[f64],
    scale: (f64, usize),
) -> Result<Wald, CompareError> {
    let params = free_params(c);
    let (n, k) = (idx.len(), params.len());
    let t0: Vec<f64> = params.iter().zip(x).map(|(p, &v)| p.to_unit(v)).collect();
    let h = 0.03;
    let mut jac = DMatrix::zeros(n, k);
    for j in 0..k {
        let (a, b) = if params[j].periodic {
            (t0[j] - h, t0[j] + h)
        } else {
            ((t0[j] - h).max(0.0), (t0[j] + h).min(1.0))
        };
        let at = |t: f64| -> Result<Vec<f64>, CompareError> {
            let mut xv = x.to_vec();
            xv[j] = params[j].from_unit(t);
            ev.residuals(&applied(c, &xv, fixed), idx)
        };
        let (ea, eb) = (at(a)?, at(b)?);
        for i in 0..n {
            jac[(i, j)] = (eb[i] - ea[i]) / (b - a);
        }
    }
    let jtj = jac.transpose() * &jac;
    let Some(inv) = jtj.clone().try_inverse().filter(|_| jtj.determinant().abs() > 1e-12) else {
        return Ok(Wald {
            intervals: params.iter().map(|p| [p.lo, p.hi]).collect(),
            covariance: Vec::new(),
        });
    };
    let v = &inv * scale.0;
    let z = profile_rise(scale.1).sqrt();
    Ok(Wald {
        intervals: (0..k)
            .map(|j| {
                let half = z * v[(j, j)].max(0.0).sqrt();
                if params[j].periodic {
                    if half >= 0.5 {
                        return [params[j].lo, params[j].hi];
                    }
                    return [
                        params[j].interval_end(t0[j] - half),
                        params[j].interval_end(t0[j] + half),
                    ];
                }
                let (lo, hi) = ((t0[j] - half).max(0.0), (t0[j] + half).min(1.0));
                [params[j].from_unit(lo), params[j].from_unit(hi)]
            })
            .collect(),
        covariance: (0..k).map(|i| (0..k).map(|j| v[(i, j)]).collect()).collect(),
    })
}

/// 95% profile-likelihood interval of parameter `j` of a candidate fitted at `x` with misfit
/// `best` on `idx`: the values where Q / c, minimised over the other parameters, rises
/// [`profile_rise`] above its minimum, `scale` = (c, its degrees of freedom) the stage's
/// overdispersion (Venzon & Moolgavkar 1988 for the profile search). Each side steps out in the
/// search scale (first by the Wald interval's half-width on that side, then doubling) until the
/// misfit passes the threshold (or the bound is reached, which then is the end; half a turn for
/// a direction) and finds the crossing by two steps of regula falsi on the root of the rise.
/// At each point the other parameters are minimised over by a parabola about their minimum at
/// the point before (the profile moves them little from one point to the next): three points a
/// conditional standard deviation apart and the vertex, then again a quarter as wide
/// ([`search::parabolic_min`]).
#[allow(clippy::too_many_arguments)]
pub(super) fn profile_interval(
    ev: &Evaluator,
    c: &Candidate,
    fixed: &[Applied],
    idx: &[usize],
    x: &[f64],
    best: f64,
    sw: &Wald,
    scale: (f64, usize),
    j: usize,
) -> Result<[f64; 2], CompareError> {
    let params = free_params(c);
    let k = params.len();
    let p = params[j];
    let od = scale.0;
    let target = best / od + profile_rise(scale.1);
    let t0: Vec<f64> = params.iter().zip(x).map(|(q, &v)| q.to_unit(v)).collect();
    let others: Vec<usize> = (0..k).filter(|&o| o != j).collect();
    // Each other parameter's step: its standard deviation given parameter j (Wald, search
    // scale), within [0.01, 0.15].
    let steps: Vec<f64> = others
        .iter()
        .map(|&o| match sw.covariance.get(o) {
            Some(row) => {
                let v = &sw.covariance;
                (row[o] - v[o][j].powi(2) / v[j][j].max(1e-300))
                    .max(0.0)
                    .sqrt()
                    .clamp(0.01, 0.15)
            }
            None => 0.05,
        })
        .collect();
    // The other parameters' last profile minimum: the warm start of the next point's.
    let warm = std::cell::RefCell::new(others.iter().map(|&o| t0[o]).collect::<Vec<f64>>());
    let q = |tj: f64| -> Result<f64, CompareError> {
        let start = warm.borrow().clone();
        let (to, v) = with_misfit(ev, c, fixed, idx, |m| {
            let mut at = |t_others: &[f64]| {
                let mut t = vec![tj; k];
                for (&o, &v) in others.iter().zip(t_others) {
                    t[o] = v;
                }
                m(&t)
            };
            if others.is_empty() {
                return (Vec::new(), at(&[]));
            }
            // Along each other parameter in turn, a parabola through three points about its
            // warm start, a conditional standard deviation apart, and its vertex.
            let mut t_others = start.clone();
            let mut v = f64::INFINITY;
            for (a, &o) in others.iter().enumerate() {
                let (lo, hi) = if params[o].periodic {
                    (f64::NEG_INFINITY, f64::INFINITY)
                } else {
                    (0.0, 1.0)
                };
                let mut line = |x: f64| {
                    let mut tv = t_others.clone();
                    tv[a] = x;
                    at(&tv)
                };
                // Then again a quarter as wide about the first one's best.
                let (x, _) = search::parabolic_min(&mut line, t_others[a], steps[a], lo, hi);
                let (x, y) = search::parabolic_min(&mut line, x, 0.25 * steps[a], lo, hi);
                t_others[a] = x;
                v = y;
            }
            (t_others, v)
        })?;
        *warm.borrow_mut() = to;
        Ok(v / od)
    };
    let reach = if p.periodic { 0.5 } else { 1.0 };
    let mut ends = [0.0; 2];
    let mut open = [false; 2];
    // The first step each side is the Wald interval's half-width there (where the profile
    // ends for a linear response), then it doubles.
    let iv = sw.intervals[j];
    let half = |end: f64| {
        let d = if p.periodic {
            (end - p.interval_end(t0[j])) / (p.hi - p.lo)
        } else {
            p.to_unit(end) - t0[j]
        };
        d.abs().clamp(0.01, reach)
    };
    let halves = {
        let (a, b) = (half(iv[0]), half(iv[1]));
        if p.periodic || p.to_unit(iv[0]) <= t0[j] {
            [a, b]
        } else {
            [b, a]
        }
    };
    for (side, dir) in [(0, -1.0), (1, 1.0)] {
        let bound = if p.periodic {
            t0[j] + dir * reach
        } else if dir < 0.0 {
            0.0
        } else {
            1.0
        };
        let clamp = |t: f64| if dir < 0.0 { t.max(bound) } else { t.min(bound) };
        // (t, q(t)) of the last point inside the threshold and of the first outside.
        let mut inside = (t0[j], best / od);
        let mut outside = None;
        let first = halves[side];
        for step in [first, 2.0 * first, 4.0 * first, 8.0 * first, reach] {
            let t = clamp(t0[j] + dir * step);
            let v = q(t)?;
            if v > target {
                outside = Some((t, v));
                break;
            }
            inside = (t, v);
            if t == bound {
                break;
            }
        }
        ends[side] = match outside {
            None => {
                open[side] = true;
                bound
            }
            Some(mut out) => {
                // Regula falsi on the root of the rise, sqrt(q - min), which is linear in t
                // where the misfit is quadratic, kept within the middle 80% of the bracket.
                let root = |v: f64| (v - best / od).max(0.0).sqrt() - (target - best / od).sqrt();
                let cross = |a: (f64, f64), b: (f64, f64)| {
                    let (ga, gb) = (root(a.1), root(b.1));
                    let w = if gb > ga {
                        (-ga / (gb - ga)).clamp(0.1, 0.9)
                    } else {
                        0.5
                    };
                    a.0 + w * (b.0 - a.0)
                };
                for _ in 0..2 {
                    let t = cross(inside, out);
                    let v = q(t)?;
                    if v > target {
                        out = (t, v);
                    } else {
                        inside = (t, v);
                    }
                }
                cross(inside, out)
            }
        };
    }
    if p.periodic {
        // A direction the items do not bound either way: every direction.
        if open[0] && open[1] {
            return Ok([p.lo, p.hi]);
        }
        return Ok([p.interval_end(ends[0]), p.interval_end(ends[1])]);
    }
    let (a, b) = (p.from_unit(ends[0]), p.from_unit(ends[1]));
    Ok([a.min(b), a.max(b)])
}

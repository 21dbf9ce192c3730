//! The diagnosis's parameter searches, in the search scale t in [0, 1] of each parameter (see
//! `Param::to_unit`): a coarse grid over the box ([`scan`]), then a local refinement of its
//! best basins ([`refine`]) by Brent's method (golden section with parabolic steps; R. P. Brent,
//! *Algorithms for Minimization without Derivatives*, 1973, ch. 5; argmin's `BrentOpt`),
//! coordinate by coordinate for several parameters. The misfit of common-seed simulations is
//! smooth in the parameters, so the parabolic steps converge in a few evaluations where the
//! golden section alone took ten.
//!
//! A scan also tells how far refinement could still go ([`Scan::attainable`]): the parabola
//! through each grid minimum and its neighbours, per axis. The diagnosis uses it to stop the
//! search of a candidate that cannot reach support.

use std::cell::RefCell;

use argmin::core::{CostFunction, Executor, State};
use argmin::solver::brent::BrentOpt;

/// Brent's tolerance in the search scale (the old golden section's 10 steps reached 0.0027 of
/// the range; this reaches about the same).
pub const TOLERANCE: f64 = 1e-3;

/// A misfit over the search box: the points t (one per parameter) to a sum of z^2.
pub type Misfit<'f> = dyn FnMut(&[f64]) -> f64 + 'f;

/// The residuals z (one per item) at a point t; their sum of squares is the misfit.
pub type Residuals<'f> = dyn FnMut(&[f64]) -> Vec<f64> + 'f;

/// The misfit of residuals: sum z^2, summed in item order.
pub fn sum_squares(z: &[f64]) -> f64 {
    z.iter().fold(0.0, |s, z| s + z * z)
}

/// One axis of a coarse grid: its points over [0, 1] and whether the parameter is periodic (a
/// direction: t and t + 1 are the same point, so the grid does not repeat the bound, its
/// neighbours wrap around, and refinement may step across the bound).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Axis {
    pub points: usize,
    pub periodic: bool,
}

impl Axis {
    /// A bounded axis of `points` points, both bounds included.
    pub fn bounded(points: usize) -> Self {
        Self {
            points,
            periodic: false,
        }
    }

    /// The grid step in the search scale.
    pub fn step(&self) -> f64 {
        if self.periodic {
            1.0 / self.points.max(1) as f64
        } else {
            1.0 / (self.points - 1).max(1) as f64
        }
    }

    /// Grid steps between indices `a` and `b` (the short way round on a periodic axis).
    fn distance(&self, a: usize, b: usize) -> usize {
        let d = a.abs_diff(b);
        if self.periodic {
            d.min(self.points - d)
        } else {
            d
        }
    }

    /// The search-scale interval of a line search within `reach` of `t` (clamped to the box
    /// unless periodic).
    fn line(&self, t: f64, reach: f64) -> (f64, f64) {
        if self.periodic {
            (t - reach, t + reach)
        } else {
            ((t - reach).max(0.0), (t + reach).min(1.0))
        }
    }

    /// A point back in [0, 1) after a periodic search stepped across the bound.
    fn wrapped(&self, t: f64) -> f64 {
        if self.periodic {
            t.rem_euclid(1.0)
        } else {
            t
        }
    }
}

/// The coarse grid of a search over [0, 1]^k, one [`Axis`] per parameter: every cell's misfit.
pub struct Scan {
    pub k: usize,
    pub axes: Vec<Axis>,
    /// Per cell, its grid index per axis (axis 0 fastest).
    pub cells: Vec<Vec<usize>>,
    pub values: Vec<f64>,
    /// Per cell, the items' residuals z.
    pub residuals: Vec<Vec<f64>>,
}

impl Scan {
    /// The point t of a cell.
    pub fn point(&self, cell: usize) -> Vec<f64> {
        self.cells[cell]
            .iter()
            .zip(&self.axes)
            .map(|(&d, a)| d as f64 * a.step())
            .collect()
    }

    /// The cells that are local minima of the grid (no neighbour lower), best first.
    pub fn local_minima(&self) -> Vec<usize> {
        let is_local = |i: usize| {
            self.cells.iter().enumerate().all(|(j, other)| {
                let near = (0..self.k).all(|a| self.axes[a].distance(other[a], self.cells[i][a]) <= 1);
                j == i || !near || self.values[j] >= self.values[i]
            })
        };
        let mut m: Vec<usize> = (0..self.cells.len()).filter(|&i| is_local(i)).collect();
        m.sort_by(|&a, &b| self.values[a].total_cmp(&self.values[b]));
        m
    }

    /// The cell one step along `axis` (`dir` = -1 or 1), if inside the grid (always, round a
    /// periodic axis).
    fn neighbour(&self, cell: usize, axis: usize, dir: i64) -> Option<usize> {
        let mut want = self.cells[cell].clone();
        let n = self.axes[axis].points as i64;
        let mut d = want[axis] as i64 + dir;
        if self.axes[axis].periodic {
            d = d.rem_euclid(n);
        } else if d < 0 || d >= n {
            return None;
        }
        want[axis] = d as usize;
        self.cells.iter().position(|c| *c == want)
    }

    /// The lowest misfit refinement could plausibly reach: at each grid minimum, its value less
    /// the drop of a parabola along each axis, summed over the axes (a separable quadratic
    /// model). The parabola passes through the minimum and its two neighbours along the axis
    /// (at an edge of the box, its two inner neighbours), and only its part between those
    /// points counts: the box's edge is a bound. Exact for a separable quadratic misfit.
    pub fn attainable(&self) -> f64 {
        let mut best = f64::INFINITY;
        for m in self.local_minima() {
            let f0 = self.values[m];
            let mut drop = 0.0;
            for axis in 0..self.k {
                let at = |d: i64| self.neighbour(m, axis, d).map(|c| (d as f64, self.values[c]));
                let three = match (at(-1), at(1)) {
                    (Some(a), Some(b)) => Some([a, (0.0, f0), b]),
                    (None, Some(b)) => at(2).map(|c| [(0.0, f0), b, c]),
                    (Some(a), None) => at(-2).map(|c| [c, a, (0.0, f0)]),
                    (None, None) => None,
                };
                drop += three.map_or(0.0, |p| f0 - parabola_min(p).min(f0));
            }
            best = best.min(f0 - drop).min(self.gauss_newton(m));
        }
        best.max(0.0)
    }

    /// The misfit a linear response would reach from cell `m`: z + J d at the least-squares
    /// step d (Gauss-Newton), each column of J the change of z to the lower neighbour along an
    /// axis, the step clamped to the box. Where the misfit is sharp on the grid's scale (a
    /// precisely measured effect whose optimum falls between grid points) the parabola of the
    /// sums misses the valley; the items' residuals, nearly linear in the parameter, do not.
    fn gauss_newton(&self, m: usize) -> f64 {
        let z0 = &self.residuals[m];
        // Per axis: the neighbour's direction (+1 / -1) and the change of z towards it.
        let cols: Vec<(usize, f64, Vec<f64>)> = (0..self.k)
            .filter_map(|axis| {
                let (d, n) = [-1i64, 1]
                    .iter()
                    .filter_map(|&d| self.neighbour(m, axis, d).map(|n| (d, n)))
                    .min_by(|a, b| self.values[a.1].total_cmp(&self.values[b.1]))?;
                Some((
                    axis,
                    d as f64,
                    self.residuals[n].iter().zip(z0).map(|(a, b)| a - b).collect(),
                ))
            })
            .collect();
        if cols.is_empty() || z0.iter().chain(cols.iter().flat_map(|c| &c.2)).any(|v| !v.is_finite()) {
            return f64::INFINITY;
        }
        let j = nalgebra::DMatrix::from_fn(z0.len(), cols.len(), |i, c| cols[c].2[i]);
        let z = nalgebra::DVector::from_column_slice(z0);
        let Some(inv) = (j.transpose() * &j).try_inverse() else {
            return f64::INFINITY;
        };
        let mut step = -(inv * (j.transpose() * &z));
        // Steps are in grid steps towards each neighbour; the box is [0, points - 1] per axis.
        for (c, (axis, dir, _)) in cols.iter().enumerate() {
            let ax = self.axes[*axis];
            let (lo, hi) = if ax.periodic {
                // Half a turn either way reaches every direction.
                let half = ax.points as f64 / 2.0;
                (-half, half)
            } else {
                let at = self.cells[m][*axis] as f64;
                let last = (ax.points - 1) as f64;
                if *dir > 0.0 {
                    (-at, last - at)
                } else {
                    (at - last, at)
                }
            };
            step[c] = step[c].clamp(lo, hi);
        }
        sum_squares((z + j * step).as_slice())
    }
}

/// The least value on [x0, x2] of the parabola through three points with x0 < x1 < x2.
fn parabola_min(p: [(f64, f64); 3]) -> f64 {
    let [(x0, y0), (x1, y1), (x2, y2)] = p;
    let ends = y0.min(y2).min(y1);
    // Divided differences: y = y0 + d1 (x - x0) + d2 (x - x0)(x - x1).
    let d1 = (y1 - y0) / (x1 - x0);
    let d2 = ((y2 - y1) / (x2 - x1) - d1) / (x2 - x0);
    if d2 <= 0.0 {
        return ends;
    }
    let xv = 0.5 * (x0 + x1) - d1 / (2.0 * d2);
    if xv <= x0 || xv >= x2 {
        return ends;
    }
    (y0 + d1 * (xv - x0) + d2 * (xv - x0) * (xv - x1)).min(ends)
}

/// The grid of `axes` over [0, 1]^k: every cell's residuals and misfit.
pub fn scan(residuals: &mut Residuals, axes: &[Axis]) -> Scan {
    let total: usize = axes.iter().map(|a| a.points).product();
    let cells: Vec<Vec<usize>> = (0..total)
        .map(|mut i| {
            axes.iter()
                .map(|a| {
                    let d = i % a.points;
                    i /= a.points;
                    d
                })
                .collect()
        })
        .collect();
    let residuals: Vec<Vec<f64>> = cells
        .iter()
        .map(|cell| {
            let t: Vec<f64> = cell.iter().zip(axes).map(|(&d, a)| d as f64 * a.step()).collect();
            residuals(&t)
        })
        .collect();
    Scan {
        k: axes.len(),
        axes: axes.to_vec(),
        cells,
        values: residuals.iter().map(|z| sum_squares(z)).collect(),
        residuals,
    }
}

/// Refine the best `starts` local minima of `scan` (those after the first only where their
/// grid misfit is within `alike` of the best's: a basin that cannot fit alike is not searched):
/// one parameter, Brent's method within the grid cell on each side; several, `sweeps` rounds of
/// Brent along each axis in turn, within one grid step of the current point. At most
/// `max_iters` Brent iterations per line. The optima (points t and misfits), best first.
pub fn refine(
    misfit: &mut Misfit,
    scan: &Scan,
    starts: usize,
    alike: f64,
    sweeps: usize,
    max_iters: usize,
) -> Vec<(Vec<f64>, f64)> {
    let mut optima = Vec::new();
    let minima = scan.local_minima();
    let best = minima.first().map_or(f64::INFINITY, |&m| scan.values[m]);
    for s in minima
        .into_iter()
        .take(starts)
        .filter(|&m| scan.values[m] <= best + alike)
    {
        let mut t = scan.point(s);
        let mut best = scan.values[s];
        for _ in 0..if scan.k == 1 { 1 } else { sweeps } {
            for j in 0..scan.k {
                let axis = scan.axes[j];
                let (lo, hi) = axis.line(t[j], axis.step());
                let mut line = |tj: f64| {
                    let mut tv = t.clone();
                    tv[j] = tj;
                    misfit(&tv)
                };
                let (tj, v) = brent(&mut line, lo, hi, max_iters);
                if v < best {
                    t[j] = axis.wrapped(tj);
                    best = v;
                }
            }
        }
        optima.push((t, best));
    }
    optima.sort_by(|a, b| a.1.total_cmp(&b.1));
    optima
}

/// Refine from a known point `t` (a warm start: a refit on fewer items, or on top of another
/// effect): `sweeps` rounds of Brent along each axis within `reach` of the point (`periodic`
/// per axis, as [`Axis::periodic`]).
pub fn refine_from(
    misfit: &mut Misfit,
    t: &[f64],
    periodic: &[bool],
    reach: f64,
    sweeps: usize,
    max_iters: usize,
) -> (Vec<f64>, f64) {
    let mut t = t.to_vec();
    let mut best = misfit(&t);
    for _ in 0..if t.len() == 1 { 1 } else { sweeps } {
        for j in 0..t.len() {
            let axis = Axis {
                points: 2,
                periodic: periodic[j],
            };
            let (lo, hi) = axis.line(t[j], reach);
            let mut line = |tj: f64| {
                let mut tv = t.clone();
                tv[j] = tj;
                misfit(&tv)
            };
            let (tj, v) = brent(&mut line, lo, hi, max_iters);
            if v < best {
                t[j] = tj;
                best = v;
            }
        }
    }
    (t, best)
}

/// A cheap line minimum near a known one: `f` at `t - h`, `t` and `t + h` (shifted to stay in
/// [`lo`, `hi`]; `h` at most half the range), then at the vertex of their parabola (within 2 h
/// of `t`, in range) where it curves upwards; the best of the points tried (4 evaluations at
/// most).
pub fn parabolic_min(f: &mut dyn FnMut(f64) -> f64, t: f64, h: f64, lo: f64, hi: f64) -> (f64, f64) {
    let h = h.min(0.5 * (hi - lo));
    let c = t.clamp(lo + h, hi - h);
    let xs = [c - h, c, c + h];
    let ys = xs.map(|x| f(x));
    let mut best = (0..3).fold((xs[0], ys[0]), |b, i| if ys[i] < b.1 { (xs[i], ys[i]) } else { b });
    let curve = ys[0] - 2.0 * ys[1] + ys[2];
    if curve > 0.0 {
        let v = (c + 0.5 * h * (ys[0] - ys[2]) / curve).clamp((t - 2.0 * h).max(lo), (t + 2.0 * h).min(hi));
        if !xs.contains(&v) {
            let y = f(v);
            if y < best.1 {
                best = (v, y);
            }
        }
    }
    best
}

/// The line function as argmin's cost function.
struct Line<'a, 'f>(RefCell<&'a mut (dyn FnMut(f64) -> f64 + 'f)>);

impl CostFunction for Line<'_, '_> {
    type Param = f64;
    type Output = f64;

    fn cost(&self, t: &f64) -> Result<f64, argmin::core::Error> {
        Ok((self.0.borrow_mut())(*t))
    }
}

/// Minimise `f` on [a, b] by Brent's method to [`TOLERANCE`], at most `max_iters` iterations:
/// the best point and its value. An interval narrower than the tolerance is evaluated at its
/// middle.
pub fn brent(f: &mut dyn FnMut(f64) -> f64, a: f64, b: f64, max_iters: usize) -> (f64, f64) {
    if b - a <= 2.0 * TOLERANCE {
        let m = 0.5 * (a + b);
        return (m, f(m));
    }
    let solver = BrentOpt::new(a, b).set_tolerance(1e-9, TOLERANCE);
    let run = Executor::new(Line(RefCell::new(f)), solver)
        .configure(|s| s.max_iters(max_iters as u64))
        .run();
    match run {
        Ok(r) => {
            let s = r.state();
            (s.get_best_param().copied().unwrap_or(0.5 * (a + b)), s.get_best_cost())
        }
        Err(_) => (0.5 * (a + b), f64::INFINITY),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn brent_finds_a_parabola_minimum_in_few_evaluations() {
        let mut n = 0;
        let mut f = |t: f64| {
            n += 1;
            (t - 0.37).powi(2) * 50.0 + 3.0
        };
        let (t, v) = brent(&mut f, 0.2, 0.5, 20);
        assert!((t - 0.37).abs() < 2.0 * TOLERANCE, "{t}");
        assert!((v - 3.0).abs() < 1e-3);
        assert!(n <= 8, "{n} evaluations");
    }

    #[test]
    fn a_parabolic_step_lands_on_a_quadratic_minimum_near_a_bound() {
        let mut n = 0;
        let mut f = |t: f64| {
            n += 1;
            7.0 * (t - 0.07).powi(2) + 1.0
        };
        // Started at 0.02 with h = 0.05: the points shift to 0.05, 0.1, 0.15 inside [0, 1].
        let (t, v) = parabolic_min(&mut f, 0.02, 0.05, 0.0, 1.0);
        assert!((t - 0.07).abs() < 1e-9 && (v - 1.0).abs() < 1e-12, "{t} {v}");
        assert_eq!(n, 4);
        // Curving downwards: the best of the three points.
        let (t, _) = parabolic_min(&mut |t: f64| -(t - 0.5).powi(2), 0.5, 0.1, 0.0, 1.0);
        assert!((t - 0.4).abs() < 1e-12 || (t - 0.6).abs() < 1e-12, "{t}");
    }

    #[test]
    fn a_scan_bounds_what_refinement_reaches_on_a_quadratic() {
        // f = 40 (t0 - 0.3)^2 + 10 (t1 - 0.55)^2: the attainable estimate is exact for a
        // separable quadratic, and refinement reaches it.
        let z = |t: &[f64]| vec![40f64.sqrt() * (t[0] - 0.3), 10f64.sqrt() * (t[1] - 0.55)];
        let mut f = |t: &[f64]| sum_squares(&z(t));
        let s = scan(&mut { z }, &[Axis::bounded(5); 2]);
        assert!(s.attainable().abs() < 1e-9, "{}", s.attainable());
        // A minimum at the box's edge with the misfit rising inwards: nothing below the edge.
        let mut rising = |t: &[f64]| vec![3f64.sqrt() + 2.0 * t[0]];
        let edge = scan(&mut rising, &[Axis::bounded(7)]);
        assert!((edge.attainable() - 3.0).abs() < 1e-9, "{}", edge.attainable());
        // A narrow valley between grid points: the sums' parabola misses it, the residuals'
        // linear model finds it (z = 1 + 30 (t - 0.45) is zero at t = 0.4167, between 1/3 and 1/2).
        let mut sharp = |t: &[f64]| vec![1.0 + 30.0 * (t[0] - 0.45), 0.5];
        let narrow = scan(&mut sharp, &[Axis::bounded(7)]);
        assert!((narrow.attainable() - 0.25).abs() < 1e-9, "{}", narrow.attainable());
        let optima = refine(&mut f, &s, 2, f64::INFINITY, 2, 20);
        assert!(optima[0].1 < 1e-5, "{:?}", optima[0]);
        assert!((optima[0].0[0] - 0.3).abs() < 0.01 && (optima[0].0[1] - 0.55).abs() < 0.01);
    }

    /// A current's two parameters, speed (bounded) and direction (periodic), with the misfit of
    /// its velocity vector: the grid has no repeated bound, and refinement finds a truth just
    /// across the bound (175 deg from -180..180, t = 0.986) and one between the grid's
    /// directions (29 deg).
    #[test]
    fn a_periodic_axis_wraps_its_grid_and_its_refinement() {
        let axes = [
            Axis::bounded(5),
            Axis {
                points: 8,
                periodic: true,
            },
        ];
        for truth_deg in [175.0f64, 29.0, -178.0] {
            let t_truth = (truth_deg + 180.0) / 360.0;
            let z = |t: &[f64]| {
                let (s, a) = (0.1 * t[0], (t[1] * 360.0 - 180.0).to_radians());
                let (s0, a0) = (0.076, truth_deg.to_radians());
                vec![
                    100.0 * (s * a.cos() - s0 * a0.cos()),
                    100.0 * (s * a.sin() - s0 * a0.sin()),
                ]
            };
            let sc = scan(&mut { z }, &axes);
            assert_eq!(sc.cells.len(), 40);
            let directions: Vec<f64> = (0..8).map(|d| sc.point(5 * d)[1]).collect();
            assert!(directions.iter().all(|t| *t < 1.0), "{directions:?}");
            let optima = refine(&mut |t: &[f64]| sum_squares(&z(t)), &sc, 2, f64::INFINITY, 3, 30);
            let (t, v) = &optima[0];
            let off = (t[1] - t_truth + 0.5).rem_euclid(1.0) - 0.5;
            assert!(*v < 1e-3, "{truth_deg}: {optima:?}");
            assert!(off.abs() < 0.01 && (t[0] - 0.76).abs() < 0.01, "{truth_deg}: {t:?}");
            assert!((0.0..1.0).contains(&t[1]), "wrapped back: {t:?}");
        }
    }
}

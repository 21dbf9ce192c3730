//! Fitting a candidate's free parameters: a coarse grid over the search box, then Brent's
//! refinement, on the whitened residuals of the stage's likelihood (their sum of squares is the
//! generalised least-squares misfit Q; docs/physics.md section 10, "Fit").

use crate::scenario::effects::Applied;

use super::super::compare::CompareError;
use super::super::search;
use super::candidates::{applied, free_params, values_of, Candidate};
use super::likelihood::Evaluator;
use super::Options;

/// Grid points per axis of a candidate with `k` free parameters: `opts.grid` for one, at
/// most 5 (and at least 3) per axis for several.
pub(super) fn grid_points(k: usize, opts: &Options) -> usize {
    if k == 1 {
        opts.grid
    } else {
        opts.grid.clamp(3, 5)
    }
}

/// The coarse grid of candidate `c`: [`grid_points`] per bounded parameter; a periodic one (a
/// direction) gets twice the intervals, none repeated (8 directions 45 deg apart where a bounded
/// axis has 5 points), so a basin between the bounded grid's 90 deg steps is not missed.
pub(super) fn grid_axes(c: &Candidate, opts: &Options) -> Vec<search::Axis> {
    let g = grid_points(c.free.len(), opts);
    free_params(c)
        .iter()
        .map(|p| search::Axis {
            points: if p.periodic { 2 * (g - 1) } else { g },
            periodic: p.periodic,
        })
        .collect()
}

/// Run `body` with the whitened residuals of candidate `c` on `items` in the search scale (at
/// the point t, one coordinate per free parameter; their sum of squares is Q); the first
/// simulation error met is returned instead of its result.
pub(super) fn with_residuals<R>(
    ev: &Evaluator,
    c: &Candidate,
    fixed: &[Applied],
    items: &[usize],
    body: impl FnOnce(&mut search::Residuals) -> R,
) -> Result<R, CompareError> {
    let err: std::cell::RefCell<Option<CompareError>> = Default::default();
    let mut residuals = |t: &[f64]| -> Vec<f64> {
        if err.borrow().is_some() {
            return vec![f64::INFINITY];
        }
        match ev.residuals(&applied(c, &values_of(c, t), fixed), items) {
            Ok(e) => e,
            Err(e) => {
                *err.borrow_mut() = Some(e);
                vec![f64::INFINITY]
            }
        }
    };
    let r = body(&mut residuals);
    match err.take() {
        Some(e) => Err(e),
        None => Ok(r),
    }
}

/// [`with_residuals`] with the misfit Q alone.
pub(super) fn with_misfit<R>(
    ev: &Evaluator,
    c: &Candidate,
    fixed: &[Applied],
    items: &[usize],
    body: impl FnOnce(&mut search::Misfit) -> R,
) -> Result<R, CompareError> {
    with_residuals(ev, c, fixed, items, |r| {
        body(&mut |t: &[f64]| search::sum_squares(&r(t)))
    })
}

/// The optima of a candidate's fit on `items`, best first: a coarse grid over the parameters'
/// search box ([`grid_points`]), then Brent refinement ([`search::refine`]) of the best grid
/// minimum (one parameter) or of the two best local minima, two sweeps of the coordinates
/// (several), so a fit that has two basins (a current's speed against its direction, per-axis
/// factors) finds both.
pub(super) fn fit_global(
    ev: &Evaluator,
    c: &Candidate,
    fixed: &[Applied],
    items: &[usize],
    opts: &Options,
) -> Result<Vec<(Vec<f64>, f64)>, CompareError> {
    let k = c.free.len();
    let optima = with_residuals(ev, c, fixed, items, |r| {
        let sc = search::scan(r, &grid_axes(c, opts));
        let alike = second_basin_window(&sc, items.len());
        search::refine(
            &mut |t: &[f64]| search::sum_squares(&r(t)),
            &sc,
            if k == 1 { 1 } else { 2 },
            alike,
            2,
            opts.refine,
        )
    })?;
    Ok(optima.into_iter().map(|(t, v)| (values_of(c, &t), v)).collect())
}

/// The best optimum of [`fit_global`]: values and Q.
pub(super) fn fit_values(
    ev: &Evaluator,
    c: &Candidate,
    fixed: &[Applied],
    items: &[usize],
    opts: &Options,
) -> Result<(Vec<f64>, f64), CompareError> {
    let optima = fit_global(ev, c, fixed, items, opts)?;
    Ok(optima.into_iter().next().expect("at least one optimum"))
}

/// How much worse (Q) than the best grid minimum a second basin's grid minimum may be and
/// still be refined: three times the window in which two optima are said to fit alike (2
/// overdispersions of the grid's best), for a grid's coarseness.
pub(super) fn second_basin_window(sc: &search::Scan, n: usize) -> f64 {
    let best = sc.values.iter().copied().fold(f64::INFINITY, f64::min);
    6.0 * (best / (n.saturating_sub(sc.k)).max(1) as f64).max(1.0)
}

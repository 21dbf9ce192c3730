//! The likelihood a stage is judged on (docs/physics.md section 10, "One likelihood"): the
//! residuals r = S - D of the stage's items with one covariance V that holds every error they
//! share, and the generalised least-squares misfit Q = r' V^-1 r, computed as the sum of squares
//! of the whitened residuals e = L^-1 r (V = L L', Cholesky). V is built once per stage, at its
//! start, and frozen, so a candidate cannot lower its misfit by making the simulation noisier.
//!
//! V = diag(u_meas^2 - u_shared^2)        per-item measurement (resolution, facility floor)
//!   + C_seed (same sea, one record)       the one-record scatter, shared by a sea's items
//!   + C_seed / N                          the Monte Carlo error, shared by every item (common seeds)
//!   + G G'                                the shared systematic errors (see `nuisance`)
//!
//! with C_seed the seed-to-seed covariance of the simulated per-seed values, shrunk toward its
//! diagonal (Ledoit & Wolf 2004, J. Multivariate Anal. 88, 365-411: a few seeds cannot estimate
//! a 40 x 40 covariance; the shrinkage intensity is estimated from the seeds themselves).

use std::cell::{Cell, RefCell};
use std::collections::HashMap;

use nalgebra::{DMatrix, DVector};

use crate::backend::Backend;
use crate::progress::Progress;
use crate::scenario::effects::{apply_all, Applied};
use crate::scenario::{Method, Scenario};

use super::super::compare::{compare, mean_sd_n, CompareError, Comparison};
use super::super::measured::{Item, Uncertainties};
use super::super::memo::Memo;
use super::nuisance::Nuisance;

/// The evaluation engine: scenario + effects -> comparison and whitened residuals, counting
/// evaluations.
pub(super) struct Evaluator<'a> {
    pub base: &'a Scenario,
    pub items: &'a [Item],
    pub unc: &'a Uncertainties,
    pub backend: &'a dyn Backend,
    pub seeds: Vec<u32>,
    /// Every realisation simulated once (see [`Memo`]).
    pub memo: &'a Memo<'a>,
    pub evaluations: Cell<usize>,
    pub progress: &'a dyn Progress,
    /// For the DP stage: the moorings' measured / simulated ratio per (wind, heading, quantity)
    /// and its relative uncertainty. The moorings measure the load of the same sea, so DP force
    /// items are judged against the environment as the moorings saw it.
    pub load_reference: RefCell<Option<LoadReference>>,
    /// Per item index: the seed-to-seed SD and seed count of the stage's starting model (the
    /// reported per-item z use these).
    pub frozen_scatter: RefCell<HashMap<usize, (f64, usize)>>,
    /// The stage's covariance, once set (see [`StageCovariance`]).
    pub stage: RefCell<Option<StageCovariance>>,
}

pub(super) type LoadKey = (String, String, &'static str);
/// Per key: the measured / simulated ratio per seed (measured over that seed's simulated load)
/// and the ratio's relative uncertainty.
pub(super) type LoadReference = HashMap<LoadKey, (Vec<f64>, f64)>;

/// The covariance V of a stage's residuals (campaign units), over the stage's items, with the
/// Cholesky factor of each subset asked for (the leave-one-heading-out fits use subsets).
pub(super) struct StageCovariance {
    pub idx: Vec<usize>,
    pub v: DMatrix<f64>,
    /// The shared systematic errors in V, kept to judge the inputs after the fit.
    pub nuisance: Nuisance,
    factors: RefCell<HashMap<Vec<usize>, DMatrix<f64>>>,
}

impl StageCovariance {
    pub fn new(idx: Vec<usize>, v: DMatrix<f64>, nuisance: Nuisance) -> Self {
        Self {
            idx,
            v,
            nuisance,
            factors: Default::default(),
        }
    }

    /// Positions of `sub` (item indices) in the stage.
    fn positions(&self, sub: &[usize]) -> Vec<usize> {
        sub.iter()
            .map(|i| {
                self.idx
                    .iter()
                    .position(|j| j == i)
                    .expect("a stage's fit uses the stage's items")
            })
            .collect()
    }

    /// V restricted to `sub`.
    pub fn sub(&self, sub: &[usize]) -> DMatrix<f64> {
        let p = self.positions(sub);
        DMatrix::from_fn(p.len(), p.len(), |a, b| self.v[(p[a], p[b])])
    }

    /// e = L^-1 r for the residuals `r` of the items `sub`.
    pub fn whiten(&self, sub: &[usize], r: &[f64]) -> Vec<f64> {
        let mut cache = self.factors.borrow_mut();
        let l = cache.entry(sub.to_vec()).or_insert_with(|| cholesky(&self.sub(sub)));
        let e = l
            .solve_lower_triangular(&DVector::from_column_slice(r))
            .expect("the Cholesky factor of a positive definite V is invertible");
        e.iter().copied().collect()
    }
}

/// The lower Cholesky factor of a symmetric positive semi-definite `v`, with a jitter of 1e-10
/// of its largest diagonal added where it is singular to working precision.
pub(super) fn cholesky(v: &DMatrix<f64>) -> DMatrix<f64> {
    let scale = (0..v.nrows()).map(|i| v[(i, i)]).fold(0.0, f64::max).max(1e-300);
    let mut jitter = 0.0;
    loop {
        let m = v + DMatrix::identity(v.nrows(), v.nrows()) * jitter;
        if let Some(c) = m.cholesky() {
            return c.l();
        }
        jitter = if jitter == 0.0 { 1e-10 * scale } else { jitter * 10.0 };
    }
}

/// The inverse of a symmetric positive definite matrix (None where it is not).
pub(super) fn spd_inverse(v: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    v.clone().cholesky().map(|c| c.inverse())
}

/// The seed-to-seed covariance of `per_seed` (per item, its values over the same seeds), shrunk
/// toward its diagonal by the Ledoit-Wolf (2004) intensity, estimated on the standardised
/// values: R* = d I + (1 - d) R, d = min(1, b^2 / a^2), a^2 = ||R - I||^2, b^2 = sum_k
/// ||x_k x_k' - R||^2 / N^2 (Frobenius; x_k the k-th seed's standardised values). Zero where
/// there are fewer than two seeds.
pub(super) fn shrunk_seed_covariance(per_seed: &[Vec<f64>]) -> DMatrix<f64> {
    let n = per_seed.len();
    let seeds = per_seed.first().map_or(0, |v| v.len());
    if seeds < 2 {
        return DMatrix::zeros(n, n);
    }
    let stats: Vec<(f64, f64)> = per_seed
        .iter()
        .map(|v| {
            let (m, sd, _) = mean_sd_n(v);
            (m, sd)
        })
        .collect();
    // Standardised values, N x n (an item with no scatter contributes nothing).
    let x = DMatrix::from_fn(seeds, n, |k, i| {
        let (m, sd) = stats[i];
        if sd > 0.0 {
            (per_seed[i][k] - m) / sd
        } else {
            0.0
        }
    });
    let nf = seeds as f64;
    // The sample correlation with the 1/N normalisation of Ledoit and Wolf.
    let r = x.transpose() * &x / nf;
    let target = DMatrix::from_fn(n, n, |i, j| if i == j { r[(i, i)] } else { 0.0 });
    let a2 = (&r - &target).norm_squared();
    let mut b2 = 0.0;
    for k in 0..seeds {
        let xk = x.row(k).transpose();
        b2 += (&xk * xk.transpose() - &r).norm_squared();
    }
    b2 /= nf * nf;
    let d = if a2 > 0.0 { (b2 / a2).min(1.0) } else { 1.0 };
    let shrunk = &target * d + &r * (1.0 - d);
    // Back to covariances with the unbiased variances.
    let bias = nf / (nf - 1.0);
    DMatrix::from_fn(n, n, |i, j| shrunk[(i, j)] * bias * stats[i].1 * stats[j].1)
}

impl Evaluator<'_> {
    pub fn run(&self, effects: &[Applied], items: &[usize]) -> Result<Comparison, CompareError> {
        Ok(self.run_seeds(effects, items)?.0)
    }

    /// The comparison on `items`, and each item's per-seed simulated values as the comparison
    /// used them (scaled by the moorings' load reference where it applies).
    pub fn run_seeds(&self, effects: &[Applied], items: &[usize]) -> Result<(Comparison, Vec<Vec<f64>>), CompareError> {
        self.run_scenario(&apply_all(self.base, effects), items)
    }

    /// Whether item `i` is judged against the moorings' load reference (a DP force item in the
    /// propulsion stage): the sea's realisation and the inputs (Hs, Tp, wind) cancel from it.
    pub fn referenced(&self, i: usize) -> bool {
        let it = &self.items[i];
        Method::is_dp(&it.method)
            && it.quantity.is_force()
            && self
                .load_reference
                .borrow()
                .as_ref()
                .is_some_and(|r| r.contains_key(&(it.wind.clone(), it.wave_heading.clone(), it.quantity.name())))
    }

    /// [`Evaluator::run_seeds`] of a scenario already built.
    pub fn run_scenario(&self, s: &Scenario, items: &[usize]) -> Result<(Comparison, Vec<Vec<f64>>), CompareError> {
        self.evaluations.set(self.evaluations.get() + 1);
        let mut subset: Vec<Item> = items.iter().map(|&i| self.items[i].clone()).collect();
        let mut per_seed = self.memo.simulate_seeds(s, &subset, &self.seeds, self.backend)?;
        if let Some(reference) = self.load_reference.borrow().as_ref() {
            for (it, seeds) in subset.iter_mut().zip(per_seed.iter_mut()) {
                if !Method::is_dp(&it.method) || !it.quantity.is_force() {
                    continue;
                }
                if let Some((per_seed_ratio, u_rel)) =
                    reference.get(&(it.wind.clone(), it.wave_heading.clone(), it.quantity.name()))
                {
                    // Each seed's DP load against the moorings' load in the same seed's sea: the
                    // sea's realisation cancels from the scatter as it does from the mean.
                    seeds.iter_mut().zip(per_seed_ratio).for_each(|(x, r)| *x *= r);
                    // The sea's realisation is common to both methods: its scatter cancels, the
                    // moorings' measurement uncertainty enters instead.
                    it.single_record = false;
                    let v = mean_sd_n(seeds).0;
                    it.u_measurement = (it.u_measurement.powi(2) + (u_rel * v).powi(2)).sqrt();
                }
            }
        }
        let mut sim: Vec<(f64, f64, usize)> = per_seed.iter().map(|v| mean_sd_n(v)).collect();
        {
            let frozen = self.frozen_scatter.borrow();
            for (k, &i) in items.iter().enumerate() {
                if let Some(&(sd, n)) = frozen.get(&i) {
                    sim[k].1 = sd;
                    sim[k].2 = n;
                }
            }
        }
        Ok((compare(&subset, &sim, self.unc), per_seed))
    }

    /// The whitened residuals e = L^-1 (S - D) of `items` (of the current stage) under `effects`:
    /// their sum of squares is the generalised least-squares misfit Q.
    pub fn residuals(&self, effects: &[Applied], items: &[usize]) -> Result<Vec<f64>, CompareError> {
        let cmp = self.run(effects, items)?;
        Ok(self.whiten(items, &cmp))
    }

    /// e = L^-1 (S - D) of a comparison of `items`.
    pub fn whiten(&self, items: &[usize], cmp: &Comparison) -> Vec<f64> {
        let r: Vec<f64> = cmp.items.iter().map(|x| x.error).collect();
        self.stage
            .borrow()
            .as_ref()
            .expect("the stage's covariance is set before its fits")
            .whiten(items, &r)
    }

    /// Q = e'e of `items` under `effects`.
    pub fn misfit(&self, effects: &[Applied], items: &[usize]) -> Result<f64, CompareError> {
        Ok(self.residuals(effects, items)?.iter().map(|e| e * e).sum())
    }

    /// Keep the scatter of `cmp` (the items `idx`) for the evaluations that follow.
    pub fn freeze(&self, idx: &[usize], cmp: &Comparison) {
        let n = self.seeds.len();
        let mut f = self.frozen_scatter.borrow_mut();
        for (&i, r) in idx.iter().zip(&cmp.items) {
            // u_MC = sd / sqrt(n): recover the scatter the comparison used.
            f.insert(i, (r.u_monte_carlo * (n as f64).sqrt(), n));
        }
    }

    /// The stage's covariance V of the items `idx` from the start's comparison `cmp`, its
    /// per-seed values `per_seed` and the shared errors `nuisance` (module doc).
    pub fn stage_covariance(
        &self,
        idx: &[usize],
        cmp: &Comparison,
        per_seed: &[Vec<f64>],
        nuisance: &Nuisance,
    ) -> DMatrix<f64> {
        let n = idx.len();
        let c = shrunk_seed_covariance(per_seed);
        let seeds = self.seeds.len().max(1) as f64;
        let g = &nuisance.g;
        let mut v = if g.ncols() > 0 {
            g * g.transpose()
        } else {
            DMatrix::zeros(n, n)
        };
        for a in 0..n {
            for b in 0..n {
                let (ia, ib) = (&self.items[idx[a]], &self.items[idx[b]]);
                let (ra, rb) = (&cmp.items[a], &cmp.items[b]);
                // One record per item: the items of one sea (the basin repeats its wave train for
                // every method and wind of a heading) share its realisation's error.
                let same_sea = ia.wave_heading == ib.wave_heading;
                let record = ra.u_record > 0.0 && rb.u_record > 0.0 && same_sea;
                let mut x = c[(a, b)] / seeds + if record { c[(a, b)] } else { 0.0 };
                if a == b {
                    x += (ra.u_measurement.powi(2) - ia.u_shared.powi(2)).max(0.0);
                } else if !ia.sea.is_empty() && ia.sea == ib.sea {
                    // Twin values that are means over the same seeds share their errors as the
                    // simulation's do.
                    let rho = c[(a, b)] / (c[(a, a)] * c[(b, b)]).sqrt().max(1e-300);
                    x += rho * ra.u_measurement * rb.u_measurement;
                }
                v[(a, b)] += x;
            }
        }
        v
    }

    /// The moorings' view of the load with the environment effects so far.
    pub fn set_load_reference(&self, fixed: &[Applied], moorings: &[usize]) -> Result<(), CompareError> {
        *self.load_reference.borrow_mut() = None;
        if moorings.is_empty() {
            return Ok(());
        }
        let (cmp, per_seed) = self.run_seeds(fixed, moorings)?;
        type Entry = (Vec<f64>, f64);
        let mut acc: HashMap<LoadKey, Vec<Entry>> = Default::default();
        for ((i, r), seeds) in moorings.iter().zip(&cmp.items).zip(&per_seed) {
            let it = &self.items[*i];
            // Only loads well above the reporting resolution say something about the ratio.
            if it.quantity.is_force()
                && r.simulated.abs() > 3.0 * it.u_measurement
                && r.measured.abs() > 3.0 * it.u_measurement
                && seeds.iter().all(|x| x.abs() > 3.0 * it.u_measurement)
            {
                acc.entry((it.wind.clone(), it.wave_heading.clone(), it.quantity.name()))
                    .or_default()
                    .push((
                        seeds.iter().map(|x| r.measured / x).collect(),
                        it.u_measurement / r.measured.abs(),
                    ));
            }
        }
        let map = acc
            .into_iter()
            .map(|(k, v)| {
                let n = v.len() as f64;
                let u = (v.iter().map(|x| x.1 * x.1).sum::<f64>()).sqrt() / n;
                let per_seed = (0..v[0].0.len())
                    .map(|s| v.iter().map(|x| x.0[s]).sum::<f64>() / n)
                    .collect();
                (k, (per_seed, u))
            })
            .collect();
        *self.load_reference.borrow_mut() = Some(map);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shrunk covariance of many seeds approaches the sample covariance (the intensity
    /// falls as 1/N), and of few seeds of independent items, its diagonal: the estimate of
    /// Ledoit and Wolf. Its diagonal is the sample variances either way.
    #[test]
    fn the_shrinkage_follows_the_seeds() {
        let mut normal = super::super::naming::standard_normals(11);
        let n = 12;
        // Items 0-5 share one factor (correlation 0.8), 6-11 are independent.
        let draw = |seeds: usize, normal: &mut dyn FnMut() -> f64| -> Vec<Vec<f64>> {
            let mut v = vec![Vec::new(); n];
            for _ in 0..seeds {
                let common = normal();
                for (i, vi) in v.iter_mut().enumerate() {
                    let x = if i < 6 {
                        0.8f64.sqrt() * common + 0.2f64.sqrt() * normal()
                    } else {
                        normal()
                    };
                    vi.push(2.0 * x);
                }
            }
            v
        };
        let many = shrunk_seed_covariance(&draw(4000, &mut normal));
        let corr = |c: &DMatrix<f64>, i: usize, j: usize| c[(i, j)] / (c[(i, i)] * c[(j, j)]).sqrt();
        assert!((corr(&many, 0, 1) - 0.8).abs() < 0.05, "{}", corr(&many, 0, 1));
        assert!(corr(&many, 6, 7).abs() < 0.05);
        assert!((many[(0, 0)] - 4.0).abs() < 0.4);
        let few = shrunk_seed_covariance(&draw(8, &mut normal));
        let raw_abs: f64 = (6..n)
            .flat_map(|i| (6..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .count() as f64;
        let off: f64 = (6..n)
            .flat_map(|i| (6..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| corr(&few, i, j).abs())
            .sum::<f64>()
            / raw_abs;
        // Eight seeds' raw correlations of independent items average |r| about 0.3; shrunk, less.
        assert!(off < 0.25, "{off}");
        assert_eq!(shrunk_seed_covariance(&[vec![1.0], vec![2.0]]), DMatrix::zeros(2, 2));
    }
}

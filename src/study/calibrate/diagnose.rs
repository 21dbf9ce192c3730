//! The missing-effect workflow (docs/physics.md section 10): find where simulation and
//! measurement disagree, name the effect from the library that explains it, add it, and show the
//! gap shrink. Stages in order: the environment on the methods that measure the load directly
//! (the moorings), then thrust and control effects on DP, with the environment as calibrated.
//! Every candidate is judged on the same seeds (common random numbers).

use crate::backend::Backend;
use crate::progress::Progress;
use crate::scenario::{Method, Scenario};

use super::compare::{compare, mean_sd_n, simulate_seeds, CompareError, Comparison};
use super::measured::{Item, Uncertainties};
use crate::scenario::effects::{apply_all, Applied, Effect, Stage, LIBRARY};

/// Settings of a diagnosis.
#[derive(Clone, Debug)]
pub struct Options {
    /// Seeds every candidate is simulated with.
    pub seeds: Vec<u32>,
    /// A candidate must lower QAICc by at least this much to be supported.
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
            min_aicc_gain: 4.0,
            grid: 7,
            refine: 10,
        }
    }
}

/// A candidate: an effect with the parameters that are fitted (the others stay neutral).
#[derive(Clone, Debug)]
pub struct Candidate {
    pub effect: &'static Effect,
    pub free: Vec<&'static str>,
}

impl Candidate {
    pub fn label(&self) -> String {
        if self.free.len() == self.effect.params.len() {
            self.effect.name.to_string()
        } else {
            format!("{}({})", self.effect.name, self.free.join(","))
        }
    }
}

/// The candidates of a stage: each effect with its natural free parameters.
pub fn candidates(stage: Stage) -> Vec<Candidate> {
    let mut out = Vec::new();
    for e in LIBRARY.iter().filter(|e| e.stage == stage) {
        match e.name {
            "drift_scale" => {
                out.push(Candidate {
                    effect: e,
                    free: vec!["value"],
                });
                out.push(Candidate {
                    effect: e,
                    free: vec!["surge", "sway"],
                });
            }
            _ => out.push(Candidate {
                effect: e,
                free: e.params.iter().map(|p| p.name).collect(),
            }),
        }
    }
    out
}

/// A fitted candidate.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Fit {
    pub candidate: String,
    pub stage: Stage,
    #[serde(flatten)]
    pub applied: Applied,
    /// Sum of z^2 over the stage's items before and after, and the number of items.
    pub chi2_before: f64,
    pub chi2_after: f64,
    pub items: usize,
    pub k: usize,
    /// QAICc(baseline) - QAICc(fit), misfits divided by the fit's overdispersion: positive is
    /// better.
    pub aicc_gain: f64,
    /// 95% intervals per fitted parameter (sandwich covariance with the items' shared seas).
    pub interval: std::collections::BTreeMap<String, [f64; 2]>,
    /// Held-out headings whose gap the fit (made without them) lowered, of those tried.
    pub loho_improved: usize,
    pub loho_tried: usize,
    pub supported: bool,
}

/// The outcome of a diagnosis.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Diagnosis {
    /// `named`, `none` or `unexplained`.
    pub verdict: String,
    pub effects: Vec<Fit>,
    /// Every candidate tried, per stage, best first.
    pub ranking: Vec<Fit>,
    /// Pairs of candidates whose signatures on the items are nearly parallel (|cos| > 0.95).
    pub confounded: Vec<(String, String, f64)>,
    pub gap_before: f64,
    pub gap_after: f64,
    pub gap_before_by_stage: std::collections::BTreeMap<String, f64>,
    pub gap_after_by_stage: std::collections::BTreeMap<String, f64>,
    /// Explanations that lowered the gap but leave it significant.
    pub partial: Vec<String>,
    pub before: Comparison,
    pub after: Comparison,
}

/// Items a stage is judged on.
fn stage_keep(stage: Stage) -> impl Fn(&str) -> bool {
    move |m: &str| match stage {
        Stage::Environment => Method::is_mooring(m),
        Stage::Dp => Method::is_dp(m),
    }
}

fn stage_name(stage: Stage) -> &'static str {
    match stage {
        Stage::Environment => "environment",
        Stage::Dp => "dp",
    }
}

/// Whether mean(z^2) over n items is significantly above 1 (chi-square 95% quantile, Wilson-Hilferty).
pub fn significant(sum_z2: f64, n: usize) -> bool {
    if n == 0 {
        return false;
    }
    let k = n as f64;
    let q = k * (1.0 - 2.0 / (9.0 * k) + 1.645 * (2.0 / (9.0 * k)).sqrt()).powi(3);
    sum_z2 > q
}

/// Two AICc gains that the fit's own precision cannot order (0.05, or 0.1% of the larger).
fn near_tie(a: f64, b: f64) -> bool {
    (a - b).abs() < 0.05f64.max(1e-3 * a.abs().max(b.abs()))
}

/// Gain in (quasi-)AICc of a model with `k1` parameters and misfit `s1` over one with `k0` and
/// `s0`, on `n` items. The misfit is divided by the overdispersion c = max(1, s1 / (n - k1)) of
/// the larger model (QAICc, Burnham & Anderson 2002, section 6.2): where the model leaves a gap
/// many times the stated uncertainties, a small improvement is not evidence.
fn qaicc_gain(s0: f64, k0: usize, s1: f64, k1: usize, n: usize) -> f64 {
    let c = (s1 / (n as f64 - k1 as f64).max(1.0)).max(1.0);
    aicc(s0 / c, k0, n) - aicc(s1 / c, k1, n)
}

fn aicc(sum_z2: f64, k: usize, n: usize) -> f64 {
    let (k, n) = (k as f64, n as f64);
    let corr = if n - k - 1.0 > 0.0 {
        2.0 * k * (k + 1.0) / (n - k - 1.0)
    } else {
        1e9
    };
    sum_z2 + 2.0 * k + corr
}

/// The evaluation engine: scenario + effects -> comparison, counting evaluations.
struct Evaluator<'a> {
    base: &'a Scenario,
    items: &'a [Item],
    unc: &'a Uncertainties,
    backend: &'a dyn Backend,
    seeds: &'a [u32],
    evaluations: std::cell::Cell<usize>,
    progress: &'a dyn Progress,
    /// For the DP stage: the moorings' measured / simulated ratio per (wind, heading, quantity)
    /// and its relative uncertainty. The moorings measure the load of the same sea, so DP force
    /// items are judged against the environment as the moorings saw it.
    load_reference: std::cell::RefCell<Option<LoadReference>>,
    /// Per item index: the seed-to-seed SD and seed count of the stage's starting model. Every
    /// candidate is judged with these, so a candidate cannot lower its z by making the simulation
    /// noisier.
    frozen_scatter: std::cell::RefCell<std::collections::HashMap<usize, (f64, usize)>>,
}

type LoadKey = (String, String, &'static str);
type LoadReference = std::collections::HashMap<LoadKey, (f64, f64)>;

impl Evaluator<'_> {
    fn run(&self, effects: &[Applied], items: &[usize]) -> Result<Comparison, CompareError> {
        Ok(self.run_seeds(effects, items)?.0)
    }

    /// The comparison on `items`, and each item's per-seed simulated values as the comparison
    /// used them (scaled by the moorings' load reference where it applies).
    fn run_seeds(&self, effects: &[Applied], items: &[usize]) -> Result<(Comparison, Vec<Vec<f64>>), CompareError> {
        self.evaluations.set(self.evaluations.get() + 1);
        let s = apply_all(self.base, effects);
        let mut subset: Vec<Item> = items.iter().map(|&i| self.items[i].clone()).collect();
        let mut per_seed = simulate_seeds(&s, &subset, self.seeds, self.backend, &|_| {})?;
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
        if let Some(reference) = self.load_reference.borrow().as_ref() {
            for ((it, v), seeds) in subset.iter_mut().zip(sim.iter_mut()).zip(per_seed.iter_mut()) {
                if !Method::is_dp(&it.method) || !it.quantity.is_force() {
                    continue;
                }
                if let Some(&(r, u_rel)) =
                    reference.get(&(it.wind.clone(), it.wave_heading.clone(), it.quantity.name()))
                {
                    v.0 *= r;
                    v.1 *= r;
                    seeds.iter_mut().for_each(|x| *x *= r);
                    // The sea's realisation is common to both methods: its scatter cancels, the
                    // moorings' measurement uncertainty enters instead.
                    it.single_record = false;
                    it.u_measurement = (it.u_measurement.powi(2) + (u_rel * v.0).powi(2)).sqrt();
                }
            }
        }
        Ok((compare(&subset, &sim, self.unc), per_seed))
    }

    /// Keep the scatter of `cmp` (the items `idx`) for the evaluations that follow.
    fn freeze(&self, idx: &[usize], cmp: &Comparison) {
        let n = self.seeds.len();
        let mut f = self.frozen_scatter.borrow_mut();
        for (&i, r) in idx.iter().zip(&cmp.items) {
            // u_MC = sd / sqrt(n): recover the scatter the comparison used.
            f.insert(i, (r.u_monte_carlo * (n as f64).sqrt(), n));
        }
    }

    /// The moorings' view of the load with the environment effects so far.
    fn set_load_reference(&self, fixed: &[Applied], moorings: &[usize]) -> Result<(), CompareError> {
        *self.load_reference.borrow_mut() = None;
        if moorings.is_empty() {
            return Ok(());
        }
        let cmp = self.run(fixed, moorings)?;
        let mut acc: std::collections::HashMap<LoadKey, Vec<(f64, f64)>> = Default::default();
        for (i, r) in moorings.iter().zip(&cmp.items) {
            let it = &self.items[*i];
            // Only loads well above the reporting resolution say something about the ratio.
            if it.quantity.is_force()
                && r.simulated.abs() > 3.0 * it.u_measurement
                && r.measured.abs() > 3.0 * it.u_measurement
            {
                acc.entry((it.wind.clone(), it.wave_heading.clone(), it.quantity.name()))
                    .or_default()
                    .push((r.measured / r.simulated, it.u_measurement / r.measured.abs()));
            }
        }
        let map = acc
            .into_iter()
            .map(|(k, v)| {
                let n = v.len() as f64;
                let r = v.iter().map(|x| x.0).sum::<f64>() / n;
                let u = (v.iter().map(|x| x.1 * x.1).sum::<f64>()).sqrt() / n;
                (k, (r, u))
            })
            .collect();
        *self.load_reference.borrow_mut() = Some(map);
        Ok(())
    }
}

fn to_unit(p: &crate::scenario::effects::Param, x: f64) -> f64 {
    if p.log {
        (x.ln() - p.lo.ln()) / (p.hi.ln() - p.lo.ln())
    } else {
        (x - p.lo) / (p.hi - p.lo)
    }
}

fn from_unit(p: &crate::scenario::effects::Param, t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    let x = if p.log {
        (p.lo.ln() + t * (p.hi.ln() - p.lo.ln())).exp()
    } else {
        p.lo + t * (p.hi - p.lo)
    };
    x.clamp(p.lo, p.hi)
}

/// Minimise `f` over t in [0, 1]: a coarse grid, then golden-section around the best point.
fn minimise_1d(f: &mut dyn FnMut(f64) -> f64, grid: usize, refine: usize) -> (f64, f64) {
    let pts: Vec<f64> = (0..grid).map(|i| i as f64 / (grid - 1).max(1) as f64).collect();
    let vals: Vec<f64> = pts.iter().map(|&t| f(t)).collect();
    let (ib, _) = vals.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1)).unwrap();
    let h = 1.0 / (grid - 1).max(1) as f64;
    let (mut a, mut b) = ((pts[ib] - h).max(0.0), (pts[ib] + h).min(1.0));
    let g = 0.618_033_988_75;
    let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..refine {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = f(d);
        }
    }
    let mut best = (pts[ib], vals[ib]);
    for (t, v) in [(c, fc), (d, fd)] {
        if v < best.1 {
            best = (t, v);
        }
    }
    best
}

fn applied(c: &Candidate, values: &[f64], fixed: &[Applied]) -> Vec<Applied> {
    let pairs: Vec<(&str, f64)> = c.free.iter().copied().zip(values.iter().copied()).collect();
    let mut v = fixed.to_vec();
    v.push(Applied::new(c.effect.name, &pairs).expect("fitted values are within bounds"));
    v
}

/// Fit a candidate's free parameters (coordinate descent of 1-D searches) on `items`; returns the
/// values and the sum of z^2.
fn fit_values(
    ev: &Evaluator,
    c: &Candidate,
    fixed: &[Applied],
    items: &[usize],
    opts: &Options,
) -> Result<(Vec<f64>, f64), CompareError> {
    let params: Vec<&crate::scenario::effects::Param> = c
        .free
        .iter()
        .map(|n| c.effect.params.iter().find(|p| p.name == *n).unwrap())
        .collect();
    let mut x: Vec<f64> = params.iter().map(|p| p.neutral.clamp(p.lo, p.hi)).collect();
    let mut best = f64::INFINITY;
    let rounds = if params.len() > 1 { 2 } else { 1 };
    let mut err = None;
    for _ in 0..rounds {
        for j in 0..params.len() {
            let mut f = |t: f64| {
                let mut xv = x.clone();
                xv[j] = from_unit(params[j], t);
                match ev.run(&applied(c, &xv, fixed), items) {
                    Ok(cmp) => cmp.sum_z2(|_| true).0,
                    Err(e) => {
                        err = Some(e);
                        f64::INFINITY
                    }
                }
            };
            let (t, v) = minimise_1d(&mut f, opts.grid, opts.refine);
            if let Some(e) = err.take() {
                return Err(e);
            }
            x[j] = from_unit(params[j], t);
            best = v;
        }
    }
    Ok((x, best))
}

/// Covariance of the standardised residuals z_i = (S_i - D_i) / u_i of `cmp` (items `idx`),
/// with the correlations the items share: the Monte Carlo errors of all items (every item is
/// simulated with the same seeds, so the same seas), the one-record scatter of items measured in
/// the same record (same method, wind and heading), and the measurement errors of items that
/// name the same `sea` (means over the same realisations, e.g. twin data). Correlations are the
/// seed-to-seed correlations of the simulated per-seed values.
fn residual_covariance(
    ev: &Evaluator,
    idx: &[usize],
    cmp: &Comparison,
    per_seed: &[Vec<f64>],
) -> nalgebra::DMatrix<f64> {
    let n = idx.len();
    let stats: Vec<(f64, f64)> = per_seed
        .iter()
        .map(|v| {
            let (m, sd, _) = mean_sd_n(v);
            (m, sd)
        })
        .collect();
    let corr = |i: usize, j: usize| -> f64 {
        if i == j {
            return 1.0;
        }
        let (a, b) = (&per_seed[i], &per_seed[j]);
        let (sa, sb) = (stats[i].1, stats[j].1);
        if a.len() < 2 || sa <= 0.0 || sb <= 0.0 {
            return 0.0;
        }
        let c: f64 = a
            .iter()
            .zip(b)
            .map(|(x, y)| (x - stats[i].0) * (y - stats[j].0))
            .sum::<f64>()
            / (a.len() - 1) as f64;
        (c / (sa * sb)).clamp(-1.0, 1.0)
    };
    let mut c = nalgebra::DMatrix::zeros(n, n);
    for i in 0..n {
        for j in 0..n {
            let (a, b) = (&cmp.items[i], &cmp.items[j]);
            let (ia, ib) = (&ev.items[idx[i]], &ev.items[idx[j]]);
            let rho = corr(i, j);
            let same_record = ia.method == ib.method && ia.wind == ib.wind && ia.wave_heading == ib.wave_heading;
            let mut v =
                rho * a.u_monte_carlo * b.u_monte_carlo + rho * a.u_record * b.u_record * f64::from(same_record);
            if i == j {
                v += a.u_measurement.powi(2) + a.u_input.powi(2);
            } else if !ia.sea.is_empty() && ia.sea == ib.sea {
                v += rho * a.u_measurement * b.u_measurement;
            }
            c[(i, j)] = v / (a.u * b.u);
        }
    }
    c
}

/// 95% intervals of the fitted parameters: the sandwich covariance of the weighted least-squares
/// fit, (J'J)^-1 J' C J (J'J)^-1, with J the residuals' Jacobian in the parameters' search scale
/// (central differences) and C their covariance with the correlations of shared seas
/// ([`residual_covariance`]); times mean(z^2) per degree of freedom when the fit leaves more misfit
/// than the uncertainties allow. A parameter the items do not constrain gets its whole range.
fn sandwich_intervals(
    ev: &Evaluator,
    c: &Candidate,
    fixed: &[Applied],
    idx: &[usize],
    x: &[f64],
    best: f64,
) -> Result<Vec<[f64; 2]>, CompareError> {
    let params: Vec<&crate::scenario::effects::Param> = c
        .free
        .iter()
        .map(|n| c.effect.params.iter().find(|p| p.name == *n).unwrap())
        .collect();
    let (n, k) = (idx.len(), params.len());
    let (cmp, per_seed) = ev.run_seeds(&applied(c, x, fixed), idx)?;
    let t0: Vec<f64> = params.iter().zip(x).map(|(p, &v)| to_unit(p, v)).collect();
    let u: Vec<f64> = cmp.items.iter().map(|r| r.u).collect();
    let h = 0.03;
    let mut jac = nalgebra::DMatrix::zeros(n, k);
    for j in 0..k {
        let (a, b) = ((t0[j] - h).max(0.0), (t0[j] + h).min(1.0));
        let at = |t: f64| -> Result<Vec<f64>, CompareError> {
            let mut xv = x.to_vec();
            xv[j] = from_unit(params[j], t);
            Ok(ev
                .run(&applied(c, &xv, fixed), idx)?
                .items
                .iter()
                .map(|r| r.simulated)
                .collect())
        };
        let (sa, sb) = (at(a)?, at(b)?);
        for i in 0..n {
            jac[(i, j)] = (sb[i] - sa[i]) / ((b - a) * u[i]);
        }
    }
    let cov = residual_covariance(ev, idx, &cmp, &per_seed);
    let jtj = jac.transpose() * &jac;
    let Some(inv) = jtj.clone().try_inverse().filter(|_| jtj.determinant().abs() > 1e-12) else {
        return Ok(params.iter().map(|p| [p.lo, p.hi]).collect());
    };
    let birge = (best / (n.saturating_sub(k)).max(1) as f64).max(1.0);
    let v = &inv * jac.transpose() * cov * &jac * &inv * birge;
    Ok((0..k)
        .map(|j| {
            let half = 1.96 * v[(j, j)].max(0.0).sqrt();
            [from_unit(params[j], t0[j] - half), from_unit(params[j], t0[j] + half)]
        })
        .collect())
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
    let ev = Evaluator {
        base,
        items,
        unc,
        backend,
        seeds: &opts.seeds,
        evaluations: Default::default(),
        progress,
        load_reference: Default::default(),
        frozen_scatter: Default::default(),
    };
    let moorings: Vec<usize> = (0..items.len())
        .filter(|&i| Method::is_mooring(&items[i].method))
        .collect();
    let all: Vec<usize> = (0..items.len()).collect();
    let before = ev.run(&[], &all)?;
    let mut chosen: Vec<Fit> = Vec::new();
    let mut fixed: Vec<Applied> = Vec::new();
    let mut ranking = Vec::new();
    let mut confounded = Vec::new();
    let mut partial = Vec::new();
    let mut gap_before_by_stage = std::collections::BTreeMap::new();
    let mut gap_after_by_stage = std::collections::BTreeMap::new();
    let mut significant_left = false;
    for stage in [Stage::Environment, Stage::Dp] {
        let keep = stage_keep(stage);
        let idx: Vec<usize> = all.iter().copied().filter(|&i| keep(&items[i].method)).collect();
        if idx.is_empty() {
            continue;
        }
        let n = idx.len();
        if stage == Stage::Dp {
            ev.set_load_reference(&fixed, &moorings)?;
        }
        ev.frozen_scatter.borrow_mut().clear();
        let start = ev.run(&fixed, &idx)?;
        ev.freeze(&idx, &start);
        let (s0, _) = start.sum_z2(|_| true);
        gap_before_by_stage.insert(stage_name(stage).to_string(), s0 / n as f64);
        let st = StageFit {
            ev: &ev,
            stage,
            idx: idx.clone(),
            opts,
        };
        let mut current = s0;
        let mut fits: Vec<Fit> = Vec::new();
        if significant(s0, n) {
            let (ranked, signatures) = st.rank(&fixed, &start, s0)?;
            fits = ranked;
            confounded.extend(confounded_pairs(&fits, &signatures, opts));
            st.greedy(&fits, &mut fixed, &mut chosen, &mut current, &mut partial)?;
        }
        let end = ev.run(&fixed, &idx)?;
        let (s_end, _) = end.sum_z2(|_| true);
        gap_after_by_stage.insert(stage_name(stage).to_string(), s_end / n as f64);
        if significant(s_end, n) {
            significant_left = true;
            if chosen.iter().any(|f| f.stage == stage) {
                partial.push(format!(
                    "the {} stage gap is still significant after {} (mean z^2 {:.2} over {n} items)",
                    stage_name(stage),
                    chosen
                        .iter()
                        .filter(|f| f.stage == stage)
                        .map(|f| f.candidate.clone())
                        .collect::<Vec<_>>()
                        .join(" + "),
                    s_end / n as f64
                ));
            }
        }
        ranking.extend(fits);
    }
    *ev.load_reference.borrow_mut() = None;
    ev.frozen_scatter.borrow_mut().clear();
    ev.freeze(&all, &before);
    let after = ev.run(&fixed, &all)?;
    let verdict = if significant_left {
        "unexplained"
    } else if chosen.is_empty() {
        "none"
    } else {
        "named"
    };
    Ok(Diagnosis {
        verdict: verdict.to_string(),
        effects: chosen,
        ranking,
        confounded,
        gap_before: before.chi2,
        gap_after: after.chi2,
        gap_before_by_stage,
        gap_after_by_stage,
        partial,
        before,
        after,
    })
}

/// One stage of the diagnosis: its items, the effects already fixed and the options.
struct StageFit<'e, 'a> {
    ev: &'e Evaluator<'a>,
    stage: Stage,
    idx: Vec<usize>,
    opts: &'e Options,
}

impl StageFit<'_, '_> {
    /// Fit every candidate of the stage alone on top of `fixed`, from the stage's start
    /// (`start`, sum z^2 `s0`): the ranking, best first (near-ties keep the library's order), and
    /// each fit's signature (its change per item in units of u) for the confounding check.
    fn rank(
        &self,
        fixed: &[Applied],
        start: &Comparison,
        s0: f64,
    ) -> Result<(Vec<Fit>, Vec<(String, Vec<f64>)>), CompareError> {
        let (ev, stage, idx, opts, n) = (self.ev, self.stage, &self.idx, self.opts, self.idx.len());
        let mut fits: Vec<Fit> = Vec::new();
        let mut signatures: Vec<(String, Vec<f64>)> = Vec::new();
        for c in candidates(stage) {
            ev.progress.message(&format!(
                "{} stage: fitting {} ({} evaluations so far)",
                stage_name(stage),
                c.label(),
                ev.evaluations.get()
            ));
            let (x, s) = fit_values(ev, &c, fixed, &idx, opts)?;
            let k = c.free.len();
            let gain = qaicc_gain(s0, 0, s, k, n);
            let app = applied(&c, &x, fixed).pop().unwrap();
            let fitted = ev.run(&applied(&c, &x, fixed), &idx)?;
            signatures.push((
                c.label(),
                fitted
                    .items
                    .iter()
                    .zip(&start.items)
                    .map(|(a, b)| (a.simulated - b.simulated) / a.u)
                    .collect(),
            ));
            fits.push(Fit {
                candidate: c.label(),
                stage,
                applied: app,
                chi2_before: s0,
                chi2_after: s,
                items: n,
                k,
                aicc_gain: gain,
                interval: Default::default(),
                loho_improved: 0,
                loho_tried: 0,
                supported: false,
            });
        }
        // Best first; near-ties keep the library's order, so of two effects with
        // the same signature the first listed is named (and the pair flagged confounded).
        fits.sort_by(|a, b| {
            if near_tie(a.aicc_gain, b.aicc_gain) {
                std::cmp::Ordering::Equal
            } else {
                b.aicc_gain.total_cmp(&a.aicc_gain)
            }
        });
        Ok((fits, signatures))
    }

    /// Leave one heading out: refit without each heading and count the headings whose own gap
    /// falls; recorded in `fit`.
    fn leave_one_heading_out(&self, c: &Candidate, fixed: &[Applied], fit: &mut Fit) -> Result<(), CompareError> {
        let (ev, stage, idx, opts, items) = (self.ev, self.stage, &self.idx, self.opts, self.ev.items);
        let headings: Vec<String> = {
            let mut h: Vec<String> = idx.iter().map(|&i| items[i].wave_heading.clone()).collect();
            h.sort();
            h.dedup();
            h
        };
        if headings.len() > 1 {
            for h in &headings {
                let train: Vec<usize> = idx.iter().copied().filter(|&i| &items[i].wave_heading != h).collect();
                let test: Vec<usize> = idx.iter().copied().filter(|&i| &items[i].wave_heading == h).collect();
                ev.progress
                    .message(&format!("{} stage: leave out {h} for {}", stage_name(stage), c.label()));
                let (xh, _) = fit_values(
                    ev,
                    c,
                    fixed,
                    &train,
                    &Options {
                        refine: opts.refine / 2,
                        ..opts.clone()
                    },
                )?;
                let before_h = ev.run(fixed, &test)?.sum_z2(|_| true).0;
                let after_h = ev.run(&applied(c, &xh, fixed), &test)?.sum_z2(|_| true).0;
                fit.loho_tried += 1;
                if after_h < before_h {
                    fit.loho_improved += 1;
                }
            }
        }
        Ok(())
    }

    /// The intervals of a supported fit (sandwich), and whether the effect is told apart from its
    /// absence: some interval excludes its no-effect value. A fit that is not is listed in
    /// `partial` and loses its support.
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
        ev.progress
            .message(&format!("{} stage: intervals of {}", stage_name(stage), c.label()));
        for (p, iv) in c.free.iter().zip(sandwich_intervals(ev, c, fixed, idx, x, s)?) {
            fit.interval.insert(p.to_string(), iv);
        }
        // An effect whose every interval holds its no-effect value is not told
        // apart from its absence: never a name without support.
        let distinct = c.free.iter().any(|p| {
            let neutral = c
                .effect
                .params
                .iter()
                .find(|q| q.name == *p)
                .map_or(f64::NAN, |q| q.neutral);
            let [lo, hi] = fit.interval[*p];
            !(lo <= neutral && neutral <= hi)
        });
        if !distinct {
            fit.supported = false;
            partial.push(format!(
                "{} lowers the {} gap but its 95% interval holds the no-effect value ({})",
                fit.candidate,
                stage_name(stage),
                fit.interval
                    .iter()
                    .map(|(k, [a, b])| format!("{k} {a:.3} to {b:.3}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
            return Ok(false);
        }
        Ok(true)
    }

    /// Greedy: the best supported candidate of the ranking `fits`, then at most one more
    /// refitted on top of it. A candidate that fails the leave-one-heading-out check, or whose
    /// intervals hold its no-effect value, is listed in `partial` and the next one is tried. The
    /// named fits go to `chosen` and their effects to `fixed`; `current` is the stage's sum z^2.
    fn greedy(
        &self,
        fits: &[Fit],
        fixed: &mut Vec<Applied>,
        chosen: &mut Vec<Fit>,
        current: &mut f64,
        partial: &mut Vec<String>,
    ) -> Result<(), CompareError> {
        let (ev, stage, idx, opts, n) = (self.ev, self.stage, &self.idx, self.opts, self.idx.len());
        // Greedy: the best supported candidate, then at most one more refitted on top of it.
        // A candidate that fails the leave-one-heading-out check is listed as partial and
        // the next one is tried.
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
                    ev.progress
                        .message(&format!("{} stage: refitting {} on top", stage_name(stage), c.label()));
                    fit_values(ev, c, fixed, idx, opts)?
                };
                let gain = qaicc_gain(*current, k_before, s, k_before + c.free.len(), n);
                if gain > opts.min_aicc_gain {
                    pool.push((ci, x, s, gain));
                }
            }
            // Best first; near-ties keep the library order.
            pool.sort_by(|a, b| {
                if near_tie(a.3, b.3) {
                    a.0.cmp(&b.0)
                } else {
                    b.3.total_cmp(&a.3)
                }
            });
            let mut picked = false;
            for (ci, x, s, gain) in pool {
                let c = &cands[ci];
                let mut fit = fits.iter().find(|f| f.candidate == c.label()).unwrap().clone();
                fit.applied = applied(c, &x, fixed).pop().unwrap();
                fit.chi2_before = *current;
                fit.chi2_after = s;
                fit.aicc_gain = gain;
                self.leave_one_heading_out(c, fixed, &mut fit)?;
                fit.supported = fit.loho_tried == 0 || 2 * fit.loho_improved >= fit.loho_tried;
                if !fit.supported {
                    partial.push(format!(
                        "{} lowers the {} gap but fails the leave-one-heading-out check ({} of {} headings improved)",
                        fit.candidate,
                        stage_name(stage),
                        fit.loho_improved,
                        fit.loho_tried
                    ));
                    continue;
                }
                if !self.distinct(c, fixed, &x, s, &mut fit, partial)? {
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

/// Pairs of candidates that help and change the items alike (|cos| > 0.95 of their
/// signatures): the data cannot tell them apart.
fn confounded_pairs(fits: &[Fit], signatures: &[(String, Vec<f64>)], opts: &Options) -> Vec<(String, String, f64)> {
    let mut confounded = Vec::new();
    for i in 0..signatures.len() {
        for j in i + 1..signatures.len() {
            let (a, b) = (&signatures[i].1, &signatures[j].1);
            let dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
            let na = a.iter().map(|x| x * x).sum::<f64>().sqrt();
            let nb = b.iter().map(|x| x * x).sum::<f64>().sqrt();
            let helps = |l: &str| {
                fits.iter()
                    .any(|f| f.candidate == l && f.aicc_gain > opts.min_aicc_gain)
            };
            if na > 1.0
                && nb > 1.0
                && (dot / (na * nb)).abs() > 0.95
                && helps(&signatures[i].0)
                && helps(&signatures[j].0)
            {
                confounded.push((signatures[i].0.clone(), signatures[j].0.clone(), dot / (na * nb)));
            }
        }
    }
    confounded
}

/// `diagnosis.md`: the verdict, the ranking table and the gap per stage.
pub fn to_markdown(d: &Diagnosis, title: &str) -> String {
    let mut s = format!("# {title}\n\n**Verdict: {}**\n\n", d.verdict);
    for f in &d.effects {
        let iv: Vec<String> = f
            .interval
            .iter()
            .map(|(k, [lo, hi])| format!("{k} = {:.4} (95% {lo:.4} to {hi:.4})", f.applied.parameters[k]))
            .collect();
        s += &format!(
            "- `{}` ({:?} stage): {}; gap sum z^2 {:.1} -> {:.1} over {} items, QAICc gain {:.1}, leave-one-heading-out {}/{}\n",
            f.candidate,
            f.stage,
            iv.join(", "),
            f.chi2_before,
            f.chi2_after,
            f.items,
            f.aicc_gain,
            f.loho_improved,
            f.loho_tried
        );
    }
    for p in &d.partial {
        s += &format!("- partial: {p}\n");
    }
    for (a, b, c) in &d.confounded {
        s += &format!("- confounded: `{a}` and `{b}` change the items almost alike (cos {c:.3}); the data cannot tell them apart\n");
    }
    s += &format!(
        "\nGap mean(z^2), all items: {:.2} before, {:.2} after. By stage (before -> after): {}\n\n",
        d.gap_before,
        d.gap_after,
        d.gap_before_by_stage
            .iter()
            .map(|(k, v)| format!(
                "{k} {v:.2} -> {:.2}",
                d.gap_after_by_stage.get(k).copied().unwrap_or(f64::NAN)
            ))
            .collect::<Vec<_>>()
            .join(", ")
    );
    s += "## Candidates, best first per stage\n\n| stage | candidate | parameters | sum z^2 before | after | QAICc gain |\n|---|---|---|---|---|---|\n";
    for f in &d.ranking {
        let p: Vec<String> = f
            .applied
            .parameters
            .iter()
            .map(|(k, v)| format!("{k}={v:.4}"))
            .collect();
        s += &format!(
            "| {:?} | {} | {} | {:.1} | {:.1} | {:.1} |\n",
            f.stage,
            f.candidate,
            p.join(" "),
            f.chi2_before,
            f.chi2_after,
            f.aicc_gain
        );
    }
    s += "\n## Items before and after\n\n| method | wind | heading | quantity | D | S before | z before | S after | z after |\n|---|---|---|---|---|---|---|---|---|\n";
    for (a, b) in d.before.items.iter().zip(&d.after.items) {
        s += &format!(
            "| {} | {} | {} | {} | {:.4} | {:.4} | {:+.2} | {:.4} | {:+.2} |\n",
            a.method, a.wind, a.wave_heading, a.quantity, a.measured, a.simulated, a.z, b.simulated, b.z
        );
    }
    s
}

//! The missing-effect workflow (docs/physics.md section 10): find where simulation and
//! measurement disagree, name the effect from the library that explains it, add it, and show the
//! gap shrink. Three stages that never mix, in order: the environment on the methods that measure
//! the load directly (the moorings' items), propulsion on the DP force items against the
//! moorings' load, control on the DP position-SD items, each with the stages before it as
//! calibrated. Every stage screens every candidate whatever its omnibus test says; the support
//! rules (QAICc gain, leave-one-heading-out, an interval excluding the no-effect value) are the
//! guard. Every candidate is judged on the same seeds (common random numbers).

use crate::backend::Backend;
use crate::progress::Progress;
use crate::scenario::{Method, Scenario};

use super::compare::{compare, mean_sd_n, CompareError, Comparison};
use super::measured::{Item, Quantity, Uncertainties};
use super::memo::Memo;
use super::search;
use crate::scenario::effects::{apply_all, Applied, Effect, Stage, LIBRARY};

/// Settings of a diagnosis.
#[derive(Clone, Debug)]
pub struct Options {
    /// Seeds every candidate is simulated with.
    pub seeds: Vec<u32>,
    /// A candidate must lower QAICc by at least this much to be ranked, refined and pooled.
    pub min_aicc_gain: f64,
    /// The family-wise false-naming rate: on data with no effect, the chance that any of the
    /// candidates screened in the three stages is named (see [`naming_gain`]).
    pub family_alpha: f64,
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
            family_alpha: 0.05,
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
    /// The design effect of the items' shared seas on the fit's fall in misfit, and the QAICc
    /// gain with the fall divided by it, which names an effect (see `qaicc_gain_adjusted`);
    /// NaN where not computed (candidates that were not tried for a name).
    pub design_effect: f64,
    pub adjusted_gain: f64,
    /// 95% intervals per fitted parameter (sandwich covariance with the items' shared seas).
    pub interval: std::collections::BTreeMap<String, [f64; 2]>,
    /// The fitted parameters in the order of `covariance`.
    pub free: Vec<String>,
    /// The sandwich covariance of the fitted parameters in their search scale
    /// ([`crate::scenario::effects::Param::to_unit`]: 0 to 1 over the bounds, log for scale
    /// factors), the distribution `run --calibration` draws from; empty where the items do not
    /// constrain the fit or no interval was computed.
    pub covariance: Vec<Vec<f64>>,
    /// 95% profile-likelihood intervals per fitted parameter (the other parameters minimised
    /// over, approximately): where the misfit, divided by the fit's overdispersion, rises 3.84
    /// times the parameter's design effect above its minimum (see `profile_interval`).
    pub profile_interval: std::collections::BTreeMap<String, [f64; 2]>,
    /// A second optimum of a multi-parameter fit that fits alike (its sum z^2 / c within 2 of
    /// the best's) elsewhere in the parameter space, with its sum z^2; empty when there is none.
    pub alternative: std::collections::BTreeMap<String, f64>,
    pub alternative_chi2: f64,
    /// Held-out headings whose gap the fit (made without them) lowered, of those tried.
    pub loho_improved: usize,
    pub loho_tried: usize,
    pub supported: bool,
    /// Whether the fit was refined after its grid; false: screened out, its grid could not
    /// reach support (see [`SCREEN_MARGIN`]), and its values are the grid's best point.
    pub refined: bool,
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
    /// Candidates that fit about equally with correlated signatures: named together.
    pub families: Vec<Family>,
    /// Candidates that fit as well as a named one but change the items differently (neither its
    /// family nor confounded with it): the items cannot choose between them.
    pub rivals: Vec<Rival>,
    /// Per candidate parameter, the smallest size the stage's items could detect.
    pub detectability: Vec<Detectability>,
    /// The family-wise false-naming rate the names were judged at (`Options::family_alpha`).
    pub family_alpha: f64,
    /// The uncertainty file's facility floor: forces (N) and positions (m), model scale.
    pub facility_floor: [f64; 2],
    pub gap_before: f64,
    pub gap_after: f64,
    pub gap_before_by_stage: std::collections::BTreeMap<String, f64>,
    pub gap_after_by_stage: std::collections::BTreeMap<String, f64>,
    /// Explanations that lowered the gap but leave it significant.
    pub partial: Vec<String>,
    /// Per quantity, what the named effects leave unexplained after the fit.
    pub discrepancy: Vec<Discrepancy>,
    pub before: Comparison,
    pub after: Comparison,
}

/// The model discrepancy of one quantity after the fit (Kennedy & O'Hagan 2001, JRSS B 63: the
/// part of the gap between model and data no parameter explains): the method-of-moments variance
/// sigma_d^2 = max(0, mean(e^2 - u^2)) over the quantity's items, e the error after the named
/// effects and u its stated uncertainty (measurement, record, Monte Carlo, input).
/// `run --calibration` adds it to the predictive intervals of the same summary metric.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Discrepancy {
    /// The measured quantity (`mean_fx`, ...) and the summary metric it is (`mean_fx_n`, ...).
    pub quantity: String,
    pub metric: String,
    pub items: usize,
    /// sigma_d in campaign units (N or m) and at full scale (Froude).
    pub sd: f64,
    pub unit: String,
    pub sd_full_scale: f64,
}

/// [`Discrepancy`] per quantity of `after`'s items, in the order of first appearance.
pub fn discrepancy(after: &Comparison, items: &[Item], to_full: crate::units::Froude) -> Vec<Discrepancy> {
    let mut out: Vec<Discrepancy> = Vec::new();
    let mut quantities: Vec<Quantity> = Vec::new();
    for it in items {
        if !quantities.contains(&it.quantity) {
            quantities.push(it.quantity);
        }
    }
    for q in quantities {
        let excess: Vec<f64> = after
            .items
            .iter()
            .zip(items)
            .filter(|(_, it)| it.quantity == q)
            .map(|(r, _)| r.error * r.error - r.u * r.u)
            .collect();
        let var = (excess.iter().sum::<f64>() / excess.len().max(1) as f64).max(0.0);
        let sd = var.sqrt();
        out.push(Discrepancy {
            quantity: q.name().to_string(),
            metric: q.metric().to_string(),
            items: excess.len(),
            sd,
            unit: q.unit().to_string(),
            sd_full_scale: match q {
                Quantity::SdPosition => to_full.length(sd),
                Quantity::MeanHeading => sd,
                _ => to_full.force(sd),
            },
        });
    }
    out
}

/// A family: candidates of one stage that fit about equally (QAICc within
/// [`FAMILY_AICC`] of the best) and change the items alike (signature |cos| > [`FAMILY_COS`]).
#[derive(Clone, Debug, serde::Serialize)]
pub struct Family {
    pub stage: Stage,
    /// Best first.
    pub members: Vec<String>,
    /// The common size: the relative change of the stage's simulated items' magnitudes (percent,
    /// weighted least squares) at the best member's fit, and at the ends of its 95% interval.
    pub size_percent: f64,
    pub size_interval_percent: [f64; 2],
    /// The item where the best and the most different member differ most, and by how much (u).
    pub separating_item: String,
    pub separation_u: f64,
}

/// A candidate that fits the stage's items about as well as a named one (QAICc within
/// [`RIVAL_AICC`], each fitted alone from the stage's start) without being its family or
/// confounded with it: a different explanation the items support as much.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Rival {
    pub stage: Stage,
    pub named: String,
    pub rival: String,
    /// QAICc gain of the rival less that of the named candidate (negative: the rival fits better).
    pub gain_difference: f64,
}

/// The rivals of the named candidates `chosen` of `stage` among its ranked `fits`: per other
/// effect (its best variant), a positive QAICc gain within [`RIVAL_AICC`] of the named one's,
/// unless a family or a confounded pair already holds both.
pub fn rivals(
    stage: Stage,
    fits: &[Fit],
    chosen: &[Fit],
    families: &[Family],
    confounded: &[(String, String, f64)],
) -> Vec<Rival> {
    let together = |a: &str, b: &str| {
        families
            .iter()
            .any(|f| f.members.iter().any(|m| m == a) && f.members.iter().any(|m| m == b))
            || confounded
                .iter()
                .any(|(x, y, _)| (x == a && y == b) || (x == b && y == a))
    };
    let mut out: Vec<Rival> = Vec::new();
    for named in chosen.iter().filter(|f| f.stage == stage) {
        let Some(alone) = fits.iter().find(|f| f.candidate == named.candidate) else {
            continue;
        };
        for f in fits {
            let d = f.aicc_gain - alone.aicc_gain;
            if f.stage != stage
                || f.aicc_gain <= 0.0
                || d < -RIVAL_AICC
                || chosen.iter().any(|c| c.applied.name == f.applied.name)
                || together(&named.candidate, &f.candidate)
            {
                continue;
            }
            // One rival per effect: its best-fitting variant.
            let same_effect = out.iter_mut().find(|r| {
                r.named == named.candidate
                    && fits
                        .iter()
                        .any(|g| g.candidate == r.rival && g.applied.name == f.applied.name)
            });
            match same_effect {
                Some(r) if r.gain_difference >= d => {}
                Some(r) => {
                    r.rival = f.candidate.clone();
                    r.gain_difference = d;
                }
                None => out.push(Rival {
                    stage,
                    named: named.candidate.clone(),
                    rival: f.candidate.clone(),
                    gain_difference: d,
                }),
            }
        }
    }
    out
}

/// The smallest size of one candidate parameter the stage's items could detect: the distance
/// from the no-effect value at which the change it makes, d_i = (S_i - S_i,0) / u_i, moves the
/// least-squares score along itself by d'd / sqrt(d'Cd) = [`detectable_z`] standard deviations
/// (the family-wise naming test of one parameter with 80% power; C the residuals' correlation
/// with shared seas, so a change common to items that share a sea counts once), searched
/// toward `toward`.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Detectability {
    pub stage: Stage,
    pub candidate: String,
    pub parameter: String,
    pub neutral: f64,
    pub toward: f64,
    /// None: not detectable anywhere in the parameter's range.
    pub smallest: Option<f64>,
    pub unit: String,
}

/// QAICc difference within which two candidates fit about equally: the same margin a candidate
/// needs over no effect at all (`Options::min_aicc_gain`), so a correlated rival that close
/// cannot be set aside by the standard that named the best (Burnham & Anderson 2002, section
/// 2.6: differences below 4 leave real support for both).
pub const FAMILY_AICC: f64 = 4.0;

/// How far (QAICc units) below the support threshold, or below the best candidate's reach less
/// [`FAMILY_AICC`], a candidate's grid may be (by the parabolic estimate of what refinement
/// could still gain, [`search::Scan::attainable`]) and still be refined: a margin for an
/// estimate that is not exact where the misfit is not quadratic.
pub const SCREEN_MARGIN: f64 = 2.0;
/// Signature correlation above which two candidates change the items alike.
pub const FAMILY_COS: f64 = 0.9;
/// QAICc difference within which another candidate is a rival of a named one: 2 ln 9 = 4.39,
/// where the evidence ratio exp(delta / 2) of the pair reaches 9 to 1 (the named one's Akaike
/// weight within the pair 0.9; Burnham & Anderson 2002, Model Selection and Multimodel
/// Inference, sections 2.6 and 2.9: differences up to 2 leave substantial support for both, 4
/// to 7 considerably less). A name is confident only where the items favour it at least 9 to 1
/// over each other explanation. Until 2026-12-21 this was 2 (evidence ratio 2.7), which let a
/// wrong name through at 3 to 1 (the benchmark's twin 217: `wind_scale` 2.2 ahead of `current`
/// on a twin hiding neither).
pub const RIVAL_AICC: f64 = 4.394_449_154_672_439;

/// Items a stage is judged on.
fn stage_keep(stage: Stage) -> impl Fn(&Item) -> bool {
    move |it: &Item| match stage {
        Stage::Environment => Method::is_mooring(&it.method),
        Stage::Propulsion => Method::is_dp(&it.method) && it.quantity != Quantity::SdPosition,
        Stage::Control => Method::is_dp(&it.method) && it.quantity == Quantity::SdPosition,
    }
}

fn stage_name(stage: Stage) -> &'static str {
    stage.name()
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
    qaicc_gain_adjusted(s0, k0, s1, k1, n, 1.0)
}

/// [`qaicc_gain`] with the misfit's fall divided by `kappa`, the design effect of the items'
/// shared seas along the fitted change (see [`Sandwich::gain_design_effect`]): correlated
/// errors let a fit lower sum z^2 by about kappa times what independent ones would, so the
/// likelihood-ratio part of the gain is divided by it (the magnitude adjustment of an
/// independence likelihood, Chandler & Bate 2007, Biometrika 94, section 3.4; Rotnitzky &
/// Jewell 1990 for several parameters). `kappa` = 1 is [`qaicc_gain`].
fn qaicc_gain_adjusted(s0: f64, k0: usize, s1: f64, k1: usize, n: usize, kappa: f64) -> f64 {
    let c = (s1 / (n as f64 - k1 as f64).max(1.0)).max(1.0);
    let penalty = aicc(0.0, k1, n) - aicc(0.0, k0, n);
    (s0 - s1) / (c * kappa) - penalty
}

/// The root noncentrality at which a one-parameter change is named with 80% power: the root of
/// the family-wise naming quantile, chi-square(1) at 1 - alpha / m ([`naming_gain`]), plus 0.84
/// (2.94 + 0.84 = 3.78 at alpha = 5% and m = 15).
pub fn detectable_z(alpha: f64) -> f64 {
    use statrs::distribution::{ContinuousCDF, Normal};
    let m = family_size().max(1) as f64;
    Normal::standard().inverse_cdf(1.0 - alpha / (2.0 * m)) + 0.84
}

/// Candidates the diagnosis screens, all stages together: the size of the family that
/// [`naming_gain`] guards.
pub fn family_size() -> usize {
    Stage::ALL.iter().map(|s| candidates(*s).len()).sum()
}

/// The QAICc gain after the design effect ([`qaicc_gain_adjusted`]) that names a candidate with
/// `k` parameters on top of `k0` on `n` items: its adjusted fall in misfit must pass the
/// chi-square(k) quantile at 1 - `alpha` / m, m = [`family_size`] (a Bonferroni bound on the
/// family-wise error: with no effect in the data, any of the m candidates is named with
/// probability at most `alpha`; Bonferroni 1936, Holm 1979, Scand. J. Statist. 6). Each
/// candidate at QAICc gain 4 alone passes at about 1.3% (chi-square(1) above 6.2), which over
/// the 15 candidates named something in 3 of 16 null twins of the benchmark
/// (docs/diagnosis-benchmark.md); at m = 15 and alpha = 5% the fall must pass 8.6 (k = 1) or
/// 11.4 (k = 2). Never below `floor` (the ranking's own threshold).
pub fn naming_gain(k: usize, k0: usize, n: usize, alpha: f64, floor: f64) -> f64 {
    use statrs::distribution::{ChiSquared, ContinuousCDF};
    let m = family_size().max(1) as f64;
    let q = ChiSquared::new(k.max(1) as f64)
        .map(|d| d.inverse_cdf(1.0 - alpha / m))
        .unwrap_or(f64::INFINITY);
    let penalty = aicc(0.0, k0 + k, n) - aicc(0.0, k0, n);
    (q - penalty).max(floor)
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
    /// Every realisation simulated once (see [`Memo`]).
    memo: &'a Memo<'a>,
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
/// Per key: the measured / simulated ratio per seed (measured over that seed's simulated load)
/// and the ratio's relative uncertainty.
type LoadReference = std::collections::HashMap<LoadKey, (Vec<f64>, f64)>;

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
        let mut per_seed = self.memo.simulate_seeds(&s, &subset, self.seeds, self.backend)?;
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
        let (cmp, per_seed) = self.run_seeds(fixed, moorings)?;
        type Entry = (Vec<f64>, f64);
        let mut acc: std::collections::HashMap<LoadKey, Vec<Entry>> = Default::default();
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

fn applied(c: &Candidate, values: &[f64], fixed: &[Applied]) -> Vec<Applied> {
    let pairs: Vec<(&str, f64)> = c.free.iter().copied().zip(values.iter().copied()).collect();
    let mut v = fixed.to_vec();
    v.push(Applied::new(c.effect.name, &pairs).expect("fitted values are within bounds"));
    v
}

/// Fit a candidate's free parameters on `items`; returns the values and the sum of z^2: the
/// best optimum of [`fit_global`].
fn fit_values(
    ev: &Evaluator,
    c: &Candidate,
    fixed: &[Applied],
    items: &[usize],
    opts: &Options,
) -> Result<(Vec<f64>, f64), CompareError> {
    let optima = fit_global(ev, c, fixed, items, opts)?;
    Ok(optima.into_iter().next().expect("at least one optimum"))
}

/// Grid points per axis of a candidate with `k` free parameters: `opts.grid` for one, at
/// most 5 (and at least 3) per axis for several.
fn grid_points(k: usize, opts: &Options) -> usize {
    if k == 1 {
        opts.grid
    } else {
        opts.grid.clamp(3, 5)
    }
}

/// The coarse grid of candidate `c`: [`grid_points`] per bounded parameter; a periodic one (a
/// direction) gets twice the intervals, none repeated (8 directions 45 deg apart where a bounded
/// axis has 5 points), so a basin between the bounded grid's 90 deg steps is not missed.
fn grid_axes(c: &Candidate, opts: &Options) -> Vec<search::Axis> {
    let g = grid_points(c.free.len(), opts);
    free_params(c)
        .iter()
        .map(|p| search::Axis {
            points: if p.periodic { 2 * (g - 1) } else { g },
            periodic: p.periodic,
        })
        .collect()
}

/// Run `body` with the residuals of candidate `c` on `items` in the search scale (the items'
/// z at the point t, one coordinate per free parameter; their sum of squares is the misfit);
/// the first simulation error met is returned instead of its result.
fn with_residuals<R>(
    ev: &Evaluator,
    c: &Candidate,
    fixed: &[Applied],
    items: &[usize],
    body: impl FnOnce(&mut search::Residuals) -> R,
) -> Result<R, CompareError> {
    let params = free_params(c);
    let err: std::cell::RefCell<Option<CompareError>> = Default::default();
    let mut residuals = |t: &[f64]| -> Vec<f64> {
        if err.borrow().is_some() {
            return vec![f64::INFINITY];
        }
        let xv: Vec<f64> = params.iter().zip(t).map(|(p, &ti)| p.from_unit(ti)).collect();
        match ev.run(&applied(c, &xv, fixed), items) {
            Ok(cmp) => cmp.items.iter().map(|r| r.z).collect(),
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

/// [`with_residuals`] with the misfit, sum z^2, alone.
fn with_misfit<R>(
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

fn free_params(c: &Candidate) -> Vec<&'static crate::scenario::effects::Param> {
    c.free
        .iter()
        .map(|n| c.effect.params.iter().find(|p| p.name == *n).unwrap())
        .collect()
}

/// Points t of the search scale as parameter values of `c`.
fn values_of(c: &Candidate, t: &[f64]) -> Vec<f64> {
    free_params(c).iter().zip(t).map(|(p, &ti)| p.from_unit(ti)).collect()
}

/// The optima of a candidate's fit on `items`, best first: a coarse grid over the parameters'
/// search box ([`grid_points`]), then Brent refinement ([`search::refine`]) of the best grid
/// minimum (one parameter) or of the two best local minima, two sweeps of the coordinates
/// (several), so a fit that has two basins (a current's speed against its direction, per-axis
/// factors) finds both.
fn fit_global(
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

/// How much worse (sum z^2) than the best grid minimum a second basin's grid minimum may be
/// and still be refined: three times the window in which two optima are said to fit alike
/// (2 overdispersions, see `rank`), for a grid's coarseness.
fn second_basin_window(sc: &search::Scan, n: usize) -> f64 {
    let best = sc.values.iter().copied().fold(f64::INFINITY, f64::min);
    6.0 * (best / (n.saturating_sub(sc.k)).max(1) as f64).max(1.0)
}

/// A candidate refitted from a known fit `x` (on fewer items, or on top of another effect):
/// Brent along each coordinate within two grid steps of it (see [`search::refine_from`]).
fn fit_from(
    ev: &Evaluator,
    c: &Candidate,
    fixed: &[Applied],
    items: &[usize],
    x: &[f64],
    sweeps: usize,
    opts: &Options,
) -> Result<(Vec<f64>, f64), CompareError> {
    let k = c.free.len();
    let t0: Vec<f64> = free_params(c).iter().zip(x).map(|(p, &v)| p.to_unit(v)).collect();
    let reach = 2.0 / (grid_points(k, opts) - 1).max(1) as f64;
    let periodic: Vec<bool> = free_params(c).iter().map(|p| p.periodic).collect();
    let (t, v) = with_misfit(ev, c, fixed, items, |m| {
        search::refine_from(m, &t0, &periodic, reach, sweeps, opts.refine)
    })?;
    Ok((values_of(c, &t), v))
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
) -> Result<Sandwich, CompareError> {
    let params: Vec<&crate::scenario::effects::Param> = c
        .free
        .iter()
        .map(|n| c.effect.params.iter().find(|p| p.name == *n).unwrap())
        .collect();
    let (n, k) = (idx.len(), params.len());
    let (cmp, per_seed) = ev.run_seeds(&applied(c, x, fixed), idx)?;
    let t0: Vec<f64> = params.iter().zip(x).map(|(p, &v)| p.to_unit(v)).collect();
    let u: Vec<f64> = cmp.items.iter().map(|r| r.u).collect();
    let h = 0.03;
    let mut jac = nalgebra::DMatrix::zeros(n, k);
    for j in 0..k {
        let (a, b) = if params[j].periodic {
            (t0[j] - h, t0[j] + h)
        } else {
            ((t0[j] - h).max(0.0), (t0[j] + h).min(1.0))
        };
        let at = |t: f64| -> Result<Vec<f64>, CompareError> {
            let mut xv = x.to_vec();
            xv[j] = params[j].from_unit(t);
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
        return Ok(Sandwich {
            intervals: params.iter().map(|p| [p.lo, p.hi]).collect(),
            design_effect: vec![1.0; k],
            gain_design_effect: 1.0,
            covariance: Vec::new(),
        });
    };
    let birge = (best / (n.saturating_sub(k)).max(1) as f64).max(1.0);
    let meat = jac.transpose() * cov * &jac;
    let robust = &inv * &meat * &inv;
    let v = &robust * birge;
    let gain_design_effect = gain_design_effect(&inv, &meat);
    Ok(Sandwich {
        gain_design_effect,
        intervals: (0..k)
            .map(|j| {
                let half = 1.96 * v[(j, j)].max(0.0).sqrt();
                if params[j].periodic && half >= 0.5 {
                    // Not bounded within a turn: every direction.
                    return [params[j].lo, params[j].hi];
                }
                [
                    params[j].interval_end(t0[j] - half),
                    params[j].interval_end(t0[j] + half),
                ]
            })
            .collect(),
        design_effect: (0..k)
            .map(|j| (robust[(j, j)] / inv[(j, j)].max(1e-300)).max(1e-6))
            .collect(),
        covariance: (0..k).map(|i| (0..k).map(|j| v[(i, j)]).collect()).collect(),
    })
}

/// The design effect of a k-parameter fit's fall in misfit, trace((J'J)^-1 J'CJ) / k, from
/// `inv` = (J'J)^-1 and `meat` = J'CJ, at least 1 (see [`Sandwich::gain_design_effect`]).
fn gain_design_effect(inv: &nalgebra::DMatrix<f64>, meat: &nalgebra::DMatrix<f64>) -> f64 {
    ((inv * meat).trace() / inv.nrows().max(1) as f64).max(1.0)
}

/// Sandwich intervals per parameter, and each parameter's design effect, the sandwich variance
/// over the independence one ((H^-1 J'CJ H^-1)_jj / (H^-1)_jj, H = J'J; J'CJ / J'J for one
/// parameter): how much the items' shared seas widen the interval over independent items (it
/// calibrates the profile).
struct Sandwich {
    intervals: Vec<[f64; 2]>,
    design_effect: Vec<f64>,
    /// The design effect of the fit's fall in misfit: trace((J'J)^-1 J'CJ) / k, the mean factor
    /// by which the shared seas' correlations enlarge what a k-parameter fit to pure error
    /// lowers sum z^2 by (E = k for independent items; Rotnitzky & Jewell 1990, Biometrika 77).
    /// At least 1: a correlation estimated below zero from a few seeds is not taken as evidence.
    gain_design_effect: f64,
    /// In the search scale, k x k (empty where J'J is singular).
    covariance: Vec<Vec<f64>>,
}

/// 95% profile-likelihood interval of parameter `j` of a candidate fitted at `x` with misfit
/// `best` on `idx`: the values where sum z^2 / c, minimised over the other parameters, rises
/// 3.84 kappa_j above its minimum, c = max(1, best / (n - k)) the fit's overdispersion and
/// kappa_j the design effect of the items' shared seas on parameter j (the independence
/// likelihood's magnitude adjustment, Chandler & Bate 2007, Biometrika 94; it matches the
/// sandwich interval where the response is linear and follows the response's bend where it is
/// not; Venzon & Moolgavkar 1988 for the profile search). Each side steps out in the search
/// scale (first by the sandwich interval's half-width on that side, then doubling) until the
/// misfit passes the threshold (or the bound is reached, which then is the end; half a turn for
/// a direction) and finds the crossing by two steps of regula falsi on the root of the rise.
/// At each point the other parameters are minimised over by a parabola about their minimum at
/// the point before (the profile moves them little from one point to the next): three points a
/// conditional standard deviation apart and the vertex, then again a quarter as wide
/// ([`search::parabolic_min`]).
fn profile_interval(
    ev: &Evaluator,
    c: &Candidate,
    fixed: &[Applied],
    idx: &[usize],
    x: &[f64],
    best: f64,
    sw: &Sandwich,
    j: usize,
) -> Result<[f64; 2], CompareError> {
    let params = free_params(c);
    let (n, k) = (idx.len(), params.len());
    let p = params[j];
    let od = (best / (n.saturating_sub(k)).max(1) as f64).max(1.0);
    let target = best / od + 3.84 * sw.design_effect[j];
    let t0: Vec<f64> = params.iter().zip(x).map(|(q, &v)| q.to_unit(v)).collect();
    let others: Vec<usize> = (0..k).filter(|&o| o != j).collect();
    // Each other parameter's step: its standard deviation given parameter j (sandwich, search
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
    // The first step each side is the sandwich interval's half-width there (where the profile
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
    let ev = Evaluator {
        base,
        items,
        unc,
        backend,
        seeds: &opts.seeds,
        memo,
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
    let mut families = Vec::new();
    let mut rivals_found = Vec::new();
    let mut detectability = Vec::new();
    let mut significant_left = false;
    for stage in Stage::ALL {
        let keep = stage_keep(stage);
        let idx: Vec<usize> = all.iter().copied().filter(|&i| keep(&items[i])).collect();
        if idx.is_empty() {
            continue;
        }
        let n = idx.len();
        if stage == Stage::Propulsion {
            ev.set_load_reference(&fixed, &moorings)?;
        }
        ev.frozen_scatter.borrow_mut().clear();
        let (start, start_seeds) = ev.run_seeds(&fixed, &idx)?;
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
        // Every stage screens every candidate, whatever the omnibus test says.
        let stage_fixed = fixed.clone();
        let ranked = st.rank(&fixed, &start, s0)?;
        confounded.extend(confounded_pairs(&ranked.fits, &ranked.signatures, opts));
        detectability.extend(st.detectability(&stage_fixed, &start, &start_seeds)?);
        st.greedy(
            &ranked.fits,
            &ranked.signatures,
            &mut fixed,
            &mut chosen,
            &mut current,
            &mut partial,
        )?;
        let stage_families = st.families(&ranked, &stage_fixed, &chosen, &start)?;
        rivals_found.extend(rivals(stage, &ranked.fits, &chosen, &stage_families, &confounded));
        families.extend(stage_families);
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
        ranking.extend(ranked.fits);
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
        families,
        rivals: rivals_found,
        detectability,
        family_alpha: opts.family_alpha,
        facility_floor: [unc.facility_force_n, unc.facility_position_m],
        gap_before: before.chi2,
        gap_after: after.chi2,
        gap_before_by_stage,
        gap_after_by_stage,
        partial,
        discrepancy: discrepancy(&after, items, base.to_full_scale),
        before,
        after,
    })
}

/// The points (fraction of the way from no effect to the far bound, search-scale t) where the
/// detectability of a parameter is evaluated: for a one-parameter candidate the points of its
/// ranking grid beyond the no-effect value (already simulated: the memo serves them), else 5,
/// 15, 40 and 100% of the way.
fn detectability_steps(c: &Candidate, t0: f64, far: f64, opts: &Options) -> Vec<(f64, f64)> {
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

/// A stage's ranking: the fits best first, and per candidate its signature and size.
struct Ranked {
    fits: Vec<Fit>,
    signatures: Vec<(String, Vec<f64>)>,
    sizes: Vec<(String, f64)>,
}

/// The common relative change (percent) of the items' magnitudes from `start` to `fitted`: the
/// weighted least-squares factor a of |S_fit| - |S_start| = a |S_start| over the items, weights
/// 1 / u^2, so the well-measured large items set it (for a flat thrust loss e it is 1 / e - 1 on
/// the DP forces). NaN when every start value is zero.
fn relative_change(start: &Comparison, fitted: &Comparison) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for (a, b) in fitted.items.iter().zip(&start.items) {
        let w = 1.0 / (b.u * b.u);
        num += w * (a.simulated.abs() - b.simulated.abs()) * b.simulated.abs();
        den += w * b.simulated * b.simulated;
    }
    if den > 0.0 {
        100.0 * num / den
    } else {
        f64::NAN
    }
}

fn cosine(a: &[f64], b: &[f64]) -> f64 {
    let dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let na = a.iter().map(|x| x * x).sum::<f64>().sqrt();
    let nb = b.iter().map(|x| x * x).sum::<f64>().sqrt();
    if na > 0.0 && nb > 0.0 {
        dot / (na * nb)
    } else {
        0.0
    }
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
    /// each fit's signature (its change per item in units of u) and size (median relative change
    /// of the items, percent) for the confounding and family checks.
    fn rank(&self, fixed: &[Applied], start: &Comparison, s0: f64) -> Result<Ranked, CompareError> {
        let (ev, stage, idx, opts, n) = (self.ev, self.stage, &self.idx, self.opts, self.idx.len());
        let mut fits: Vec<Fit> = Vec::new();
        let mut signatures: Vec<(String, Vec<f64>)> = Vec::new();
        let mut sizes = Vec::new();
        // Every candidate's grid first; then only those that could reach support (or a family
        // of the best) are refined: the rest cannot, and keep their grid's best point.
        let cands = candidates(stage);
        let mut scans = Vec::new();
        for c in &cands {
            ev.progress.message(&format!(
                "{} stage: scanning {} ({} evaluations so far)",
                stage_name(stage),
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
            .map(|(sc, c)| qaicc_gain(s0, 0, sc.attainable(), c.free.len(), n))
            .collect();
        let best_reach = reach.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        for (ci, c) in cands.into_iter().enumerate() {
            let k = c.free.len();
            // It could be supported, or be in the family of one that could.
            let floor = opts.min_aicc_gain - SCREEN_MARGIN;
            let refined =
                reach[ci] > floor || (best_reach > floor && reach[ci] > best_reach - FAMILY_AICC - SCREEN_MARGIN);
            let optima = if refined {
                ev.progress.message(&format!(
                    "{} stage: fitting {} ({} evaluations so far)",
                    stage_name(stage),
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
            let gain = qaicc_gain(s0, 0, s, k, n);
            let od = (s / (n.saturating_sub(k)).max(1) as f64).max(1.0);
            let (alternative, alternative_chi2) = match optima.get(1) {
                // Only for a candidate that helps, and an optimum that is an effect at all.
                Some((x2, s2))
                    if (s2 - s) / od < 2.0
                        && gain > opts.min_aicc_gain
                        && qaicc_gain(s0, 0, *s2, k, n) > opts.min_aicc_gain =>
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
            fits.push(Fit {
                candidate: c.label(),
                stage,
                applied: app,
                chi2_before: s0,
                chi2_after: s,
                items: n,
                k,
                aicc_gain: gain,
                design_effect: f64::NAN,
                adjusted_gain: f64::NAN,
                interval: Default::default(),
                free: c.free.iter().map(|p| p.to_string()).collect(),
                covariance: Vec::new(),
                profile_interval: Default::default(),
                alternative,
                alternative_chi2,
                loho_improved: 0,
                loho_tried: 0,
                supported: false,
                refined,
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
        Ok(Ranked {
            fits,
            signatures,
            sizes,
        })
    }

    /// The detectability of every candidate parameter of the stage from its start (`start`,
    /// with per-seed values `start_seeds`): see [`Detectability`]. The change is evaluated at a
    /// few distances toward the far bound ([`detectability_steps`]) and the threshold crossing
    /// interpolated linearly in the root noncentrality.
    fn detectability(
        &self,
        fixed: &[Applied],
        start: &Comparison,
        start_seeds: &[Vec<f64>],
    ) -> Result<Vec<Detectability>, CompareError> {
        let (ev, stage, idx) = (self.ev, self.stage, &self.idx);
        let corr = residual_covariance(ev, idx, start, start_seeds);
        let threshold = detectable_z(self.opts.family_alpha);
        let mut out = Vec::new();
        for c in candidates(stage) {
            for name in &c.free {
                let p = c.effect.params.iter().find(|q| q.name == *name).unwrap();
                let t0 = p.to_unit(p.neutral);
                let far = if t0 < 0.5 { 1.0 } else { 0.0 };
                ev.progress.message(&format!(
                    "{} stage: detectability of {}.{name}",
                    stage_name(stage),
                    c.effect.name
                ));
                let mut prev = (0.0, 0.0);
                let mut smallest = None;
                for (frac, t) in detectability_steps(&c, t0, far, self.opts) {
                    let mut values: Vec<f64> = c
                        .free
                        .iter()
                        .map(|q| c.effect.params.iter().find(|r| r.name == *q).unwrap().neutral)
                        .collect();
                    let j = c.free.iter().position(|q| q == name).unwrap();
                    values[j] = p.from_unit(t);
                    let cmp = ev.run(&applied(&c, &values, fixed), idx)?;
                    let d = nalgebra::DVector::from_iterator(
                        idx.len(),
                        cmp.items
                            .iter()
                            .zip(&start.items)
                            .map(|(a, b)| (a.simulated - b.simulated) / b.u),
                    );
                    // The least-squares fit's score along the signature d: d'z / sqrt(d'Cd),
                    // whose mean under the effect is d'd / sqrt(d'Cd).
                    let dcd = (d.transpose() * &corr * &d)[(0, 0)];
                    let root = if dcd > 0.0 { d.norm_squared() / dcd.sqrt() } else { 0.0 };
                    if root >= threshold {
                        let w = (threshold - prev.1) / (root - prev.1).max(1e-12);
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
        Ok(out)
    }

    /// The families of the stage: for each effect named in it, the candidates whose QAICc is
    /// within [`FAMILY_AICC`] of the named one's and whose signature correlates with it above
    /// [`FAMILY_COS`]; with the common size and the item that separates them best. A family of
    /// one is not reported.
    fn families(
        &self,
        ranked: &Ranked,
        fixed: &[Applied],
        chosen: &[Fit],
        start: &Comparison,
    ) -> Result<Vec<Family>, CompareError> {
        let (ev, stage, idx) = (self.ev, self.stage, &self.idx);
        let sig = |l: &str| ranked.signatures.iter().find(|s| s.0 == l).map(|s| &s.1);
        let mut out = Vec::new();
        for best in chosen.iter().filter(|f| f.stage == stage) {
            let Some(rank_best) = ranked.fits.iter().find(|f| f.candidate == best.candidate) else {
                continue;
            };
            let Some(b) = sig(&best.candidate) else { continue };
            let mut members = vec![(best.candidate.clone(), 0.0)];
            for f in &ranked.fits {
                if f.candidate == best.candidate
                    || f.aicc_gain < rank_best.aicc_gain - FAMILY_AICC
                    || f.aicc_gain <= self.opts.min_aicc_gain
                {
                    continue;
                }
                let Some(a) = sig(&f.candidate) else { continue };
                if cosine(a, b) > FAMILY_COS {
                    let sep = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
                    members.push((f.candidate.clone(), sep));
                }
            }
            if members.len() < 2 {
                continue;
            }
            // The member most different from the best, and the item where they differ most.
            let (far, _) = members.iter().skip(1).max_by(|x, y| x.1.total_cmp(&y.1)).unwrap();
            let a = sig(far).unwrap();
            let (item, separation) = a
                .iter()
                .zip(b)
                .enumerate()
                .map(|(i, (x, y))| (i, (x - y).abs()))
                .max_by(|x, y| x.1.total_cmp(&y.1))
                .unwrap();
            let r = &start.items[item];
            let size = ranked
                .sizes
                .iter()
                .find(|s| s.0 == best.candidate)
                .map_or(f64::NAN, |s| s.1);
            let c = candidates(stage)
                .into_iter()
                .find(|c| c.label() == best.candidate)
                .unwrap();
            let mut ends = Vec::new();
            for end in 0..2 {
                let values: Vec<f64> = c
                    .free
                    .iter()
                    .map(|p| best.interval.get(*p).map_or(f64::NAN, |iv| iv[end]))
                    .collect();
                if values.iter().any(|v| !v.is_finite()) {
                    ends.push(f64::NAN);
                    continue;
                }
                ends.push(relative_change(start, &ev.run(&applied(&c, &values, fixed), idx)?));
            }
            out.push(Family {
                stage,
                members: members.into_iter().map(|m| m.0).collect(),
                size_percent: size,
                size_interval_percent: [ends[0].min(ends[1]), ends[0].max(ends[1])],
                separating_item: format!("{} {} wind, {} seas, {}", r.method, r.wind, r.wave_heading, r.quantity),
                separation_u: separation,
            });
        }
        Ok(out)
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
        // Each held-out fit starts from the fit on all the stage's items (a warm start).
        let x_full: Vec<f64> = c.free.iter().map(|p| fit.applied.parameters[*p]).collect();
        if headings.len() > 1 {
            for h in &headings {
                let train: Vec<usize> = idx.iter().copied().filter(|&i| &items[i].wave_heading != h).collect();
                let test: Vec<usize> = idx.iter().copied().filter(|&i| &items[i].wave_heading == h).collect();
                ev.progress
                    .message(&format!("{} stage: leave out {h} for {}", stage_name(stage), c.label()));
                // One sweep of the coordinates: the held-out fit stays near the full one.
                let (xh, _) = fit_from(ev, c, fixed, &train, &x_full, 1, opts)?;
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
    /// absence: its gain survives the shared seas' design effect, and some interval excludes
    /// its no-effect value. A fit that is not is listed in `partial` and loses its support.
    /// `k_before` is the number of parameters the stage had fitted before it.
    #[allow(clippy::too_many_arguments)]
    fn distinct(
        &self,
        c: &Candidate,
        fixed: &[Applied],
        x: &[f64],
        s: f64,
        k_before: usize,
        fit: &mut Fit,
        partial: &mut Vec<String>,
    ) -> Result<bool, CompareError> {
        let (ev, stage, idx, opts) = (self.ev, self.stage, &self.idx, self.opts);
        ev.progress
            .message(&format!("{} stage: intervals of {}", stage_name(stage), c.label()));
        let sandwich = sandwich_intervals(ev, c, fixed, idx, x, s)?;
        for (p, iv) in c.free.iter().zip(&sandwich.intervals) {
            fit.interval.insert(p.to_string(), *iv);
        }
        fit.covariance = sandwich.covariance.clone();
        fit.design_effect = sandwich.gain_design_effect;
        fit.adjusted_gain = qaicc_gain_adjusted(
            fit.chi2_before,
            k_before,
            s,
            k_before + c.free.len(),
            idx.len(),
            fit.design_effect,
        );
        // Items simulated on the same seeds (and twin or basin items from the same records)
        // share their errors: a fall in misfit that correlated error alone would give is not
        // evidence of an effect.
        let needed = naming_gain(c.free.len(), k_before, idx.len(), opts.family_alpha, opts.min_aicc_gain);
        if fit.adjusted_gain <= needed {
            fit.supported = false;
            partial.push(format!(
                "{} lowers the {} gap (QAICc gain {:.1}) but not beyond what the items' shared errors \
                 and the {} candidates screened give (gain {:.1} after their design effect {:.2}; \
                 {needed:.1} names at a family-wise {:.0}%)",
                fit.candidate,
                stage_name(stage),
                fit.aicc_gain,
                family_size(),
                fit.adjusted_gain,
                fit.design_effect,
                100.0 * opts.family_alpha
            ));
            return Ok(false);
        }
        ev.progress.message(&format!(
            "{} stage: profile likelihood of {}",
            stage_name(stage),
            c.label()
        ));
        for (j, p) in c.free.iter().enumerate() {
            let iv = profile_interval(ev, c, fixed, idx, x, s, &sandwich, j)?;
            fit.profile_interval.insert(p.to_string(), iv);
        }
        // An effect whose every interval holds its no-effect value is not told apart from its
        // absence: never a name without support. Where a profile interval exists it must exclude
        // the no-effect value too (Wald intervals mislead where the response bends).
        let distinct = c.free.iter().any(|p| {
            let q = c.effect.params.iter().find(|q| q.name == *p).unwrap();
            let excludes = |iv: &[f64; 2]| !q.interval_holds(*iv, q.neutral);
            excludes(&fit.interval[*p]) && fit.profile_interval.get(*p).is_none_or(excludes)
        });
        if !distinct {
            fit.supported = false;
            partial.push(format!(
                "{} lowers the {} gap but its 95% interval holds the no-effect value ({})",
                fit.candidate,
                stage_name(stage),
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
    /// `k_before` parameters) if the items responded linearly along its signature (its change
    /// per item in units of u when fitted alone): the residuals' least squares along it. Where
    /// this cannot reach support the refit is not tried.
    fn reach_on_top(
        &self,
        c: &Candidate,
        fixed: &[Applied],
        signatures: &[(String, Vec<f64>)],
        current: f64,
        k_before: usize,
    ) -> Result<f64, CompareError> {
        // One direction: a several-parameter candidate may turn on top, so it is always refitted.
        let Some((_, d)) = signatures.iter().find(|(l, _)| *l == c.label() && c.free.len() == 1) else {
            return Ok(f64::INFINITY);
        };
        let z: Vec<f64> = self.ev.run(fixed, &self.idx)?.items.iter().map(|r| r.z).collect();
        let (zd, dd) = z
            .iter()
            .zip(d)
            .fold((0.0, 0.0), |(a, b), (z, d)| (a + z * d, b + d * d));
        let predicted = if dd > 0.0 {
            (current - zd * zd / dd).max(0.0)
        } else {
            current
        };
        let n = self.idx.len();
        Ok(qaicc_gain(current, k_before, predicted, k_before + c.free.len(), n))
    }

    /// Greedy: the best supported candidate of the ranking `fits`, then at most one more
    /// refitted on top of it. A candidate that fails the leave-one-heading-out check, or whose
    /// intervals hold its no-effect value, is listed in `partial` and the next one is tried. The
    /// named fits go to `chosen` and their effects to `fixed`; `current` is the stage's sum z^2.
    fn greedy(
        &self,
        fits: &[Fit],
        signatures: &[(String, Vec<f64>)],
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
                    if self.reach_on_top(c, fixed, signatures, *current, k_before)? < opts.min_aicc_gain - SCREEN_MARGIN
                    {
                        ev.progress.message(&format!(
                            "{} stage: {} cannot help on top (linear prediction from its signature)",
                            stage_name(stage),
                            c.label()
                        ));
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
                if !self.distinct(c, fixed, &x, s, k_before, &mut fit, partial)? {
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
            let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
            let helps = |l: &str| {
                fits.iter()
                    .any(|f| f.candidate == l && f.aicc_gain > opts.min_aicc_gain)
            };
            let c = cosine(a, b);
            if norm(a) > 1.0 && norm(b) > 1.0 && c.abs() > 0.95 && helps(&signatures[i].0) && helps(&signatures[j].0) {
                confounded.push((signatures[i].0.clone(), signatures[j].0.clone(), c));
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
            .map(|(k, [lo, hi])| {
                let x = f.applied.parameters[k];
                match f.profile_interval.get(k) {
                    Some([a, b]) => format!("{k} = {x:.4} (95% profile {a:.4} to {b:.4}; sandwich {lo:.4} to {hi:.4})"),
                    None => format!("{k} = {x:.4} (95% sandwich {lo:.4} to {hi:.4})"),
                }
            })
            .collect();
        s += &format!(
            "- `{}` ({:?} stage): {}; gap sum z^2 {:.1} -> {:.1} over {} items, QAICc gain {:.1} ({:.1} after the shared errors' design effect {:.2}), leave-one-heading-out {}/{}\n",
            f.candidate,
            f.stage,
            iv.join(", "),
            f.chi2_before,
            f.chi2_after,
            f.items,
            f.aicc_gain,
            f.adjusted_gain,
            f.design_effect,
            f.loho_improved,
            f.loho_tried
        );
    }
    for f in d.ranking.iter().filter(|f| !f.alternative.is_empty()) {
        let alt: Vec<String> = f.alternative.iter().map(|(k, v)| format!("{k}={v:.4}")).collect();
        s += &format!(
            "- two optima: `{}` fits alike at {} (sum z^2 {:.1} against {:.1}); these data cannot choose between them\n",
            f.candidate,
            alt.join(" "),
            f.alternative_chi2,
            f.chi2_after
        );
    }
    for p in &d.partial {
        s += &format!("- partial: {p}\n");
    }
    for fam in &d.families {
        let names: Vec<String> = fam.members.iter().map(|m| format!("`{m}`")).collect();
        let list = match names.len() {
            0 | 1 => names.join(""),
            k => format!("{} or {}", names[..k - 1].join(", "), names[k - 1]),
        };
        s += &format!(
            "- family ({} stage): the items change by about {:+.1}% (95% {:+.1}% to {:+.1}%) under {list}; these data \
             cannot tell them apart. They differ most at {} ({:.1} u apart): a measurement there, or where their mechanisms \
             part, would separate them\n",
            fam.stage.name(),
            fam.size_percent,
            fam.size_interval_percent[0],
            fam.size_interval_percent[1],
            fam.separating_item,
            fam.separation_u
        );
    }
    for (a, b, c) in &d.confounded {
        s += &format!("- confounded: `{a}` and `{b}` change the items almost alike (cos {c:.3}); the data cannot tell them apart\n");
    }
    for r in &d.rivals {
        s += &format!(
            "- fits alike: `{}` fits the {} stage's items nearly as well as the named `{}` (QAICc gain {:+.2} against it, within {RIVAL_AICC:.2}: the items favour the name less than 9 to 1) but changes them differently; these items cannot choose between the two\n",
            r.rival,
            stage_name(r.stage),
            r.named,
            r.gain_difference
        );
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
    s += &format!(
        "Uncertainty model: each item's u combines the stated measurement uncertainty, the facility's repeatability \
         floor ({} N on forces, {} m on positions, model scale, from the uncertainty file), the one-record scatter, the \
         Monte Carlo error and the input (Hs, wind) uncertainty.\n\n",
        d.facility_floor[0], d.facility_floor[1]
    );
    s += "## Model discrepancy: what the named effects leave unexplained\n\n\
          sigma_d^2 = max(0, mean(e^2 - u^2)) over each quantity's items after the fit; `dpmc run --calibration \
          diagnosis.json --discrepancy` adds it to the predictive intervals of the same summary metric.\n\n\
          | quantity | items | sigma_d (campaign units) | sigma_d full scale |\n|---|---|---|---|\n";
    for r in &d.discrepancy {
        s += &format!(
            "| {} | {} | {:.4} {} | {:.4} {} |\n",
            r.quantity, r.items, r.sd, r.unit, r.sd_full_scale, r.unit
        );
    }
    s += "\n";
    s += "## Detectability: the smallest size these items could detect\n\n| stage | candidate | parameter | no effect | smallest detectable | searched toward |\n|---|---|---|---|---|---|\n";
    for r in &d.detectability {
        let smallest = r
            .smallest
            .map_or("not in range".to_string(), |v| format!("{v:.4} {}", r.unit));
        s += &format!(
            "| {} | {} | {} | {:.4} | {smallest} | {:.4} |\n",
            r.stage.name(),
            r.candidate,
            r.parameter,
            r.neutral,
            r.toward
        );
    }
    s += &format!(
        "\n(The naming test, family-wise over the {} candidates screened, with 80% power: the change the parameter \
         makes, in units of u and with the shared seas' correlations, reaches a root noncentrality of {:.2}.)\n\n",
        family_size(),
        detectable_z(d.family_alpha)
    );
    s += "## Candidates, best first per stage\n\n(grid only): screened out by its coarse grid, which could not reach support; its values are the grid's best point.\n\n| stage | candidate | parameters | sum z^2 before | after | QAICc gain |\n|---|---|---|---|---|---|\n";
    for f in &d.ranking {
        let p: Vec<String> = f
            .applied
            .parameters
            .iter()
            .map(|(k, v)| format!("{k}={v:.4}"))
            .collect();
        s += &format!(
            "| {:?} | {}{} | {} | {:.1} | {:.1} | {:.1} |\n",
            f.stage,
            f.candidate,
            if f.refined { "" } else { " (grid only)" },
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A ranked fit of `candidate` (effect `effect`) with QAICc gain `gain`.
    fn fit(candidate: &str, effect: &str, gain: f64) -> Fit {
        Fit {
            candidate: candidate.to_string(),
            stage: Stage::Environment,
            applied: Applied {
                name: effect.to_string(),
                parameters: Default::default(),
            },
            chi2_before: 0.0,
            chi2_after: 0.0,
            items: 18,
            k: 1,
            aicc_gain: gain,
            design_effect: f64::NAN,
            adjusted_gain: f64::NAN,
            interval: Default::default(),
            free: Vec::new(),
            covariance: Vec::new(),
            profile_interval: Default::default(),
            alternative: Default::default(),
            alternative_chi2: 0.0,
            loho_improved: 0,
            loho_tried: 0,
            supported: false,
            refined: true,
        }
    }

    /// Standard normals from SplitMix64 and Box-Muller, seeded.
    fn standard_normals(seed: u64) -> impl FnMut() -> f64 {
        let mut state = seed;
        let mut uniform = move || {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64 + 1e-18
        };
        move || {
            let (a, b) = (uniform(), uniform());
            (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
        }
    }

    /// Null twins of a fit to correlated errors: 24 items whose z share a sea in a block of 6
    /// (correlation 0.8; the moorings' position SDs simulated on the same seeds), a
    /// one-parameter effect that moves that block, and 20,000 draws of pure error. Judged as
    /// independent, the fall in misfit passes the 5% chi-square test in more than a third of the
    /// draws; divided by the design effect, in 5%. A two-parameter fit's mean fall divided by
    /// its design effect is 2, its chi-square mean.
    #[test]
    fn the_design_effect_calibrates_a_fit_to_correlated_errors() {
        use nalgebra::{DMatrix, DVector};
        let n = 24;
        let r = DMatrix::from_fn(n, n, |i, j| match (i == j, i < 6 && j < 6) {
            (true, _) => 1.0,
            (false, true) => 0.8,
            _ => 0.0,
        });
        let l = r.clone().cholesky().unwrap().l();
        let one = DMatrix::from_fn(n, 1, |i, _| if i < 6 { 1.0 + 0.1 * i as f64 } else { 0.05 });
        let two = DMatrix::from_fn(n, 2, |i, j| match j {
            0 => one[(i, 0)],
            _ => ((i as f64) * 0.7).sin(),
        });
        let design = |jac: &DMatrix<f64>| {
            let inv = (jac.transpose() * jac).try_inverse().unwrap();
            let meat = jac.transpose() * &r * jac;
            (inv.clone(), gain_design_effect(&inv, &meat))
        };
        let (inv1, k1) = design(&one);
        let (inv2, k2) = design(&two);
        assert!(k1 > 3.0, "{k1}");
        let mut normal = standard_normals(2026);
        let draws = 20_000;
        let (mut naive, mut adjusted, mut mean2) = (0, 0, 0.0);
        for _ in 0..draws {
            let e = DVector::from_fn(n, |_, _| normal());
            let z = &l * e;
            // The least-squares fall in sum z^2: z'J (J'J)^-1 J'z.
            let fall = |jac: &DMatrix<f64>, inv: &DMatrix<f64>| {
                let g = jac.transpose() * &z;
                (g.transpose() * inv * &g)[(0, 0)]
            };
            let d1 = fall(&one, &inv1);
            naive += usize::from(d1 > 3.84);
            adjusted += usize::from(d1 / k1 > 3.84);
            mean2 += fall(&two, &inv2) / k2 / draws as f64;
        }
        let (naive, adjusted) = (naive as f64 / draws as f64, adjusted as f64 / draws as f64);
        eprintln!("kappa {k1:.3} {k2:.3}: naive {naive:.4}, adjusted {adjusted:.4}, two-parameter mean {mean2:.3}");
        assert!(naive > 0.2, "independence test's false positives {naive}");
        assert!((adjusted - 0.05).abs() < 0.008, "adjusted false positives {adjusted}");
        assert!((mean2 - 2.0).abs() < 0.06, "two-parameter mean {mean2}");
        // And the gain names nothing that the adjustment leaves below the threshold.
        assert!(qaicc_gain_adjusted(18.6, 0, 5.5, 1, 24, 2.84) < 4.0);
        assert!(qaicc_gain(18.6, 0, 5.5, 1, 24) > 4.0);
    }

    /// The focused benchmark's twin 2 (a current from 29 deg named `wave_direction_offset`):
    /// its ranking gives the drift scale (+0.02), the current (-1.93) and the wind scale (-2.58)
    /// as rivals, each effect once by its best variant; a candidate more than 2 ln 9 below
    /// (`wave_drift_damping`, -4.82), one without gain, a family member and a
    /// confounded partner are not rivals.
    #[test]
    fn rivals_are_other_effects_within_nine_to_one_of_a_name() {
        assert!((RIVAL_AICC - 2.0 * 9f64.ln()).abs() < 1e-12);
        let fits = vec![
            fit("drift_scale(value)", "drift_scale", 6.34),
            fit("wave_direction_offset", "wave_direction_offset", 6.32),
            fit("current", "current", 4.39),
            fit("drift_scale(surge,sway)", "drift_scale", 4.37),
            fit("wind_scale", "wind_scale", 3.74),
            fit("wave_drift_damping", "wave_drift_damping", 1.50),
            fit("lf_damping", "lf_damping", -1.0),
        ];
        let chosen = vec![fits[1].clone()];
        let r = rivals(Stage::Environment, &fits, &chosen, &[], &[]);
        let got: Vec<(&str, f64)> = r.iter().map(|r| (r.rival.as_str(), r.gain_difference)).collect();
        assert_eq!(got.len(), 3, "{got:?}");
        assert_eq!(got[0].0, "drift_scale(value)");
        assert!((got[0].1 - 0.02).abs() < 1e-9);
        assert_eq!(got[1].0, "current");
        assert!((got[1].1 + 1.93).abs() < 1e-9);
        assert_eq!(got[2].0, "wind_scale");
        assert!((got[2].1 + 2.58).abs() < 1e-9);
        // Held together already: not rivals.
        let confounded = vec![("wave_direction_offset".to_string(), "current".to_string(), 0.97)];
        let family = Family {
            stage: Stage::Environment,
            members: vec!["wave_direction_offset".into(), "drift_scale(value)".into()],
            size_percent: 0.0,
            size_interval_percent: [0.0; 2],
            separating_item: String::new(),
            separation_u: 0.0,
        };
        let r = rivals(Stage::Environment, &fits, &chosen, &[family], &confounded);
        assert_eq!(
            r.iter().map(|r| r.rival.as_str()).collect::<Vec<_>>(),
            ["drift_scale(surge,sway)", "wind_scale"],
            "the other drift-scale variant is still a rival when its sibling is family"
        );
        // Nothing named, nothing rivals; a clear winner has no rival.
        assert!(rivals(Stage::Environment, &fits, &[], &[], &[]).is_empty());
        let clear = vec![fit("wind_scale", "wind_scale", 12.0), fit("current", "current", 4.0)];
        assert!(rivals(Stage::Environment, &clear, &clear[..1], &[], &[]).is_empty());
    }

    /// The family-wise naming gain: the adjusted fall it asks for is the chi-square quantile at
    /// 1 - 5% / 15 (8.61 for one parameter, 11.41 for two), and on 20,000 draws of pure error
    /// (24 independent items, every candidate of the library a least-squares fit along its own
    /// random directions, as many as it has parameters) it names something in at most 5% of
    /// them, where the gain of 4 alone named something in more than 10%.
    #[test]
    fn the_naming_gain_bounds_the_family_wise_false_names() {
        use nalgebra::{DMatrix, DVector};
        let n = 24;
        let penalty = |k: usize| aicc(0.0, k, n) - aicc(0.0, 0, n);
        assert_eq!(family_size(), 15);
        assert!((naming_gain(1, 0, n, 0.05, 0.0) + penalty(1) - 8.614).abs() < 0.01);
        assert!((naming_gain(2, 0, n, 0.05, 0.0) + penalty(2) - 11.408).abs() < 0.01);
        assert_eq!(naming_gain(1, 0, n, 0.9, 4.0), 4.0);
        assert!((detectable_z(0.05) - (2.935 + 0.84)).abs() < 0.01);
        let mut normal = standard_normals(7);
        let family: Vec<(usize, DMatrix<f64>)> = Stage::ALL
            .iter()
            .flat_map(|s| candidates(*s))
            .map(|c| {
                let jac = DMatrix::from_fn(n, c.free.len(), |_, _| normal());
                let proj = &jac * (jac.transpose() * &jac).try_inverse().unwrap() * jac.transpose();
                (c.free.len(), proj)
            })
            .collect();
        let draws = 20_000;
        let (mut bonferroni, mut gain4) = (0, 0);
        for _ in 0..draws {
            let z = DVector::from_fn(n, |_, _| normal());
            let s0 = z.norm_squared();
            let (mut named, mut named4) = (false, false);
            for (k, proj) in &family {
                let s1 = s0 - (z.transpose() * proj * &z)[(0, 0)];
                let gain = qaicc_gain(s0, 0, s1, *k, n);
                named |= gain > naming_gain(*k, 0, n, 0.05, 4.0);
                named4 |= gain > 4.0;
            }
            bonferroni += usize::from(named);
            gain4 += usize::from(named4);
        }
        let (b, g) = (bonferroni as f64 / draws as f64, gain4 as f64 / draws as f64);
        eprintln!("family-wise false names: naming gain {b:.4}, gain 4 alone {g:.4}");
        assert!(b <= 0.05 && b > 0.02, "{b}");
        assert!(g > 0.10, "{g}");
    }
}

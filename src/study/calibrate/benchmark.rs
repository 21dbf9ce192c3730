//! The benchmark of the diagnosis on the user's case (`docs/diagnosis-benchmark.md`): twins of
//! the campaign as a basin gives its data (one record per item, the shared biases and input
//! errors drawn; `twin::basin_values`), a quarter with nothing hidden and the rest one library
//! effect at a size drawn from 0.5 to 4 times the diagnosis's own detectability limit on either
//! side of neutral, a third of all with a structural model error (`twin::Variant`), each
//! diagnosed as `dpmc diagnose` diagnoses (the default options) and scored.
//!
//! A twin is a pure function of its index (the Philox stream `Benchmark`): its kind, effect,
//! side, multiple, variant and seeds; so any subset of indices is the same twins, and the rule's
//! evaluation says which indices it ran on. The diagnoses share one memo (the same model on the
//! same seeds: a realisation another twin simulated is not simulated again).

use crate::backend::Backend;
use crate::progress::Progress;
use crate::rng::{draw, uniform_open, Stream};
use crate::scenario::effects::{apply_all, Applied, Stage};
use crate::scenario::Scenario;

use super::compare::CompareError;
use super::diagnose::{candidates, diagnose_with, Candidate, Detectability, Diagnosis, Options};
use super::measured::{Item, Uncertainties};
use super::memo::Memo;
use super::twin::{basin_values, Variant};

/// A twin's data seeds start here (one per sea state), far from the diagnosis's.
pub const DATA_SEED: u32 = 700_000;

/// The candidates the benchmark hides: every one-parameter candidate, and the surge drift
/// factor of the two-parameter drift candidate (the paper's size example).
pub fn hideable() -> Vec<(Candidate, &'static str)> {
    let mut out = Vec::new();
    for s in Stage::ALL {
        for c in candidates(s) {
            if c.free.len() == 1 && !c.effect.params.iter().any(|p| p.periodic) {
                let p = c.free[0];
                out.push((c, p));
            } else if c.effect.name == "drift_scale" {
                out.push((c, "surge"));
            }
        }
    }
    out
}

/// What twin `index` hides and how its truth differs from the model.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Draw {
    pub index: u32,
    /// None: nothing hidden.
    pub candidate: Option<String>,
    pub parameter: String,
    /// +1 toward the parameter's upper bound, -1 toward its lower.
    pub side: i32,
    /// The drawn size in multiples of the detectability limit (0.5 to 4).
    pub multiple: f64,
    /// The structural model error of the twin's truth ("none" without).
    pub variant: String,
}

/// The draw of twin `index` under `seed`: a quarter null, a third with a variant.
pub fn draw_twin(seed: u64, index: u32) -> Draw {
    let r = draw(seed, index, Stream::Benchmark, 0);
    let u: Vec<f64> = r.iter().map(|&x| uniform_open(x)).collect();
    let r2 = draw(seed, index, Stream::Benchmark, 1);
    let variant = if uniform_open(r2[0]) < 1.0 / 3.0 {
        let k = ((uniform_open(r2[1]) * Variant::ALL.len() as f64) as usize).min(Variant::ALL.len() - 1);
        Variant::ALL[k].name().to_string()
    } else {
        "none".to_string()
    };
    if u[0] < 0.25 {
        return Draw {
            index,
            candidate: None,
            parameter: String::new(),
            side: 0,
            multiple: 0.0,
            variant,
        };
    }
    let pool = hideable();
    let k = ((u[1] * pool.len() as f64) as usize).min(pool.len() - 1);
    Draw {
        index,
        candidate: Some(pool[k].0.label()),
        parameter: pool[k].1.to_string(),
        side: if u[2] < 0.5 { -1 } else { 1 },
        multiple: 0.5 + 3.5 * u[3],
        variant,
    }
}

/// The effect a draw hides, from the detectability limits `limits` (a reference diagnosis's):
/// `multiple` times the limit's distance from neutral in the search scale, on the drawn side
/// (the other side where the drawn one has no limit), clamped to the range. None: a null draw,
/// or no limit on either side (the effect is not detectable at all here).
pub fn hidden_effect(d: &Draw, limits: &[Detectability]) -> Option<(Applied, f64, f64)> {
    let label = d.candidate.as_ref()?;
    let (c, p) = hideable().into_iter().find(|(c, _)| &c.label() == label)?;
    let param = c.effect.params.iter().find(|q| q.name == p)?;
    let t0 = param.to_unit(param.neutral);
    let limit = |side: i32| {
        limits
            .iter()
            .filter(|l| l.candidate == *label && l.parameter == p)
            .filter(|l| (l.toward > l.neutral) == (side > 0))
            .find_map(|l| l.smallest)
    };
    let (side, lim) = match limit(d.side) {
        Some(v) => (d.side, v),
        None => (-d.side, limit(-d.side)?),
    };
    let dist = (param.to_unit(lim) - t0).abs();
    let t = (t0 + side as f64 * d.multiple * dist).clamp(0.0, 1.0);
    let value = param.from_unit(t);
    let multiple = (t - t0).abs() / dist.max(1e-12);
    Some((Applied::new(c.effect.name, &[(p, value)]).ok()?, value, multiple))
}

/// The score of one twin.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct TwinScore {
    #[serde(flatten)]
    pub draw: Draw,
    /// The hidden value and its multiple of the limit after clamping (None for a null twin).
    pub truth: Option<f64>,
    pub multiple_clamped: Option<f64>,
    pub verdict: String,
    pub named: Vec<String>,
    /// The hidden effect named alone or in a family (or confounded pair) with a named one.
    pub right: bool,
    /// A name that is not the hidden effect (nor of its family), without a rival or a partial
    /// note: a confident wrong name.
    pub confident_wrong: bool,
    /// Where the hidden effect's own candidate was named: whether its 95% profile and Wald
    /// intervals cover the truth, and the truth's quantile under the fit (normal in the search
    /// scale with the fit's covariance: the simulation-based-calibration rank of a
    /// one-parameter effect, Talts et al. 2018).
    pub covered_profile: Option<bool>,
    pub covered_wald: Option<bool>,
    pub rank_quantile: Option<f64>,
    /// A propulsion or control name on a twin that hides nothing of those stages.
    pub wrong_stage_name: bool,
    pub seconds: f64,
}

/// Diagnose twin `index` (its draw under `seed`) of `scenario`'s `items`; `limits` from the
/// reference diagnosis; the twin's data written to `data_file` and read back as a user's are.
#[allow(clippy::too_many_arguments)]
pub fn run_twin(
    scenario: &Scenario,
    items: &[Item],
    unc: &Uncertainties,
    backend: &dyn Backend,
    memo: &Memo,
    seed: u64,
    index: u32,
    limits: &[Detectability],
    progress: &dyn Progress,
) -> Result<(TwinScore, Diagnosis), CompareError> {
    let start = std::time::Instant::now();
    let d = draw_twin(seed, index);
    let hidden = hidden_effect(&d, limits);
    let mut truth = match &hidden {
        Some((a, _, _)) => apply_all(scenario, std::slice::from_ref(a)),
        None => scenario.clone(),
    };
    if let Some(v) = Variant::parse(&d.variant) {
        truth = v.apply(&truth);
    }
    let values = basin_values(&truth, items, unc, DATA_SEED + 10 * index, Some(index), backend)?;
    let data = super::twin::as_read(items, &values, unc);
    let diagnosis = diagnose_with(scenario, &data, unc, backend, &Options::default(), memo, progress)?;
    let score = score(d, hidden.as_ref(), &diagnosis, start.elapsed().as_secs_f64());
    Ok((score, diagnosis))
}

fn score(d: Draw, hidden: Option<&(Applied, f64, f64)>, g: &Diagnosis, seconds: f64) -> TwinScore {
    let base = |l: &str| l.split('(').next().unwrap_or(l).to_string();
    let named: Vec<String> = g.effects.iter().map(|f| f.candidate.clone()).collect();
    let hidden_name = hidden.map(|h| h.0.name.clone());
    let together = |a: &str, b: &str| {
        base(a) == base(b)
            || g.families
                .iter()
                .any(|f| f.members.iter().any(|m| base(m) == base(a)) && f.members.iter().any(|m| base(m) == base(b)))
            || g.confounded.iter().any(|(x, y, _)| {
                (base(x) == base(a) && base(y) == base(b)) || (base(x) == base(b) && base(y) == base(a))
            })
    };
    let right = hidden_name
        .as_ref()
        .is_some_and(|h| named.iter().any(|n| together(n, h)));
    let flagged = |n: &str| g.rivals.iter().any(|r| r.named == n);
    let confident_wrong = g
        .effects
        .iter()
        .any(|f| !hidden_name.as_ref().is_some_and(|h| together(&f.candidate, h)) && !flagged(&f.candidate));
    let hidden_stage = hidden_name
        .as_ref()
        .and_then(|h| crate::scenario::effects::LIBRARY.iter().find(|e| &e.name == h))
        .map(|e| e.stage);
    let wrong_stage_name = g
        .effects
        .iter()
        .any(|f| f.stage != Stage::Environment && Some(f.stage) != hidden_stage);
    let (mut covered_profile, mut covered_wald, mut rank_quantile) = (None, None, None);
    if let (Some((a, value, _)), Some(p)) = (hidden, Some(d.parameter.as_str())) {
        if let Some(f) = g.effects.iter().find(|f| f.applied.name == a.name) {
            let param = crate::scenario::effects::LIBRARY
                .iter()
                .find(|e| e.name == a.name)
                .and_then(|e| e.params.iter().find(|q| q.name == p));
            if let Some(param) = param {
                covered_profile = f.profile_interval.get(p).map(|iv| param.interval_holds(*iv, *value));
                covered_wald = f.interval.get(p).map(|iv| param.interval_holds(*iv, *value));
                if let (Some(j), Some(x)) = (f.free.iter().position(|q| q == p), f.applied.parameters.get(p)) {
                    if let Some(var) = f.covariance.get(j).and_then(|row| row.get(j)) {
                        let z = (param.to_unit(*value) - param.to_unit(*x)) / var.max(1e-300).sqrt();
                        use statrs::distribution::{ContinuousCDF, Normal};
                        rank_quantile = Some(Normal::standard().cdf(z));
                    }
                }
            }
        }
    }
    TwinScore {
        truth: hidden.map(|h| h.1),
        multiple_clamped: hidden.map(|h| h.2),
        draw: d,
        verdict: g.verdict.clone(),
        named,
        right,
        confident_wrong,
        covered_profile,
        covered_wald,
        rank_quantile,
        wrong_stage_name,
        seconds,
    }
}

/// Counts over a set of twins.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Rates {
    pub twins: usize,
    pub any_name: usize,
    pub unexplained: usize,
    pub inconsistent: usize,
    pub confident_wrong: usize,
    pub right: usize,
    pub wrong_stage_name: usize,
    pub covered: usize,
    pub intervals: usize,
}

impl Rates {
    pub fn of<'a>(scores: impl IntoIterator<Item = &'a TwinScore>) -> Self {
        let mut r = Rates::default();
        for t in scores {
            r.twins += 1;
            r.any_name += usize::from(!t.named.is_empty());
            r.unexplained += usize::from(t.verdict == "unexplained");
            r.inconsistent += usize::from(t.verdict == "inconsistent input");
            r.confident_wrong += usize::from(t.confident_wrong);
            r.right += usize::from(t.right);
            r.wrong_stage_name += usize::from(t.wrong_stage_name);
            if let Some(c) = t.covered_profile {
                r.intervals += 1;
                r.covered += usize::from(c);
            }
        }
        r
    }
}

fn pct(a: usize, b: usize) -> String {
    if b == 0 {
        "-".into()
    } else {
        format!("{a}/{b} ({:.0}%)", 100.0 * a as f64 / b as f64)
    }
}

/// The twins with an effect hidden at a size (or with none hidden), of one model error (all:
/// None). A drawn effect these items cannot detect on either side (no limit, so no size) hides
/// nothing and is counted apart.
fn pick<'a>(scores: &'a [TwinScore], hidden: bool, variant: Option<&str>) -> Vec<&'a TwinScore> {
    scores
        .iter()
        .filter(|t| t.draw.candidate.is_some() == hidden && (!hidden || t.multiple_clamped.is_some()))
        .filter(|t| variant.is_none_or(|v| t.draw.variant == v))
        .collect()
}

/// `benchmark.md`: the rates, the power per effect against size, coverage and the rank
/// histogram, each also per kind of model error; `command` is how it was made.
pub fn to_markdown(scores: &[TwinScore], command: &str) -> String {
    let mut s = format!(
        "# Diagnosis benchmark\n\n`{command}`\n\n{} twins, indices {}.\n\n",
        scores.len(),
        index_ranges(scores)
    );
    let variants: Vec<String> = {
        let mut v: Vec<String> = scores.iter().map(|t| t.draw.variant.clone()).collect();
        v.sort();
        v.dedup();
        v
    };
    s += "## Null twins (nothing hidden; drawn biases and input errors)\n\n| model error | twins | any name | unexplained | inconsistent input | propulsion or control name |\n|---|---|---|---|---|---|\n";
    let nulls = |v: Option<&str>| pick(scores, false, v);
    for v in std::iter::once(None).chain(variants.iter().map(|v| Some(v.as_str()))) {
        let r = Rates::of(nulls(v));
        s += &format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            v.unwrap_or("all"),
            r.twins,
            pct(r.any_name, r.twins),
            pct(r.unexplained, r.twins),
            pct(r.inconsistent, r.twins),
            pct(r.wrong_stage_name, r.twins)
        );
    }
    s += "\n## Twins with an effect hidden\n\n| model error | twins | named right | confident wrong name | 95% profile covers (named) | unconditional coverage |\n|---|---|---|---|---|---|\n";
    let effects = |v: Option<&str>| pick(scores, true, v);
    for v in std::iter::once(None).chain(variants.iter().map(|v| Some(v.as_str()))) {
        let r = Rates::of(effects(v));
        // Unconditional: named with an interval that covers, or not named below 1x the limit.
        let uncond = effects(v)
            .into_iter()
            .filter(|t| {
                t.covered_profile == Some(true) || (t.named.is_empty() && t.multiple_clamped.is_some_and(|m| m < 1.0))
            })
            .count();
        s += &format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            v.unwrap_or("all"),
            r.twins,
            pct(r.right, r.twins),
            pct(r.confident_wrong, r.twins),
            pct(r.covered, r.intervals),
            pct(uncond, r.twins)
        );
    }
    let undetectable: Vec<String> = scores
        .iter()
        .filter(|t| t.draw.candidate.is_some() && t.multiple_clamped.is_none())
        .map(|t| format!("{} ({})", t.draw.index, t.draw.candidate.as_deref().unwrap_or("")))
        .collect();
    s += &format!(
        "\nDrawn effects these items cannot detect on either side (no limit, nothing hidden; left out above): {}.\n",
        if undetectable.is_empty() {
            "none".to_string()
        } else {
            undetectable.join(", ")
        }
    );
    s += "\n## Power against size (multiples of the detectability limit), no model error\n\n| effect | 0.5-1 | 1-2 | 2-3 | 3-4 |\n|---|---|---|---|---|\n";
    let mut labels: Vec<String> = scores.iter().filter_map(|t| t.draw.candidate.clone()).collect();
    labels.sort();
    labels.dedup();
    for l in std::iter::once("all".to_string()).chain(labels) {
        let cells: Vec<String> = POWER_BINS
            .iter()
            .map(|&(a, b)| {
                let pick: Vec<&TwinScore> = effects(Some("none"))
                    .into_iter()
                    .filter(|t| l == "all" || t.draw.candidate.as_deref() == Some(l.as_str()))
                    .filter(|t| t.multiple_clamped.is_some_and(|m| m >= a && m < b))
                    .collect();
                pct(pick.iter().filter(|t| t.right).count(), pick.len())
            })
            .collect();
        s += &format!("| {l} | {} |\n", cells.join(" | "));
    }
    s += &by_model_error(scores, &variants);
    let secs: f64 = scores.iter().map(|t| t.seconds).sum();
    s += &format!(
        "\nWall time of the diagnoses: {:.0} s in all, {:.1} s a twin.\n",
        secs,
        secs / scores.len().max(1) as f64
    );
    s
}

/// Power against size (all effects together) and the simulation-based-calibration rank
/// histogram of named one-parameter effects, each for all twins and per kind of model error.
fn by_model_error(scores: &[TwinScore], variants: &[String]) -> String {
    let kinds: Vec<Option<&str>> = std::iter::once(None)
        .chain(variants.iter().map(|v| Some(v.as_str())))
        .collect();
    let mut s = String::from(
        "\n## Power against size per model error (all effects)\n\n| model error | 0.5-1 | 1-2 | 2-3 | 3-4 |\n|---|---|---|---|---|\n",
    );
    for v in &kinds {
        let cells: Vec<String> = POWER_BINS
            .iter()
            .map(|&(a, b)| {
                let pick: Vec<&TwinScore> = pick(scores, true, *v)
                    .into_iter()
                    .filter(|t| t.multiple_clamped.is_some_and(|m| m >= a && m < b))
                    .collect();
                pct(pick.iter().filter(|t| t.right).count(), pick.len())
            })
            .collect();
        s += &format!("| {} | {} |\n", v.unwrap_or("all"), cells.join(" | "));
    }
    s += "\n## Simulation-based calibration: the truth's quantile under the fit (named one-parameter effects)\n\n\
          | model error | 1 | 2 | 3 | 4 | 5 | 6 | 7 | 8 | 9 | 10 |\n|---|---|---|---|---|---|---|---|---|---|---|\n";
    for v in &kinds {
        let mut hist = [0usize; 10];
        for q in pick(scores, true, *v).into_iter().filter_map(|t| t.rank_quantile) {
            hist[((q * 10.0) as usize).min(9)] += 1;
        }
        let cells: Vec<String> = hist.iter().map(|h| h.to_string()).collect();
        s += &format!("| {} | {} |\n", v.unwrap_or("all"), cells.join(" | "));
    }
    s
}

/// The bins of the power tables, in multiples of the detectability limit.
const POWER_BINS: [(f64, f64); 4] = [(0.5, 1.0), (1.0, 2.0), (2.0, 3.0), (3.0, 4.01)];

/// The indices of `scores` as ranges ("0-99, 200-249").
fn index_ranges(scores: &[TwinScore]) -> String {
    let mut idx: Vec<u32> = scores.iter().map(|t| t.draw.index).collect();
    idx.sort();
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && idx[j + 1] == idx[j] + 1 {
            j += 1;
        }
        out.push(if i == j {
            idx[i].to_string()
        } else {
            format!("{}-{}", idx[i], idx[j])
        });
        i = j + 1;
    }
    out.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The draws are what the module says: a quarter null, a third with a model error, sizes
    /// 0.5-4 times the limit on both sides, every hideable candidate met.
    #[test]
    fn the_twin_draws_follow_the_design() {
        let draws: Vec<Draw> = (0..4000).map(|i| draw_twin(7, i)).collect();
        let n = draws.len() as f64;
        let null = draws.iter().filter(|d| d.candidate.is_none()).count() as f64 / n;
        let variant = draws.iter().filter(|d| d.variant != "none").count() as f64 / n;
        assert!((null - 0.25).abs() < 0.03, "{null}");
        assert!((variant - 1.0 / 3.0).abs() < 0.03, "{variant}");
        let sized: Vec<&Draw> = draws.iter().filter(|d| d.candidate.is_some()).collect();
        assert!(sized.iter().all(|d| (0.5..=4.0).contains(&d.multiple)));
        assert!(sized.iter().any(|d| d.side < 0) && sized.iter().any(|d| d.side > 0));
        for (c, _) in hideable() {
            assert!(sized.iter().any(|d| d.candidate.as_deref() == Some(c.label().as_str())));
        }
        assert_eq!(draw_twin(7, 12).candidate, draws[12].candidate);
    }

    /// The report's power and rank tables per kind of model error split the "all" row.
    #[test]
    fn the_tables_per_model_error_split_the_whole() {
        let twin = |index: u32, variant: &str, multiple: f64, right: bool, rank: f64| TwinScore {
            draw: Draw {
                index,
                candidate: Some("wind_scale".into()),
                parameter: "value".into(),
                side: 1,
                multiple,
                variant: variant.into(),
            },
            truth: Some(1.1),
            multiple_clamped: Some(multiple),
            verdict: "named".into(),
            named: vec!["wind_scale".into()],
            right,
            confident_wrong: false,
            covered_profile: Some(true),
            covered_wald: Some(true),
            rank_quantile: Some(rank),
            wrong_stage_name: false,
            seconds: 1.0,
        };
        let scores = [
            twin(0, "none", 2.5, true, 0.05),
            twin(1, "short-crested", 2.5, false, 0.95),
            twin(2, "short-crested", 1.5, true, 0.55),
        ];
        let md = to_markdown(&scores, "test");
        assert!(md.contains("| all | - | 1/1 (100%) | 1/2 (50%) | - |"), "{md}");
        assert!(md.contains("| none | - | - | 1/1 (100%) | - |"), "{md}");
        assert!(md.contains("| short-crested | - | 1/1 (100%) | 0/1 (0%) | - |"), "{md}");
        assert!(md.contains("| all | 1 | 0 | 0 | 0 | 0 | 1 | 0 | 0 | 0 | 1 |"), "{md}");
        assert!(
            md.contains("| short-crested | 0 | 0 | 0 | 0 | 0 | 1 | 0 | 0 | 0 | 1 |"),
            "{md}"
        );
    }
}

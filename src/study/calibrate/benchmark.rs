//! The recovery benchmark of the diagnosis (`docs/diagnosis-benchmark.md`): many twins with
//! effects hidden at random, diagnosed as any data, and scored. Each twin draws, from the
//! Philox stream `Benchmark` keyed by its index (so a run reproduces and any subset is the same
//! twins): its kind (nothing hidden, one library effect, a pair from different stages, or an
//! effect outside the library), the hidden candidates and their sizes (a fraction
//! 10^U(-1.3, 0) of the way from the no-effect value to a bound, so sizes near the
//! detectability limit are common), its seed offset and whether the paper's measurement noise
//! is drawn in. The data are `twin::independent_records` (each record its own sea, as the
//! basin's), and the diagnosis runs on seeds of the twin's own (as many as the options name),
//! so the rates average over the diagnosis's Monte Carlo draw too. Scored per twin: what was
//! named, whether the hidden candidate (or a family or confounded partner of it) was, whether
//! each 95% interval of a hidden parameter that was named covers the truth, and the hidden size
//! against the diagnosis's own detectability.

use crate::backend::Backend;
use crate::progress::Progress;
use crate::rng::{draw, uniform_open, Stream};
use crate::scenario::effects::{apply_all, Applied, Stage};
use crate::scenario::Scenario;

use super::compare::CompareError;
use super::diagnose::{candidates, diagnose, Candidate, Diagnosis, Options};
use super::measured::{Item, Uncertainties};
use super::twin::independent_records;

/// A twin's diagnosis seeds start this far after its data's first seed.
const DIAGNOSIS_SEEDS_AFTER: u32 = 50_000;

/// The focus that makes every twin a null twin (nothing hidden): the false-positive rate
/// measured on many.
pub const NOTHING: &str = "nothing";

/// The focus that makes every twin hide an effect outside the library (the rate of confident
/// wrong names measured on many).
pub const OUTSIDE: &str = "outside";

/// What a twin hides.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    Null,
    Single,
    Pair,
    OutsideLibrary,
}

/// One hidden candidate with its drawn values.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Hidden {
    pub candidate: String,
    pub values: Vec<(String, f64)>,
    /// Fraction of the way from the no-effect value to the bound (search scale), first parameter.
    pub fraction: f64,
}

/// The score of one twin.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct TwinScore {
    pub index: u32,
    pub kind: Kind,
    pub hidden: Vec<Hidden>,
    /// The effect outside the library, for that kind.
    pub outside: String,
    pub noise: bool,
    pub verdict: String,
    pub named: Vec<String>,
    /// Per named effect: its QAICc gain after the design effect (`Fit::adjusted_gain`), the
    /// evidence that named it (what a stricter threshold would keep).
    #[serde(default)]
    pub named_gain: Vec<f64>,
    /// Per hidden candidate: named itself, or in a family or confounded pair with a named one.
    pub right: Vec<bool>,
    /// Per hidden parameter whose candidate was named itself: (covered by the sandwich interval,
    /// covered by the profile interval where there is one).
    pub covered: Vec<(bool, Option<bool>)>,
    /// Per hidden candidate: its first parameter's distance from no effect over the diagnosis's
    /// detectability distance (search scale); None where not detectable in range.
    pub size_over_detectable: Vec<Option<f64>>,
    /// A `named` verdict with no flag on the names: no partial explanation, and no family,
    /// confounded pair or rival that involves a named effect ([`confident`]). Scored on
    /// out-of-library twins and on library twins whose names are all wrong.
    pub confident: bool,
}

/// Draws of twin `index`: uniforms on (0, 1).
fn uniforms(seed: u64, index: u32) -> impl FnMut() -> f64 {
    let mut k = 0u32;
    let mut buf = [0u32; 4];
    move || {
        if k % 4 == 0 {
            buf = draw(seed, index, Stream::Benchmark, k / 4);
        }
        let u = uniform_open(buf[(k % 4) as usize]);
        k += 1;
        u
    }
}

/// Draw the hidden values of `c`: each free parameter a fraction 10^U(-1.3, 0) of the way from
/// its no-effect value toward a bound (the farther one, or either at random when the no-effect
/// value is inside); a current's direction uniformly.
fn draw_hidden(c: &Candidate, u: &mut dyn FnMut() -> f64) -> Hidden {
    let mut values = Vec::new();
    let mut fraction = f64::NAN;
    for name in &c.free {
        let p = c.effect.params.iter().find(|q| q.name == *name).unwrap();
        if p.periodic {
            values.push((name.to_string(), p.lo + u() * (p.hi - p.lo)));
            continue;
        }
        let t0 = p.to_unit(p.neutral);
        let far = if t0 <= 1e-9 {
            1.0
        } else if t0 >= 1.0 - 1e-9 {
            0.0
        } else if u() < 0.5 {
            0.0
        } else {
            1.0
        };
        let f = 10f64.powf(-1.3 * u());
        if fraction.is_nan() {
            fraction = f;
        }
        values.push((name.to_string(), p.from_unit(t0 + f * (far - t0))));
    }
    Hidden {
        candidate: c.label(),
        values,
        fraction,
    }
}

/// An effect outside the library, by its draw: the wind from 25 deg further aft; the head seas
/// arriving 12 deg off only; or the drift x 1.5 in quartering seas only.
fn outside_library(s: &Scenario, which: usize) -> (Scenario, &'static str) {
    let mut s = s.clone();
    let name = match which {
        0 => {
            // Not `wind_scale` (the first benchmark's "beam wind x1.6 only" was exactly that on
            // a campaign whose only wind is abeam): the wind comes from 25 deg further aft, which
            // turns part of its load into surge, at the same speed.
            for case in &mut s.cases {
                if let Some(w) = case.condition.wind.as_mut() {
                    w.direction += 25f64.to_radians();
                }
            }
            "wind from 25 deg further aft"
        }
        1 => {
            for case in &mut s.cases {
                if case.labels.wave_heading_deg == 0.0 {
                    if let Some(w) = case.condition.waves.as_mut() {
                        w.direction += 12f64.to_radians();
                    }
                }
            }
            "head seas 12 deg off only"
        }
        _ => {
            for case in &mut s.cases {
                if case.labels.wave_heading_deg == 45.0 {
                    if let Some(w) = case.condition.waves.as_mut() {
                        let j = &w.spectrum;
                        w.spectrum = crate::model::waves::Jonswap::new(j.hs * 1.5f64.sqrt(), j.tp, j.gamma);
                    }
                }
            }
            "quartering-sea drift x1.5 only (Hs x sqrt 1.5)"
        }
    };
    (s, name)
}

fn applied_of(h: &Hidden, c: &Candidate) -> Applied {
    let pairs: Vec<(&str, f64)> = h.values.iter().map(|(k, v)| (k.as_str(), *v)).collect();
    Applied::new(c.effect.name, &pairs).expect("drawn values are within bounds")
}

/// Whether the diagnosis names `label`: itself, or a member of a family or confounded pair with
/// a named candidate.
fn names(d: &Diagnosis, label: &str) -> bool {
    let named: Vec<&str> = d.effects.iter().map(|f| f.candidate.as_str()).collect();
    named.contains(&label)
        || d.families
            .iter()
            .any(|f| f.members.iter().any(|m| m == label) && f.members.iter().any(|m| named.contains(&m.as_str())))
        || d.confounded
            .iter()
            .any(|(a, b, _)| (a == label && named.contains(&b.as_str())) || (b == label && named.contains(&a.as_str())))
}

/// What a twin hides, from its first uniform draw `r`: 20% null, 50% one effect, 15% a pair,
/// 15% outside the library; a focus overrides the draw ([`NOTHING`], [`OUTSIDE`], or effects:
/// one of them alone).
fn kind_of(r: f64, focus: &[String]) -> Kind {
    if focus.iter().any(|f| f == NOTHING) {
        Kind::Null
    } else if focus.iter().any(|f| f == OUTSIDE) {
        Kind::OutsideLibrary
    } else if !focus.is_empty() {
        Kind::Single
    } else if r < 0.2 {
        Kind::Null
    } else if r < 0.7 {
        Kind::Single
    } else if r < 0.85 {
        Kind::Pair
    } else {
        Kind::OutsideLibrary
    }
}

/// Run twin `index` of the benchmark. With a non-empty `focus` (effect names or candidate
/// labels) every twin hides one candidate drawn from those alone (a focused benchmark of effects
/// too rare in the full draw to state their recovery); the draws stay keyed to `index`. A focus
/// of [`NOTHING`] makes every twin a null twin, one of [`OUTSIDE`] an out-of-library twin. The
/// diagnosis runs `opts` on as many seeds as `opts.seeds` names, its own for this twin.
#[allow(clippy::too_many_arguments)]
pub fn run_twin(
    base: &Scenario,
    items: &[Item],
    unc: &Uncertainties,
    backend: &dyn Backend,
    opts: &Options,
    seed: u64,
    index: u32,
    focus: &[String],
    progress: &dyn Progress,
) -> Result<(TwinScore, Diagnosis), CompareError> {
    let mut u = uniforms(seed, index);
    let kind = kind_of(u(), focus);
    let noise = u() < 0.5;
    let first_seed = 100_000 + (u() * 1e6) as u32 * 10;
    let pick = |stage: Option<Stage>, u: &mut dyn FnMut() -> f64| {
        let pool: Vec<Candidate> = Stage::ALL
            .iter()
            .filter(|s| stage.is_none_or(|x| x == **s))
            .flat_map(|s| candidates(*s))
            .filter(|c| focus.is_empty() || focus.iter().any(|f| *f == c.label() || f == c.effect.name))
            .collect();
        assert!(
            !pool.is_empty(),
            "the benchmark's focus {focus:?} names no library candidate"
        );
        let i = ((u() * pool.len() as f64) as usize).min(pool.len() - 1);
        pool.into_iter().nth(i).unwrap()
    };
    let mut hidden_c = Vec::new();
    match kind {
        Kind::Single => hidden_c.push(pick(None, &mut u)),
        Kind::Pair => {
            let a = pick(None, &mut u);
            let others: Vec<Stage> = Stage::ALL.into_iter().filter(|s| *s != a.effect.stage).collect();
            let b = pick(Some(others[((u() * 2.0) as usize).min(1)]), &mut u);
            hidden_c.push(a);
            hidden_c.push(b);
        }
        _ => {}
    }
    let hidden: Vec<Hidden> = hidden_c.iter().map(|c| draw_hidden(c, &mut u)).collect();
    let (truth, outside) = if kind == Kind::OutsideLibrary {
        let (s, n) = outside_library(base, ((u() * 3.0) as usize).min(2));
        (s, n.to_string())
    } else {
        let applied: Vec<Applied> = hidden.iter().zip(&hidden_c).map(|(h, c)| applied_of(h, c)).collect();
        (apply_all(base, &applied), String::new())
    };
    let data = independent_records(&truth, items, first_seed, 4, noise, backend)?;
    // The diagnosis's own seeds, another draw for every twin (disjoint from its data's, which
    // are `first_seed + 100 k + j` for fewer than 500 records): with the same seeds for every
    // twin, every diagnosis would share one draw of its Monte Carlo error, and the rates would
    // be of that draw (seeds 0-3 realise 4-5% less drift than the mean of 100 at 3-hour records,
    // 2 of their standard errors: every null twin then saw a drift scale).
    let diagnosis_first = first_seed + DIAGNOSIS_SEEDS_AFTER;
    let opts = Options {
        seeds: (diagnosis_first..diagnosis_first + opts.seeds.len() as u32).collect(),
        ..opts.clone()
    };
    let d = diagnose(base, &data, unc, backend, &opts, progress)?;
    let mut covered = Vec::new();
    let mut size_over_detectable = Vec::new();
    for (h, c) in hidden.iter().zip(&hidden_c) {
        if let Some(f) = d.effects.iter().find(|f| f.candidate == h.candidate) {
            for (k, v) in &h.values {
                let p = c.effect.params.iter().find(|q| q.name == k.as_str()).unwrap();
                let inside = |iv: &[f64; 2]| p.interval_holds(*iv, *v);
                covered.push((
                    f.interval.get(k).is_some_and(inside),
                    f.profile_interval.get(k).map(inside),
                ));
            }
        }
        let first = &h.values[0];
        let p = c.effect.params.iter().find(|q| q.name == first.0).unwrap();
        let det = d
            .detectability
            .iter()
            .find(|r| r.candidate == h.candidate && r.parameter == first.0)
            .and_then(|r| r.smallest);
        size_over_detectable.push(det.map(|x| {
            (p.to_unit(first.1) - p.to_unit(p.neutral)).abs() / (p.to_unit(x) - p.to_unit(p.neutral)).abs().max(1e-12)
        }));
    }
    let score = TwinScore {
        index,
        right: hidden.iter().map(|h| names(&d, &h.candidate)).collect(),
        kind,
        hidden,
        outside,
        noise,
        verdict: d.verdict.clone(),
        named: d.effects.iter().map(|f| f.candidate.clone()).collect(),
        named_gain: d.effects.iter().map(|f| f.adjusted_gain).collect(),
        covered,
        size_over_detectable,
        confident: confident(&d),
    };
    Ok((score, d))
}

/// Whether a diagnosis names its effects without a flag on them: verdict `named`, no partial
/// explanation, and no family, confounded pair or rival that involves a named effect (a flag
/// between two candidates it did not name says nothing about the names).
fn confident(d: &Diagnosis) -> bool {
    let named = |l: &str| d.effects.iter().any(|f| f.candidate == l);
    d.verdict == "named"
        && d.partial.is_empty()
        && !d.families.iter().any(|f| f.members.iter().any(|m| named(m)))
        && !d.confounded.iter().any(|(a, b, _)| named(a) || named(b))
        && d.rivals.is_empty()
}

/// The benchmark's summary numbers.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Summary {
    pub twins: usize,
    pub null_twins: usize,
    pub false_positives: usize,
    pub outside_twins: usize,
    pub confident_wrong: usize,
    /// Twins hiding library effects that name something, and of those the ones named
    /// confidently (no flag) with none of their hidden effects right, and those named
    /// confidently with one right (what a wider rival window costs).
    pub library_named: usize,
    pub library_confident_wrong: usize,
    pub library_confident_right: usize,
    pub hidden: usize,
    pub detected: usize,
    pub right: usize,
    pub intervals: usize,
    pub covered: usize,
    pub profile_intervals: usize,
    pub profile_covered: usize,
}

impl Summary {
    pub fn of(scores: &[TwinScore]) -> Self {
        let mut s = Summary {
            twins: scores.len(),
            ..Default::default()
        };
        for t in scores {
            match t.kind {
                Kind::Null => {
                    s.null_twins += 1;
                    s.false_positives += usize::from(!t.named.is_empty());
                }
                Kind::OutsideLibrary => {
                    s.outside_twins += 1;
                    s.confident_wrong += usize::from(t.confident);
                }
                _ => {
                    s.hidden += t.hidden.len();
                    s.detected += t.hidden.len() * usize::from(!t.named.is_empty());
                    s.right += t.right.iter().filter(|r| **r).count();
                    if !t.named.is_empty() {
                        s.library_named += 1;
                        let any_right = t.right.iter().any(|r| *r);
                        s.library_confident_wrong += usize::from(t.confident && !any_right);
                        s.library_confident_right += usize::from(t.confident && any_right);
                    }
                }
            }
            for (sw, pr) in &t.covered {
                s.intervals += 1;
                s.covered += usize::from(*sw);
                if let Some(p) = pr {
                    s.profile_intervals += 1;
                    s.profile_covered += usize::from(*p);
                }
            }
        }
        s
    }
}

/// `benchmark.md`: the summary, the power table (detection and right naming against the hidden
/// size over the detectability limit, per hidden candidate) and the confusion matrix.
pub fn to_markdown(scores: &[TwinScore], command: &str) -> String {
    let s = Summary::of(scores);
    // A count with its proportion and the proportion's 95% Wilson interval.
    let rate = |k: usize, n: usize| {
        if n == 0 {
            return "0 of 0".to_string();
        }
        let [lo, hi] = crate::stats::wilson95(k as u32, n as u32);
        format!(
            "{k} of {n} ({:.0}%; 95% CI {:.0}-{:.0}%)",
            100.0 * k as f64 / n as f64,
            100.0 * lo,
            100.0 * hi
        )
    };
    let mut md = format!(
        "# Diagnosis recovery benchmark\n\n```\n{command}\n```\n\n| measure | value |\n|---|---|\n\
         | twins | {} |\n| false positives on null twins | {} |\n\
         | confident single wrong names on out-of-library twins | {} of {} |\n\
         | confident wrong names (no flag, no hidden effect right) on library twins that name something | {} of {} |\n\
         | confident right names (no flag, a hidden effect right) on library twins that name something | {} of {} |\n\
         | hidden effects named (itself, or its family or confounded partner) | {} |\n\
         | hidden effects in twins where anything was named | {} of {} |\n\
         | 95% profile intervals covering the truth (named hidden parameters) | {} |\n\
         | 95% sandwich intervals covering the truth | {} |\n\n",
        s.twins,
        rate(s.false_positives, s.null_twins),
        s.confident_wrong,
        s.outside_twins,
        s.library_confident_wrong,
        s.library_named,
        s.library_confident_right,
        s.library_named,
        rate(s.right, s.hidden),
        s.detected,
        s.hidden,
        rate(s.profile_covered, s.profile_intervals),
        rate(s.covered, s.intervals),
    );
    let bins = [(0.0, 0.5), (0.5, 1.0), (1.0, 2.0), (2.0, f64::INFINITY)];
    md += "## Power: hidden effects named, by size over the diagnosis's detectability limit\n\n| hidden | < 0.5 | 0.5-1 | 1-2 | > 2 | not detectable in range |\n|---|---|---|---|---|---|\n";
    let mut labels: Vec<String> = scores
        .iter()
        .flat_map(|t| t.hidden.iter().map(|h| h.candidate.clone()))
        .collect();
    labels.sort();
    labels.dedup();
    for l in &labels {
        let cells: Vec<(bool, f64)> = scores
            .iter()
            .flat_map(|t| {
                t.hidden
                    .iter()
                    .enumerate()
                    .filter(|(_, h)| &h.candidate == l)
                    .map(|(i, _)| (t.right[i], t.size_over_detectable[i].unwrap_or(f64::NAN)))
                    .collect::<Vec<_>>()
            })
            .collect();
        let cell = |f: &dyn Fn(f64) -> bool| {
            let sel: Vec<&(bool, f64)> = cells.iter().filter(|c| f(c.1)).collect();
            if sel.is_empty() {
                "-".to_string()
            } else {
                format!("{}/{}", sel.iter().filter(|c| c.0).count(), sel.len())
            }
        };
        let row: Vec<String> = bins.iter().map(|(a, b)| cell(&|r: f64| r >= *a && r < *b)).collect();
        md += &format!("| {l} | {} | {} |\n", row.join(" | "), cell(&|r: f64| r.is_nan()));
    }
    md += "\n## Confusion: hidden (rows) against named (columns), single-effect twins\n\n";
    let mut named: Vec<String> = scores.iter().flat_map(|t| t.named.clone()).collect();
    named.push("(none)".into());
    named.sort();
    named.dedup();
    md += &format!(
        "| hidden | {} |\n|---|{}\n",
        named.join(" | "),
        "---|".repeat(named.len())
    );
    for l in &labels {
        let row: Vec<String> = named
            .iter()
            .map(|n| {
                let k = scores
                    .iter()
                    .filter(|t| t.kind == Kind::Single && &t.hidden[0].candidate == l)
                    .filter(|t| {
                        if n == "(none)" {
                            t.named.is_empty()
                        } else {
                            t.named.contains(n)
                        }
                    })
                    .count();
                if k == 0 {
                    String::new()
                } else {
                    k.to_string()
                }
            })
            .collect();
        md += &format!("| {l} | {} |\n", row.join(" | "));
    }
    md
}

/// `benchmark.csv`: one row per twin.
pub fn to_csv(scores: &[TwinScore]) -> Result<Vec<u8>, crate::report::ReportError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "index",
        "kind",
        "hidden",
        "values",
        "outside",
        "noise",
        "verdict",
        "named",
        "right",
        "covered",
        "size_over_detectable",
    ])?;
    for t in scores {
        let join = |v: Vec<String>| v.join(";");
        w.write_record([
            t.index.to_string(),
            format!("{:?}", t.kind),
            join(t.hidden.iter().map(|h| h.candidate.clone()).collect()),
            join(
                t.hidden
                    .iter()
                    .map(|h| {
                        h.values
                            .iter()
                            .map(|(k, v)| format!("{k}={v:.4}"))
                            .collect::<Vec<_>>()
                            .join(" ")
                    })
                    .collect(),
            ),
            t.outside.clone(),
            t.noise.to_string(),
            t.verdict.clone(),
            join(t.named.clone()),
            join(t.right.iter().map(|r| r.to_string()).collect()),
            join(
                t.covered
                    .iter()
                    .map(|(a, b)| format!("{a}/{}", b.map_or("-".into(), |x| x.to_string())))
                    .collect(),
            ),
            join(
                t.size_over_detectable
                    .iter()
                    .map(|r| r.map_or("-".into(), |r| format!("{r:.3}")))
                    .collect(),
            ),
        ])?;
    }
    Ok(w.into_inner()?)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The draw's shares (20% null, 50% single, 15% pair, 15% outside) and the focuses that
    /// override it.
    #[test]
    fn a_twin_kind_follows_its_draw_unless_a_focus_names_it() {
        let none: [String; 0] = [];
        let kinds: Vec<Kind> = [0.1, 0.3, 0.75, 0.9].iter().map(|r| kind_of(*r, &none)).collect();
        assert_eq!(kinds, [Kind::Null, Kind::Single, Kind::Pair, Kind::OutsideLibrary]);
        let n = 10_000;
        let share = |k: Kind| {
            (0..n)
                .filter(|i| kind_of((*i as f64 + 0.5) / n as f64, &none) == k)
                .count()
        };
        assert_eq!(
            [
                share(Kind::Null),
                share(Kind::Single),
                share(Kind::Pair),
                share(Kind::OutsideLibrary)
            ],
            [2000, 5000, 1500, 1500]
        );
        for r in [0.1, 0.9] {
            assert_eq!(kind_of(r, &[NOTHING.to_string()]), Kind::Null);
            assert_eq!(kind_of(r, &[OUTSIDE.to_string()]), Kind::OutsideLibrary);
            assert_eq!(kind_of(r, &["current".to_string()]), Kind::Single);
        }
    }
}

//! Families, rivals and confounded pairs: the candidates a stage's items cannot tell apart
//! (docs/physics.md section 10, "Families" and "Rivals"), all judged on the stage's one scale
//! (QAICc with the stage's overdispersion).

use crate::scenario::effects::{Applied, Stage};

use super::super::compare::{CompareError, Comparison};
use super::candidates::{applied, candidates};
use super::stage::StageFit;
use super::{Fit, Options};

/// A family: candidates of one stage that fit about equally (QAICc within [`FAMILY_AICC`] of
/// the best on the stage's scale) and change the items alike (signature |cos| > [`FAMILY_COS`]).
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

/// QAICc difference (on the stage's scale) within which two candidates fit about equally: the
/// same margin a candidate needs over no effect at all to be ranked (`Options::min_aicc_gain`;
/// Burnham & Anderson 2002, section 2.6: differences below 4 leave real support for both).
pub const FAMILY_AICC: f64 = 4.0;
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

/// A stage's ranking: the fits best first, and per candidate its signature and size.
pub(super) struct Ranked {
    pub fits: Vec<Fit>,
    pub signatures: Vec<(String, Vec<f64>)>,
    pub sizes: Vec<(String, f64)>,
}

/// The common relative change (percent) of the items' magnitudes from `start` to `fitted`: the
/// weighted least-squares factor a of |S_fit| - |S_start| = a |S_start| over the items, weights
/// 1 / u^2, so the well-measured large items set it (for a flat thrust loss e it is 1 / e - 1 on
/// the DP forces). NaN when every start value is zero.
pub(super) fn relative_change(start: &Comparison, fitted: &Comparison) -> f64 {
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

/// signatures): the data cannot tell them apart.
pub(super) fn confounded_pairs(
    fits: &[Fit],
    signatures: &[(String, Vec<f64>)],
    opts: &Options,
) -> Vec<(String, String, f64)> {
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

impl StageFit<'_, '_> {
    /// The families of the stage: for each effect named in it, the candidates whose QAICc is
    /// within [`FAMILY_AICC`] of the named one's and whose signature correlates with it above
    /// [`FAMILY_COS`]; with the common size and the item that separates them best. A family of
    /// one is not reported.
    pub fn families(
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
}

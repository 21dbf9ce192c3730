//! The `[sweep]` table of a campaign: ranges of DP gains (the observer's LF noise, and a user's
//! controller's parameters as `controller.<key>`), as a
//! grid or a Latin hypercube of n points, expanded while the campaign is resolved into gain sets
//! `sweep-000`, ... (the matrix's gain-set dimension) whose parameters label the cases. The
//! results are the study `study::sweep`'s.

use serde::{Deserialize, Serialize};

use super::schema::{CampaignFile, GainSpec};
use crate::rng::Stream;

/// The sweep's points: gain-set name and parameter values (as `study::sweep::points_of` reads
/// them back from the scenario).
pub type Points = Vec<(String, Vec<(String, f64)>)>;

/// How the points are placed.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Design {
    /// Every combination of each parameter's `steps` values.
    #[default]
    Grid,
    /// Latin hypercube: `points` points, each parameter's range cut in `points` strata and each
    /// stratum used once (McKay, Beckman & Conover 1979).
    Lhs,
}

/// One swept gain: a key of a gain set (e.g. `p_sway_n_per_m`), its range and scale.
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SweepParam {
    pub name: String,
    pub min: f64,
    pub max: f64,
    /// Values per parameter on a grid.
    #[serde(default = "d_steps")]
    pub steps: usize,
    /// Spaced on a log scale.
    #[serde(default)]
    pub log: bool,
}

fn d_steps() -> usize {
    5
}

/// The `[sweep]` table.
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    #[serde(default)]
    pub design: Design,
    /// Points of a Latin hypercube.
    #[serde(default)]
    pub points: usize,
    /// The gain set the points start from (the others keep its values).
    pub base_gain_set: String,
    #[serde(rename = "param")]
    pub params: Vec<SweepParam>,
}

/// Parameter `p` at fraction t in [0, 1] of its range.
fn at(p: &SweepParam, t: f64) -> f64 {
    // The range's ends exactly (a grid's first and last values are the ones written).
    if t <= 0.0 {
        return p.min;
    }
    if t >= 1.0 {
        return p.max;
    }
    if p.log {
        (p.min.ln() + t * (p.max.ln() - p.min.ln())).exp()
    } else {
        p.min + t * (p.max - p.min)
    }
}

/// The design's points (fractions of each range), in a fixed order; LHS drawn by Philox keyed
/// on the campaign seed.
fn design(spec: &SweepSpec, seed: u64) -> Vec<Vec<f64>> {
    let d = spec.params.len();
    match spec.design {
        Design::Grid => {
            let mut pts = vec![Vec::new()];
            for p in &spec.params {
                let n = p.steps.max(1);
                let mut next = Vec::new();
                for base in &pts {
                    for k in 0..n {
                        let mut v = base.clone();
                        v.push(if n == 1 { 0.5 } else { k as f64 / (n - 1) as f64 });
                        next.push(v);
                    }
                }
                pts = next;
            }
            pts
        }
        Design::Lhs => crate::rng::latin_hypercube(spec.points, d, seed, Stream::Sweep),
    }
}

/// Swept observer settings (not gain-set keys): a factor on the observer's LF noise intensity
/// (the ESTIMATE the `observer_lf_noise` effect scales), applied to each point's DP.
pub const OBSERVER_PARAMS: [&str; 1] = ["observer_lf_noise_scale"];

/// Apply a point's observer parameters to a DP system.
pub fn apply_observer(dp: &mut crate::model::DpSystem, params: &[(String, f64)]) {
    for (name, v) in params {
        if name == "observer_lf_noise_scale" {
            for ax in &mut dp.observer {
                ax.lf_noise *= v;
            }
        }
    }
}

/// A problem with a `[sweep]`: (key, message, fix).
pub type SweepError = (String, String, String);

/// Expand `[sweep]` into gain sets `sweep-000`, ... added to the campaign's `gains` and run as
/// its `gain_sets`, with the base gain set itself last (the reference); `base` is the base gain
/// set's values. Returns the points (the reference is not one).
pub fn expand(spec: &mut CampaignFile, base: &GainSpec) -> Result<Points, SweepError> {
    let Some(sw) = spec.sweep.clone() else {
        return Ok(Vec::new());
    };
    let err = |k: &str, m: String, f: &str| (format!("sweep.{k}"), m, f.to_string());
    if sw.params.is_empty() {
        return Err(err(
            "param",
            "no [[sweep.param]]".into(),
            "add one, e.g. name = \"p_sway_n_per_m\", min = 50, max = 300",
        ));
    }
    let base_value = toml::Value::try_from(base).expect("a gain set serialises");
    for (i, p) in sw.params.iter().enumerate() {
        let known = match p.name.strip_prefix("controller.") {
            Some(key) => base.controller.contains_key(key),
            None => base_value.get(&p.name).is_some() || OBSERVER_PARAMS.contains(&p.name.as_str()),
        };
        if !known {
            return Err(err(
                &format!("param[{i}].name"),
                format!(
                    "`{}` is not a gain-set key, observer setting or controller parameter",
                    p.name
                ),
                "use a key of [gains.<name>] (e.g. p_sway_n_per_m, d_yaw_nms_per_deg), observer_lf_noise_scale, \
                 or controller.<key> for a key of the base gain set's `controller` table",
            ));
        }
        let ok = p.min.is_finite() && p.max.is_finite() && p.min <= p.max && (!p.log || p.min > 0.0);
        if !ok {
            return Err(err(
                &format!("param[{i}]"),
                format!("range {} to {}", p.min, p.max),
                "give finite min <= max (both > 0 with log = true)",
            ));
        }
    }
    let pts = design(&sw, spec.campaign.seed);
    if pts.is_empty() {
        return Err(err(
            "points",
            "the design has no points".into(),
            "give points >= 1 for design = \"lhs\"",
        ));
    }
    if pts.len() > 100_000 {
        return Err(err(
            "points",
            format!("{} points", pts.len()),
            "use at most 100,000 points (fewer steps or an LHS)",
        ));
    }
    let mut out = Vec::with_capacity(pts.len());
    spec.gain_sets.clear();
    for (k, t) in pts.iter().enumerate() {
        let name = format!("sweep-{k:03}");
        let mut v = base_value.clone();
        let mut values = Vec::new();
        let mut controller = base.controller.clone();
        for (p, &tj) in sw.params.iter().zip(t) {
            let x = at(p, tj);
            if let Some(key) = p.name.strip_prefix("controller.") {
                controller.insert(key.to_string(), x);
            } else if !OBSERVER_PARAMS.contains(&p.name.as_str()) {
                v.as_table_mut()
                    .expect("a table")
                    .insert(p.name.clone(), toml::Value::Float(x));
            }
            values.push((p.name.clone(), x));
        }
        let mut g: GainSpec = v.try_into().expect("the same keys as the base gain set");
        g.controller = controller;
        spec.gains.insert(name.clone(), g);
        spec.gain_sets.push(name.clone());
        out.push((name, values));
    }
    // The base gain set runs beside the points as the reference the front is read against
    // (the paper's Table 12 gains in the shipped sweep).
    spec.gain_sets.push(sw.base_gain_set.clone());
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn latin_hypercube_uses_every_stratum_once() {
        let spec = SweepSpec {
            design: Design::Lhs,
            points: 50,
            base_gain_set: "dp".into(),
            params: (0..3)
                .map(|i| SweepParam {
                    name: format!("p{i}"),
                    min: 0.0,
                    max: 1.0,
                    steps: 0,
                    log: false,
                })
                .collect(),
        };
        let pts = design(&spec, 9);
        assert_eq!(pts.len(), 50);
        for j in 0..3 {
            let mut strata: Vec<usize> = pts.iter().map(|p| (p[j] * 50.0) as usize).collect();
            strata.sort();
            assert_eq!(strata, (0..50).collect::<Vec<_>>(), "parameter {j}");
        }
        assert_eq!(design(&spec, 9), pts, "reproducible");
    }
}

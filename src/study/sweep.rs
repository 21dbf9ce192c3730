//! Gain-tuning sweeps (`[sweep]` in a campaign): ranges of DP gains (and the observer's LF
//! noise), as a grid or a Latin
//! hypercube of n points, each point a gain set run on every heading and environment with the
//! same seeds (common random numbers). The run writes `sweep.csv` (per point: worst-condition
//! P90 watch-circle radius and position SD, mean effort: power proxy and azimuth travel) with the
//! Pareto front of position keeping against effort marked, and its plot.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::campaign::schema::{CampaignFile, GainSpec};
use crate::rng::{draw, uniform_open, Stream};
use crate::stats::summary::Summary;

/// How the points are placed.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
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
#[derive(Clone, Debug, Deserialize, Serialize)]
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
#[derive(Clone, Debug, Deserialize, Serialize)]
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

/// The sweep's points: gain-set name and parameter values.
pub type Points = Vec<(String, Vec<(String, f64)>)>;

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
        Design::Lhs => {
            let n = spec.points;
            let mut cols: Vec<Vec<f64>> = Vec::with_capacity(d);
            for j in 0..d {
                // Fisher-Yates permutation of the strata, then a uniform point in each.
                let mut perm: Vec<usize> = (0..n).collect();
                for i in (1..n).rev() {
                    let r = draw(seed, j as u32, Stream::Sweep, i as u32);
                    let k = (uniform_open(r[0]) * (i + 1) as f64) as usize % (i + 1);
                    perm.swap(i, k);
                }
                cols.push(
                    (0..n)
                        .map(|i| {
                            let r = draw(seed, j as u32, Stream::Sweep, (n + i) as u32);
                            (perm[i] as f64 + uniform_open(r[1])) / n as f64
                        })
                        .collect(),
                );
            }
            (0..n).map(|i| (0..d).map(|j| cols[j][i]).collect()).collect()
        }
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
/// its `gain_sets`; `base` is the base gain set's values. Returns the points.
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
        if base_value.get(&p.name).is_none() && !OBSERVER_PARAMS.contains(&p.name.as_str()) {
            return Err(err(
                &format!("param[{i}].name"),
                format!("`{}` is not a gain-set key or observer setting", p.name),
                "use a key of [gains.<name>] (e.g. p_sway_n_per_m, d_yaw_nms_per_deg) or observer_lf_noise_scale",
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
        for (p, &tj) in sw.params.iter().zip(t) {
            let x = at(p, tj);
            if !OBSERVER_PARAMS.contains(&p.name.as_str()) {
                v.as_table_mut()
                    .expect("a table")
                    .insert(p.name.clone(), toml::Value::Float(x));
            }
            values.push((p.name.clone(), x));
        }
        let g: GainSpec = v.try_into().expect("the same keys as the base gain set");
        spec.gains.insert(name.clone(), g);
        spec.gain_sets.push(name.clone());
        out.push((name, values));
    }
    Ok(out)
}

/// The sweep points of a scenario built from a `[sweep]` (gain sets `sweep-NNN` and their
/// parameters), in order; empty for other scenarios.
pub fn points_of(s: &crate::scenario::Scenario) -> Points {
    let mut out: Points = Vec::new();
    for c in &s.cases {
        let g = &c.labels.gain_set;
        if g.starts_with("sweep-") && !out.iter().any(|(n, _)| n == g) {
            out.push((g.clone(), c.params.clone()));
        }
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

/// Which points are on the Pareto front of minimising every objective (rows of `objectives`).
pub fn pareto_front(objectives: &[Vec<f64>]) -> Vec<bool> {
    let dominated = |a: &[f64], b: &[f64]| {
        // b dominates a: no worse in every objective and better in one.
        b.iter().zip(a).all(|(y, x)| y <= x) && b.iter().zip(a).any(|(y, x)| y < x)
    };
    objectives
        .iter()
        .map(|a| a.iter().all(|v| v.is_finite()) && !objectives.iter().any(|b| dominated(a, b)))
        .collect()
}

/// Per point: position keeping and effort over its conditions.
#[derive(Clone, Debug, Serialize)]
pub struct PointResult {
    pub gain_set: String,
    pub params: Vec<(String, f64)>,
    /// Largest P90 watch-circle radius (Gumbel) over the point's conditions (m, campaign scale).
    pub radius_p90_worst_m: f64,
    pub sd_position_worst_m: f64,
    /// Mean power proxy and azimuth travel over the conditions.
    pub power_proxy_mean: f64,
    pub azimuth_travel_mean_deg: f64,
    pub pareto: bool,
}

/// Aggregate a run's summary per point and mark the front (radius P90 against power proxy).
pub fn results(summary: &Summary, points: &Points) -> Vec<PointResult> {
    let mut by: BTreeMap<&str, Vec<&crate::stats::summary::CaseSummary>> = BTreeMap::new();
    for c in &summary.cases {
        by.entry(c.labels.gain_set.as_str()).or_default().push(c);
    }
    let mut out: Vec<PointResult> = points
        .iter()
        .filter_map(|(name, params)| {
            let cases = by.get(name.as_str())?;
            let m = |n: &str| -> Vec<f64> { cases.iter().map(|c| c.metric(n).map_or(f64::NAN, |e| e.mean)).collect() };
            let n = cases.len() as f64;
            Some(PointResult {
                gain_set: name.clone(),
                params: params.clone(),
                radius_p90_worst_m: cases.iter().map(|c| c.extremes.p90_m).fold(f64::NEG_INFINITY, f64::max),
                sd_position_worst_m: m("sd_position_m").into_iter().fold(f64::NEG_INFINITY, f64::max),
                power_proxy_mean: m("mean_power_proxy").iter().sum::<f64>() / n,
                azimuth_travel_mean_deg: m("azimuth_travel_mean_deg").iter().sum::<f64>() / n,
                pareto: false,
            })
        })
        .collect();
    let obj: Vec<Vec<f64>> = out
        .iter()
        .map(|p| vec![p.radius_p90_worst_m, p.power_proxy_mean])
        .collect();
    for (p, f) in out.iter_mut().zip(pareto_front(&obj)) {
        p.pareto = f;
    }
    out
}

/// `sweep.csv`, `sweep.md` and the front's plot in `out`.
pub fn write(summary: &Summary, points: &Points, out: &Path) -> anyhow::Result<Vec<PathBuf>> {
    use crate::report::plot::{Chart, Mark, Series};
    let res = results(summary, points);
    let mut w = csv::Writer::from_writer(Vec::new());
    let names: Vec<String> = points
        .first()
        .map_or(Vec::new(), |p| p.1.iter().map(|(n, _)| n.clone()).collect());
    let mut header = vec!["gain_set".to_string()];
    header.extend(names.iter().cloned());
    header.extend(
        [
            "radius_p90_worst_m",
            "sd_position_worst_m",
            "power_proxy_mean",
            "azimuth_travel_mean_deg",
            "pareto",
        ]
        .map(String::from),
    );
    w.write_record(&header)?;
    for p in &res {
        let mut rec = vec![p.gain_set.clone()];
        rec.extend(p.params.iter().map(|(_, v)| v.to_string()));
        rec.extend(
            [
                p.radius_p90_worst_m,
                p.sd_position_worst_m,
                p.power_proxy_mean,
                p.azimuth_travel_mean_deg,
            ]
            .iter()
            .map(|v| v.to_string()),
        );
        rec.push(p.pareto.to_string());
        w.write_record(&rec)?;
    }
    crate::io::write_atomic(&out.join("sweep.csv"), &w.into_inner()?)?;
    let mut front: Vec<&PointResult> = res.iter().filter(|p| p.pareto).collect();
    front.sort_by(|a, b| a.power_proxy_mean.total_cmp(&b.power_proxy_mean));
    let mut md = format!(
        "# Gain sweep: {} points\n\nPosition keeping (largest P90 watch-circle radius over the point's conditions) against effort (mean power proxy, sum of (k n^2)^1.5); the Pareto front, least effort first:\n\n| gain set | {} | radius P90 worst (m) | power proxy | azimuth travel (deg) |\n|---|{}---|---|---|\n",
        res.len(),
        names.join(" | "),
        "---|".repeat(names.len())
    );
    for p in &front {
        md += &format!(
            "| {} | {} | {:.4} | {:.4e} | {:.0} |\n",
            p.gain_set,
            p.params
                .iter()
                .map(|(_, v)| format!("{v:.4}"))
                .collect::<Vec<_>>()
                .join(" | "),
            p.radius_p90_worst_m,
            p.power_proxy_mean,
            p.azimuth_travel_mean_deg
        );
    }
    let pts = |f: bool| -> Vec<(f64, f64)> {
        let mut v: Vec<(f64, f64)> = res
            .iter()
            .filter(|p| p.pareto == f)
            .map(|p| (p.power_proxy_mean, p.radius_p90_worst_m))
            .collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v
    };
    let chart = Chart {
        title: format!("Gain sweep: watch circle against effort ({} points)", res.len()),
        x_label: "mean power proxy, sum (k n^2)^1.5 (N^1.5, campaign scale)".into(),
        y_label: "worst-condition P90 watch-circle radius (m, campaign scale)".into(),
        series: vec![
            Series::new("dominated", pts(false), Mark::Hollow),
            Series::new("Pareto front", pts(true), Mark::Points),
            Series::new("front", pts(true), Mark::Line),
        ],
        diagonal: false,
    };
    let mut files = chart.save(&out.join("plots").join("sweep-pareto"))?;
    for f in files.iter().filter(|f| f.extension().is_some_and(|e| e == "png")) {
        let rel = f.strip_prefix(out).unwrap_or(f);
        md += &format!("\n![{}]({})\n", rel.display(), rel.display());
    }
    crate::io::write_atomic(&out.join("sweep.md"), md.as_bytes())?;
    files.push(out.join("sweep.md"));
    files.push(out.join("sweep.csv"));
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pareto_front_of_a_synthetic_set() {
        // (radius, effort): the front is the lower-left staircase.
        let pts = vec![
            vec![1.0, 5.0], // front
            vec![2.0, 3.0], // front
            vec![3.0, 1.0], // front
            vec![2.5, 3.5], // dominated by (2, 3)
            vec![3.0, 3.0], // dominated by (2, 3)
            vec![1.0, 6.0], // dominated by (1, 5)
            vec![f64::NAN, 0.0],
        ];
        assert_eq!(pareto_front(&pts), vec![true, true, true, false, false, false, false]);
        // Ties: equal points do not dominate each other.
        assert_eq!(pareto_front(&[vec![1.0, 1.0], vec![1.0, 1.0]]), vec![true, true]);
    }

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

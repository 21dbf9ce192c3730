//! `report.md` and its plots: what a run found, in tables a reader can paste into a design report
//! (units and scale stated) with titled, labelled plots beside them (PNG and SVG, `plots/`).
//! Built only from the [`Summary`] and the scenario, so any backend's run reports alike.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::report::plot::{Chart, Mark, Pages, Polar, Series};
use crate::scenario::{Method, Scenario};
use crate::stats::summary::{CaseSummary, Summary};
use crate::units::Froude;

/// Watch-circle histograms per image (every condition has one; `summary.json` has the data).
pub const HISTOGRAMS_PER_PAGE: usize = 6;

/// Three significant figures, "-" for NaN.
fn f(v: f64) -> String {
    super::summary::sig_figs(v, 3)
}

/// A case group spelled out for a plot's title: "dp, environment none, gains dp".
fn group_label(c: &CaseSummary) -> String {
    let l = &c.labels;
    format!("{}, environment {}, gains {}", l.method, l.environment, l.gain_set)
}

/// The scale sentence of a report: campaign units, and the full-scale conversion if any.
fn scale_statement(s: &Scenario) -> String {
    let fs = s.to_full_scale;
    if fs.length > 1.0 {
        format!(
            "Values are at the campaign's model scale (N, N m, m, deg) unless marked FS; full scale is Froude scaling with length ratio {} and density ratio {} (forces x lambda^3 rho_FS/rho_MS).",
            fs.length, fs.density
        )
    } else {
        "Values are full scale (N, N m, m, deg).".into()
    }
}

/// The design report of a run: `report.md` and `plots/`.
pub struct DesignReport;

impl<'a> super::Exporter<super::RunResults<'a>> for DesignReport {
    fn write(&self, run: &super::RunResults<'a>, dir: &Path) -> Result<Vec<PathBuf>, crate::report::ReportError> {
        // A calibrated run reports its point values here (the draws are in calibration.md).
        if crate::stats::calibration::is_calibrated(run.scenario) {
            let at_point = crate::stats::summary::Summary {
                cases: run
                    .summary
                    .cases
                    .iter()
                    .filter(|c| crate::scenario::calibration::draw_of(&c.params) == Some(0))
                    .cloned()
                    .collect(),
                ..run.summary.clone()
            };
            return write(run.scenario, &at_point, dir);
        }
        write(run.scenario, run.summary, dir)
    }
}

/// Write `report.md` and `plots/` into `out`; returns the files written.
pub fn write(scenario: &Scenario, summary: &Summary, out: &Path) -> Result<Vec<PathBuf>, crate::report::ReportError> {
    let plots_dir = out.join("plots");
    crate::io::create_output_subdir(&plots_dir)?;
    let fs = scenario.to_full_scale;
    let model = fs.length > 1.0;
    let unit_len = if model { "m, model scale" } else { "m" };
    let mut md = intro(scenario, summary);
    md += &watch_circle_table(summary, fs, model);
    md += &force_table(summary, model);
    md += &narrow_band_table(summary);
    md += "\n## Plots\n\n";
    let mut files = polars(summary, &plots_dir, model, unit_len)?;
    files.extend(histograms(summary, &plots_dir, unit_len)?);
    for p in files.iter().filter(|p| p.extension().is_some_and(|e| e == "png")) {
        let rel = p.strip_prefix(out).unwrap_or(p);
        md += &format!("![{}]({})\n\n", rel.display(), rel.display());
    }
    crate::io::write_atomic(&out.join("report.md"), md.as_bytes())?;
    files.push(out.join("report.md"));
    Ok(files)
}

/// The report's opening: what was run, at which scale.
fn intro(scenario: &Scenario, summary: &Summary) -> String {
    let fs = scenario.to_full_scale;
    let model = fs.length > 1.0;
    let st = &scenario.settings;
    let mut md = format!("# {}: stationkeeping report\n\n", summary.scenario);
    md += &format!(
        "{} realisations over {} conditions; records of {:.1} s after {:.1} s warm-up (dt {} s){}. {}\n\n",
        summary.cases.iter().map(|c| c.seeds).sum::<usize>(),
        summary.cases.len(),
        st.record_steps() as f64 * st.dt,
        st.warmup_steps() as f64 * st.dt,
        st.dt,
        if model {
            format!(", {:.0} s full scale", fs.time(st.record_steps() as f64 * st.dt))
        } else {
            String::new()
        },
        scale_statement(scenario)
    );
    md += "Intervals are 95%: Student-t for means over seeds, percentile bootstrap over seeds for the Gumbel extremes.\n\n";
    md += &environment_table(scenario);
    md += &vessel_table(scenario);
    md
}

/// The environments as run, one row per environment name (the first case that has it; the
/// wave heading is per case, so the headings are listed once below), at the campaign's scale.
fn environment_table(scenario: &Scenario) -> String {
    let mut md = String::from("## Environments (campaign scale)\n\n| environment | Hs (m) | Tp (s) | gamma | wave drift damping | wind (m/s, from deg) | gusts | current (m/s, from deg) |\n|---|---|---|---|---|---|---|---|\n");
    let mut seen: Vec<&str> = Vec::new();
    for c in &scenario.cases {
        if seen.contains(&c.labels.environment.as_str()) {
            continue;
        }
        seen.push(&c.labels.environment);
        let cond = &c.condition;
        // The sea most of the environment's cases have; cases with other seas (a wave
        // override of one method and heading) are counted beside it.
        let mut seas: Vec<((String, String), usize)> = Vec::new();
        for other in scenario
            .cases
            .iter()
            .filter(|o| o.labels.environment == c.labels.environment)
        {
            if let Some(w) = &other.condition.waves {
                let key = (f(w.spectrum.hs), f(w.spectrum.tp));
                match seas.iter_mut().find(|(k, _)| *k == key) {
                    Some((_, n)) => *n += 1,
                    None => seas.push((key, 1)),
                }
            }
        }
        seas.sort_by(|a, b| b.1.cmp(&a.1));
        let other_seas: Vec<String> = seas
            .iter()
            .skip(1)
            .map(|((h, t), n)| format!("{h} / {t} in {n} case(s)"))
            .collect();
        let (hs, tp, gamma, dd) = cond
            .waves
            .as_ref()
            .map_or(("-".into(), "-".into(), "-".into(), "-".into()), |w| {
                let (hs, tp) = seas.first().map(|s| s.0.clone()).unwrap_or_default();
                let note = if other_seas.is_empty() {
                    String::new()
                } else {
                    format!(" (overridden: {})", other_seas.join(", "))
                };
                (hs + &note, tp, f(w.spectrum.gamma), f(w.drift_damping))
            });
        let wind = cond.wind.as_ref().map_or("none".into(), |w| {
            format!("{} from {}", f(w.speed), f(w.direction.to_degrees()))
        });
        let gusts = cond
            .wind
            .as_ref()
            .map_or("-", |w| if w.gust.is_some() { "NPD" } else { "steady" });
        let current = cond.current.as_ref().map_or("none".into(), |u| {
            format!("{} from {}", f(u.speed), f(u.direction.to_degrees()))
        });
        md += &format!(
            "| {} | {hs} | {tp} | {gamma} | {dd} | {wind} | {gusts} | {current} |\n",
            c.labels.environment
        );
    }
    let mut headings: Vec<f64> = scenario.cases.iter().map(|c| c.labels.wave_heading_deg).collect();
    headings.sort_by(f64::total_cmp);
    headings.dedup();
    md += &format!(
        "\nWave headings (deg, from the bow): {}.\n\n",
        headings.iter().map(|h| f(*h)).collect::<Vec<_>>().join(", ")
    );
    md
}

/// The vessel particulars as run (SI, campaign scale), and how each method holds it.
fn vessel_table(scenario: &Scenario) -> String {
    let mut md = String::from("## Vessel (campaign scale)\n\n| vessel | mass (kg) | yaw inertia (kg m^2) | linear damping [surge, sway, yaw] | thrusters | max thrust each (N) | drift factors |\n|---|---|---|---|---|---|---|\n");
    for v in &scenario.vessels {
        let thrust: Vec<String> = v.thrusters.iter().map(|t| f(t.max_thrust)).collect();
        md += &format!(
            "| {} | {} | {} | {}, {}, {} | {} | {} | {}, {}, {} |\n",
            v.name,
            f(v.mass),
            f(v.inertia_z),
            f(v.linear_damping[0]),
            f(v.linear_damping[1]),
            f(v.linear_damping[2]),
            v.thrusters.len(),
            thrust.join(", "),
            f(v.drift_scale[0]),
            f(v.drift_scale[1]),
            f(v.drift_scale[2]),
        );
    }
    let mut methods: Vec<(String, String)> = Vec::new();
    for c in &scenario.cases {
        let how = match &c.condition.holding {
            crate::model::Holding::Dp(dp) => format!(
                "DP, gain set `{}`: Kp {} N/m, {} N/m, {} N m/rad; Kd {} N s/m, {} N s/m, {} N m s/rad",
                c.labels.gain_set,
                f(dp.gains.p[0]),
                f(dp.gains.p[1]),
                f(dp.gains.p[2]),
                f(dp.gains.d[0]),
                f(dp.gains.d[1]),
                f(dp.gains.d[2])
            ),
            crate::model::Holding::Mooring { stiffness } => format!(
                "springs {} N/m, {} N/m, {} N m/rad",
                f(stiffness[0]),
                f(stiffness[1]),
                f(stiffness[2])
            ),
        };
        let key = format!("{} / {}", c.labels.method, c.labels.gain_set);
        if !methods.iter().any(|(k, _)| *k == key) {
            methods.push((key, how));
        }
    }
    md += "\n| method | holding |\n|---|---|\n";
    for (k, how) in methods {
        md += &format!("| {k} | {how} |\n");
    }
    md + "\n"
}

/// The watch-circle table: per case, the distribution of the largest radius and its Gumbel extremes.
fn watch_circle_table(summary: &Summary, fs: Froude, model: bool) -> String {
    let mut md = String::new();
    md += "## Watch circle (largest radius of the measurement point per record)\n\n";
    md += "| method | environment | gains | heading (deg) | seeds | P50 (m) | P90 (m) | P99 (m) | Gumbel MPM (m) [95%] | Gumbel P90 (m) [95%] |";
    if model {
        md += " P90 FS (m) |";
    }
    md += "\n|---|---|---|---|---|---|---|---|---|---|";
    if model {
        md += "---|";
    }
    md += "\n";
    for c in &summary.cases {
        let d = &c
            .distributions
            .iter()
            .find(|d| d.name == "radius_max_m")
            .expect("radius is summarised")
            .distribution;
        let x = &c.extremes;
        md += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} [{}, {}] | {} [{}, {}] |",
            c.labels.method,
            c.labels.environment,
            c.labels.gain_set,
            c.labels.wave_heading_deg,
            c.seeds,
            f(d.p50),
            f(d.p90),
            f(d.p99),
            f(x.mpm_m),
            f(x.mpm_ci95_m[0]),
            f(x.mpm_ci95_m[1]),
            f(x.p90_m),
            f(x.p90_ci95_m[0]),
            f(x.p90_ci95_m[1]),
        );
        if model {
            md += &format!(" {} |", f(fs.length(d.p90)));
        }
        md += "\n";
    }
    md
}

/// The stationkeeping-force table: means over seeds with their 95% intervals.
fn force_table(summary: &Summary, model: bool) -> String {
    let mut md = String::new();
    md += "\n## Stationkeeping force (mean over each record; mean over seeds +- 95%)\n\n";
    md += "| method | environment | gains | heading (deg) | Fx (N) | Fy (N) | Mz (N m) | abs(F) P50 (N) | abs(F) P90 (N) | position SD (m) |";
    if model {
        md += " abs(F) FS (kN) |";
    }
    md += "\n|---|---|---|---|---|---|---|---|---|---|";
    if model {
        md += "---|";
    }
    md += "\n";
    for c in &summary.cases {
        let m = |n: &str| c.metric(n).map_or((f64::NAN, f64::NAN), |e| (e.mean, e.ci95));
        let dist = |n: &str| {
            &c.distributions
                .iter()
                .find(|d| d.name == n)
                .expect("summarised")
                .distribution
        };
        let pm = |(a, b): (f64, f64)| format!("{} +- {}", f(a), f(b));
        md += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            c.labels.method,
            c.labels.environment,
            c.labels.gain_set,
            c.labels.wave_heading_deg,
            pm(m("mean_fx_n")),
            pm(m("mean_fy_n")),
            pm(m("mean_mz_nm")),
            f(dist("mean_force_n").p50),
            f(dist("mean_force_n").p90),
            pm(m("sd_position_m")),
        );
        if let Some(full) = &c.full_scale {
            md += &format!(" {} |", pm((full.mean_force_kn, full.mean_force_kn_ci95)));
        }
        md += "\n";
    }
    md
}

/// The extremes check: Gumbel MPM against the narrow-band Gaussian estimate.
fn narrow_band_table(summary: &Summary) -> String {
    let mut md = String::new();
    md +=
        "\n## Extremes check: Gumbel MPM of the per-record max |x|, |y| against the narrow-band Gaussian estimate\n\n";
    md += "|mean| + sigma sqrt(2 ln N), N = record / T_n, T_n the holding system's natural period (mass + added mass over mooring stiffness or DP P gain). A ratio well above 1 says the response is broader-banded than the LF resonance alone (wave-frequency motion, slow drift).\n\n";
    md += "| method | environment | gains | heading (deg) | axis | sigma (m) | T_n (s) | N | narrow-band MPM (m) | Gumbel MPM (m) | ratio |\n|---|---|---|---|---|---|---|---|---|---|---|\n";
    let mut still = 0;
    for c in &summary.cases {
        let largest = c.extremes.narrow_band.iter().map(|nb| nb.sigma_m).fold(0.0, f64::max);
        for nb in &c.extremes.narrow_band {
            if nb.sigma_m <= STILL_AXIS * largest {
                still += 1;
                continue;
            }
            md += &format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                c.labels.method,
                c.labels.environment,
                c.labels.gain_set,
                c.labels.wave_heading_deg,
                nb.axis,
                f(nb.sigma_m),
                f(nb.natural_period_s),
                f(nb.cycles),
                f(nb.narrow_band_mpm_m),
                f(nb.gumbel_mpm_m),
                f(nb.gumbel_mpm_m / nb.narrow_band_mpm_m),
            );
        }
    }
    if still > 0 {
        md += &format!(
            "\n{still} axis row(s) left out: no motion in that axis (sigma at most {STILL_AXIS:e} of the case's other axis, e.g. sway in a head sea without wind), where the ratio means nothing.\n"
        );
    }
    md
}

/// An axis whose position SD is at most this fraction of the case's larger one has no motion of
/// its own (round-off: sway in a head sea without wind); the extremes check leaves it out.
const STILL_AXIS: f64 = 1e-6;

/// The polars per method (watch circle, force, DP utilisation), one series per environment and
/// gain set; returns the files written.
fn polars(
    summary: &Summary,
    plots_dir: &Path,
    model: bool,
    unit_len: &str,
) -> Result<Vec<PathBuf>, crate::report::ReportError> {
    let mut files = Vec::new();
    let mut by_method: BTreeMap<String, BTreeMap<String, Vec<&CaseSummary>>> = BTreeMap::new();
    for c in &summary.cases {
        by_method
            .entry(c.labels.method.clone())
            .or_default()
            .entry(format!(
                "environment {}, gains {}",
                c.labels.environment, c.labels.gain_set
            ))
            .or_default()
            .push(c);
    }
    for (method, groups) in &by_method {
        // Each statistic with its 95% interval [low, high] per case.
        type Stat<'a> = &'a dyn Fn(&CaseSummary) -> (f64, [f64; 2]);
        let polar = |title: String, radial: String, value: Stat| -> HeadingPlot {
            let series: Vec<Series> = groups
                .iter()
                .map(|(g, cases)| {
                    let mut pts: Vec<(f64, (f64, [f64; 2]))> =
                        cases.iter().map(|c| (c.labels.wave_heading_deg, value(c))).collect();
                    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                    let mark = if pts.len() >= 2 { Mark::Line } else { Mark::Points };
                    Series::new(g.clone(), pts.iter().map(|p| (p.0, p.1 .0)).collect(), mark)
                        .with_bounds(pts.iter().map(|p| p.1 .1).collect())
                })
                .collect();
            HeadingPlot::of(title, radial, series)
        };
        let mean = |name: &'static str| {
            move |c: &CaseSummary| {
                c.metric(name).map_or((f64::NAN, [f64::NAN; 2]), |e| {
                    (e.mean, [e.mean - e.ci95, e.mean + e.ci95])
                })
            }
        };
        let radius = |c: &CaseSummary| (c.extremes.p90_m, c.extremes.p90_ci95_m);
        let p = polar(
            format!("{method}: watch-circle radius per wave heading (Gumbel P90, 95% bootstrap interval)"),
            format!("radius ({unit_len})"),
            &radius,
        );
        files.extend(p.save(&plots_dir.join(format!("watch-circle-{method}")))?);
        let p = polar(
            format!("{method}: mean stationkeeping force per wave heading (95% interval)"),
            format!("|F| ({})", if model { "N, model scale" } else { "N" }),
            &mean("mean_force_n"),
        );
        files.extend(p.save(&plots_dir.join(format!("force-{method}")))?);
        if Method::is_dp(method) {
            let p = polar(
                format!("{method}: peak thrust utilisation per wave heading (mean over seeds, 95% interval)"),
                "max T_cmd / T_max (-)".into(),
                &mean("max_thrust_utilisation_mean"),
            );
            files.extend(p.save(&plots_dir.join(format!("utilisation-{method}")))?);
        }
    }
    Ok(files)
}

/// A statistic per wave heading: a polar where the headings go round (5 or more), else a
/// chart against heading (three headings spread over a full circle read as a misleading shape).
enum HeadingPlot {
    Polar(Polar),
    Chart(Chart),
}

impl HeadingPlot {
    /// Polars need this many distinct headings.
    const POLAR_HEADINGS: usize = 5;
    /// Below that, the series at one heading are drawn this far apart (deg).
    const DODGE_DEG: f64 = 1.5;

    fn of(title: String, label: String, series: Vec<Series>) -> Self {
        let mut headings: Vec<i64> = series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| (p.0 * 1e6).round() as i64))
            .collect();
        headings.sort();
        headings.dedup();
        if headings.len() >= Self::POLAR_HEADINGS {
            HeadingPlot::Polar(Polar {
                title,
                radial_label: label,
                series,
                max_radius: None,
                circles: Vec::new(),
            })
        } else {
            // Too few headings to join: each heading a marker with its interval, no line
            // implying values between them; the series side by side (DODGE_DEG apart) so
            // markers at one heading do not hide each other.
            let n = series.len() as f64;
            let series = series
                .into_iter()
                .enumerate()
                .map(|(i, mut s)| {
                    s.mark = Mark::Points;
                    let shift = (i as f64 - (n - 1.0) / 2.0) * Self::DODGE_DEG;
                    s.points.iter_mut().for_each(|p| p.0 += shift);
                    s
                })
                .collect();
            HeadingPlot::Chart(Chart {
                title,
                x_label: "wave heading (deg, from the bow; series side by side)".into(),
                y_label: label,
                series,
                diagonal: false,
                marks: Vec::new(),
                counts: false,
            })
        }
    }

    fn save(&self, stem: &Path) -> Result<Vec<PathBuf>, crate::report::plot::PlotError> {
        match self {
            HeadingPlot::Polar(p) => p.save(stem),
            HeadingPlot::Chart(c) => c.save(stem),
        }
    }
}

/// The radius histograms of every case, [`HISTOGRAMS_PER_PAGE`] to an image (in summary
/// order), each with integer counts and its sample P90 and Gumbel most probable maximum marked;
/// returns the files written.
fn histograms(summary: &Summary, plots_dir: &Path, unit_len: &str) -> Result<Vec<PathBuf>, crate::report::ReportError> {
    let mut charts = Vec::new();
    for c in &summary.cases {
        let d = &c
            .distributions
            .iter()
            .find(|d| d.name == "radius_max_m")
            .expect("summarised")
            .distribution;
        let h = &d.histogram;
        if h.counts.is_empty() {
            continue;
        }
        let w = h.edges[1] - h.edges[0];
        let pts = h
            .counts
            .iter()
            .enumerate()
            .map(|(i, n)| (h.edges[i] + w / 2.0, *n as f64))
            .collect();
        charts.push(Chart {
            title: format!(
                "{}, {} deg ({} seeds)",
                group_label(c),
                c.labels.wave_heading_deg,
                c.seeds
            ),
            x_label: format!("largest radius per record ({unit_len})"),
            y_label: "seeds (-)".into(),
            series: vec![Series::new("per-seed maxima", pts, Mark::Bars { width: w * 0.9 })],
            diagonal: false,
            marks: vec![("P90".into(), d.p90), ("Gumbel MPM".into(), c.extremes.mpm_m)],
            counts: true,
        });
    }
    let mut files = Vec::new();
    for (page, chunk) in charts.chunks(HISTOGRAMS_PER_PAGE).enumerate() {
        let pages = Pages {
            charts: chunk,
            cols: chunk.len().min(3),
        };
        files.extend(pages.save(&plots_dir.join(format!("radius-histograms-{:02}", page + 1)))?);
    }
    Ok(files)
}

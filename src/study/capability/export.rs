//! The outputs of a capability study: `capability.csv`, `capability.json`, `capability.md` and
//! the polars (capability, watch circle and utilisation at each heading's number), behind the
//! report's [`Exporter`] trait.

use std::path::{Path, PathBuf};

use super::{Capability, Config, HeadingResult, Tally};
use crate::io::write_atomic;
use crate::report::Exporter;

/// Every file of a study (a whole one, not a shard), with `title` on the Markdown report.
pub struct CapabilityFiles {
    pub title: String,
}

impl Exporter<Capability> for CapabilityFiles {
    fn write(&self, c: &Capability, dir: &Path) -> Result<Vec<PathBuf>, crate::report::ReportError> {
        crate::io::create_dir(dir)?;
        let (csv, json, md) = (
            dir.join("capability.csv"),
            dir.join("capability.json"),
            dir.join("capability.md"),
        );
        write_atomic(&csv, &to_csv(c)?)?;
        write_atomic(&json, &serde_json::to_vec_pretty(c)?)?;
        let mut text = to_markdown(c, &self.title);
        let mut plots = plot(c, &dir.join("capability-polar"))?;
        plots.extend(plot_at_capability(c, dir)?);
        text += &crate::report::plot::markdown_links(&plots, dir);
        write_atomic(&md, text.as_bytes())?;
        plots.extend([csv, json, md]);
        Ok(plots)
    }
}

/// Write a study's outputs into `dir` ([`CapabilityFiles`]); returns the files written.
pub fn write(c: &Capability, dir: &Path, title: &str) -> Result<Vec<PathBuf>, crate::report::ReportError> {
    CapabilityFiles { title: title.into() }.write(c, dir)
}

/// `capability.csv`: one row per configuration and heading.
pub fn to_csv(c: &Capability) -> Result<Vec<u8>, crate::report::ReportError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "config",
        "heading_deg",
        "number",
        "p_hold",
        "p_hold_lo95",
        "p_hold_hi95",
        "seeds",
        "next_number_p_hold",
        "next_number_seeds",
        "limiting_criterion",
        "uncertain",
        "static_number",
        "static_optimal_number",
        "static_rated_number",
        "limited_by",
    ])?;
    for r in &c.results {
        let at = r.at_number.as_ref();
        let next = r.at_next.as_ref();
        let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.4}"));
        w.write_record([
            r.config.label(),
            format!("{}", r.heading_deg),
            r.number.to_string(),
            opt(at.map(Tally::probability)),
            opt(at.map(|t| t.interval()[0])),
            opt(at.map(|t| t.interval()[1])),
            at.map_or(String::new(), |t| t.seeds.to_string()),
            opt(next.map(Tally::probability)),
            next.map_or(String::new(), |t| t.seeds.to_string()),
            next.map_or("-", Tally::limiting).to_string(),
            r.uncertain.to_string(),
            r.static_number.to_string(),
            r.static_optimal_number.to_string(),
            r.static_rated_number.map_or(String::new(), |n| n.to_string()),
            r.limited_by().to_string(),
        ])?;
    }
    Ok(w.into_inner()?)
}

/// `capability.md`: the polar as a table (intact, worst single failure and which, static).
pub fn to_markdown(c: &Capability, title: &str) -> String {
    let mut s = format!(
        "# {title}\n\nHighest capability number per heading at which the probability of holding (radius <= {} m full scale, |heading| <= {} deg over the record) is at least {} (Wilson 95% interval on the probability); {} realisations. Limited by: what stops the vessel at the next number, thrust (its mean load is beyond the thrusters' capacity), power (within their rated thrust, but their redundancy groups lack the power), or the watch circle or heading (within capacity; the dynamics break the criterion). Static: the environment's mean load against the thrusters (no dynamics), with the DP's least-squares allocation (holds where the allocated thrust meets the command within {:.0}%) and with the capacity-optimal one (holds where a multiple of at least 1 of the command fits the thrusters' caps and keep-out zones).\n\n",
        c.criteria_radius_fs_m,
        c.criteria_heading_deg,
        c.probability,
        c.realisations,
        100.0 * super::STATIC_TOLERANCE
    );
    s += "| heading (deg) | intact | P(hold) [95%] | limited by | worst single failure | which | worst failure, through its transient | which | worst group failure | which | limited by | worst group failure, through its transient | which | static intact (least squares) | static intact (optimal) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    let worst = c.worst_failure();
    let group = c.worst_group_failure();
    let transient = c.worst_transient();
    let group_transient = c.worst_group_transient();
    let (worst_ties, transient_ties) = (c.worst_failure_ties(), c.worst_transient_ties());
    let (group_ties, group_transient_ties) = (c.worst_group_failure_ties(), c.worst_group_transient_ties());
    for r in c.results.iter().filter(|r| r.config == Config::Intact) {
        let p = r.at_number.as_ref().map_or("-".into(), |t| {
            let [a, b] = t.interval();
            format!("{:.2} [{a:.2}, {b:.2}] of {}", t.probability(), t.seeds)
        });
        let at = |v: &[(f64, u32, Config)]| v.iter().position(|w| (w.0 - r.heading_deg).abs() < 1e-9);
        let (wi, ti) = (at(&worst), at(&transient));
        let (w, t) = (wi.map(|i| &worst[i]), ti.map(|i| &transient[i]));
        let (gi, gti) = (at(&group), at(&group_transient));
        let (g, gt) = (gi.map(|i| &group[i]), gti.map(|i| &group_transient[i]));
        s += &format!(
            "| {} | {}{} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.heading_deg,
            r.number,
            if r.uncertain { " (uncertain)" } else { "" },
            p,
            r.limited_by(),
            w.map_or("-".into(), |w| w.1.to_string()),
            wi.map_or("-".into(), |i| which(&worst[i].2, worst_ties[i])),
            t.map_or("-".into(), |w| w.1.to_string()),
            ti.map_or("-".into(), |i| which(&transient[i].2, transient_ties[i])),
            g.map_or("-".into(), |w| w.1.to_string()),
            gi.map_or("-".into(), |i| which(&group[i].2, group_ties[i])),
            g.and_then(|g| c.result(g.2, g.0))
                .map_or("-", HeadingResult::limited_by),
            gt.map_or("-".into(), |w| w.1.to_string()),
            gti.map_or("-".into(), |i| which(&group_transient[i].2, group_transient_ties[i])),
            r.static_number,
            r.static_optimal_number
        );
    }
    let intact: Vec<u32> = c
        .results
        .iter()
        .filter(|r| r.config == Config::Intact)
        .map(|r| r.number)
        .collect();
    let lowest = |v: &[(f64, u32, Config)]| v.iter().map(|w| w.1).min().map_or("-".into(), |v| v.to_string());
    s += &format!(
        "\nLowest over headings: intact {}, worst single failure {}, through its transient {}, worst group failure {}, through its transient {}.\n",
        intact.iter().min().copied().unwrap_or(0),
        lowest(&worst),
        lowest(&transient),
        lowest(&group),
        lowest(&group_transient)
    );
    if !c.groups.is_empty() {
        s += "\nRedundancy groups (each lost with every thruster it feeds, steady and, where transients are run, at once during the record; the vessel file's `[[redundancy_group]]`):\n\n";
        for (k, g) in c.groups.iter().enumerate() {
            s += &format!("- group {}: {g}\n", k + 1);
        }
    }
    s + &transient_markdown(c)
}

/// Which configuration gives a heading's worst number, saying where others tie with it: "all 6
/// tie" where every failure gives it (the one named is the hardest at that number: the lowest
/// P(hold), then the largest excursion), "thruster 1 failed (hardest of 3 tied)" where some do.
fn which(config: &Config, (tied, of): (usize, usize)) -> String {
    if tied > 1 && tied == of {
        format!("all {of} tie (hardest: {})", config.label())
    } else if tied > 1 {
        format!("{} (hardest of {tied} tied)", config.label())
    } else {
        config.label()
    }
}

/// The transient after each heading's worst failure, single and by group: P(hold through it) at
/// its number, and the distributions over seeds of the largest excursion after the failure and
/// of the recovery time.
fn transient_markdown(c: &Capability) -> String {
    let worst = worst_transient_results(c, c.worst_transient());
    if worst.is_empty() {
        return String::new();
    }
    let mut s = String::from(
        "\n## The transient after a thruster failure\n\nEach single failure also run as a transient: the intact vessel past its warm-up, the thruster lost at once at a time drawn per realisation (so the vessel's state at the failure is sampled), then a whole record after it. The number \"through its transient\" is the lower of the transient's and the steady failure's: the vessel must hold through the failure and after it. Per heading, the failure with the lowest transient number, at that number (or, where none holds, at the lowest number tried): P(hold through the failure, judged over the whole record) with its Wilson 95% interval, and over the transient window after the failure the largest excursion and the recovery time (from the failure to the end of the last step in the window outside the study's radius; the whole window if it never returns), full scale, over seeds.\n\n",
    );
    s += &transient_table(&worst);
    let groups = worst_transient_results(c, c.worst_group_transient());
    if !groups.is_empty() {
        s += "\n### The transient after a redundancy-group failure\n\nEach group lost at once during the record, every thruster it feeds tripping together (its switchboard lost), the DP reallocating over the others after the same detection delay. The same columns, per heading for the group with the lowest number through its transient.\n\n";
        s += &transient_table(&groups);
    }
    s
}

/// The table of [`transient_markdown`] for the worst transients `worst`.
fn transient_table(worst: &[(f64, &HeadingResult)]) -> String {
    let mut s = String::from(
        "| heading (deg) | failure | transient number | P(hold through) [95%] | excursion P50 / P90 / max (m) | recovery P50 / P90 / max (s) |\n|---|---|---|---|---|---|\n",
    );
    for &(h, worst) in worst {
        let Some(t) = worst.at_number.as_ref().or(worst.at_next.as_ref()) else {
            continue;
        };
        let [a, b] = t.interval();
        let q = |v: &[f64]| {
            let mut v = v.to_vec();
            v.sort_by(f64::total_cmp);
            format!(
                "{:.1} / {:.1} / {:.1}",
                crate::stats::quantile(&v, 0.5),
                crate::stats::quantile(&v, 0.9),
                v.last().copied().unwrap_or(f64::NAN)
            )
        };
        s += &format!(
            "| {h} | {} | {} | {:.2} [{a:.2}, {b:.2}] of {} | {} | {} |\n",
            worst.config.label(),
            worst.number,
            t.probability(),
            t.seeds,
            q(&t.excursion_fs_m),
            q(&t.recovery_fs_s)
        );
    }
    s
}

/// Per heading, the results of the hardest transients `worst` names
/// ([`Capability::worst_transient`] or [`Capability::worst_group_transient`]: one rule for the
/// tables and polars).
fn worst_transient_results(c: &Capability, worst: Vec<(f64, u32, Config)>) -> Vec<(f64, &HeadingResult)> {
    worst
        .into_iter()
        .filter_map(|(h, _, cfg)| {
            c.results
                .iter()
                .find(|r| r.config == cfg && (r.heading_deg - h).abs() < 1e-9)
                .map(|r| (h, r))
        })
        .collect()
}

/// Polars at each heading's intact capability number: the watch circle (P50 and P90 of the
/// per-record largest radius, full scale) and the peak thrust utilisation (mean over seeds).
pub fn plot_at_capability(
    c: &Capability,
    dir: &Path,
) -> Result<Vec<std::path::PathBuf>, crate::report::plot::PlotError> {
    use crate::report::plot::{Mark, Polar, Series};
    let intact: Vec<&HeadingResult> = c.results.iter().filter(|r| r.config == Config::Intact).collect();
    let q = |t: &Tally, p: f64| {
        let mut v = t.radius_fs_m.clone();
        v.sort_by(f64::total_cmp);
        crate::stats::quantile(&v, p)
    };
    let series = |f: &dyn Fn(&Tally) -> f64| -> Vec<(f64, f64)> {
        intact
            .iter()
            .filter_map(|r| r.at_number.as_ref().map(|t| (r.heading_deg, f(t))))
            .collect()
    };
    let mut files = Polar {
        title: "Watch circle at each heading's capability number (intact)".into(),
        radial_label: "largest radius per record (m, full scale)".into(),
        series: vec![
            Series::new("P50", series(&|t| q(t, 0.5)), Mark::Line),
            Series::new("P90", series(&|t| q(t, 0.9)), Mark::Line),
        ],
        max_radius: None,
        circles: vec![("criterion".into(), c.criteria_radius_fs_m)],
    }
    .save(&dir.join("watch-circle-at-capability"))?;
    files.extend(
        Polar {
            title: "Peak thrust utilisation at each heading's capability number (intact)".into(),
            radial_label: "max T_cmd / T_max (-), mean over seeds".into(),
            series: vec![Series::new(
                "peak utilisation",
                series(&|t| t.utilisation.iter().sum::<f64>() / t.utilisation.len().max(1) as f64),
                Mark::Line,
            )],
            max_radius: Some(1.0),
            circles: Vec::new(),
        }
        .save(&dir.join("utilisation-at-capability"))?,
    );
    files.extend(plot_transient(c, dir)?);
    Ok(files)
}

/// The transient after each heading's worst failure (as in `capability.md`): a polar of the
/// P50 and P90 largest excursion after the failure, and the histogram of the excursion at the
/// heading whose transient number is lowest.
fn plot_transient(c: &Capability, dir: &Path) -> Result<Vec<std::path::PathBuf>, crate::report::plot::PlotError> {
    use crate::report::plot::{Chart, Mark, Polar, Series};
    let worst = worst_transient_results(c, c.worst_transient());
    let tally = |r: &HeadingResult| r.at_number.clone().or_else(|| r.at_next.clone());
    let quantile = |t: &Tally, p: f64| {
        let mut v = t.excursion_fs_m.clone();
        v.sort_by(f64::total_cmp);
        crate::stats::quantile(&v, p)
    };
    let series = |p: f64| -> Vec<(f64, f64)> {
        worst
            .iter()
            .filter_map(|(h, r)| {
                tally(r)
                    .filter(|t| !t.excursion_fs_m.is_empty())
                    .map(|t| (*h, quantile(&t, p)))
            })
            .collect()
    };
    if worst.is_empty() {
        return Ok(Vec::new());
    }
    let mut files = Polar {
        title: "Largest excursion after the worst failure, at its transient number".into(),
        radial_label: "largest radius after the failure (m, full scale)".into(),
        series: vec![
            Series::new("P50", series(0.5), Mark::Line),
            Series::new("P90", series(0.9), Mark::Line),
        ],
        max_radius: None,
        circles: vec![("criterion".into(), c.criteria_radius_fs_m)],
    }
    .save(&dir.join("transient-excursion"))?;
    let Some((h, r)) = worst.iter().min_by_key(|(_, r)| r.number) else {
        return Ok(files);
    };
    let Some(t) = tally(r).filter(|t| !t.excursion_fs_m.is_empty()) else {
        return Ok(files);
    };
    let d = crate::stats::distribution(&t.excursion_fs_m);
    let width = d
        .histogram
        .edges
        .get(1)
        .zip(d.histogram.edges.first())
        .map_or(1.0, |(b, a)| b - a);
    let bars = d
        .histogram
        .counts
        .iter()
        .enumerate()
        .map(|(k, &n)| (d.histogram.edges[k] + width / 2.0, n as f64))
        .collect();
    files.extend(
        Chart {
            title: format!(
                "Excursion after {} at {h} deg, number {} ({} seeds)",
                r.config.label(),
                if r.at_number.is_some() { r.number } else { 0 },
                t.seeds
            ),
            x_label: "largest radius after the failure (m, full scale)".into(),
            y_label: "seeds".into(),
            series: vec![Series::new("seeds", bars, Mark::Bars { width })],
            diagonal: false,
            marks: vec![("criterion".into(), c.criteria_radius_fs_m)],
            counts: true,
        }
        .save(&dir.join("transient-excursion-histogram"))?,
    );
    Ok(files)
}

/// The legend of the worst-failure line, saying where failures tie: the line shows the lowest
/// number over the single failures, and which failure gives it is not unique where several do.
fn worst_failure_label(c: &Capability) -> String {
    let ties = c.worst_failure_ties();
    let tied = ties.iter().filter(|(t, _)| *t > 1).count();
    match ties.iter().map(|(_, of)| *of).max() {
        Some(of) if ties.iter().all(|&(t, n)| t > 1 && t == n) => {
            format!("worst single failure (all {of} failures tie at every heading)")
        }
        _ if tied > 0 => format!(
            "worst single failure (failures tie at {tied} of {} headings)",
            ties.len()
        ),
        _ => "worst single failure".to_string(),
    }
}

/// The capability polar (PNG and SVG): intact, worst single failure and the static reference.
pub fn plot(c: &Capability, stem: &Path) -> Result<Vec<std::path::PathBuf>, crate::report::plot::PlotError> {
    use crate::report::plot::{Mark, Polar, Series};
    let intact: Vec<(f64, f64)> = c
        .results
        .iter()
        .filter(|r| r.config == Config::Intact)
        .map(|r| (r.heading_deg, r.number as f64))
        .collect();
    let stat: Vec<(f64, f64)> = c
        .results
        .iter()
        .filter(|r| r.config == Config::Intact)
        .map(|r| (r.heading_deg, r.static_number as f64))
        .collect();
    let optimal: Vec<(f64, f64)> = c
        .results
        .iter()
        .filter(|r| r.config == Config::Intact)
        .map(|r| (r.heading_deg, r.static_optimal_number as f64))
        .collect();
    // The intact line last and dashed: drawn on top, visible where a failure line lies on it.
    let mut series = vec![
        Series::new("static, least-squares allocation, intact", stat, Mark::Line),
        Series::new("static, optimal allocation, intact", optimal, Mark::Line),
    ];
    let worst = c.worst_failure();
    let group = c.worst_group_failure();
    if !group.is_empty() {
        series.push(Series::new(
            "worst redundancy-group failure",
            group.iter().map(|w| (w.0, w.1 as f64)).collect(),
            Mark::Line,
        ));
    }
    if !worst.is_empty() {
        series.push(Series::new(
            worst_failure_label(c),
            worst.iter().map(|w| (w.0, w.1 as f64)).collect(),
            Mark::Line,
        ));
    }
    let transient = c.worst_transient();
    if !transient.is_empty() {
        series.push(Series::new(
            "worst failure, through its transient",
            transient.iter().map(|w| (w.0, w.1 as f64)).collect(),
            Mark::Line,
        ));
    }
    let group_transient = c.worst_group_transient();
    if !group_transient.is_empty() {
        series.push(Series::new(
            "worst group failure, through its transient",
            group_transient.iter().map(|w| (w.0, w.1 as f64)).collect(),
            Mark::Line,
        ));
    }
    series.push(Series::new(
        format!("intact, P(hold) >= {}", c.probability),
        intact,
        Mark::Dashed,
    ));
    Polar {
        title: "DP capability number per wave heading (wind, waves, current collinear)".into(),
        radial_label: "DNV-ST-0111 capability number".into(),
        series,
        max_radius: Some(11.0),
        circles: Vec::new(),
    }
    .save(stem)
}

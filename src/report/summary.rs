//! Exporters of a run's [`Summary`]: CSV (`summary.csv`), JSON (`summary.json`) and Markdown
//! (`summary.md`), and the list of diverged realisations (`diverged.csv`).

use std::path::{Path, PathBuf};

use super::rows::{label_fields, LABEL_COLUMNS};
use super::{Exporter, ReportError, RunResults};
use crate::io::write_atomic;
use crate::stats::summary::*;

/// A way to write a [`Summary`].
pub trait SummaryExporter {
    /// The file it writes in a run's output folder.
    fn file_name(&self) -> &'static str;
    fn export(&self, summary: &Summary) -> Result<Vec<u8>, crate::report::ReportError>;
}

/// The flat table: labels, parameters, seeds, then `<metric>` and `<metric>_ci95` per metric, the
/// watch circle, and full-scale columns when present. Column names are stable.
fn table(summary: &Summary) -> (Vec<String>, Vec<Vec<String>>) {
    let params = crate::scenario::param_names(summary.cases.iter().map(|c| c.params.as_slice()));
    let full = summary.cases.iter().any(|c| c.full_scale.is_some());
    let mut header: Vec<String> = LABEL_COLUMNS.iter().map(|s| s.to_string()).collect();
    header.extend(params.iter().map(|p| format!("param_{p}")));
    header.push("seeds".into());
    header.push("diverged".into());
    for (name, _) in SUMMARY_METRICS {
        header.push(name.into());
        header.push(format!("{name}_ci95"));
    }
    for name in [
        "radius_max_mean_m",
        "radius_max_mean_m_ci95",
        "radius_max_mpm_m",
        "radius_max_p90_m",
        "radius_max_max_m",
        "radius_max_mpm_ci95_lo_m",
        "radius_max_mpm_ci95_hi_m",
        "radius_max_p90_ci95_lo_m",
        "radius_max_p90_ci95_hi_m",
        "max_abs_x_mpm_m",
        "max_abs_x_narrow_band_m",
        "max_abs_y_mpm_m",
        "max_abs_y_narrow_band_m",
    ] {
        header.push(name.into());
    }
    for col in DISTRIBUTION_COLUMNS {
        for q in ["sd", "p50", "p90", "p99"] {
            header.push(format!("{col}_{q}"));
        }
    }
    if full {
        for name in [
            "mean_force_fs_kn",
            "mean_force_fs_kn_ci95",
            "sd_position_fs_m",
            "radius_max_mean_fs_m",
            "radius_max_p90_fs_m",
        ] {
            header.push(name.into());
        }
    }
    let rows = summary
        .cases
        .iter()
        .map(|c| {
            let mut rec = label_fields(&c.labels);
            for p in &params {
                let v = c.params.iter().find(|(n, _)| n == p).map(|(_, v)| *v);
                rec.push(v.map_or(String::new(), |v| v.to_string()));
            }
            rec.push(c.seeds.to_string());
            rec.push(c.diverged.to_string());
            for m in &c.metrics {
                rec.push(m.mean.to_string());
                rec.push(m.ci95.to_string());
            }
            let w = &c.watch_circle;
            let x = &c.extremes;
            let nb = |i: usize| [x.narrow_band[i].gumbel_mpm_m, x.narrow_band[i].narrow_band_mpm_m];
            rec.extend(
                [w.mean_m, w.mean_ci95_m, w.mpm_m, w.p90_m, w.max_m]
                    .into_iter()
                    .chain(x.mpm_ci95_m)
                    .chain(x.p90_ci95_m)
                    .chain(nb(0))
                    .chain(nb(1))
                    .map(|v| v.to_string()),
            );
            for d in &c.distributions {
                let d = &d.distribution;
                rec.extend([d.sd, d.p50, d.p90, d.p99].iter().map(|v| v.to_string()));
            }
            if let Some(f) = &c.full_scale {
                rec.extend(
                    [
                        f.mean_force_kn,
                        f.mean_force_kn_ci95,
                        f.sd_position_m,
                        f.radius_max_mean_m,
                        f.radius_max_p90_m,
                    ]
                    .iter()
                    .map(|v| v.to_string()),
                );
            }
            rec
        })
        .collect();
    (header, rows)
}

/// `summary.csv`.
pub struct CsvSummary;

impl SummaryExporter for CsvSummary {
    fn file_name(&self) -> &'static str {
        "summary.csv"
    }
    fn export(&self, summary: &Summary) -> Result<Vec<u8>, crate::report::ReportError> {
        let (header, rows) = table(summary);
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record(&header)?;
        for r in rows {
            w.write_record(&r)?;
        }
        Ok(w.into_inner()?)
    }
}

/// `summary.json`: the structs as they are (NaN, e.g. a one-seed interval, becomes null).
pub struct JsonSummary;

impl SummaryExporter for JsonSummary {
    fn file_name(&self) -> &'static str {
        "summary.json"
    }
    fn export(&self, summary: &Summary) -> Result<Vec<u8>, crate::report::ReportError> {
        let mut v = serde_json::to_vec_pretty(summary)?;
        v.push(b'\n');
        Ok(v)
    }
}

/// `summary.md`: the headline numbers per case, for a report or a pull request.
pub struct MarkdownSummary;

impl SummaryExporter for MarkdownSummary {
    fn file_name(&self) -> &'static str {
        "summary.md"
    }
    fn export(&self, summary: &Summary) -> Result<Vec<u8>, crate::report::ReportError> {
        let shown = [
            "mean_fx_n",
            "mean_fy_n",
            "mean_mz_nm",
            "sd_position_m",
            "sd_heading_deg",
        ];
        let mut s = format!("# {}\n\n", summary.scenario);
        s += "Means over seeds with 95% confidence half-widths; watch circle: mean, Gumbel MPM and P90 of the per-seed maximum radius (campaign units).\n\n";
        s += "| method | heading (deg) | environment | gains | seeds |";
        for m in shown {
            s += &format!(" {m} |");
        }
        s += " radius mean | radius MPM | radius P90 |\n|";
        for _ in 0..(5 + shown.len() + 3) {
            s += "---|";
        }
        s += "\n";
        for c in &summary.cases {
            let l = &c.labels;
            s += &format!(
                "| {} | {} | {} | {} | {} |",
                l.method, l.wave_heading_deg, l.environment, l.gain_set, c.seeds
            );
            for m in shown {
                let e = c.metric(m).expect("shown metrics are summary metrics");
                s += &format!(" {} ± {} |", sig(e.mean), sig(e.ci95));
            }
            let w = &c.watch_circle;
            s += &format!(" {} | {} | {} |\n", sig(w.mean_m), sig(w.mpm_m), sig(w.p90_m));
        }
        s += &diverged_note(summary);
        Ok(s.into_bytes())
    }
}

/// A paragraph naming the realisations that diverged (empty when none did).
pub fn diverged_note(summary: &Summary) -> String {
    if summary.diverged.is_empty() {
        return String::new();
    }
    let mut s = format!(
        "\n**{} realisation(s) diverged and are kept out of every statistic** (see `diverged.csv`):\n\n",
        summary.diverged.len()
    );
    for d in summary.diverged.iter().take(20) {
        s += &format!(
            "- index {}, seed {}, case {} at {}\n",
            d.index,
            d.seed,
            d.case,
            d.time_s
                .map_or("an unknown time (GPU path or resumed)".into(), |t| format!(
                    "t = {t:.2} s"
                ))
        );
    }
    s
}

/// `diverged.csv`: index, seed, case and time of every diverged realisation.
pub fn diverged_csv(summary: &Summary) -> Result<Vec<u8>, crate::report::ReportError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(["index", "seed", "case", "time_s"])?;
    for d in &summary.diverged {
        w.write_record([
            d.index.to_string(),
            d.seed.to_string(),
            d.case.to_string(),
            d.time_s.map_or(String::new(), |t| t.to_string()),
        ])?;
    }
    Ok(w.into_inner()?)
}

/// Four significant figures.
fn sig(v: f64) -> String {
    sig_figs(v, 4)
}

/// `v` to `n` significant figures: no exponent from 1e-4 up, an exponent below (a numerical
/// zero such as 5.29e-12 is not printed as 0.00000000000529); "-" for NaN or infinity.
pub fn sig_figs(v: f64, n: i32) -> String {
    if !v.is_finite() {
        return "-".into();
    }
    if v == 0.0 {
        return "0".into();
    }
    if v.abs() < 1e-4 {
        let digits = (n - 1).max(0) as usize;
        return format!("{v:.digits$e}");
    }
    let digits = (n - 1 - v.abs().log10().floor() as i32).max(0) as usize;
    format!("{v:.digits$}")
}

/// The summary files of a run: `summary.csv`, `summary.json`, `summary.md`, and `diverged.csv`
/// when a realisation diverged (removed when none did, so a rerun leaves no stale list).
pub struct SummaryFiles;

impl<'a> Exporter<RunResults<'a>> for SummaryFiles {
    fn write(&self, run: &RunResults<'a>, dir: &Path) -> Result<Vec<PathBuf>, crate::report::ReportError> {
        let formats: [&dyn SummaryExporter; 3] = [&CsvSummary, &JsonSummary, &MarkdownSummary];
        let mut written = Vec::new();
        for e in formats {
            let path = dir.join(e.file_name());
            write_atomic(&path, &e.export(run.summary)?)?;
            written.push(path);
        }
        let diverged = dir.join("diverged.csv");
        if !run.summary.diverged.is_empty() {
            write_atomic(&diverged, &diverged_csv(run.summary)?)?;
            written.push(diverged);
        } else if diverged.exists() {
            std::fs::remove_file(&diverged).map_err(|cause| ReportError::Remove {
                path: diverged.clone(),
                cause,
            })?;
        }
        Ok(written)
    }
}

#[cfg(test)]
mod tests {
    use super::sig_figs;

    /// Significant figures without an exponent in the ordinary range, with one for a numerical
    /// zero, and "-" where there is no number.
    #[test]
    fn significant_figures_read_right_at_every_size() {
        assert_eq!(sig_figs(12.3456, 4), "12.35");
        assert_eq!(sig_figs(-0.0012345, 3), "-0.00123");
        assert_eq!(sig_figs(5.29e-12, 3), "5.29e-12");
        assert_eq!(sig_figs(0.0, 3), "0");
        assert_eq!(sig_figs(f64::NAN, 3), "-");
    }
}

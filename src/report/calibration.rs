//! The calibration tables of a run made with `--calibration` (`stats::calibration`):
//! `calibration.csv` (every statistic of every case), `calibration.json` and `calibration.md` (the
//! statistics a DP engineer quotes). Writes nothing for a run without calibration draws.

use std::path::{Path, PathBuf};

use super::rows::{label_fields, LABEL_COLUMNS};
use super::{Exporter, ReportError, RunResults};
use crate::io::write_atomic;
use crate::scenario::calibration::MetricDiscrepancy;
use crate::stats::calibration::{is_calibrated, table, CalibratedStat};

/// The statistics `calibration.md` shows.
pub const QUOTED: [&str; 6] = [
    "mean_force_n",
    "mean_fx_n",
    "mean_fy_n",
    "sd_position_m",
    "radius_max_mean_m",
    "radius_max_p90_m",
];

/// The exporter, with the model discrepancy to add to the predictive intervals (empty: none).
#[derive(Default)]
pub struct CalibrationTables {
    pub discrepancy: Vec<MetricDiscrepancy>,
}

impl<'a> Exporter<RunResults<'a>> for CalibrationTables {
    fn write(&self, run: &RunResults<'a>, dir: &Path) -> Result<Vec<PathBuf>, ReportError> {
        if !is_calibrated(run.scenario) {
            return Ok(Vec::new());
        }
        let rows = table(run.scenario, run.summary, &self.discrepancy);
        let files = [
            ("calibration.csv", to_csv(&rows)?),
            (
                "calibration.json",
                serde_json::to_vec_pretty(&rows).map_err(|e| ReportError::Json(e.to_string()))?,
            ),
            (
                "calibration.md",
                to_markdown(&rows, !self.discrepancy.is_empty()).into_bytes(),
            ),
        ];
        let mut written = Vec::new();
        for (name, bytes) in files {
            let path = dir.join(name);
            write_atomic(&path, &bytes)?;
            written.push(path);
        }
        Ok(written)
    }
}

fn to_csv(rows: &[CalibratedStat]) -> Result<Vec<u8>, ReportError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut header: Vec<&str> = LABEL_COLUMNS.to_vec();
    header.extend([
        "stat",
        "unit",
        "point",
        "sampling_lo",
        "sampling_hi",
        "draws",
        "draws_mean",
        "calibration_sd",
        "combined_lo",
        "combined_hi",
        "discrepancy_sd",
        "predictive_lo",
        "predictive_hi",
    ]);
    w.write_record(&header)?;
    for r in rows {
        let mut rec = label_fields(&r.labels);
        rec.extend([r.stat.clone(), r.unit.clone()]);
        rec.extend([r.point, r.sampling[0], r.sampling[1]].map(|v| v.to_string()));
        rec.push(r.draws.len().to_string());
        rec.extend([r.draws_mean, r.calibration_sd, r.combined[0], r.combined[1]].map(|v| v.to_string()));
        rec.push(r.discrepancy_sd.map_or(String::new(), |v| v.to_string()));
        rec.extend([r.predictive[0], r.predictive[1]].map(|v| v.to_string()));
        w.write_record(&rec)?;
    }
    Ok(w.into_inner()?)
}

fn to_markdown(rows: &[CalibratedStat], discrepancy: bool) -> String {
    let draws = rows.first().map_or(0, |r| r.draws.len());
    let mut s = format!(
        "# The calibration's uncertainty\n\n\
         Each statistic at the calibration's point values with its 95% sampling interval (the seas), its SD over {draws} \
         draws of the calibrated effects on the same seeds (the calibration's part, which more seeds do not shrink), and \
         the 95% interval of both together{}. docs/physics.md section 14.\n\n\
         | method | heading (deg) | environment | wind | gain set | statistic | point | sampling 95% | calibration SD | sampling + calibration 95% |{}\n\
         |---|---|---|---|---|---|---|---|---|---|{}\n",
        if discrepancy {
            ", and with the diagnosis's model discrepancy where it measured one (predictive)"
        } else {
            ""
        },
        if discrepancy { " predictive 95% |" } else { "" },
        if discrepancy { "---|" } else { "" },
    );
    for r in rows.iter().filter(|r| QUOTED.contains(&r.stat.as_str())) {
        let l = &r.labels;
        s += &format!(
            "| {} | {} | {} | {} | {} | {} ({}) | {:.4} | {:.4} to {:.4} | {:.4} | {:.4} to {:.4} |",
            l.method,
            l.wave_heading_deg,
            l.environment,
            l.wind,
            l.gain_set,
            r.stat,
            r.unit,
            r.point,
            r.sampling[0],
            r.sampling[1],
            r.calibration_sd,
            r.combined[0],
            r.combined[1]
        );
        if discrepancy {
            s += &match r.discrepancy_sd {
                Some(_) => format!(" {:.4} to {:.4} |", r.predictive[0], r.predictive[1]),
                None => " - |".to_string(),
            };
        }
        s += "\n";
    }
    s
}

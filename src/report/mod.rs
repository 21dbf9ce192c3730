//! Exporters of results, behind one trait ([`Exporter`]): for a run, `realisations.csv` rows
//! ([`rows`]), the summary files ([`summary`]) and the design report `report.md` with its plots
//! ([`design`]); the studies implement the same trait for their own results. [`plot`] draws
//! the charts.

use std::path::{Path, PathBuf};

use crate::scenario::Scenario;
use crate::stats::summary::Summary;

pub mod calibration;
pub mod design;
pub mod plot;
pub mod rows;
pub mod summary;
pub mod trace;

/// Why results could not be exported. Each message says its cause once (no error chain to
/// repeat it).
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error(transparent)]
    Write(#[from] crate::io::WriteError),
    #[error("cannot write CSV: {0}")]
    Csv(String),
    #[error("cannot write JSON: {0}")]
    Json(String),
    #[error(transparent)]
    Plot(#[from] plot::PlotError),
    #[error("cannot remove {}: {cause}", .path.display())]
    Remove { path: PathBuf, cause: std::io::Error },
}

impl From<csv::Error> for ReportError {
    fn from(e: csv::Error) -> Self {
        Self::Csv(e.to_string())
    }
}

impl<W> From<csv::IntoInnerError<W>> for ReportError {
    fn from(e: csv::IntoInnerError<W>) -> Self {
        Self::Csv(e.error().to_string())
    }
}

impl From<serde_json::Error> for ReportError {
    fn from(e: serde_json::Error) -> Self {
        Self::Json(e.to_string())
    }
}

/// What a finished run gives its exporters: the scenario it ran and its statistics.
#[derive(Clone, Copy)]
pub struct RunResults<'a> {
    pub scenario: &'a Scenario,
    pub summary: &'a Summary,
}

/// Writes its files for a result `T` into a folder (atomically) and returns their paths.
pub trait Exporter<T: ?Sized>: Sync {
    fn write(&self, value: &T, dir: &Path) -> Result<Vec<PathBuf>, ReportError>;
}

/// An exporter of run results.
pub type RunExporter = dyn for<'a> Exporter<RunResults<'a>>;

/// The exporters every whole run writes: the summary files, the design report, and the
/// calibration tables (nothing for a run without calibration draws).
pub fn run_exporters() -> Vec<Box<RunExporter>> {
    run_exporters_with(Vec::new())
}

/// [`run_exporters`] with a model discrepancy for the calibration tables' predictive intervals.
pub fn run_exporters_with(discrepancy: Vec<crate::scenario::calibration::MetricDiscrepancy>) -> Vec<Box<RunExporter>> {
    vec![
        Box::new(summary::SummaryFiles),
        Box::new(design::DesignReport),
        Box::new(calibration::CalibrationTables { discrepancy }),
    ]
}

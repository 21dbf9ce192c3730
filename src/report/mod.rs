//! Exporters of results, behind one trait ([`Exporter`]): for a run, `realisations.csv` rows
//! ([`rows`]), the summary files ([`summary`]) and the design report `report.md` with its plots
//! ([`design`]); the studies implement the same trait for their own results. [`plot`] draws
//! the charts.

use std::path::{Path, PathBuf};

use crate::scenario::Scenario;
use crate::stats::summary::Summary;

pub mod design;
pub mod plot;
pub mod rows;
pub mod summary;

/// What a finished run gives its exporters: the scenario it ran and its statistics.
#[derive(Clone, Copy)]
pub struct RunResults<'a> {
    pub scenario: &'a Scenario,
    pub summary: &'a Summary,
}

/// Writes its files for a result `T` into a folder (atomically) and returns their paths.
pub trait Exporter<T: ?Sized>: Sync {
    fn write(&self, value: &T, dir: &Path) -> anyhow::Result<Vec<PathBuf>>;
}

/// An exporter of run results.
pub type RunExporter = dyn for<'a> Exporter<RunResults<'a>>;

/// The exporters every whole run writes: the summary files and the design report.
pub fn run_exporters() -> Vec<Box<RunExporter>> {
    vec![Box::new(summary::SummaryFiles), Box::new(design::DesignReport)]
}

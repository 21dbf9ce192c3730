//! `dpmc._dpmc`: the engine for Python. Each function loads a campaign as the command line
//! does, runs it on the backend named (`cpu`, `gpu` or `auto`) with the GIL released, and
//! returns text (CSV or JSON) that the `dpmc` package turns into pandas DataFrames and numpy
//! arrays, so Python sees exactly the bytes the command line writes.

use std::path::Path;
use std::sync::Arc;

use dpmc::backend::{Backend, Choice};
use dpmc::campaign::Campaign;
use dpmc::report::summary::{CsvSummary, SummaryExporter};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

fn err(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// The backend named, on the GPU adapter `adapter` where one is named (a substring of its
/// name, as `--adapter` takes it: e.g. "llvmpipe" for Mesa's software adapter).
fn backend_of(name: &str, adapter: Option<&str>, threads: usize) -> PyResult<Box<dyn Backend>> {
    let choice = match name {
        "cpu" => Choice::Cpu,
        "gpu" => Choice::Gpu,
        "auto" => Choice::Auto,
        other => return Err(err(format!("backend `{other}`: use \"cpu\", \"gpu\" or \"auto\""))),
    };
    dpmc::backend::select(choice, adapter, threads, Default::default(), Arc::new(|m: &str| eprintln!("dpmc: {m}")))
        // The engine's messages name the command line's flag; here it is the keyword.
        .map_err(|e| err(e.to_string().replace("--adapter ", "adapter=")))
}

fn load(campaign: &str, effects: &[String]) -> PyResult<Campaign> {
    Campaign::load(Path::new(campaign))
        .map_err(err)?
        .with_effects(effects)
        .map_err(err)
}

/// Run `campaign` in memory with `seeds` per condition (default: the campaign's): the
/// realisations table and the per-condition summary, as the CSV text of `realisations.csv`
/// and `summary.csv`.
#[pyfunction]
#[pyo3(signature = (campaign, seeds=None, backend="cpu", threads=0, effects=Vec::new(), adapter=None))]
fn run(
    py: Python<'_>,
    campaign: &str,
    seeds: Option<u32>,
    backend: &str,
    threads: usize,
    effects: Vec<String>,
    adapter: Option<&str>,
) -> PyResult<(String, String)> {
    let c = load(campaign, &effects)?;
    let b = backend_of(backend, adapter, threads)?;
    py.allow_threads(move || {
        let s = &c.scenario;
        let matrix = s.realisations(seeds.unwrap_or(s.seeds)).map_err(err)?;
        let outcomes = b.run(s, &matrix, &|_| {}).map_err(err)?;
        let rows: Vec<_> = matrix.into_iter().zip(outcomes).collect();
        let table = dpmc::report::rows::realisations_csv(s, &rows).map_err(err)?;
        let summary = dpmc::stats::summary::summarise(s, &rows);
        let csv = CsvSummary.export(&summary).map_err(err)?;
        Ok((String::from_utf8(table).map_err(err)?, String::from_utf8(csv).map_err(err)?))
    })
}

/// `dpmc diagnose`: the missing-effect workflow against `measured` into `out` (its report,
/// plots and calibrated campaign); returns `diagnosis.json`'s text.
#[pyfunction]
#[pyo3(signature = (campaign, measured, out, uncertainty=None, seeds=8, backend="cpu", threads=0, quantities=Vec::new(), adapter=None))]
#[allow(clippy::too_many_arguments)]
fn diagnose(
    py: Python<'_>,
    campaign: &str,
    measured: &str,
    out: &str,
    uncertainty: Option<&str>,
    seeds: u32,
    backend: &str,
    threads: usize,
    quantities: Vec<String>,
    adapter: Option<&str>,
) -> PyResult<String> {
    use dpmc::study::calibrate::workflow::{diagnose_to_disk, Data};
    let c = load(campaign, &[])?;
    let b = backend_of(backend, adapter, threads)?;
    let data = Data::load(Path::new(measured), uncertainty.map(Path::new), c.data_scale(), &quantities).map_err(err)?;
    let title = format!("Diagnosis of {campaign} against {measured}");
    py.allow_threads(move || {
        let calibrate = |fx: &[_]| -> Result<_, String> {
            let (text, calibrated) = c.calibrated(fx).map_err(|e| e.to_string())?;
            Ok((text, calibrated.scenario))
        };
        let seeds: Vec<u32> = (0..seeds).collect();
        diagnose_to_disk(
            &c.scenario,
            &data,
            &seeds,
            b.as_ref(),
            &calibrate,
            Path::new(out),
            &title,
            Default::default(),
            &dpmc::progress::Silent,
        )
        .map_err(err)?;
        std::fs::read_to_string(Path::new(out).join("diagnosis.json")).map_err(err)
    })
}

/// `dpmc capability`: the campaign's `[capability]` study into `out`; returns
/// `capability.csv`'s text.
#[pyfunction]
#[pyo3(signature = (campaign, out, backend="cpu", threads=0, adapter=None))]
fn capability(
    py: Python<'_>,
    campaign: &str,
    out: &str,
    backend: &str,
    threads: usize,
    adapter: Option<&str>,
) -> PyResult<String> {
    use dpmc::study::capability::{self, Plan};
    let c = load(campaign, &[])?;
    let b = backend_of(backend, adapter, threads)?;
    py.allow_threads(move || {
        let spec = c.spec.capability.clone().unwrap_or_default();
        let plan = Plan {
            origin: &c.scenario,
            scenario: c.capability_scenario(&spec).map_err(err)?,
            spec,
            sources: c.sources(),
        };
        capability::run_to_disk(&plan, b.as_ref(), &dpmc::progress::Silent, None, Path::new(out), false, None)
            .map_err(err)?;
        std::fs::read_to_string(Path::new(out).join("capability.csv")).map_err(err)
    })
}

/// The dpmc version the module was built from.
#[pyfunction]
fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}

#[pymodule]
fn _dpmc(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(diagnose, m)?)?;
    m.add_function(wrap_pyfunction!(capability, m)?)?;
    m.add_function(wrap_pyfunction!(version, m)?)?;
    Ok(())
}

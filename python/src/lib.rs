//! `dpmc._dpmc`: the engine for Python. Each function loads a campaign as the command line
//! does, runs it on the backend named (`cpu`, `gpu` or `auto`) with the GIL released, and
//! returns text (CSV or JSON) that the `dpmc` package turns into pandas DataFrames and numpy
//! arrays, so Python sees exactly the bytes the command line writes.

use std::path::Path;
use std::sync::Arc;

use dpmc::backend::{Backend, Choice};
use dpmc::campaign::Campaign;
use dpmc::model::controller::{
    ControlLaw, ControlRun, ControllerInput, ControllerOutput, ControllerStart, ExternalController,
};
use dpmc::report::summary::{CsvSummary, SummaryExporter};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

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
    dpmc::backend::select(
        choice,
        adapter,
        threads,
        Default::default(),
        Arc::new(|m: &str| eprintln!("dpmc: {m}")),
    )
    // The engine's messages name the command line's flag; here it is the keyword.
    .map_err(|e| err(e.to_string().replace("--adapter ", "adapter=")))
}

fn load(campaign: &str, effects: &[String]) -> PyResult<Campaign> {
    Campaign::load(Path::new(campaign))
        .map_err(err)?
        .with_effects(effects)
        .map_err(err)
}

/// A Python control law (docs/controller.md, "A Python callback"): `factory(setup)` makes a
/// realisation's controller, whose `step(input)` returns the demand (a sequence of 3 floats:
/// N, N, N m, body axes) or a dict `{"thrust": [...], "azimuth": [...]}` of thruster
/// commands. Every call takes the GIL and builds dicts: for prototyping, thousands of times
/// slower than a compiled library.
struct PyLaw {
    factory: Py<PyAny>,
}

impl std::fmt::Debug for PyLaw {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("PyLaw")
    }
}

struct PyRun {
    controller: Py<PyAny>,
}

fn py_text(e: PyErr) -> String {
    e.to_string()
}

impl ControlLaw for PyLaw {
    fn describe(&self) -> String {
        "(a Python callback)".into()
    }

    fn start(&self, s: &ControllerStart) -> Result<Box<dyn ControlRun>, String> {
        Python::with_gil(|py| {
            let n = s.n_thrusters;
            let d = PyDict::new(py);
            d.set_item("dt_s", s.dt_s).map_err(py_text)?;
            d.set_item("p", s.gains.p.to_vec()).map_err(py_text)?;
            d.set_item("d", s.gains.d.to_vec()).map_err(py_text)?;
            d.set_item("i", s.gains.i.to_vec()).map_err(py_text)?;
            d.set_item("integral_limit", s.integral_limit.to_vec())
                .map_err(py_text)?;
            d.set_item("steady_load", s.steady_load.to_vec()).map_err(py_text)?;
            d.set_item("thruster_x", s.thruster_x[..n].to_vec()).map_err(py_text)?;
            d.set_item("thruster_y", s.thruster_y[..n].to_vec()).map_err(py_text)?;
            d.set_item("max_thrust", s.max_thrust[..n].to_vec()).map_err(py_text)?;
            let controller = self.factory.call1(py, (d,)).map_err(py_text)?;
            Ok(Box::new(PyRun { controller }) as Box<dyn ControlRun>)
        })
    }
}

impl ControlRun for PyRun {
    fn step(&mut self, i: &ControllerInput, out: &mut ControllerOutput) -> Result<(), String> {
        Python::with_gil(|py| {
            let n = i.n_thrusters as usize;
            let d = PyDict::new(py);
            d.set_item("time_s", i.time_s).map_err(py_text)?;
            d.set_item("measured", i.measured.to_vec()).map_err(py_text)?;
            d.set_item("estimate", i.estimate.to_vec()).map_err(py_text)?;
            d.set_item("estimate_rate", i.estimate_rate.to_vec()).map_err(py_text)?;
            d.set_item("error_body", i.error_body.to_vec()).map_err(py_text)?;
            d.set_item("velocity_body", i.velocity_body.to_vec()).map_err(py_text)?;
            d.set_item("wind_load", i.wind_load.to_vec()).map_err(py_text)?;
            d.set_item("azimuth", i.azimuth[..n].to_vec()).map_err(py_text)?;
            d.set_item("lost_thrusters", i.lost_thrusters).map_err(py_text)?;
            let r = self.controller.call_method1(py, "step", (d,)).map_err(py_text)?;
            let r = r.bind(py);
            if let Ok(cmd) = r.downcast::<PyDict>() {
                let get = |k: &str| -> Result<Vec<f64>, String> {
                    let v = cmd
                        .get_item(k)
                        .map_err(py_text)?
                        .ok_or(format!("step() returned a dict without `{k}`"))?;
                    let v: Vec<f64> = v.extract().map_err(py_text)?;
                    if v.len() == n {
                        Ok(v)
                    } else {
                        Err(format!("step()'s `{k}` has {} values for {n} thrusters", v.len()))
                    }
                };
                let (thrust, azimuth) = (get("thrust")?, get("azimuth")?);
                out.thruster_commands = 1;
                out.thrust[..n].copy_from_slice(&thrust);
                out.azimuth[..n].copy_from_slice(&azimuth);
            } else {
                let tau: Vec<f64> = r
                    .extract()
                    .map_err(|e| format!("step() must return 3 floats or a dict of thruster commands: {e}"))?;
                out.tau = tau
                    .try_into()
                    .map_err(|v: Vec<f64>| format!("step() returned {} values, not 3", v.len()))?;
            }
            Ok(())
        })
    }
}

/// Put the Python controller `factory` in every DP case of `c` (the CPU reference engine runs
/// it; the GPU refuses it).
fn with_controller(mut c: Campaign, factory: Option<Py<PyAny>>) -> Campaign {
    if let Some(factory) = factory {
        let law: Arc<dyn ControlLaw> = Arc::new(PyLaw { factory });
        for case in &mut c.scenario.cases {
            if let dpmc::model::Holding::Dp(d) = &mut case.condition.holding {
                d.controller = Some(ExternalController {
                    law: Arc::clone(&law),
                    parameters: Vec::new(),
                });
            }
        }
    }
    c
}

/// Run `campaign` in memory with `seeds` per condition (default: the campaign's): the
/// realisations table and the per-condition summary, as the CSV text of `realisations.csv`
/// and `summary.csv`.
#[pyfunction]
#[pyo3(signature = (campaign, seeds=None, backend="cpu", threads=0, effects=Vec::new(), adapter=None, controller=None))]
#[allow(clippy::too_many_arguments)]
fn run(
    py: Python<'_>,
    campaign: &str,
    seeds: Option<u32>,
    backend: &str,
    threads: usize,
    effects: Vec<String>,
    adapter: Option<&str>,
    controller: Option<Py<PyAny>>,
) -> PyResult<(String, String)> {
    let c = with_controller(load(campaign, &effects)?, controller);
    let b = backend_of(backend, adapter, threads)?;
    py.allow_threads(move || {
        let s = &c.scenario;
        let matrix = s.realisations(seeds.unwrap_or(s.seeds)).map_err(err)?;
        let outcomes = b.run(s, &matrix, &|_| {}).map_err(err)?;
        let rows: Vec<_> = matrix.into_iter().zip(outcomes).collect();
        let table = dpmc::report::rows::realisations_csv(s, &rows).map_err(err)?;
        let summary = dpmc::stats::summary::summarise(s, &rows);
        let csv = CsvSummary.export(&summary).map_err(err)?;
        Ok((
            String::from_utf8(table).map_err(err)?,
            String::from_utf8(csv).map_err(err)?,
        ))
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
    let data = Data::load(
        Path::new(measured),
        uncertainty.map(Path::new),
        c.data_scale(),
        &quantities,
    )
    .map_err(err)?;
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
#[pyo3(signature = (campaign, out, backend="cpu", threads=0, adapter=None, controller=None))]
fn capability(
    py: Python<'_>,
    campaign: &str,
    out: &str,
    backend: &str,
    threads: usize,
    adapter: Option<&str>,
    controller: Option<Py<PyAny>>,
) -> PyResult<String> {
    use dpmc::study::capability::{self, Plan};
    let c = with_controller(load(campaign, &[])?, controller);
    let b = backend_of(backend, adapter, threads)?;
    py.allow_threads(move || {
        let spec = c.spec.capability.clone().unwrap_or_default();
        let plan = Plan {
            origin: &c.scenario,
            scenario: c.capability_scenario(&spec).map_err(err)?,
            spec,
            sources: c.sources(),
        };
        capability::run_to_disk(
            &plan,
            b.as_ref(),
            &dpmc::progress::Silent,
            None,
            Path::new(out),
            false,
            None,
        )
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

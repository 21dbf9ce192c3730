//! Studies: clients of the Scenario -> Backend -> Outcome path that answer an engineer's
//! question. [`capability`] (DP capability polars), [`sweep`] (gain-tuning sweeps),
//! [`calibrate`] (validate / diagnose / twin against measured data), [`regression`] (compare two
//! runs) and [`bench`] (throughput).

pub mod bench;
pub mod calibrate;
pub mod capability;
pub mod regression;
pub mod sweep;

/// The exporters of a whole run of `dpmc run` or `dpmc merge`: the report's (summary files,
/// design report) and the sweep tables, which write nothing for a scenario without a sweep.
pub fn run_exporters() -> Vec<Box<crate::report::RunExporter>> {
    run_exporters_with(Vec::new())
}

/// [`run_exporters`] with the model discrepancy of a calibration (`run --calibration`).
pub fn run_exporters_with(
    discrepancy: Vec<crate::scenario::calibration::MetricDiscrepancy>,
) -> Vec<Box<crate::report::RunExporter>> {
    let mut e = crate::report::run_exporters_with(discrepancy);
    e.push(Box::new(sweep::SweepTables));
    e
}

//! Per-realisation rows (`realisations.csv`): index, seed, the case's labels and parameters, every
//! column of `outcome::columns` (per-thruster columns up to the scenario's largest thruster
//! count), and full-scale copies for model-scale scenarios. Column names are stable: scripts
//! depend on them. Per-condition summaries are in [`crate::stats::summary`].

use crate::outcome::{columns_for, mean_force_magnitude, Column, Outcome};
use crate::scenario::matrix::Realisation;
use crate::scenario::{CaseLabels, Scenario};

/// Label columns that lead every row.
pub const LABEL_COLUMNS: [&str; 5] = ["method", "wave_heading_deg", "environment", "wind", "gain_set"];

/// Full-scale copies at the end of every row: (name, value from an outcome and the conversion).
type FullScale = (&'static str, fn(&Outcome, &crate::units::Froude) -> f64);
const FULL_SCALE_COLUMNS: [FullScale; 2] = [
    ("radius_max_fs_m", |o, fs| fs.length(o.radius_max)),
    ("mean_force_fs_kn", |o, fs| fs.force(mean_force_magnitude(o)) / 1000.0),
];

pub fn label_fields(l: &CaseLabels) -> Vec<String> {
    vec![
        l.method.clone(),
        format!("{}", l.wave_heading_deg),
        l.environment.clone(),
        l.wind.clone(),
        l.gain_set.clone(),
    ]
}

/// The outcome columns written for this scenario (the failure transient's only where a case
/// has a thruster failure).
pub fn outcome_columns(scenario: &Scenario) -> Vec<&'static Column> {
    let failure = scenario.has_failure();
    columns_for(scenario.max_thrusters())
        .filter(|c| failure || !c.failure)
        .collect()
}

pub fn realisation_header(scenario: &Scenario) -> Vec<String> {
    let mut h = vec!["index".to_string(), "seed".to_string()];
    h.extend(LABEL_COLUMNS.iter().map(|s| s.to_string()));
    h.extend(scenario.param_names().iter().map(|p| format!("param_{p}")));
    h.extend(outcome_columns(scenario).iter().map(|c| c.name.clone()));
    h.extend(FULL_SCALE_COLUMNS.iter().map(|(n, _)| n.to_string()));
    h
}

pub fn realisation_record(scenario: &Scenario, r: &Realisation, o: &Outcome) -> Vec<String> {
    let case = &scenario.cases[r.case];
    let mut rec = vec![r.index.to_string(), r.seed.to_string()];
    rec.extend(label_fields(&case.labels));
    for p in scenario.param_names() {
        let v = case.params.iter().find(|(n, _)| *n == p).map(|(_, v)| *v);
        rec.push(v.map_or(String::new(), |v| v.to_string()));
    }
    rec.extend(outcome_columns(scenario).iter().map(|c| c.get(o).to_string()));
    rec.extend(
        FULL_SCALE_COLUMNS
            .iter()
            .map(|(_, f)| f(o, &scenario.to_full_scale).to_string()),
    );
    rec
}

/// The whole `realisations.csv`.
pub fn realisations_csv(
    scenario: &Scenario,
    rows: &[(Realisation, Outcome)],
) -> Result<Vec<u8>, crate::report::ReportError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(realisation_header(scenario))?;
    for (r, o) in rows {
        w.write_record(realisation_record(scenario, r, o))?;
    }
    Ok(w.into_inner()?)
}

//! Twin data: simulated statistics written in the measured format (the same items, quantities,
//! units and scales as a measured file), from seeds disjoint from those `diagnose` uses and
//! optionally with measurement noise at the stated uncertainty (`--noise paper`). With effects
//! applied (or a modified campaign) they hide a known effect, to prove the workflow finds it.

use crate::backend::Backend;
use crate::rng::{draw, uniform_open, Stream};
use crate::scenario::Scenario;

use super::compare::{simulate, CompareError};
use super::measured::Item;

/// Simulated values of `items` (published units) and their standard uncertainties (the item's
/// stated measurement uncertainty and the twin's own Monte Carlo error, in quadrature; the
/// facility floor is left to the uncertainty file `diagnose` reads), with Gaussian noise of each
/// item's stated measurement uncertainty when `noise` is set (keyed by the campaign seed and
/// `noise_seed`).
pub fn twin_values(
    scenario: &Scenario,
    items: &[Item],
    seeds: &[u32],
    backend: &dyn Backend,
    noise: Option<u32>,
) -> Result<Vec<(f64, f64)>, CompareError> {
    let sim = simulate(scenario, items, seeds, backend, &|_| {})?;
    Ok(items
        .iter()
        .zip(&sim)
        .enumerate()
        .map(|(i, (it, &(s, sd, n)))| {
            let e = noise.map_or(0.0, |k| {
                let r = draw(scenario.settings.campaign_seed, k, Stream::MeasurementNoise, i as u32);
                let (u1, u2) = (uniform_open(r[0]), uniform_open(r[1]));
                (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos() * it.u_measurement
            });
            let se = sd / (n.max(1) as f64).sqrt();
            // The stated measurement uncertainty (without the facility floor, which `diagnose`
            // adds from its uncertainty file) and the twin's own Monte Carlo error: a twin item
            // is judged as the measured item it stands for.
            let stated = (it.u_measurement.powi(2) - it.u_facility.powi(2)).max(0.0);
            let u = (se * se + stated).sqrt();
            ((s + e) / it.to_model, u / it.to_model)
        })
        .collect())
}

/// The twin file: the long format with the items' own units and scales, and `u_abs` (the stated
/// measurement uncertainty and the twin's Monte Carlo error) so a reader knows it is a mean of
/// several records.
/// `sea` names the seeds the values are means over: every item shares them, so `diagnose`
/// treats their errors as correlated (column `sea`).
pub fn to_csv(items: &[Item], values: &[(f64, f64)], sea: &str) -> Result<Vec<u8>, crate::report::ReportError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "source_table",
        "method",
        "wind",
        "wave_heading",
        "quantity",
        "value",
        "unit",
        "scale",
        "u_abs",
        "sea",
    ])?;
    for (it, (v, u)) in items.iter().zip(values) {
        w.write_record([
            "twin",
            &it.method,
            &it.wind,
            &it.wave_heading,
            it.quantity.name(),
            &format!("{v:.6}"),
            &it.unit,
            &it.scale,
            &format!("{u:.6}"),
            sea,
        ])?;
    }
    Ok(w.into_inner()?)
}

/// Twin items as a basin's data are: each record (method, wind, heading) its own sea,
/// `seeds_per_record` seeds from `first_seed + 100 k` for the k-th record, with measurement noise
/// when `noise` is set; each item's value and u_measurement (its twin u_abs and the facility
/// floor, as `measured::load` reads a twin file) replaced.
pub fn independent_records(
    scenario: &Scenario,
    items: &[Item],
    first_seed: u32,
    seeds_per_record: u32,
    noise: bool,
    backend: &dyn Backend,
) -> Result<Vec<Item>, CompareError> {
    let mut records: Vec<(String, String, String)> = Vec::new();
    let mut out = Vec::new();
    for (j, it) in items.iter().enumerate() {
        let key = (it.method.clone(), it.wind.clone(), it.wave_heading.clone());
        let k = records.iter().position(|r| *r == key).unwrap_or_else(|| {
            records.push(key.clone());
            records.len() - 1
        });
        let first = first_seed + 100 * k as u32;
        let seeds: Vec<u32> = (first..first + seeds_per_record).collect();
        // Each item its own noise stream: the items of a record are measured independently
        // (their stated uncertainties are), and the diagnosis takes them so.
        let noise_seed = noise.then_some(first_seed.wrapping_add(j as u32));
        let (value, u) = twin_values(scenario, std::slice::from_ref(it), &seeds, backend, noise_seed)?[0];
        out.push(Item {
            value: value * it.to_model,
            u_measurement: (u * it.to_model).hypot(it.u_facility),
            single_record: false,
            sea: String::new(),
            ..it.clone()
        });
    }
    Ok(out)
}

//! Twin data: simulated statistics written in the measured format (the same items, quantities,
//! units and scales as a measured file), from seeds disjoint from those `diagnose` uses and
//! optionally with measurement noise at the stated uncertainty (`--noise paper`). With effects
//! applied (or a modified campaign) they hide a known effect, to prove the workflow finds it.

use crate::backend::Backend;
use crate::rng::{draw, uniform_open, Stream};
use crate::scenario::Scenario;

use super::compare::{simulate, CompareError};
use super::measured::Item;

/// Simulated values of `items` (published units) and their standard uncertainties (the twin's
/// own Monte Carlo error, and the noise when added), with Gaussian noise of each item's stated
/// measurement uncertainty when `noise` is set (keyed by the campaign seed and `noise_seed`).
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
            let u = (se * se + if noise.is_some() { it.u_measurement.powi(2) } else { 0.0 }).sqrt();
            ((s + e) / it.to_model, u / it.to_model)
        })
        .collect())
}

/// The twin file: the long format with the items' own units and scales, and `u_abs` (the twin's
/// Monte Carlo error and noise level) so a reader knows it is a mean of several records.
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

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
            let e = noise.map_or(0.0, |k| normal(scenario, k, i as u32) * it.u_measurement);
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
    long_format(items, &["u_abs", "sea"], |i| {
        let (v, u) = values[i];
        vec![format!("{v:.6}"), format!("{u:.6}"), sea.to_string()]
    })
}

/// The measured long format of `items` written by `cells` (the value, then the columns
/// `extra` names), each row labelled `twin`.
fn long_format(
    items: &[Item],
    extra: &[&str],
    cells: impl Fn(usize) -> Vec<String>,
) -> Result<Vec<u8>, crate::report::ReportError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut header = vec![
        "source_table",
        "method",
        "wind",
        "wave_heading",
        "quantity",
        "value",
        "unit",
        "scale",
    ];
    header.extend_from_slice(extra);
    w.write_record(&header)?;
    for (i, it) in items.iter().enumerate() {
        let c = cells(i);
        let mut row = vec![
            "twin".to_string(),
            it.method.clone(),
            it.wind.clone(),
            it.wave_heading.clone(),
            it.quantity.name().to_string(),
            c[0].clone(),
            it.unit.clone(),
            it.scale.clone(),
        ];
        row.extend(c[1..].iter().cloned());
        w.write_record(&row)?;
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

/// A structural difference between the twin's truth and the model diagnosed (the model error a
/// basin's data carry): `dpmc twin --variant`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Variant {
    /// Short-crested seas: cos-2s spreading with s = 8 about each sea's direction (the campaign
    /// diagnosed has long-crested ones).
    ShortCrested,
    /// The Pierson-Moskowitz shape (JONSWAP gamma 1) for the campaign's gamma.
    PiersonMoskowitz,
    /// Half the campaign's time step.
    HalfStep,
    /// No gusts: the wind steady.
    SteadyWind,
}

impl Variant {
    pub const ALL: [Variant; 4] = [
        Variant::ShortCrested,
        Variant::PiersonMoskowitz,
        Variant::HalfStep,
        Variant::SteadyWind,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Variant::ShortCrested => "short-crested",
            Variant::PiersonMoskowitz => "pierson-moskowitz",
            Variant::HalfStep => "half-step",
            Variant::SteadyWind => "steady-wind",
        }
    }

    pub fn parse(text: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|v| v.name() == text)
    }

    /// `s` as the twin's truth under this variant.
    pub fn apply(self, s: &Scenario) -> Scenario {
        let mut s = s.clone();
        match self {
            Variant::HalfStep => s.settings.dt *= 0.5,
            _ => {
                for c in &mut s.cases {
                    match self {
                        Variant::ShortCrested => {
                            if let Some(w) = c.condition.waves.as_mut() {
                                w.spreading = Some(crate::model::waves::Spreading::new(8.0));
                            }
                        }
                        Variant::PiersonMoskowitz => {
                            if let Some(w) = c.condition.waves.as_mut() {
                                let j = &w.spectrum;
                                w.spectrum = crate::model::waves::Jonswap::new(j.hs, j.tp, 1.0);
                            }
                        }
                        Variant::SteadyWind => {
                            if let Some(w) = c.condition.wind.as_mut() {
                                w.gust = None;
                            }
                        }
                        Variant::HalfStep => {}
                    }
                }
            }
        }
        s
    }
}

/// A standard normal from the twin's noise stream: key `noise_seed`, index `index`.
fn normal(scenario: &Scenario, noise_seed: u32, index: u32) -> f64 {
    let r = draw(
        scenario.settings.campaign_seed,
        noise_seed,
        Stream::MeasurementNoise,
        index,
    );
    let (u1, u2) = (uniform_open(r[0]), uniform_open(r[1]));
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// Twin items as a basin gives them (docs/physics.md section 10, "Twins that look like a
/// basin"): one record per item, each sea state (heading) one wave seed, `first_seed + k` for
/// the k-th heading, shared by every method and wind of it (the basin repeats its wave train);
/// with `noise` (its key), the errors a basin's data carry, drawn from their stated
/// uncertainties `unc`:
///
/// - the inputs: Hs and Tp per sea state and the wind speed, the truth simulated at the drawn
///   values;
/// - a load-cell factor per instrument (method), shared by its Fx, Fy and force magnitude, and
///   the tracking's heading offset;
/// - per item, the rest of its stated measurement uncertainty (resolution, facility floor,
///   the tracking's 1 mm).
///
/// Values in campaign units, in the order of `items`.
pub fn basin_values(
    scenario: &Scenario,
    items: &[Item],
    unc: &super::measured::Uncertainties,
    first_seed: u32,
    noise: Option<u32>,
    backend: &dyn Backend,
) -> Result<Vec<f64>, CompareError> {
    use super::inputs::{perturbed, Input};
    use super::measured::Quantity;
    let mut headings: Vec<f64> = Vec::new();
    for it in items {
        if !headings.iter().any(|h| (h - it.heading_deg).abs() < 1e-9) {
            headings.push(it.heading_deg);
        }
    }
    let mut truth = scenario.clone();
    if let Some(k) = noise {
        for (j, &h) in headings.iter().enumerate() {
            let j = j as u32;
            truth = perturbed(
                &truth,
                Input::Hs(h),
                1.0 + unc.wave_hs_percent / 100.0 * normal(scenario, k, 2_000_000 + 2 * j),
            );
            truth = perturbed(
                &truth,
                Input::Tp(h),
                1.0 + unc.wave_tp_percent / 100.0 * normal(scenario, k, 2_000_001 + 2 * j),
            );
        }
        truth = perturbed(
            &truth,
            Input::Wind,
            1.0 + unc.wind_speed_percent / 100.0 * normal(scenario, k, 2_100_000),
        );
    }
    let mut values = vec![0.0; items.len()];
    for (j, &h) in headings.iter().enumerate() {
        let pick: Vec<usize> = (0..items.len())
            .filter(|&i| (items[i].heading_deg - h).abs() < 1e-9)
            .collect();
        let subset: Vec<Item> = pick.iter().map(|&i| items[i].clone()).collect();
        let sim = simulate(&truth, &subset, &[first_seed + j as u32], backend, &|_| {})?;
        for (&i, (s, _, _)) in pick.iter().zip(&sim) {
            values[i] = *s;
        }
    }
    if let Some(k) = noise {
        let mut instruments: Vec<String> = Vec::new();
        for (i, it) in items.iter().enumerate() {
            let instrument = match it.quantity {
                Quantity::MeanHeading => "tracking".to_string(),
                _ => it.method.clone(),
            };
            let m = instruments.iter().position(|x| *x == instrument).unwrap_or_else(|| {
                instruments.push(instrument);
                instruments.len() - 1
            });
            let bias = normal(scenario, k, 1_000_000 + m as u32);
            // The rest of the stated uncertainty, less the reporting resolution: the file is
            // written to the published digits, so its rounding is that part.
            let res = published_resolution(it) * it.to_model;
            let own = (it.u_measurement.powi(2) - it.u_shared.powi(2) - res * res)
                .max(0.0)
                .sqrt();
            let e = normal(scenario, k, i as u32) * own;
            values[i] = match it.quantity {
                Quantity::SdPosition => values[i] + e,
                Quantity::MeanHeading => values[i] + bias * it.u_shared + e,
                // The shared share is a percent of the reading: scale the value.
                _ => {
                    let rel = if it.value != 0.0 {
                        it.u_shared / it.value.abs()
                    } else {
                        0.0
                    };
                    values[i] * (1.0 + bias * rel) + e
                }
            };
        }
    }
    Ok(values)
}

/// The decimals of an item's published value (6 where it was not published).
fn published_decimals(it: &Item) -> usize {
    match it.line {
        0 => 6,
        _ => it
            .as_published
            .split_whitespace()
            .next()
            .and_then(|t| t.split_once('.'))
            .map_or(0, |(_, d)| d.len()),
    }
}

/// The reporting resolution of an item's published value (published units): half its last
/// digit / sqrt 3, as `measured::load` takes it.
fn published_resolution(it: &Item) -> f64 {
    0.5 * 10f64.powi(-(published_decimals(it) as i32)) / 3f64.sqrt()
}

/// A basin-like twin file: the measured format without `u_abs` or `sea`, each value to the
/// digits its item was published with, so `diagnose` reads each value as one record with the
/// uncertainty file's stated uncertainties, as it reads a basin's.
pub fn basin_csv(items: &[Item], values: &[f64]) -> Result<Vec<u8>, crate::report::ReportError> {
    long_format(items, &[], |i| {
        vec![format!(
            "{:.*}",
            published_decimals(&items[i]),
            values[i] / items[i].to_model
        )]
    })
}

/// `items` with the basin-like twin `values` (campaign units) as `measured::load` reads them
/// from [`basin_csv`]: each value to its published digits, one record, the stated measurement
/// uncertainty of the uncertainty file `unc` at the new value (the load cells' percent of the
/// reading, the resolution of the digits, the facility floor).
pub fn as_read(items: &[Item], values: &[f64], unc: &super::measured::Uncertainties) -> Vec<Item> {
    use super::measured::Quantity;
    items
        .iter()
        .zip(values)
        .map(|(it, &v)| {
            let decimals = published_decimals(it) as i32;
            let published = (v / it.to_model * 10f64.powi(decimals)).round() / 10f64.powi(decimals);
            let value = published * it.to_model;
            let res = published_resolution(it) * it.to_model;
            let instrument = unc.instrument(&it.method, it.quantity, value);
            Item {
                value,
                u_measurement: (res * res + instrument * instrument + it.u_facility.powi(2)).sqrt(),
                u_shared: if it.quantity == Quantity::SdPosition {
                    0.0
                } else {
                    instrument
                },
                single_record: true,
                sea: String::new(),
                ..it.clone()
            }
        })
        .collect()
}

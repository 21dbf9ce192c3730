//! Simulation against measurement, item by item (method x heading x wind x quantity): the
//! simulated mean S over seeds, the measured D, E = S - D, the combined standard uncertainty u
//! (measurement, Monte Carlo standard error, stated input uncertainty), z = E / u, and the gap
//! statistic chi2 = mean(z^2) (docs/physics.md section 10).

use crate::backend::Backend;
use crate::scenario::matrix::Realisation;
use crate::scenario::Scenario;

use super::measured::{Item, Quantity, Uncertainties};

/// One item's comparison.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ItemResult {
    pub method: String,
    pub wind: String,
    pub wave_heading: String,
    pub quantity: &'static str,
    pub measured: f64,
    pub simulated: f64,
    pub error: f64,
    pub u_measurement: f64,
    /// Seed-to-seed scatter of one record (for a measurement that is one run).
    pub u_record: f64,
    pub u_monte_carlo: f64,
    pub u_input: f64,
    pub u: f64,
    pub z: f64,
}

/// The whole comparison.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Comparison {
    pub items: Vec<ItemResult>,
    /// mean(z^2) over all items.
    pub chi2: f64,
}

impl Comparison {
    /// mean(z^2) over the items of some methods (e.g. the moorings for the environment stage).
    pub fn chi2_of(&self, methods: &[&str]) -> f64 {
        let z: Vec<f64> = self
            .items
            .iter()
            .filter(|i| methods.contains(&i.method.as_str()))
            .map(|i| i.z * i.z)
            .collect();
        if z.is_empty() {
            f64::NAN
        } else {
            z.iter().sum::<f64>() / z.len() as f64
        }
    }

    /// Sum of z^2 over items selected by `keep`.
    pub fn sum_z2(&self, keep: impl Fn(&ItemResult) -> bool) -> (f64, usize) {
        self.items
            .iter()
            .filter(|i| keep(i))
            .fold((0.0, 0), |(s, n), i| (s + i.z * i.z, n + 1))
    }
}

/// A problem matching items to cases or running them.
#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    #[error("no case of scenario `{scenario}` for measured item {method} / wind {wind} / {heading} (line {line}); the campaign must have that method, wind label and heading")]
    NoCase {
        scenario: String,
        method: String,
        wind: String,
        heading: String,
        line: usize,
    },
    #[error(transparent)]
    Backend(#[from] crate::backend::BackendError),
    /// The diagnosis's journal (or a stop on request, with what it kept).
    #[error(transparent)]
    Store(#[from] crate::run::RunError),
}

/// The case that simulates an item: same method, wind label and heading (the first gain set).
pub fn case_of(scenario: &Scenario, item: &Item) -> Result<usize, CompareError> {
    scenario
        .cases
        .iter()
        .position(|c| {
            c.labels.method == item.method
                && c.labels.wind == item.wind
                && (c.labels.wave_heading_deg - item.heading_deg).abs() < 1e-9
        })
        .ok_or_else(|| CompareError::NoCase {
            scenario: scenario.name.clone(),
            method: item.method.clone(),
            wind: item.wind.clone(),
            heading: item.wave_heading.clone(),
            line: item.line,
        })
}

/// Per-item simulated mean, standard deviation over seeds and number of seeds, from `seeds` of
/// each needed case.
pub fn simulate(
    scenario: &Scenario,
    items: &[Item],
    seeds: &[u32],
    backend: &dyn Backend,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Vec<(f64, f64, usize)>, CompareError> {
    Ok(simulate_seeds(scenario, items, seeds, backend, progress)?
        .iter()
        .map(|v| mean_sd_n(v))
        .collect())
}

/// Mean, standard deviation (0 for one value) and count of per-seed values.
pub fn mean_sd_n(v: &[f64]) -> (f64, f64, usize) {
    let (m, sd) = crate::stats::mean_sd(v);
    (m, if v.len() > 1 { sd } else { 0.0 }, v.len())
}

/// Per item, its value in each of `seeds` (in that order).
pub fn simulate_seeds(
    scenario: &Scenario,
    items: &[Item],
    seeds: &[u32],
    backend: &dyn Backend,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Vec<Vec<f64>>, CompareError> {
    let cases: Vec<usize> = items.iter().map(|i| case_of(scenario, i)).collect::<Result<_, _>>()?;
    let mut needed: Vec<usize> = cases.clone();
    needed.sort();
    needed.dedup();
    let batch: Vec<Realisation> =
        crate::scenario::matrix::numbered(needed.iter().flat_map(|&c| seeds.iter().map(move |&s| (c, s))));
    let outcomes = backend.run(scenario, &batch, progress)?;
    Ok(items
        .iter()
        .zip(&cases)
        .map(|(item, &c)| {
            batch
                .iter()
                .zip(&outcomes)
                .filter(|(r, _)| r.case == c)
                .map(|(_, o)| item.quantity.of(o))
                .collect()
        })
        .collect())
}

/// Stated input uncertainty of a simulated value: the wave height's (drift ~ Hs^2, motion ~ Hs)
/// and, with wind, the wind speed's (load ~ V^2), from Table 23. A mean heading is taken as a
/// load (a moored vessel's mean yaw is its yaw moment over the yaw stiffness; on DP it is held
/// near zero, where this term vanishes with the value).
fn input_uncertainty(item: &Item, simulated: f64, unc: &Uncertainties) -> f64 {
    let hs = unc.wave_hs_percent / 100.0;
    let v = if item.wind == "none" {
        0.0
    } else {
        unc.wind_speed_percent / 100.0
    };
    let rel = match item.quantity {
        Quantity::SdPosition => hs,
        Quantity::MeanFx | Quantity::MeanFy | Quantity::MeanForce | Quantity::MeanHeading => {
            ((2.0 * hs).powi(2) + (2.0 * v).powi(2)).sqrt()
        }
    };
    rel * simulated.abs()
}

/// Compare simulated values with the items.
pub fn compare(items: &[Item], simulated: &[(f64, f64, usize)], unc: &Uncertainties) -> Comparison {
    let results: Vec<ItemResult> = items
        .iter()
        .zip(simulated)
        .map(|(it, &(s, sd, n))| {
            let ui = input_uncertainty(it, s, unc);
            let se = sd / (n.max(1) as f64).sqrt();
            let ur = if it.single_record { sd } else { 0.0 };
            let u = (it.u_measurement.powi(2) + ur * ur + se * se + ui * ui)
                .sqrt()
                .max(1e-12);
            ItemResult {
                method: it.method.clone(),
                wind: it.wind.clone(),
                wave_heading: it.wave_heading.clone(),
                quantity: it.quantity.name(),
                measured: it.value,
                simulated: s,
                error: s - it.value,
                u_measurement: it.u_measurement,
                u_record: ur,
                u_monte_carlo: se,
                u_input: ui,
                u,
                z: (s - it.value) / u,
            }
        })
        .collect();
    let chi2 = results.iter().map(|r| r.z * r.z).sum::<f64>() / results.len().max(1) as f64;
    Comparison { items: results, chi2 }
}

/// `validation.csv`.
pub fn to_csv(c: &Comparison) -> Result<Vec<u8>, crate::report::ReportError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "method",
        "wind",
        "wave_heading",
        "quantity",
        "simulated",
        "measured",
        "error",
        "u_measurement",
        "u_record",
        "u_monte_carlo",
        "u_input",
        "u",
        "z",
    ])?;
    for i in &c.items {
        let mut rec = vec![
            i.method.clone(),
            i.wind.clone(),
            i.wave_heading.clone(),
            i.quantity.to_string(),
        ];
        rec.extend(
            [
                i.simulated,
                i.measured,
                i.error,
                i.u_measurement,
                i.u_record,
                i.u_monte_carlo,
                i.u_input,
                i.u,
                i.z,
            ]
            .iter()
            .map(|v| v.to_string()),
        );
        w.write_record(&rec)?;
    }
    Ok(w.into_inner()?)
}

/// `validation.md`: the items and the gap per method.
pub fn to_markdown(c: &Comparison, title: &str) -> String {
    let mut s = format!("# {title}\n\nS simulated, D measured, E = S - D, u the combined standard uncertainty (measurement, Monte Carlo, inputs), z = E / u; campaign units (model scale: N, m).\n\n");
    s += "| method | wind | heading | quantity | S | D | E | u | z |\n|---|---|---|---|---|---|---|---|---|\n";
    for i in &c.items {
        s += &format!(
            "| {} | {} | {} | {} | {:.4} | {:.4} | {:+.4} | {:.4} | {:+.2} |\n",
            i.method, i.wind, i.wave_heading, i.quantity, i.simulated, i.measured, i.error, i.u, i.z
        );
    }
    s += &format!("\nGap chi2 = mean(z^2): all items {:.2}", c.chi2);
    for m in super::measured::MEASURED_METHODS {
        let v = c.chi2_of(&[m]);
        if v.is_finite() {
            s += &format!("; {m} {v:.2}");
        }
    }
    s += "\n";
    s
}

/// Plots of S against D per heading, with the combined uncertainty u as error bars: one for the
/// mean forces (N) and one for the position standard deviations (m), campaign units. Written as
/// `DIR/STEM-forces.{png,svg}` and `DIR/STEM-sd-position.{png,svg}`.
pub fn plots(
    c: &Comparison,
    dir: &std::path::Path,
    stem: &str,
    scale: &str,
) -> Result<Vec<std::path::PathBuf>, crate::report::plot::PlotError> {
    use crate::report::plot::{Chart, Mark, Series};
    let mut files = Vec::new();
    for (suffix, what, unit, forces) in [
        ("forces", "mean forces", "N", true),
        ("sd-position", "position SD", "m", false),
    ] {
        let mut headings: Vec<&str> = c.items.iter().map(|i| i.wave_heading.as_str()).collect();
        headings.sort();
        headings.dedup();
        let series: Vec<Series> = headings
            .iter()
            .filter_map(|h| {
                let pick: Vec<&ItemResult> = c
                    .items
                    .iter()
                    .filter(|i| i.wave_heading == *h && (i.quantity != "sd_position") == forces)
                    .collect();
                (!pick.is_empty()).then(|| {
                    Series::new(
                        format!("{h} seas"),
                        pick.iter().map(|i| (i.measured, i.simulated)).collect(),
                        Mark::Points,
                    )
                    .with_errors(pick.iter().map(|i| i.u).collect())
                })
            })
            .collect();
        if series.is_empty() {
            continue;
        }
        let chart = Chart {
            title: format!("Simulated against measured {what} (error bars: combined u)"),
            x_label: format!("measured D ({unit}, {scale} scale)"),
            y_label: format!("simulated S ({unit}, {scale} scale)"),
            series,
            diagonal: true,
            marks: Vec::new(),
            counts: false,
        };
        files.extend(chart.save(&dir.join(format!("{stem}-{suffix}")))?);
    }
    Ok(files)
}

/// The gap item by item before and after a change: z of each item, before and after.
pub fn plot_z(
    before: &Comparison,
    after: &Comparison,
    path_stem: &std::path::Path,
) -> Result<Vec<std::path::PathBuf>, crate::report::plot::PlotError> {
    use crate::report::plot::{Chart, Mark, Series};
    let pts =
        |c: &Comparison| -> Vec<(f64, f64)> { c.items.iter().enumerate().map(|(k, i)| (k as f64, i.z)).collect() };
    Chart {
        title: format!(
            "Gap per item: mean(z^2) {:.2} before, {:.2} after",
            before.chi2, after.chi2
        ),
        x_label: "item (method x wind x heading x quantity, in file order)".into(),
        y_label: "z = (S - D) / u (-)".into(),
        series: vec![
            Series::new("before", pts(before), Mark::Hollow),
            Series::new("after", pts(after), Mark::Points),
        ],
        diagonal: false,
        marks: Vec::new(),
        counts: false,
    }
    .save(path_stem)
}

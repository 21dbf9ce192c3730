//! Statistics over seeds as data: one [`CaseSummary`] per case (means with Student-t 95%
//! intervals, the watch circle's Gumbel MPM and P90, full-scale copies), which programs read
//! directly (their exporters are `report::summary`'s). Definitions: docs/physics.md section 8.

use serde::Serialize;

use crate::model::Holding;
use crate::outcome::{column, Outcome};
use crate::scenario::matrix::Realisation;
use crate::scenario::{CaseLabels, Scenario};
use crate::stats::{bootstrap_ci95_each, distribution, mean_ci95, narrow_band_mpm, Distribution, Gumbel};

/// Outcome columns whose distribution over seeds is summarised (quantiles and histogram).
pub const DISTRIBUTION_COLUMNS: [&str; 6] = [
    "mean_fx_n",
    "mean_fy_n",
    "mean_mz_nm",
    "mean_force_n",
    "sd_position_m",
    "radius_max_m",
];

/// Bootstrap resamples of the extreme-value intervals.
pub const BOOTSTRAP_RESAMPLES: u32 = 1000;

/// The summarised statistics: (summary name, outcome column it averages over seeds).
pub const SUMMARY_METRICS: [(&str, &str); 18] = [
    ("mean_fx_n", "mean_fx_n"),
    ("mean_fy_n", "mean_fy_n"),
    ("mean_mz_nm", "mean_mz_nm"),
    ("mean_force_n", "mean_force_n"),
    ("sd_fx_n", "sd_fx_n"),
    ("sd_fy_n", "sd_fy_n"),
    ("mean_fx_delivered_n", "mean_fx_delivered_n"),
    ("mean_fy_delivered_n", "mean_fy_delivered_n"),
    ("mean_mz_delivered_nm", "mean_mz_delivered_nm"),
    ("max_force_mean_n", "max_force_n"),
    ("sd_position_m", "sd_position_m"),
    ("sd_heading_deg", "sd_heading_deg"),
    ("max_thrust_utilisation_mean", "max_thrust_utilisation"),
    ("hs_record_mean_m", "hs_record_m"),
    ("mean_heading_deg", "mean_heading_deg"),
    ("time_outside_radius_mean", "time_outside_radius"),
    ("mean_power_proxy", "mean_power_proxy"),
    ("azimuth_travel_mean_deg", "azimuth_travel_deg"),
];

/// A mean over seeds and the half-width of its 95% confidence interval.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Estimate {
    pub name: String,
    pub unit: String,
    pub mean: f64,
    pub ci95: f64,
}

/// The watch circle (per-seed maximum radius) over seeds.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct WatchCircle {
    pub mean_m: f64,
    pub mean_ci95_m: f64,
    /// Gumbel fit by moments of the per-seed maxima: most probable maximum and 90th percentile.
    pub mpm_m: f64,
    pub p90_m: f64,
    pub max_m: f64,
}

/// The distribution over seeds of one outcome column.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ColumnDistribution {
    pub name: String,
    pub unit: String,
    #[serde(flatten)]
    pub distribution: Distribution,
}

/// Extremes of the 3-hour (record) maximum radius: a Gumbel fit to the per-seed maxima, its MPM
/// and P90 with 95% bootstrap intervals over seeds.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Extremes {
    pub gumbel: Gumbel,
    pub mpm_m: f64,
    pub mpm_ci95_m: [f64; 2],
    pub p90_m: f64,
    pub p90_ci95_m: [f64; 2],
    /// The check per axis against the narrow-band Gaussian estimate.
    pub narrow_band: Vec<NarrowBand>,
}

/// The per-axis maximum |x| or |y| of the measurement point: the Gumbel MPM of the per-seed
/// maxima beside the narrow-band Gaussian estimate |mean| + sigma sqrt(2 ln N), N = record /
/// T_n with T_n = 2 pi sqrt((M + A) / K) the natural period of the holding system (mooring
/// stiffness or DP P gain): the LF response is narrow-band about it.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct NarrowBand {
    pub axis: String,
    pub sigma_m: f64,
    pub natural_period_s: f64,
    pub cycles: f64,
    pub narrow_band_mpm_m: f64,
    pub gumbel_mpm_m: f64,
}

/// Full-scale copies of the headline numbers (model-scale scenarios only).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct FullScale {
    pub mean_force_kn: f64,
    pub mean_force_kn_ci95: f64,
    pub sd_position_m: f64,
    pub radius_max_mean_m: f64,
    pub radius_max_p90_m: f64,
}

/// Statistics of one case over its seeds.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct CaseSummary {
    pub case: usize,
    pub labels: CaseLabels,
    pub params: Vec<(String, f64)>,
    /// Seeds whose realisation ran through (the statistics are over these).
    pub seeds: usize,
    /// Seeds whose realisation diverged: kept out of every statistic (listed in `Summary::diverged`).
    pub diverged: usize,
    pub metrics: Vec<Estimate>,
    pub watch_circle: WatchCircle,
    pub distributions: Vec<ColumnDistribution>,
    pub extremes: Extremes,
    pub full_scale: Option<FullScale>,
}

impl CaseSummary {
    /// The estimate called `name` (one of `SUMMARY_METRICS`).
    pub fn metric(&self, name: &str) -> Option<&Estimate> {
        self.metrics.iter().find(|m| m.name == name)
    }
}

/// Every case with results, in matrix order.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Summary {
    pub scenario: String,
    pub cases: Vec<CaseSummary>,
    /// Realisations that diverged (non-finite or exploding state), in matrix order.
    pub diverged: Vec<Diverged>,
}

/// A realisation kept out of the statistics because it diverged.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Diverged {
    pub index: u64,
    pub seed: u32,
    pub case: usize,
    /// When the state left the bounds (s from the start of warm-up), where known (CPU path).
    pub time_s: Option<f64>,
}

/// Summarise finished rows per case (in index order, whatever order `rows` are in).
pub fn summarise(scenario: &Scenario, rows: &[(Realisation, Outcome)]) -> Summary {
    let mut store = SummaryStore::new(scenario);
    for (r, o) in rows {
        store.push(r, o);
    }
    store.summary(scenario, &|_, _| true)
}

/// The outcome columns a summary reads, besides `SUMMARY_METRICS` and `DISTRIBUTION_COLUMNS`:
/// the watch circle and the per-axis narrow-band check.
const EXTRA_COLUMNS: [&str; 7] = [
    "radius_max_m",
    "sd_x_m",
    "sd_y_m",
    "mean_x_m",
    "mean_y_m",
    "max_abs_x_m",
    "max_abs_y_m",
];

/// What a summary needs of finished rows, kept as they finish: per case, each realisation's
/// index and seed and the few outcome columns the statistics read (25 numbers, not the whole
/// outcome); diverged realisations by their index alone. A run of a million realisations holds
/// this, not its outcomes.
#[derive(Clone)]
pub struct SummaryStore {
    columns: Vec<&'static crate::outcome::Column>,
    cases: Vec<CaseStore>,
    diverged: Vec<Diverged>,
}

#[derive(Clone, Debug, Default)]
struct CaseStore {
    index: Vec<u64>,
    seed: Vec<u32>,
    /// Row-major: `columns.len()` values a realisation.
    values: Vec<f64>,
}

impl SummaryStore {
    pub fn new(scenario: &Scenario) -> Self {
        let mut names: Vec<&str> = SUMMARY_METRICS.iter().map(|(_, c)| *c).collect();
        names.extend(DISTRIBUTION_COLUMNS.iter().chain(&EXTRA_COLUMNS));
        names.sort_unstable();
        names.dedup();
        Self {
            columns: names
                .iter()
                .map(|n| column(n).unwrap_or_else(|| panic!("summary names unknown column {n}")))
                .collect(),
            cases: vec![CaseStore::default(); scenario.cases.len()],
            diverged: Vec::new(),
        }
    }

    /// Keep what the summary needs of one finished realisation.
    pub fn push(&mut self, r: &Realisation, o: &Outcome) {
        if !o.is_finite() {
            self.diverged.push(Diverged {
                index: r.index,
                seed: r.seed,
                case: r.case,
                time_s: o.diverged_at_s,
            });
            return;
        }
        let c = &mut self.cases[r.case];
        c.index.push(r.index);
        c.seed.push(r.seed);
        c.values.extend(self.columns.iter().map(|col| col.get(o)));
    }

    /// The summary of the kept realisations for which `keep(case, seed)` holds, in index order.
    pub fn summary(&self, scenario: &Scenario, keep: &dyn Fn(usize, u32) -> bool) -> Summary {
        let mut diverged: Vec<Diverged> = self.diverged.iter().filter(|d| keep(d.case, d.seed)).cloned().collect();
        diverged.sort_by_key(|d| d.index);
        let cases =
            self.cases
                .iter()
                .enumerate()
                .filter_map(|(ci, store)| {
                    let mut rows: Vec<usize> = (0..store.index.len()).filter(|&i| keep(ci, store.seed[i])).collect();
                    rows.sort_by_key(|&i| store.index[i]);
                    let width = self.columns.len();
                    let values = |name: &str| -> Vec<f64> {
                        let k =
                            self.columns.iter().position(|c| c.name == name).unwrap_or_else(|| {
                                panic!("summary reads column {name}, which SummaryStore does not keep")
                            });
                        rows.iter().map(|&i| store.values[i * width + k]).collect()
                    };
                    let n_diverged = diverged.iter().filter(|d| d.case == ci).count();
                    (!rows.is_empty()).then(|| case_summary(scenario, ci, rows.len(), n_diverged, &values))
                })
                .collect();
        Summary {
            scenario: scenario.name.clone(),
            cases,
            diverged,
        }
    }
}

/// The summary of case `ci` over its `seeds` finished realisations, whose outcome columns
/// `values` gives by name (in index order).
fn case_summary(
    scenario: &Scenario,
    ci: usize,
    seeds: usize,
    diverged: usize,
    values: &dyn Fn(&str) -> Vec<f64>,
) -> CaseSummary {
    let case = &scenario.cases[ci];
    let model_scale = scenario.to_full_scale != crate::units::Froude::IDENTITY;
    let fs = scenario.to_full_scale;
    let metrics = SUMMARY_METRICS
        .iter()
        .map(|(name, col)| {
            let (mean, ci95) = mean_ci95(&values(col));
            Estimate {
                name: name.to_string(),
                unit: column(col).map_or("", |c| c.unit).to_string(),
                mean,
                ci95,
            }
        })
        .collect::<Vec<_>>();
    let radius = values("radius_max_m");
    let (rm, rh) = mean_ci95(&radius);
    let extremes = extremes(scenario, ci, &radius, values);
    let (mpm, p90) = (extremes.mpm_m, extremes.p90_m);
    let distributions = DISTRIBUTION_COLUMNS
        .iter()
        .map(|col| ColumnDistribution {
            name: col.to_string(),
            unit: column(col).map_or("", |c| c.unit).to_string(),
            distribution: distribution(&values(col)),
        })
        .collect();
    let watch_circle = WatchCircle {
        mean_m: rm,
        mean_ci95_m: rh,
        mpm_m: mpm,
        p90_m: p90,
        max_m: radius.iter().cloned().fold(f64::MIN, f64::max),
    };
    let full_scale = model_scale.then(|| {
        let (fm, fh) = mean_ci95(&values("mean_force_n"));
        let (sp, _) = mean_ci95(&values("sd_position_m"));
        FullScale {
            mean_force_kn: fs.force(fm) / 1000.0,
            mean_force_kn_ci95: fs.force(fh) / 1000.0,
            sd_position_m: fs.length(sp),
            radius_max_mean_m: fs.length(rm),
            radius_max_p90_m: fs.length(p90),
        }
    });
    CaseSummary {
        case: ci,
        labels: case.labels.clone(),
        params: case.params.clone(),
        seeds,
        diverged,
        metrics,
        watch_circle,
        distributions,
        extremes,
        full_scale,
    }
}

/// The extremes of case `ci` from its per-seed maximum radii and its outcome columns.
fn extremes(scenario: &Scenario, ci: usize, radius: &[f64], values: &dyn Fn(&str) -> Vec<f64>) -> Extremes {
    let case = &scenario.cases[ci];
    let mpm_and_p90 = |v: &[f64]| {
        let g = Gumbel::fit(v);
        [g.mpm(), g.quantile(0.9)]
    };
    let key = scenario.settings.campaign_seed ^ ((ci as u64) << 40);
    let [mpm_ci95, p90_ci95] = bootstrap_ci95_each(radius, mpm_and_p90, BOOTSTRAP_RESAMPLES, key);
    let gumbel = Gumbel::fit(radius);
    let enough = radius.len() >= 2;
    let vessel = &scenario.vessels[case.vessel];
    let m = vessel.mass_matrix();
    let stiffness = match &case.condition.holding {
        Holding::Mooring { stiffness } => [stiffness[0], stiffness[1]],
        Holding::Dp(dp) => [dp.gains.p[0], dp.gains.p[1]],
    };
    let record = scenario.settings.record_steps() as f64 * scenario.settings.dt;
    let narrow_band = [("x", 0usize), ("y", 1)]
        .iter()
        .map(|&(axis, k)| {
            let sigma = mean_ci95(&values(&format!("sd_{axis}_m"))).0;
            let mean = mean_ci95(&values(&format!("mean_{axis}_m"))).0;
            let tn = if stiffness[k] > 0.0 {
                2.0 * std::f64::consts::PI * (m[k][k] / stiffness[k]).sqrt()
            } else {
                f64::NAN
            };
            let cycles = record / tn;
            let maxima = values(&format!("max_abs_{axis}_m"));
            NarrowBand {
                axis: axis.to_string(),
                sigma_m: sigma,
                natural_period_s: tn,
                cycles,
                narrow_band_mpm_m: mean.abs() + narrow_band_mpm(sigma, cycles),
                gumbel_mpm_m: if maxima.len() >= 2 {
                    Gumbel::fit(&maxima).mpm()
                } else {
                    f64::NAN
                },
            }
        })
        .collect();
    Extremes {
        gumbel,
        mpm_m: if enough { gumbel.mpm() } else { f64::NAN },
        mpm_ci95_m: mpm_ci95,
        p90_m: if enough { gumbel.quantile(0.9) } else { f64::NAN },
        p90_ci95_m: p90_ci95,
        narrow_band,
    }
}

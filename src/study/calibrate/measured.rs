//! Measured data: the long format of `data/drillship-1to40/stationkeeping.csv`
//! (`method, wind, wave_heading, quantity, value, unit, scale`; other columns ignored; optional
//! `u_abs` / `u_rel`) and the bias uncertainties of `uncertainty.csv` (paper Table 23).
//! Values are converted to the campaign's units (model scale, SI). Conversions are explicit:
//! the paper's full-scale forces are tonnes-force F_ms lambda^3 / 1000 (no salt/fresh density
//! ratio), unlike dpmc's `*_fs_kn` columns, which use the density ratio.

use std::path::{Path, PathBuf};

use thiserror::Error;

/// A quantity the measurements report.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Quantity {
    /// Mean stationkeeping force, surge and sway (N, model scale).
    MeanFx,
    MeanFy,
    /// Magnitude of the mean horizontal stationkeeping force.
    MeanForce,
    /// Standard deviation of the horizontal position of the measurement point.
    SdPosition,
    /// Mean heading of the vessel by the basin's tracking (deg, relative to the set heading; the
    /// same at any scale). Not among the paper's published items: where a basin reports it, it
    /// is what sees a heading-sensor offset (a DP system holds its sensed heading, so the true
    /// mean heading is off by the offset).
    MeanHeading,
}

impl Quantity {
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "mean_fx" => Self::MeanFx,
            "mean_fy" => Self::MeanFy,
            "mean_force" => Self::MeanForce,
            "sd_position" => Self::SdPosition,
            "mean_heading" => Self::MeanHeading,
            _ => return None,
        })
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::MeanFx => "mean_fx",
            Self::MeanFy => "mean_fy",
            Self::MeanForce => "mean_force",
            Self::SdPosition => "sd_position",
            Self::MeanHeading => "mean_heading",
        }
    }

    /// The summary metric (`summary.json`) of the same quantity.
    pub fn metric(self) -> &'static str {
        match self {
            Self::MeanFx => "mean_fx_n",
            Self::MeanFy => "mean_fy_n",
            Self::MeanForce => "mean_force_n",
            Self::SdPosition => "sd_position_m",
            Self::MeanHeading => "mean_heading_deg",
        }
    }

    pub fn is_force(self) -> bool {
        matches!(self, Self::MeanFx | Self::MeanFy | Self::MeanForce)
    }

    /// The unit of the quantity in campaign units: N, m or deg.
    pub fn unit(self) -> &'static str {
        match self {
            Self::SdPosition => "m",
            Self::MeanHeading => "deg",
            _ => "N",
        }
    }

    /// The simulated value of one realisation (campaign units).
    pub fn of(self, o: &crate::outcome::Outcome) -> f64 {
        match self {
            Self::MeanFx => o.mean_force[0],
            Self::MeanFy => o.mean_force[1],
            Self::MeanForce => crate::outcome::mean_force_magnitude(o),
            Self::SdPosition => o.sd_position,
            Self::MeanHeading => o.mean_heading_deg,
        }
    }
}

/// `items` with one [`Quantity::MeanHeading`] item added per record (method, wind, wave heading)
/// that has none: what a basin that reports the vessel's mean heading gives the diagnosis (the
/// paper does not publish it). Each added item is one record (its scatter over seeds part of
/// its uncertainty), stated to the tracking's rotation uncertainty (`qualisys,rotation`, deg);
/// its value is 0 deg (the set heading) until a twin writes the simulated one.
pub fn with_mean_heading(items: &[Item], unc: &Uncertainties) -> Vec<Item> {
    let mut out = items.to_vec();
    for it in items {
        let same_record = |o: &Item| o.method == it.method && o.wind == it.wind && o.wave_heading == it.wave_heading;
        if out
            .iter()
            .any(|o| same_record(o) && o.quantity == Quantity::MeanHeading)
        {
            continue;
        }
        out.push(Item {
            quantity: Quantity::MeanHeading,
            value: 0.0,
            u_measurement: unc.tracking_deg,
            u_facility: 0.0,
            u_shared: unc.tracking_deg,
            as_published: "not published: the mean heading added for a twin".into(),
            line: 0,
            single_record: true,
            unit: "deg".into(),
            scale: "model".into(),
            to_model: 1.0,
            ..it.clone()
        });
    }
    out
}

/// How the holding system of an item is named in the data.
pub const MEASURED_METHODS: [&str; 3] = ["dp", "mooring_s1", "mooring_s2"];
/// Methods in the data that are another code's results (the paper's MOTSIM), not measurements.
pub const NUMERICAL_METHODS: [&str; 3] = ["numerical_dp", "numerical_mooring_s1", "numerical_mooring_s2"];

/// One measured value, in campaign units.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Item {
    pub method: String,
    pub wind: String,
    /// Wave heading label as in the data (head, quartering, beam) and in degrees.
    pub wave_heading: String,
    pub heading_deg: f64,
    pub quantity: Quantity,
    /// Measured value, converted to the campaign's units (model scale, N or m).
    pub value: f64,
    /// Stated measurement uncertainty (campaign units): from `u_abs`/`u_rel` on the line, else
    /// Table 23 and the reporting resolution; with the facility floor in quadrature.
    pub u_measurement: f64,
    /// The facility floor included in `u_measurement` (campaign units).
    pub u_facility: f64,
    /// The part of `u_measurement` that is the instrument's calibration bias (Table 23, Type B),
    /// shared by every item the instrument measures (campaign units): the load cells' percent of
    /// the reading on forces, the tracking's rotation on a mean heading; 0 where the row states
    /// its own `u_abs`/`u_rel` or the quantity has none (a position SD). The diagnosis takes it
    /// as a nuisance parameter per instrument, not as independent per-item error
    /// (docs/physics.md section 10).
    pub u_shared: f64,
    /// The row as written: value, unit, scale, table.
    pub as_published: String,
    pub line: usize,
    /// True when the value is one record (no stated `u_abs`/`u_rel`): its seed-to-seed scatter is
    /// then part of its uncertainty, taken from the simulation's scatter over seeds.
    pub single_record: bool,
    /// Unit and scale as published, and the factor that converts them to campaign units.
    pub unit: String,
    pub scale: String,
    pub to_model: f64,
    /// Items with the same `sea` label are means over the same sea realisations (e.g. a twin
    /// file's seeds): their errors are correlated as the simulation's are. Empty: the item's own
    /// record, independent of other records (optional column `sea`).
    pub sea: String,
}

impl Item {
    pub fn key(&self) -> (String, String, String, &'static str) {
        (
            self.method.clone(),
            self.wind.clone(),
            self.wave_heading.clone(),
            self.quantity.name(),
        )
    }
}

#[derive(Debug, Error)]
pub enum MeasuredError {
    #[error("cannot read {0}: {1}")]
    Io(PathBuf, std::io::Error),
    #[error("{file}: line {line}: {message}. Fix: {fix}")]
    Line {
        file: PathBuf,
        line: usize,
        message: String,
        fix: String,
    },
    #[error("{file}: {message}")]
    File { file: PathBuf, message: String },
}

/// Table 23's bias uncertainties (percent of reading, or absolute).
#[derive(Clone, Debug, Default)]
pub struct Uncertainties {
    /// (measurement, component) -> percent of reading.
    pub percent: Vec<(String, String, f64)>,
    /// Position tracking, translation (m, model scale) and rotation (deg).
    pub tracking_m: f64,
    pub tracking_deg: f64,
    /// Wave height and wind speed, percent (input uncertainties).
    pub wave_hs_percent: f64,
    pub wind_speed_percent: f64,
    /// The peak period's calibration, percent (a shared input error per sea state).
    pub wave_tp_percent: f64,
    /// The facility's repeatability floor (Type A), absolute at model scale: forces (N) and
    /// positions (m). Rows `facility,force,A,VALUE,N_model` and `facility,position,A,VALUE,m_model`;
    /// 0 when absent. Added in quadrature to every item's measurement uncertainty.
    pub facility_force_n: f64,
    pub facility_position_m: f64,
}

impl Uncertainties {
    pub fn load(path: &Path) -> Result<Self, MeasuredError> {
        let text = crate::io::read_input(path).map_err(|e| MeasuredError::Io(path.into(), e))?;
        let mut out = Self::default();
        let mut rdr = csv::Reader::from_reader(text.as_bytes());
        let header = rdr.headers().map_err(|e| file_err(path, e))?.clone();
        let col = |name: &str| {
            header
                .iter()
                .position(|h| h == name)
                .ok_or_else(|| MeasuredError::File {
                    file: path.into(),
                    message: format!("no column `{name}` (expected measurement, component, type, value, unit)"),
                })
        };
        let (m, c, v, u) = (col("measurement")?, col("component")?, col("value")?, col("unit")?);
        for (i, rec) in rdr.records().enumerate() {
            let rec = rec.map_err(|e| file_err(path, e))?;
            let line = i + 2;
            let value: f64 = rec[v].parse().map_err(|_| MeasuredError::Line {
                file: path.into(),
                line,
                message: format!("value `{}` is not a number", &rec[v]),
                fix: "give a number".into(),
            })?;
            match (&rec[m], &rec[c], &rec[u]) {
                ("wave", "hs", "percent") => out.wave_hs_percent = value,
                ("wave", "tp", "percent") => out.wave_tp_percent = value,
                ("wave", _, _) => {}
                ("wind", "speed", "percent") => out.wind_speed_percent = value,
                ("qualisys", "translation", "mm_model") => out.tracking_m = value / 1000.0,
                ("qualisys", "rotation", "deg") => out.tracking_deg = value,
                ("qualisys", _, _) => {}
                ("facility", "force", "N_model") => out.facility_force_n = value,
                ("facility", "position", "m_model") => out.facility_position_m = value,
                ("facility", comp, unit) => {
                    return Err(MeasuredError::Line {
                        file: path.into(),
                        line,
                        message: format!("facility floor `{comp}` in `{unit}`"),
                        fix: "use facility,force,A,VALUE,N_model or facility,position,A,VALUE,m_model (absolute, model scale)".into(),
                    })
                }
                (meas, comp, "percent") => out.percent.push((meas.to_string(), comp.to_string(), value)),
                (_, _, unit) => {
                    return Err(MeasuredError::Line {
                        file: path.into(),
                        line,
                        message: format!("unknown unit `{unit}`"),
                        fix: "use percent (load cells, waves, wind) or mm_model / deg (tracking)".into(),
                    })
                }
            }
        }
        Ok(out)
    }

    /// The facility floor of a quantity (campaign units at model scale; none is stated for
    /// headings).
    pub fn facility(&self, quantity: Quantity) -> f64 {
        match quantity {
            Quantity::SdPosition => self.facility_position_m,
            Quantity::MeanHeading => 0.0,
            _ => self.facility_force_n,
        }
    }

    /// The instrument's Table 23 uncertainty of an item of `method` and `quantity` measuring
    /// `value` (campaign units): the load cells' percent of the reading on forces, the
    /// tracking's translation on a position SD and its rotation on a mean heading.
    pub fn instrument(&self, method: &str, quantity: Quantity, value: f64) -> f64 {
        match quantity {
            Quantity::MeanFx => self.load_cell(method, "fx") / 100.0 * value.abs(),
            Quantity::MeanFy => self.load_cell(method, "fy") / 100.0 * value.abs(),
            Quantity::MeanForce => self.load_cell(method, "both") / 100.0 * value.abs(),
            Quantity::SdPosition => self.tracking_m,
            Quantity::MeanHeading => self.tracking_deg,
        }
    }

    /// Load-cell percent for a method's force component (DP: the bollard load cells).
    pub fn load_cell(&self, method: &str, component: &str) -> f64 {
        let meas = if Method::is_dp(method) { "dp_bollard" } else { method };
        self.percent
            .iter()
            .filter(|(m, c, _)| m == meas && (c == component || component == "both"))
            .map(|(_, _, v)| *v)
            .fold(0.0, f64::max)
    }
}

fn file_err(path: &Path, e: csv::Error) -> MeasuredError {
    MeasuredError::File {
        file: path.into(),
        message: e.to_string(),
    }
}

/// Heading labels of the data, in degrees (coming from, relative to the bow).
pub fn heading_deg(label: &str) -> Option<f64> {
    match label {
        "head" => Some(0.0),
        "quartering" => Some(45.0),
        "beam" => Some(90.0),
        _ => label.parse().ok(),
    }
}

/// Half the last published digit of a value written as text, as a standard uncertainty
/// (uniform rounding error: half-width / sqrt 3).
fn resolution(text: &str) -> f64 {
    let decimals = text.split_once('.').map_or(0, |(_, d)| d.len()) as i32;
    0.5 * 10f64.powi(-decimals) / 3f64.sqrt()
}

use crate::scenario::Method;
pub use crate::units::DataScale;

/// Read measured items. Numerical-code rows are skipped unless `numerical` is set.
pub fn load(path: &Path, unc: &Uncertainties, scale: DataScale, numerical: bool) -> Result<Vec<Item>, MeasuredError> {
    let text = crate::io::read_input(path).map_err(|e| MeasuredError::Io(path.into(), e))?;
    let mut rdr = csv::Reader::from_reader(text.as_bytes());
    let header = rdr.headers().map_err(|e| file_err(path, e))?.clone();
    let col = |name: &str| header.iter().position(|h| h == name);
    let need = |name: &str| {
        col(name).ok_or_else(|| MeasuredError::File {
            file: path.into(),
            message: format!(
                "no column `{name}`; the long format has method, wind, wave_heading, quantity, value, unit, scale"
            ),
        })
    };
    let (cm, cw, ch, cq, cv, cu, cs) = (
        need("method")?,
        need("wind")?,
        need("wave_heading")?,
        need("quantity")?,
        need("value")?,
        need("unit")?,
        need("scale")?,
    );
    let (c_abs, c_rel, c_table, c_sea) = (col("u_abs"), col("u_rel"), col("source_table"), col("sea"));
    let mut items = Vec::new();
    for (i, rec) in rdr.records().enumerate() {
        let rec = rec.map_err(|e| file_err(path, e))?;
        let line = i + 2;
        let bad = |message: String, fix: &str| MeasuredError::Line {
            file: path.into(),
            line,
            message,
            fix: fix.into(),
        };
        let method = rec[cm].to_string();
        if NUMERICAL_METHODS.contains(&method.as_str()) {
            if !numerical {
                continue;
            }
        } else if !MEASURED_METHODS.contains(&method.as_str()) {
            return Err(bad(
                format!("unknown method `{method}`"),
                "use dp, mooring_s1, mooring_s2 (or numerical_dp, numerical_mooring_s1/s2 for another code's results)",
            ));
        }
        let quantity = Quantity::parse(&rec[cq]).ok_or_else(|| {
            bad(
                format!("unknown quantity `{}`", &rec[cq]),
                "use mean_fx, mean_fy, mean_force, sd_position or mean_heading",
            )
        })?;
        let wave_heading = rec[ch].to_string();
        let heading = heading_deg(&wave_heading).ok_or_else(|| {
            bad(
                format!("unknown wave heading `{wave_heading}`"),
                "use head, quartering, beam or degrees",
            )
        })?;
        let text_value = rec[cv].trim();
        let raw: f64 = text_value
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite())
            .ok_or_else(|| bad(format!("value `{text_value}` is not a finite number"), "give a number"))?;
        let (unit, sc) = (&rec[cu], &rec[cs]);
        let l3 = scale.lambda.powi(3);
        let to_model = match (quantity.is_force(), unit, sc) {
            (true, "N", "model") => 1.0,
            (true, "t", "full") => 1000.0 * scale.g / l3,
            (true, "kN", "full") => 1000.0 / (l3 * scale.density_ratio),
            (false, "m", "model") if quantity == Quantity::SdPosition => 1.0,
            (false, "m", "full") if quantity == Quantity::SdPosition => 1.0 / scale.lambda,
            (false, "deg", "model" | "full") if quantity == Quantity::MeanHeading => 1.0,
            _ => return Err(bad(
                format!("unit `{unit}` at scale `{sc}` for {}", quantity.name()),
                "forces: N model, t full (the paper's tonnes, no density ratio) or kN full; positions: m model or full; headings: deg",
            )),
        };
        let value = raw * to_model;
        let stated = match (
            c_abs.and_then(|c| rec.get(c)).filter(|s| !s.is_empty()),
            c_rel.and_then(|c| rec.get(c)).filter(|s| !s.is_empty()),
        ) {
            (Some(a), _) => Some(
                a.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite() && *v >= 0.0)
                    .ok_or_else(|| {
                        bad(
                            format!("u_abs `{a}` is not a finite number >= 0"),
                            "give a number in the row's unit",
                        )
                    })?
                    * to_model,
            ),
            (None, Some(r)) => Some(
                r.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite() && *v >= 0.0)
                    .ok_or_else(|| bad(format!("u_rel `{r}` is not a finite number >= 0"), "give a fraction"))?
                    * value.abs(),
            ),
            _ => None,
        };
        let instrument = unc.instrument(&method, quantity, value);
        let u_measurement = stated.unwrap_or_else(|| {
            let res = resolution(text_value) * to_model;
            (res * res + instrument * instrument).sqrt()
        });
        // Shared by the instrument's items: the load cells' calibration, the tracking's rotation.
        let shared = stated.is_none() && quantity != Quantity::SdPosition;
        let u_shared = if shared { instrument } else { 0.0 };
        // The floor is absolute at model scale; model-scale campaigns only (DataScale converts
        // the values, the floor is stated where the paper measured).
        let u_facility = unc.facility(quantity);
        let u_measurement = (u_measurement.powi(2) + u_facility.powi(2)).sqrt();
        items.push(Item {
            method,
            wind: rec[cw].to_string(),
            wave_heading,
            heading_deg: heading,
            quantity,
            value,
            u_measurement,
            u_facility,
            u_shared,
            as_published: format!(
                "{text_value} {unit} ({sc} scale{})",
                c_table
                    .and_then(|c| rec.get(c))
                    .map_or(String::new(), |t| format!(", {t}"))
            ),
            line,
            unit: unit.to_string(),
            scale: sc.to_string(),
            to_model,
            single_record: stated.is_none(),
            sea: c_sea.and_then(|c| rec.get(c)).unwrap_or("").trim().to_string(),
        });
    }
    if items.is_empty() {
        return Err(MeasuredError::File {
            file: path.into(),
            message: "no measured items".into(),
        });
    }
    Ok(items)
}

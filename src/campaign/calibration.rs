//! Reading a calibration (`--calibration diagnosis.json`): the `effects` a `dpmc diagnose` named,
//! with their fitted values and the covariance of the fitted parameters, and its `discrepancy`
//! per quantity. A diagnosis written before the covariance was recorded gives each parameter an
//! independent normal in the search scale whose 95% interval is the file's `interval` (the
//! Wald interval, made in that scale). Errors name the file, the key and the fix.

use std::path::Path;

use serde_json::Value;

use super::{invalid, CampaignError};
pub use crate::scenario::calibration::Calibration;
use crate::scenario::calibration::{CalibratedEffect, MetricDiscrepancy};
use crate::scenario::effects::Applied;

/// Read `path`, a `diagnosis.json`.
pub fn load(path: &Path) -> Result<Calibration, CampaignError> {
    let text = crate::io::read_input(path).map_err(|cause| CampaignError::Io {
        file: path.to_path_buf(),
        cause,
    })?;
    let v: Value = serde_json::from_str(&text).map_err(|e| CampaignError::Syntax {
        file: path.to_path_buf(),
        message: format!("not JSON ({e}); give the diagnosis.json that `dpmc diagnose` wrote"),
    })?;
    let Some(list) = v.get("effects").and_then(Value::as_array) else {
        return Err(invalid(
            path,
            "effects",
            "missing: this is not a diagnosis",
            "give the diagnosis.json that `dpmc diagnose` wrote",
        ));
    };
    let effects = list
        .iter()
        .enumerate()
        .map(|(i, e)| effect(path, i, e))
        .collect::<Result<Vec<_>, _>>()?;
    let discrepancy = v
        .get("discrepancy")
        .and_then(Value::as_array)
        .map(|d| {
            d.iter()
                .filter_map(|r| {
                    Some(MetricDiscrepancy {
                        metric: r.get("metric")?.as_str()?.to_string(),
                        sd_full_scale: r.get("sd_full_scale")?.as_f64()?,
                        force: r.get("unit")?.as_str()? == "N",
                    })
                })
                .collect()
        })
        .unwrap_or_default();
    Ok(Calibration {
        source: path.display().to_string(),
        effects,
        discrepancy,
    })
}

/// One named effect: `effects[i]` with `name`, `parameters`, and `free` + `covariance` or
/// `interval`.
fn effect(path: &Path, i: usize, e: &Value) -> Result<CalibratedEffect, CampaignError> {
    let key = |k: &str| format!("effects[{i}].{k}");
    let fix = "give a diagnosis.json as `dpmc diagnose` wrote it";
    let name = e
        .get("name")
        .and_then(Value::as_str)
        .ok_or_else(|| invalid(path, &key("name"), "missing", fix))?;
    let params = e
        .get("parameters")
        .and_then(Value::as_object)
        .ok_or_else(|| invalid(path, &key("parameters"), "missing", fix))?;
    let values: Vec<(&str, f64)> = params
        .iter()
        .map(|(k, v)| {
            v.as_f64()
                .map(|x| (k.as_str(), x))
                .ok_or_else(|| invalid(path, &key("parameters"), format!("`{k}` is not a number"), fix))
        })
        .collect::<Result<_, _>>()?;
    let point = Applied::new(name, &values).map_err(|err| invalid(path, &key("parameters"), err.to_string(), fix))?;
    let lib = point.effect();
    let interval = e.get("interval").and_then(Value::as_object);
    let free: Vec<String> = match e.get("free").and_then(Value::as_array) {
        Some(f) => f.iter().filter_map(|x| x.as_str().map(String::from)).collect(),
        None => interval.map(|m| m.keys().cloned().collect()).unwrap_or_default(),
    };
    for p in &free {
        if !lib.params.iter().any(|q| q.name == p) {
            return Err(invalid(
                path,
                &key("free"),
                format!("`{name}` has no parameter `{p}`"),
                fix,
            ));
        }
    }
    let k = free.len();
    let covariance = match e.get("covariance").and_then(Value::as_array).filter(|c| !c.is_empty()) {
        Some(rows) => {
            let m: Vec<Vec<f64>> = rows
                .iter()
                .map(|r| {
                    r.as_array()
                        .map(|r| r.iter().filter_map(Value::as_f64).collect())
                        .unwrap_or_default()
                })
                .collect();
            if m.len() != k || m.iter().any(|r| r.len() != k) || m.iter().flatten().any(|x| !x.is_finite()) {
                return Err(invalid(
                    path,
                    &key("covariance"),
                    format!("must be a {k} x {k} matrix of numbers (one row per `free` parameter)"),
                    fix,
                ));
            }
            if (0..k).any(|j| m[j][j] < 0.0) {
                return Err(invalid(path, &key("covariance"), "has a negative variance", fix));
            }
            m
        }
        None => from_intervals(path, &key("interval"), &point, &free, interval)?,
    };
    Ok(CalibratedEffect {
        point,
        free,
        covariance,
    })
}

/// A diagonal covariance in the search scale from 95% intervals: sd = (t(hi) - t(lo)) / (2 x 1.96).
fn from_intervals(
    path: &Path,
    key: &str,
    point: &Applied,
    free: &[String],
    interval: Option<&serde_json::Map<String, Value>>,
) -> Result<Vec<Vec<f64>>, CampaignError> {
    let lib = point.effect();
    let k = free.len();
    let mut c = vec![vec![0.0; k]; k];
    for (j, name) in free.iter().enumerate() {
        let iv = interval
            .and_then(|m| m.get(name))
            .and_then(Value::as_array)
            .map(|a| a.iter().filter_map(Value::as_f64).collect::<Vec<f64>>())
            .filter(|a| a.len() == 2 && a[0] <= a[1])
            .ok_or_else(|| {
                invalid(
                    path,
                    key,
                    format!("no [low, high] interval for `{name}` and no `covariance`"),
                    "rerun `dpmc diagnose` (it writes the covariance), or give the interval",
                )
            })?;
        let p = lib.params.iter().find(|q| q.name == name).expect("checked above");
        let sd = p.unit_width([iv[0], iv[1]]) / (2.0 * 1.96);
        c[j][j] = sd * sd;
    }
    Ok(c)
}

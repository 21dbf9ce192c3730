//! Outputs: `realisations.csv` (one row per realisation), `summary.csv` (one row per condition),
//! and `manifest.toml`. Column names are stable: scripts depend on them. Forces are in the sign
//! convention of the paper's tables (the environmental load the system counters, body axes) and
//! in the campaign's units; model-scale campaigns also get full-scale columns (`*_fs_*`).

use std::io::Write;
use std::path::Path;

use crate::campaign::{Campaign, ConditionLabels};
use crate::matrix::Realisation;
use crate::model::sim::Outcome;
use crate::stats::{gumbel_mpm_p90, mean_ci95};

/// Label columns that lead every row.
pub const LABEL_COLUMNS: [&str; 5] = ["method", "wave_heading_deg", "environment", "wind", "gain_set"];

/// Per-realisation statistics, in column order.
pub const OUTCOME_COLUMNS: [&str; 24] = [
    "mean_fx_n",
    "mean_fy_n",
    "mean_mz_nm",
    "sd_fx_n",
    "sd_fy_n",
    "sd_mz_nm",
    "mean_fx_delivered_n",
    "mean_fy_delivered_n",
    "mean_mz_delivered_nm",
    "max_force_n",
    "mean_x_m",
    "mean_y_m",
    "sd_x_m",
    "sd_y_m",
    "sd_position_m",
    "radius_max_m",
    "sd_heading_deg",
    "max_heading_deg",
    "max_thrust_utilisation",
    "hs_components_m",
    "hs_record_m",
    "mean_force_n",
    "radius_max_fs_m",
    "mean_force_fs_kn",
];

/// The values of an outcome in `OUTCOME_COLUMNS` order (the last two are full-scale copies).
pub fn outcome_values(o: &Outcome, campaign: &Campaign) -> [f64; 24] {
    let fs = &campaign.to_full_scale;
    let mean_force = o.mean_force[0].hypot(o.mean_force[1]);
    [
        o.mean_force[0],
        o.mean_force[1],
        o.mean_force[2],
        o.sd_force[0],
        o.sd_force[1],
        o.sd_force[2],
        o.mean_delivered[0],
        o.mean_delivered[1],
        o.mean_delivered[2],
        o.max_force,
        o.mean_position[0],
        o.mean_position[1],
        o.sd_position_xy[0],
        o.sd_position_xy[1],
        o.sd_position,
        o.radius_max,
        o.sd_heading_deg,
        o.max_heading_deg,
        o.max_thrust_utilisation,
        o.hs_components,
        o.hs_record,
        mean_force,
        fs.length(o.radius_max),
        fs.force(mean_force) / 1000.0,
    ]
}

/// Rebuild an outcome from its stored values (for resuming an interrupted run).
pub fn outcome_from_values(v: &[f64]) -> Outcome {
    Outcome {
        mean_force: [v[0], v[1], v[2]],
        sd_force: [v[3], v[4], v[5]],
        mean_delivered: [v[6], v[7], v[8]],
        max_force: v[9],
        mean_position: [v[10], v[11]],
        sd_position_xy: [v[12], v[13]],
        sd_position: v[14],
        radius_max: v[15],
        sd_heading_deg: v[16],
        max_heading_deg: v[17],
        max_thrust_utilisation: v[18],
        hs_components: v[19],
        hs_record: v[20],
    }
}

fn label_fields(l: &ConditionLabels) -> Vec<String> {
    vec![
        l.method.clone(),
        format!("{}", l.wave_heading_deg),
        l.environment.clone(),
        l.wind.clone(),
        l.gain_set.clone(),
    ]
}

pub fn realisation_header() -> Vec<String> {
    let mut h = vec!["index".to_string(), "seed".to_string()];
    h.extend(LABEL_COLUMNS.iter().map(|s| s.to_string()));
    h.extend(OUTCOME_COLUMNS.iter().map(|s| s.to_string()));
    h
}

pub fn realisation_record(campaign: &Campaign, r: &Realisation, o: &Outcome) -> Vec<String> {
    let mut rec = vec![r.index.to_string(), r.seed.to_string()];
    rec.extend(label_fields(&campaign.conditions[r.condition].labels));
    rec.extend(outcome_values(o, campaign).iter().map(|v| v.to_string()));
    rec
}

/// Write a file atomically: to `<path>.tmp`, then rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = path.with_extension("tmp");
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(tmp, path)
}

pub fn realisations_csv(campaign: &Campaign, rows: &[(Realisation, Outcome)]) -> anyhow::Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(realisation_header())?;
    for (r, o) in rows {
        w.write_record(realisation_record(campaign, r, o))?;
    }
    Ok(w.into_inner()?)
}

/// Summary statistics: (column stem, value of one realisation).
type Metric = (&'static str, fn(&[f64; 24]) -> f64);
const SUMMARY_METRICS: [Metric; 14] = [
    ("mean_fx_n", |v| v[0]),
    ("mean_fy_n", |v| v[1]),
    ("mean_mz_nm", |v| v[2]),
    ("mean_force_n", |v| v[21]),
    ("sd_fx_n", |v| v[3]),
    ("sd_fy_n", |v| v[4]),
    ("mean_fx_delivered_n", |v| v[6]),
    ("mean_fy_delivered_n", |v| v[7]),
    ("mean_mz_delivered_nm", |v| v[8]),
    ("max_force_mean_n", |v| v[9]),
    ("sd_position_m", |v| v[14]),
    ("sd_heading_deg", |v| v[16]),
    ("max_thrust_utilisation_mean", |v| v[18]),
    ("hs_record_mean_m", |v| v[20]),
];

/// One row per condition, in matrix order.
pub fn summary_csv(campaign: &Campaign, rows: &[(Realisation, Outcome)]) -> anyhow::Result<Vec<u8>> {
    let model_scale = campaign.to_full_scale != crate::units::Froude::IDENTITY;
    let mut header: Vec<String> = LABEL_COLUMNS.iter().map(|s| s.to_string()).collect();
    header.push("seeds".into());
    for (name, _) in SUMMARY_METRICS {
        header.push(name.into());
        header.push(format!("{name}_ci95"));
    }
    for name in [
        "radius_max_mean_m",
        "radius_max_mean_m_ci95",
        "radius_max_mpm_m",
        "radius_max_p90_m",
        "radius_max_max_m",
    ] {
        header.push(name.into());
    }
    if model_scale {
        for name in [
            "mean_force_fs_kn",
            "mean_force_fs_kn_ci95",
            "sd_position_fs_m",
            "radius_max_mean_fs_m",
            "radius_max_p90_fs_m",
        ] {
            header.push(name.into());
        }
    }
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(&header)?;
    let fs = campaign.to_full_scale;
    for (ci, cond) in campaign.conditions.iter().enumerate() {
        let vals: Vec<[f64; 24]> = rows
            .iter()
            .filter(|(r, _)| r.condition == ci)
            .map(|(_, o)| outcome_values(o, campaign))
            .collect();
        if vals.is_empty() {
            continue;
        }
        let mut rec = label_fields(&cond.labels);
        rec.push(vals.len().to_string());
        let column = |f: fn(&[f64; 24]) -> f64| vals.iter().map(f).collect::<Vec<f64>>();
        for (_, f) in SUMMARY_METRICS {
            let (m, h) = mean_ci95(&column(f));
            rec.push(m.to_string());
            rec.push(h.to_string());
        }
        let radius = column(|v| v[15]);
        let (rm, rh) = mean_ci95(&radius);
        let (mpm, p90) = gumbel_mpm_p90(&radius);
        let rmax = radius.iter().cloned().fold(f64::MIN, f64::max);
        rec.extend([rm, rh, mpm, p90, rmax].iter().map(|v| v.to_string()));
        if model_scale {
            let (fm, fh) = mean_ci95(&column(|v| v[21]));
            let (sp, _) = mean_ci95(&column(|v| v[14]));
            rec.extend(
                [
                    fs.force(fm) / 1000.0,
                    fs.force(fh) / 1000.0,
                    fs.length(sp),
                    fs.length(rm),
                    fs.length(p90),
                ]
                .iter()
                .map(|v| v.to_string()),
            );
        }
        w.write_record(&rec)?;
    }
    Ok(w.into_inner()?)
}

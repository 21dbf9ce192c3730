//! Vessel files: read, validate, and convert to the campaign's scale.

use std::f64::consts::PI;
use std::path::Path;
use std::sync::Arc;

use super::schema::{CampaignFile, GainSpec, MooringSpec, ObserverSpec, Scale, VesselFile};
use super::{invalid, losses, positive, read_toml, CampaignError};
use crate::hydro::{Hydro, WamitDatabase};
use crate::model::allocation::{Allocator, KeepOut};
use crate::model::environment::{CurrentDrag, WindCoefficients, WindTable};
use crate::model::observer::{lf_noise_for_wave_leakage, AxisTuning};
use crate::model::thrusters::{power_limited_thrust, Thruster};
use crate::model::{DpSystem, Gains, Holding, Vessel};
use crate::units::Froude;

/// Kinematic viscosity of fresh water at 15 C and sea water at 15 C (ITTC 7.5-02-01-03) (m^2/s).
const NU_FRESH: f64 = 1.1386e-6;
const NU_SALT: f64 = 1.1892e-6;

/// Conversion from the vessel file's scale to the campaign's.
fn conversion(v: &VesselFile, spec: &CampaignFile, rho_campaign: f64) -> Froude {
    let lambda = spec.campaign.lambda;
    let length = match (v.scale, spec.campaign.scale) {
        (Scale::Model, Scale::Full) => lambda,
        (Scale::Full, Scale::Model) => 1.0 / lambda,
        _ => 1.0,
    };
    Froude {
        length,
        density: rho_campaign / v.rho_water,
    }
}

/// The vessel, its file's text, the parsed file, and the data files it read (the WAMIT run).
pub(super) type Loaded = (Vessel, String, VesselFile, Vec<std::path::PathBuf>);

pub(super) fn load(path: &Path, spec: &CampaignFile, rho: f64) -> Result<Loaded, CampaignError> {
    let (v, text): (VesselFile, String) = read_toml(path)?;
    positive(path, "rho_water", v.rho_water)?;
    let f = conversion(&v, spec, rho);
    let lcg = v.mass.lcg_from_ap_m;
    let x_rel = |x: f64| f.length(x - lcg);
    let mass = f.mass(positive(path, "mass.mass_kg", v.mass.mass_kg)?);
    let inertia_z = mass * f.length(positive(path, "mass.k_zz_m", v.mass.k_zz_m)?).powi(2);
    for (key, val) in [
        ("hull.length_waterline_m", v.hull.length_waterline_m),
        ("hull.length_overall_m", v.hull.length_overall_m),
        ("hull.beam_m", v.hull.beam_m),
        ("hull.draft_m", v.hull.draft_m),
        ("hull.wetted_surface_m2", v.hull.wetted_surface_m2),
        ("hydro.database_length_m", v.hydro.database_length_m),
        ("hydro.wamit_ulen_m", v.hydro.wamit_ulen_m),
    ] {
        positive(path, key, val)?;
    }
    let db = load_database(path, &v.hydro)?;
    let data_files = db.files.clone();
    let hydro = Hydro::new(
        db,
        v.hydro.database_length_m,
        f.length(v.hull.length_waterline_m),
        if v.hydro.capytaine.is_some() {
            1.0
        } else {
            v.hydro.wamit_ulen_m
        },
        rho,
        spec.campaign.g,
        [x_rel(v.hydro.database_origin_from_ap_m), 0.0, 0.0],
    );
    let added_mass = hydro.added_mass_3dof(v.hydro.added_mass).ok_or_else(|| {
        invalid(
            path,
            "hydro.added_mass",
            format!("the WAMIT .1 file has no {:?} rows", v.hydro.added_mass),
            "choose the other of \"zero_frequency\" / \"infinite_frequency\", or rerun WAMIT with PER = 0 and -1",
        )
    })?;
    let diag = [
        added_mass[0][0] + mass,
        added_mass[1][1] + mass,
        added_mass[2][2] + inertia_z,
    ];
    let mut linear_damping = [0.0; 3];
    for k in 0..3 {
        let tc = positive(
            path,
            &format!("hydro.damping_time_constants_s[{k}]"),
            v.hydro.damping_time_constants_s[k],
        )?;
        linear_damping[k] = diag[k] / f.time(tc);
    }
    let mut drift_scale = [1.0; 3];
    for (k, d) in v.hydro.drift_scale.unwrap_or([1.0; 3]).iter().enumerate() {
        drift_scale[k] = positive(path, &format!("hydro.drift_scale[{k}]"), *d)?;
    }
    let ts = &v.thrusters;
    for (key, val) in [
        ("thrusters.diameter_m", ts.diameter_m),
        ("thrusters.max_thrust_n", ts.max_thrust_n),
        ("thrusters.rpm_time_constant_s", ts.rpm_time_constant_s),
        ("thrusters.azimuth_rate_deg_per_s", ts.azimuth_rate_deg_per_s),
    ] {
        positive(path, key, val)?;
    }
    if v.thruster_list.is_empty() {
        return Err(invalid(
            path,
            "thruster",
            "no [[thruster]] tables",
            "add one [[thruster]] per unit with id, x_from_ap_m, y_m, bollard_k",
        ));
    }
    let mut thrusters = Vec::new();
    for (i, t) in v.thruster_list.iter().enumerate() {
        positive(path, &format!("thruster[{i}].bollard_k"), t.bollard_k)?;
        check_thruster(path, &v, i)?;
        thrusters.push(Thruster {
            x: x_rel(t.x_from_ap_m),
            y: f.length(t.y_m),
            // T = k n^2 with n ~ L^-0.5: k ~ force L = L^4 rho.
            bollard_k: f.scale(t.bollard_k, 4.0, 1.0),
            max_thrust: f.force(ts.max_thrust_n),
            rated_thrust: f.force(ts.max_thrust_n),
            diameter: f.length(ts.diameter_m),
            rpm_time_constant: f.time(ts.rpm_time_constant_s),
            azimuth_rate: ts.azimuth_rate_deg_per_s.to_radians() / f.time(1.0),
        });
    }
    let w = &v.wind;
    let redundancy_groups = redundancy_groups(path, &v)?;
    limit_by_power(path, &v, &redundancy_groups, &mut thrusters)?;
    let vessel = Vessel {
        name: v.name.clone(),
        redundancy_groups,
        mass,
        inertia_z,
        added_mass,
        linear_damping,
        measurement_point: [
            x_rel(v.measurement_point.x_from_ap_m),
            f.length(v.measurement_point.y_m),
            f.length(v.measurement_point.z_m),
        ],
        wind: WindCoefficients {
            frontal_area: f.area(positive(path, "wind.frontal_area_m2", w.frontal_area_m2)?),
            lateral_area: f.area(positive(path, "wind.lateral_area_m2", w.lateral_area_m2)?),
            length_overall: f.length(v.hull.length_overall_m),
            lateral_centroid: x_rel(w.lateral_centroid_from_ap_m),
            cd_transverse: positive(path, "wind.cd_transverse", w.cd_transverse)?,
            cd_longitudinal_bow: w.cd_longitudinal_bow,
            cd_longitudinal_stern: w.cd_longitudinal_stern,
            delta: w.delta,
            table: wind_table(w.table.as_ref(), path)?,
        },
        rho_air: spec.campaign.rho_air,
        current_drag: CurrentDrag {
            rho,
            viscosity: match spec.campaign.scale {
                Scale::Model => NU_FRESH,
                Scale::Full => NU_SALT,
            },
            length: f.length(v.hull.length_waterline_m),
            draft: f.length(v.hull.draft_m),
            wetted_surface: f.area(v.hull.wetted_surface_m2),
            form_factor: v.current_drag.form_factor,
            cross_flow_cd: v.current_drag.cross_flow_cd,
        },
        thrusters,
        hydro: Arc::new(hydro),
        drift_scale,
    };
    Ok((vessel, text, v, data_files))
}

/// Validate a wind coefficient table: equal lengths, 2 to 37 ascending angles in [0, 180] deg.
/// The hydrodynamic database the vessel file names: a WAMIT folder (`hydro.wamit_dir`) or a
/// Capytaine NetCDF dataset (`hydro.capytaine`, drift optionally from `hydro.capytaine_drift`).
fn load_database(path: &Path, h: &super::schema::HydroSpec) -> Result<WamitDatabase, CampaignError> {
    let near = |p: &str| path.parent().unwrap_or(Path::new(".")).join(p);
    let wamit = |key: &str, cause| CampaignError::Wamit {
        file: path.to_path_buf(),
        key: key.into(),
        cause,
    };
    match (&h.wamit_dir, &h.capytaine) {
        (Some(dir), None) => {
            if h.capytaine_drift.is_some() {
                return Err(invalid(
                    path,
                    "hydro.capytaine_drift",
                    "names a drift file for a Capytaine dataset, but the database is the WAMIT folder `hydro.wamit_dir`",
                    "remove `hydro.capytaine_drift` (WAMIT's drift is read from its .9 or .8 file)",
                ));
            }
            WamitDatabase::load(&near(dir), h.wamit_stem.as_deref()).map_err(|c| wamit("hydro.wamit_dir", c))
        }
        (None, Some(nc)) => {
            let drift = h.capytaine_drift.as_deref().map(near);
            let key = if drift.is_some() {
                "hydro.capytaine or hydro.capytaine_drift"
            } else {
                "hydro.capytaine"
            };
            crate::hydro::capytaine::load(&near(nc), drift.as_deref()).map_err(|c| wamit(key, c))
        }
        (w, _) => Err(invalid(
            path,
            "hydro",
            if w.is_some() {
                "names both `wamit_dir` and `capytaine`"
            } else {
                "names no hydrodynamic database"
            },
            "give exactly one of `hydro.wamit_dir = \"<WAMIT output folder>\"` or `hydro.capytaine = \"<dataset>.nc\"`",
        )),
    }
}

fn wind_table(t: Option<&super::schema::WindTableSpec>, path: &Path) -> Result<Option<WindTable>, CampaignError> {
    let Some(t) = t else { return Ok(None) };
    let n = t.angle_deg.len();
    if !(2..=37).contains(&n) || t.cx.len() != n || t.cy.len() != n || t.cn.len() != n {
        return Err(invalid(
            path,
            "wind.table",
            format!(
                "angle_deg has {n} entries, cx {}, cy {}, cn {}",
                t.cx.len(),
                t.cy.len(),
                t.cn.len()
            ),
            "give 2 to 37 angles and one cx, cy, cn per angle",
        ));
    }
    if t.angle_deg.windows(2).any(|w| w[1] <= w[0]) || t.angle_deg[0] < 0.0 || t.angle_deg[n - 1] > 180.0 {
        return Err(invalid(
            path,
            "wind.table.angle_deg",
            "angles must ascend within 0..180 deg",
            "list angles from the bow (0) to the stern (180), starboard side",
        ));
    }
    Ok(Some(WindTable {
        angle: t.angle_deg.iter().map(|a| a.to_radians()).collect(),
        cx: t.cx.clone(),
        cy: t.cy.clone(),
        cn: t.cn.clone(),
    }))
}

/// A gain set from the campaign's `[gains]` or the vessel's, converted to the campaign scale
/// (P: L^2 rho, D: L^2.5 rho, I: L^1.5 rho; yaw x L^2 more, per rad).
fn gains(g: &GainSpec, f: &Froude) -> Gains {
    let per_rad = 180.0 / PI;
    Gains {
        p: [
            f.scale(g.p_surge_n_per_m, 2.0, 1.0),
            f.scale(g.p_sway_n_per_m, 2.0, 1.0),
            f.scale(g.p_yaw_nm_per_deg * per_rad, 4.0, 1.0),
        ],
        d: [
            f.scale(g.d_surge_ns_per_m, 2.5, 1.0),
            f.scale(g.d_sway_ns_per_m, 2.5, 1.0),
            f.scale(g.d_yaw_nms_per_deg * per_rad, 4.5, 1.0),
        ],
        i: [
            f.scale(g.i_surge_n_per_ms, 1.5, 1.0),
            f.scale(g.i_sway_n_per_ms, 1.5, 1.0),
            f.scale(g.i_yaw_nm_per_degs * per_rad, 3.5, 1.0),
        ],
    }
}

fn campaign_rho(spec: &CampaignFile) -> f64 {
    match spec.campaign.scale {
        Scale::Model => spec.campaign.rho_water_model,
        Scale::Full => spec.campaign.rho_water_full,
    }
}

/// The most the thrusters can give per axis (N, N, N m): every thruster at full thrust along the
/// axis, or at its full lever arm about the CG for yaw (the anti-windup bound of the integral).
fn integral_limit(thrusters: &[Thruster]) -> [f64; 3] {
    let sum = |f: &dyn Fn(&Thruster) -> f64| thrusters.iter().map(f).sum::<f64>();
    let translation = sum(&|t| t.max_thrust);
    [translation, translation, sum(&|t| t.max_thrust * t.x.hypot(t.y))]
}

/// Gains from closed-loop targets (`TuningSpec`), at the campaign's scale: for each axis,
/// M = M_RB + A(0) (the vessel's mass matrix diagonal), w_n = 2 pi / T_n, P = M w_n^2,
/// D = 2 zeta w_n M - D_lin (the vessel's own linear damping counted; quadratic drag is not, so
/// the loop is damped a little more than zeta at speed), I = P / T_i.
fn tuned_gains(
    t: &super::schema::TuningSpec,
    vessel: &Vessel,
    f: &Froude,
    path: &Path,
    name: &str,
) -> Result<Gains, CampaignError> {
    let m = vessel.mass_matrix();
    let (mut p, mut d, mut i) = ([0.0; 3], [0.0; 3], [0.0; 3]);
    for k in 0..3 {
        let key = |what: &str| format!("tuning.{name}.{what}[{k}]");
        // Periods are times: T ~ L^0.5 (Froude).
        let period = f.scale(
            positive(path, &key("natural_period_s"), t.natural_period_s[k])?,
            0.5,
            0.0,
        );
        let zeta = positive(path, &key("damping_ratio"), t.damping_ratio[k])?;
        let w = 2.0 * PI / period;
        p[k] = m[k][k] * w * w;
        d[k] = 2.0 * zeta * w * m[k][k] - vessel.linear_damping[k];
        if d[k] <= 0.0 {
            return Err(invalid(
                path,
                &key("damping_ratio"),
                format!(
                    "asks for less damping than the vessel's own linear damping gives ({:.3})",
                    vessel.linear_damping[k] / (2.0 * w * m[k][k])
                ),
                "raise the damping ratio or the natural period",
            ));
        }
        if let Some(ti) = t.integral_time_s {
            i[k] = p[k] / f.scale(positive(path, &key("integral_time_s"), ti[k])?, 0.5, 0.0);
        }
    }
    Ok(Gains { p, d, i })
}

/// The DP system of gain set `gain_set` for an environment with wave peak frequency `peak`.
pub(super) fn dp_system(
    vessel: &Vessel,
    v: &VesselFile,
    vessel_path: &Path,
    spec: &CampaignFile,
    campaign_path: &Path,
    gain_set: &str,
    peak: Option<f64>,
) -> Result<DpSystem, CampaignError> {
    let f = conversion(v, spec, campaign_rho(spec));
    let explicit = spec.gains.get(gain_set).or_else(|| v.gains.get(gain_set));
    let gains = match (explicit, v.tuning.get(gain_set)) {
        (Some(g), _) => gains(g, &f),
        (None, Some(t)) => tuned_gains(t, vessel, &f, vessel_path, gain_set)?,
        (None, None) => {
            let known: Vec<&String> = spec.gains.keys().chain(v.gains.keys()).chain(v.tuning.keys()).collect();
            return Err(invalid(
                campaign_path,
                "gain_sets",
                format!(
                    "no gain set `{gain_set}` in the campaign's [gains] or in {} ([gains] or [tuning])",
                    vessel_path.display()
                ),
                format!("use one of {known:?} or add [gains.{gain_set}] or [tuning.{gain_set}]"),
            ));
        }
    };
    let o = &v.observer;
    // Calm water: 0.65 rad/s full scale (a typical wave peak), at the campaign's scale.
    let calm_hf_omega = 0.65 * spec.campaign.to_full_scale().length.sqrt();
    let hf_omega = spec.dp.observer_hf_omega.or(peak).unwrap_or(calm_hf_omega);
    let m = vessel.mass_matrix();
    let leakage = wave_leakage(o, vessel_path)?;
    let observer = std::array::from_fn(|k| {
        // m s^-1.5 ~ L^0.25, m s^-2.5 ~ L^-0.25; yaw (rad) one power of L less.
        let (noise_pow, meas_pow) = if k == 2 { (-0.75, 0.0) } else { (0.25, 1.0) };
        let tuning = AxisTuning {
            mass: m[k][k],
            hf_omega,
            hf_damping: o.hf_damping,
            lf_noise: 0.0,
            hf_noise: f.scale(o.hf_noise[k], noise_pow, 0.0),
            measurement_noise: f.scale(o.measurement_noise[k], meas_pow, 0.0),
            bias_noise: f.scale(o.bias_noise[k], noise_pow - 0.5, 0.0),
            bias: spec.dp.observer_bias.unwrap_or(true),
        };
        let lf_noise = match (o.lf_noise, leakage) {
            (Some(lf), _) => f.scale(lf[k], noise_pow, 0.0),
            (None, leakage) => lf_noise_for_wave_leakage(&tuning, spec.time.dt_s, leakage),
        };
        AxisTuning { lf_noise, ..tuning }
    });
    let keepouts = if spec.dp.keepout {
        let ko = v.keepout.as_ref().ok_or_else(|| {
            invalid(
                campaign_path,
                "dp.keepout",
                format!("{} defines no [keepout]", vessel_path.display()),
                "add [keepout] groups to the vessel file or set keepout = false",
            )
        })?;
        let mut groups = Vec::new();
        for (gi, grp) in ko.groups.iter().enumerate() {
            let mut idx = Vec::new();
            for id in grp {
                let i = v.thruster_list.iter().position(|t| t.id == *id).ok_or_else(|| {
                    invalid(
                        vessel_path,
                        &format!("keepout.groups[{gi}]"),
                        format!("no thruster with id {id}"),
                        "use the ids of the [[thruster]] tables",
                    )
                })?;
                idx.push(i);
            }
            groups.push(idx);
        }
        KeepOut::for_groups(&vessel.thrusters, &groups, ko.half_width_deg.to_radians())
    } else {
        Vec::new()
    };
    let mut dp = DpSystem {
        gains,
        wind_feedforward: spec.dp.wind_feedforward,
        ideal_observer: spec.dp.observer == super::schema::ObserverKind::Ideal,
        observer,
        allocator: Allocator::new(&vessel.thrusters, keepouts),
        slew_policy: spec.dp.slew_policy,
        losses: losses(&spec.dp.losses, vessel, campaign_path)?,
        integral_limit: integral_limit(&vessel.thrusters),
        ..Default::default()
    };
    if spec.dp.controller.is_none() && explicit.is_some_and(|g| !g.controller.is_empty()) {
        return Err(invalid(
            campaign_path,
            &format!("gains.{gain_set}.controller"),
            "controller parameters without a controller",
            "name the controller in [dp] controller = { library = \"...\" } or drop the table",
        ));
    }
    if let Some(c) = &spec.dp.controller {
        let parameters = explicit.map_or_else(Vec::new, |g| {
            g.controller.iter().map(|(k, v)| (k.clone(), *v)).collect()
        });
        dp.controller = Some(super::controller::external(
            c,
            campaign_path,
            &dp,
            vessel,
            parameters,
            spec.time.dt_s,
        )?);
    }
    Ok(dp)
}

/// Mooring springs converted to the campaign scale (N/m: L^2 rho; N m/rad: L^4 rho).
pub(super) fn mooring_stiffness(
    m: &MooringSpec,
    path: &Path,
    v: &VesselFile,
    spec: &CampaignFile,
) -> Result<Holding, CampaignError> {
    let f = conversion(v, spec, campaign_rho(spec));
    positive(path, "mooring.surge_n_per_m", m.surge_n_per_m)?;
    positive(path, "mooring.sway_n_per_m", m.sway_n_per_m)?;
    positive(path, "mooring.yaw_nm_per_deg", m.yaw_nm_per_deg)?;
    Ok(Holding::Mooring {
        stiffness: [
            f.scale(m.surge_n_per_m, 2.0, 1.0),
            f.scale(m.sway_n_per_m, 2.0, 1.0),
            f.scale(m.yaw_nm_per_deg * 180.0 / PI, 4.0, 1.0),
        ],
    })
}

/// The observer's wave-leakage bound: `[observer] wave_leakage` (default 0.1), refused beside an
/// explicit `lf_noise` (the two would disagree) or outside (0, 1).
fn wave_leakage(o: &ObserverSpec, vessel_path: &Path) -> Result<f64, CampaignError> {
    match (o.lf_noise, o.wave_leakage) {
        (Some(_), Some(_)) => Err(invalid(
            vessel_path,
            "observer.wave_leakage",
            "both lf_noise and wave_leakage are set",
            "remove lf_noise to tune by the wave-filtering rule, or wave_leakage to keep lf_noise",
        )),
        (_, Some(l)) if !(l > 0.0 && l < 1.0) => Err(invalid(
            vessel_path,
            "observer.wave_leakage",
            format!("{l} is not an amplitude ratio in (0, 1)"),
            "use e.g. 0.1 (the LF estimate passes 10% of wave-frequency motion at the peak)",
        )),
        (_, l) => Ok(l.unwrap_or(DEFAULT_WAVE_LEAKAGE)),
    }
}

/// Default bound of the wave-filtering rule: 10% of wave-frequency motion at the peak.
pub const DEFAULT_WAVE_LEAKAGE: f64 = 0.1;

/// The `[[redundancy_group]]`s as (name, 0-based thruster indices): each names thrusters the
/// file has, at least one, and no thruster is in two groups.
fn redundancy_groups(path: &Path, v: &VesselFile) -> Result<Vec<(String, Vec<usize>)>, CampaignError> {
    let mut owner: Vec<Option<usize>> = vec![None; v.thruster_list.len()];
    let mut out = Vec::new();
    for (g, spec) in v.redundancy_groups.iter().enumerate() {
        let key = format!("redundancy_group[{g}].thrusters");
        if spec.thrusters.is_empty() {
            return Err(invalid(
                path,
                &key,
                "is empty",
                "list the ids of the thrusters the group feeds",
            ));
        }
        let mut idx = Vec::new();
        for id in &spec.thrusters {
            let Some(i) = v.thruster_list.iter().position(|t| t.id == *id) else {
                return Err(invalid(
                    path,
                    &key,
                    format!("names thruster id {id}, which no [[thruster]] has"),
                    "use the ids of the file's [[thruster]] tables",
                ));
            };
            if let Some(other) = owner[i] {
                return Err(invalid(
                    path,
                    &key,
                    format!("thruster id {id} is also in redundancy_group[{other}]"),
                    "put each thruster in one group (the one whose switchboard feeds it)",
                ));
            }
            owner[i] = Some(g);
            idx.push(i);
        }
        out.push((spec.name.clone(), idx));
    }
    Ok(out)
}

/// Cap the thrust of each thruster whose `[[redundancy_group]]` states an `available_power_w`
/// below its thrusters' rated power ([`power_limited_thrust`]; every thruster is rated
/// `thrusters.rated_power_w` at its rated thrust). Both are at the file's scale, so their ratio,
/// all that the cap uses, is the same at any scale.
fn limit_by_power(
    path: &Path,
    v: &VesselFile,
    groups: &[(String, Vec<usize>)],
    thrusters: &mut [Thruster],
) -> Result<(), CampaignError> {
    for (g, (spec, (_, members))) in v.redundancy_groups.iter().zip(groups).enumerate() {
        let Some(available) = spec.available_power_w else {
            continue;
        };
        let available = positive(path, &format!("redundancy_group[{g}].available_power_w"), available)?;
        let Some(rated) = v.thrusters.rated_power_w else {
            return Err(invalid(
                path,
                "thrusters.rated_power_w",
                format!("is missing, and redundancy_group[{g}] states its available_power_w"),
                "give the thrusters' shaft power at max_thrust_n (W, at the file's scale), or drop available_power_w",
            ));
        };
        let rated = positive(path, "thrusters.rated_power_w", rated)?;
        let rated_sum = rated * members.len() as f64;
        for &i in members {
            thrusters[i].max_thrust = power_limited_thrust(thrusters[i].rated_thrust, available, rated_sum);
        }
    }
    Ok(())
}

/// Thruster `i` of the vessel file `v` (at `path`) has its own id and sits on the hull: within
/// the overall length from the aft perpendicular (a tenth of it either side for overhangs) and
/// within the half-beam.
fn check_thruster(path: &Path, v: &VesselFile, i: usize) -> Result<(), CampaignError> {
    let t = &v.thruster_list[i];
    if let Some(j) = v.thruster_list[..i].iter().position(|o| o.id == t.id) {
        return Err(invalid(
            path,
            &format!("thruster[{i}].id"),
            format!("id {} is also thruster[{j}]'s", t.id),
            "give every [[thruster]] its own id (failures, groups and results name them by it)",
        ));
    }
    // On the hull: within its overall length from the aft perpendicular (with a tenth of it
    // either side for overhangs) and within its half-beam.
    let (loa, half_beam) = (v.hull.length_overall_m, 0.5 * v.hull.beam_m);
    if t.y_m.abs() > half_beam {
        return Err(invalid(
            path,
            &format!("thruster[{i}].y_m"),
            format!("{} m is outside the hull's half-beam of {half_beam} m", t.y_m),
            "give the thruster's transverse position on the hull, from the centreline (starboard positive)",
        ));
    }
    if t.x_from_ap_m < -0.1 * loa || t.x_from_ap_m > 1.1 * loa {
        return Err(invalid(
            path,
            &format!("thruster[{i}].x_from_ap_m"),
            format!("{} m is off the hull ({loa} m overall)", t.x_from_ap_m),
            "give the thruster's longitudinal position from the aft perpendicular, on the hull",
        ));
    }
    Ok(())
}

//! The campaign file's checks before any case is built: its header and lists, its methods
//! against the vessel, and the time step against the fastest dynamics (docs/physics.md
//! section 13). Each refusal names the file, the key and the fix.

use super::*;

/// Time-step and record checks on a resolved scenario (the step must resolve the shortest wave
/// period, the thruster lags and the observer's wave model; docs/physics.md section 13).
pub(super) fn check_time_step(file: &Path, scenario: &Scenario) -> Result<(), CampaignError> {
    let dt = scenario.settings.dt;
    for (ci, case) in scenario.cases.iter().enumerate() {
        let env = &case.labels.environment;
        if let Some(w) = &case.condition.waves {
            let tp = 2.0 * std::f64::consts::PI / w.spectrum.peak_omega();
            let t_min = 2.0 * std::f64::consts::PI / w.band[1];
            let (why, most) = if dt > tp / STEPS_PER_PEAK_PERIOD {
                (
                    format!("more than 1/{STEPS_PER_PEAK_PERIOD} of the peak period Tp {tp:.3} s"),
                    tp / STEPS_PER_PEAK_PERIOD,
                )
            } else if dt > t_min / STEPS_PER_SHORTEST_PERIOD {
                (
                    format!("more than 1/{STEPS_PER_SHORTEST_PERIOD} of the shortest wave period synthesised, {t_min:.3} s (Tp {tp:.3} s / omega_max_factor)"),
                    t_min / STEPS_PER_SHORTEST_PERIOD,
                )
            } else {
                (String::new(), dt)
            };
            if !why.is_empty() {
                return Err(invalid(
                    file,
                    "time.dt_s",
                    format!("dt_s = {dt} s is {why} in environment `{env}`: the waves are not resolved"),
                    format!("use dt_s <= {most:.4} (the paper's model tests ran at 20 Hz, 0.05 s)"),
                ));
            }
        }
        let vessel = scenario.vessel_of(ci);
        if let Holding::Dp(dp) = &case.condition.holding {
            for (i, t) in vessel.thrusters.iter().enumerate() {
                if dt > t.rpm_time_constant / 2.0 {
                    return Err(invalid(
                        file,
                        "time.dt_s",
                        format!(
                            "dt_s = {dt} s is more than half of thruster {}'s rpm time constant, {} s",
                            i + 1,
                            t.rpm_time_constant
                        ),
                        format!(
                            "use dt_s <= {} (or check the vessel file's rpm_time_constant_s)",
                            t.rpm_time_constant / 2.0
                        ),
                    ));
                }
            }
            for (axis, o) in ["surge", "sway", "yaw"].iter().zip(&dp.observer) {
                let period = 2.0 * std::f64::consts::PI / o.hf_omega;
                if dt > period / STEPS_PER_PEAK_PERIOD {
                    return Err(invalid(
                        file,
                        "time.dt_s",
                        format!("dt_s = {dt} s is more than 1/{STEPS_PER_PEAK_PERIOD} of the {axis} observer's wave-model period, {period:.3} s"),
                        format!("use dt_s <= {:.4}, or set dp.observer_hf_omega", period / STEPS_PER_PEAK_PERIOD),
                    ));
                }
            }
        }
    }
    let record = scenario.settings.record_steps();
    if record < MIN_RECORD_STEPS {
        return Err(invalid(
            file,
            "time.duration_s",
            format!(
                "records {record} steps ({} s at dt_s = {dt})",
                scenario.settings.duration
            ),
            format!(
                "record at least {MIN_RECORD_STEPS} steps: duration_s >= {}",
                MIN_RECORD_STEPS as f64 * dt
            ),
        ));
    }
    Ok(())
}

/// The fewest recorded steps a realisation may have.
pub const MIN_RECORD_STEPS: u64 = 10;
/// The fewest steps per peak wave period (and per period of the observer's wave model).
pub const STEPS_PER_PEAK_PERIOD: f64 = 10.0;
/// The fewest steps per shortest period synthesised (above the Nyquist limit of 2, with margin).
pub const STEPS_PER_SHORTEST_PERIOD: f64 = 2.5;

/// Check the `[campaign]` and `[time]` tables; returns the water density at the campaign's
/// scale (kg/m^3).
pub(super) fn check_header(file: &Path, spec: &CampaignFile) -> Result<f64, CampaignError> {
    let c = &spec.campaign;
    positive(file, "campaign.lambda", c.lambda)?;
    positive(file, "campaign.g", c.g)?;
    positive(file, "campaign.rho_air", c.rho_air)?;
    positive(file, "campaign.exceedance_radius_fs_m", c.exceedance_radius_fs_m)?;
    if c.seeds == 0 {
        return Err(invalid(
            file,
            "campaign.seeds",
            "must be at least 1",
            "set `seeds = 20` (or override with --seeds)",
        ));
    }
    let rho = match c.scale {
        Scale::Model => positive(file, "campaign.rho_water_model", c.rho_water_model)?,
        Scale::Full => positive(file, "campaign.rho_water_full", c.rho_water_full)?,
    };
    let t = &spec.time;
    positive(file, "time.dt_s", t.dt_s)?;
    positive(file, "time.duration_s", t.duration_s)?;
    if !(t.warmup_s >= 0.0) {
        return Err(invalid(
            file,
            "time.warmup_s",
            "must be zero or positive",
            "set `warmup_s = 0` or more",
        ));
    }
    let steps = (t.warmup_s + t.duration_s) / t.dt_s;
    if steps > 4.0e7 {
        return Err(invalid(
            file,
            "time.duration_s",
            format!("{steps:.0} steps per realisation is more than 40 million"),
            "shorten the duration or lengthen dt_s",
        ));
    }
    Ok(rho)
}

/// Check the lists of the matrix: environments named once, headings listed once, none empty.
pub(super) fn check_lists(file: &Path, spec: &CampaignFile) -> Result<(), CampaignError> {
    for (i, e) in spec.environments.iter().enumerate() {
        if let Some(j) = spec.environments[..i].iter().position(|o| o.name == e.name) {
            return Err(invalid(
                file,
                &format!("environment[{i}].name"),
                format!("`{}` is also the name of environment[{j}]", e.name),
                "give every [[environment]] its own name (results are labelled by it)",
            ));
        }
    }
    for (i, h) in spec.headings_deg.iter().enumerate() {
        if !(-180.0..360.0).contains(h) {
            return Err(invalid(
                file,
                &format!("headings_deg[{i}]"),
                format!("heading {h} deg is outside -180 to 360 deg"),
                &format!(
                    "write it within one turn, e.g. {} (results and wave overrides are labelled by it)",
                    h.rem_euclid(360.0)
                ),
            ));
        }
        let same = |o: &f64| (o - h).rem_euclid(360.0) < 1e-9 || (h - o).rem_euclid(360.0) < 1e-9;
        if let Some(j) = spec.headings_deg[..i].iter().position(same) {
            return Err(invalid(
                file,
                &format!("headings_deg[{i}]"),
                if spec.headings_deg[j] == *h {
                    format!("heading {h} is listed twice")
                } else {
                    format!(
                        "heading {h} is listed twice: it is headings_deg[{j}] = {} modulo 360 deg",
                        spec.headings_deg[j]
                    )
                },
                "list each heading once (more seeds give more realisations of a heading)",
            ));
        }
    }
    if spec.headings_deg.is_empty() {
        return Err(invalid(
            file,
            "headings_deg",
            "is empty",
            "list at least one wave heading, e.g. `headings_deg = [0, 45, 90]`",
        ));
    }
    if spec.methods.is_empty() {
        return Err(invalid(
            file,
            "methods",
            "is empty",
            "list at least one of \"dp\", \"mooring_<name>\"",
        ));
    }
    if spec.environments.is_empty() {
        return Err(invalid(
            file,
            "environment",
            "no [[environment]] tables",
            "add at least one [[environment]] with a `name`",
        ));
    }
    Ok(())
}

/// Check every method before expanding the matrix: `dp` needs a gain set, `mooring_<name>` a
/// `[mooring.<name>]` of the vessel file.
pub(super) fn check_methods(
    file: &Path,
    spec: &CampaignFile,
    vessel_file: &VesselFile,
    vessel_path: &Path,
) -> Result<(), CampaignError> {
    for (mi, method) in spec.methods.iter().enumerate() {
        let key = format!("methods[{mi}]");
        let parsed = Method::parse(method);
        if parsed == Some(Method::Dp) {
            if spec.gain_sets.is_empty() {
                return Err(invalid(
                    file,
                    "gain_sets",
                    "is empty but the `dp` method is listed",
                    "list a gain set, e.g. `gain_sets = [\"dp\"]`",
                ));
            }
        } else if let Some(Method::Mooring(name)) = &parsed {
            if !is_file_name_safe(name) {
                return Err(invalid(
                    file,
                    &key,
                    format!("method `{method}`: the mooring name `{name}` becomes part of file names (plots/force-{method}.png), and may hold only letters, digits, `_`, `-` and `.`, not first"),
                    format!("rename `[mooring.{name}]` in {} and the method here, e.g. `mooring_s1`", vessel_path.display()),
                ));
            }
            if !vessel_file.mooring.contains_key(name) {
                return Err(invalid(
                    file,
                    &key,
                    format!(
                        "method `{method}` needs `[mooring.{name}]` in {}",
                        vessel_path.display()
                    ),
                    format!(
                        "use one of: {}",
                        vessel_file
                            .mooring
                            .keys()
                            .map(|k| Method::Mooring(k.clone()).label())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ));
            }
        } else {
            return Err(invalid(
                file,
                &key,
                format!("unknown method `{method}`"),
                "use \"dp\" or \"mooring_<name>\" for a [mooring.<name>] of the vessel file",
            ));
        }
    }
    Ok(())
}

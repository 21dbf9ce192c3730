//! Simulated decay tests against the measured natural periods (paper Table 25,
//! `data/drillship-1to40/decay.csv`): each mooring and axis released from an offset in calm water,
//! the period taken from the zero crossings, and the data's own consistency checked: a measured
//! period shorter than 2 pi sqrt(m_dry / K) implies less inertia than the dry mass, which no
//! added mass can give (the data are then inconsistent, and nothing is fitted to them). The
//! simulated decay's damping ratio is fitted too (logarithmic decrement of successive peaks),
//! with the drag present and without it, so the share of the quadratic drag is visible; Table 25
//! publishes damping ratios only for roll and pitch, outside the 3-DOF model, so the horizontal
//! LF damping cannot be fitted to it (`docs/physics.md` section 4).

use std::path::Path;

use super::measured::MeasuredError;
use crate::model::sim::{simulate, Trace};
use crate::model::Holding;
use crate::scenario::Scenario;

/// One decay comparison.
#[derive(Clone, Debug, serde::Serialize)]
pub struct DecayResult {
    pub method: String,
    pub mode: String,
    pub measured_s: f64,
    pub simulated_s: f64,
    /// 2 pi sqrt(dry mass or inertia / K): the shortest period any added mass allows.
    pub dry_mass_bound_s: f64,
    /// The measured period is below the dry-mass bound: the data contradict themselves.
    pub inconsistent: bool,
    /// The published damping ratio (-), where Table 25 gives one.
    pub measured_damping_ratio: Option<f64>,
    /// The simulated decay's damping ratio over its first cycles (-), drag and linear damping.
    pub simulated_damping_ratio: f64,
    /// The same with the hull's drag removed: the linear LF damping's part (-).
    pub linear_damping_ratio: f64,
    /// The mooring's stiffness in this axis (N/m or N m/rad) and the model's inertia in it,
    /// dry plus low-frequency added mass (kg or kg m^2).
    pub model_stiffness: f64,
    pub model_inertia: f64,
    /// The simulated period is within [`PERIOD_TOLERANCE`] of the measured.
    pub within_tolerance: bool,
    /// What one change alone would match the measured period, for a lightly damped oscillator
    /// (T = 2 pi sqrt(M / K), so the simulated period scales as sqrt(M / K)): the stiffness at
    /// the model's inertia, K (T_sim / T_meas)^2, or the inertia at the model's stiffness,
    /// M (T_meas / T_sim)^2, whose added part is also given as a multiple of the dry mass or
    /// inertia.
    pub implied_stiffness: f64,
    pub implied_inertia: f64,
    pub implied_added_of_dry: f64,
    /// The model's added part as a multiple of the dry mass or inertia.
    pub model_added_of_dry: f64,
}

/// How far a simulated decay period may be from the measured before `validate` flags it (-).
pub const PERIOD_TOLERANCE: f64 = 0.10;

/// Read Table 25 rows (mooring surge, sway, yaw) and simulate each on the scenario's mooring case.
pub fn decay_tests(scenario: &Scenario, file: &Path) -> Result<Vec<DecayResult>, MeasuredError> {
    let text = crate::io::read_input(file).map_err(|e| MeasuredError::Io(file.to_path_buf(), e))?;
    let bad = |message: String| MeasuredError::File {
        file: file.to_path_buf(),
        message,
    };
    let mut rdr = csv::Reader::from_reader(text.as_bytes());
    let header = rdr.headers().map_err(|e| bad(e.to_string()))?.clone();
    let col = |n: &str| {
        header
            .iter()
            .position(|h| h == n)
            .ok_or_else(|| bad(format!("no column `{n}` (expected condition, mode, period_ms_s)")))
    };
    let (cc, cm, cp) = (col("condition")?, col("mode")?, col("period_ms_s")?);
    let cz = header.iter().position(|h| h == "damping_ratio_as_published");
    let mut out = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| bad(e.to_string()))?;
        let (method, mode) = (rec[cc].to_string(), rec[cm].to_string());
        let axis = match mode.as_str() {
            "surge" => 0,
            "sway" => 1,
            "yaw" => 2,
            _ => continue, // roll and pitch are outside the 3-DOF model
        };
        let measured: f64 = rec[cp]
            .parse()
            .map_err(|_| bad(format!("period_ms_s `{}` is not a number", &rec[cp])))?;
        let Some(setup) = DecaySetup::of(scenario, &method, axis, measured) else {
            continue;
        };
        let (vessel, stiffness) = (scenario.vessel_of(setup.case), setup.stiffness);
        let x = setup.trace(vessel);
        let simulated = setup.period(vessel);
        let mut no_drag = vessel.clone();
        no_drag.current_drag.cross_flow_cd = 0.0;
        no_drag.current_drag.wetted_surface = 0.0;
        let measured_damping_ratio = cz.and_then(|c| rec[c].trim().parse::<f64>().ok());
        let dry = if axis == 2 { vessel.inertia_z } else { vessel.mass };
        let bound = 2.0 * std::f64::consts::PI * (dry / stiffness[axis]).sqrt();
        let inertia = vessel.mass_matrix()[axis][axis];
        let ratio = simulated / measured;
        let implied_inertia = inertia / (ratio * ratio);
        out.push(DecayResult {
            model_stiffness: stiffness[axis],
            model_inertia: inertia,
            within_tolerance: (ratio - 1.0).abs() <= PERIOD_TOLERANCE,
            implied_stiffness: stiffness[axis] * ratio * ratio,
            implied_inertia,
            implied_added_of_dry: implied_inertia / dry - 1.0,
            model_added_of_dry: inertia / dry - 1.0,
            method,
            mode,
            measured_s: measured,
            simulated_s: simulated,
            dry_mass_bound_s: bound,
            inconsistent: measured < bound,
            measured_damping_ratio,
            simulated_damping_ratio: decrement_ratio(&x.1),
            linear_damping_ratio: decrement_ratio(&setup.trace(&no_drag).1),
        });
    }
    Ok(out)
}

/// One decay test as simulated: a mooring case in calm water, released from 0.05 m or 2 deg in
/// one axis, run for 8 measured periods.
struct DecaySetup {
    case: usize,
    axis: usize,
    condition: crate::model::Condition,
    settings: crate::model::Settings,
    /// The mooring's stiffness per axis (N/m, N/m, N m/rad).
    stiffness: [f64; 3],
}

impl DecaySetup {
    /// The decay of `method`'s mooring case in `axis`; None where the scenario has no such moored
    /// case.
    fn of(scenario: &Scenario, method: &str, axis: usize, measured: f64) -> Option<DecaySetup> {
        let case = scenario.cases.iter().position(|c| c.labels.method == method)?;
        let mut condition = scenario.cases[case].condition.clone();
        condition.waves = None;
        condition.wind = None;
        condition.current = None;
        let Holding::Mooring { stiffness } = condition.holding else {
            return None;
        };
        let mut settings = scenario.settings.clone();
        settings.warmup = 0.0;
        settings.duration = 8.0 * measured.max(1.0);
        let mut offset = [0.0; 3];
        offset[axis] = if axis == 2 { 2f64.to_radians() } else { 0.05 };
        settings.initial_offset = Some(offset);
        Some(DecaySetup {
            case,
            axis,
            condition,
            settings,
            stiffness,
        })
    }

    /// Time (s) and the offset from rest in the axis (m or rad) of the vessel's free decay.
    fn trace(&self, vessel: &crate::model::Vessel) -> (Vec<f64>, Vec<f64>) {
        let axis = self.axis;
        let mut tr = Trace::every(1);
        simulate(vessel, &self.condition, &self.settings, 0, Some(&mut tr));
        let x: Vec<f64> = tr
            .eta
            .iter()
            .map(|e| e[axis] - if axis == 2 { 0.0 } else { rest(vessel, axis) })
            .collect();
        (tr.t, x)
    }

    /// The mean period between up-crossings of the decay (s); NaN with fewer than two.
    fn period(&self, vessel: &crate::model::Vessel) -> f64 {
        let (t, x) = self.trace(vessel);
        let ups: Vec<f64> = (1..x.len())
            .filter(|&i| x[i - 1] < 0.0 && x[i] >= 0.0)
            .map(|i| t[i - 1] + (t[i] - t[i - 1]) * (-x[i - 1]) / (x[i] - x[i - 1]))
            .collect();
        if ups.len() >= 2 {
            (ups[ups.len() - 1] - ups[0]) / (ups.len() - 1) as f64
        } else {
            f64::NAN
        }
    }
}

/// The simulated decay period (s) of `method`'s mooring in `axis` (0 surge, 1 sway, 2 yaw) on
/// `scenario`, run for 8 periods of `measured` (s); None where no such moored case.
pub fn simulated_period(scenario: &Scenario, method: &str, axis: usize, measured: f64) -> Option<f64> {
    let setup = DecaySetup::of(scenario, method, axis, measured)?;
    Some(setup.period(scenario.vessel_of(setup.case)))
}

/// The damping ratio of a free decay from its logarithmic decrement: delta = ln(x_k / x_{k+1})
/// over successive positive peaks (up to the first three cycles, where the drag's amplitude
/// dependence matters most), zeta = delta / sqrt(4 pi^2 + delta^2). NaN with fewer than two peaks.
fn decrement_ratio(x: &[f64]) -> f64 {
    let peaks: Vec<f64> = (1..x.len().saturating_sub(1))
        .filter(|&i| x[i] > 0.0 && x[i] >= x[i - 1] && x[i] > x[i + 1])
        .map(|i| x[i])
        .take(4)
        .collect();
    if peaks.len() < 2 {
        return f64::NAN;
    }
    let delta = (peaks[0] / peaks[peaks.len() - 1]).ln() / (peaks.len() - 1) as f64;
    delta / (4.0 * std::f64::consts::PI.powi(2) + delta * delta).sqrt()
}

/// What the stationkeeping items say of one change a decay period implies: their misfit,
/// sum z^2 over the items the change acts on, at the campaign's model and with the change.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ItemsVerdict {
    pub method: String,
    pub mode: String,
    /// "stiffness" (that mooring, that axis) or "added inertia" (the vessel, that axis).
    pub change: &'static str,
    pub factor: f64,
    pub items: usize,
    pub sum_z2_model: f64,
    pub sum_z2_changed: f64,
}

impl ItemsVerdict {
    /// The misfit per item with the change (at least 1): the overdispersion the change is
    /// judged against, as quasi-likelihood does (McCullagh & Nelder 1989, section 9.2): these
    /// items' z are not independent and their spread exceeds their stated u.
    pub fn overdispersion(&self) -> f64 {
        (self.sum_z2_changed / self.items.max(1) as f64).max(1.0)
    }

    /// A change of the misfit, over the overdispersion, beyond the chi-square 95% point of one
    /// degree of freedom (3.84) supports it (a fall) or contradicts it (a rise); within it the
    /// items do not see it.
    pub fn verdict(&self) -> &'static str {
        let d = (self.sum_z2_changed - self.sum_z2_model) / self.overdispersion();
        if d < -3.84 {
            "supported"
        } else if d > 3.84 {
            "contradicted"
        } else {
            "not seen"
        }
    }
}

/// The scenario with the change `change` a decay row implies: that mooring's stiffness in
/// that axis at `implied_stiffness`, or every vessel's added inertia in that axis at
/// `implied_inertia` less the dry part. None for a row within tolerance or one whose period
/// the dry mass contradicts (nothing is fitted to it).
pub fn implied_scenario(scenario: &Scenario, r: &DecayResult, change: &str) -> Option<Scenario> {
    if r.within_tolerance || r.inconsistent {
        return None;
    }
    let axis = match r.mode.as_str() {
        "surge" => 0,
        "sway" => 1,
        _ => 2,
    };
    let mut s = scenario.clone();
    match change {
        "stiffness" => {
            for c in s.cases.iter_mut().filter(|c| c.labels.method == r.method) {
                if let Holding::Mooring { stiffness } = &mut c.condition.holding {
                    stiffness[axis] = r.implied_stiffness;
                }
            }
        }
        _ => {
            let factor = (r.implied_added_of_dry / r.model_added_of_dry.max(1e-12)).max(0.0);
            s = s.map_vessels(&format!("decay_added_inertia.{}", r.mode), factor, |v| {
                v.added_mass[axis][axis] *= factor;
            });
        }
    }
    Some(s)
}

/// For every row outside tolerance, what the stationkeeping items say of the stiffness and the
/// inertia that would match it; `misfit` gives sum z^2 and the item count over the items of
/// `methods` (all items where `None`) for a scenario.
pub fn items_verdicts<E>(
    scenario: &Scenario,
    rows: &[DecayResult],
    misfit: &dyn Fn(&Scenario, Option<&str>) -> Result<(f64, usize), E>,
) -> Result<Vec<ItemsVerdict>, E> {
    let mut out = Vec::new();
    for r in rows {
        for change in ["stiffness", "added inertia"] {
            let Some(changed) = implied_scenario(scenario, r, change) else {
                continue;
            };
            let methods = (change == "stiffness").then_some(r.method.as_str());
            let (base, items) = misfit(scenario, methods)?;
            let (with, _) = misfit(&changed, methods)?;
            out.push(ItemsVerdict {
                method: r.method.clone(),
                mode: r.mode.clone(),
                change,
                factor: if change == "stiffness" {
                    r.implied_stiffness / r.model_stiffness
                } else {
                    r.implied_added_of_dry / r.model_added_of_dry.max(1e-12)
                },
                items,
                sum_z2_model: base,
                sum_z2_changed: with,
            });
        }
    }
    Ok(out)
}

/// The verdicts' section of `validation.md`.
pub fn verdicts_markdown(v: &[ItemsVerdict]) -> String {
    if v.is_empty() {
        return String::new();
    }
    let mut s = String::from(
        "\nWhat the stationkeeping items say of each change that would match a period outside tolerance: their misfit \
         (sum of z^2 over the items it acts on: that mooring's for a stiffness, every item for the vessel's added \
         inertia) at the campaign's model and with the change alone. The change over the misfit per item (the \
         overdispersion, at least 1) beyond 3.84 (chi-square, one degree of freedom, 95%) supports it where it falls and \
         contradicts it where it rises; between, the items do not see it (the decay is then the only evidence).\n\n| \
         method | mode | change | factor on the model's | items | sum z^2, model | with the change | overdispersion | \
         verdict |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for x in v {
        s += &format!(
            "| {} | {} | {} | {:.2} | {} | {:.1} | {:.1} | {:.1} | {} |\n",
            x.method,
            x.mode,
            x.change,
            x.factor,
            x.items,
            x.sum_z2_model,
            x.sum_z2_changed,
            x.overdispersion(),
            x.verdict()
        );
    }
    s
}

/// The decay section of `validation.md`: every period judged against [`PERIOD_TOLERANCE`], a
/// mismatch with the stiffness or the inertia that would match it, and the stiffness ratio
/// between the moorings that the measured periods imply against the one the tables state.
pub fn to_markdown(rows: &[DecayResult]) -> String {
    let mut s = format!(
        "\n## Mooring decay tests (Table 25), model scale\n\nPeriods from the zero crossings, judged within {:.0}% of \
         the measured. Where one is outside, the stiffness that would match it at the model's inertia and the inertia \
         (its added part as a multiple of the dry mass or inertia) that would match it at the stated stiffness: \
         T = 2 pi sqrt(M / K). Damping ratios from the logarithmic decrement of the first peaks (released 0.05 m or \
         2 deg), with the hull's drag and without it (the linear LF damping's part). Table 25 publishes no damping \
         ratio for surge, sway or yaw, so these data cannot constrain the horizontal LF damping.\n\n| method | mode | \
         measured (s) | simulated (s) | sim/meas | judged | dry-mass bound (s) | stiffness that matches (x stated) | \
         added inertia that matches (x dry; model) | measured zeta | simulated zeta | of which linear | note \
         |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        100.0 * PERIOD_TOLERANCE
    );
    for r in rows {
        let note = if r.inconsistent {
            "measured period below the dry-mass bound: the data imply less inertia than the dry mass (inconsistent stiffness or period); not fitted"
        } else {
            ""
        };
        let measured = r
            .measured_damping_ratio
            .map_or("not published".to_string(), |z| format!("{z:.4}"));
        let (judged, stiff, added) = if r.within_tolerance {
            (
                "within".to_string(),
                "-".to_string(),
                format!("- ({:.2})", r.model_added_of_dry),
            )
        } else {
            (
                "**outside**".to_string(),
                format!(
                    "{:.3e} ({:.2})",
                    r.implied_stiffness,
                    r.implied_stiffness / r.model_stiffness
                ),
                format!("{:.2} ({:.2})", r.implied_added_of_dry, r.model_added_of_dry),
            )
        };
        s += &format!(
            "| {} | {} | {:.2} | {:.2} | {:.3} | {judged} | {:.2} | {stiff} | {added} | {measured} | {:.4} | {:.4} | {note} |\n",
            r.method,
            r.mode,
            r.measured_s,
            r.simulated_s,
            r.simulated_s / r.measured_s,
            r.dry_mass_bound_s,
            r.simulated_damping_ratio,
            r.linear_damping_ratio
        );
    }
    let ratios = stiffness_ratios(rows);
    if !ratios.is_empty() {
        s += "\nThe stiffness ratio between two moorings in one mode, from the measured periods at a common inertia \
              (K_a / K_b = (T_b / T_a)^2) and as the campaign states it:\n\n| mode | moorings | from the periods | stated \
              |\n|---|---|---|---|\n";
        for (mode, a, b, from_periods, stated) in ratios {
            s += &format!("| {mode} | {a} / {b} | {from_periods:.2} | {stated:.2} |\n");
        }
    }
    s
}

/// Per mode and pair of moorings (the stiffer first as stated): the stiffness ratio the
/// measured periods imply at a common inertia, and the stated one.
pub fn stiffness_ratios(rows: &[DecayResult]) -> Vec<(String, String, String, f64, f64)> {
    let mut out = Vec::new();
    for (i, a) in rows.iter().enumerate() {
        for b in &rows[i + 1..] {
            if a.mode != b.mode || a.method == b.method {
                continue;
            }
            let (a, b) = if a.model_stiffness >= b.model_stiffness {
                (a, b)
            } else {
                (b, a)
            };
            out.push((
                a.mode.clone(),
                a.method.clone(),
                b.method.clone(),
                (b.measured_s / a.measured_s).powi(2),
                a.model_stiffness / b.model_stiffness,
            ));
        }
    }
    out
}

/// The CG's rest position in an axis: the earth origin is the measurement point at rest.
fn rest(vessel: &crate::model::Vessel, axis: usize) -> f64 {
    -vessel.measurement_point[axis]
}

//! The library of named candidate effects (docs/physics.md section 10): each a bounded physical
//! parameter set, the stage it belongs to, and how it changes a [`Scenario`]. `dpmc effects`
//! lists them; `--effect NAME=VALUE` applies them to any campaign; `dpmc diagnose` fits them.
//! The names and parameters are part of the interface.

use std::collections::BTreeMap;

use crate::model::thrusters::{InteractionPair, ThrustLoss};
use crate::model::{Current, Holding};
use crate::scenario::{set_param, Scenario};

/// Which measurements judge an effect (docs/physics.md section 10); the stages never mix.
/// Environment effects act on every method and are calibrated on the moorings' items (which
/// measure the load directly). Propulsion effects act on DP cases and are judged on the DP force
/// items against the moorings' load (thrust losses; a heading-sensor offset, which rotates the
/// load the DP counters; the azimuth slew rate, which loses thrust while turning). Control effects
/// act on DP cases and are judged on the DP position-SD items (observer, delay).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    Environment,
    Propulsion,
    Control,
}

impl Stage {
    /// The stages in the order the diagnosis takes them.
    pub const ALL: [Stage; 3] = [Stage::Environment, Stage::Propulsion, Stage::Control];

    pub fn name(self) -> &'static str {
        match self {
            Stage::Environment => "environment",
            Stage::Propulsion => "propulsion",
            Stage::Control => "control",
        }
    }
}

/// One parameter of an effect: its name, the neutral value (no effect), bounds, whether it
/// is searched on a log scale (scale factors of estimates), and whether it is an angle whose
/// bounds are one turn (`periodic`: `lo` and `hi` are the same direction).
#[derive(Clone, Copy, Debug)]
pub struct Param {
    pub name: &'static str,
    pub neutral: f64,
    pub lo: f64,
    pub hi: f64,
    pub log: bool,
    pub periodic: bool,
    pub unit: &'static str,
}

impl Param {
    /// The search-scale position (0 to 1) of `x` in the range (log for scale factors): the
    /// scale the diagnosis fits in and its covariance is stated in.
    /// A periodic parameter's position is taken modulo one turn, in [0, 1).
    pub fn to_unit(&self, x: f64) -> f64 {
        if self.log {
            (x.ln() - self.lo.ln()) / (self.hi.ln() - self.lo.ln())
        } else if self.periodic {
            ((x - self.lo) / (self.hi - self.lo)).rem_euclid(1.0)
        } else {
            (x - self.lo) / (self.hi - self.lo)
        }
    }

    /// The value at search-scale position `t` (clamped to the range; a periodic parameter's `t`
    /// is taken modulo one turn, so a search may step across the bounds).
    pub fn from_unit(&self, t: f64) -> f64 {
        if self.periodic {
            return self.lo + t.rem_euclid(1.0) * (self.hi - self.lo);
        }
        let t = t.clamp(0.0, 1.0);
        let x = if self.log {
            (self.lo.ln() + t * (self.hi.ln() - self.lo.ln())).exp()
        } else {
            self.lo + t * (self.hi - self.lo)
        };
        x.clamp(self.lo, self.hi)
    }

    /// An interval's end at search-scale position `t`: as [`Self::from_unit`], but a periodic
    /// parameter is not wrapped, so an interval across the bounds stays one piece (an interval
    /// of a direction fitted at 170 deg may read [150, 190]).
    pub fn interval_end(&self, t: f64) -> f64 {
        if self.periodic {
            self.lo + t * (self.hi - self.lo)
        } else {
            self.from_unit(t)
        }
    }

    /// The width of interval `iv` in the search scale (for a periodic parameter, as written:
    /// its ends are not wrapped).
    pub fn unit_width(&self, iv: [f64; 2]) -> f64 {
        if self.periodic {
            (iv[1] - iv[0]) / (self.hi - self.lo)
        } else {
            self.to_unit(iv[1]) - self.to_unit(iv[0])
        }
    }

    /// Whether interval `iv` holds `x` (a periodic parameter: `x` or any turn of it).
    pub fn interval_holds(&self, iv: [f64; 2], x: f64) -> bool {
        if !self.periodic {
            return iv[0] <= x && x <= iv[1];
        }
        let turn = self.hi - self.lo;
        let mid = 0.5 * (iv[0] + iv[1]);
        let near = x + ((mid - x) / turn).round() * turn;
        iv[0] <= near && near <= iv[1]
    }
}

/// A named effect.
#[derive(Clone, Copy, Debug)]
pub struct Effect {
    pub name: &'static str,
    pub stage: Stage,
    pub params: &'static [Param],
    /// One line of physics and source.
    pub doc: &'static str,
    /// How it changes a scenario.
    pub apply: fn(&Scenario, &Applied) -> Scenario,
}

const fn p(name: &'static str, neutral: f64, lo: f64, hi: f64, log: bool, unit: &'static str) -> Param {
    Param {
        name,
        neutral,
        lo,
        hi,
        log,
        periodic: false,
        unit,
    }
}

/// A direction (deg) over one turn, -180 to 180.
const fn direction(name: &'static str, neutral: f64) -> Param {
    Param {
        periodic: true,
        ..p(name, neutral, -180.0, 180.0, false, "deg")
    }
}

/// Every effect in the library, in a fixed order.
pub const LIBRARY: &[Effect] = &[
    Effect {
        name: "drift_scale",
        stage: Stage::Environment,
        params: &[
            p("value", 1.0, 0.25, 4.0, true, "-"),
            p("surge", 1.0, 0.25, 4.0, true, "-"),
            p("sway", 1.0, 0.25, 4.0, true, "-"),
            p("yaw", 1.0, 0.25, 4.0, true, "-"),
        ],
        doc: "factors on the WAMIT mean drift coefficients: `value` on every axis times a per-axis factor (a stand-in hull's drift differs from the real one's, most in head seas)",
        apply: apply_drift_scale,
    },
    Effect {
        name: "wind_scale",
        stage: Stage::Environment,
        params: &[p("value", 1.0, 0.5, 2.0, true, "-")],
        doc: "factor on the wind loads (the projected areas are ESTIMATEs fitted to the wind increments)",
        apply: apply_wind_scale,
    },
    Effect {
        name: "wave_direction_offset",
        stage: Stage::Environment,
        params: &[p("deg", 0.0, -15.0, 15.0, false, "deg")],
        doc: "the basin's waves arrive this many degrees off the nominal heading (positive from starboard)",
        apply: apply_wave_direction_offset,
    },
    Effect {
        name: "current",
        stage: Stage::Environment,
        params: &[p("speed_mps", 0.0, 0.0, 0.1, false, "m/s"), direction("direction_deg", 90.0)],
        doc: "a uniform current (campaign scale, coming from this direction relative to the bow); the paper says current was present but gives no speed",
        apply: apply_current,
    },
    Effect {
        name: "lf_damping",
        stage: Stage::Environment,
        params: &[p("scale", 1.0, 0.1, 10.0, true, "-")],
        doc: "factor on the low-frequency damping time constants M/B of every axis together (an ESTIMATE: the paper gives none; `lf_damping_surge`, `_sway`, `_yaw` scale one axis each)",
        apply: apply_lf_damping,
    },
    Effect {
        name: "lf_damping_surge",
        stage: Stage::Environment,
        params: &[p("scale", 1.0, 0.1, 10.0, true, "-")],
        doc: "factor on the surge LF damping time constant M/B alone (an ESTIMATE): what the ITTC-57 friction drag does not give at model Reynolds number (laminar and transitional skin friction at the slow motion's speeds, Re ~ 1e5), LF radiation and wave-drift damping in head seas",
        apply: apply_lf_damping_surge,
    },
    Effect {
        name: "lf_damping_sway",
        stage: Stage::Environment,
        params: &[p("scale", 1.0, 0.1, 10.0, true, "-")],
        doc: "factor on the sway LF damping time constant M/B alone (an ESTIMATE): cross-flow drag and eddy making beyond the quadratic drag's C_D (oscillating flow at low Keulegan-Carpenter number sheds vortices the steady C_D does not hold), LF radiation",
        apply: apply_lf_damping_sway,
    },
    Effect {
        name: "lf_damping_yaw",
        stage: Stage::Environment,
        params: &[p("scale", 1.0, 0.1, 10.0, true, "-")],
        doc: "factor on the yaw LF damping time constant M/B alone (an ESTIMATE): the cross-flow drag and eddy making of the sway term, weighted by the lever arm along the hull",
        apply: apply_lf_damping_yaw,
    },
    Effect {
        name: "yaw_added_inertia",
        stage: Stage::Environment,
        params: &[p("scale", 1.0, 0.25, 10.0, true, "-")],
        doc: "factor on the low-frequency yaw added inertia A66 (kg m^2; the hull's potential-flow value at zero frequency) alone: the yaw decay periods of Table 25 are longer than the model's on both moorings (docs/physics.md section 4, the decay periods as evidence)",
        apply: apply_yaw_added_inertia,
    },
    Effect {
        name: "mooring_yaw_stiffness",
        stage: Stage::Environment,
        params: &[p("scale", 1.0, 0.1, 3.0, true, "-")],
        doc: "factor on every mooring's yaw stiffness (N m/rad; Tables 10/11 as the vessel file states them) alone: what a decay period set by the lines' real geometry, not the tabulated one, would show",
        apply: apply_mooring_yaw_stiffness,
    },
    Effect {
        name: "wave_drift_damping",
        stage: Stage::Environment,
        params: &[p("scale", 0.0, 0.0, 4.0, false, "-")],
        doc: "Aranha's wave-drift damping, times this scale (0: off, as the default model)",
        apply: apply_wave_drift_damping,
    },
    Effect {
        name: "thrust_efficiency",
        stage: Stage::Propulsion,
        params: &[p("value", 1.0, 0.5, 1.0, false, "-")],
        doc: "a uniform thrust efficiency on every thruster ([dp.losses] uniform_efficiency; the measured bollard output was 93%)",
        apply: apply_thrust_efficiency,
    },
    Effect {
        name: "thruster_interaction",
        stage: Stage::Propulsion,
        params: &[p("base", 0.0, 0.0, 0.95, false, "-")],
        doc: "Dang & Laheij thruster-thruster interaction, t = 1 - base^(x/D), with Lehn's angle recovery (their constant: 0.8; 0: no interaction, the default model)",
        apply: apply_thruster_interaction,
    },
    Effect {
        name: "thruster_hull",
        stage: Stage::Propulsion,
        params: &[p("value", 1.0, 0.7, 1.0, false, "-")],
        doc: "a flat thruster-hull interaction factor (ABS: about 0.97)",
        apply: apply_thruster_hull,
    },
    Effect {
        name: "heading_offset",
        stage: Stage::Propulsion,
        params: &[p("deg", 0.0, -5.0, 5.0, false, "deg")],
        doc: "a bias of the DP's heading sensor: the DP holds the heading it believes, the vessel turns by the offset",
        apply: apply_heading_offset,
    },
    Effect {
        name: "control_delay",
        stage: Stage::Control,
        params: &[p("s", 0.0, 0.0, 1.0, false, "s")],
        doc: "a measurement-to-thrust delay (campaign scale): the DP acts on the position this long ago",
        apply: apply_control_delay,
    },
    Effect {
        name: "observer_lf_noise",
        stage: Stage::Control,
        params: &[p("scale", 1.0, 0.1, 1000.0, true, "-")],
        doc: "factor on the observer's LF noise intensity (an ESTIMATE: larger follows the LF motion more closely)",
        apply: apply_observer_lf_noise,
    },
    Effect {
        name: "azimuth_rate",
        stage: Stage::Propulsion,
        params: &[p("scale", 1.0, 0.1, 3.0, true, "-")],
        doc: "factor on the thrusters' azimuth slew rate (an ESTIMATE); slower slews lose more thrust while turning",
        apply: apply_azimuth_rate,
    },
    Effect {
        name: "inflow_loss",
        stage: Stage::Propulsion,
        params: &[p("kt_slope", 0.0, 0.0, 3.0, false, "-")],
        doc: "thrust falls with the axial inflow the vessel's LF + WF motion gives each thruster: K_T ~ K_T0 (1 - kt_slope J), J = V_a / (n D) (open-water curves: 1-1.5)",
        apply: apply_inflow_loss,
    },
];

/// The effect called `name`.
pub fn effect(name: &str) -> Option<&'static Effect> {
    LIBRARY.iter().find(|e| e.name == name)
}

/// An effect with parameter values.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Applied {
    pub name: String,
    pub parameters: BTreeMap<String, f64>,
}

/// A problem with an effect given by name.
#[derive(Debug, thiserror::Error)]
pub enum EffectError {
    #[error("unknown effect `{0}`; `dpmc effects` lists them: {1}")]
    Unknown(String, String),
    #[error("effect `{effect}` has no parameter `{param}`; it has: {known}")]
    UnknownParam {
        effect: String,
        param: String,
        known: String,
    },
    #[error("effect `{effect}`: `{param}` = {value} is outside [{lo}, {hi}]")]
    OutOfBounds {
        effect: String,
        param: String,
        value: f64,
        lo: f64,
        hi: f64,
    },
    #[error("`{0}`: expected NAME=VALUE or NAME.PARAM=VALUE, e.g. thrust_efficiency=0.93 or current.speed_mps=0.04")]
    Syntax(String),
}

impl Applied {
    /// The effect at its neutral parameters, with `values` set.
    pub fn new(name: &str, values: &[(&str, f64)]) -> Result<Self, EffectError> {
        let e = effect(name).ok_or_else(|| EffectError::Unknown(name.into(), names()))?;
        let mut parameters: BTreeMap<String, f64> = e.params.iter().map(|p| (p.name.to_string(), p.neutral)).collect();
        for (k, v) in values {
            let p = e
                .params
                .iter()
                .find(|p| p.name == *k)
                .ok_or_else(|| EffectError::UnknownParam {
                    effect: name.into(),
                    param: k.to_string(),
                    known: e.params.iter().map(|p| p.name).collect::<Vec<_>>().join(", "),
                })?;
            if !(*v >= p.lo && *v <= p.hi) {
                return Err(EffectError::OutOfBounds {
                    effect: name.into(),
                    param: k.to_string(),
                    value: *v,
                    lo: p.lo,
                    hi: p.hi,
                });
            }
            parameters.insert(k.to_string(), *v);
        }
        Ok(Self {
            name: name.into(),
            parameters,
        })
    }

    pub fn effect(&self) -> &'static Effect {
        effect(&self.name).expect("an Applied effect names a library effect")
    }

    fn get(&self, p: &str) -> f64 {
        self.parameters[p]
    }
}

fn names() -> String {
    LIBRARY.iter().map(|e| e.name).collect::<Vec<_>>().join(", ")
}

/// Parse repeated `--effect` arguments: `NAME=VALUE` for one-parameter effects, `NAME.PARAM=VALUE`.
pub fn parse(args: &[String]) -> Result<Vec<Applied>, EffectError> {
    let mut by_name: Vec<(String, Vec<(String, f64)>)> = Vec::new();
    for a in args {
        let (lhs, v) = a.split_once('=').ok_or_else(|| EffectError::Syntax(a.clone()))?;
        let v: f64 = v.trim().parse().map_err(|_| EffectError::Syntax(a.clone()))?;
        let (name, param) = match lhs.split_once('.') {
            Some((n, p)) => (n.trim().to_string(), p.trim().to_string()),
            None => {
                // NAME=VALUE sets the only parameter, or the one called `value`.
                let e = effect(lhs.trim()).ok_or_else(|| EffectError::Unknown(lhs.into(), names()))?;
                let p = if e.params.len() == 1 {
                    e.params[0].name
                } else if e.params.iter().any(|p| p.name == "value") {
                    "value"
                } else {
                    return Err(EffectError::Syntax(a.clone()));
                };
                (lhs.trim().to_string(), p.to_string())
            }
        };
        match by_name.iter_mut().find(|(n, _)| *n == name) {
            Some((_, ps)) => ps.push((param, v)),
            None => by_name.push((name, vec![(param, v)])),
        }
    }
    by_name
        .iter()
        .map(|(n, ps)| Applied::new(n, &ps.iter().map(|(k, v)| (k.as_str(), *v)).collect::<Vec<_>>()))
        .collect()
}

/// This scenario with `effect` applied (every case; DP effects to DP cases), by the library
/// entry's own `apply`. The case parameters record `<effect>.<param>`.
pub fn apply(scenario: &Scenario, a: &Applied) -> Scenario {
    let e = effect(&a.name).expect("an Applied is made by Applied::new from a library effect");
    (e.apply)(scenario, a)
}

/// Apply several effects in order.
pub fn apply_all(scenario: &Scenario, effects: &[Applied]) -> Scenario {
    effects.iter().fold(scenario.clone(), |s, e| apply(&s, e))
}

fn tagged(s: Scenario, name: &str, v: f64) -> Scenario {
    s.tagged(name, v)
}

// How each effect changes a scenario (the `apply` of its library entry).

fn apply_drift_scale(scenario: &Scenario, a: &Applied) -> Scenario {
    let tag = |p: &str| format!("{}.{p}", a.name);
    let v = a.get("value");
    let axes = [a.get("surge") * v, a.get("sway") * v, a.get("yaw") * v];
    // On top of the vessel file's own `hydro.drift_scale` (a calibration already made).
    let mut s = scenario.map_vessels(&tag("value"), v, |ves| {
        for (d, a) in ves.drift_scale.iter_mut().zip(axes) {
            *d *= a;
        }
    });
    for k in ["surge", "sway", "yaw"] {
        s = tagged(s, &tag(k), a.get(k));
    }
    s
}

fn apply_wind_scale(scenario: &Scenario, a: &Applied) -> Scenario {
    let tag = |p: &str| format!("{}.{p}", a.name);
    let v = a.get("value");
    scenario.map_vessels(&tag("value"), v, |ves| {
        ves.wind.frontal_area *= v;
        ves.wind.lateral_area *= v;
    })
}

fn apply_wave_direction_offset(scenario: &Scenario, a: &Applied) -> Scenario {
    let tag = |p: &str| format!("{}.{p}", a.name);
    let d = a.get("deg");
    let mut s = tagged(scenario.clone(), &tag("deg"), d);
    for c in &mut s.cases {
        if let Some(w) = c.condition.waves.as_mut() {
            w.direction += d.to_radians();
        }
    }
    s
}

fn apply_current(scenario: &Scenario, a: &Applied) -> Scenario {
    let tag = |p: &str| format!("{}.{p}", a.name);
    let (v, d) = (a.get("speed_mps"), a.get("direction_deg"));
    let mut s = tagged(tagged(scenario.clone(), &tag("speed_mps"), v), &tag("direction_deg"), d);
    for c in &mut s.cases {
        c.condition.current = (v > 0.0).then_some(Current {
            speed: v,
            direction: d.to_radians(),
        });
    }
    s
}

fn apply_lf_damping(scenario: &Scenario, a: &Applied) -> Scenario {
    let tag = |p: &str| format!("{}.{p}", a.name);
    let k = a.get("scale");
    scenario.map_vessels(&tag("scale"), k, |ves| {
        for b in &mut ves.linear_damping {
            *b /= k;
        }
    })
}

/// `lf_damping_<axis>`: the linear LF damping of one axis divided by the scale (its time
/// constant M/B times it).
fn lf_damping_axis(scenario: &Scenario, a: &Applied, axis: usize) -> Scenario {
    let k = a.get("scale");
    scenario.map_vessels(&format!("{}.scale", a.name), k, |ves| {
        ves.linear_damping[axis] /= k;
    })
}

fn apply_lf_damping_surge(scenario: &Scenario, a: &Applied) -> Scenario {
    lf_damping_axis(scenario, a, 0)
}

fn apply_lf_damping_sway(scenario: &Scenario, a: &Applied) -> Scenario {
    lf_damping_axis(scenario, a, 1)
}

fn apply_lf_damping_yaw(scenario: &Scenario, a: &Applied) -> Scenario {
    lf_damping_axis(scenario, a, 2)
}

/// `yaw_added_inertia`: A66 times the scale (the yaw row and column's diagonal only; the sway-yaw
/// coupling terms stay as the hull gives them).
fn apply_yaw_added_inertia(scenario: &Scenario, a: &Applied) -> Scenario {
    let k = a.get("scale");
    scenario.map_vessels(&format!("{}.scale", a.name), k, |ves| {
        ves.added_mass[2][2] *= k;
    })
}

/// `mooring_yaw_stiffness`: the yaw stiffness of every moored case times the scale.
fn apply_mooring_yaw_stiffness(scenario: &Scenario, a: &Applied) -> Scenario {
    let k = a.get("scale");
    let mut s = tagged(scenario.clone(), &format!("{}.scale", a.name), k);
    for c in &mut s.cases {
        if let Holding::Mooring { stiffness } = &mut c.condition.holding {
            stiffness[2] *= k;
        }
    }
    s
}

fn apply_wave_drift_damping(scenario: &Scenario, a: &Applied) -> Scenario {
    let tag = |p: &str| format!("{}.{p}", a.name);
    let k = a.get("scale");
    let mut s = tagged(scenario.clone(), &tag("scale"), k);
    for c in &mut s.cases {
        if let Some(w) = c.condition.waves.as_mut() {
            w.drift_damping = k;
        }
    }
    s
}

fn apply_thrust_efficiency(scenario: &Scenario, a: &Applied) -> Scenario {
    scenario.with_thrust_efficiency(a.get("value"))
}

fn apply_thruster_hull(scenario: &Scenario, a: &Applied) -> Scenario {
    let tag = |p: &str| format!("{}.{p}", a.name);
    let v = a.get("value");
    scenario.map_dp(&tag("value"), v, |dp| {
        dp.losses.retain(|l| !matches!(l, ThrustLoss::ThrusterHull { .. }));
        dp.losses.push(ThrustLoss::ThrusterHull { efficiency: v });
    })
}

fn apply_thruster_interaction(scenario: &Scenario, a: &Applied) -> Scenario {
    let tag = |p: &str| format!("{}.{p}", a.name);
    let base = a.get("base");
    let mut s = scenario.clone();
    for c in &mut s.cases {
        let thrusters = s.vessels[c.vessel].thrusters.clone();
        if let Holding::Dp(dp) = &mut c.condition.holding {
            dp.losses
                .retain(|l| !matches!(l, ThrustLoss::ThrusterInteraction { .. }));
            if base > 0.0 {
                dp.losses.push(ThrustLoss::ThrusterInteraction {
                    pairs: InteractionPair::with_base(&thrusters, base),
                });
            }
            set_param(&mut c.params, &tag("base"), base);
        }
    }
    s
}

fn apply_heading_offset(scenario: &Scenario, a: &Applied) -> Scenario {
    let tag = |p: &str| format!("{}.{p}", a.name);
    let d = a.get("deg");
    scenario.map_dp(&tag("deg"), d, |dp| dp.heading_offset = d.to_radians())
}

fn apply_control_delay(scenario: &Scenario, a: &Applied) -> Scenario {
    let tag = |p: &str| format!("{}.{p}", a.name);
    let d = a.get("s");
    scenario.map_dp(&tag("s"), d, |dp| dp.control_delay = d)
}

fn apply_observer_lf_noise(scenario: &Scenario, a: &Applied) -> Scenario {
    let tag = |p: &str| format!("{}.{p}", a.name);
    let k = a.get("scale");
    scenario.map_dp(&tag("scale"), k, |dp| {
        for ax in &mut dp.observer {
            ax.lf_noise *= k;
        }
    })
}

fn apply_azimuth_rate(scenario: &Scenario, a: &Applied) -> Scenario {
    let tag = |p: &str| format!("{}.{p}", a.name);
    let k = a.get("scale");
    scenario.map_vessels(&tag("scale"), k, |ves| {
        for t in &mut ves.thrusters {
            t.azimuth_rate *= k;
        }
    })
}

fn apply_inflow_loss(scenario: &Scenario, a: &Applied) -> Scenario {
    let tag = |p: &str| format!("{}.{p}", a.name);
    let k = a.get("kt_slope");
    scenario.map_dp(&tag("kt_slope"), k, |dp| {
        dp.losses.retain(|l| !matches!(l, ThrustLoss::Inflow { .. }));
        if k > 0.0 {
            dp.losses.push(ThrustLoss::Inflow { kt_slope: k });
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A direction's search scale is one turn: -180 and 180 deg are the same point, a search
    /// stepping past either bound comes back in range, and an interval across the bound holds
    /// the directions it spans however they are written.
    #[test]
    fn a_direction_is_periodic_in_the_search_scale() {
        let d = direction("direction_deg", 90.0);
        assert_eq!(d.to_unit(-180.0), d.to_unit(180.0));
        assert!((d.from_unit(1.05) - (-162.0)).abs() < 1e-9);
        assert!((d.from_unit(-0.05) - 162.0).abs() < 1e-9);
        assert!((d.to_unit(d.from_unit(0.3)) - 0.3).abs() < 1e-12);
        let iv = [d.interval_end(0.95), d.interval_end(1.1)]; // [162, 216] deg
        assert!((iv[1] - 216.0).abs() < 1e-9);
        assert!(d.interval_holds(iv, -170.0) && d.interval_holds(iv, 170.0));
        assert!(!d.interval_holds(iv, 0.0) && !d.interval_holds(iv, 140.0));
        assert!((d.unit_width(iv) - 0.15).abs() < 1e-12);
        // A bounded parameter clamps as before.
        let s = p("scale", 1.0, 0.5, 2.0, false, "-");
        assert_eq!(s.from_unit(1.2), 2.0);
        assert!(s.interval_holds([0.8, 1.2], 1.0) && !s.interval_holds([0.8, 1.2], 1.3));
    }
}

//! A user's DP control law in the loop (docs/controller.md): what the reference engine gives it
//! each step and what it gives back, as plain `#[repr(C)]` data (the versioned C ABI of
//! `include/dpmc_controller.h` uses these very layouts), and the two traits a law implements:
//! [`ControlLaw`] (one per campaign, shared by the threads) starts a [`ControlRun`] per
//! realisation. The observer, the allocation and the thrusters stay dpmc's; the law replaces the
//! built-in PD(+I) of `sim::DpLoop::control`. SI units at the campaign's scale, body axes
//! (x forward, y to starboard, yaw clockwise seen from above) unless a field says earth frame
//! (x north, y east).

use std::sync::Arc;

use super::{DpSystem, Gains, Vessel, MAX_THRUSTERS};

/// The ABI's version: a library exports `dpmc_controller_abi_version()` returning it. A change
/// to any `#[repr(C)]` layout here raises it.
pub const ABI_VERSION: u32 = 1;

/// What the controller sees at a step: the measurement (after the sensor's offset and the
/// control delay), dpmc's observer estimate and the same estimate as errors in body axes, the
/// wind feedforward and the thrusters' state.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ControllerInput {
    /// Time from the start of the realisation (s), warm-up included: the step times dt.
    pub time_s: f64,
    /// The measured position of the measurement point, LF + WF motion, earth frame (m, m, rad):
    /// what the position reference and the gyro give, `control_delay` ago, heading offset added.
    pub measured: [f64; 3],
    /// dpmc's observer: the LF position estimate of the measurement point, earth frame (m, m,
    /// rad), from the Kalman filter on `measured` (or the true LF state with `observer =
    /// "ideal"`).
    pub estimate: [f64; 3],
    /// The estimate's rates, earth frame (m/s, m/s, rad/s).
    pub estimate_rate: [f64; 3],
    /// The set point (the origin) less the estimate, in body axes of the estimated heading (m, m,
    /// rad, the heading wrapped to [-pi, pi]): what the built-in PD acts on.
    pub error_body: [f64; 3],
    /// The estimated velocity in body axes of the estimated heading (m/s, m/s, rad/s).
    pub velocity_body: [f64; 3],
    /// The wind load the feedforward cancels (N, N, N m, body axes): the vessel's wind model on
    /// the true wind; zero unless `[dp] wind_feedforward = true`. The built-in subtracts it.
    pub wind_load: [f64; 3],
    /// Each thruster's present azimuth (rad, body axes; 0 = thrust forward), zero past
    /// `n_thrusters`.
    pub azimuth: [f64; MAX_THRUSTERS],
    /// The thrusters the DP knows are lost (bit i for thruster i, 0-based): those of a failure
    /// once its detection delay has passed.
    pub lost_thrusters: u32,
    pub n_thrusters: u32,
}

/// What the controller returns at a step: a force and moment demand for dpmc's allocation, or
/// (with `thruster_commands` = 1) each thruster's thrust and azimuth.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ControllerOutput {
    /// The demand (N, N, N m, body axes): allocated by dpmc unless `thruster_commands` is 1.
    pub tau: [f64; 3],
    /// 0: allocate `tau`; 1: use `thrust` and `azimuth` as the thrusters' commands (the observer
    /// then predicts with the force they give, and `tau` is not read).
    pub thruster_commands: u32,
    pub reserved: u32,
    /// Commanded thrust per thruster (N, clamped to [0, its maximum]).
    pub thrust: [f64; MAX_THRUSTERS],
    /// Commanded azimuth per thruster (rad, body axes).
    pub azimuth: [f64; MAX_THRUSTERS],
}

/// What a realisation's controller is started with.
#[derive(Clone, Debug)]
pub struct ControllerStart<'a> {
    /// The time step (s): the controller is called once a step.
    pub dt_s: f64,
    /// The case's gain set at the campaign's scale (yaw per rad); a sweep's point changes them.
    pub gains: Gains,
    /// The built-in's anti-windup bound on |I integral(e)| per axis (N, N, N m).
    pub integral_limit: [f64; 3],
    /// The mean environmental load dpmc expects at the start (N, N, N m, body axes): the
    /// built-in's integral starts holding it (-load / I, within the bound).
    pub steady_load: [f64; 3],
    /// Thruster positions relative to the CG (m, body axes) and maximum thrust (N).
    pub thruster_x: [f64; MAX_THRUSTERS],
    pub thruster_y: [f64; MAX_THRUSTERS],
    pub max_thrust: [f64; MAX_THRUSTERS],
    pub n_thrusters: usize,
    /// The gain set's `controller` parameters (name, value), as written (not scaled).
    pub parameters: &'a [(String, f64)],
}

impl<'a> ControllerStart<'a> {
    /// The start of DP system `dp` on `vessel` with time step `dt` (s), the load it expects
    /// `steady_load` (body axes) and the gain set's `parameters`.
    pub fn of(dp: &DpSystem, vessel: &Vessel, steady_load: [f64; 3], dt: f64, parameters: &'a [(String, f64)]) -> Self {
        let mut start = Self {
            dt_s: dt,
            gains: dp.gains,
            integral_limit: dp.integral_limit,
            steady_load,
            thruster_x: [0.0; MAX_THRUSTERS],
            thruster_y: [0.0; MAX_THRUSTERS],
            max_thrust: [0.0; MAX_THRUSTERS],
            n_thrusters: vessel.thrusters.len(),
            parameters,
        };
        for (i, t) in vessel.thrusters.iter().enumerate().take(MAX_THRUSTERS) {
            start.thruster_x[i] = t.x;
            start.thruster_y[i] = t.y;
            start.max_thrust[i] = t.max_thrust;
        }
        start
    }
}

/// A user's controller as a DP system holds it: the law and the gain set's `controller`
/// parameters it is started with.
#[derive(Clone, Debug)]
pub struct ExternalController {
    pub law: Arc<dyn ControlLaw>,
    pub parameters: Vec<(String, f64)>,
}

/// A user's control law: made once per campaign and shared by the threads; it starts one
/// [`ControlRun`] per realisation, so no state crosses realisations.
pub trait ControlLaw: Send + Sync + std::fmt::Debug {
    /// What runs (e.g. the library's path), for errors and the manifest.
    fn describe(&self) -> String;
    /// The controller of one realisation.
    fn start(&self, start: &ControllerStart) -> Result<Box<dyn ControlRun>, String>;
}

/// One realisation's controller.
pub trait ControlRun {
    /// One step: fill `out` from `input` (an error stops the campaign with its message).
    fn step(&mut self, input: &ControllerInput, out: &mut ControllerOutput) -> Result<(), String>;
}

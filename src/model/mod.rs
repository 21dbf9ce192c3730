//! One definition of the physics: the parameter structs a simulation receives (SI units at the
//! campaign's scale) and the time-domain model of one realisation (`sim`).

pub mod allocation;
pub mod capacity;
pub mod controller;
pub mod environment;
pub mod lanes;
pub mod observer;
pub mod phasor;
pub mod sim;
pub mod synthesis;
pub mod thrusters;
pub mod waves;

use std::sync::Arc;

use crate::hydro::Hydro;
use allocation::Allocator;
use environment::{CurrentDrag, WindCoefficients};
use observer::AxisTuning;
use thrusters::{ThrustLoss, Thruster};
use waves::{Jonswap, Spreading};

/// The most thrusters a vessel may have (fixed-size per-thruster statistics; the GPU kernel's
/// arrays have the same size).
pub const MAX_THRUSTERS: usize = 8;

/// The vessel: 3-DOF low-frequency model about the CG (Fossen 2021: M nu' + C(nu) nu + D nu = tau),
/// its wave-frequency response and its loads, at the campaign scale.
#[derive(Clone, Debug)]
pub struct Vessel {
    /// The vessel file's `name` (reports label the vessel by it).
    pub name: String,
    /// The redundancy groups (DNV-ST-0111's worst-case failure: a switchboard or engine room
    /// lost with every thruster on it): name and the 0-based thruster indices of each.
    pub redundancy_groups: Vec<(String, Vec<usize>)>,
    /// Rigid-body mass m (kg) and yaw inertia I_z about the CG (kg m^2).
    pub mass: f64,
    pub inertia_z: f64,
    /// Low-frequency added mass about the CG [[X_u, .., ..], ..] (kg, kg m, kg m^2), body axes.
    pub added_mass: [[f64; 3]; 3],
    /// Linear damping per axis (N s/m, N s/m, N m s/rad), on the velocity relative to the water.
    pub linear_damping: [f64; 3],
    /// Measurement point (paper: station 5, centreline, waterline) relative to the CG (m).
    pub measurement_point: [f64; 3],
    pub wind: WindCoefficients,
    /// Air density (kg/m^3).
    pub rho_air: f64,
    pub current_drag: CurrentDrag,
    pub thrusters: Vec<Thruster>,
    pub hydro: Arc<Hydro>,
    /// Factors on the database's mean drift coefficients [surge, sway, yaw] (1 = as computed;
    /// the calibration effect `drift_scale`, docs/physics.md section 3).
    pub drift_scale: [f64; 3],
}

impl Vessel {
    /// M = M_RB + A, about the CG.
    pub fn mass_matrix(&self) -> [[f64; 3]; 3] {
        let mut m = self.added_mass;
        m[0][0] += self.mass;
        m[1][1] += self.mass;
        m[2][2] += self.inertia_z;
        m
    }
}

/// PD(+I) gains per axis [surge, sway, yaw] (N/m, N s/m, N/(m s); yaw per rad).
#[derive(Clone, Copy, Debug, Default)]
pub struct Gains {
    pub p: [f64; 3],
    pub d: [f64; 3],
    pub i: [f64; 3],
}

/// The DP system (paper section 4.5).
#[derive(Clone, Debug)]
pub struct DpSystem {
    pub gains: Gains,
    /// Add the negated wind load (from the vessel's wind model and the true wind) to the demand.
    pub wind_feedforward: bool,
    pub observer: [AxisTuning; 3],
    pub allocator: Allocator,
    pub losses: Vec<ThrustLoss>,
    /// Thrust while an azimuth slews (docs/physics.md section 6).
    pub slew_policy: thrusters::SlewPolicy,
    /// Bias of the DP's heading sensor (rad): the DP sees psi + this (0 by default; the
    /// calibration effect `heading_offset`).
    pub heading_offset: f64,
    /// Measurement-to-thrust delay (s): the DP acts on the measurement this long ago (0 by
    /// default; the calibration effect `control_delay`).
    pub control_delay: f64,
    /// The controller sees the true LF state of the measurement point (position, heading and
    /// their rates, no wave-frequency motion) instead of the Kalman filter's estimate: the PD(+I)
    /// law on the true state, the reference the paper's numerical code is (section 4.5) and a
    /// yardstick for an observer tuning. Not a real DP system. Off by default.
    pub ideal_observer: bool,
    /// Anti-windup (N, N, N m): the integral term's magnitude |I integral(e)| is held within this
    /// on each axis, the most the thrusters can give there (clamping; Astrom & Hagglund 2006,
    /// "Advanced PID Control", section 3.5). Infinite by default.
    pub integral_limit: [f64; 3],
    /// A thruster lost during the record (the transient after a failure; none by default).
    pub failure: Option<ThrusterFailure>,
    /// A user's control law in place of the PD(+I) (`[dp] controller`; the reference engine
    /// only). None by default.
    pub controller: Option<controller::ExternalController>,
}

/// Thrusters that fail together during the record: one (a single failure) or a redundancy
/// group's (its switchboard lost), their thrust lost at once (the drives trip; docs/physics.md
/// section 11). The DP keeps allocating to them until it detects the loss `detection_delay`
/// later, then allocates over the others.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThrusterFailure {
    /// The thrusters that fail: bit i set for thruster i (0-based; [`failure_mask`]).
    pub thrusters: u32,
    /// The failure time is drawn uniformly in this window (s from the start of the simulation,
    /// after the warm-up), once per realisation (keyed to its wave seed), so the vessel's state
    /// at the failure is sampled from the intact record.
    pub window: [f64; 2],
    /// From the failure to the allocator's reconfiguration (s).
    pub detection_delay: f64,
    /// The transient is measured over this long after the failure (s): its largest excursion
    /// and its recovery time (`Outcome::radius_max_after_failure`, `recovery_time_s`).
    pub observe: f64,
}

/// The [`ThrusterFailure::thrusters`] mask of the thrusters `ids` (0-based, below
/// [`MAX_THRUSTERS`]).
pub fn failure_mask(ids: &[usize]) -> u32 {
    ids.iter().fold(0, |m, &i| m | (1u32 << i))
}

/// The thrusters (0-based) of a [`ThrusterFailure::thrusters`] mask, in order.
pub fn failed_thrusters(mask: u32) -> impl Iterator<Item = usize> {
    (0..32).filter(move |i| mask >> i & 1 == 1)
}

impl DpSystem {
    /// The bound on the integral state (the error's time integral) of axis `k`: the anti-windup
    /// limit over the I gain; 0 where there is no integral action.
    pub fn integral_bound(&self, k: usize) -> f64 {
        if self.gains.i[k] > 0.0 {
            self.integral_limit[k] / self.gains.i[k]
        } else {
            0.0
        }
    }
}

impl Default for DpSystem {
    /// No gains, no observer tuning, no thrusters, and every optional term off (no feedforward,
    /// no losses, no sensor offset or delay). The vessel loader sets what a vessel file gives and
    /// takes the rest from here, so a new term with a neutral default touches only the model.
    fn default() -> Self {
        Self {
            gains: Gains::default(),
            wind_feedforward: false,
            observer: [AxisTuning::default(); 3],
            allocator: Allocator::new(&[], Vec::new()),
            losses: Vec::new(),
            slew_policy: thrusters::SlewPolicy::default(),
            heading_offset: 0.0,
            control_delay: 0.0,
            ideal_observer: false,
            integral_limit: [f64::INFINITY; 3],
            failure: None,
            controller: None,
        }
    }
}

/// How the vessel holds station.
#[derive(Clone, Debug)]
pub enum Holding {
    Dp(Box<DpSystem>),
    /// Linear springs about the rest position, mooring force = -K x per axis (paper Tables 10,
    /// 11): [N/m, N/m, N m/rad].
    Mooring {
        stiffness: [f64; 3],
    },
}

/// Irregular waves of one environment.
#[derive(Clone, Debug)]
pub struct Waves {
    pub spectrum: Jonswap,
    /// Frequency band of the components (rad/s); the components are the record's grid
    /// frequencies in it (`waves::FrequencyGrid`).
    pub band: [f64; 2],
    /// Optional cap on the number of components (campaign key `components`).
    pub components: Option<usize>,
    /// Scale on the wave-drift damping of Aranha's formula (0: off, the default; 1: the formula).
    pub drift_damping: f64,
    pub spreading: Option<Spreading>,
    /// Mean coming-from direction (rad, body axes, 0 = head, +pi/2 = from starboard).
    pub direction: f64,
}

/// Mean wind and optional gusts.
#[derive(Clone, Debug)]
pub struct Wind {
    /// Mean speed (m/s) at the campaign scale.
    pub speed: f64,
    /// Coming-from direction (rad, relative to the bow at zero yaw).
    pub direction: f64,
    pub gust: Option<Gust>,
}

/// Gusts from the NPD spectrum (docs/physics.md section 4): components on the record's grid
/// between 1/3600 and 0.5 Hz full scale, Rayleigh amplitudes and random phases per realisation.
#[derive(Clone, Debug)]
pub struct Gust {
    /// 1-hour mean wind speed at 10 m, full scale (m/s), and the spectrum's height (m).
    pub mean_speed_fs: f64,
    pub height_fs: f64,
    /// The campaign's scale to full scale.
    pub to_full: crate::units::Froude,
    /// Optional cap on the number of components (campaign key `gust_components`).
    pub components: Option<usize>,
}

impl Gust {
    /// NPD band at the campaign scale (rad/s).
    pub fn band(&self) -> [f64; 2] {
        let t = self.to_full.time(1.0);
        [
            2.0 * std::f64::consts::PI / 3600.0 * t,
            2.0 * std::f64::consts::PI * 0.5 * t,
        ]
    }

    /// RMS-equivalent amplitude sqrt(2 S dw) (m/s, campaign scale) of a component at `omega`
    /// (rad/s, campaign scale) standing for a width `d_omega`.
    pub fn amplitude(&self, omega: f64, d_omega: f64) -> f64 {
        let t = self.to_full.time(1.0);
        let (f_fs, df_fs) = (
            omega / (2.0 * std::f64::consts::PI * t),
            d_omega / (2.0 * std::f64::consts::PI * t),
        );
        let s = environment::npd_spectrum(self.mean_speed_fs, self.height_fs, f_fs);
        (2.0 * s * df_fs).sqrt() / self.to_full.velocity(1.0)
    }
}

/// Uniform current.
#[derive(Clone, Copy, Debug)]
pub struct Current {
    /// Speed (m/s).
    pub speed: f64,
    /// Coming-from direction (rad, relative to the bow at zero yaw).
    pub direction: f64,
}

/// Everything but the wave seed: one cell of the campaign matrix, ready to simulate.
#[derive(Clone, Debug)]
pub struct Condition {
    pub holding: Holding,
    pub waves: Option<Waves>,
    pub wind: Option<Wind>,
    pub current: Option<Current>,
}

/// Evaluation of the harmonic sums of a record (docs/physics.md section 2).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Synthesis {
    /// One inverse FFT per signal and realisation, before the time loop.
    #[default]
    Fft,
    /// Phasor recurrence per component and step (exact integer phases).
    DirectSum,
    /// One sin/cos per component and step (the slowest; for the benchmark baseline).
    DirectTrig,
}

/// Time stepping and what to record.
#[derive(Clone, Debug)]
pub struct Settings {
    /// Step (s): the DP control period (paper: 20 Hz at model scale).
    pub dt: f64,
    /// Simulated time before statistics start (s).
    pub warmup: f64,
    /// Length of the recorded record (s).
    pub duration: f64,
    pub campaign_seed: u64,
    /// Start from this CG offset [x, y, psi] (earth frame) at rest instead of the static
    /// equilibrium of the mean loads (decay tests).
    pub initial_offset: Option<[f64; 3]>,
    /// How wave and gust signals are evaluated: by inverse FFT of the whole record (the
    /// default) or by a direct sum over components every step (the reference and benchmark
    /// baseline; the two agree to round-off).
    pub synthesis: Synthesis,
    /// Radius (m, campaign scale) for `Outcome::time_outside_radius`; campaigns default it to
    /// 5 m full scale (the DNV-ST-0111 excursion criterion), converted to their scale.
    pub exceedance_radius: f64,
}

impl Settings {
    pub fn warmup_steps(&self) -> u64 {
        (self.warmup / self.dt).round() as u64
    }

    pub fn record_steps(&self) -> u64 {
        (self.duration / self.dt).round() as u64
    }

    /// Steps simulated per realisation, warm-up included.
    pub fn total_steps(&self) -> u64 {
        self.warmup_steps() + self.record_steps()
    }
}

//! The time-domain simulation of one realisation (the CPU reference; the WGSL kernel mirrors it).
//!
//! Per step of `dt` (the DP control period):
//! 1. wave signals of the step (precomputed for the whole record by inverse FFT, or summed
//!    directly as the reference): slowly varying drift by Newman's approximation,
//!    F_j(t) = Re[(sum_i a_i T_ij e^{i th_i}) conj(sum_k a_k e^{i th_k})] (docs/physics.md section 3),
//!    and wave-frequency motion of the measurement point from the RAOs;
//! 2. wind (WindCoefficients, relative wind, optional NPD gusts) and current drag on the relative
//!    velocity;
//! 3. the holding system: mooring springs, or the DP loop (measurement = LF + WF position,
//!    Kalman filter, PD(+I) law in body axes, allocation, thruster dynamics and losses);
//! 4. M nu' = tau - C(nu_r) nu_r - D nu_r, eta' = R(psi) nu, by semi-implicit Euler.
//!
//! Wave directions relative to the hull are fixed when the sea is drawn: the RAOs and drift
//! coefficients are not re-looked-up as the heading moves (a few degrees under DP or moorings).

use super::allocation::Allocation;
use super::observer::{AxisFilter, AxisState};
use super::phasor::PhasorBank;
use super::synthesis::{signal, signals_of, Harmonics, SIGNALS};
use super::thrusters::{wrap, Thruster, ThrusterState};
use super::waves::{fft_len, FrequencyGrid, GridUse, SeaRealisation};
use super::{Condition, DpSystem, Holding, Settings, Synthesis, Vessel};
use crate::outcome::{Outcome, DIVERGED_HEADING_RAD, DIVERGED_POSITION_M};
use crate::rng::{draw, uniform_open, Stream};

mod dp;
mod record;
mod start;

pub(in crate::model) use dp::DelayLine;
use dp::{lf_truth, DpLoop};

pub(in crate::model) use record::*;
pub use start::*;

/// A time series of one run, for plots and for fitting decay tests, recorded every
/// `every_steps` steps (1 = every step; warm-up included).
#[derive(Clone, Debug, Default)]
pub struct Trace {
    /// Record every this many steps (0 is taken as 1).
    pub every_steps: usize,
    pub t: Vec<f64>,
    /// CG position and heading, earth frame (m, m, rad).
    pub eta: Vec<[f64; 3]>,
    /// Measurement point, LF + WF (m).
    pub measured: Vec<[f64; 2]>,
    /// LF estimate of the measurement point from the observer (m, m, rad); DP only.
    pub estimate: Vec<[f64; 3]>,
    /// Stationkeeping force: DP commanded or mooring force (N, N, N m), body axes.
    pub force: Vec<[f64; 3]>,
    /// Delivered thruster force (N, N, N m), body axes; zero for moorings.
    pub delivered: Vec<[f64; 3]>,
}

impl Trace {
    fn push(
        &mut self,
        t: f64,
        eta: [f64; 3],
        meas: [f64; 3],
        estimate: [f64; 3],
        force: [f64; 3],
        delivered: [f64; 3],
    ) {
        self.t.push(t);
        self.eta.push(eta);
        self.measured.push([meas[0], meas[1]]);
        self.estimate.push(estimate);
        self.force.push(force);
        self.delivered.push(delivered);
    }

    /// An empty trace that keeps every `every_steps`-th step.
    pub fn every(every_steps: usize) -> Self {
        Self {
            every_steps: every_steps.max(1),
            ..Default::default()
        }
    }
}

/// The rotation R(psi) from body to earth axes, with its sine and cosine taken once.
#[derive(Clone, Copy)]
struct Rot {
    s: f64,
    c: f64,
}

impl Rot {
    fn of(psi: f64) -> Self {
        let (s, c) = psi.sin_cos();
        Self { s, c }
    }
    /// R(psi) v: body to earth.
    fn apply(&self, v: [f64; 2]) -> [f64; 2] {
        [self.c * v[0] - self.s * v[1], self.s * v[0] + self.c * v[1]]
    }
    /// R(psi)^T v: earth to body.
    fn apply_t(&self, v: [f64; 2]) -> [f64; 2] {
        [self.c * v[0] + self.s * v[1], -self.s * v[0] + self.c * v[1]]
    }
}

/// The environmental loads that do not depend on the holding system.
struct Environment<'a> {
    vessel: &'a Vessel,
    cond: &'a Condition,
    signals: Signals,
    /// cos and sin of the wind's coming-from direction.
    wind_dir: [f64; 2],
    /// Water velocity of the current, earth frame (m/s).
    water: [f64; 2],
}

/// Where each step's wave and gust signals come from.
enum Signals {
    /// Precomputed for the whole record by inverse FFT (shared while a diagnosis shares them).
    Record {
        steps: super::synthesis::Table,
        next: usize,
    },
    /// Summed over components every step (the reference).
    Direct {
        trig: bool,
        waves: Option<PhasorBank<7>>,
        gust: Option<PhasorBank<1>>,
    },
}

/// A record's signal table goes back to the thread's workspace for the next realisation.
impl Drop for Signals {
    fn drop(&mut self) {
        if let Signals::Record { steps, .. } = self {
            if let Ok(table) = std::sync::Arc::try_unwrap(std::mem::take(steps)) {
                super::synthesis::recycle(table);
            }
        }
    }
}

impl Signals {
    fn next(&mut self) -> [f64; SIGNALS] {
        match self {
            Signals::Record { steps, next } => {
                let v = steps.get(*next).copied().unwrap_or([0.0; SIGNALS]);
                *next += 1;
                v
            }
            Signals::Direct { trig, waves, gust } => {
                let mut v = [0.0; SIGNALS];
                if let Some(bank) = waves.as_mut() {
                    let s = if *trig {
                        bank.sums_exact_and_advance()
                    } else {
                        bank.sums_and_advance()
                    };
                    let newman = |k: usize| s[k][0] * s[0][0] + s[k][1] * s[0][1];
                    v[signal::DRIFT..signal::DRIFT + 3].copy_from_slice(&[newman(1), newman(2), newman(3)]);
                    v[signal::MOTION..signal::MOTION + 3].copy_from_slice(&[s[4][0], s[5][0], s[6][0]]);
                    v[signal::ELEVATION] = s[0][0];
                }
                if let Some(g) = gust.as_mut() {
                    v[signal::GUST] = g.sums_and_advance()[0][0];
                }
                v
            }
        }
    }
}

/// Wave sums of one step: drift force (body, about CG) and WF motion of the measurement point
/// [dx, dy, dpsi], the elevation at the WAMIT origin, and the gust speed.
struct WaveStep {
    drift: [f64; 3],
    motion: [f64; 3],
    elevation: f64,
    gust: f64,
}

impl<'a> Environment<'a> {
    fn new(vessel: &'a Vessel, cond: &'a Condition, settings: &Settings, start: &Start) -> Self {
        let signals = match settings.synthesis {
            Synthesis::Fft => Signals::Record {
                steps: signals_of(
                    start.n_fft,
                    settings.total_steps() as usize,
                    start.waves.as_ref(),
                    start.gust.as_ref(),
                ),
                next: 0,
            },
            direct => Signals::Direct {
                trig: direct == Synthesis::DirectTrig,
                waves: start
                    .waves
                    .as_ref()
                    .map(|h| PhasorBank::new(&h.omega, settings.dt, &h.coefs)),
                gust: start
                    .gust
                    .as_ref()
                    .map(|h| PhasorBank::new(&h.omega, settings.dt, &h.coefs)),
            },
        };
        Self::with_signals(vessel, cond, signals)
    }

    fn with_signals(vessel: &'a Vessel, cond: &'a Condition, signals: Signals) -> Self {
        let (wind_dir, water) = wind_and_water(cond);
        Self {
            vessel,
            cond,
            signals,
            wind_dir,
            water,
        }
    }

    fn wave_step(&mut self) -> WaveStep {
        let v = self.signals.next();
        WaveStep {
            drift: [v[signal::DRIFT], v[signal::DRIFT + 1], v[signal::DRIFT + 2]],
            motion: [v[signal::MOTION], v[signal::MOTION + 1], v[signal::MOTION + 2]],
            elevation: v[signal::ELEVATION],
            gust: v[signal::GUST],
        }
    }

    /// Wind speed of this step: mean plus gust, never negative.
    fn wind_speed(&self, gust: f64) -> f64 {
        self.cond.wind.as_ref().map_or(0.0, |w| (w.speed + gust).max(0.0))
    }

    /// Wind load for a wind speed, vessel heading and body velocity.
    fn wind_load(&self, speed: f64, r: &Rot, nu: [f64; 3]) -> [f64; 3] {
        if self.cond.wind.is_none() {
            return [0.0; 3];
        }
        // Air velocity (earth frame) for a wind coming from `direction`, then relative to the hull.
        let air = [-speed * self.wind_dir[0], -speed * self.wind_dir[1]];
        let a = r.apply_t(air);
        let rel = [a[0] - nu[0], a[1] - nu[1]];
        let v = (rel[0] * rel[0] + rel[1] * rel[1]).sqrt();
        if v == 0.0 {
            return [0.0; 3];
        }
        self.vessel.wind.load(self.vessel.rho_air, v, (-rel[1]).atan2(-rel[0]))
    }

    /// Body velocity relative to the water.
    fn relative_velocity(&self, r: &Rot, nu: [f64; 3]) -> [f64; 3] {
        if self.cond.current.is_none() {
            return nu;
        }
        let water = r.apply_t(self.water);
        [nu[0] - water[0], nu[1] - water[1], nu[2]]
    }

    /// Hydrodynamic reaction: cross-flow/friction drag on the velocity relative to the water
    /// `nu_r`, and the linear LF damping on the velocity over ground `nu` (it damps the slow
    /// motion about the station; the mean current load is the drag's, docs/physics.md section 4).
    fn hull_load(&self, nu_r: [f64; 3], nu: [f64; 3]) -> [f64; 3] {
        let drag = if self.cond.current.is_some() || nu_r.iter().any(|v| *v != 0.0) {
            self.vessel.current_drag.load(nu_r[0], nu_r[1], nu_r[2])
        } else {
            [0.0; 3]
        };
        std::array::from_fn(|k| drag[k] - self.vessel.linear_damping[k] * nu[k])
    }
}

/// The cos and sin of the wind's coming-from direction, and the current's water velocity
/// (earth frame, m/s), of a condition.
pub(super) fn wind_and_water(cond: &Condition) -> ([f64; 2], [f64; 2]) {
    let wind_dir = cond
        .wind
        .as_ref()
        .map_or([1.0, 0.0], |w| [w.direction.cos(), w.direction.sin()]);
    let water = cond.current.map_or([0.0; 2], |c| {
        [-c.speed * c.direction.cos(), -c.speed * c.direction.sin()]
    });
    (wind_dir, water)
}

/// Coriolis and centripetal forces -C(nu) nu for M_RB about the CG and the added mass
/// (Fossen 2021, eqs 6.43 and 6.48, 3-DOF).
fn coriolis(v: &Vessel, nu: [f64; 3], nu_r: [f64; 3]) -> [f64; 3] {
    let m = v.mass;
    let [u, vv, r] = nu;
    let a = v.added_mass;
    let [ur, vr, _] = nu_r;
    let rb = [m * vv * r, -m * u * r, 0.0];
    let ya = a[1][1] * vr + a[1][2] * r;
    let xa = a[0][0] * ur;
    let am = [ya * r, -xa * r, -(ya * ur) + xa * vr];
    [rb[0] + am[0], rb[1] + am[1], rb[2] + am[2]]
}

pub fn inverse3(m: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut inv = [[0.0; 3]; 3];
    for (c, e) in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]].iter().enumerate() {
        let x = super::allocation::solve3(m, *e).expect("singular mass matrix");
        for r in 0..3 {
            inv[r][c] = x[r];
        }
    }
    inv
}

/// Wave-frequency velocity of the measurement point (m/s, m/s, rad/s, body axes): the backward
/// difference of its WF motion over one step (zero at the first step). At the campaigns' dt
/// (about T_p / 30) it is within 0.2% of the exact derivative in amplitude.
pub fn wave_frequency_velocity(motion: [f64; 3], prev: [f64; 3], step: u64, dt: f64) -> [f64; 3] {
    if step == 0 {
        return [0.0; 3];
    }
    std::array::from_fn(|k| (motion[k] - prev[k]) / dt)
}

/// Each thruster's velocity through the water, body axes (m/s): the LF velocity relative to the
/// water `nu_r` at the CG carried to the thruster by the yaw rate, plus the WF velocity of the
/// measurement point `rmp` carried by the WF yaw rate (docs/physics.md section 7, inflow loss).
/// Written into `out` (resized; no allocation once it has the thruster count).
pub fn thruster_velocities(
    thrusters: &[Thruster],
    nu_r: [f64; 3],
    wf: [f64; 3],
    rmp: [f64; 2],
    out: &mut Vec<[f64; 2]>,
) {
    out.clear();
    out.extend(thrusters.iter().map(|t| {
        [
            nu_r[0] - nu_r[2] * t.y + wf[0] - wf[2] * (t.y - rmp[1]),
            nu_r[1] + nu_r[2] * t.x + wf[1] + wf[2] * (t.x - rmp[0]),
        ]
    }));
}

/// Steps of a measurement-to-thrust delay (s) at step `dt`.
pub fn delay_steps(delay: f64, dt: f64) -> usize {
    (delay / dt).round().max(0.0) as usize
}

/// The measurement point, LF + WF (earth frame; m, m, rad): the CG position `eta` carried to
/// the point `rmp` by the heading, plus its WF motion (body axes) rotated to the earth frame.
fn sense(eta: [f64; 3], r_psi: &Rot, rmp: [f64; 2], wf_motion: [f64; 3]) -> [f64; 3] {
    let mp_lf = r_psi.apply(rmp);
    let wf = r_psi.apply([wf_motion[0], wf_motion[1]]);
    [
        eta[0] + mp_lf[0] + wf[0],
        eta[1] + mp_lf[1] + wf[1],
        eta[2] + wf_motion[2],
    ]
}

/// Mooring springs about the rest position (body axes; N, N, N m).
fn mooring(stiffness: &[f64; 3], eta: [f64; 3], rest: [f64; 3], r_psi: &Rot) -> [f64; 3] {
    let fe = [-stiffness[0] * (eta[0] - rest[0]), -stiffness[1] * (eta[1] - rest[1])];
    let fb = r_psi.apply_t(fe);
    [fb[0], fb[1], -stiffness[2] * eta[2]]
}

/// The loads on the hull besides the holding system's `hold` (body axes; N, N, N m): wave
/// drift, the step's wind load `wind`, current drag and linear damping, Coriolis, and
/// wave-drift damping `wdd`.
fn loads(
    env: &Environment,
    vessel: &Vessel,
    drift: [f64; 3],
    wind: [f64; 3],
    r_psi: &Rot,
    nu: [f64; 3],
    wdd: &[[f64; 2]; 3],
    hold: [f64; 3],
) -> [f64; 3] {
    let nu_r = env.relative_velocity(r_psi, nu);
    let hull = env.hull_load(nu_r, nu);
    let cor = coriolis(vessel, nu, nu_r);
    std::array::from_fn(|k| drift[k] + wind[k] + hull[k] + cor[k] + hold[k] + (wdd[k][0] * nu[0] + wdd[k][1] * nu[1]))
}

/// Semi-implicit Euler: nu += dt M^-1 f, then eta += dt R(psi) nu (psi of the step's start).
fn integrate(eta: &mut [f64; 3], nu: &mut [f64; 3], f: [f64; 3], m_inv: &[[f64; 3]; 3], r_psi: &Rot, dt: f64) {
    for r in 0..3 {
        nu[r] += dt * (m_inv[r][0] * f[0] + m_inv[r][1] * f[1] + m_inv[r][2] * f[2]);
    }
    let v = r_psi.apply([nu[0], nu[1]]);
    eta[0] += dt * v[0];
    eta[1] += dt * v[1];
    eta[2] += dt * nu[2];
}

/// Whether the state left the bounds of a sane simulation (docs/physics.md section 13).
fn diverged(eta: [f64; 3], nu: [f64; 3]) -> bool {
    !(eta[0].abs() < DIVERGED_POSITION_M
        && eta[1].abs() < DIVERGED_POSITION_M
        && eta[2].abs() < DIVERGED_HEADING_RAD
        && nu.iter().all(|v| v.is_finite()))
}

/// Simulate one realisation: wave seed `seed` of condition `cond`. Each step: signals, sense,
/// the holding system (mooring, or DP: control, allocate, thrusters), loads, integrate, record;
/// `shaders/sim.wgsl` has the same steps under the same names.
pub fn simulate(
    vessel: &Vessel,
    cond: &Condition,
    settings: &Settings,
    seed: u32,
    mut trace: Option<&mut Trace>,
) -> Outcome {
    let dt = settings.dt;
    let st = start(vessel, cond, settings, seed);
    let mut env = Environment::new(vessel, cond, settings, &st);
    let m_inv = inverse3(vessel.mass_matrix());
    let rmp = [vessel.measurement_point[0], vessel.measurement_point[1]];
    let (mut eta, mut nu) = (st.eta, [0.0f64; 3]);
    let mut dp = match (&cond.holding, st.filters) {
        (Holding::Dp(dp), Some(filters)) => Some(DpLoop::new(dp, filters, vessel, &st, dt)),
        _ => None,
    };
    let warm = settings.warmup_steps();
    let total = warm + settings.record_steps();
    let mut rec = Record::new(settings.exceedance_radius);
    rec.failure = st.failure.map(|f| (f.step, f.observed, dt));
    let mut prev_motion = [0.0f64; 3];
    for step in 0..total {
        let t = step as f64 * dt;
        rec.recording = step >= warm;
        let w = env.wave_step();
        let wind_speed = env.wind_speed(w.gust);
        let r_psi = Rot::of(eta[2]);
        let meas = sense(eta, &r_psi, rmp, w.motion);
        // One wind load a step: the DP's feedforward sees the load the hull gets.
        let wind = env.wind_load(wind_speed, &r_psi, nu);
        let (hold, station_force, delivered) = match (&cond.holding, dp.as_mut()) {
            (Holding::Mooring { stiffness }, _) => {
                let f = mooring(stiffness, eta, st.rest, &r_psi);
                (f, f, [0.0; 3])
            }
            (Holding::Dp(d), Some(l)) => {
                let sensed = l.delayed(meas, dt);
                let ff = if d.wind_feedforward { wind } else { [0.0; 3] };
                let tau = l.control(sensed, &lf_truth(eta, nu, &r_psi, rmp), ff, vessel, step, dt);
                l.allocate(tau, vessel, step, &mut rec);
                if l.inflow_on {
                    let wf_velocity = wave_frequency_velocity(w.motion, prev_motion, step, dt);
                    let nu_r = env.relative_velocity(&r_psi, nu);
                    thruster_velocities(&vessel.thrusters, nu_r, wf_velocity, rmp, &mut l.thr.inflow);
                }
                let delivered = l.thrusters(vessel, dt, step, &mut rec);
                (delivered, tau, delivered)
            }
            _ => unreachable!("DP holding always has filters"),
        };
        prev_motion = w.motion;
        let f = loads(&env, vessel, w.drift, wind, &r_psi, nu, &st.drift_damping, hold);
        integrate(&mut eta, &mut nu, f, &m_inv, &r_psi, dt);
        if diverged(eta, nu) {
            return Outcome::diverged(t + dt);
        }
        if let Some(tr) = trace
            .as_deref_mut()
            .filter(|tr| step as usize % tr.every_steps.max(1) == 0)
        {
            let obs = dp.as_ref().map_or(&st.observer, |l| &l.obs);
            let estimate = std::array::from_fn(|k| obs[k].lf_position());
            tr.push(t, eta, meas, estimate, station_force, delivered);
        }
        rec.step(station_force, delivered, meas, w.elevation);
        rec.after_failure(step, meas);
    }
    let hs_components = st.sea.as_ref().map_or(0.0, |s| 4.0 * s.m0().sqrt());
    let mut out = rec.finish(vessel.thrusters.len(), hs_components);
    out.failure_time_s = st.failure.map_or(0.0, |f| f.time_s);
    out
}

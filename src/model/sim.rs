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

use std::collections::HashMap;
use std::f64::consts::PI;
use std::sync::{Arc, Mutex, OnceLock};

use super::allocation::Allocation;
use super::observer::{AxisFilter, AxisState};
use super::phasor::PhasorBank;
use super::synthesis::{signal, signals_of, Harmonics, SIGNALS};
use super::thrusters::{wrap, ThrustLoss, Thruster, ThrusterState};
use super::waves::{fft_len, FrequencyGrid, GridUse, SeaRealisation};
use super::{Condition, DpSystem, Holding, Settings, Synthesis, Vessel};
use crate::outcome::{Outcome, DIVERGED_HEADING_RAD, DIVERGED_POSITION_M};
use crate::rng::{draw, uniform_open, Stream};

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

/// Running sums of a scalar.
#[derive(Clone, Copy, Default)]
struct Moments {
    n: f64,
    sum: f64,
    sum2: f64,
}

impl Moments {
    fn add(&mut self, x: f64) {
        self.n += 1.0;
        self.sum += x;
        self.sum2 += x * x;
    }
    fn mean(&self) -> f64 {
        self.sum / self.n.max(1.0)
    }
    fn sd(&self) -> f64 {
        let m = self.mean();
        (self.sum2 / self.n.max(1.0) - m * m).max(0.0).sqrt()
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

/// Everything a realisation starts from, shared by the CPU loop and the GPU setup.
#[derive(Clone, Debug)]
pub struct Start {
    pub sea: Option<Arc<SeaRealisation>>,
    /// Wave components on the record's grid: per component, the elevation, Newman drift X, Y, N
    /// and WF motion x, y, psi coefficients.
    pub waves: Option<Harmonics<7>>,
    pub gust: Option<Harmonics<1>>,
    /// FFT length of the record's grid.
    pub n_fft: usize,
    /// Mean environmental load at the start (N, N, N m), body axes.
    pub mean_env: [f64; 3],
    /// Wave-drift damping (Aranha): drift force change per body velocity [X, Y, N] x [u, v]
    /// (N s/m, N s); zero unless the sea has `drift_damping`.
    pub drift_damping: [[f64; 2]; 3],
    /// Rest position of the CG (earth frame) and the initial CG position and heading.
    pub rest: [f64; 3],
    pub eta: [f64; 3],
    pub observer: [AxisState; 3],
    pub filters: Option<[AxisFilter; 3]>,
    pub integral: [f64; 3],
    pub thrusters: ThrusterState,
    /// The thruster failure of this realisation, in steps, if the DP has one.
    pub failure: Option<FailureSteps>,
}

/// When a realisation's thruster fails and when the DP knows (steps from the start).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FailureSteps {
    pub thruster: usize,
    /// The first step without the thruster's thrust.
    pub step: u64,
    /// The first step the allocator leaves it out.
    pub detected: u64,
    /// The failure time, `step` dt (s from the start).
    pub time_s: f64,
    /// The steps after `step` over which the transient is measured.
    pub observed: u64,
}

impl FailureSteps {
    /// The failure of `dp` in realisation `seed`: its time drawn uniformly in the window
    /// (`rng::Stream::Failure`, keyed to the campaign and wave seeds as every other draw).
    pub fn draw(dp: &DpSystem, settings: &Settings, seed: u32) -> Option<Self> {
        let f = dp.failure?;
        let u = uniform_open(draw(settings.campaign_seed, seed, Stream::Failure, 0)[0]);
        let t = f.window[0] + u * (f.window[1] - f.window[0]);
        let step = (t / settings.dt).round() as u64;
        Some(Self {
            thruster: f.thruster,
            step,
            detected: step + delay_steps(f.detection_delay, settings.dt) as u64,
            time_s: step as f64 * settings.dt,
            observed: (f.observe / settings.dt).round() as u64,
        })
    }
}

/// Drift coefficient (N/m^2 per axis) and measurement-point RAOs of each wave component
/// (docs/physics.md section 3). In a long-crested sea every realisation of a case has the same
/// components and direction, so these are computed once and kept in a small process-wide cache
/// (the entry holds its `Hydro`, so a key's address cannot be reused by another database).
fn sea_factors(vessel: &Vessel, omega: &[f64], direction: &[f64], long_crested: bool) -> Arc<SeaFactors> {
    let compute = || -> SeaFactors {
        omega
            .iter()
            .zip(direction)
            .map(|(&om, &dir)| {
                (
                    drift_coefficient(vessel, om, dir),
                    vessel.hydro.point_rao(om, dir, vessel.measurement_point),
                )
            })
            .collect()
    };
    if !long_crested || omega.is_empty() {
        return Arc::new(compute());
    }
    type Key = (usize, [u64; 3], [u64; 3], u64, u64, usize);
    static CACHE: OnceLock<Mutex<HashMap<Key, (Arc<crate::hydro::Hydro>, Arc<SeaFactors>)>>> = OnceLock::new();
    let mp = vessel.measurement_point.map(f64::to_bits);
    let key: Key = (
        Arc::as_ptr(&vessel.hydro) as usize,
        mp,
        vessel.drift_scale.map(f64::to_bits),
        direction[0].to_bits(),
        omega.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, w| {
            (h ^ w.to_bits()).wrapping_mul(0x0000_0100_0000_01b3)
        }),
        omega.len(),
    );
    let cache = CACHE.get_or_init(Default::default);
    if let Some((_, f)) = cache.lock().expect("sea factor cache").get(&key) {
        return f.clone();
    }
    let f = Arc::new(compute());
    let mut c = cache.lock().expect("sea factor cache");
    if c.len() >= 256 {
        c.clear();
    }
    c.insert(key, (vessel.hydro.clone(), f.clone()));
    f
}

type SeaFactors = Vec<([f64; 3], [crate::hydro::Complex; 3])>;

/// The vessel's mean drift coefficient (database value times the vessel's `drift_scale`).
fn drift_coefficient(vessel: &Vessel, omega: f64, theta: f64) -> [f64; 3] {
    let t = vessel.hydro.drift_coefficient(omega, theta);
    std::array::from_fn(|k| t[k] * vessel.drift_scale[k])
}

/// Wave-drift damping by Aranha's formula (Aranha 1994; docs/physics.md section 3), linearised in
/// the slow velocity: moving at `u_w` into a component's waves (u cos th + v sin th) changes its
/// mean drift by (w u_w / g) (4 T + w dT/dw) a^2 (the heading-derivative term is left out).
/// Returns dF/d[u, v] per axis, summed over the components of the realisation.
fn wave_drift_damping(vessel: &Vessel, omega: &[f64], sea: &SeaRealisation) -> [[f64; 2]; 3] {
    let g = vessel.hydro.gravity();
    let mut out = [[0.0; 2]; 3];
    for (i, &w) in omega.iter().enumerate() {
        let th = sea.direction[i];
        let a2 = sea.amplitude[i] * sea.amplitude[i];
        let t = drift_coefficient(vessel, w, th);
        let h = 1e-3 * w;
        let (tp, tm) = (
            drift_coefficient(vessel, w + h, th),
            drift_coefficient(vessel, w - h, th),
        );
        for k in 0..3 {
            let slope = (tp[k] - tm[k]) / (2.0 * h);
            let c = a2 * w / g * (4.0 * t[k] + w * slope);
            out[k][0] += c * th.cos();
            out[k][1] += c * th.sin();
        }
    }
    out
}

/// The drawn sea of wave seed `seed`: the realisation, its components on the record's grid,
/// the mean drift load sum a_i^2 T_i and the wave-drift damping (body axes).
struct DrawnWaves {
    sea: Option<Arc<SeaRealisation>>,
    waves: Option<Harmonics<7>>,
    mean_drift: [f64; 3],
    drift_damping: [[f64; 2]; 3],
}

/// What every wave seed of a case shares: the record's frequency grid, its frequencies (rad/s)
/// and the spectrum's mean square on it (m^2), made once for the seeds started together.
struct SeaGrid {
    grid: FrequencyGrid,
    omega: Vec<f64>,
    mean_squares: Vec<f64>,
}

impl SeaGrid {
    /// The case's grid and spectrum, if it has waves.
    fn of(cond: &Condition, settings: &Settings) -> Option<Self> {
        cond.waves.as_ref().map(|w| {
            let grid = FrequencyGrid::new(
                w.band[0],
                w.band[1],
                settings.dt,
                settings.total_steps(),
                w.components,
                settings.campaign_seed,
                GridUse::Waves,
            );
            Self {
                omega: (0..grid.len()).map(|i| grid.omega(i)).collect(),
                mean_squares: w.spectrum.mean_squares(&grid),
                grid,
            }
        })
    }
}

/// Wave coefficient buffers a thread keeps: a lane vector's eight and one more.
const KEEP_WAVE_COEFS: usize = 9;

thread_local! {
    /// Wave coefficient buffers handed back by [`recycle_waves`] (0.7 MB a seed of a 3-hour
    /// record, which glibc maps fresh each time: half the page faults of a lanes run).
    static WAVE_COEFS: std::cell::RefCell<Vec<Vec<[[f64; 2]; 7]>>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// Give the wave coefficients of a start whose signals are made back to this thread, for the
/// next [`start`] it draws (at most [`KEEP_WAVE_COEFS`] are kept).
pub fn recycle_waves(start: &mut Start) {
    if let Some(h) = start.waves.take() {
        WAVE_COEFS.with(|c| {
            let mut c = c.borrow_mut();
            if c.len() < KEEP_WAVE_COEFS {
                c.push(h.coefs);
            }
        });
    }
}

fn draw_waves(
    vessel: &Vessel,
    cond: &Condition,
    settings: &Settings,
    seed: u32,
    n_fft: usize,
    sea_grid: Option<&SeaGrid>,
) -> DrawnWaves {
    let mut sea = None;
    let mut mean_drift = [0.0; 3];
    let mut drift_damping = [[0.0; 2]; 3];
    debug_assert_eq!(
        cond.waves.is_some(),
        sea_grid.is_some(),
        "a sea grid for every case with waves"
    );
    let waves = cond.waves.as_ref().zip(sea_grid).map(|(w, g)| {
        let drawn = SeaRealisation::drawn(
            &g.mean_squares,
            &g.grid,
            w.direction,
            w.spreading.as_ref(),
            settings.campaign_seed,
            seed,
        );
        let s = &*drawn.sea;
        let omega = g.omega.clone();
        let factors = sea_factors(vessel, &omega, &s.direction, w.spreading.is_none());
        let mut coefs = WAVE_COEFS.with(|c| c.borrow_mut().pop()).unwrap_or_default();
        coefs.clear();
        coefs.extend((0..s.amplitude.len()).map(|i| {
            let c0 = drawn.phasor[i];
            let (t, h) = factors[i];
            let cm = |a: [f64; 2], b: [f64; 2]| [a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0]];
            [
                c0,
                [c0[0] * t[0], c0[1] * t[0]],
                [c0[0] * t[1], c0[1] * t[1]],
                [c0[0] * t[2], c0[1] * t[2]],
                cm(c0, h[0]),
                cm(c0, h[1]),
                cm(c0, h[2]),
            ]
        }));
        if w.drift_damping != 0.0 {
            drift_damping = wave_drift_damping(vessel, &omega, s).map(|r| r.map(|x| x * w.drift_damping));
        }
        sea = Some(drawn.sea.clone());
        mean_drift = (0..omega.len()).fold([0.0; 3], |acc, i| {
            let a2 = sea.as_ref().map_or(0.0, |x| x.amplitude[i] * x.amplitude[i]);
            std::array::from_fn(|k| acc[k] + a2 * factors[i].0[k])
        });
        Harmonics {
            n_fft,
            omega,
            bins: g.grid.bins.clone(),
            coefs,
        }
    });
    DrawnWaves {
        sea,
        waves,
        mean_drift,
        drift_damping,
    }
}

/// The NPD gust components of wave seed `seed` (random amplitudes and phases), if the wind has
/// gusts.
fn draw_gusts(cond: &Condition, settings: &Settings, seed: u32, n_fft: usize) -> Option<Harmonics<1>> {
    let steps = settings.total_steps();
    cond.wind.as_ref().and_then(|w| w.gust.as_ref()).map(|g| {
        let [lo, hi] = g.band();
        let grid = FrequencyGrid::new(
            lo,
            hi,
            settings.dt,
            steps,
            g.components,
            settings.campaign_seed,
            GridUse::Gust,
        );
        let coefs = (0..grid.len())
            .map(|i| {
                let a = g.amplitude(grid.omega(i), grid.bin_width);
                let r = draw(settings.campaign_seed, seed, Stream::Gust, i as u32);
                let amp = a * (-uniform_open(r[0]).ln()).sqrt();
                let (sn, cs) = (2.0 * PI * uniform_open(r[1])).sin_cos();
                [[amp * cs, amp * sn]]
            })
            .collect();
        Harmonics {
            n_fft,
            omega: (0..grid.len()).map(|i| grid.omega(i)).collect(),
            bins: grid.bins,
            coefs,
        }
    })
}

/// The mean wind (no gusts) and current loads on the vessel at rest at zero heading (body axes;
/// N, N, N m), from the same wind and hull-load functions the time loop uses.
fn steady_loads(vessel: &Vessel, cond: &Condition) -> [f64; 3] {
    let env = Environment::with_signals(
        vessel,
        cond,
        Signals::Record {
            steps: Default::default(),
            next: 0,
        },
    );
    let level = Rot::of(0.0);
    let wind = env.wind_load(cond.wind.as_ref().map_or(0.0, |w| w.speed), &level, [0.0; 3]);
    let hull = env.hull_load(env.relative_velocity(&level, [0.0; 3]), [0.0; 3]);
    std::array::from_fn(|k| wind[k] + hull[k])
}

/// Directions per component of a spread sea at which its expected drift is taken (stratified
/// quantiles of the spreading function).
const SPREAD_QUANTILES: usize = 64;

/// The environment's expected mean load on the vessel held at rest at zero heading (body axes;
/// N, N, N m): the mean wave drift sum 2 S(w_i) dw T(w_i, theta) over the record's frequency grid
/// (E[a_i^2] = 2 S dw; spread seas averaged over the spreading function), plus the mean wind and
/// current loads of [`steady_loads`]. No DP loop and no thrust losses: what a static
/// (DNV-ST-0111 Level 1-style) capability calculation balances (docs/physics.md section 11).
pub fn mean_environment_load(vessel: &Vessel, cond: &Condition, settings: &Settings) -> [f64; 3] {
    let mut load = steady_loads(vessel, cond);
    if let (Some(w), Some(g)) = (&cond.waves, SeaGrid::of(cond, settings)) {
        let directions: Vec<f64> = match &w.spreading {
            None => vec![w.direction],
            Some(sp) => (0..SPREAD_QUANTILES)
                .map(|k| w.direction + sp.sample((k as f64 + 0.5) / SPREAD_QUANTILES as f64))
                .collect(),
        };
        for (&omega, &mean_square) in g.omega.iter().zip(&g.mean_squares) {
            for th in &directions {
                let t = drift_coefficient(vessel, omega, *th);
                for k in 0..3 {
                    load[k] += mean_square * t[k] / directions.len() as f64;
                }
            }
        }
    }
    load
}

/// Draw the sea and gusts of wave seed `seed` and put the vessel at the static equilibrium of
/// the mean loads (mean drift sum a_i^2 T_i, mean wind, current), with the DP already holding it.
pub fn start(vessel: &Vessel, cond: &Condition, settings: &Settings, seed: u32) -> Start {
    start_on(vessel, cond, settings, seed, SeaGrid::of(cond, settings).as_ref())
}

/// [`start`] of each of `seeds`, the case's sea grid made once.
pub fn starts(vessel: &Vessel, cond: &Condition, settings: &Settings, seeds: &[u32]) -> Vec<Start> {
    let sea_grid = SeaGrid::of(cond, settings);
    seeds
        .iter()
        .map(|&s| start_on(vessel, cond, settings, s, sea_grid.as_ref()))
        .collect()
}

fn start_on(vessel: &Vessel, cond: &Condition, settings: &Settings, seed: u32, sea_grid: Option<&SeaGrid>) -> Start {
    let n_fft = fft_len(settings.total_steps());
    let DrawnWaves {
        sea,
        waves,
        mean_drift,
        drift_damping,
    } = draw_waves(vessel, cond, settings, seed, n_fft, sea_grid);
    let gust = draw_gusts(cond, settings, seed, n_fft);
    let steady = steady_loads(vessel, cond);
    let mut mean_env = mean_drift;
    for k in 0..3 {
        mean_env[k] += steady[k];
    }
    // Earth origin: the measurement point at rest; the CG rests at -r_mp.
    let rmp = [vessel.measurement_point[0], vessel.measurement_point[1]];
    let rest = [-rmp[0], -rmp[1], 0.0];
    let (stiffness, integral_action) = match &cond.holding {
        Holding::Dp(dp) => (dp.gains.p, dp.gains.i.iter().any(|&k| k > 0.0)),
        Holding::Mooring { stiffness } => (*stiffness, false),
    };
    let offset = settings.initial_offset.unwrap_or_else(|| {
        if integral_action {
            [0.0; 3]
        } else {
            std::array::from_fn(|k| {
                if stiffness[k] > 0.0 {
                    mean_env[k] / stiffness[k]
                } else {
                    0.0
                }
            })
        }
    });
    let eta = [rest[0] + offset[0], rest[1] + offset[1], offset[2]];
    let p = Rot::of(eta[2]).apply(rmp);
    let mp0 = [eta[0] + p[0], eta[1] + p[1], eta[2]];
    // The observer starts at the equilibrium: LF estimate at the offset, bias holding the mean
    // load (earth frame; heading is zero at the start).
    // (Without a bias state the observer starts with none.)
    let observer = std::array::from_fn(|k| {
        let bias = match &cond.holding {
            Holding::Dp(d) if !d.observer[k].bias => 0.0,
            _ => mean_env[k],
        };
        AxisState::at_equilibrium(mp0[k], bias)
    });
    let mut integral = [0.0; 3];
    let n_thr = vessel.thrusters.len();
    let mut thrusters = ThrusterState::new(n_thr);
    let mut filters = None;
    if let Holding::Dp(d) = &cond.holding {
        filters = Some(std::array::from_fn(|k| AxisFilter::cached(&d.observer[k], settings.dt)));
        // Integral action starts already holding the mean load.
        for k in 0..3 {
            if d.gains.i[k] > 0.0 {
                let bound = d.integral_bound(k);
                integral[k] = (-mean_env[k] / d.gains.i[k]).clamp(-bound, bound);
            }
        }
        let mut alloc = Allocation::default();
        d.allocator.allocate(
            [-mean_env[0], -mean_env[1], -mean_env[2]],
            &vec![0.0; n_thr],
            &mut alloc,
        );
        thrusters.settle(&vessel.thrusters, &alloc.thrust, &alloc.azimuth);
    }
    let failure = match &cond.holding {
        Holding::Dp(d) => FailureSteps::draw(d, settings, seed),
        Holding::Mooring { .. } => None,
    };
    Start {
        sea,
        waves,
        gust,
        n_fft,
        mean_env,
        drift_damping,
        rest,
        eta,
        observer,
        filters,
        integral,
        thrusters,
        failure,
    }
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

/// The DP system's state between steps: observer, integral, the delayed measurements, the
/// allocation and the thrusters.
struct DpLoop<'a> {
    dp: &'a DpSystem,
    filters: [AxisFilter; 3],
    obs: [AxisState; 3],
    integral: [f64; 3],
    delay: DelayLine<[f64; 3]>,
    alloc: Allocation,
    thr: ThrusterState,
    inflow_on: bool,
    failure: Option<FailureSteps>,
}

/// The LF state of the measurement point, earth frame: position and heading (m, m, rad) and
/// their rates (m/s, m/s, rad/s).
#[derive(Clone, Copy)]
struct LfState {
    position: [f64; 3],
    velocity: [f64; 3],
}

/// The true LF state of the measurement point `rmp` (body axes) of a vessel at `eta` moving
/// with body velocities `nu`: what an ideal observer gives the controller.
fn lf_truth(eta: [f64; 3], nu: [f64; 3], r_psi: &Rot, rmp: [f64; 2]) -> LfState {
    let p = r_psi.apply(rmp);
    let v = r_psi.apply([nu[0] - nu[2] * rmp[1], nu[1] + nu[2] * rmp[0]]);
    LfState {
        position: [eta[0] + p[0], eta[1] + p[1], eta[2]],
        velocity: [v[0], v[1], nu[2]],
    }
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

/// A measurement-to-thrust delay line of whole steps: a ring buffer filled with the first value.
pub(super) struct DelayLine<T> {
    ring: Vec<T>,
    /// Where this step's value goes (the step modulo the ring's length).
    at: usize,
}

impl<T> Default for DelayLine<T> {
    fn default() -> Self {
        Self {
            ring: Vec::new(),
            at: 0,
        }
    }
}

impl<T: Copy> DelayLine<T> {
    /// Put in this step's value `now`; returns the value of `steps` steps ago (`now` itself for
    /// 0, and the first value until that many steps have passed).
    #[inline(always)]
    pub(super) fn pass(&mut self, now: T, steps: usize) -> T {
        if self.ring.is_empty() {
            self.ring = vec![now; steps + 1];
        }
        self.ring[self.at] = now;
        self.at = if self.at + 1 == self.ring.len() { 0 } else { self.at + 1 };
        self.ring[self.at]
    }
}

impl DpLoop<'_> {
    /// The sensed measurement: `meas` with the heading sensor's offset, `control_delay` ago (a
    /// ring buffer filled with the first measurement).
    fn delayed(&mut self, meas: [f64; 3], dt: f64) -> [f64; 3] {
        let now = [meas[0], meas[1], meas[2] + self.dp.heading_offset];
        self.delay.pass(now, delay_steps(self.dp.control_delay, dt))
    }

    /// The control law: the LF state of the measurement point (the Kalman update on the sensed
    /// measurement, or with `ideal_observer` the true LF state `truth`), PD(+I) on it in body
    /// axes less the wind feedforward `ff`, and the observer's time update with the demand (earth
    /// frame). Returns the demand tau (body axes).
    fn control(&mut self, sensed: [f64; 3], truth: &LfState, ff: [f64; 3], dt: f64) -> [f64; 3] {
        let state = if self.dp.ideal_observer {
            *truth
        } else {
            for k in 0..3 {
                let mut innov = sensed[k] - self.obs[k].predicted_measurement();
                if k == 2 {
                    innov = wrap(innov);
                }
                self.obs[k].update(&self.filters[k], innov);
            }
            LfState {
                position: std::array::from_fn(|k| self.obs[k].lf_position()),
                velocity: std::array::from_fn(|k| self.obs[k].lf_velocity()),
            }
        };
        let psi_hat = state.position[2];
        let r_hat = Rot::of(psi_hat);
        let e = r_hat.apply_t([-state.position[0], -state.position[1]]);
        let e = [e[0], e[1], wrap(-psi_hat)];
        let v = r_hat.apply_t([state.velocity[0], state.velocity[1]]);
        let v = [v[0], v[1], state.velocity[2]];
        let g = &self.dp.gains;
        let mut tau = [0.0; 3];
        for k in 0..3 {
            if g.i[k] > 0.0 {
                let bound = self.dp.integral_bound(k);
                self.integral[k] = (self.integral[k] + e[k] * dt).clamp(-bound, bound);
            }
            tau[k] = g.p[k] * e[k] - g.d[k] * v[k] + g.i[k] * self.integral[k] - ff[k];
        }
        if !self.dp.ideal_observer {
            // The DP predicts with its own demand, rotated to the earth frame.
            let te = r_hat.apply([tau[0], tau[1]]);
            let te = [te[0], te[1], tau[2]];
            for k in 0..3 {
                self.obs[k].predict(&self.filters[k], te[k]);
            }
        }
        tau
    }

    /// Allocate the demand over the thrusters (from their present azimuths; without a failed
    /// thruster once the DP has detected its loss at `step`) and record the commanded
    /// utilisations.
    fn allocate(&mut self, tau: [f64; 3], vessel: &Vessel, step: u64, rec: &mut Record) {
        let excluded = self.failure.filter(|f| step >= f.detected).map(|f| f.thruster);
        self.dp
            .allocator
            .allocate_without(tau, &self.thr.azimuth, excluded, &mut self.alloc);
        for (i, t) in vessel.thrusters.iter().enumerate() {
            rec.utilisation(i, self.alloc.thrust[i] / t.max_thrust);
        }
    }

    /// Step the thrusters toward the allocation (azimuth slew, rpm lag, losses with each
    /// thruster's inflow velocity in `thr.inflow`) and record the power proxy and azimuth travel; returns the
    /// delivered force (body axes).
    /// From the failure `step` on, the failed thruster is stopped: no rpm, no thrust.
    fn thrusters(&mut self, vessel: &Vessel, dt: f64, step: u64, rec: &mut Record) -> [f64; 3] {
        if let Some(f) = self.failure.filter(|f| step >= f.step) {
            self.thr.rps[f.thruster] = 0.0;
            self.alloc.thrust[f.thruster] = 0.0;
        }
        let n_thr = vessel.thrusters.len();
        let mut before = [0.0; super::MAX_THRUSTERS];
        before[..n_thr].copy_from_slice(&self.thr.azimuth);
        let a = &self.alloc;
        let delivered = self.thr.step_with_directions(
            &vessel.thrusters,
            &self.dp.losses,
            &a.thrust,
            &a.azimuth,
            Some(&a.direction),
            self.dp.slew_policy,
            dt,
        );
        rec.thrusters(&self.thr, &before[..n_thr]);
        delivered
    }
}

/// What [`Record::step`] accumulates: the recorded steps `n`; the sums and sums of squares of
/// -force X, Y, N, -delivered X, Y, N, position x, y, heading (deg) and elevation, in that
/// order; the maxima of |force|, radius, |heading| (deg), |x| and |y|; the steps outside the
/// exceedance radius.
pub(super) struct StepSums {
    pub n: f64,
    pub sum: [f64; 10],
    pub sum2: [f64; 10],
    pub max: [f64; 5],
    pub outside: u64,
}

/// The running statistics of the recorded steps (after warm-up); the lanes engine keeps one per
/// lane.
pub(super) struct Record {
    pub(super) recording: bool,
    fm: [Moments; 3],
    dm: [Moments; 3],
    pm: [Moments; 2],
    hm: Moments,
    em: Moments,
    power: Moments,
    util_sum: [f64; super::MAX_THRUSTERS],
    outside: u64,
    r_out: f64,
    /// The failure step, the steps observed after it, and dt, for the transient statistics.
    pub(super) failure: Option<(u64, u64, f64)>,
    out: Outcome,
}

impl Record {
    pub(super) fn new(r_out: f64) -> Self {
        Self {
            recording: false,
            fm: Default::default(),
            dm: Default::default(),
            pm: Default::default(),
            hm: Moments::default(),
            em: Moments::default(),
            power: Moments::default(),
            util_sum: [0.0; super::MAX_THRUSTERS],
            outside: 0,
            r_out,
            failure: None,
            out: Outcome::default(),
        }
    }

    /// Thruster `i`'s commanded utilisation (its peak over the whole record, warm-up included;
    /// mean and per-thruster peak over the recorded steps).
    fn utilisation(&mut self, i: usize, u: f64) {
        self.out.max_thrust_utilisation = self.out.max_thrust_utilisation.max(u);
        if self.recording {
            self.util_sum[i] += u;
            self.out.thruster_peak_utilisation[i] = self.out.thruster_peak_utilisation[i].max(u);
        }
    }

    /// Azimuth travel since `before` (deg) and the power proxy sum (k n^2)^1.5.
    fn thrusters(&mut self, thr: &ThrusterState, before: &[f64]) {
        if !self.recording {
            return;
        }
        let mut p = 0.0;
        for (i, b0) in before.iter().enumerate() {
            self.out.azimuth_travel_deg += wrap(thr.azimuth[i] - b0).abs().to_degrees();
            let b = thr.bollard(i);
            p += b * b.sqrt();
        }
        self.power.add(p);
    }

    /// Utilisation statistics kept elsewhere (the lanes engine's): the peak over the record
    /// and, per thruster, the sum and peak over the recorded steps.
    pub(super) fn add_utilisation(&mut self, max: f64, sums: &[f64], peaks: &[f64]) {
        self.out.max_thrust_utilisation = self.out.max_thrust_utilisation.max(max);
        for (i, (s, p)) in sums.iter().zip(peaks).enumerate() {
            self.util_sum[i] += s;
            self.out.thruster_peak_utilisation[i] = self.out.thruster_peak_utilisation[i].max(*p);
        }
    }

    /// A recorded step's azimuth travel (deg, all thrusters) and power proxy, summed by the
    /// caller as [`Record::thrusters`] sums them.
    pub(super) fn thruster_step(&mut self, travel_deg: f64, power: f64) {
        if self.recording {
            self.out.azimuth_travel_deg += travel_deg;
            self.power.add(power);
        }
    }

    /// One recorded step: stationkeeping and delivered force (body axes), the measurement
    /// point and the wave elevation.
    pub(super) fn step(&mut self, station_force: [f64; 3], delivered: [f64; 3], meas: [f64; 3], elevation: f64) {
        if !self.recording {
            return;
        }
        let out = &mut self.out;
        for k in 0..3 {
            self.fm[k].add(-station_force[k]);
            self.dm[k].add(-delivered[k]);
        }
        self.pm[0].add(meas[0]);
        self.pm[1].add(meas[1]);
        self.hm.add(meas[2].to_degrees());
        self.em.add(elevation);
        out.max_force = out
            .max_force
            .max((station_force[0].powi(2) + station_force[1].powi(2)).sqrt());
        out.radius_max = out.radius_max.max((meas[0] * meas[0] + meas[1] * meas[1]).sqrt());
        out.max_heading_deg = out.max_heading_deg.max(meas[2].to_degrees().abs());
        out.max_excursion[0] = out.max_excursion[0].max(meas[0].abs());
        out.max_excursion[1] = out.max_excursion[1].max(meas[1].abs());
        if meas[0] * meas[0] + meas[1] * meas[1] > self.r_out * self.r_out {
            self.outside += 1;
        }
    }

    /// [`Record::step`]'s sums and maxima accumulated elsewhere (the lanes engine's, by the same
    /// additions in the same order), in place of calling `step`.
    pub(super) fn set_step_sums(&mut self, s: &StepSums) {
        let m = |k: usize| Moments {
            n: s.n,
            sum: s.sum[k],
            sum2: s.sum2[k],
        };
        self.fm = [m(0), m(1), m(2)];
        self.dm = [m(3), m(4), m(5)];
        self.pm = [m(6), m(7)];
        self.hm = m(8);
        self.em = m(9);
        let out = &mut self.out;
        [out.max_force, out.radius_max, out.max_heading_deg] = [s.max[0], s.max[1], s.max[2]];
        out.max_excursion = [s.max[3], s.max[4]];
        self.outside = s.outside;
    }

    /// The transient after a thruster failure, over the observed steps from the failure on: the
    /// largest radius, and the recovery time (from the failure to the end of the last observed
    /// step outside the exceedance radius; 0 if it never leaves). A recorded step only, like
    /// every statistic.
    pub(super) fn after_failure(&mut self, step: u64, meas: [f64; 3]) {
        let Some((at, _, dt)) = self
            .failure
            .filter(|&(at, observed, _)| self.recording && step >= at && step < at + observed)
        else {
            return;
        };
        let r2 = meas[0] * meas[0] + meas[1] * meas[1];
        let out = &mut self.out;
        out.radius_max_after_failure = out.radius_max_after_failure.max(r2.sqrt());
        if r2 > self.r_out * self.r_out {
            out.recovery_time_s = out.recovery_time_s.max((step + 1 - at) as f64 * dt);
        }
    }

    /// The outcome of the record: means, SDs and maxima; `hs_components` from the drawn sea.
    pub(super) fn finish(self, n_thr: usize, hs_components: f64) -> Outcome {
        let (fm, dm, pm, hm) = (&self.fm, &self.dm, &self.pm, &self.hm);
        let mut out = self.out;
        out.mean_force = std::array::from_fn(|k| fm[k].mean());
        out.sd_force = std::array::from_fn(|k| fm[k].sd());
        out.mean_delivered = std::array::from_fn(|k| dm[k].mean());
        out.mean_position = [pm[0].mean(), pm[1].mean()];
        out.sd_position_xy = [pm[0].sd(), pm[1].sd()];
        out.sd_position = (pm[0].sd().powi(2) + pm[1].sd().powi(2)).sqrt();
        out.sd_heading_deg = hm.sd();
        out.mean_heading_deg = hm.mean();
        out.time_outside_radius = self.outside as f64 / hm.n.max(1.0);
        out.mean_power_proxy = self.power.mean();
        for i in 0..n_thr {
            out.thruster_mean_utilisation[i] = self.util_sum[i] / hm.n.max(1.0);
        }
        out.hs_components = hs_components;
        out.hs_record = 4.0 * self.em.sd();
        out
    }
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
        (Holding::Dp(dp), Some(filters)) => Some(DpLoop {
            dp: dp.as_ref(),
            filters,
            obs: st.observer,
            integral: st.integral,
            delay: DelayLine::default(),
            alloc: Allocation::default(),
            thr: st.thrusters.clone(),
            inflow_on: dp.losses.iter().any(|l| matches!(l, ThrustLoss::Inflow { .. })),
            failure: st.failure,
        }),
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
                let tau = l.control(sensed, &lf_truth(eta, nu, &r_psi, rmp), ff, dt);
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

//! Everything a realisation starts from: the sea drawn for its seed (amplitudes, phases,
//! directions, the RAO and drift factors per component), the gusts, the steady loads and the
//! static equilibrium it starts at (docs/physics.md sections 3, 5).

use std::collections::HashMap;
use std::f64::consts::PI;
use std::sync::{Arc, Mutex, OnceLock};

use super::*;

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
    /// The failed thrusters' mask ([`crate::model::ThrusterFailure::thrusters`]).
    pub thrusters: u32,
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
            thrusters: f.thrusters,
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

/// A gust's components as every seed of a case shares them: frequencies (rad/s), FFT bins and
/// the spectrum's RMS-equivalent amplitudes (`Gust::amplitude`).
struct GustGrid {
    omega: Vec<f64>,
    bins: Vec<usize>,
    amplitude: Vec<f64>,
}

/// What a [`GustGrid`] depends on, to the bit.
type GustKey = (u64, u64, u64, u64, Option<usize>, u64, u64, u64);

thread_local! {
    /// The last gust grid this thread made: the seeds of a case (a lane vector, a round of a
    /// study) share it, so its spectrum's 4 powf a component are evaluated once, not per seed.
    static GUST_GRID: std::cell::RefCell<Option<(GustKey, Arc<GustGrid>)>> = const { std::cell::RefCell::new(None) };
}

/// The gust grid of `g` on the record of `settings` (made once per thread and case).
fn gust_grid(g: &crate::model::Gust, settings: &Settings) -> Arc<GustGrid> {
    let steps = settings.total_steps();
    let key: GustKey = (
        g.mean_speed_fs.to_bits(),
        g.height_fs.to_bits(),
        g.to_full.length.to_bits(),
        g.to_full.density.to_bits(),
        g.components,
        settings.dt.to_bits(),
        steps,
        settings.campaign_seed,
    );
    GUST_GRID.with(|cache| {
        if let Some((k, grid)) = cache.borrow().as_ref() {
            if *k == key {
                return grid.clone();
            }
        }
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
        let made = Arc::new(GustGrid {
            omega: (0..grid.len()).map(|i| grid.omega(i)).collect(),
            amplitude: (0..grid.len())
                .map(|i| g.amplitude(grid.omega(i), grid.bin_width))
                .collect(),
            bins: grid.bins,
        });
        *cache.borrow_mut() = Some((key, made.clone()));
        made
    })
}

/// The NPD gust components of wave seed `seed` (random amplitudes and phases), if the wind has
/// gusts.
fn draw_gusts(cond: &Condition, settings: &Settings, seed: u32, n_fft: usize) -> Option<Harmonics<1>> {
    cond.wind.as_ref().and_then(|w| w.gust.as_ref()).map(|g| {
        let grid = gust_grid(g, settings);
        let coefs = grid
            .amplitude
            .iter()
            .enumerate()
            .map(|(i, &a)| {
                let r = draw(settings.campaign_seed, seed, Stream::Gust, i as u32);
                let amp = a * (-uniform_open(r[0]).ln()).sqrt();
                let (sn, cs) = (2.0 * PI * uniform_open(r[1])).sin_cos();
                [[amp * cs, amp * sn]]
            })
            .collect();
        Harmonics {
            n_fft,
            omega: grid.omega.clone(),
            bins: grid.bins.clone(),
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

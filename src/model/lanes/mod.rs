//! The lanes engine: up to [`LANES`] realisations of one case stepped in lockstep, the state of
//! each quantity one lane vector (structure of arrays), so the DP loop's arithmetic runs as SIMD
//! across realisations as a GPU warp runs it (issue 20; ARCHITECTURE.md).
//!
//! It computes what the reference `model::sim::simulate` computes, step for step and under the
//! same names (`sense`, `delayed`, `control`, `allocate`, `thrusters`, `loads`, `integrate`,
//! record), with two differences of round-off size: sin/cos, atan2 and ln are branch-free
//! Cephes approximations (`simd`, within 2 ulp), and what branches in the reference is a mask.
//! Each lane's arithmetic depends on its own realisation only (a lane's result does not depend
//! on which realisations share its vector or how many), so results are identical for any
//! thread count, batch or shard. `tests/lanes.rs` checks every outcome column against the
//! reference.
//!
//! The reference keeps what this engine does not run: the direct sums of the sea
//! (`Synthesis::DirectSum`/`DirectTrig`) and traces.

mod allocate;
mod dp;
mod loads;
pub mod simd;

pub use simd::LANES;

use dp::{DpLanes, LfState};
use loads::{coriolis, diverged, mooring, Hull, Rot};
use simd::{vecs, M, V};

use super::sim::{inverse3, recycle_waves, starts, Record, Start, StepSums};
use super::synthesis::{signal, signals_of, Table, SIGNALS};
use super::{Condition, Holding, Settings, Synthesis, Vessel};
use crate::outcome::Outcome;

/// Whether the lanes engine runs a case with these settings (the record's signals by FFT).
pub fn runs(settings: &Settings) -> bool {
    settings.synthesis == Synthesis::Fft
}

/// A compilation of the engine: the same IEEE operations (and the same explicit fused
/// multiply-adds) for an instruction set, so every build gives the same bits (`tests/lanes.rs`
/// compares them); a wider one only runs faster.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Build {
    /// Any target; the multiply-adds by libm's exact `fma`.
    Portable,
    /// x86-64 AVX2 and FMA: a lane vector is two 256-bit registers.
    Avx2,
    /// x86-64 AVX-512 (F, DQ, VL) and FMA: a lane vector is one 512-bit register, and 32
    /// registers hold the step's state with fewer spills (on the Zen 4 VM, which splits 512-bit
    /// operations in two: about 12% less CPU time a bench than AVX2 in its slow hours, the same
    /// in its fast ones; BENCHMARKS.md).
    Avx512,
}

impl Build {
    /// Every build, narrowest first.
    pub const ALL: [Build; 3] = [Build::Portable, Build::Avx2, Build::Avx512];

    /// Whether this CPU runs it.
    pub fn available(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            use std::is_x86_feature_detected as has;
            match self {
                Build::Portable => true,
                Build::Avx2 => has!("avx2") && has!("fma"),
                Build::Avx512 => has!("avx512f") && has!("avx512dq") && has!("avx512vl") && has!("fma"),
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            self == Build::Portable
        }
    }

    /// The widest build this CPU runs (what [`simulate`] uses).
    pub fn best() -> Build {
        static BEST: std::sync::OnceLock<Build> = std::sync::OnceLock::new();
        *BEST.get_or_init(|| {
            Build::ALL
                .into_iter()
                .rev()
                .find(|b| b.available())
                .unwrap_or(Build::Portable)
        })
    }

    /// Its name on the command line (`dpmc bench --simd`) and in bench lines.
    pub fn name(self) -> &'static str {
        match self {
            Build::Portable => "portable",
            Build::Avx2 => "avx2",
            Build::Avx512 => "avx512",
        }
    }
}

/// Simulate wave seeds `seeds` (1 to [`LANES`]) of one case together on the widest build
/// ([`Build::best`]); the outcomes in the seeds' order. A vector not full is padded with the
/// last seed (its result discarded).
pub fn simulate(vessel: &Vessel, cond: &Condition, settings: &Settings, seeds: &[u32]) -> Vec<Outcome> {
    simulate_on(Build::best(), vessel, cond, settings, seeds)
}

/// [`simulate`] on the build `build`, which must be [`Build::available`].
pub fn simulate_on(
    build: Build,
    vessel: &Vessel,
    cond: &Condition,
    settings: &Settings,
    seeds: &[u32],
) -> Vec<Outcome> {
    assert!(
        !seeds.is_empty() && seeds.len() <= LANES && runs(settings),
        "lanes::simulate takes 1 to {LANES} seeds of an FFT-synthesised case"
    );
    assert!(
        build.available(),
        "this CPU does not run the lanes engine's {} build",
        build.name()
    );
    match build {
        Build::Portable => run(vessel, cond, settings, seeds),
        // SAFETY: the CPU has the build's instruction set, asserted just above.
        #[cfg(target_arch = "x86_64")]
        Build::Avx2 => unsafe { simulate_avx2(vessel, cond, settings, seeds) },
        #[cfg(target_arch = "x86_64")]
        Build::Avx512 => unsafe { simulate_avx512(vessel, cond, settings, seeds) },
        #[cfg(not(target_arch = "x86_64"))]
        _ => unreachable!("only the portable build is available off x86-64"),
    }
}

/// The engine compiled for AVX2 and FMA (4 f64 a register, two a lane vector).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn simulate_avx2(vessel: &Vessel, cond: &Condition, settings: &Settings, seeds: &[u32]) -> Vec<Outcome> {
    run(vessel, cond, settings, seeds)
}

/// The engine compiled for AVX-512 F/DQ/VL and FMA (8 f64 a register: one a lane vector).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
unsafe fn simulate_avx512(vessel: &Vessel, cond: &Condition, settings: &Settings, seeds: &[u32]) -> Vec<Outcome> {
    run(vessel, cond, settings, seeds)
}

/// Per lane: the value of `f` of each lane's start.
fn per_lane(starts: &[Start], f: impl Fn(&Start) -> f64) -> V {
    V(std::array::from_fn(|i| f(&starts[i])))
}

/// The signals of step `step` of every lane's record, one lane vector per signal.
#[inline(always)]
fn signals_at(tables: &[Table], step: usize) -> [V; SIGNALS] {
    let mut out = [V::zero(); SIGNALS];
    for (i, t) in tables.iter().enumerate().take(LANES) {
        if let Some(row) = t.get(step) {
            for k in 0..SIGNALS {
                out[k].0[i] = row[k];
            }
        }
    }
    out
}

/// `Record::step`'s sums and maxima as lane vectors: the same additions in the same order per
/// lane, so each lane's the same bits as its own `Record::step` would give.
struct LaneSums {
    n: f64,
    sum: [V; 10],
    sum2: [V; 10],
    max: [V; 5],
    outside: V,
    r_out2: f64,
}

impl LaneSums {
    fn new(r_out: f64) -> Self {
        Self {
            n: 0.0,
            sum: [V::zero(); 10],
            sum2: [V::zero(); 10],
            max: [V::zero(); 5],
            outside: V::zero(),
            r_out2: r_out * r_out,
        }
    }

    /// One recorded step (`Record::step`).
    #[inline(always)]
    fn step(&mut self, force: &[V; 3], delivered: &[V; 3], meas: &[V; 3], elevation: V) {
        let heading = meas[2] * (180.0 / std::f64::consts::PI);
        let x = [
            -force[0],
            -force[1],
            -force[2],
            -delivered[0],
            -delivered[1],
            -delivered[2],
            meas[0],
            meas[1],
            heading,
            elevation,
        ];
        self.n += 1.0;
        for k in 0..10 {
            self.sum[k] += x[k];
            self.sum2[k] = x[k].mul_add(x[k], self.sum2[k]);
        }
        let r2 = V::hypot2(meas[0], meas[1]);
        let m = [
            V::hypot2(force[0], force[1]).sqrt(),
            r2.sqrt(),
            heading.abs(),
            meas[0].abs(),
            meas[1].abs(),
        ];
        for k in 0..5 {
            self.max[k] = self.max[k].max(m[k]);
        }
        self.outside += r2.gt(V::splat(self.r_out2)).select(V::splat(1.0), V::zero());
    }

    /// Lane `i`'s sums, for its record.
    fn lane(&self, i: usize) -> StepSums {
        StepSums {
            n: self.n,
            sum: self.sum.map(|v| v.0[i]),
            sum2: self.sum2.map(|v| v.0[i]),
            max: self.max.map(|v| v.0[i]),
            outside: self.outside.0[i] as u64,
        }
    }
}

/// Lane `i` of a 3-vector.
fn at(v: &[V; 3], i: usize) -> [f64; 3] {
    [v[0].0[i], v[1].0[i], v[2].0[i]]
}

#[inline(always)]
fn run(vessel: &Vessel, cond: &Condition, settings: &Settings, seeds: &[u32]) -> Vec<Outcome> {
    let dt = settings.dt;
    let steps = settings.total_steps() as usize;
    let mut starts: Vec<Start> = starts(vessel, cond, settings, seeds);
    let mut tables: Vec<Table> = starts
        .iter()
        .map(|s| signals_of(s.n_fft, steps, s.waves.as_ref(), s.gust.as_ref()))
        .collect();
    // The coefficients are in the tables now: their buffers go to the next vector's draws.
    for s in &mut starts {
        recycle_waves(s);
    }
    while starts.len() < LANES {
        starts.push(starts[seeds.len() - 1].clone());
        tables.push(tables[seeds.len() - 1].clone());
    }
    let hull = Hull::new(vessel, cond);
    let m_inv = inverse3(vessel.mass_matrix());
    let rmp = [vessel.measurement_point[0], vessel.measurement_point[1]];
    let mut eta: [V; 3] = std::array::from_fn(|k| per_lane(&starts, |s| s.eta[k]));
    let mut nu = [V::zero(); 3];
    let wdd: [[V; 2]; 3] =
        std::array::from_fn(|k| std::array::from_fn(|j| per_lane(&starts, |s| s.drift_damping[k][j])));
    let rest = starts[0].rest;
    let mut dp = match &cond.holding {
        Holding::Dp(d) => Some(DpLanes::new(d, vessel, &starts, dt)),
        Holding::Mooring { .. } => None,
    };
    let warm = settings.warmup_steps();
    let total = warm + settings.record_steps();
    let mut recs: Vec<Record> = starts
        .iter()
        .map(|s| {
            let mut r = Record::new(settings.exceedance_radius);
            r.failure = s.failure.map(|f| (f.step, f.observed, dt));
            r
        })
        .collect();
    let mut sums = LaneSums::new(settings.exceedance_radius);
    let failures = starts.iter().any(|s| s.failure.is_some());
    let mut alive = M::splat(true);
    let mut out: [Option<Outcome>; LANES] = Default::default();
    let mut prev_motion = [V::zero(); 3];
    for step in 0..total {
        let t = step as f64 * dt;
        let recording = step >= warm;
        for r in &mut recs {
            r.recording = recording;
        }
        let sig = signals_at(&tables, step as usize);
        let motion = [sig[signal::MOTION], sig[signal::MOTION + 1], sig[signal::MOTION + 2]];
        let wind_speed = hull.wind_speed(sig[signal::GUST]);
        let r_psi = Rot::of(eta[2]);
        let meas = sense(&eta, &r_psi, rmp, motion);
        let wind = hull.wind_load(wind_speed, &r_psi, &nu);
        let nu_r = hull.relative_velocity(&r_psi, &nu);
        let (hold, station_force) = match (&cond.holding, dp.as_mut()) {
            (Holding::Mooring { stiffness }, _) => {
                let f = mooring(stiffness, &eta, rest, &r_psi);
                (f, f)
            }
            (Holding::Dp(d), Some(l)) => {
                let sensed = l.delayed(meas, dt);
                let ff = if d.wind_feedforward { wind } else { [V::zero(); 3] };
                let tau = l.control(sensed, &lf_truth(&eta, &nu, &r_psi, rmp), ff, dt);
                l.allocate(tau, vessel, step, recording);
                if l.inflow.is_some() {
                    let wf = inflow_velocity(motion, prev_motion, step, dt);
                    thruster_velocities(vessel, nu_r, wf, rmp, l.inflow.as_mut().expect("inflow on"));
                }
                let delivered = l.thrusters(vessel, dt, step, &mut recs);
                (delivered, tau)
            }
            _ => unreachable!("DP holding always has its lanes"),
        };
        let delivered = if dp.is_some() { hold } else { [V::zero(); 3] };
        prev_motion = motion;
        let drift = [sig[signal::DRIFT], sig[signal::DRIFT + 1], sig[signal::DRIFT + 2]];
        let hl = hull.hull_load(&nu_r, &nu);
        let cor = coriolis(vessel, &nu, &nu_r);
        let f: [V; 3] =
            vecs(|k| drift[k] + wind[k] + hl[k] + cor[k] + hold[k] + (wdd[k][0] * nu[0] + wdd[k][1] * nu[1]));
        integrate(&mut eta, &mut nu, f, &m_inv, &r_psi, dt);
        let gone = diverged(&eta, &nu).and(alive);
        for i in (0..LANES).filter(|&i| gone.at(i)) {
            out[i] = Some(Outcome::diverged(t + dt));
        }
        alive = alive.and(gone.not());
        if !alive.any() {
            break;
        }
        if recording {
            sums.step(&station_force, &delivered, &meas, sig[signal::ELEVATION]);
        }
        if failures {
            for (i, rec) in recs.iter_mut().enumerate().filter(|(i, _)| alive.at(*i)) {
                rec.after_failure(step, at(&meas, i));
            }
        }
    }
    if let Some(l) = &dp {
        l.finish_utilisation(&mut recs);
    }
    for (i, rec) in recs.iter_mut().enumerate() {
        rec.set_step_sums(&sums.lane(i));
    }
    for t in tables {
        if let Ok(t) = std::sync::Arc::try_unwrap(t) {
            super::synthesis::recycle(t);
        }
    }
    finish(vessel, &starts, recs, out, seeds.len())
}

/// Each lane's outcome: its record's statistics, or the divergence it met.
fn finish(
    vessel: &Vessel,
    starts: &[Start],
    recs: Vec<Record>,
    out: [Option<Outcome>; LANES],
    n: usize,
) -> Vec<Outcome> {
    recs.into_iter()
        .zip(out)
        .zip(starts)
        .take(n)
        .map(|((rec, diverged), st)| {
            diverged.unwrap_or_else(|| {
                let hs = st.sea.as_ref().map_or(0.0, |s| 4.0 * s.m0().sqrt());
                let mut o = rec.finish(vessel.thrusters.len(), hs);
                o.failure_time_s = st.failure.map_or(0.0, |f| f.time_s);
                o
            })
        })
        .collect()
}

/// The measurement point, LF + WF (earth frame), as the reference's `sense`.
#[inline(always)]
fn sense(eta: &[V; 3], r: &Rot, rmp: [f64; 2], wf: [V; 3]) -> [V; 3] {
    let p = r.apply([V::splat(rmp[0]), V::splat(rmp[1])]);
    let w = r.apply([wf[0], wf[1]]);
    [eta[0] + p[0] + w[0], eta[1] + p[1] + w[1], eta[2] + wf[2]]
}

/// The true LF state of the measurement point (the ideal observer's).
#[inline(always)]
fn lf_truth(eta: &[V; 3], nu: &[V; 3], r: &Rot, rmp: [f64; 2]) -> LfState {
    let p = r.apply([V::splat(rmp[0]), V::splat(rmp[1])]);
    let v = r.apply([nu[0] - nu[2] * rmp[1], nu[1] + nu[2] * rmp[0]]);
    LfState {
        position: [eta[0] + p[0], eta[1] + p[1], eta[2]],
        velocity: [v[0], v[1], nu[2]],
    }
}

/// The WF velocity of the measurement point (the reference's `wave_frequency_velocity`).
#[inline(always)]
fn inflow_velocity(motion: [V; 3], prev: [V; 3], step: u64, dt: f64) -> [V; 3] {
    if step == 0 {
        return [V::zero(); 3];
    }
    vecs(|k| (motion[k] - prev[k]) / dt)
}

/// Each thruster's velocity through the water (the reference's `thruster_velocities`).
#[inline(always)]
fn thruster_velocities(vessel: &Vessel, nu_r: [V; 3], wf: [V; 3], rmp: [f64; 2], out: &mut [[V; 2]]) {
    for (o, t) in out.iter_mut().zip(&vessel.thrusters) {
        *o = [
            nu_r[0] - nu_r[2] * t.y + wf[0] - wf[2] * (t.y - rmp[1]),
            nu_r[1] + nu_r[2] * t.x + wf[1] + wf[2] * (t.x - rmp[0]),
        ];
    }
}

/// Semi-implicit Euler, as the reference's `integrate`.
#[inline(always)]
fn integrate(eta: &mut [V; 3], nu: &mut [V; 3], f: [V; 3], m_inv: &[[f64; 3]; 3], r: &Rot, dt: f64) {
    for k in 0..3 {
        nu[k] = V::splat(dt).mul_add(V::dot3(m_inv[k], f), nu[k]);
    }
    let v = r.apply([nu[0], nu[1]]);
    eta[0] += dt * v[0];
    eta[1] += dt * v[1];
    eta[2] += dt * nu[2];
}

//! The DP loop for a lane vector of realisations: `delayed`, `control`, `allocate` and
//! `thrusters` of the reference (`model::sim::DpLoop`, docs/physics.md sections 5-7), with the
//! branches as masks. The allocation is the all-free least-squares map where no keep-out zone
//! and no detected failure applies; lanes where one does are allocated by the reference's
//! algorithm in lane form (`allocate.rs`).

use std::f64::consts::PI;

use super::allocate::LaneAllocator;
use super::loads::Rot;
use super::simd::{atan2, sin_cos, vecs, wrap, wrap_near, LANES, M, V};
use super::Start;
use crate::model::sim::{delay_steps, DelayLine, FailureSteps, Record};
use crate::model::thrusters::{initial_reversal, SlewPolicy, ThrustLoss};
use crate::model::{DpSystem, Vessel, MAX_THRUSTERS};

/// One axis of the observer per lane: the states [xi, eta_H, eta_L, nu_L, b].
type Axis = [V; 5];

/// The LF state of the measurement point, earth frame (m, m, rad and their rates).
pub(super) struct LfState {
    pub position: [V; 3],
    pub velocity: [V; 3],
}

pub(super) struct DpLanes<'a> {
    dp: &'a DpSystem,
    filters: [([[f64; 5]; 5], [f64; 5], [f64; 5]); 3],
    /// Per axis, the transition matrix's non-zero entries (i, j, phi_ij) in row order: the time
    /// update skips the products that are zero in every lane.
    phi_nonzero: [Vec<(usize, usize, f64)>; 3],
    /// The observer's state, double-buffered: `obs[cur]` is the present one, and the time
    /// update writes the other (no copy of the 5 x 3 lane vectors a step).
    obs: [[Axis; 3]; 2],
    cur: usize,
    integral: [V; 3],
    delay: DelayLine<[V; 3]>,
    /// Per thruster: its command, state and statistics as lane vectors, and what its step
    /// needs of it, taken once (one record per thruster, walked together with the vessel's:
    /// no index and no bounds check a quantity).
    th: Vec<ThrusterLanes>,
    /// Commanded utilisation per lane: the peak over the whole record.
    util_max: V,
    /// Each thruster's velocity through the water (body axes, m/s) when an inflow loss is on.
    pub inflow: Option<Vec<[V; 2]>>,
    failure: [Option<FailureSteps>; LANES],
    keepouts: bool,
    /// The reference allocator in lane form, for lanes with keep-out zones or a failure.
    reference: LaneAllocator,
}

/// One thruster of a lane vector of realisations.
#[derive(Clone)]
struct ThrusterLanes {
    /// Commanded thrust (N), azimuth (rad) and direction (cos, sin).
    cmd_thrust: V,
    cmd_azimuth: V,
    cmd_dir: [V; 2],
    /// State: shaft speed (rps), azimuth (rad), bollard thrust (N).
    rps: V,
    azimuth: V,
    bollard: V,
    /// (cos, sin) of the azimuth, turned with it (by the step's rate-limited turn, whose sine
    /// and cosine are `turn_sc`) instead of taken from the angle each step.
    direction: [V; 2],
    reversal_negative: M,
    /// Commanded utilisation over the recorded steps: sum and peak (`Record::utilisation`).
    util_sum: V,
    util_peak: V,
    /// The free least-squares map's two rows (force x, y from tau), the turn's (cos, sin), the
    /// shaft's first-order lag factor.
    free_map: [[f64; 3]; 2],
    turn_sc: (f64, f64),
    lag: f64,
}

/// Lane `i` of each thruster's `f`.
fn lane(th: &[ThrusterLanes], i: usize, f: impl Fn(&ThrusterLanes) -> V) -> Vec<f64> {
    th.iter().map(|t| f(t).0[i]).collect()
}

impl<'a> DpLanes<'a> {
    pub fn new(dp: &'a DpSystem, vessel: &Vessel, starts: &[Start], dt: f64) -> Self {
        let n = vessel.thrusters.len();
        let per = |f: &dyn Fn(&Start) -> f64| super::per_lane(starts, f);
        let filters = std::array::from_fn(|k| starts[0].filters.expect("DP start has filters")[k].matrices());
        let inflow_on = dp.losses.iter().any(|l| matches!(l, ThrustLoss::Inflow { .. }));
        let reversal = initial_reversal(&vessel.thrusters);
        Self {
            dp,
            phi_nonzero: filters.map(|(phi, _, _)| {
                (0..5)
                    .flat_map(|i| (0..5).map(move |j| (i, j, phi[i][j])))
                    .filter(|e| e.2 != 0.0)
                    .collect()
            }),
            filters,
            obs: [std::array::from_fn(|k| std::array::from_fn(|j| per(&|s| s.observer[k].x[j]))); 2],
            cur: 0,
            integral: std::array::from_fn(|k| per(&|s| s.integral[k])),
            delay: DelayLine::default(),
            th: (0..n)
                .zip(&vessel.thrusters)
                .zip(dp.allocator.free_map())
                .map(|((t, spec), free_map)| {
                    let azimuth = per(&|s| s.thrusters.azimuth[t]);
                    let (sn, cs) = sin_cos(azimuth);
                    let (st, ct) = (spec.azimuth_rate * dt).sin_cos();
                    ThrusterLanes {
                        cmd_thrust: V::zero(),
                        cmd_azimuth: V::zero(),
                        cmd_dir: [V::splat(1.0), V::zero()],
                        rps: per(&|s| s.thrusters.rps[t]),
                        azimuth,
                        bollard: V::zero(),
                        direction: [cs, sn],
                        reversal_negative: M::splat(reversal[t]),
                        util_sum: V::zero(),
                        util_peak: V::zero(),
                        free_map,
                        turn_sc: (ct, st),
                        lag: 1.0 - (-dt / spec.rpm_time_constant).exp(),
                    }
                })
                .collect(),
            util_max: V::zero(),
            inflow: inflow_on.then(|| vec![[V::zero(); 2]; n]),
            failure: std::array::from_fn(|i| starts[i].failure),
            keepouts: !dp.allocator.keepouts().is_empty(),
            reference: LaneAllocator::new(&dp.allocator),
        }
    }

    /// The sensed measurement: with the heading sensor's offset, `control_delay` ago.
    #[inline(always)]
    pub fn delayed(&mut self, meas: [V; 3], dt: f64) -> [V; 3] {
        let now = [meas[0], meas[1], meas[2] + self.dp.heading_offset];
        self.delay.pass(now, delay_steps(self.dp.control_delay, dt))
    }

    /// Kalman update (or the true LF state), PD(+I) in body axes less the feedforward `ff`,
    /// and the observer's time update with the demand. Returns tau (body axes).
    #[inline(always)]
    pub fn control(&mut self, sensed: [V; 3], truth: &LfState, ff: [V; 3], dt: f64) -> [V; 3] {
        let (position, velocity) = if self.dp.ideal_observer {
            (truth.position, truth.velocity)
        } else {
            for k in 0..3 {
                let x = &mut self.obs[self.cur][k];
                let mut innov = sensed[k] - (x[1] + x[2]);
                if k == 2 {
                    innov = wrap(innov);
                }
                let gain = self.filters[k].2;
                for (s, g) in x.iter_mut().zip(gain) {
                    *s = V::splat(g).mul_add(innov, *s);
                }
            }
            let x = &self.obs[self.cur];
            (vecs(|k| x[k][2]), vecs(|k| x[k][3]))
        };
        let r_hat = Rot::of(position[2]);
        let e = r_hat.apply_t([-position[0], -position[1]]);
        let e = [e[0], e[1], wrap(-position[2])];
        let v = r_hat.apply_t([velocity[0], velocity[1]]);
        let v = [v[0], v[1], velocity[2]];
        let g = &self.dp.gains;
        let mut tau = [V::zero(); 3];
        for k in 0..3 {
            if g.i[k] > 0.0 {
                let b = V::splat(self.dp.integral_bound(k));
                self.integral[k] = (self.integral[k] + e[k] * dt).clamp(-b, b);
            }
            tau[k] = g.p[k] * e[k] - g.d[k] * v[k] + g.i[k] * self.integral[k] - ff[k];
        }
        if !self.dp.ideal_observer {
            let te = r_hat.apply([tau[0], tau[1]]);
            let te = [te[0], te[1], tau[2]];
            let [first, second] = &mut self.obs;
            let (x, next) = if self.cur == 0 {
                (&*first, second)
            } else {
                (&*second, first)
            };
            for k in 0..3 {
                let gamma = &self.filters[k].1;
                for i in 0..5 {
                    next[k][i] = gamma[i] * te[k];
                }
                for &(i, j, phi) in &self.phi_nonzero[k] {
                    next[k][i] = V::splat(phi).mul_add(x[k][j], next[k][i]);
                }
            }
            self.cur ^= 1;
        }
        tau
    }

    /// Allocate the demand and record the commanded utilisations: the free least-squares map,
    /// the cap and the azimuth of each force; lanes with keep-out zones or a detected failure
    /// by the reference allocator.
    #[inline(always)]
    pub fn allocate(&mut self, tau: [V; 3], vessel: &Vessel, step: u64, recording: bool) {
        if !self.keepouts {
            self.allocate_free(tau, vessel);
        }
        // Lanes with keep-out zones (every lane of the vessel) or a detected failure (their
        // own) take the reference's allocation in lane form; the rest keep the free map's.
        let mut excluded = [M::splat(false); MAX_THRUSTERS];
        let mut failed = M::splat(false);
        for (lane, f) in self.failure.iter().enumerate() {
            if let Some(f) = f.filter(|f| step >= f.detected && f.thrusters != 0) {
                failed.0[lane] = u64::MAX;
                for t in crate::model::failed_thrusters(f.thrusters) {
                    excluded[t].0[lane] = u64::MAX;
                }
            }
        }
        let needs = M::splat(self.keepouts).or(failed);
        if needs.any() {
            self.allocate_reference(tau, &excluded, needs);
        }
        for (s, spec) in self.th.iter_mut().zip(&vessel.thrusters) {
            let u = s.cmd_thrust * (1.0 / spec.max_thrust);
            self.util_max = self.util_max.max(u);
            if recording {
                s.util_sum += u;
                s.util_peak = s.util_peak.max(u);
            }
        }
    }

    /// Every lane by the free least-squares map, the cap and the azimuth of each force.
    #[inline(always)]
    fn allocate_free(&mut self, tau: [V; 3], vessel: &Vessel) {
        for (s, spec) in self.th.iter_mut().zip(&vessel.thrusters) {
            let p = &s.free_map;
            let f: [V; 2] = vecs(|r| V::dot3(p[r], tau));
            let norm = V::hypot2(f[0], f[1]).sqrt();
            let thrust = norm.min(V::splat(spec.max_thrust));
            let on = thrust.gt(V::splat(1e-9 * spec.max_thrust));
            let inv = 1.0 / on.select(norm, V::splat(1.0));
            let mut dir = [f[0] * inv, f[1] * inv];
            let mut az = atan2(f[1], f[0]);
            if on.not().any() {
                let [c, s0] = s.direction;
                dir = [on.select(dir[0], c), on.select(dir[1], s0)];
                az = on.select(az, s.azimuth);
            }
            s.cmd_thrust = thrust;
            s.cmd_azimuth = az;
            s.cmd_dir = dir;
        }
    }

    /// Hand each lane's utilisation statistics to its record (at the end of the run).
    pub fn finish_utilisation(&self, recs: &mut [Record]) {
        for (i, rec) in recs.iter_mut().enumerate() {
            let (sum, peak) = (lane(&self.th, i, |t| t.util_sum), lane(&self.th, i, |t| t.util_peak));
            rec.add_utilisation(self.util_max.0[i], &sum, &peak);
        }
    }

    /// The `needs` lanes by the reference allocator in lane form (`allocate.rs`), without each
    /// lane's `excluded` thrusters: the cap, and the previous azimuth where a thruster is given
    /// no thrust.
    #[inline(always)]
    fn allocate_reference(&mut self, tau: [V; 3], excluded: &[M; MAX_THRUSTERS], needs: M) {
        let forces = self.reference.forces(tau, excluded);
        for (t, s) in self.th.iter_mut().enumerate() {
            let cap = self.reference.cap(t);
            let [fx, fy] = forces[t];
            let norm = (fx * fx + fy * fy).sqrt();
            let thrust = norm.min(V::splat(cap));
            let on = thrust.gt(V::splat(1e-9 * cap));
            let inv = on.select(norm, V::splat(1.0));
            let mut dir = [fx / inv, fy / inv];
            let mut az = atan2(fy, fx);
            if on.not().any() {
                let (sn, cs) = sin_cos(s.azimuth);
                dir = [on.select(dir[0], cs), on.select(dir[1], sn)];
                az = on.select(az, s.azimuth);
            }
            s.cmd_thrust = needs.select(thrust, s.cmd_thrust);
            s.cmd_azimuth = needs.select(az, s.cmd_azimuth);
            s.cmd_dir = [needs.select(dir[0], s.cmd_dir[0]), needs.select(dir[1], s.cmd_dir[1])];
        }
    }

    /// Step the thrusters toward the allocation (a failed thruster stopped from its failure
    /// step), record travel and power; returns the delivered force (body axes).
    #[inline(always)]
    pub fn thrusters(&mut self, vessel: &Vessel, dt: f64, step: u64, recs: &mut [Record]) -> [V; 3] {
        for i in 0..LANES {
            if let Some(f) = self.failure[i].filter(|f| step >= f.step) {
                for t in crate::model::failed_thrusters(f.thrusters) {
                    let s = &mut self.th[t];
                    s.rps.0[i] = 0.0;
                    s.cmd_thrust.0[i] = 0.0;
                }
            }
        }
        let mut before = [V::zero(); MAX_THRUSTERS];
        for (b, s) in before.iter_mut().zip(&self.th) {
            *b = s.azimuth;
        }
        let reduce_on = self.dp.slew_policy == SlewPolicy::ReduceThrust;
        for (s, spec) in self.th.iter_mut().zip(&vessel.thrusters) {
            let max_turn = V::splat(spec.azimuth_rate * dt);
            let mut delta = wrap_near(s.cmd_azimuth - s.azimuth);
            let reversal = delta.abs().gt(V::splat(PI - 1e-6));
            if reversal.any() {
                let neg = s.reversal_negative;
                delta = reversal.select(neg.select(V::splat(-PI), V::splat(PI)), delta);
                s.reversal_negative = neg.xor(reversal);
            }
            let arrived = delta.abs().le(max_turn);
            let turn = delta.clamp(-max_turn, max_turn);
            let moved = wrap_near(s.azimuth + turn);
            s.azimuth = arrived.select(s.cmd_azimuth, moved);
            // Arrived: the allocated force's direction (as the reference); turning: the last
            // direction turned by +-max_turn.
            let (ct, st) = s.turn_sc;
            let st = turn.negative().select(V::splat(-st), V::splat(st));
            let [c0, s0] = s.direction;
            let turned = [c0.mul_add(V::splat(ct), -(s0 * st)), s0.mul_add(V::splat(ct), c0 * st)];
            s.direction = [
                arrived.select(s.cmd_dir[0], turned[0]),
                arrived.select(s.cmd_dir[1], turned[1]),
            ];
            let error = arrived.select(V::zero(), delta - turn);
            let mut reduce = V::splat(1.0);
            let slewing = error.ne(V::zero());
            if reduce_on && slewing.any() {
                let (_, c) = sin_cos(error);
                reduce = slewing.select(c.max(V::zero()), reduce);
            }
            let n_cmd = (s.cmd_thrust * reduce * (1.0 / spec.bollard_k)).sqrt();
            let rps = s.rps;
            s.rps = (n_cmd - rps).mul_add(V::splat(s.lag), rps);
            s.bollard = spec.bollard_k * s.rps * s.rps;
        }
        let mut force = [V::zero(); 3];
        for (t, (s, spec)) in self.th.iter().zip(&vessel.thrusters).enumerate() {
            let [c, sn] = s.direction;
            let mut f = V::splat(1.0);
            for l in &self.dp.losses {
                f *= self.loss_factor(l, t, vessel, [sn, c]);
            }
            let thrust = s.bollard * f;
            let (fx, fy) = (thrust * c, thrust * sn);
            force[0] += fx;
            force[1] += fy;
            force[2] += V::splat(spec.x).mul_add(fy, -(spec.y * fx));
        }
        self.record_thrusters(&before, vessel, recs);
        force
    }

    /// One loss effect's factor on thruster `t` (`ThrustLoss::factor`); `sc` its azimuth's
    /// (sin, cos).
    #[inline(always)]
    fn loss_factor(&self, loss: &ThrustLoss, t: usize, vessel: &Vessel, sc: [V; 2]) -> V {
        match loss {
            ThrustLoss::UniformEfficiency { efficiency } | ThrustLoss::ThrusterHull { efficiency } => {
                V::splat(*efficiency)
            }
            ThrustLoss::ThrusterInteraction { pairs } => {
                let mut f = V::splat(1.0);
                for p in pairs.iter().filter(|p| p.downstream == t) {
                    let up = &self.th[p.upstream];
                    let running = up.bollard.gt(V::zero());
                    let phi = wrap_near(up.azimuth + PI - p.bearing) * (180.0 / PI);
                    let p3 = phi.abs();
                    let p3 = p3 * p3 * p3;
                    let tf = p.axial_factor;
                    let k = tf + (1.0 - tf) * p3 / (130.0 / (tf * tf * tf) + p3);
                    f *= running.select(k, V::splat(1.0));
                }
                f
            }
            ThrustLoss::Inflow { kt_slope } => {
                let Some(v) = &self.inflow else {
                    return V::splat(1.0);
                };
                let va = v[t][0] * sc[1] + v[t][1] * sc[0];
                let n_d = self.th[t].rps * vessel.thrusters[t].diameter;
                let idle = n_d.le(V::zero());
                let j = (va / idle.select(V::splat(1.0), n_d)).clamp(V::splat(-1.0), V::splat(1.0));
                let k = (1.0 - *kt_slope * j).max(V::zero());
                idle.select(V::splat(1.0), k)
            }
        }
    }

    /// Azimuth travel since `before` (deg) and the power proxy sum (k n^2)^1.5, per lane.
    #[inline(always)]
    fn record_thrusters(&self, before: &[V], vessel: &Vessel, recs: &mut [Record]) {
        if !recs[0].recording {
            return;
        }
        let mut travel = V::zero();
        let mut power = V::zero();
        for ((s, b0), spec) in self.th.iter().zip(before).zip(&vessel.thrusters) {
            travel += wrap_near(s.azimuth - *b0).abs() * (180.0 / PI);
            // (k n^2)^1.5 = k n^2 sqrt(k) |n|: no square root per lane.
            power += s.bollard * (spec.bollard_k.sqrt() * s.rps.abs());
        }
        for (i, rec) in recs.iter_mut().enumerate() {
            rec.thruster_step(travel.0[i], power.0[i]);
        }
    }
}

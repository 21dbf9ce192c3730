//! The DP loop of the reference engine between steps: the delayed measurement, the observer
//! and the control law (the built-in PD(+I), or a user's through `model::controller`), the
//! allocation and the thrusters (docs/physics.md sections 5-7).

use super::super::allocation::Allocation;
use super::super::controller::{ControlRun, ControllerInput, ControllerOutput, ControllerStart};
use super::super::observer::{AxisFilter, AxisState};
use super::super::thrusters::{thrust_force, wrap, ThrustLoss, ThrusterState};
use super::super::{DpSystem, Vessel};
use super::{delay_steps, FailureSteps, Record, Rot, Start};

/// The DP system's state between steps: observer, integral, the delayed measurements, the
/// allocation and the thrusters, and a user's controller where the DP has one.
pub(super) struct DpLoop<'a> {
    pub(super) dp: &'a DpSystem,
    pub(super) filters: [AxisFilter; 3],
    pub(super) obs: [AxisState; 3],
    pub(super) integral: [f64; 3],
    pub(super) delay: DelayLine<[f64; 3]>,
    pub(super) alloc: Allocation,
    pub(super) thr: ThrusterState,
    pub(super) inflow_on: bool,
    pub(super) failure: Option<FailureSteps>,
    pub(super) external: Option<External>,
}

/// A user's controller of one realisation and its last output.
pub(super) struct External {
    run: Box<dyn ControlRun>,
    out: ControllerOutput,
    /// What runs, for the error that stops the campaign.
    describe: String,
}

impl<'a> DpLoop<'a> {
    /// The loop of DP system `dp` on `vessel` from the realisation's start `st`; a user's
    /// controller (`dp.controller`) is started here, and an error from it stops the campaign.
    pub(super) fn new(dp: &'a DpSystem, filters: [AxisFilter; 3], vessel: &Vessel, st: &Start, dt: f64) -> Self {
        let external = dp.controller.as_ref().map(|c| {
            let start = ControllerStart::of(dp, vessel, st.mean_env, dt, &c.parameters);
            let describe = c.law.describe();
            let run = c
                .law
                .start(&start)
                .unwrap_or_else(|e| panic!("the DP controller {describe} could not start: {e}"));
            External {
                run,
                out: ControllerOutput::default(),
                describe,
            }
        });
        Self {
            dp,
            filters,
            obs: st.observer,
            integral: st.integral,
            delay: DelayLine::default(),
            alloc: Allocation::default(),
            thr: st.thrusters.clone(),
            inflow_on: dp.losses.iter().any(|l| matches!(l, ThrustLoss::Inflow { .. })),
            failure: st.failure,
            external,
        }
    }
}

/// The LF state of the measurement point, earth frame: position and heading (m, m, rad) and
/// their rates (m/s, m/s, rad/s).
#[derive(Clone, Copy)]
pub(super) struct LfState {
    pub(super) position: [f64; 3],
    pub(super) velocity: [f64; 3],
}

/// The true LF state of the measurement point `rmp` (body axes) of a vessel at `eta` moving
/// with body velocities `nu`: what an ideal observer gives the controller.
pub(super) fn lf_truth(eta: [f64; 3], nu: [f64; 3], r_psi: &Rot, rmp: [f64; 2]) -> LfState {
    let p = r_psi.apply(rmp);
    let v = r_psi.apply([nu[0] - nu[2] * rmp[1], nu[1] + nu[2] * rmp[0]]);
    LfState {
        position: [eta[0] + p[0], eta[1] + p[1], eta[2]],
        velocity: [v[0], v[1], nu[2]],
    }
}

/// A user's thruster commands `out` as the step's allocation (thrust clamped to [0, the
/// thruster's maximum]); returns the force they give (body axes), which the observer predicts
/// with.
fn commanded(out: &ControllerOutput, vessel: &Vessel, alloc: &mut Allocation) -> [f64; 3] {
    alloc.thrust.clear();
    alloc.azimuth.clear();
    alloc.direction.clear();
    for (i, t) in vessel.thrusters.iter().enumerate() {
        let a = out.azimuth[i];
        alloc.thrust.push(out.thrust[i].clamp(0.0, t.max_thrust));
        alloc.azimuth.push(a);
        let (s, c) = a.sin_cos();
        alloc.direction.push((c, s));
    }
    thrust_force(&vessel.thrusters, &alloc.thrust, &alloc.azimuth)
}

/// A measurement-to-thrust delay line of whole steps: a ring buffer filled with the first value.
pub(in crate::model) struct DelayLine<T> {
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
    pub(in crate::model) fn pass(&mut self, now: T, steps: usize) -> T {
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
    pub(super) fn delayed(&mut self, meas: [f64; 3], dt: f64) -> [f64; 3] {
        let now = [meas[0], meas[1], meas[2] + self.dp.heading_offset];
        self.delay.pass(now, delay_steps(self.dp.control_delay, dt))
    }

    /// The control law: the LF state of the measurement point (the Kalman update on the sensed
    /// measurement, or with `ideal_observer` the true LF state `truth`), PD(+I) on it in body
    /// axes less the wind feedforward `ff` (or a user's controller at `step`: its demand, or the
    /// force of its thruster commands), and the observer's time update with the demand (earth
    /// frame). Returns the demand tau (body axes).
    pub(super) fn control(
        &mut self,
        sensed: [f64; 3],
        truth: &LfState,
        ff: [f64; 3],
        vessel: &Vessel,
        step: u64,
        dt: f64,
    ) -> [f64; 3] {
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
        let lost = self.lost(step);
        let tau = match self.external.as_mut() {
            None => self.pd_demand(e, v, ff, dt),
            Some(x) => {
                let input = ControllerInput {
                    time_s: step as f64 * dt,
                    measured: sensed,
                    estimate: state.position,
                    estimate_rate: state.velocity,
                    error_body: e,
                    velocity_body: v,
                    wind_load: ff,
                    azimuth: std::array::from_fn(|i| self.thr.azimuth.get(i).copied().unwrap_or(0.0)),
                    lost_thrusters: lost,
                    n_thrusters: self.thr.azimuth.len() as u32,
                };
                x.out = ControllerOutput::default();
                if let Err(why) = x.run.step(&input, &mut x.out) {
                    panic!(
                        "the DP controller {} failed at t = {} s: {why}",
                        x.describe, input.time_s
                    );
                }
                if x.out.thruster_commands == 1 {
                    commanded(&x.out, vessel, &mut self.alloc)
                } else {
                    x.out.tau
                }
            }
        };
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

    /// The thrusters the DP knows are lost at `step` (the failure's mask once detected).
    fn lost(&self, step: u64) -> u32 {
        self.failure.filter(|f| step >= f.detected).map_or(0, |f| f.thrusters)
    }

    /// The built-in PD(+I) demand (body axes) on the error `e` and velocity `v` (body axes),
    /// less the wind feedforward `ff`; the integral clamped to its anti-windup bound.
    fn pd_demand(&mut self, e: [f64; 3], v: [f64; 3], ff: [f64; 3], dt: f64) -> [f64; 3] {
        let g = &self.dp.gains;
        let mut tau = [0.0; 3];
        for k in 0..3 {
            if g.i[k] > 0.0 {
                let bound = self.dp.integral_bound(k);
                self.integral[k] = (self.integral[k] + e[k] * dt).clamp(-bound, bound);
            }
            tau[k] = g.p[k] * e[k] - g.d[k] * v[k] + g.i[k] * self.integral[k] - ff[k];
        }
        tau
    }

    /// Allocate the demand over the thrusters (from their present azimuths; without a failed
    /// thruster once the DP has detected its loss at `step`), unless a user's controller gave
    /// the thrusters' commands, and record the commanded utilisations.
    pub(super) fn allocate(&mut self, tau: [f64; 3], vessel: &Vessel, step: u64, rec: &mut Record) {
        if self.external.as_ref().is_none_or(|x| x.out.thruster_commands != 1) {
            let excluded = self.lost(step);
            self.dp
                .allocator
                .allocate_without(tau, &self.thr.azimuth, excluded, &mut self.alloc);
        }
        for (i, t) in vessel.thrusters.iter().enumerate() {
            rec.utilisation(i, self.alloc.thrust[i] / t.max_thrust);
        }
    }

    /// Step the thrusters toward the allocation (azimuth slew, rpm lag, losses with each
    /// thruster's inflow velocity in `thr.inflow`) and record the power proxy and azimuth travel; returns the
    /// delivered force (body axes).
    /// From the failure `step` on, the failed thrusters are stopped: no rpm, no thrust.
    pub(super) fn thrusters(&mut self, vessel: &Vessel, dt: f64, step: u64, rec: &mut Record) -> [f64; 3] {
        if let Some(f) = self.failure.filter(|f| step >= f.step) {
            for i in crate::model::failed_thrusters(f.thrusters) {
                self.thr.rps[i] = 0.0;
                self.alloc.thrust[i] = 0.0;
            }
        }
        let n_thr = vessel.thrusters.len();
        let mut before = [0.0; crate::model::MAX_THRUSTERS];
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

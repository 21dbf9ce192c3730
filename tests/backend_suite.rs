//! One backend test suite: each analytic case is written once, as a function of `&dyn Backend`,
//! and run on every backend there is: the CPU reference always, and the GPU path on a wgpu
//! adapter (lavapipe in CI, where a missing adapter fails the suite; elsewhere the GPU half is
//! skipped with the reason). A new physical term adds one case here.

mod common;

use dpmc::backend::cpu::CpuBackend;
use dpmc::backend::gpu::GpuBackend;
use dpmc::backend::Backend;
use dpmc::model::Holding;
use dpmc::outcome::Outcome;
use dpmc::scenario::Scenario;

/// Every backend to run the suite on, by name.
fn backends() -> Vec<(&'static str, Box<dyn Backend>)> {
    let mut out: Vec<(&'static str, Box<dyn Backend>)> = vec![("cpu", Box::new(CpuBackend::new(2).unwrap()))];
    if let Some(ctx) = common::gpu_context() {
        out.push(("gpu", Box::new(GpuBackend::new(ctx))));
    }
    out
}

/// One realisation (wave seed 0) of every case of `s`.
fn run(b: &dyn Backend, s: &Scenario) -> Vec<Outcome> {
    b.run(s, &s.realisations(1).unwrap(), &|_| {}).unwrap()
}

/// Run `case` on every backend, naming the backend when it fails.
fn on_every_backend(case: fn(&dyn Backend) -> Result<(), String>) {
    for (name, b) in backends() {
        if let Err(e) = case(b.as_ref()) {
            panic!("{name} ({}): {e}", b.describe());
        }
    }
}

fn near(what: &str, got: f64, want: f64, rel: f64) -> Result<(), String> {
    if (got / want - 1.0).abs() < rel {
        Ok(())
    } else {
        Err(format!("{what}: {got} against {want} (tolerance {rel})"))
    }
}

/// A steady beam current on a mooring gives offset F / K; on DP without integral action, F / P.
/// F is the cross-flow drag 0.5 rho T C_D L V^2 computed here from the vessel file's numbers (the
/// linear LF damping acts on the motion over ground), and the stationkeeping force reports it.
fn steady_current_offset(b: &dyn Backend) -> Result<(), String> {
    let (c, f) = common::steady_current_case();
    for ((o, k), case) in run(b, &c).iter().zip(common::SWAY_STIFFNESS).zip(&c.cases) {
        let m = &case.labels.method;
        near(&format!("{m} offset"), o.mean_position[1], f / k, 0.01)?;
        near(&format!("{m} force"), o.mean_force[1], f, 0.01)?;
    }
    Ok(())
}

#[test]
fn a_steady_current_offset_is_force_over_stiffness() {
    on_every_backend(steady_current_offset);
}

/// Mean and SD over a record of `duration` s sampled every `dt` of the free decay of a damped
/// oscillator m x'' + c x' + k x = 0 released from rest at x0: x(t) = x0 e^{-zeta wn t} (cos wd t
/// + zeta wn / wd sin wd t).
fn decay_mean_sd(m: f64, c: f64, k: f64, x0: f64, dt: f64, duration: f64) -> (f64, f64) {
    let (wn, zeta) = ((k / m).sqrt(), c / (2.0 * (k * m).sqrt()));
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    let n = (duration / dt).round() as usize;
    let x: Vec<f64> = (0..n)
        .map(|i| {
            let t = i as f64 * dt;
            x0 * (-zeta * wn * t).exp() * ((wd * t).cos() + zeta * wn / wd * (wd * t).sin())
        })
        .collect();
    let mean = x.iter().sum::<f64>() / n as f64;
    (
        mean,
        (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64).sqrt(),
    )
}

/// A moored body released from 0.1 m in calm water decays as the damped oscillator with
/// M = m + A11, K the mooring stiffness and D the linear damping: the record's mean and SD of
/// surge are those of the closed form (1%).
fn mooring_decay(b: &dyn Backend) -> Result<(), String> {
    let (dt, duration, x0) = (0.01, 60.0, 0.1);
    let body = format!(
        "methods = [\"mooring_s2\"]\nheadings_deg = [0.0]\n{}[[environment]]\nname = \"calm\"\n",
        common::header(1, dt, duration, 0.0)
    );
    let mut c = common::campaign(&body).scenario;
    c.settings.initial_offset = Some([x0, 0.0, 0.0]);
    let Holding::Mooring { stiffness } = c.cases[0].condition.holding else {
        return Err("not a mooring".into());
    };
    let (m, d, k) = (
        c.vessels[0].mass_matrix()[0][0],
        c.vessels[0].linear_damping[0],
        stiffness[0],
    );
    let (mean, sd) = decay_mean_sd(m, d, k, x0, dt, duration);
    let o = &run(b, &c)[0];
    if (o.mean_position[0] - mean).abs() >= 0.01 * x0 {
        return Err(format!("mean surge {} against {mean}", o.mean_position[0]));
    }
    near("surge SD", o.sd_position_xy[0], sd, 0.01)
}

#[test]
fn a_released_mooring_decays_as_the_damped_oscillator() {
    on_every_backend(mooring_decay);
}

/// The DP case of the steady beam current, and its load F (N).
fn dp_in_a_steady_current() -> (Scenario, f64) {
    let (mut c, f) = common::steady_current_case();
    c.cases.retain(|k| k.labels.method == "dp");
    (c, f)
}

/// A steady load held by DP with integral action: the vessel returns to its set point (offset
/// below 2% of the P-only offset F / P), and the stationkeeping force is the load.
fn integral_action_removes_the_offset(b: &dyn Backend) -> Result<(), String> {
    let (mut c, f) = dp_in_a_steady_current();
    for case in &mut c.cases {
        if let Holding::Dp(dp) = &mut case.condition.holding {
            // An integral time of 40 s on the sway and surge loops (model scale).
            for k in 0..2 {
                dp.gains.i[k] = dp.gains.p[k] / 40.0;
            }
        }
    }
    c.settings.warmup *= 2.0;
    let o = &run(b, &c)[0];
    let p_only = f / common::SWAY_STIFFNESS[1];
    if o.mean_position[1].abs() >= 0.02 * p_only.abs() {
        return Err(format!(
            "offset {} with integral action; F / P = {p_only}",
            o.mean_position[1]
        ));
    }
    near("force", o.mean_force[1], f, 0.01)
}

#[test]
fn integral_action_holds_a_steady_load_at_the_set_point() {
    on_every_backend(integral_action_removes_the_offset);
}

/// A uniform thrust efficiency eta changes nothing of the vessel's motion in a steady load but
/// the command: commanded / delivered force = 1 / eta.
fn thrust_efficiency_raises_the_command(b: &dyn Backend) -> Result<(), String> {
    let (c, _) = dp_in_a_steady_current();
    let eta = 0.8;
    let lossy = c.with_thrust_efficiency(eta);
    let o = &run(b, &lossy)[0];
    near(
        "commanded / delivered",
        o.mean_force[1] / o.mean_delivered[1],
        1.0 / eta,
        0.01,
    )
}

#[test]
fn a_thrust_efficiency_raises_the_command_by_its_inverse() {
    on_every_backend(thrust_efficiency_raises_the_command);
}

/// The ideal observer (`[dp] observer = "ideal"`): the controller acts on the true LF state, so a
/// set-point step in calm water, released 0.05 m to starboard, is the PD closed loop on the true
/// state M y'' + (D + K_d) y' + K_p y = 0 (the hull's linear damping set to M / 23.7 s so the loop
/// is clearly underdamped): the record's sway SD is the closed form's within 8% (measured here
/// 6%: the one-axis closed form leaves out the sway-yaw coupling of the added mass and the
/// cross-flow drag), at least twice as close as with a narrow-band Kalman filter (LF noise a
/// hundredth of the wave-filtering rule's and the former bias noise, the former ESTIMATE's
/// band: the filter's lag eats into the D action).
fn ideal_observer_is_the_pd_loop_on_the_true_state(b: &dyn Backend) -> Result<(), String> {
    let (dt, duration, y0) = (0.05, 60.0, 0.05);
    let body = format!(
        "methods = [\"dp\"]\nheadings_deg = [0.0]\n{}[dp]\nobserver = \"ideal\"\n[[environment]]\nname = \"calm\"\n",
        common::header(1, dt, duration, 0.0)
    );
    let mut s = common::campaign(&body).scenario;
    let v = std::sync::Arc::make_mut(&mut s.vessels[0]);
    let mass = v.mass_matrix();
    for k in 0..3 {
        v.linear_damping[k] = mass[k][k] / 23.7;
    }
    s.settings.initial_offset = Some([0.0, y0, 0.0]);
    let Holding::Dp(dp) = &s.cases[0].condition.holding else {
        return Err("not a DP case".into());
    };
    if !dp.ideal_observer {
        return Err("`observer = \"ideal\"` did not reach the DP system".into());
    }
    let (m, c, k) = (
        s.vessels[0].mass_matrix()[1][1],
        s.vessels[0].linear_damping[1] + dp.gains.d[1],
        dp.gains.p[1],
    );
    let (_, sd) = decay_mean_sd(m, c, k, y0, dt, duration);
    let ideal = &run(b, &s)[0];
    near("sway SD, ideal observer", ideal.sd_position_xy[1], sd, 0.08)?;
    let kalman_case = s.map_dp("kalman", 0.0, |d| {
        d.ideal_observer = false;
        for a in &mut d.observer {
            a.lf_noise *= 0.01;
            a.bias_noise /= 30.0;
        }
    });
    let kalman = &run(b, &kalman_case)[0];
    let (ei, ek) = (
        (ideal.sd_position_xy[1] / sd - 1.0).abs(),
        (kalman.sd_position_xy[1] / sd - 1.0).abs(),
    );
    if 2.0 * ei > ek {
        return Err(format!(
            "the ideal observer ({ei:.4}) is not clearly closer to the PD loop than the Kalman filter ({ek:.4})"
        ));
    }
    Ok(())
}

#[test]
fn an_ideal_observer_gives_the_pd_loop_on_the_true_state() {
    on_every_backend(ideal_observer_is_the_pd_loop_on_the_true_state);
}

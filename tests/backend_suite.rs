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

/// The transient after a thruster failure, against the linear closed loop. Three thrusters on
/// the centreline (x = -L, 0, +L) hold a steady beam current (load F, to port) by PD on the true
/// state: least squares gives each F / 3 and no yaw. At t_f the middle one trips; the DP keeps
/// allocating to it for T_d, then the two others share F / 2 each. The sway response is linear:
/// while the dead thruster is still allocated, the thrusters deliver only 2/3 of the demand
/// (holding force and PD correction alike), so the deviation y from the equilibrium obeys
/// M y'' + (D + D_c) y' + g (K y + K_d y') = (1 - g) F with g = 2/3 for T_d and 1 after (D_c the
/// current drag's linearised damping rho T C_D L V_c), integrated here by RK4:
/// the largest radius after the failure is the equilibrium F / K plus the peak of y (within
/// 2%; measured 0.1%), the recovery time (from t_f to the last step outside a radius halfway up
/// the peak) is the linear model's (within 2%; 13.00 s against 13.04 s, a step is 0.05 s), the
/// record's mean offset is the model's (within 0.2%: back at F / K), and the remaining thrusters' peak command is the model's largest demand over the
/// thrusters allocated (within 2%).
fn thruster_failure_transient(b: &dyn Backend) -> Result<(), String> {
    let (mut c, f) = dp_in_a_steady_current();
    let (t_f, t_d, settle) = (60.0, 4.0, 120.0);
    c.settings.warmup = 60.0;
    c.settings.duration = t_f - c.settings.warmup + settle;
    c.settings.initial_offset = None;
    let lever = 2.0;
    let v = std::sync::Arc::make_mut(&mut c.vessels[0]);
    let template = v.thrusters[0].clone();
    v.thrusters = [-lever, 0.0, lever]
        .iter()
        .map(|&x| dpmc::model::thrusters::Thruster {
            x,
            y: 0.0,
            rpm_time_constant: 1e-4,
            ..template.clone()
        })
        .collect();
    let thrusters = v.thrusters.clone();
    let (m, d_lin) = (
        1.0 / dpmc::model::sim::inverse3(v.mass_matrix())[1][1],
        v.linear_damping[1],
    );
    let Holding::Dp(dp) = &mut c.cases[0].condition.holding else {
        return Err("not a DP case".into());
    };
    dp.ideal_observer = true;
    dp.allocator = dpmc::model::allocation::Allocator::new(&thrusters, Vec::new());
    dp.failure = Some(dpmc::model::ThrusterFailure {
        thrusters: dpmc::model::failure_mask(&[1]),
        window: [t_f, t_f],
        detection_delay: t_d,
        observe: settle,
    });
    let (k, c_d) = (dp.gains.p[1], dp.gains.d[1]);
    let (rho, draft, cd, length, vc) = (1000.0, 0.3, 0.65, 5.053, 0.05);
    let damping = d_lin + rho * draft * cd * length * vc;
    // The share of the demand delivered: 2/3 while the dead thruster is still allocated.
    let share = |t: f64| if t >= t_f && t < t_f + t_d { 2.0 / 3.0 } else { 1.0 };
    let h = c.settings.dt / 20.0;
    let (mut y, mut yd, mut t, mut path) = (0.0f64, 0.0f64, t_f - 1.0, Vec::new());
    let acc = |t: f64, y: f64, yd: f64| {
        let g = share(t);
        ((1.0 - g) * f.abs() - damping * yd - g * (k * y + c_d * yd)) / m
    };
    while t < t_f + settle {
        let (k1y, k1v) = (yd, acc(t, y, yd));
        let (k2y, k2v) = (
            yd + 0.5 * h * k1v,
            acc(t + 0.5 * h, y + 0.5 * h * k1y, yd + 0.5 * h * k1v),
        );
        let (k3y, k3v) = (
            yd + 0.5 * h * k2v,
            acc(t + 0.5 * h, y + 0.5 * h * k2y, yd + 0.5 * h * k2v),
        );
        let (k4y, k4v) = (yd + h * k3v, acc(t + h, y + h * k3y, yd + h * k3v));
        y += h / 6.0 * (k1y + 2.0 * k2y + 2.0 * k3y + k4y);
        yd += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        t += h;
        path.push((t, y, yd));
    }
    let peak = path.iter().map(|p| p.1).fold(0.0, f64::max);
    let equilibrium = (f / k).abs();
    let radius = equilibrium + 0.5 * peak;
    let last_outside = path
        .iter()
        .filter(|p| equilibrium + p.1 > radius)
        .map(|p| p.0)
        .fold(f64::NAN, f64::max);
    c.settings.exceedance_radius = radius;
    let recorded: Vec<_> = path.iter().filter(|p| p.0 >= t_f).collect();
    let mean_y = recorded.iter().map(|p| p.1).sum::<f64>() / recorded.len() as f64;

    let o = &run(b, &c)[0];
    near("failure time", o.failure_time_s, t_f, 1e-9)?;
    near(
        "excursion beyond the equilibrium",
        o.radius_max_after_failure - equilibrium,
        peak,
        0.02,
    )?;
    near("recovery time", o.recovery_time_s, last_outside - t_f, 0.02)?;
    near("mean offset", o.mean_position[1].abs(), equilibrium + mean_y, 0.002)?;
    let cap = thrusters[0].max_thrust;
    let peak_command = recorded
        .iter()
        .map(|p| (f.abs() + k * p.1 + c_d * p.2) / if share(p.0) < 1.0 { 3.0 } else { 2.0 })
        .fold(0.0, f64::max);
    for i in [0, 2] {
        near(
            &format!("thruster {} peak utilisation", i + 1),
            o.thruster_peak_utilisation[i],
            peak_command / cap,
            0.02,
        )?;
    }
    let no_failure = {
        let mut c = c.clone();
        if let Holding::Dp(dp) = &mut c.cases[0].condition.holding {
            dp.failure = None;
        }
        run(b, &c)[0].clone()
    };
    near(
        "intact utilisation",
        no_failure.thruster_peak_utilisation[1],
        f.abs() / 3.0 / cap,
        0.02,
    )?;
    if no_failure.recovery_time_s != 0.0 || no_failure.radius_max_after_failure != 0.0 {
        return Err("an intact record reports a transient".into());
    }
    Ok(())
}

#[test]
fn a_thruster_failure_is_the_pulse_response_of_the_closed_loop() {
    on_every_backend(thruster_failure_transient);
}

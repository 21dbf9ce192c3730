//! Analytic and statistical checks of the simulator against independent expectations.

mod common;

use dpmc::model::sim::{simulate, start, Trace};
use dpmc::model::Holding;

/// Upward zero crossings of a series about its final value.
fn crossings(t: &[f64], x: &[f64]) -> Vec<f64> {
    let mut out = Vec::new();
    for i in 1..x.len() {
        if x[i - 1] < 0.0 && x[i] >= 0.0 {
            out.push(t[i - 1] + (t[i] - t[i - 1]) * (-x[i - 1]) / (x[i] - x[i - 1]));
        }
    }
    out
}

/// A moored body released from an offset in calm water oscillates at 2 pi sqrt(M/K) (damped:
/// omega_d = omega_n sqrt(1 - zeta^2)) and its peaks decay by exp(-zeta omega_n T_d) per cycle,
/// zeta = D / (2 sqrt(K M)), with M = m + A11 and D the linear damping of the vessel file.
#[test]
fn mooring_decay_period_and_rate() {
    let body = format!(
        "methods = [\"mooring_s2\"]\nheadings_deg = [0.0]\n{}[[environment]]\nname = \"calm\"\n",
        common::header(1, 0.01, 90.0, 0.0)
    );
    let mut c = common::campaign(&body).scenario;
    c.settings.initial_offset = Some([0.1, 0.0, 0.0]);
    let cond = &c.cases[0].condition;
    let Holding::Mooring { stiffness } = cond.holding else {
        panic!()
    };
    let m = c.vessels[0].mass_matrix()[0][0];
    let d = c.vessels[0].linear_damping[0];
    let k = stiffness[0];
    // Independent inputs: Table 11 surge stiffness 541 N/m; m = 1522 kg; D = M / 23.7 s.
    assert!((k - 541.0).abs() < 1e-9);
    let zeta = d / (2.0 * (k * m).sqrt());
    let wn = (k / m).sqrt();
    let td = 2.0 * std::f64::consts::PI / (wn * (1.0 - zeta * zeta).sqrt());

    let mut tr = Trace::default();
    simulate(&c.vessels[0], cond, &c.settings, 0, Some(&mut tr));
    let x0 = tr.eta[0][0] - 0.1; // rest position of the CG
    let x: Vec<f64> = tr.eta.iter().map(|e| e[0] - x0).collect();
    let z = crossings(&tr.t, &x);
    assert!(z.len() >= 4, "only {} crossings", z.len());
    let period = (z[z.len() - 1] - z[0]) / (z.len() - 1) as f64;
    assert!((period / td - 1.0).abs() < 0.005, "period {period:.3} s vs {td:.3} s");

    // Successive positive peaks: ratio exp(-zeta wn td).
    let mut peaks = Vec::new();
    for i in 1..x.len() - 1 {
        if x[i] > x[i - 1] && x[i] >= x[i + 1] && x[i] > 0.0 {
            peaks.push(x[i]);
        }
    }
    let ratio = (peaks[2] / peaks[0]).powf(0.5);
    let expect = (-zeta * wn * td).exp();
    assert!(
        (ratio / expect - 1.0).abs() < 0.03,
        "peak ratio {ratio:.4} vs {expect:.4}"
    );
}

fn sea_case(cap: Option<usize>, duration: f64) -> dpmc::scenario::Scenario {
    let cap = cap.map_or(String::new(), |n| format!("components = {n}\n"));
    let body = format!(
        "methods = [\"mooring_s2\"]\nheadings_deg = [0.0]\n{}[waves]\nhs_m = 0.092\ntp_s = 1.534\ngamma = 3.3\n{cap}\
         [[environment]]\nname = \"waves\"\n",
        common::header(1, 0.05, duration, 0.0)
    );
    common::campaign(&body).scenario
}

/// The sea on the record's grid (docs/physics.md section 2): over seeds, the realised Hs scatters
/// as the chi-square theory for the record says (each component's a^2 is exponential with mean
/// 2 S dw, so var(m0) = sum (S dw)^2), within 1.5x; and the old 200-component sea scatters several
/// times more. Over a 3-hour record the recorded elevation's Hs is within 3% of the components'.
#[test]
fn realised_hs_scatters_as_a_real_three_hour_record() {
    let sd_of = |s: &dpmc::scenario::Scenario, seeds: u32| {
        let c = &s.cases[0].condition;
        let hs: Vec<f64> = (0..seeds)
            .map(|k| start(&s.vessels[0], c, &s.settings, k).sea.unwrap().m0().sqrt() * 4.0)
            .collect();
        let m = hs.iter().sum::<f64>() / hs.len() as f64;
        let sd = (hs.iter().map(|h| (h - m).powi(2)).sum::<f64>() / (hs.len() - 1) as f64).sqrt();
        (m, sd / m)
    };
    let grid = sea_case(None, 1707.6);
    // Theory from the grid itself.
    let st = start(&grid.vessels[0], &grid.cases[0].condition, &grid.settings, 0);
    let w = grid.cases[0].condition.waves.as_ref().unwrap();
    let h = st.waves.as_ref().unwrap();
    assert!(
        h.bins.len() > 4000,
        "a 3-hour record has thousands of components: {}",
        h.bins.len()
    );
    let dw = 2.0 * std::f64::consts::PI / (h.n_fft as f64 * grid.settings.dt);
    let s_dw: Vec<f64> = h.omega.iter().map(|&om| w.spectrum.density(om) * dw).collect();
    let m0: f64 = s_dw.iter().sum();
    let theory = 0.5 * s_dw.iter().map(|x| x * x).sum::<f64>().sqrt() / m0; // sd(Hs)/Hs = sd(m0)/(2 m0)
    assert!(
        (4.0 * m0.sqrt() / 0.092 - 1.0).abs() < 0.015,
        "band keeps Hs: {}",
        4.0 * m0.sqrt()
    );
    let (mean, rel) = sd_of(&grid, 160);
    eprintln!("grid sea: Hs mean {mean:.4} m, relative sd {rel:.4} (theory {theory:.4})");
    assert!(rel / theory < 1.5 && theory / rel < 1.5, "sd {rel} vs theory {theory}");
    assert!(rel < 0.035, "a real 3-hour record: 2-3%");
    let (_, old) = sd_of(&sea_case(Some(200), 1707.6), 160);
    eprintln!("200-component sea: relative sd {old:.4}");
    assert!(
        old > 2.5 * rel,
        "200 wide components scatter several times more: {old} vs {rel}"
    );
    for seed in 0..3 {
        let o = simulate(&grid.vessels[0], &grid.cases[0].condition, &grid.settings, seed, None);
        assert!(
            (o.hs_record / o.hs_components - 1.0).abs() < 0.03,
            "{} vs {}",
            o.hs_record,
            o.hs_components
        );
    }
}

/// The inverse FFT and the direct sum over the same components give the same record: every
/// statistic of a DP and a mooring case with waves, gusts and current agrees to round-off.
#[test]
fn fft_synthesis_matches_the_direct_sum() {
    let body = format!(
        "methods = [\"dp\", \"mooring_s1\"]\nheadings_deg = [30.0]\n{}[waves]\nhs_m = 0.092\ntp_s = 1.534\nspreading_s = 4.0\n\
         [[environment]]\nname = \"all\"\nwind = {{ speed_mps = 1.79, direction_deg = 60.0, gusts = true }}\n\
         current = {{ speed_mps = 0.03, direction_deg = 100.0 }}\n",
        common::header(1, 0.05, 100.0, 5.0)
    );
    let fft = common::campaign(&body).scenario;
    let mut direct = fft.clone();
    direct.settings.synthesis = dpmc::model::Synthesis::DirectSum;
    for (i, c) in fft.cases.iter().enumerate() {
        let a = simulate(&fft.vessels[0], &c.condition, &fft.settings, 3, None);
        let b = simulate(
            &direct.vessels[0],
            &direct.cases[i].condition,
            &direct.settings,
            3,
            None,
        );
        for col in dpmc::outcome::columns_for(6) {
            let (x, y) = (col.get(&a), col.get(&b));
            assert!(
                (x - y).abs() <= 1e-7 * x.abs().max(1e-6),
                "{}: fft {x} direct {y}",
                col.name
            );
        }
    }
}

/// While signal tables are shared (as a diagnosis does), a realisation with the same seas under
/// another wind gives the same outcome bit for bit as without sharing, and the second of two
/// identical seas is found in the shared tables rather than transformed again.
#[test]
fn shared_signal_tables_change_no_outcome() {
    use dpmc::model::synthesis::{share_signals, signals_of};
    let body = format!(
        "methods = [\"dp\", \"mooring_s1\"]\nheadings_deg = [30.0]\n{}[waves]\nhs_m = 0.092\ntp_s = 1.534\n\
         [[environment]]\nname = \"all\"\nwind = {{ speed_mps = 1.79, direction_deg = 60.0, gusts = true }}\n",
        common::header(1, 0.05, 60.0, 5.0)
    );
    let s = common::campaign(&body).scenario;
    let mut windier = s.clone();
    for c in &mut windier.cases {
        c.condition.wind.as_mut().unwrap().speed *= 1.3;
    }
    let outcomes = || -> Vec<String> {
        [&s, &windier]
            .iter()
            .flat_map(|sc| {
                sc.cases
                    .iter()
                    .map(|c| format!("{:?}", simulate(&sc.vessels[0], &c.condition, &sc.settings, 4, None)))
            })
            .collect()
    };
    let alone = outcomes();
    let share = share_signals();
    let shared = outcomes();
    assert_eq!(alone, shared);
    let st = dpmc::model::sim::start(&s.vessels[0], &s.cases[0].condition, &s.settings, 4);
    let steps = s.settings.total_steps() as usize;
    let a = signals_of(st.n_fft, steps, st.waves.as_ref(), st.gust.as_ref());
    let b = signals_of(st.n_fft, steps, st.waves.as_ref(), st.gust.as_ref());
    assert!(std::sync::Arc::ptr_eq(&a, &b), "the same seas are transformed once");
    let other = dpmc::model::sim::start(&s.vessels[0], &s.cases[0].condition, &s.settings, 5);
    let c = signals_of(other.n_fft, steps, other.waves.as_ref(), other.gust.as_ref());
    assert!(
        !std::sync::Arc::ptr_eq(&a, &c) && a[10] != c[10],
        "another seed is another sea"
    );
    drop(share);
}

/// The decay periods of the moored model (paper Table 25, `data/drillship-1to40/decay.csv`)
/// against 2 pi sqrt(M / K) with the zero-frequency added mass: S2 sway 13.3 s model scale
/// (12.7 s here; with the infinite-frequency added mass it was 11.5 s). Left out: S1, whose
/// Table 25 periods are shorter than its own stiffness allows even without added mass
/// (data/README.md), and yaw, where 2 pi sqrt(I / K) with Table 11's yaw stiffness gives 6.5 s
/// against the measured 12.1 s: the yaw stiffness or inertia of the particulars is inconsistent
/// with the decay test by a factor of about 3.5 (docs/physics.md, known limitations).
#[test]
fn mooring_s2_sway_period_matches_table_25() {
    let body = format!(
        "methods = [\"mooring_s2\"]\nheadings_deg = [0.0]\n{}[[environment]]\nname = \"calm\"\n",
        common::header(1, 0.01, 1.0, 0.0)
    );
    let c = common::campaign(&body).scenario;
    let Holding::Mooring { stiffness } = c.cases[0].condition.holding else {
        panic!()
    };
    let m = c.vessels[0].mass_matrix();
    for (axis, measured) in [(1, 13.3)] {
        let period = 2.0 * std::f64::consts::PI * (m[axis][axis] / stiffness[axis]).sqrt();
        eprintln!("axis {axis}: 2 pi sqrt(M/K) = {period:.2} s, Table 25 {measured} s");
        assert!(
            (period / measured - 1.0).abs() < 0.10,
            "axis {axis}: {period} s vs {measured} s"
        );
    }
}

/// A DP in calm water released 0.05 m to starboard of its set point (a set-point step), with
/// the sway mass M, linear damping D and PD gains K_p, K_d of that loop. The hull's damping is
/// set to M / 23.7 s (the uncalibrated estimate), so the loop is clearly underdamped and its first crossing is
/// well conditioned (near critical damping it moves by seconds per percent of damping).
fn set_point_step() -> (dpmc::scenario::Scenario, [f64; 4]) {
    let body = format!(
        "methods = [\"dp\"]\nheadings_deg = [0.0]\n{}[[environment]]\nname = \"calm\"\n",
        common::header(1, 0.05, 60.0, 0.0)
    );
    let mut s = common::campaign(&body).scenario;
    let v = std::sync::Arc::make_mut(&mut s.vessels[0]);
    let m = v.mass_matrix();
    for k in 0..3 {
        v.linear_damping[k] = m[k][k] / 23.7;
    }
    s.settings.initial_offset = Some([0.0, 0.05, 0.0]);
    let Holding::Dp(d) = &s.cases[0].condition.holding else {
        panic!()
    };
    let v = &s.vessels[0];
    let loop_ = [v.mass_matrix()[1][1], v.linear_damping[1], d.gains.p[1], d.gains.d[1]];
    (s, loop_)
}

/// First zero crossing of a damped oscillator m y'' + c y' + k y = 0 released from rest:
/// (pi - atan(sqrt(1 - z^2) / z)) / w_d.
fn first_crossing(m: f64, c: f64, k: f64) -> f64 {
    let (wn, z) = ((k / m).sqrt(), c / (2.0 * (k * m).sqrt()));
    (std::f64::consts::PI - ((1.0 - z * z).sqrt() / z).atan()) / (wn * (1.0 - z * z).sqrt())
}

/// First zero crossing of the sway set-point response (the vessel returns from +y).
fn simulated_crossing(s: &dpmc::scenario::Scenario) -> (f64, dpmc::outcome::Outcome) {
    let mut tr = Trace::every(1);
    let o = simulate(&s.vessels[0], &s.cases[0].condition, &s.settings, 0, Some(&mut tr));
    let y: Vec<f64> = tr.eta.iter().map(|e| -e[1]).collect();
    (crossings(&tr.t, &y)[0], o)
}

/// A set-point step in calm water (the paper's Figs 8-10 kind of run): released 0.05 m to
/// starboard, the DP with its Kalman filter brings the vessel back as the same controller on the
/// true state does (the ideal observer; within 3%, measured 0.2%), and that is the PD closed loop
/// M y'' + (D + K_d) y' + K_p y = 0, whose first zero crossing is at (pi - atan(sqrt(1 - z^2) /
/// z)) / w_d, within 8% (measured 6.6% later: the one-axis form leaves out the cross-flow drag and
/// the sway-yaw coupling). The calm-water observer filters at 0.65 rad/s full scale (4.1 rad/s at
/// 1:40), well above the LF band.
#[test]
fn calm_water_set_point_step_follows_the_pd_closed_loop() {
    let (s, [m, damping, kp, kd]) = set_point_step();
    let Holding::Dp(d) = &s.cases[0].condition.holding else {
        panic!()
    };
    assert!((d.observer[1].hf_omega - 0.65 * 40f64.sqrt()).abs() < 1e-12);
    let crossing = first_crossing(m, damping + kd, kp);
    let (t, _) = simulated_crossing(&s);
    let (ideal, _) = simulated_crossing(&s.map_dp("ideal_observer", 1.0, |d| d.ideal_observer = true));
    assert!(
        (ideal / crossing - 1.0).abs() < 0.08,
        "ideal observer: zero crossing at {ideal:.2} s, PD closed loop {crossing:.2} s"
    );
    assert!(
        (t / ideal - 1.0).abs() < 0.03,
        "zero crossing at {t:.2} s, with the ideal observer {ideal:.2} s"
    );
}

/// The observer's bias state (on by default) lets the DP hold a steady load at the offset F / P;
/// switched off (`dp.observer_bias = false`, as in the paper's filter) the LF estimate lags the
/// true position and the vessel sits well off F / P (33% with the wave-filtering rule's LF band).
#[test]
fn observer_bias_switch_changes_the_steady_offset() {
    let (s, f) = common::steady_current_case();
    let dp = s.cases.iter().position(|c| c.labels.method == "dp").unwrap();
    let expected = f / common::SWAY_STIFFNESS[1];
    let no_bias = s.map_dp("observer_bias", 0.0, |d| {
        for a in &mut d.observer {
            a.bias = false;
        }
    });
    let on = simulate(&s.vessels[0], &s.cases[dp].condition, &s.settings, 0, None);
    let off = simulate(
        &no_bias.vessels[0],
        &no_bias.cases[dp].condition,
        &no_bias.settings,
        0,
        None,
    );
    assert!(
        (on.mean_position[1] / expected - 1.0).abs() < 0.01,
        "{} vs {expected}",
        on.mean_position[1]
    );
    assert!(
        (off.mean_position[1] / expected - 1.0).abs() > 0.25,
        "{} vs {expected}",
        off.mean_position[1]
    );
    // Either way the thrusters deliver the current load.
    assert!((off.mean_delivered[1] / on.mean_delivered[1] - 1.0).abs() < 0.01);
}

/// Symmetric head seas (long-crested, no wind or current, a port-starboard symmetric thruster
/// layout): mean sway force and heading are zero within Monte Carlo noise, and reducing thrust
/// while an azimuth slews (the default) cuts the sway-force scatter that full-thrust reversals make.
#[test]
fn symmetric_head_sea_gives_no_mean_sway_or_heading() {
    let body = format!(
        "methods = [\"dp\"]\nheadings_deg = [0.0]\n{}[waves]\nhs_m = 0.092\ntp_s = 1.534\n[[environment]]\nname = \"head\"\n",
        common::header(1, 0.05, 300.0, 20.0)
    );
    let s = common::campaign(&body).scenario;
    let full = s.map_dp("full_thrust_slew", 1.0, |d| {
        d.slew_policy = dpmc::model::thrusters::SlewPolicy::FullThrust
    });
    let stats = |s: &dpmc::scenario::Scenario| {
        let o: Vec<_> = (0..8)
            .map(|k| simulate(&s.vessels[0], &s.cases[0].condition, &s.settings, k, None))
            .collect();
        let mean_sd =
            |f: &dyn Fn(&dpmc::outcome::Outcome) -> f64| dpmc::stats::mean_sd(&o.iter().map(f).collect::<Vec<_>>());
        (
            mean_sd(&|o| o.mean_force[1]),
            mean_sd(&|o| o.mean_heading_deg),
            mean_sd(&|o| o.sd_force[1]).0,
        )
    };
    let ((fy, fy_sd), (hd, hd_sd), scatter) = stats(&s);
    let se = |sd: f64| 3.0 * sd / 8f64.sqrt();
    assert!(fy.abs() < se(fy_sd) + 1e-4, "mean sway force {fy} +- {fy_sd}");
    assert!(hd.abs() < se(hd_sd) + 1e-5, "mean heading {hd} +- {hd_sd}");
    let (_, _, scatter_full) = stats(&full);
    assert!(
        scatter < 0.6 * scatter_full,
        "sway force sd {scatter} vs full-thrust slews {scatter_full}"
    );
}

/// Wave-drift damping (Aranha, off by default): in head seas it resists surge motion (dX/du < 0),
/// and on the soft mooring S2 it lowers the slow surge motion.
#[test]
fn wave_drift_damping_resists_slow_motion() {
    let body = |on: bool| {
        format!(
            "methods = [\"mooring_s2\"]\nheadings_deg = [0.0]\n{}[waves]\nhs_m = 0.092\ntp_s = 1.534\ndrift_damping = {on}\n\
             [[environment]]\nname = \"head\"\n",
            common::header(1, 0.05, 600.0, 60.0)
        )
    };
    let (off, on) = (
        common::campaign(&body(false)).scenario,
        common::campaign(&body(true)).scenario,
    );
    let st = start(&on.vessels[0], &on.cases[0].condition, &on.settings, 0);
    assert!(st.drift_damping[0][0] < 0.0, "{:?}", st.drift_damping);
    assert!(
        st.drift_damping[1][0].abs() < 1e-6 * st.drift_damping[0][0].abs(),
        "no sway from surge in head seas"
    );
    let st_off = start(&off.vessels[0], &off.cases[0].condition, &off.settings, 0);
    assert_eq!(st_off.drift_damping, [[0.0; 2]; 3]);
    let sd = |s: &dpmc::scenario::Scenario| {
        (0..4)
            .map(|k| simulate(&s.vessels[0], &s.cases[0].condition, &s.settings, k, None).sd_position_xy[0])
            .sum::<f64>()
    };
    assert!(
        sd(&on) < sd(&off),
        "surge sd with damping {} vs without {}",
        sd(&on),
        sd(&off)
    );
}

/// A heading-sensor bias of +2 deg: the DP holds the heading it senses at zero, so the vessel's
/// true mean heading settles at -2 deg (calm water, no load).
#[test]
fn a_heading_sensor_bias_turns_the_vessel_by_minus_the_bias() {
    let body = format!(
        "methods = [\"dp\"]\nheadings_deg = [0.0]\n{}[[environment]]\nname = \"calm\"\n",
        common::header(1, 0.05, 200.0, 200.0)
    );
    let s = common::campaign(&body).scenario;
    let s = dpmc::scenario::effects::apply_all(
        &s,
        &dpmc::scenario::effects::parse(&["heading_offset=2".to_string()]).unwrap(),
    );
    let o = simulate(&s.vessels[0], &s.cases[0].condition, &s.settings, 0, None);
    assert!(
        (o.mean_heading_deg + 2.0).abs() < 0.02,
        "mean heading {}",
        o.mean_heading_deg
    );
}

/// A measurement-to-thrust delay tau in the PD loop: to first order e^{-s tau} ~ 1 - s tau, so
/// (M - K_d tau) y'' + (D + K_d - K_p tau) y' + K_p y = 0: less inertia and less damping. For this
/// well-damped loop the closed form puts the set-point response's first zero crossing 1.6% later
/// at 0.25 s and 6.1% later at 0.5 s; the simulated crossing, relative to the undelayed one,
/// follows that ratio within 3% (longer delays leave the first-order range; the ratio cancels the
/// drag and coupling the one-axis form lacks); a zero delay is the undelayed loop exactly.
#[test]
fn a_control_delay_moves_the_set_point_response_as_the_first_order_closed_form() {
    let (s, [m, damping, kp, kd]) = set_point_step();
    let analytic = |tau: f64| first_crossing(m - kd * tau, damping + kd - kp * tau, kp);
    let crossing = |delay: f64| {
        let fx = dpmc::scenario::effects::parse(&[format!("control_delay={delay}")]).unwrap();
        simulated_crossing(&dpmc::scenario::effects::apply_all(&s, &fx))
    };
    let (t0, base) = crossing(0.0);
    let plain = simulate(&s.vessels[0], &s.cases[0].condition, &s.settings, 0, None);
    assert_eq!(base, plain, "zero delay is the undelayed loop");
    for tau in [0.25, 0.5] {
        let (t, _) = crossing(tau);
        let expected = analytic(tau) / analytic(0.0);
        assert!(
            (t / t0 / expected - 1.0).abs() < 0.03,
            "delay {tau}: crossing {t:.2} s = {:.3} of the undelayed, closed form {expected:.3}",
            t / t0
        );
    }
}

/// Inflow loss in a steady beam current: the vessel holds station, so each thruster moves through
/// the water at the current speed U. A thruster whose thrust points up-current sees V_a = U and
/// delivers k n^2 (1 - s U / (n D)). The DP still holds, with the delivered force equal to the
/// current load, and its command rises by the predicted loss: sum of T_i (1 - s U / (n_i D))
/// over the thrusters (T_i from their mean utilisation, n_i = sqrt(T_i / k)) equals the delivered
/// force.
#[test]
fn inflow_loss_in_a_steady_current_matches_the_advance_ratio_law() {
    let (s, load) = common::steady_current_case();
    let dp = s.cases.iter().position(|c| c.labels.method == "dp").unwrap();
    let slope = 1.2;
    let with = dpmc::scenario::effects::apply_all(
        &s,
        &dpmc::scenario::effects::parse(&[format!("inflow_loss.kt_slope={slope}")]).unwrap(),
    );
    let off = simulate(&s.vessels[0], &s.cases[dp].condition, &s.settings, 0, None);
    let on = simulate(&with.vessels[0], &with.cases[dp].condition, &with.settings, 0, None);
    // Both deliver the current load.
    for o in [&off, &on] {
        assert!(
            (o.mean_delivered[1] / load - 1.0).abs() < 0.02,
            "delivered {} vs load {load}",
            o.mean_delivered[1]
        );
    }
    // The command rises by the predicted loss.
    let u = 0.05;
    let mut commanded = 0.0;
    let mut predicted = 0.0;
    for (i, t) in with.vessels[0].thrusters.iter().enumerate() {
        let thrust = on.thruster_mean_utilisation[i] * t.max_thrust;
        let n = (thrust / t.bollard_k).sqrt();
        commanded += thrust;
        predicted += thrust * dpmc::model::thrusters::inflow_factor(slope, u, n * t.diameter);
    }
    assert!(
        commanded > 1.02 * on.mean_delivered[1].abs(),
        "the loss shows: {commanded} vs {}",
        on.mean_delivered[1]
    );
    assert!(
        (predicted / on.mean_delivered[1].abs() - 1.0).abs() < 0.03,
        "predicted delivered {predicted} vs simulated {} (commanded {commanded})",
        on.mean_delivered[1]
    );
}

/// The default observer keeps the D action: with the vessel file's wave-filtering rule, the DP
/// position SD in quartering and beam seas (the paper's waves, no wind, 3 h full scale) is within
/// 40% of the same controller acting on the true LF state (`observer = "ideal"`), and above it
/// (a real filter cannot beat the true state by more than the Monte Carlo noise).
#[test]
fn default_observer_is_within_40_percent_of_the_ideal_observer() {
    let body = format!(
        "methods = [\"dp\"]\nheadings_deg = [45.0, 90.0]\n{}[waves]\nhs_m = 0.092\ntp_s = 1.534\ngamma = 3.3\n[[environment]]\nname = \"none\"\n",
        common::header(8, 0.05, 1707.6, 120.0)
    );
    let s = common::campaign(&body).scenario;
    let ideal = s.map_dp("ideal_observer", 1.0, |d| d.ideal_observer = true);
    let sd = |s: &dpmc::scenario::Scenario, case: usize| {
        let o: Vec<f64> = (0..8)
            .map(|k| simulate(&s.vessels[0], &s.cases[case].condition, &s.settings, k, None).sd_position)
            .collect();
        dpmc::stats::mean_sd(&o).0
    };
    for (case, heading) in [(0, "quartering"), (1, "beam")] {
        let (kalman, truth) = (sd(&s, case), sd(&ideal, case));
        let ratio = kalman / truth;
        assert!(
            (0.95..1.4).contains(&ratio),
            "{heading}: Kalman {kalman:.4} m vs ideal {truth:.4} m"
        );
    }
}

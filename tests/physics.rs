//! Analytic and statistical checks of the simulator against independent expectations.

mod common;

use dpmc::model::sim::{simulate, Trace};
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

/// A steady beam current on a mooring gives offset F / K; on DP without integral action, F / P.
/// F is the cross-flow drag 0.5 rho T C_D L V^2 plus the linear damping D V on the relative
/// velocity, computed here from the vessel file's numbers.
#[test]
fn steady_current_offset_is_force_over_stiffness() {
    let (c, f) = common::steady_current_case();
    for (i, stiffness) in common::SWAY_STIFFNESS.into_iter().enumerate() {
        let o = simulate(&c.vessels[0], &c.cases[i].condition, &c.settings, 0, None);
        let expect = f / stiffness;
        let y = o.mean_position[1];
        assert!(
            (y / expect - 1.0).abs() < 0.01,
            "{}: offset {y:.5} m vs F/K {expect:.5} m",
            c.cases[i].labels.method
        );
        // And the stationkeeping force reports the environmental load, F.
        assert!(
            (o.mean_force[1] / f - 1.0).abs() < 0.01,
            "force {} vs {f}",
            o.mean_force[1]
        );
    }
}

/// The synthesised sea: the realised elevation record's variance matches the components'
/// sum a_i^2 / 2, and over seeds that matches the discretised spectrum, whose m0 is Hs^2 / 16.
#[test]
fn wave_record_variance_matches_spectrum() {
    let body = format!(
        "methods = [\"mooring_s2\"]\nheadings_deg = [0.0]\n{}[waves]\nhs_m = 0.092\ntp_s = 1.534\ngamma = 3.3\ncomponents = 200\n\
         [[environment]]\nname = \"waves\"\n",
        common::header(1, 0.05, 1707.6, 0.0)
    );
    let c = common::campaign(&body).scenario;
    let cond = &c.cases[0].condition;
    let w = cond.waves.as_ref().unwrap();
    let discrete_m0: f64 = w
        .frequencies
        .omega
        .iter()
        .map(|&om| w.spectrum.density(om) * w.frequencies.d_omega)
        .sum();
    // Truncation to [0.6, 3.5] wp and random frequencies in bins cost under 1.5% of m0.
    assert!((4.0 * discrete_m0.sqrt() / 0.092 - 1.0).abs() < 0.015);
    let seeds = 24;
    let mut m0_mean = 0.0;
    for s in 0..seeds {
        let o = simulate(&c.vessels[0], cond, &c.settings, s, None);
        // 3-hour record, 200 components: record variance within 6% of the component sum.
        let (hr, hc) = (o.hs_record, o.hs_components);
        assert!(
            (hr / hc - 1.0).abs() < 0.06,
            "seed {s}: Hs record {hr} vs components {hc}"
        );
        m0_mean += (hc / 4.0).powi(2) / seeds as f64;
    }
    // E[sum a^2/2] = sum S dw; each seed's sum has a relative sd of ~1/sqrt(N_eff) ~ 0.15.
    assert!(
        (m0_mean / discrete_m0 - 1.0).abs() < 0.1,
        "mean m0 {m0_mean} vs {discrete_m0}"
    );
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

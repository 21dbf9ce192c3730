//! The LF damping budget (`docs/physics.md` section 4): how much damping the quadratic drag
//! already gives on a mooring's slow motion, beside the vessel's linear LF damping, so the linear
//! term can be set to what the drag does not give. Per mooring condition with waves (no
//! current), one realisation is traced, the LF velocity taken by central differences of the LF
//! position, and the drag's equivalent linear damping found by stochastic linearisation:
//! B_eq = -sum(F_drag v) / sum(v^2) per axis (Roberts & Spanos 1990; for Gaussian v and a pure
//! strip drag this is sqrt(8 / pi) 0.5 rho T C_D L sigma_v).

use crate::model::sim::{simulate, Trace};
use crate::model::Holding;
use crate::scenario::Scenario;

/// The damping budget of one condition and axis.
#[derive(Clone, Debug, serde::Serialize)]
pub struct DampingShare {
    pub method: String,
    pub wave_heading_deg: f64,
    pub environment: String,
    /// `surge`, `sway` or `yaw`.
    pub axis: &'static str,
    /// The vessel's linear LF damping (N s/m; yaw N m s/rad).
    pub linear: f64,
    /// The drag's equivalent linear damping on this record's LF motion (same units).
    pub drag_equivalent: f64,
    /// drag_equivalent / linear (-).
    pub drag_share: f64,
}

/// The budget of every mooring condition with waves and no current, on wave seed `seed`.
pub fn damping_budget(scenario: &Scenario, seed: u32) -> Vec<DampingShare> {
    let mut out = Vec::new();
    for (case, c) in scenario.cases.iter().enumerate() {
        let cond = &c.condition;
        if !matches!(cond.holding, Holding::Mooring { .. }) || cond.waves.is_none() || cond.current.is_some() {
            continue;
        }
        let vessel = scenario.vessel_of(case);
        let mut tr = Trace::every(1);
        simulate(vessel, cond, &scenario.settings, seed, Some(&mut tr));
        let (mut fv, mut vv) = ([0.0; 3], [0.0; 3]);
        for i in 1..tr.eta.len().saturating_sub(1) {
            let dt = tr.t[i + 1] - tr.t[i - 1];
            let d: [f64; 3] = std::array::from_fn(|k| (tr.eta[i + 1][k] - tr.eta[i - 1][k]) / dt);
            let (s, co) = tr.eta[i][2].sin_cos();
            let nu = [co * d[0] + s * d[1], -s * d[0] + co * d[1], d[2]];
            let f = vessel.current_drag.load(nu[0], nu[1], nu[2]);
            for k in 0..3 {
                fv[k] += f[k] * nu[k];
                vv[k] += nu[k] * nu[k];
            }
        }
        for (k, axis) in ["surge", "sway", "yaw"].into_iter().enumerate() {
            let drag_equivalent = if vv[k] > 0.0 { -fv[k] / vv[k] } else { 0.0 };
            let linear = vessel.linear_damping[k];
            out.push(DampingShare {
                method: c.labels.method.clone(),
                wave_heading_deg: c.labels.wave_heading_deg,
                environment: c.labels.environment.clone(),
                axis,
                linear,
                drag_equivalent,
                drag_share: drag_equivalent / linear,
            });
        }
    }
    out
}

/// The linear LF damping time constants M_ii / B_ii (s, campaign scale) that, with the drag's
/// equivalent damping on the beam-sea mooring records (wave heading 90 deg, mean over those
/// conditions), give the total LF damping `total` (time constants, s): B_lin = M / T_total -
/// B_eq, iterated to a fixed point because a lighter linear term lets the motion, and with it the
/// drag's share, grow. An axis where the drag alone exceeds the total gets infinity (no linear
/// term). `None` when the scenario has no such condition.
pub fn residual_time_constants(scenario: &Scenario, total: [f64; 3], seed: u32) -> Option<[f64; 3]> {
    let mass = scenario.vessels.first()?.mass_matrix();
    let b_total: [f64; 3] = std::array::from_fn(|k| mass[k][k] / total[k]);
    let mut b_lin = b_total;
    let mut s = scenario.clone();
    for _ in 0..5 {
        s = s.map_vessels("linear_damping", 0.0, |v| v.linear_damping = b_lin);
        let beam: Vec<DampingShare> = damping_budget(&s, seed)
            .into_iter()
            .filter(|r| (r.wave_heading_deg - 90.0).abs() < 1e-9)
            .collect();
        if beam.is_empty() {
            return None;
        }
        b_lin = std::array::from_fn(|k| {
            let eq: Vec<f64> = beam.iter().skip(k).step_by(3).map(|r| r.drag_equivalent).collect();
            (b_total[k] - eq.iter().sum::<f64>() / eq.len() as f64).max(0.0)
        });
    }
    Some(std::array::from_fn(|k| mass[k][k] / b_lin[k]))
}

/// The budget section of `validation.md`: per condition the drag's share of the linear term per
/// axis, and the residual time constants that keep the total at the vessel's present linear
/// values.
pub fn to_markdown(scenario: &Scenario, rows: &[DampingShare]) -> String {
    let mut s = String::from(
        "\n## LF damping budget (moorings, waves, wave seed 0)\n\nThe cross-flow drag's equivalent linear damping on each \
         record's LF motion (stochastic linearisation), as a share of the vessel's linear LF damping, which stands for what \
         the drag does not give (LF radiation and wave-drift damping; docs/physics.md section 4).\n\n| method | heading \
         (deg) | environment | surge | sway | yaw |\n|---|---|---|---|---|---|\n",
    );
    for r in rows.chunks(3) {
        s += &format!(
            "| {} | {:.0} | {} | {:.2} | {:.2} | {:.2} |\n",
            r[0].method, r[0].wave_heading_deg, r[0].environment, r[0].drag_share, r[1].drag_share, r[2].drag_share
        );
    }
    if let Some(v) = scenario.vessels.first() {
        s += &total_statement(v, rows);
    }
    s
}

/// The model's LF damping as it is: the linear term (M/B, the vessel's present constants) with
/// the drag's equivalent on top, in total M / (B_lin + B_eq) = T_lin / (1 + share) per axis, the
/// share averaged over the beam-sea rows. A measured total (a decay test's) is compared with the
/// total, and matched by [`residual_time_constants`] of it: the linear constants are not the
/// total, and the drag is not to be subtracted from them again.
fn total_statement(v: &crate::model::Vessel, rows: &[DampingShare]) -> String {
    let m = v.mass_matrix();
    let linear: [f64; 3] = std::array::from_fn(|k| m[k][k] / v.linear_damping[k]);
    let share = |axis: &str| {
        let s: Vec<f64> = rows
            .iter()
            .filter(|r| r.axis == axis && (r.wave_heading_deg - 90.0).abs() < 1e-9)
            .map(|r| r.drag_share)
            .collect();
        if s.is_empty() {
            0.0
        } else {
            s.iter().sum::<f64>() / s.len() as f64
        }
    };
    let total: Vec<f64> = ["surge", "sway", "yaw"]
        .iter()
        .zip(linear)
        .map(|(a, t)| t / (1.0 + share(a)))
        .collect();
    format!(
        "\nThe model's LF damping is the linear term, M/B = {:.1} / {:.1} / {:.1} s (surge / sway / yaw), with the drag's \
         equivalent on top: in total M/(B_lin + B_eq) = {:.1} / {:.1} / {:.1} s in the beam seas. A measured total (a decay \
         test's) compares with the total; to match one, set the linear term to `damping::residual_time_constants` of it \
         (the drag is already in the model and is not to be subtracted again). Table 25 publishes no surge, sway or yaw \
         damping ratio.\n",
        linear[0], linear[1], linear[2], total[0], total[1], total[2]
    )
}

#[cfg(test)]
mod tests {
    /// Stochastic linearisation of a pure strip drag F = -c |v| v on Gaussian v: the estimator
    /// -sum(F v) / sum(v^2) gives sqrt(8 / pi) c sigma_v (the closed form this module cites).
    #[test]
    fn stochastic_linearisation_of_quadratic_drag_on_gaussian_motion() {
        let (c, sigma) = (3.0, 0.2);
        let mut state = 12345u64;
        let mut uniform = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let (mut fv, mut vv) = (0.0, 0.0);
        for _ in 0..200_000 {
            let v = sigma * (-2.0 * uniform().ln()).sqrt() * (2.0 * std::f64::consts::PI * uniform()).cos();
            let f = -c * v.abs() * v;
            fv += f * v;
            vv += v * v;
        }
        let expected = (8.0 / std::f64::consts::PI).sqrt() * c * sigma;
        assert!((-fv / vv / expected - 1.0).abs() < 0.01, "{} vs {expected}", -fv / vv);
    }
}

//! The decay periods as evidence (docs/physics.md section 4, "The decay periods as evidence"):
//! Table 25's mooring periods as items, each with its uncertainty, and the one-change
//! hypotheses that could close a period outside tolerance fitted to them by simulation. Per
//! axis: the vessel's added inertia (shared by every mooring's decay, so one factor moves every
//! period of the axis alike), one mooring's stiffness, and every mooring's stiffness together
//! (the library's `mooring_yaw_stiffness` in yaw). A period a correct change could not give
//! (below the dry-mass bound) is left out, as `validate` leaves it.
//!
//! Two moorings in one axis are what tells stiffness from inertia: T = 2 pi sqrt(M / K), so a
//! shared inertia change scales both periods by one factor, while the measured ratio of the
//! periods fixes the stiffness ratio (K_a / K_b = (T_b / T_a)^2).

use super::decay::{simulated_period, DecayResult};
use crate::model::Holding;
use crate::scenario::Scenario;

/// The reading resolution of Table 25's periods (s, model scale): half the last published digit
/// (0.1 s) over sqrt 3, a uniform rounding error.
pub const PERIOD_RESOLUTION_S: f64 = 0.05 / 1.732_050_807_568_877_2;

/// An ESTIMATE of a decay period's own scatter as a fraction of the period: a period from the
/// zero crossings of a few lightly damped cycles, read from one record (Table 23 states none).
pub const PERIOD_SCATTER: f64 = 0.01;

/// The standard uncertainty of a measured decay period `t` (s): the resolution and the scatter
/// in quadrature.
pub fn period_uncertainty(t: f64) -> f64 {
    (PERIOD_RESOLUTION_S.powi(2) + (PERIOD_SCATTER * t).powi(2)).sqrt()
}

/// One hypothesis fitted to the periods of one axis.
#[derive(Clone, Debug, serde::Serialize)]
pub struct DecayHypothesis {
    pub mode: String,
    /// "as stated", "added inertia", "stiffness of <method>", "stiffness of every mooring".
    pub change: String,
    /// The fitted factor on the model's value (1 for "as stated").
    pub factor: f64,
    /// The periods (s) with the change, in the order of `methods`.
    pub simulated_s: Vec<f64>,
    pub methods: Vec<String>,
    pub measured_s: Vec<f64>,
    /// sum z^2 over the axis's periods, z = (simulated - measured) / u.
    pub sum_z2: f64,
    /// Periods less fitted parameters.
    pub dof: usize,
    /// The chi-square probability of a misfit this large or larger on `dof` (1 at 0 dof).
    pub p_value: f64,
}

impl DecayHypothesis {
    /// The periods support the change where its misfit is within what their uncertainty leaves
    /// (p >= 0.05) and it has a degree of freedom left to be judged on; "exact" where it has
    /// none (as many parameters as periods), "contradicted" otherwise.
    pub fn verdict(&self) -> &'static str {
        if self.dof == 0 {
            "exact (no degree of freedom left)"
        } else if self.p_value >= 0.05 {
            "supported"
        } else {
            "contradicted"
        }
    }
}

/// The periods' misfit for the scenario: per row, the simulated period and z.
fn misfit(scenario: &Scenario, rows: &[&DecayResult], axis: usize) -> (Vec<f64>, f64) {
    let sim: Vec<f64> = rows
        .iter()
        .map(|r| simulated_period(scenario, &r.method, axis, r.measured_s).unwrap_or(f64::NAN))
        .collect();
    let q = rows
        .iter()
        .zip(&sim)
        .map(|(r, s)| ((s - r.measured_s) / period_uncertainty(r.measured_s)).powi(2))
        .sum();
    (sim, q)
}

/// The scenario with one change: `who` None scales the vessels' added inertia in `axis`,
/// `Some(None)` every mooring's stiffness, `Some(Some(m))` mooring `m`'s.
fn changed(scenario: &Scenario, axis: usize, who: Option<Option<&str>>, f: f64) -> Scenario {
    match who {
        None => scenario.map_vessels(&format!("decay_added_inertia.{axis}"), f, |v| {
            v.added_mass[axis][axis] *= f
        }),
        Some(method) => {
            let mut s = scenario.clone();
            for c in s
                .cases
                .iter_mut()
                .filter(|c| method.is_none_or(|m| c.labels.method == m))
            {
                if let Holding::Mooring { stiffness } = &mut c.condition.holding {
                    stiffness[axis] *= f;
                }
            }
            s
        }
    }
}

/// The factor in [0.1, 10] minimising `q` (golden-section search on its logarithm, to 1e-4).
fn minimise(q: &dyn Fn(f64) -> f64) -> f64 {
    let (mut a, mut b) = (0.1f64.ln(), 10f64.ln());
    let r = 0.618_033_988_749_894_9;
    let (mut c, mut d) = (b - r * (b - a), a + r * (b - a));
    let (mut qc, mut qd) = (q(c.exp()), q(d.exp()));
    while b - a > 1e-4 {
        if qc < qd {
            b = d;
            d = c;
            qd = qc;
            c = b - r * (b - a);
            qc = q(c.exp());
        } else {
            a = c;
            c = d;
            qc = qd;
            d = a + r * (b - a);
            qd = q(d.exp());
        }
    }
    (0.5 * (a + b)).exp()
}

/// Per axis with a period outside tolerance, the hypotheses fitted to that axis's periods that
/// the dry mass does not contradict: as stated, the added inertia, each mooring's stiffness
/// alone, every mooring's together.
pub fn fit_hypotheses(scenario: &Scenario, rows: &[DecayResult]) -> Vec<DecayHypothesis> {
    let mut out = Vec::new();
    for (axis, mode) in ["surge", "sway", "yaw"].iter().enumerate() {
        let used: Vec<&DecayResult> = rows.iter().filter(|r| r.mode == *mode && !r.inconsistent).collect();
        if used.iter().all(|r| r.within_tolerance) {
            continue;
        }
        let methods: Vec<String> = used.iter().map(|r| r.method.clone()).collect();
        let mut whos: Vec<(String, Option<Option<&str>>)> = vec![("added inertia".into(), None)];
        whos.extend(
            methods
                .iter()
                .map(|m| (format!("stiffness of {m}"), Some(Some(m.as_str())))),
        );
        if methods.len() > 1 {
            whos.push(("stiffness of every mooring".into(), Some(None)));
        }
        let push = |out: &mut Vec<DecayHypothesis>, change: String, factor: f64, s: &Scenario, params: usize| {
            let (sim, q) = misfit(s, &used, axis);
            let dof = used.len().saturating_sub(params);
            out.push(DecayHypothesis {
                mode: mode.to_string(),
                change,
                factor,
                simulated_s: sim,
                methods: methods.clone(),
                measured_s: used.iter().map(|r| r.measured_s).collect(),
                sum_z2: q,
                dof,
                p_value: if dof == 0 {
                    1.0
                } else {
                    super::diagnose::naming::chi2_sf(q, dof)
                },
            });
        };
        push(&mut out, "as stated".into(), 1.0, scenario, 0);
        for (change, who) in whos {
            let f = minimise(&|f| misfit(&changed(scenario, axis, who, f), &used, axis).1);
            push(&mut out, change, f, &changed(scenario, axis, who, f), 1);
        }
    }
    out
}

/// The section of `validation.md` and `diagnosis.md`.
pub fn to_markdown(h: &[DecayHypothesis]) -> String {
    if h.is_empty() {
        return String::new();
    }
    let mut s = format!(
        "\n## The decay periods as evidence (Table 25)\n\nPer axis with a period outside tolerance, each one-change \
         hypothesis fitted to that axis's periods by simulating the decays (calm water, deterministic; periods below \
         the dry-mass bound left out). Each period's uncertainty: its reading resolution ({PERIOD_RESOLUTION_S:.3} s) \
         and {:.0}% of the period (an ESTIMATE of one record's scatter; Table 23 states none), in quadrature. A \
         change is supported where the misfit left is within what that uncertainty allows (chi-square p >= 0.05 on \
         the periods less one); the added inertia is shared by every mooring's decay, so it moves their periods \
         alike, and so does every mooring's stiffness scaled by one factor: the decays alone cannot tell a shared \
         stiffness change from an inertia change (the stationkeeping items can, through the mean offsets). One \
         mooring's stiffness moves its own period only.\n\n| \
         mode | change | factor on the model's | periods (measured -> simulated, s) | sum z^2 | dof | p | verdict \
         |\n|---|---|---|---|---|---|---|---|\n",
        100.0 * PERIOD_SCATTER
    );
    for x in h {
        let periods: Vec<String> = x
            .methods
            .iter()
            .zip(x.measured_s.iter().zip(&x.simulated_s))
            .map(|(m, (a, b))| format!("{m} {a:.2} -> {b:.2}"))
            .collect();
        s += &format!(
            "| {} | {} | {:.3} | {} | {:.1} | {} | {:.2e} | {} |\n",
            x.mode,
            x.change,
            x.factor,
            periods.join("; "),
            x.sum_z2,
            x.dof,
            x.p_value,
            x.verdict()
        );
    }
    s
}

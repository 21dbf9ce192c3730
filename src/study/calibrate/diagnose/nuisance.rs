//! The shared systematic errors of a basin's data as nuisance parameters (docs/physics.md
//! section 10, "Shared systematic errors"; GUM, JCGM 100:2008 section 5.2: a Type B error
//! common to several results correlates them). Each is a standard normal theta_k times a column
//! g_k of the items' sensitivities (campaign units per standard uncertainty), so it enters the
//! stage's covariance as g_k g_k' (marginalised: linear and Gaussian), and after the fit the
//! value the residuals ask of it is compared with its prior:
//!
//! - a load-cell factor per instrument (S1, S2, the DP's bollard cells; Table 23: 1.05-1.40% of
//!   the reading): D = D_true (1 + beta), g = -u_shared sign(D) on each force item of the
//!   instrument; Fx, Fy and the force magnitude move together;
//! - the tracking's heading offset (0.05 deg) on the mean headings;
//! - an Hs and a Tp factor per sea state (heading; 1.2% and 3.6%) and one wind-speed factor
//!   (1.56%): g the simulated change of each item (common seeds) for a 5% change of the input,
//!   scaled to its stated uncertainty. A DP force item judged against the moorings' load
//!   reference sees none of them (the inputs cancel between the two methods of the same sea).

use nalgebra::{DMatrix, DVector};

use crate::scenario::effects::{apply_all, Applied};

use super::super::compare::{CompareError, Comparison};
use super::super::inputs::{perturbed, Input};
use super::super::measured::Quantity;
use super::likelihood::Evaluator;

/// The relative change of an input the sensitivities are simulated with.
const STEP: f64 = 0.05;

/// A nuisance's size in prior standard deviations beyond which the fit's need of it is listed,
/// and makes the verdict `inconsistent input` where it alone explains the gap left: 3 sigma.
pub const INCONSISTENT_SIGMA: f64 = 3.0;

/// The shared errors of a stage's items: their names, their stated standard uncertainties (as
/// text) and the sensitivities G (items x nuisances, campaign units per prior SD).
#[derive(Clone, Debug, Default)]
pub struct Nuisance {
    pub names: Vec<String>,
    pub prior: Vec<String>,
    /// The prior SD in the input's own unit ("%" of Hs, Tp or wind speed; "deg"), where one
    /// number states it (a load cell's varies by component).
    pub prior_sd: Vec<Option<(f64, &'static str)>>,
    pub g: DMatrix<f64>,
}

/// A shared error the residuals ask far more of than its stated uncertainty allows.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Inconsistency {
    pub stage: crate::scenario::effects::Stage,
    pub nuisance: String,
    /// The stated standard uncertainty, as text (e.g. "1.2% of Hs").
    pub prior: String,
    /// The generalised least-squares estimate without its prior, in prior SDs, and its own
    /// standard error in prior SDs.
    pub sigma: f64,
    pub standard_error: f64,
    /// The conflict with the prior: sigma / sqrt(1 + standard_error^2).
    pub conflict: f64,
    /// The items that carry it most (largest |g| / u).
    pub items: Vec<String>,
    /// Whether the stage's gap is within what a correct model leaves once this error is free:
    /// the input, not the model, explains the gap.
    pub explains_gap: bool,
    /// The estimate in the input's own unit (sigma x the prior SD: "%" or "deg") where one
    /// number states the prior.
    pub estimate: Option<(f64, &'static str)>,
    /// |conflict| beyond [`INCONSISTENT_SIGMA`].
    pub beyond_prior: bool,
}

/// The nuisance columns of the stage's items `idx` at the stage's start (`fixed`, comparison
/// `start`).
pub(super) fn columns(
    ev: &Evaluator,
    idx: &[usize],
    fixed: &[Applied],
    start: &Comparison,
) -> Result<Nuisance, CompareError> {
    let n = idx.len();
    let mut names = Vec::new();
    let mut prior = Vec::new();
    let mut prior_sd = Vec::new();
    let mut cols: Vec<DVector<f64>> = Vec::new();
    // Instruments: the load cells of each method, the tracking's rotation.
    let mut instruments: Vec<String> = Vec::new();
    for &i in idx {
        let it = &ev.items[i];
        let name = match it.quantity {
            Quantity::MeanHeading => "tracking heading offset".to_string(),
            Quantity::SdPosition => continue,
            _ => format!("{} load cells", it.method),
        };
        if it.u_shared > 0.0 && !instruments.contains(&name) {
            instruments.push(name);
        }
    }
    for name in instruments {
        let g = DVector::from_fn(n, |a, _| {
            let it = &ev.items[idx[a]];
            let own = match it.quantity {
                Quantity::MeanHeading => name == "tracking heading offset",
                Quantity::SdPosition => false,
                _ => name == format!("{} load cells", it.method),
            };
            match (own, it.quantity) {
                (false, _) => 0.0,
                (true, Quantity::MeanHeading) => -it.u_shared,
                (true, _) => -it.u_shared * it.value.signum(),
            }
        });
        prior.push(if name.starts_with("tracking") {
            format!("{} deg", ev.unc.tracking_deg)
        } else {
            "Table 23 percent of reading".to_string()
        });
        prior_sd.push(name.starts_with("tracking").then_some((ev.unc.tracking_deg, "deg")));
        names.push(name);
        cols.push(g);
    }
    // Inputs: Hs and Tp per sea state, the wind speed; simulated on the stage's seeds.
    let mut headings: Vec<(String, f64)> = Vec::new();
    for &i in idx {
        let it = &ev.items[i];
        if !headings.iter().any(|h| h.0 == it.wave_heading) {
            headings.push((it.wave_heading.clone(), it.heading_deg));
        }
    }
    let base = apply_all(ev.base, fixed);
    let mut inputs: Vec<(String, String, Input, f64)> = Vec::new();
    for (label, deg) in &headings {
        inputs.push((
            format!("Hs of the {label} sea"),
            format!("{}% of Hs", ev.unc.wave_hs_percent),
            Input::Hs(*deg),
            ev.unc.wave_hs_percent / 100.0,
        ));
        inputs.push((
            format!("Tp of the {label} sea"),
            format!("{}% of Tp", ev.unc.wave_tp_percent),
            Input::Tp(*deg),
            ev.unc.wave_tp_percent / 100.0,
        ));
    }
    if idx.iter().any(|&i| ev.items[i].wind != "none") {
        inputs.push((
            "wind speed".into(),
            format!("{}% of the speed", ev.unc.wind_speed_percent),
            Input::Wind,
            ev.unc.wind_speed_percent / 100.0,
        ));
    }
    for (name, stated, input, sd) in inputs {
        if sd <= 0.0 {
            continue;
        }
        ev.progress.message(&format!("sensitivity of the items to the {name}"));
        let moved = ev.run_scenario(&perturbed(&base, input, 1.0 + STEP), idx)?.0;
        let g = DVector::from_fn(n, |a, _| {
            if ev.referenced(idx[a]) {
                return 0.0;
            }
            (moved.items[a].simulated - start.items[a].simulated) / STEP * sd
        });
        if g.amax() > 0.0 {
            names.push(name);
            prior.push(stated);
            prior_sd.push(Some((100.0 * sd, "%")));
            cols.push(g);
        }
    }
    let g = if cols.is_empty() {
        DMatrix::zeros(n, 0)
    } else {
        DMatrix::from_columns(&cols)
    };
    Ok(Nuisance {
        names,
        prior,
        prior_sd,
        g,
    })
}

/// What the residuals `r` (campaign units, the stage's items `idx`, covariance `v` with the
/// nuisance in it) ask of each shared error, flagged where beyond [`INCONSISTENT_SIGMA`]: its
/// generalised least-squares estimate from r without its own prior (the covariance without
/// g_k g_k'), in prior SDs, against the prior (Evans & Moshonov 2006, Bayesian Anal. 1: prior-
/// data conflict). `labels` name the items.
#[allow(clippy::too_many_arguments)]
pub(super) fn inconsistencies(
    stage: crate::scenario::effects::Stage,
    nuisance: &Nuisance,
    v: &DMatrix<f64>,
    r: &[f64],
    labels: &[String],
    u: &[f64],
    dof: usize,
    stages: usize,
) -> Vec<Inconsistency> {
    let r = DVector::from_column_slice(r);
    let mut out = Vec::new();
    for k in 0..nuisance.g.ncols() {
        let g = nuisance.g.column(k).clone_owned();
        let without = v - &g * g.transpose();
        let Some(w) = super::likelihood::spd_inverse(&without) else {
            continue;
        };
        let info = (g.transpose() * &w * &g)[(0, 0)];
        if info <= 0.0 {
            continue;
        }
        // r = -g theta + error with the sign of the column: theta = -(g'Wg)^-1 g'W r.
        let sigma = -(g.transpose() * &w * &r)[(0, 0)] / info;
        let se = 1.0 / info.sqrt();
        let conflict = sigma / (1.0 + se * se).sqrt();
        let left = (r.transpose() * &w * &r)[(0, 0)] - (g.transpose() * &w * &r)[(0, 0)].powi(2) / info;
        let explains_gap = !super::naming::gap_significant(left, dof.saturating_sub(1), stages);
        let mut carry: Vec<(usize, f64)> = (0..g.len()).map(|a| (a, (g[a] / u[a]).abs())).collect();
        carry.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        out.push(Inconsistency {
            stage,
            nuisance: nuisance.names[k].clone(),
            prior: nuisance.prior[k].clone(),
            sigma,
            standard_error: se,
            conflict,
            items: carry.iter().take(4).map(|(a, _)| labels[*a].clone()).collect(),
            explains_gap,
            estimate: nuisance.prior_sd[k].map(|(sd, unit)| (sigma * sd, unit)),
            beyond_prior: conflict.abs() > INCONSISTENT_SIGMA,
        });
    }
    out
}

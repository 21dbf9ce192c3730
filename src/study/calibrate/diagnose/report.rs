//! `diagnosis.md` and the model discrepancy left after the named effects.

use super::super::compare::Comparison;
use super::super::measured::{Item, Quantity};
use super::{family_size, Diagnosis, RIVAL_AICC};

/// The model discrepancy of one quantity after the fit (Kennedy & O'Hagan 2001, JRSS B 63: the
/// part of the gap between model and data no parameter explains): the method-of-moments variance
/// sigma_d^2 = max(0, mean(e^2 - u^2)) over the quantity's items, e the error after the named
/// effects and u its stated uncertainty (measurement, record, Monte Carlo, input).
/// `run --calibration` adds it to the predictive intervals of the same summary metric.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Discrepancy {
    /// The measured quantity (`mean_fx`, ...) and the summary metric it is (`mean_fx_n`, ...).
    pub quantity: String,
    pub metric: String,
    pub items: usize,
    /// sigma_d in campaign units (N or m) and at full scale (Froude).
    pub sd: f64,
    pub unit: String,
    pub sd_full_scale: f64,
}

/// [`Discrepancy`] per quantity of `after`'s items, in the order of first appearance.
pub fn discrepancy(after: &Comparison, items: &[Item], to_full: crate::units::Froude) -> Vec<Discrepancy> {
    let mut out: Vec<Discrepancy> = Vec::new();
    let mut quantities: Vec<Quantity> = Vec::new();
    for it in items {
        if !quantities.contains(&it.quantity) {
            quantities.push(it.quantity);
        }
    }
    for q in quantities {
        let excess: Vec<f64> = after
            .items
            .iter()
            .zip(items)
            .filter(|(_, it)| it.quantity == q)
            .map(|(r, _)| r.error * r.error - r.u * r.u)
            .collect();
        let var = (excess.iter().sum::<f64>() / excess.len().max(1) as f64).max(0.0);
        let sd = var.sqrt();
        out.push(Discrepancy {
            quantity: q.name().to_string(),
            metric: q.metric().to_string(),
            items: excess.len(),
            sd,
            unit: q.unit().to_string(),
            sd_full_scale: match q {
                Quantity::SdPosition => to_full.length(sd),
                Quantity::MeanHeading => sd,
                _ => to_full.force(sd),
            },
        });
    }
    out
}

/// Whether parameter `p` of effect `effect` at `x` sits on a bound of its (non-periodic) range.
pub fn at_bound(effect: &str, p: &str, x: f64) -> bool {
    crate::scenario::effects::LIBRARY
        .iter()
        .find(|e| e.name == effect)
        .and_then(|e| e.params.iter().find(|q| q.name == p))
        .is_some_and(|q| {
            !q.periodic
                && q.neutral != x
                && ((x - q.lo).abs() < 1e-9 * (q.hi - q.lo) || (q.hi - x).abs() < 1e-9 * (q.hi - q.lo))
        })
}

/// `diagnosis.md`: the verdict, the names and why others were not named, the stages' rule and
/// gap, the discrepancy, the detectability and the ranking.
pub fn to_markdown(d: &Diagnosis, title: &str) -> String {
    let mut s = format!("# {title}\n\n**Verdict: {}**\n\n", d.verdict);
    for f in &d.effects {
        let iv: Vec<String> = f
            .interval
            .iter()
            .map(|(k, [lo, hi])| {
                let x = f.applied.parameters[k];
                let at_bound = if at_bound(&f.applied.name, k, x) {
                    " **at the bound of its range: the items ask for more than the library allows, so the value \
                     and its interval are the bound's, not the data's**"
                } else {
                    ""
                };
                match f.profile_interval.get(k) {
                    Some([a, b]) => {
                        format!("{k} = {x:.4}{at_bound} (95% profile {a:.4} to {b:.4}; Wald {lo:.4} to {hi:.4})")
                    }
                    None => format!("{k} = {x:.4}{at_bound} (95% Wald {lo:.4} to {hi:.4})"),
                }
            })
            .collect();
        s += &format!(
            "- `{}` ({:?} stage): {}; misfit Q {:.1} -> {:.1} over {} items, QAICc gain {:.1}, p = {:.2e} against the stage's critical {:.2e}, leave-one-heading-out {}/{} (held-out misfit fell {:.1})\n",
            f.candidate,
            f.stage,
            iv.join(", "),
            f.chi2_before,
            f.chi2_after,
            f.items,
            f.aicc_gain,
            f.p_value,
            f.critical_p,
            f.loho_improved,
            f.loho_tried,
            f.loho_fall
        );
    }
    for i in &d.inconsistent {
        s += &format!(
            "- {} ({} stage): the items ask the {} for {:+.1} times its stated uncertainty ({}; +- {:.1}, conflict {:.1} sigma), most at {}\n",
            if i.explains_gap {
                "inconsistent input, which alone explains the gap left"
            } else {
                "input far from its calibration (the gap is not its alone)"
            },
            i.stage.name(),
            i.nuisance,
            i.sigma,
            i.prior,
            i.standard_error,
            i.conflict,
            i.items.join("; ")
        );
    }
    for f in d.ranking.iter().filter(|f| !f.alternative.is_empty()) {
        let alt: Vec<String> = f.alternative.iter().map(|(k, v)| format!("{k}={v:.4}")).collect();
        s += &format!(
            "- two optima: `{}` fits alike at {} (Q {:.1} against {:.1}); these data cannot choose between them\n",
            f.candidate,
            alt.join(" "),
            f.alternative_chi2,
            f.chi2_after
        );
    }
    for p in &d.partial {
        s += &format!("- partial: {p}\n");
    }
    for fam in &d.families {
        let names: Vec<String> = fam.members.iter().map(|m| format!("`{m}`")).collect();
        let list = match names.len() {
            0 | 1 => names.join(""),
            k => format!("{} or {}", names[..k - 1].join(", "), names[k - 1]),
        };
        s += &format!(
            "- family ({} stage): the items change by about {:+.1}% (95% {:+.1}% to {:+.1}%) under {list}; these data \
             cannot tell them apart. They differ most at {} ({:.1} u apart): a measurement there, or where their mechanisms \
             part, would separate them\n",
            fam.stage.name(),
            fam.size_percent,
            fam.size_interval_percent[0],
            fam.size_interval_percent[1],
            fam.separating_item,
            fam.separation_u
        );
    }
    for (a, b, c) in &d.confounded {
        s += &format!("- confounded: `{a}` and `{b}` change the items almost alike (cos {c:.3}); the data cannot tell them apart\n");
    }
    for r in &d.rivals {
        s += &format!(
            "- fits alike: `{}` fits the {} stage's items nearly as well as the named `{}` (QAICc gain {:+.2} against it, within {RIVAL_AICC:.2}: the items favour the name less than 9 to 1) but changes them differently; these items cannot choose between the two\n",
            r.rival,
            r.stage.name(),
            r.named,
            r.gain_difference
        );
    }
    s += &format!(
        "\nPer-item gap mean(z^2), all items: {:.2} before, {:.2} after. Misfit Q / n by stage (before -> after): {}\n\n",
        d.gap_before,
        d.gap_after,
        d.gap_before_by_stage
            .iter()
            .map(|(k, v)| format!(
                "{k} {v:.2} -> {:.2}",
                d.gap_after_by_stage.get(k).copied().unwrap_or(f64::NAN)
            ))
            .collect::<Vec<_>>()
            .join(", ")
    );
    s += &format!(
        "Likelihood: per stage, the generalised least-squares misfit Q = r' V^-1 r with V the items' measurement \
         uncertainty (resolution and the facility's floor, {} N on forces, {} m on positions, model scale), the \
         one-record scatter shared by the items of a sea, the Monte Carlo error of {} common seeds (at most {:.2} of each \
         item's other uncertainty; seed covariance shrunk by Ledoit-Wolf) and the shared systematic errors as nuisance \
         parameters with their stated priors. The rule names at a family-wise {:.0}% and calls a gap unexplained at {:.0}% \
         on data with no effect, over the stages together.\n\n",
        d.facility_floor[0],
        d.facility_floor[1],
        d.seeds,
        d.monte_carlo_ratio,
        100.0 * d.family_alpha,
        100.0 * d.gap_alpha
    );
    s += "| stage | items | Q before | Q after | dof | gap beyond a correct model | overdispersion c | critical p | nuisance |\n|---|---|---|---|---|---|---|---|---|\n";
    for st in &d.stages {
        s += &format!(
            "| {} | {} | {:.1} | {:.1} | {} | {} | {:.2}{} | {:.2e} | {} |\n",
            st.stage.name(),
            st.items,
            st.misfit_before,
            st.misfit_after,
            st.dof_after,
            if st.gap_significant { "yes" } else { "no" },
            st.overdispersion,
            if st.overdispersion_dof > 0 {
                format!(" ({} dof)", st.overdispersion_dof)
            } else {
                " (not estimated)".to_string()
            },
            st.critical_p,
            st.nuisance.join(", ")
        );
    }
    s += "\n";
    s += &tables(d);
    s
}

/// The discrepancy, detectability, ranking and item tables of `diagnosis.md`.
fn tables(d: &Diagnosis) -> String {
    let mut s = String::new();
    s += "## Model discrepancy: what the named effects leave unexplained\n\n\
          sigma_d^2 = max(0, mean(e^2 - u^2)) over each quantity's items after the fit; `dpmc run --calibration \
          diagnosis.json --discrepancy` adds it to the predictive intervals of the same summary metric.\n\n\
          | quantity | items | sigma_d (campaign units) | sigma_d full scale |\n|---|---|---|---|\n";
    for r in &d.discrepancy {
        s += &format!(
            "| {} | {} | {:.4} {} | {:.4} {} |\n",
            r.quantity, r.items, r.sd, r.unit, r.sd_full_scale, r.unit
        );
    }
    s += "\n";
    s += &input_table(&d.input_estimates);
    s += "## Detectability: the smallest size these items could detect\n\n| stage | candidate | parameter | no effect | smallest detectable | searched toward |\n|---|---|---|---|---|---|\n";
    for r in &d.detectability {
        let smallest = r
            .smallest
            .map_or("not in range".to_string(), |v| format!("{v:.4} {}", r.unit));
        s += &format!(
            "| {} | {} | {} | {:.4} | {smallest} | {:.4} |\n",
            r.stage.name(),
            r.candidate,
            r.parameter,
            r.neutral,
            r.toward
        );
    }
    s += &format!(
        "\n(The stage's calibrated naming test over the {} candidates screened, with 80% power, both sides of the \
         no-effect value; a direction is not listed.)\n\n",
        family_size()
    );
    s += "## Candidates, best first per stage\n\n(grid only): screened out by its coarse grid, which could not reach support; its values are the grid's best point.\n\n| stage | candidate | parameters | Q before | after | QAICc gain | p |\n|---|---|---|---|---|---|---|\n";
    for f in &d.ranking {
        let p: Vec<String> = f
            .applied
            .parameters
            .iter()
            .map(|(k, v)| format!("{k}={v:.4}"))
            .collect();
        s += &format!(
            "| {:?} | {}{} | {} | {:.1} | {:.1} | {:.1} | {:.2e} |\n",
            f.stage,
            f.candidate,
            if f.refined { "" } else { " (grid only)" },
            p.join(" "),
            f.chi2_before,
            f.chi2_after,
            f.aicc_gain,
            f.p_value
        );
    }
    s += "\n## Items before and after\n\n| method | wind | heading | quantity | D | S before | z before | S after | z after |\n|---|---|---|---|---|---|---|---|---|\n";
    for (a, b) in d.before.items.iter().zip(&d.after.items) {
        s += &format!(
            "| {} | {} | {} | {} | {:.4} | {:.4} | {:+.2} | {:.4} | {:+.2} |\n",
            a.method, a.wind, a.wave_heading, a.quantity, a.measured, a.simulated, a.z, b.simulated, b.z
        );
    }
    s
}

/// An input stated as a percentage (Hs, Tp, wind speed) whose estimate from the items has a
/// standard error above this many percent is reported as not seen by them: they cannot tell
/// it from zero or from twice its value.
pub const UNSEEN_PERCENT: f64 = 100.0;

/// The inputs the items ask for: every shared error, per stage, estimated alone from the
/// residuals left after the stage's names with its own prior left out, against that prior.
fn input_table(estimates: &[super::nuisance::Inconsistency]) -> String {
    if estimates.is_empty() {
        return String::new();
    }
    let mut s = format!(
        "## The inputs these items ask for\n\nEach shared error estimated alone from the stage's residuals after its names, \
         its own prior left out (generalised least squares), against its stated uncertainty: the Hs factor each \
         heading's runs would need, against Table 23's calibration. Beyond 3 sigma of conflict the input and the \
         data disagree; `alone explains the gap` says whether freeing that input alone leaves no gap; an Hs, Tp or wind speed whose standard error is above {UNSEEN_PERCENT}% is not seen by \
         these items (they cannot tell it from zero or from twice its value).\n\n| stage | \
         input | stated | the items ask | in stated SDs | conflict (sigma) | alone explains the gap |\n\
         |---|---|---|---|---|---|---|\n",
    );
    for i in estimates {
        let ask = match i.estimate {
            Some((x, unit)) => {
                let se = i.standard_error * x.abs() / i.sigma.abs().max(1e-300);
                if unit == "%" && se > UNSEEN_PERCENT {
                    format!("not seen by these items (SE {se:.0}%)")
                } else {
                    format!("{x:+.1} {unit} (+- {se:.1})")
                }
            }
            None => "-".to_string(),
        };
        s += &format!(
            "| {} | {} | {} | {ask} | {:+.1} (+- {:.1}) | {} | {} |\n",
            i.stage.name(),
            i.nuisance,
            i.prior,
            i.sigma,
            i.standard_error,
            if i.beyond_prior {
                format!("**{:+.1}**", i.conflict)
            } else {
                format!("{:+.1}", i.conflict)
            },
            if i.explains_gap { "yes" } else { "no" }
        );
    }
    s + "\n"
}

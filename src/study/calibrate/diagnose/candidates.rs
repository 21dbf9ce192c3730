//! The candidates a diagnosis screens: each effect of the library with its natural free
//! parameters, and their values in the search scale.

use crate::scenario::effects::{Applied, Effect, Param, Stage, LIBRARY};

#[derive(Clone, Debug)]
pub struct Candidate {
    pub effect: &'static Effect,
    pub free: Vec<&'static str>,
}

impl Candidate {
    pub fn label(&self) -> String {
        if self.free.len() == self.effect.params.len() {
            self.effect.name.to_string()
        } else {
            format!("{}({})", self.effect.name, self.free.join(","))
        }
    }
}

/// The candidates of a stage: each effect with its natural free parameters.
pub fn candidates(stage: Stage) -> Vec<Candidate> {
    let mut out = Vec::new();
    for e in LIBRARY.iter().filter(|e| e.stage == stage) {
        match e.name {
            "drift_scale" => {
                out.push(Candidate {
                    effect: e,
                    free: vec!["value"],
                });
                out.push(Candidate {
                    effect: e,
                    free: vec!["surge", "sway"],
                });
            }
            _ => out.push(Candidate {
                effect: e,
                free: e.params.iter().map(|p| p.name).collect(),
            }),
        }
    }
    out
}

/// Candidates the diagnosis screens, all stages together.
pub fn family_size() -> usize {
    Stage::ALL.iter().map(|s| candidates(*s).len()).sum()
}

/// `fixed` with candidate `c` at `values` on top.
pub(super) fn applied(c: &Candidate, values: &[f64], fixed: &[Applied]) -> Vec<Applied> {
    let pairs: Vec<(&str, f64)> = c.free.iter().copied().zip(values.iter().copied()).collect();
    let mut v = fixed.to_vec();
    v.push(Applied::new(c.effect.name, &pairs).expect("fitted values are within bounds"));
    v
}

/// The library entries of `c`'s free parameters.
pub(super) fn free_params(c: &Candidate) -> Vec<&'static Param> {
    c.free
        .iter()
        .map(|n| c.effect.params.iter().find(|p| p.name == *n).unwrap())
        .collect()
}

/// Points t of the search scale as parameter values of `c`.
pub(super) fn values_of(c: &Candidate, t: &[f64]) -> Vec<f64> {
    free_params(c).iter().zip(t).map(|(p, &ti)| p.from_unit(ti)).collect()
}

/// The no-effect values of `c`'s free parameters.
pub(super) fn neutral_values(c: &Candidate) -> Vec<f64> {
    free_params(c).iter().map(|p| p.neutral).collect()
}

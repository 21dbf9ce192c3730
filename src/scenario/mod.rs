//! A [`Scenario`]: what the engine runs, as a plain value a program builds, edits or derives.
//! Resolved vessels (several, shared by reference), cases (which vessel, the condition, the labels
//! and numeric parameters that identify it) and settings, all in SI units at the scenario's scale.
//! A campaign file becomes a Scenario (`campaign::Campaign`); tools such as sweeps and the
//! missing-effect workflow derive variants in code ([`Scenario::map_dp`], [`Scenario::map_vessels`],
//! [`Scenario::with_thrust_efficiency`]) and hand them to a backend without touching files.

use std::sync::Arc;

use thiserror::Error;

use crate::model::thrusters::ThrustLoss;
use crate::model::MAX_THRUSTERS;
use crate::model::{Condition, DpSystem, Holding, Settings, Vessel};
use crate::outcome::Outcome;
use crate::scenario::matrix::Realisation;
use crate::units::Froude;

pub mod calibration;
pub mod effects;
pub mod matrix;
pub mod plan;

/// How a case holds station, as campaigns and measured data name it: `dp`, or `mooring_<name>`
/// for a `[mooring.<name>]` of the vessel file. Parsed here, once.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Method {
    Dp,
    Mooring(String),
}

impl Method {
    /// The method a label names, if any.
    pub fn parse(label: &str) -> Option<Method> {
        if label == "dp" {
            return Some(Method::Dp);
        }
        label
            .strip_prefix("mooring_")
            .filter(|n| !n.is_empty())
            .map(|n| Method::Mooring(n.to_string()))
    }

    /// Whether `label` names the DP.
    pub fn is_dp(label: &str) -> bool {
        Method::parse(label) == Some(Method::Dp)
    }

    /// Whether `label` names a mooring.
    pub fn is_mooring(label: &str) -> bool {
        matches!(Method::parse(label), Some(Method::Mooring(_)))
    }

    /// The label: `dp` or `mooring_<name>`.
    pub fn label(&self) -> String {
        match self {
            Method::Dp => "dp".into(),
            Method::Mooring(n) => format!("mooring_{n}"),
        }
    }
}

/// The labels of one case, as written to the outputs.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CaseLabels {
    pub method: String,
    pub wave_heading_deg: f64,
    pub environment: String,
    pub wind: String,
    pub gain_set: String,
}

/// One case: a condition of one vessel. A realisation is a case and a wave seed.
#[derive(Clone, Debug)]
pub struct Case {
    /// Index into [`Scenario::vessels`].
    pub vessel: usize,
    pub labels: CaseLabels,
    /// Numeric parameters that identify a derived case (e.g. `("uniform_efficiency", 0.9)`),
    /// written as `param_<name>` columns.
    pub params: Vec<(String, f64)>,
    pub condition: Condition,
}

/// A problem with a scenario built or edited in code.
#[derive(Debug, Error)]
pub enum ScenarioError {
    #[error("scenario `{scenario}`: {cases} cases x {seeds} seeds = {count} realisations, more than the guard of {max}; use fewer seeds or cases, or raise max_realisations")]
    TooLarge {
        scenario: String,
        cases: usize,
        seeds: u32,
        count: u64,
        max: u64,
    },
    #[error("scenario `{scenario}`: case {case} names vessel {vessel}, but there are {vessels} vessels")]
    NoSuchVessel {
        scenario: String,
        case: usize,
        vessel: usize,
        vessels: usize,
    },
    #[error("scenario `{scenario}`: vessel {vessel} has {thrusters} thrusters; dpmc takes at most {MAX_THRUSTERS}")]
    TooManyThrusters {
        scenario: String,
        vessel: usize,
        thrusters: usize,
    },
    #[error("scenario `{scenario}`: seeds must be at least 1")]
    NoSeeds { scenario: String },
}

/// Everything a backend needs to run realisations.
#[derive(Clone, Debug)]
pub struct Scenario {
    pub name: String,
    pub vessels: Vec<Arc<Vessel>>,
    pub cases: Vec<Case>,
    pub settings: Settings,
    /// Conversion from the scenario's scale to full scale (identity for full-scale scenarios).
    pub to_full_scale: Froude,
    /// Default wave seeds per case.
    pub seeds: u32,
    /// Refuse to expand to more realisations than this.
    pub max_realisations: u64,
}

impl Scenario {
    /// The vessel of case `case`.
    pub fn vessel_of(&self, case: usize) -> &Vessel {
        &self.vessels[self.cases[case].vessel]
    }

    /// Per case, the first case with the same vessel and waves: cases with the same number may
    /// simulate the same seas (their signal tables then differ at most by the gusts), so a
    /// backend can run them one after the other.
    pub fn sea_groups(&self) -> Vec<usize> {
        let mut first: std::collections::HashMap<String, usize> = Default::default();
        (0..self.cases.len())
            .map(|i| {
                let c = &self.cases[i];
                *first
                    .entry(format!("{} {:?}", c.vessel, c.condition.waves))
                    .or_insert(i)
            })
            .collect()
    }

    /// Check the references and limits a hand-built scenario could get wrong.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        for (i, c) in self.cases.iter().enumerate() {
            if c.vessel >= self.vessels.len() {
                return Err(ScenarioError::NoSuchVessel {
                    scenario: self.name.clone(),
                    case: i,
                    vessel: c.vessel,
                    vessels: self.vessels.len(),
                });
            }
        }
        for (i, v) in self.vessels.iter().enumerate() {
            if v.thrusters.len() > MAX_THRUSTERS {
                return Err(ScenarioError::TooManyThrusters {
                    scenario: self.name.clone(),
                    vessel: i,
                    thrusters: v.thrusters.len(),
                });
            }
        }
        Ok(())
    }

    /// The realisation matrix with `seeds` wave seeds per case (see [`crate::scenario::matrix::expand`]).
    pub fn realisations(&self, seeds: u32) -> Result<Vec<Realisation>, ScenarioError> {
        self.validate()?;
        crate::scenario::matrix::expand(self, seeds)
    }

    /// Whether a case's DP runs a user's controller (`model::controller`; the CPU reference
    /// engine runs it).
    pub fn has_external_controller(&self) -> bool {
        self.cases
            .iter()
            .any(|c| matches!(&c.condition.holding, crate::model::Holding::Dp(d) if d.controller.is_some()))
    }

    /// Most thrusters of any vessel (per-thruster columns are written up to this).
    pub fn max_thrusters(&self) -> usize {
        self.vessels.iter().map(|v| v.thrusters.len()).max().unwrap_or(0)
    }

    /// Whether a case's DP loses a thruster during the record (`model::ThrusterFailure`).
    pub fn has_failure(&self) -> bool {
        self.cases
            .iter()
            .any(|c| matches!(&c.condition.holding, crate::model::Holding::Dp(d) if d.failure.is_some()))
    }

    /// The names of every case parameter, in first-seen order.
    pub fn param_names(&self) -> Vec<String> {
        param_names(self.cases.iter().map(|c| c.params.as_slice()))
    }

    /// This scenario with the parameter `(name, value)` recorded on every case.
    pub fn tagged(mut self, name: &str, value: f64) -> Scenario {
        for c in &mut self.cases {
            set_param(&mut c.params, name, value);
        }
        self
    }

    /// This scenario with every DP case's system edited by `edit`, and the parameter
    /// `(param, value)` recorded on those cases. Mooring cases are kept unchanged.
    pub fn map_dp(&self, param: &str, value: f64, edit: impl Fn(&mut DpSystem)) -> Scenario {
        let mut s = self.clone();
        for c in &mut s.cases {
            if let Holding::Dp(dp) = &mut c.condition.holding {
                edit(dp);
                set_param(&mut c.params, param, value);
            }
        }
        s
    }

    /// This scenario with every vessel edited by `edit` (each vessel is copied once; cases keep
    /// pointing at their vessel).
    pub fn map_vessels(&self, param: &str, value: f64, edit: impl Fn(&mut Vessel)) -> Scenario {
        let mut s = self.clone();
        for v in &mut s.vessels {
            let mut nv = (**v).clone();
            edit(&mut nv);
            *v = Arc::new(nv);
        }
        for c in &mut s.cases {
            set_param(&mut c.params, param, value);
        }
        s
    }

    /// This scenario with a uniform thrust efficiency on every DP case (replacing any uniform
    /// efficiency it had): docs/physics.md section 7.
    pub fn with_thrust_efficiency(&self, efficiency: f64) -> Scenario {
        self.map_dp("uniform_efficiency", efficiency, |dp| {
            dp.losses.retain(|l| !matches!(l, ThrustLoss::UniformEfficiency { .. }));
            dp.losses.insert(0, ThrustLoss::UniformEfficiency { efficiency });
        })
    }

    /// Append the cases of `other` (its vessels appended too), so that variants of several
    /// vessels run in one batch. Settings and scale are this scenario's.
    pub fn merged_with(&self, other: &Scenario) -> Scenario {
        let mut s = self.clone();
        let base = s.vessels.len();
        s.vessels.extend(other.vessels.iter().cloned());
        s.cases.extend(other.cases.iter().cloned().map(|mut c| {
            c.vessel += base;
            c
        }));
        s
    }

    /// Simulate one realisation on the CPU reference path with a trace kept every `every_steps`
    /// steps (for plots and fitting decay tests).
    pub fn trace(&self, r: &Realisation, every_steps: usize) -> (Outcome, crate::model::sim::Trace) {
        let mut tr = crate::model::sim::Trace::every(every_steps);
        let o = crate::model::sim::simulate(
            self.vessel_of(r.case),
            &self.cases[r.case].condition,
            &self.settings,
            r.seed,
            Some(&mut tr),
        );
        (o, tr)
    }
}

/// The names of case parameters, in first-seen order.
pub fn param_names<'a>(params: impl Iterator<Item = &'a [(String, f64)]>) -> Vec<String> {
    let mut names: Vec<String> = Vec::new();
    for (n, _) in params.flatten() {
        if !names.contains(n) {
            names.push(n.clone());
        }
    }
    names
}

/// Set (or add) a case parameter.
pub(crate) fn set_param(params: &mut Vec<(String, f64)>, name: &str, value: f64) {
    match params.iter_mut().find(|(n, _)| n == name) {
        Some(p) => p.1 = value,
        None => params.push((name.to_string(), value)),
    }
}

#[cfg(test)]
mod tests {
    use super::Method;

    #[test]
    fn methods_parse_once_and_round_trip() {
        assert_eq!(Method::parse("dp"), Some(Method::Dp));
        assert_eq!(Method::parse("mooring_s2"), Some(Method::Mooring("s2".into())));
        assert_eq!(Method::parse("mooring_"), None);
        assert_eq!(Method::parse("DP"), None);
        for label in ["dp", "mooring_s1"] {
            assert_eq!(Method::parse(label).unwrap().label(), label);
        }
        assert!(Method::is_dp("dp") && !Method::is_dp("mooring_s1"));
        assert!(Method::is_mooring("mooring_s1") && !Method::is_mooring("dp"));
    }
}

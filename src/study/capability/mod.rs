//! DP capability by Monte Carlo (docs/physics.md section 11): per heading, the highest DNV-ST-0111
//! capability number at which the probability of holding station meets the requirement, intact
//! and with each single thruster failed, with a Wilson interval on the probability; and a static
//! (Level 1-style) capability from the same vessel and mean loads as a reference.
//!
//! A realisation holds when its record stays within the criteria: largest radius of the
//! measurement point <= `max_offset_fs_m` (full scale) and largest |heading| <= `max_heading_deg`.
//! Per heading the numbers are searched by bisection (holding is taken as monotone in the
//! number), every heading in step so one backend batch runs them all; seeds are added, in their
//! fixed order, only while the Wilson interval straddles the requirement.

mod budget;
mod calibrated;
mod disk;
mod export;
mod search;

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::backend::BackendError;
use crate::io::Sources;
use crate::model::allocation::{Allocation, Allocator, KeepOut};
use crate::model::thrusters::{thrust_force, ThrustLoss};
use crate::model::Holding;
use crate::outcome::Outcome;
use crate::run::Shard;
use crate::scenario::Scenario;
use crate::stats::wilson95;

pub use crate::scenario::plan::{dnv_table, CapabilitySpec, EnvironmentRow};
pub use budget::{budget, Budget};
pub use calibrated::{run_calibrated, CalibratedStudy, HeadingSpread};
pub use disk::{run_to_disk, CapabilityShards, JOURNAL, KIND};
pub use export::{plot, plot_at_capability, to_csv, to_markdown, write};
pub use search::{run, run_resumable, run_shard, Resume};

/// What a capability study runs on.
pub struct Plan<'a> {
    /// The scenario the study belongs to (a campaign's): its name labels the outputs and the
    /// manifest, and its output folder is checked as a run's is.
    pub origin: &'a Scenario,
    /// The capability scenario: the intact vessel at every heading of `spec` and one
    /// environment per row of its table (`Campaign::capability_scenario` derives it).
    pub scenario: Scenario,
    pub spec: CapabilitySpec,
    /// The inputs the study depends on (its fingerprint and manifest).
    pub sources: Sources,
}

impl Plan<'_> {
    /// The study's units of work in order: (configuration, heading) pairs, configuration-major.
    /// Each unit's bisection is independent of the others (its own seeds and tallies), so any
    /// partition of the units gives the same per-unit results; shard I of N runs the units
    /// whose position is I - 1 modulo N ([`Shard::holds_index`]).
    pub fn units(&self) -> Vec<(Config, f64)> {
        let headings = self.spec.headings();
        self.configs()
            .iter()
            .flat_map(|&cfg| headings.iter().map(move |&h| (cfg, h)))
            .collect()
    }

    /// Intact, then (with `single_failures`) each thruster failed, then (with `transients`
    /// too) each thruster failing during the record; then (with `group_failures`) each
    /// redundancy group lost, and (with `transients` too) each group failing during the record.
    fn configs(&self) -> Vec<Config> {
        let mut configs = vec![Config::Intact];
        let n = self.scenario.vessels[0].thrusters.len();
        if self.spec.single_failures {
            configs.extend((0..n).map(Config::Failed));
            if self.spec.transients {
                configs.extend((0..n).map(Config::Transient));
            }
        }
        if self.spec.group_failures {
            let groups = self.scenario.vessels[0].redundancy_groups.len();
            configs.extend((0..groups).map(Config::Group));
            if self.spec.transients {
                configs.extend((0..groups).map(Config::GroupTransient));
            }
        }
        configs
    }

    /// The scenario a configuration runs on.
    pub fn scenario_of(&self, cfg: Config) -> Scenario {
        match cfg {
            Config::Intact => self.scenario.clone(),
            Config::Failed(i) => fail_thruster(&self.scenario, i),
            Config::Group(g) => fail_group(&self.scenario, g),
            Config::Transient(i) => self.transient(&[i], ("failing_thruster", i)),
            Config::GroupTransient(g) => {
                let thrusters = self.scenario.vessels[0].redundancy_groups[g].1.clone();
                self.transient(&thrusters, ("failing_group", g))
            }
        }
    }

    /// The scenario whose `thrusters` fail together during the record, at the study's window
    /// and detection delay; `param` (name, 0-based index) labels its cases.
    fn transient(&self, thrusters: &[usize], param: (&str, usize)) -> Scenario {
        let fs = self.scenario.to_full_scale;
        let window = self.spec.transient_window_fs_s / fs.time(1.0);
        let detection = self.spec.failure_detection_fs_s / fs.time(1.0);
        let mut s = fail_together_during_record(&self.scenario, thrusters, window, detection);
        for c in &mut s.cases {
            crate::scenario::set_param(&mut c.params, param.0, (param.1 + 1) as f64);
        }
        // The recovery time is judged against the study's own radius.
        s.settings.exceedance_radius = self.spec.max_offset_fs_m / fs.length;
        s
    }

    /// The steps of one realisation of configuration `cfg` (a transient's record is longer by
    /// its failure window).
    pub fn steps_of(&self, cfg: Config) -> u64 {
        match cfg {
            Config::Transient(_) | Config::GroupTransient(_) => self.scenario_of(cfg).settings.total_steps(),
            _ => self.scenario.settings.total_steps(),
        }
    }

    /// The title of the study's report.
    pub fn title(&self) -> String {
        format!("DP capability of {}", self.origin.name)
    }
}

/// A problem building or running a capability study.
#[derive(Debug, thiserror::Error)]
pub enum CapabilityError {
    #[error(transparent)]
    Backend(#[from] BackendError),
    /// Stopped on request (SIGINT/SIGTERM) between rounds; the finished units are journaled.
    #[error("stopped: {kept} of {total} (configuration, heading) units are finished and kept")]
    Stopped { kept: usize, total: usize },
    /// The journal of finished units could not be written.
    #[error("cannot write the capability journal: {0}")]
    Journal(String),
    #[error("{file}: capability.{key}: {message}. Fix: {fix}")]
    Invalid {
        file: String,
        key: &'static str,
        message: String,
        fix: &'static str,
    },
}

/// A thruster configuration: intact, one thruster (0-based) failed throughout, or one thruster
/// failing during the record (the transient).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Config {
    Intact,
    Failed(usize),
    Transient(usize),
    /// Redundancy group `g` of the vessel lost, with every thruster it feeds (steady).
    Group(usize),
    /// Redundancy group `g` failing during the record, every thruster it feeds at once.
    GroupTransient(usize),
}

impl Config {
    pub fn label(&self) -> String {
        match self {
            Config::Intact => "intact".into(),
            Config::Failed(i) => format!("thruster {} failed", i + 1),
            Config::Transient(i) => format!("thruster {} fails (transient)", i + 1),
            Config::Group(g) => format!("group {} failed", g + 1),
            Config::GroupTransient(g) => format!("group {} fails (transient)", g + 1),
        }
    }
}

/// The scenario whose DP loses thruster `failed` during the record
/// ([`fail_together_during_record`] of that thruster alone), its cases labelled
/// `failing_thruster`.
pub fn fail_during_record(s: &Scenario, failed: usize, window: f64, detection: f64) -> Scenario {
    let mut out = fail_together_during_record(s, &[failed], window, detection);
    for c in &mut out.cases {
        crate::scenario::set_param(&mut c.params, "failing_thruster", (failed + 1) as f64);
    }
    out
}

/// The scenario whose DP loses the thrusters `failed` (0-based) at once during the record: at a
/// time drawn per realisation in the first `window` seconds after the warm-up (campaign scale),
/// the record lengthened by `window` so a whole record follows every failure; the DP
/// reallocates without them `detection` seconds after the failure, and the transient (largest
/// excursion, recovery) is measured over the `window` seconds after it
/// (`model::ThrusterFailure`).
pub fn fail_together_during_record(s: &Scenario, failed: &[usize], window: f64, detection: f64) -> Scenario {
    let mut out = s.clone();
    let start = out.settings.warmup;
    out.settings.duration += window;
    for c in &mut out.cases {
        if let Holding::Dp(dp) = &mut c.condition.holding {
            dp.failure = Some(crate::model::ThrusterFailure {
                thrusters: crate::model::failure_mask(failed),
                window: [start, start + window],
                detection_delay: detection,
                observe: window,
            });
        }
    }
    out
}

/// The scenario with redundancy group `g` of the vessel lost: each of its thrusters removed as
/// [`fail_thruster`] removes one, from the highest index down so the others keep theirs.
pub fn fail_group(s: &Scenario, g: usize) -> Scenario {
    let mut failed = s.vessels[0].redundancy_groups[g].1.clone();
    failed.sort_unstable_by(|a, b| b.cmp(a));
    failed.into_iter().fold(s.clone(), |s, i| fail_thruster(&s, i))
}

/// The scenario with thruster `failed` removed: the vessel loses it, the allocator works over
/// the others (keep-out zones and interaction pairs renumbered).
pub fn fail_thruster(s: &Scenario, failed: usize) -> Scenario {
    let mut out = s.clone();
    let renumber = |i: usize| if i > failed { i - 1 } else { i };
    for v in &mut out.vessels {
        let mut nv = (**v).clone();
        if failed < nv.thrusters.len() {
            nv.thrusters.remove(failed);
        }
        *v = std::sync::Arc::new(nv);
    }
    for c in &mut out.cases {
        let thrusters = out.vessels[c.vessel].thrusters.clone();
        if let Holding::Dp(dp) = &mut c.condition.holding {
            let zones: Vec<KeepOut> = dp
                .allocator
                .keepouts()
                .iter()
                .filter(|k| k.thruster != failed)
                .map(|k| KeepOut {
                    thruster: renumber(k.thruster),
                    ..*k
                })
                .collect();
            dp.allocator = Allocator::new(&thrusters, zones);
            for l in &mut dp.losses {
                if let ThrustLoss::ThrusterInteraction { pairs } = l {
                    pairs.retain(|p| p.upstream != failed && p.downstream != failed);
                    for p in pairs.iter_mut() {
                        p.upstream = renumber(p.upstream);
                        p.downstream = renumber(p.downstream);
                    }
                }
            }
        }
        crate::scenario::set_param(&mut c.params, "failed_thruster", (failed + 1) as f64);
    }
    out
}

/// Holding of one record against the criteria (campaign scale).
#[derive(Clone, Copy, Debug)]
pub struct Criteria {
    pub max_radius: f64,
    pub max_heading_deg: f64,
}

impl Criteria {
    pub fn holds(&self, o: &Outcome) -> bool {
        o.radius_max <= self.max_radius && o.max_heading_deg <= self.max_heading_deg
    }
}

/// The tally of one (configuration, heading, number).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Tally {
    pub seeds: u32,
    pub held: u32,
    /// Seeds that exceeded the radius or the heading criterion.
    pub radius_exceeded: u32,
    pub heading_exceeded: u32,
    /// Per seed: the record's largest radius (full scale, m) and largest thrust utilisation.
    pub radius_fs_m: Vec<f64>,
    pub utilisation: Vec<f64>,
    /// Per seed of a transient: the largest radius after the failure (full scale, m) and the
    /// recovery time (full scale, s: from the failure to the end of the last step outside the
    /// exceedance radius).
    #[serde(default)]
    pub excursion_fs_m: Vec<f64>,
    #[serde(default)]
    pub recovery_fs_s: Vec<f64>,
}

impl Tally {
    pub fn probability(&self) -> f64 {
        self.held as f64 / self.seeds.max(1) as f64
    }
    pub fn interval(&self) -> [f64; 2] {
        wilson95(self.held, self.seeds)
    }
    /// The criterion that failed most often.
    pub fn limiting(&self) -> &'static str {
        if self.held == self.seeds {
            "-"
        } else if self.radius_exceeded >= self.heading_exceeded {
            "radius"
        } else {
            "heading"
        }
    }
}

/// One heading's answer for one configuration.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct HeadingResult {
    pub config: Config,
    pub heading_deg: f64,
    /// Highest number that holds with the required probability (0: none of the table).
    pub number: u32,
    /// The tally at `number` (if > 0) and at the next number (the one that failed), if run.
    pub at_number: Option<Tally>,
    pub at_next: Option<Tally>,
    /// True where a decision was taken on the point estimate at `max_seeds` (the interval still
    /// straddled the requirement).
    pub uncertain: bool,
    /// Static (Level 1-style) number from the environment's mean load, with the DP's
    /// least-squares allocation.
    pub static_number: u32,
    /// The same with the capacity-optimal allocation (`model::capacity`): never below
    /// `static_number` but for the 1% tolerance both checks share.
    #[serde(default)]
    pub static_optimal_number: u32,
    /// The capacity-optimal static number with every thruster at its rated thrust, as if its
    /// redundancy group had the power for it (equal to `static_optimal_number` where no group
    /// lacks power); none in a study written before the power limit.
    #[serde(default)]
    pub static_rated_number: Option<u32>,
    /// The realisations this unit's search ran, over every number it tried.
    #[serde(default)]
    pub realisations: u64,
}

/// The whole study (or one shard of it: the units `units(..)` assigns to the shard).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Capability {
    pub results: Vec<HeadingResult>,
    pub probability: f64,
    pub criteria_radius_fs_m: f64,
    pub criteria_heading_deg: f64,
    /// Realisations the study's units ran (resumed ones included: the same number however the
    /// study was interrupted or sharded), and of them the static reference's (run by every
    /// shard alike).
    pub realisations: u64,
    #[serde(default)]
    pub static_realisations: u64,
    /// The vessel's redundancy groups as run, "name (thrusters 2, 5)", group 1 first.
    #[serde(default)]
    pub groups: Vec<String>,
}

impl Capability {
    /// The result of configuration `cfg` at heading `h` (deg), if the study has it.
    pub fn result(&self, cfg: Config, h: f64) -> Option<&HeadingResult> {
        self.results
            .iter()
            .find(|r| r.config == cfg && (r.heading_deg - h).abs() < 1e-9)
    }

    /// Per heading, the intact number.
    pub fn intact(&self) -> Vec<(f64, u32, Config)> {
        self.lowest(|_, r| matches!(r.config, Config::Intact).then_some(r.number))
    }

    /// Per heading, the worst single failure: the lowest number over failure cases, and which.
    pub fn worst_failure(&self) -> Vec<(f64, u32, Config)> {
        self.lowest(Self::failure_number)
    }

    /// Per heading, the worst redundancy-group failure (DNV-ST-0111's worst-case failure
    /// design intent where the groups are the vessel's switchboards): the lowest number over
    /// the groups, and which.
    pub fn worst_group_failure(&self) -> Vec<(f64, u32, Config)> {
        self.lowest(|_, r| matches!(r.config, Config::Group(_)).then_some(r.number))
    }

    /// Per heading, the worst redundancy-group failure through its transient: over the groups,
    /// the lower of each group's transient and steady numbers, the lowest, and which group.
    /// Never above [`Capability::worst_group_failure`].
    pub fn worst_group_transient(&self) -> Vec<(f64, u32, Config)> {
        self.lowest(Self::group_transient_number)
    }

    /// Per heading of [`Capability::worst_group_transient`]: how many groups tie, of how many.
    pub fn worst_group_transient_ties(&self) -> Vec<(usize, usize)> {
        self.ties(Self::group_transient_number)
    }

    /// Per heading of [`Capability::worst_group_failure`]: how many groups tie, of how many.
    pub fn worst_group_failure_ties(&self) -> Vec<(usize, usize)> {
        self.ties(|_, r| matches!(r.config, Config::Group(_)).then_some(r.number))
    }

    /// Per heading of [`Capability::worst_failure`], in its order: how many single failures
    /// give the worst number, of how many failures run there (all tie where the two are equal).
    pub fn worst_failure_ties(&self) -> Vec<(usize, usize)> {
        self.ties(Self::failure_number)
    }

    /// Per heading of [`Capability::worst_transient`]: how many transients tie, of how many.
    pub fn worst_transient_ties(&self) -> Vec<(usize, usize)> {
        self.ties(Self::transient_number)
    }

    fn failure_number(&self, r: &HeadingResult) -> Option<u32> {
        matches!(r.config, Config::Failed(_)).then_some(r.number)
    }

    /// A single failure's transient number: the lower of the transient's and the steady
    /// failure's.
    fn transient_number(&self, r: &HeadingResult) -> Option<u32> {
        let Config::Transient(i) = r.config else { return None };
        Some(self.through(r, Config::Failed(i)))
    }

    /// A group failure's transient number: the lower of the transient's and the steady group
    /// failure's.
    fn group_transient_number(&self, r: &HeadingResult) -> Option<u32> {
        let Config::GroupTransient(g) = r.config else {
            return None;
        };
        Some(self.through(r, Config::Group(g)))
    }

    /// The lower of transient `r`'s number and that of its `steady` configuration at the same
    /// heading: the vessel must hold through the failure and after it.
    fn through(&self, r: &HeadingResult, steady: Config) -> u32 {
        let steady = self
            .results
            .iter()
            .find(|s| s.config == steady && (s.heading_deg - r.heading_deg).abs() < 1e-9);
        steady.map_or(r.number, |s| s.number.min(r.number))
    }

    /// Per heading (in heading order), (results at the lowest `number_of`, results with one).
    fn ties(&self, number_of: impl Fn(&Self, &HeadingResult) -> Option<u32>) -> Vec<(usize, usize)> {
        let mut by: BTreeMap<i64, Vec<u32>> = BTreeMap::new();
        for r in &self.results {
            if let Some(n) = number_of(self, r) {
                by.entry((r.heading_deg * 1000.0).round() as i64).or_default().push(n);
            }
        }
        by.into_values()
            .map(|v| {
                let min = v.iter().min().copied().unwrap_or(0);
                (v.iter().filter(|&&n| n == min).count(), v.len())
            })
            .collect()
    }

    /// Per heading, the worst failure through its transient: over the thrusters, the lowest
    /// number at which the vessel holds through the failure and after it (the lower of the
    /// transient's and the steady failure's numbers), and which thruster. Never above
    /// [`Capability::worst_failure`].
    pub fn worst_transient(&self) -> Vec<(f64, u32, Config)> {
        self.lowest(Self::transient_number)
    }

    /// Per heading, the lowest `number_of(result)` over the results it gives one for, and the
    /// configuration that gives it.
    fn lowest(&self, number_of: impl Fn(&Self, &HeadingResult) -> Option<u32>) -> Vec<(f64, u32, Config)> {
        let mut by: BTreeMap<i64, (f64, u32, Config, (f64, f64))> = BTreeMap::new();
        for r in &self.results {
            let Some(n) = number_of(self, r) else { continue };
            let key = (r.heading_deg * 1000.0).round() as i64;
            let e = by
                .entry(key)
                .or_insert((r.heading_deg, u32::MAX, r.config, (f64::INFINITY, f64::INFINITY)));
            // The lowest number; among equal numbers the hardest case (one rule for every table).
            let h = r.hardness();
            if (n, h.0, h.1) < (e.1, e.3 .0, e.3 .1) {
                *e = (r.heading_deg, n, r.config, h);
            }
        }
        by.into_values().map(|(h, n, c, _)| (h, n, c)).collect()
    }
}

impl HeadingResult {
    /// What stops the vessel above its number: "thrust" where the next number's mean load is
    /// beyond the thrusters' capacity (the capacity-optimal static reference ends at the
    /// number), "power" where it would be within their rated thrust but their redundancy
    /// groups lack the power for it, "watch circle" or "heading" where the mean load is within
    /// capacity and the dynamics break the criterion (the one failed most often), and "-" where
    /// the vessel holds at every number of the table.
    pub fn limited_by(&self) -> &'static str {
        let Some(next) = &self.at_next else { return "-" };
        if self.static_optimal_number <= self.number {
            if self.static_rated_number.is_some_and(|r| r > self.number) {
                "power"
            } else {
                "thrust"
            }
        } else if next.limiting() == "heading" {
            "heading"
        } else {
            "watch circle"
        }
    }

    /// How hard the case is at its number, to choose among configurations of equal number: the
    /// probability of holding at the number (at the next where none holds), lower is harder,
    /// then minus the P90 of the excursion after a failure (transients), lower is harder.
    pub fn hardness(&self) -> (f64, f64) {
        let t = self.at_number.as_ref().or(self.at_next.as_ref());
        let p = t.map_or(1.0, Tally::probability);
        let mut x = t.map_or(Vec::new(), |t| t.excursion_fs_m.clone());
        x.sort_by(f64::total_cmp);
        let p90 = if x.is_empty() {
            0.0
        } else {
            crate::stats::quantile(&x, 0.9)
        };
        (p, -p90)
    }
}

/// Combine the shards of a study (`parts`, shard I at position I - 1 of `count`) into the study
/// a single run gives: every unit exactly once, from the shard it belongs to, in unit order.
pub fn merge(parts: &[Capability], units: &[(Config, f64)]) -> Result<Capability, String> {
    let count = parts.len();
    let key = |cfg: Config, h: f64| (cfg, (h * 1e6).round() as i64);
    let mut by_unit = BTreeMap::new();
    for (i, p) in parts.iter().enumerate() {
        let shard = Shard::new(i as u32 + 1, count as u32).map_err(|e| e.to_string())?;
        let want = (0..units.len()).filter(|&u| shard.holds_index(u as u64)).count();
        if p.results.len() != want {
            return Err(format!(
                "shard {}/{count} holds {} results where it should hold {want}",
                i + 1,
                p.results.len()
            ));
        }
        for r in &p.results {
            let u = units
                .iter()
                .position(|&(cfg, h)| key(cfg, h) == key(r.config, r.heading_deg))
                .filter(|&u| shard.holds_index(u as u64))
                .ok_or_else(|| {
                    format!(
                        "shard {}/{count} holds {} at heading {} which is not its unit",
                        i + 1,
                        r.config.label(),
                        r.heading_deg
                    )
                })?;
            by_unit.insert(u, r.clone());
        }
    }
    let first = parts.first().ok_or("no shards")?;
    Ok(Capability {
        results: by_unit.into_values().collect(),
        probability: first.probability,
        criteria_radius_fs_m: first.criteria_radius_fs_m,
        criteria_heading_deg: first.criteria_heading_deg,
        realisations: first.static_realisations
            + parts
                .iter()
                .map(|p| p.realisations - p.static_realisations)
                .sum::<u64>(),
        static_realisations: first.static_realisations,
        groups: first.groups.clone(),
    })
}

/// The static least-squares reference's tolerance (-): the allocated thrust meets the command
/// within this fraction of the force (and of the moment), stated in `capability.md`. The
/// capacity-optimal reference has none: it holds at a multiple of at least 1 of an inscribed
/// polygon ([`crate::model::capacity`], at most 0.1% inside each thruster's disc), so it never
/// holds what the thrusters cannot.
pub const STATIC_TOLERANCE: f64 = 0.01;

/// Whether the thrusters of case `ci` can deliver the command for the environment's mean load
/// `load` (as [`static_holds`]) with the capacity-optimal allocation: the largest multiple of the
/// command the thrusters can meet within their caps and keep-out zones is at least 1.
pub fn static_optimal_holds(s: &Scenario, ci: usize, load: [f64; 3]) -> bool {
    optimal_holds_at(s, ci, load, |t| t.max_thrust)
}

/// [`static_optimal_holds`] with every thruster at its rated thrust (no power limit).
pub fn static_rated_holds(s: &Scenario, ci: usize, load: [f64; 3]) -> bool {
    optimal_holds_at(s, ci, load, |t| t.rated_thrust)
}

/// [`static_optimal_holds`] with each thruster's cap `cap(thruster)` (N).
fn optimal_holds_at(
    s: &Scenario,
    ci: usize,
    load: [f64; 3],
    cap: impl Fn(&crate::model::thrusters::Thruster) -> f64,
) -> bool {
    let case = &s.cases[ci];
    let Holding::Dp(dp) = &case.condition.holding else {
        return false;
    };
    let tau = static_demand(dp, load);
    let thrusters: Vec<_> = s.vessels[case.vessel]
        .thrusters
        .iter()
        .map(|t| crate::model::thrusters::Thruster {
            max_thrust: cap(t),
            ..t.clone()
        })
        .collect();
    crate::model::capacity::capacity_multiple(&thrusters, dp.allocator.keepouts(), tau, 2.0) >= 1.0
}

/// The command that delivers the environment's mean load `load` after the flat losses (the
/// uniform and thruster-hull efficiencies), applied once.
fn static_demand(dp: &crate::model::DpSystem, load: [f64; 3]) -> [f64; 3] {
    let flat: f64 = dp
        .losses
        .iter()
        .map(|l| match l {
            ThrustLoss::UniformEfficiency { efficiency } | ThrustLoss::ThrusterHull { efficiency } => *efficiency,
            _ => 1.0,
        })
        .product();
    [-load[0] / flat, -load[1] / flat, -load[2] / flat]
}

/// Whether the thrusters of case `ci` can meet the environment's mean load `load` (N, N, N m,
/// body axes; [`crate::model::sim::mean_environment_load`]) statically: the command -load /
/// (flat losses), the losses applied once, is allocated by the DP's allocator and met within
/// [`STATIC_TOLERANCE`] with every thruster at or below its cap (interaction losses are not in this reference).
pub fn static_holds(s: &Scenario, ci: usize, load: [f64; 3]) -> bool {
    let case = &s.cases[ci];
    let Holding::Dp(dp) = &case.condition.holding else {
        return false;
    };
    let vessel = &s.vessels[case.vessel];
    let tau = static_demand(dp, load);
    let mut alloc = Allocation::default();
    dp.allocator
        .allocate(tau, &vec![0.0; vessel.thrusters.len()], &mut alloc);
    let got = thrust_force(&vessel.thrusters, &alloc.thrust, &alloc.azimuth);
    let force = tau[0].hypot(tau[1]).max(1e-9);
    let lever = vessel
        .thrusters
        .iter()
        .map(|t| t.x.hypot(t.y))
        .fold(0.0, f64::max)
        .max(1e-9);
    let ok_force = (got[0] - tau[0]).hypot(got[1] - tau[1]) <= STATIC_TOLERANCE * force.max(tau[2].abs() / lever);
    let ok_moment = (got[2] - tau[2]).abs() <= STATIC_TOLERANCE * (force * lever).max(tau[2].abs());
    ok_force && ok_moment
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_dnv_table_has_eleven_increasing_numbers() {
        let t = dnv_table();
        assert_eq!(t.len(), 11);
        assert!(t
            .windows(2)
            .all(|w| w[1].wind_mps > w[0].wind_mps && w[1].hs_m > w[0].hs_m));
        assert_eq!(t[10].wind_mps, 32.6);
    }
}

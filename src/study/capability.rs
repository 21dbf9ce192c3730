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

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::backend::{Backend, BackendError};
use crate::campaign::schema::{CampaignFile, CurrentSpec, EnvironmentSpec, RelativeTo, Scale, WaveSpec, WindSpec};
use crate::campaign::{Campaign, CampaignError};
use crate::model::allocation::{Allocation, Allocator, KeepOut};
use crate::model::thrusters::ThrustLoss;
use crate::model::Holding;
use crate::outcome::Outcome;
use crate::scenario::Scenario;

/// One row of a capability environment table, full scale: wind (m/s, 10 m), Hs (m), Tp (s),
/// current (m/s).
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EnvironmentRow {
    pub number: u32,
    pub wind_mps: f64,
    pub hs_m: f64,
    pub tp_s: f64,
    pub current_mps: f64,
}

/// DNV-ST-0111 (2021) DP capability numbers 1-11 (wind, Hs, Tp, current; full scale).
pub fn dnv_table() -> Vec<EnvironmentRow> {
    const T: [(f64, f64, f64, f64); 11] = [
        (1.5, 0.1, 3.5, 0.25),
        (3.4, 0.4, 4.5, 0.5),
        (5.4, 0.8, 5.5, 0.75),
        (7.9, 1.3, 6.5, 0.75),
        (10.7, 2.1, 7.5, 0.75),
        (13.8, 3.1, 8.5, 0.75),
        (17.1, 4.2, 9.0, 0.75),
        (20.7, 5.7, 10.0, 0.75),
        (24.4, 7.4, 10.5, 0.75),
        (28.4, 9.5, 11.5, 0.75),
        (32.6, 12.1, 12.0, 0.75),
    ];
    T.iter()
        .enumerate()
        .map(|(i, &(w, h, t, c))| EnvironmentRow {
            number: i as u32 + 1,
            wind_mps: w,
            hs_m: h,
            tp_s: t,
            current_mps: c,
        })
        .collect()
}

/// The `[capability]` table of a campaign.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CapabilitySpec {
    /// Heading step (deg); headings 0, step, ... below 360.
    #[serde(default = "d_step")]
    pub heading_step_deg: f64,
    /// Largest excursion of the measurement point allowed, full scale (m).
    #[serde(default = "d_offset")]
    pub max_offset_fs_m: f64,
    /// Largest |heading| allowed (deg).
    #[serde(default = "d_heading")]
    pub max_heading_deg: f64,
    /// Required probability of holding over a record.
    #[serde(default = "d_probability")]
    pub probability: f64,
    /// Seeds at the first look, the step by which they are added, and the most per decision.
    #[serde(default = "d_seeds")]
    pub seeds: u32,
    #[serde(default = "d_seeds")]
    pub seeds_step: u32,
    #[serde(default = "d_max_seeds")]
    pub max_seeds: u32,
    /// Seeds of the mean loads of the static reference.
    #[serde(default = "d_static_seeds")]
    pub static_seeds: u32,
    /// Run every single-thruster failure as well as the intact vessel.
    #[serde(default = "d_true")]
    pub single_failures: bool,
    /// NPD gusts on the wind (DNV-ST-0111 Level 3 asks for wind dynamics).
    #[serde(default = "d_true")]
    pub gusts: bool,
    /// The environment table, full scale (default: DNV-ST-0111's numbers 1-11).
    #[serde(default)]
    pub table: Vec<EnvironmentRow>,
}

fn d_step() -> f64 {
    10.0
}
fn d_offset() -> f64 {
    5.0
}
fn d_heading() -> f64 {
    3.0
}
fn d_probability() -> f64 {
    0.9
}
fn d_seeds() -> u32 {
    10
}
fn d_max_seeds() -> u32 {
    40
}
fn d_static_seeds() -> u32 {
    2
}
fn d_true() -> bool {
    true
}

impl Default for CapabilitySpec {
    fn default() -> Self {
        toml::from_str("").expect("every key has a default")
    }
}

/// A problem building or running a capability study.
#[derive(Debug, thiserror::Error)]
pub enum CapabilityError {
    #[error(transparent)]
    Campaign(#[from] CampaignError),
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

/// Wilson score interval (95%) of a binomial proportion k / n.
pub fn wilson95(k: u32, n: u32) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let (n, p, z) = (n as f64, k as f64 / n as f64, 1.959_963_985);
    let d = 1.0 + z * z / n;
    let c = (p + z * z / (2.0 * n)) / d;
    let h = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / d;
    [(c - h).max(0.0), (c + h).min(1.0)]
}

/// A thruster configuration: intact, or one thruster (0-based) failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Config {
    Intact,
    Failed(usize),
}

impl Config {
    pub fn label(&self) -> String {
        match self {
            Config::Intact => "intact".into(),
            Config::Failed(i) => format!("thruster {} failed", i + 1),
        }
    }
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

/// The capability scenario: the campaign's vessel, DP and time settings, DP only with its first
/// gain set, every heading, one environment per table row (wind, waves and current collinear,
/// from the wave heading), converted to the campaign's scale.
pub fn scenario(c: &Campaign, spec: &CapabilitySpec, headings: &[f64]) -> Result<Scenario, CapabilityError> {
    let mut f: CampaignFile = c.spec.clone();
    f.methods = vec!["dp".into()];
    f.gain_sets.truncate(1);
    f.headings_deg = headings.to_vec();
    f.wave_overrides.clear();
    f.capability = None;
    let (len, time) = match f.campaign.scale {
        Scale::Model => (1.0 / f.campaign.lambda, 1.0 / f.campaign.lambda.sqrt()),
        Scale::Full => (1.0, 1.0),
    };
    let gamma = f.waves.as_ref().map_or(3.3, |w| w.gamma);
    let base_waves = f.waves.clone();
    let rows = if spec.table.is_empty() {
        dnv_table()
    } else {
        spec.table.clone()
    };
    f.environments = rows
        .iter()
        .map(|r| EnvironmentSpec {
            name: format!("dnv-{}", r.number),
            waves: (r.hs_m > 0.0).then(|| WaveSpec {
                hs_m: r.hs_m * len,
                tp_s: r.tp_s * time,
                gamma,
                ..base_waves
                    .clone()
                    .unwrap_or_else(|| toml::from_str("hs_m = 1.0\ntp_s = 1.0").expect("minimal waves"))
            }),
            no_waves: r.hs_m <= 0.0,
            wind: (r.wind_mps > 0.0).then(|| WindSpec {
                label: Some(format!("dnv-{}", r.number)),
                speed_mps: r.wind_mps * len / time,
                direction_deg: 0.0,
                relative_to: RelativeTo::Waves,
                gusts: spec.gusts,
                gust_components: None,
                gust_height_fs_m: 10.0,
            }),
            current: (r.current_mps > 0.0).then(|| CurrentSpec {
                speed_mps: r.current_mps * len / time,
                direction_deg: 0.0,
                relative_to: RelativeTo::Waves,
            }),
        })
        .collect();
    let text = toml::to_string(&f).map_err(|e| CapabilityError::Invalid {
        file: c.path.display().to_string(),
        key: "table",
        message: e.to_string(),
        fix: "check the campaign",
    })?;
    let base = c.path.parent().unwrap_or(Path::new("."));
    let mut built = Campaign::from_str(&text, base)?.scenario;
    built.name = format!("{}-capability", c.scenario.name);
    Ok(built)
}

/// Holding of one record against the criteria (campaign scale).
#[derive(Clone, Copy, Debug)]
pub struct Criteria {
    pub max_radius: f64,
    pub max_heading_deg: f64,
}

impl Criteria {
    fn holds(&self, o: &Outcome) -> bool {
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
    /// Static (Level 1-style) number from the mean loads.
    pub static_number: u32,
}

/// The whole study (or one shard of it: the units `units(..)` assigns to the shard).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Capability {
    pub results: Vec<HeadingResult>,
    pub probability: f64,
    pub criteria_radius_fs_m: f64,
    pub criteria_heading_deg: f64,
    /// Realisations run, and of them the static reference's (run by every shard alike).
    pub realisations: u64,
    #[serde(default)]
    pub static_realisations: u64,
}

impl Capability {
    /// Per heading, the worst single failure: the lowest number over failure cases, and which.
    pub fn worst_failure(&self) -> Vec<(f64, u32, Config)> {
        let mut by: BTreeMap<i64, (f64, u32, Config)> = BTreeMap::new();
        for r in self.results.iter().filter(|r| r.config != Config::Intact) {
            let key = (r.heading_deg * 1000.0).round() as i64;
            let e = by.entry(key).or_insert((r.heading_deg, u32::MAX, r.config));
            if r.number < e.1 {
                *e = (r.heading_deg, r.number, r.config);
            }
        }
        by.into_values().collect()
    }
}

/// Something that runs batches and reports progress (the CLI shows it).
pub trait Progress {
    fn message(&self, msg: &str);
}

/// Run the study.
pub fn run(
    c: &Campaign,
    spec: &CapabilitySpec,
    backend: &dyn Backend,
    progress: &dyn Progress,
) -> Result<Capability, CapabilityError> {
    run_shard(c, spec, backend, progress, None)
}

/// The study's units of work in order: (configuration, heading) pairs, configuration-major.
/// Each unit's bisection is independent of the others (its own seeds and tallies), so any
/// partition of the units gives the same per-unit results; shard I of N runs the units whose
/// position is I - 1 modulo N.
pub fn units(c: &Campaign, spec: &CapabilitySpec) -> Vec<(Config, f64)> {
    let headings = headings_of(spec);
    configs_of(spec, c.scenario.vessels[0].thrusters.len())
        .iter()
        .flat_map(|&cfg| headings.iter().map(move |&h| (cfg, h)))
        .collect()
}

/// Intact, then (with `single_failures`) each thruster failed.
fn configs_of(spec: &CapabilitySpec, thrusters: usize) -> Vec<Config> {
    let mut configs = vec![Config::Intact];
    if spec.single_failures {
        configs.extend((0..thrusters).map(Config::Failed));
    }
    configs
}

fn headings_of(spec: &CapabilitySpec) -> Vec<f64> {
    let n_head = (360.0 / spec.heading_step_deg).round().max(1.0) as usize;
    (0..n_head).map(|i| i as f64 * spec.heading_step_deg).collect()
}

/// Run the study, or only `shard`'s units of it (see [`units`]; merge shards with [`merge`]).
pub fn run_shard(
    c: &Campaign,
    spec: &CapabilitySpec,
    backend: &dyn Backend,
    progress: &dyn Progress,
    shard: Option<crate::run::Shard>,
) -> Result<Capability, CapabilityError> {
    run_resumable(c, spec, backend, progress, shard, Resume::default())
}

/// What a resumable study starts from and reports to: units finished by an interrupted run
/// (skipped, their results reused: each unit is deterministic), a sink told of every unit as it
/// finishes (to journal it), and a stop flag checked between batches.
#[derive(Default)]
pub struct Resume<'a> {
    pub done: Vec<HeadingResult>,
    pub record: Option<&'a mut dyn FnMut(&HeadingResult) -> std::io::Result<()>>,
    pub stop: Option<&'a std::sync::atomic::AtomicBool>,
}

fn unit_key(cfg: Config, heading: f64) -> (Config, i64) {
    (cfg, (heading * 1e6).round() as i64)
}

/// [`run_shard`], resuming from and reporting to `resume`.
pub fn run_resumable(
    c: &Campaign,
    spec: &CapabilitySpec,
    backend: &dyn Backend,
    progress: &dyn Progress,
    shard: Option<crate::run::Shard>,
    mut resume: Resume,
) -> Result<Capability, CapabilityError> {
    let file = c.path.display().to_string();
    let bad = |key: &'static str, message: String, fix: &'static str| CapabilityError::Invalid {
        file: file.clone(),
        key,
        message,
        fix,
    };
    if !(spec.heading_step_deg > 0.0 && spec.heading_step_deg <= 180.0) {
        return Err(bad(
            "heading_step_deg",
            format!("{} is not in (0, 180]", spec.heading_step_deg),
            "e.g. 10",
        ));
    }
    if !(spec.probability > 0.0 && spec.probability < 1.0) {
        return Err(bad(
            "probability",
            format!("{} is not in (0, 1)", spec.probability),
            "e.g. 0.9",
        ));
    }
    if spec.seeds == 0 || spec.max_seeds < spec.seeds || spec.seeds_step == 0 {
        return Err(bad(
            "seeds",
            format!(
                "seeds {}, seeds_step {}, max_seeds {}",
                spec.seeds, spec.seeds_step, spec.max_seeds
            ),
            "give seeds >= 1, seeds_step >= 1 and max_seeds >= seeds",
        ));
    }
    let headings = headings_of(spec);
    let base = scenario(c, spec, &headings)?;
    let rows = if spec.table.is_empty() {
        dnv_table()
    } else {
        spec.table.clone()
    };
    let numbers: Vec<u32> = rows.iter().map(|r| r.number).collect();
    let max_radius = spec.max_offset_fs_m / base.to_full_scale.length;
    let criteria = Criteria {
        max_radius,
        max_heading_deg: spec.max_heading_deg,
    };
    let configs = configs_of(spec, base.vessels[0].thrusters.len());
    // Case index of (heading, number): the same in the failure scenarios (they keep the order).
    let case_of: Vec<Vec<usize>> = headings
        .iter()
        .map(|&h| {
            (0..numbers.len())
                .map(|k| {
                    let env = format!("dnv-{}", numbers[k]);
                    base.cases
                        .iter()
                        .position(|cs| (cs.labels.wave_heading_deg - h).abs() < 1e-9 && cs.labels.environment == env)
                        .expect("every heading and number is a case")
                })
                .collect()
        })
        .collect();
    let mut realisations = 0u64;
    // Static reference: mean loads of the intact vessel per heading and number.
    progress.message(&format!(
        "static reference: mean loads of {} headings x {} numbers x {} seeds",
        headings.len(),
        numbers.len(),
        spec.static_seeds
    ));
    let batch = crate::scenario::matrix::numbered(
        (0..base.cases.len()).flat_map(|ci| (0..spec.static_seeds).map(move |s| (ci, s))),
    );
    let outcomes = backend.run(&base, &batch, &|_| {})?;
    realisations += batch.len() as u64;
    let static_realisations = realisations;
    let mut mean_load = vec![[0.0f64; 3]; base.cases.len()];
    for (r, o) in batch.iter().zip(&outcomes) {
        for k in 0..3 {
            mean_load[r.condition][k] += o.mean_force[k] / spec.static_seeds as f64;
        }
    }

    let mut finished: BTreeMap<(Config, i64), HeadingResult> = resume
        .done
        .drain(..)
        .map(|r| (unit_key(r.config, r.heading_deg), r))
        .collect();
    let in_shard = |ci: usize, h: usize| {
        shard.is_none_or(|s| (ci * headings.len() + h) as u64 % s.count as u64 == (s.index - 1) as u64)
    };
    // Units of other shards never count; a resumed unit of this one is taken as it was.
    let mut own = std::collections::BTreeSet::new();
    for (ci, &cfg) in configs.iter().enumerate() {
        own.extend(
            (0..headings.len())
                .filter(|&h| in_shard(ci, h))
                .map(|h| unit_key(cfg, headings[h])),
        );
    }
    finished.retain(|k, _| own.contains(k));
    let total = own.len();
    let stopped = |kept: usize| CapabilityError::Stopped { kept, total };
    for (ci, cfg) in configs.iter().enumerate() {
        // The headings of this configuration still to run in the shard (all of them without one).
        let mine: Vec<bool> = (0..headings.len())
            .map(|h| in_shard(ci, h) && !finished.contains_key(&unit_key(*cfg, headings[h])))
            .collect();
        if !mine.iter().any(|&m| m) {
            continue;
        }
        let s = match cfg {
            Config::Intact => base.clone(),
            Config::Failed(i) => fail_thruster(&base, *i),
        };
        // Static number per heading for this configuration.
        let static_numbers: Vec<u32> = (0..headings.len())
            .map(|h| {
                let mut best = 0;
                for k in 0..numbers.len() {
                    if static_holds(&s, case_of[h][k], mean_load[case_of[h][k]]) {
                        best = numbers[k];
                    } else {
                        break;
                    }
                }
                best
            })
            .collect();
        // Bisection per heading over table indices: lo holds (-1 = nothing tried), hi fails.
        let mut lo: Vec<isize> = vec![-1; headings.len()];
        let mut hi: Vec<isize> = vec![numbers.len() as isize; headings.len()];
        let mut tallies: Vec<BTreeMap<usize, Tally>> = vec![BTreeMap::new(); headings.len()];
        let mut uncertain = vec![false; headings.len()];
        let mut recorded = vec![false; headings.len()];
        loop {
            // Journal every unit that has closed (its answer can no longer change).
            let closed: Vec<usize> = (0..headings.len())
                .filter(|&h| mine[h] && !recorded[h] && hi[h] - lo[h] <= 1)
                .collect();
            for h in closed {
                let r = HeadingResult {
                    config: *cfg,
                    heading_deg: headings[h],
                    number: if lo[h] >= 0 { numbers[lo[h] as usize] } else { 0 },
                    at_number: (lo[h] >= 0).then(|| tallies[h][&(lo[h] as usize)].clone()),
                    at_next: tallies[h].get(&(hi[h] as usize)).cloned(),
                    uncertain: uncertain[h],
                    static_number: static_numbers[h],
                };
                if let Some(rec) = resume.record.as_mut() {
                    rec(&r).map_err(|e| CapabilityError::Journal(e.to_string()))?;
                }
                finished.insert(unit_key(*cfg, headings[h]), r);
                recorded[h] = true;
            }
            let open: Vec<usize> = (0..headings.len()).filter(|&h| mine[h] && hi[h] - lo[h] > 1).collect();
            if open.is_empty() {
                break;
            }
            if resume.stop.is_some_and(|s| s.load(std::sync::atomic::Ordering::SeqCst)) {
                return Err(stopped(finished.len()));
            }
            let mid: Vec<(usize, usize)> = open.iter().map(|&h| (h, ((lo[h] + hi[h]) / 2) as usize)).collect();
            progress.message(&format!(
                "{}: {} headings open, numbers {}",
                cfg.label(),
                open.len(),
                mid.iter()
                    .map(|(_, k)| numbers[*k].to_string())
                    .collect::<Vec<_>>()
                    .join(" ")
            ));
            // Add seeds until each mid point is decided.
            let mut undecided: Vec<(usize, usize)> = mid.clone();
            while !undecided.is_empty() {
                let mut batch = Vec::new();
                for &(h, k) in &undecided {
                    let t = tallies[h].entry(k).or_default();
                    let from = t.seeds;
                    let to = if from == 0 {
                        spec.seeds
                    } else {
                        (from + spec.seeds_step).min(spec.max_seeds)
                    };
                    for seed in from..to {
                        batch.push((h, k, seed));
                    }
                }
                let real = crate::scenario::matrix::numbered(batch.iter().map(|&(h, k, seed)| (case_of[h][k], seed)));
                let outcomes = backend.run(&s, &real, &|_| {})?;
                realisations += real.len() as u64;
                for (&(h, k, _), o) in batch.iter().zip(&outcomes) {
                    let t = tallies[h].get_mut(&k).expect("tally made above");
                    t.seeds += 1;
                    t.radius_fs_m.push(base.to_full_scale.length(o.radius_max));
                    t.utilisation.push(o.max_thrust_utilisation);
                    if criteria.holds(o) {
                        t.held += 1;
                    } else {
                        t.radius_exceeded += (o.radius_max > criteria.max_radius) as u32;
                        t.heading_exceeded += (o.max_heading_deg > criteria.max_heading_deg) as u32;
                    }
                }
                let mut next = Vec::new();
                for &(h, k) in &undecided {
                    let t = &tallies[h][&k];
                    let [a, b] = t.interval();
                    let decided = a >= spec.probability || b < spec.probability;
                    if decided || t.seeds >= spec.max_seeds {
                        if !decided {
                            uncertain[h] = true;
                        }
                        let holds = if decided {
                            a >= spec.probability
                        } else {
                            t.probability() >= spec.probability
                        };
                        if holds {
                            lo[h] = k as isize;
                        } else {
                            hi[h] = k as isize;
                        }
                    } else {
                        next.push((h, k));
                    }
                }
                undecided = next;
            }
        }
    }
    // In unit order: configuration-major, then heading.
    let results: Vec<HeadingResult> = configs
        .iter()
        .flat_map(|&cfg| headings.iter().map(move |&h| unit_key(cfg, h)))
        .filter_map(|k| finished.remove(&k))
        .collect();
    Ok(Capability {
        results,
        probability: spec.probability,
        criteria_radius_fs_m: spec.max_offset_fs_m,
        criteria_heading_deg: spec.max_heading_deg,
        realisations,
        static_realisations,
    })
}

/// Combine the shards of a study (`parts`, shard I at position I - 1 of `count`) into the study
/// a single run gives: every unit exactly once, from the shard it belongs to, in unit order.
pub fn merge(parts: &[Capability], units: &[(Config, f64)]) -> Result<Capability, String> {
    let count = parts.len();
    let key = |cfg: Config, h: f64| (cfg, (h * 1e6).round() as i64);
    let mut by_unit = BTreeMap::new();
    for (i, p) in parts.iter().enumerate() {
        let want = units.iter().enumerate().filter(|(u, _)| u % count == i).count();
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
                .filter(|u| u % count == i)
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
    })
}

/// The journal of a capability study in progress: one finished unit (a [`HeadingResult`] as
/// JSON) per line.
pub const JOURNAL: &str = "capability.partial.jsonl";

/// Run a study (or `shard` of it) into `out` (a shard into `out/shard-I-of-N`) as `dpmc
/// capability` does: every finished (configuration, heading) unit is journaled as it closes, so
/// an interrupted study (`stop`, a kill) resumes where it stopped with the same result; a
/// journal of other inputs is refused (`fresh` discards it). Writes `capability.json` (and for a
/// whole study the CSV, Markdown and polars) and `manifest.toml`; returns the study.
#[allow(clippy::too_many_arguments)]
pub fn run_to_disk(
    c: &Campaign,
    spec: &CapabilitySpec,
    backend: &dyn Backend,
    progress: &dyn Progress,
    shard: Option<crate::run::Shard>,
    out: &Path,
    fresh: bool,
    stop: Option<&std::sync::atomic::AtomicBool>,
) -> anyhow::Result<Capability> {
    use crate::run::store::Journal;
    let dir = shard.map_or(out.to_path_buf(), |s| s.folder(out));
    let sources = c.sources();
    crate::run::check_out_folder(&dir, &c.scenario.name, &sources.origin, fresh)?;
    let start = std::time::Instant::now();
    let fingerprint = format!(
        "capability-{}",
        crate::run::run_fingerprint(&sources, spec.seeds, shard)
    );
    let (mut journal, done) = Journal::open(&dir, JOURNAL, &fingerprint, &sources.texts, fresh, |body| {
        let done: Vec<HeadingResult> = body.lines().filter_map(|l| serde_json::from_str(l).ok()).collect();
        let mut kept = Vec::new();
        for r in &done {
            kept.extend(serde_json::to_vec(r)?);
            kept.push(b'\n');
        }
        Ok((done, kept))
    })?;
    if !done.is_empty() {
        progress.message(&format!(
            "resuming: {} units already finished in {}",
            done.len(),
            journal.path.display()
        ));
    }
    let path = journal.path.clone();
    let mut record = |r: &HeadingResult| -> std::io::Result<()> {
        let mut line = serde_json::to_vec(r)?;
        line.push(b'\n');
        journal.append(&line)
    };
    let study = match run_resumable(
        c,
        spec,
        backend,
        progress,
        shard,
        Resume {
            done,
            record: Some(&mut record),
            stop,
        },
    ) {
        Ok(s) => s,
        Err(CapabilityError::Stopped { kept, total }) => {
            return Err(crate::run::Interrupted {
                kept,
                total,
                what: "(configuration, heading) units",
                partial: path,
            }
            .into())
        }
        Err(e) => return Err(e.into()),
    };
    if shard.is_some() {
        crate::io::write_atomic(&dir.join("capability.json"), &serde_json::to_vec_pretty(&study)?)?;
    } else {
        write(&study, &dir, &format!("DP capability of {}", c.scenario.name))?;
    }
    let mut manifest = crate::run::Manifest::new(
        &c.scenario,
        &sources,
        spec.seeds,
        shard,
        backend.describe(),
        start.elapsed().as_secs_f64(),
    );
    manifest.kind = Some("capability".into());
    manifest.realisations = study.realisations as usize;
    manifest.backend_events = backend.events();
    manifest.write(&dir)?;
    journal.remove()?;
    Ok(study)
}

/// Write a study's outputs into `dir`: `capability.csv`, `.json`, `.md` (returned) and the polars.
pub fn write(c: &Capability, dir: &Path, title: &str) -> anyhow::Result<String> {
    use crate::io::write_atomic;
    std::fs::create_dir_all(dir)?;
    write_atomic(&dir.join("capability.csv"), &to_csv(c)?)?;
    write_atomic(&dir.join("capability.json"), &serde_json::to_vec_pretty(c)?)?;
    let mut md = to_markdown(c, title);
    let mut plots = plot(c, &dir.join("capability-polar"))?;
    plots.extend(plot_at_capability(c, dir)?);
    md += &crate::report::plot::markdown_links(&plots, dir);
    write_atomic(&dir.join("capability.md"), md.as_bytes())?;
    Ok(md)
}

/// Whether the thrusters of case `ci` can meet the mean load `load` (N, N, N m; the
/// stationkeeping force) statically: the command -load / (flat losses) is allocated and met
/// within 1% with every thruster at or below its cap (interaction losses are not in this
/// reference).
pub fn static_holds(s: &Scenario, ci: usize, load: [f64; 3]) -> bool {
    let case = &s.cases[ci];
    let Holding::Dp(dp) = &case.condition.holding else {
        return false;
    };
    let vessel = &s.vessels[case.vessel];
    let flat: f64 = dp
        .losses
        .iter()
        .map(|l| match l {
            ThrustLoss::UniformEfficiency { efficiency } | ThrustLoss::ThrusterHull { efficiency } => *efficiency,
            _ => 1.0,
        })
        .product();
    // The command that delivers the load after the flat losses.
    let tau = [-load[0] / flat, -load[1] / flat, -load[2] / flat];
    let mut alloc = Allocation::default();
    dp.allocator
        .allocate(tau, &vec![0.0; vessel.thrusters.len()], &mut alloc);
    let mut got = [0.0; 3];
    for (i, t) in vessel.thrusters.iter().enumerate() {
        let f = alloc.thrust[i];
        let (sn, cs) = alloc.azimuth[i].sin_cos();
        let (fx, fy) = (f * cs, f * sn);
        got[0] += fx;
        got[1] += fy;
        got[2] += t.x * fy - t.y * fx;
    }
    let force = tau[0].hypot(tau[1]).max(1e-9);
    let lever = vessel
        .thrusters
        .iter()
        .map(|t| t.x.hypot(t.y))
        .fold(0.0, f64::max)
        .max(1e-9);
    let ok_force = (got[0] - tau[0]).hypot(got[1] - tau[1]) <= 0.01 * force.max(tau[2].abs() / lever);
    let ok_moment = (got[2] - tau[2]).abs() <= 0.01 * (force * lever).max(tau[2].abs());
    ok_force && ok_moment
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_interval_matches_published_values() {
        // Brown, Cai & DasGupta (2001) style check: 9 of 10 -> (0.596, 0.982).
        let [a, b] = wilson95(9, 10);
        assert!((a - 0.596).abs() < 2e-3 && (b - 0.982).abs() < 2e-3, "{a} {b}");
        let [a, b] = wilson95(0, 20);
        assert_eq!(a, 0.0);
        assert!((b - 0.161).abs() < 2e-3, "{b}");
    }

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

/// `capability.csv`: one row per configuration and heading.
pub fn to_csv(c: &Capability) -> anyhow::Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "config",
        "heading_deg",
        "number",
        "p_hold",
        "p_hold_lo95",
        "p_hold_hi95",
        "seeds",
        "next_number_p_hold",
        "next_number_seeds",
        "limiting_criterion",
        "uncertain",
        "static_number",
    ])?;
    for r in &c.results {
        let at = r.at_number.as_ref();
        let next = r.at_next.as_ref();
        let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.4}"));
        w.write_record([
            r.config.label(),
            format!("{}", r.heading_deg),
            r.number.to_string(),
            opt(at.map(Tally::probability)),
            opt(at.map(|t| t.interval()[0])),
            opt(at.map(|t| t.interval()[1])),
            at.map_or(String::new(), |t| t.seeds.to_string()),
            opt(next.map(Tally::probability)),
            next.map_or(String::new(), |t| t.seeds.to_string()),
            next.map_or("-", Tally::limiting).to_string(),
            r.uncertain.to_string(),
            r.static_number.to_string(),
        ])?;
    }
    Ok(w.into_inner()?)
}

/// `capability.md`: the polar as a table (intact, worst single failure and which, static).
pub fn to_markdown(c: &Capability, title: &str) -> String {
    let mut s = format!(
        "# {title}\n\nHighest capability number per heading at which the probability of holding (radius <= {} m full scale, |heading| <= {} deg over the record) is at least {} (Wilson 95% interval on the probability); {} realisations. Static: the mean loads against the thrusters (no dynamics).\n\n",
        c.criteria_radius_fs_m, c.criteria_heading_deg, c.probability, c.realisations
    );
    s += "| heading (deg) | intact | P(hold) [95%] | limiting at next | worst single failure | which | static intact |\n|---|---|---|---|---|---|---|\n";
    let worst = c.worst_failure();
    for r in c.results.iter().filter(|r| r.config == Config::Intact) {
        let p = r.at_number.as_ref().map_or("-".into(), |t| {
            let [a, b] = t.interval();
            format!("{:.2} [{a:.2}, {b:.2}] of {}", t.probability(), t.seeds)
        });
        let w = worst.iter().find(|w| (w.0 - r.heading_deg).abs() < 1e-9);
        s += &format!(
            "| {} | {}{} | {} | {} | {} | {} | {} |\n",
            r.heading_deg,
            r.number,
            if r.uncertain { " (uncertain)" } else { "" },
            p,
            r.at_next.as_ref().map_or("-", Tally::limiting),
            w.map_or("-".into(), |w| w.1.to_string()),
            w.map_or("-".into(), |w| w.2.label()),
            r.static_number
        );
    }
    let intact: Vec<u32> = c
        .results
        .iter()
        .filter(|r| r.config == Config::Intact)
        .map(|r| r.number)
        .collect();
    s += &format!(
        "\nLowest over headings: intact {}, worst single failure {}.\n",
        intact.iter().min().copied().unwrap_or(0),
        worst.iter().map(|w| w.1).min().map_or("-".into(), |v| v.to_string())
    );
    s
}

/// Polars at each heading's intact capability number: the watch circle (P50 and P90 of the
/// per-record largest radius, full scale) and the peak thrust utilisation (mean over seeds).
pub fn plot_at_capability(
    c: &Capability,
    dir: &Path,
) -> Result<Vec<std::path::PathBuf>, crate::report::plot::PlotError> {
    use crate::report::plot::{Mark, Polar, Series};
    let intact: Vec<&HeadingResult> = c.results.iter().filter(|r| r.config == Config::Intact).collect();
    let q = |t: &Tally, p: f64| {
        let mut v = t.radius_fs_m.clone();
        v.sort_by(f64::total_cmp);
        crate::stats::quantile(&v, p)
    };
    let series = |f: &dyn Fn(&Tally) -> f64| -> Vec<(f64, f64)> {
        intact
            .iter()
            .filter_map(|r| r.at_number.as_ref().map(|t| (r.heading_deg, f(t))))
            .collect()
    };
    let mut files = Polar {
        title: "Watch circle at each heading's capability number (intact)".into(),
        radial_label: "largest radius per record (m, full scale)".into(),
        series: vec![
            Series::new("P50", series(&|t| q(t, 0.5)), Mark::Line),
            Series::new("P90", series(&|t| q(t, 0.9)), Mark::Line),
        ],
        max_radius: None,
    }
    .save(&dir.join("watch-circle-at-capability"))?;
    files.extend(
        Polar {
            title: "Peak thrust utilisation at each heading's capability number (intact)".into(),
            radial_label: "max T_cmd / T_max (-), mean over seeds".into(),
            series: vec![Series::new(
                "peak utilisation",
                series(&|t| t.utilisation.iter().sum::<f64>() / t.utilisation.len().max(1) as f64),
                Mark::Line,
            )],
            max_radius: Some(1.0),
        }
        .save(&dir.join("utilisation-at-capability"))?,
    );
    Ok(files)
}

/// The capability polar (PNG and SVG): intact, worst single failure and the static reference.
pub fn plot(c: &Capability, stem: &Path) -> Result<Vec<std::path::PathBuf>, crate::report::plot::PlotError> {
    use crate::report::plot::{Mark, Polar, Series};
    let intact: Vec<(f64, f64)> = c
        .results
        .iter()
        .filter(|r| r.config == Config::Intact)
        .map(|r| (r.heading_deg, r.number as f64))
        .collect();
    let stat: Vec<(f64, f64)> = c
        .results
        .iter()
        .filter(|r| r.config == Config::Intact)
        .map(|r| (r.heading_deg, r.static_number as f64))
        .collect();
    let mut series = vec![
        Series::new(format!("intact, P(hold) >= {}", c.probability), intact, Mark::Line),
        Series::new("static (mean loads), intact", stat, Mark::Line),
    ];
    let worst = c.worst_failure();
    if !worst.is_empty() {
        series.insert(
            1,
            Series::new(
                "worst single thruster failure",
                worst.iter().map(|w| (w.0, w.1 as f64)).collect(),
                Mark::Line,
            ),
        );
    }
    Polar {
        title: "DP capability number per wave heading (wind, waves, current collinear)".into(),
        radial_label: "DNV-ST-0111 capability number".into(),
        series,
        max_radius: Some(11.0),
    }
    .save(stem)
}

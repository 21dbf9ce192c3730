//! The search of a capability study: the static reference from the mean loads, then per
//! configuration a bisection over the table's numbers at every heading in step (one backend batch
//! per round), seeds added in their fixed order only while a Wilson interval straddles the
//! requirement.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::atomic::{AtomicBool, Ordering};

use super::Tally;
use super::{
    static_holds, static_optimal_holds, static_rated_holds, Capability, CapabilityError, Config, Criteria,
    HeadingResult, Plan,
};
use crate::backend::Backend;
use crate::model::sim::mean_environment_load;
use crate::progress::Progress;
use crate::run::Shard;
use crate::scenario::matrix::numbered;
use crate::scenario::Scenario;

/// Run the study.
pub fn run(plan: &Plan, backend: &dyn Backend, progress: &dyn Progress) -> Result<Capability, CapabilityError> {
    run_shard(plan, backend, progress, None)
}

/// Run the study, or only `shard`'s units of it (see [`Plan::units`]; merge shards with
/// [`super::merge`]).
pub fn run_shard(
    plan: &Plan,
    backend: &dyn Backend,
    progress: &dyn Progress,
    shard: Option<Shard>,
) -> Result<Capability, CapabilityError> {
    run_resumable(plan, backend, progress, shard, Resume::default())
}

/// What a resumable study starts from and reports to: units finished by an interrupted run
/// (skipped, their results reused: each unit is deterministic), a sink told of every unit as it
/// finishes (to journal it), and a stop flag checked between batches.
#[derive(Default)]
pub struct Resume<'a> {
    pub done: Vec<HeadingResult>,
    pub record: Option<&'a mut dyn FnMut(&HeadingResult) -> std::io::Result<()>>,
    pub stop: Option<&'a AtomicBool>,
}

fn unit_key(cfg: Config, heading: f64) -> (Config, i64) {
    (cfg, (heading * 1e6).round() as i64)
}

/// The fixed frame of one study: headings, numbers, criteria and where each (heading, number)
/// is in the capability scenario.
struct Frame<'p> {
    plan: &'p Plan<'p>,
    headings: Vec<f64>,
    numbers: Vec<u32>,
    criteria: Criteria,
    /// Case index of (heading, number): the same in the failure scenarios (they keep the order).
    case_of: Vec<Vec<usize>>,
}

impl<'p> Frame<'p> {
    fn new(plan: &'p Plan<'p>) -> Self {
        let (base, spec) = (&plan.scenario, &plan.spec);
        let headings = spec.headings();
        let numbers: Vec<u32> = spec.rows().iter().map(|r| r.number).collect();
        let case_of = headings
            .iter()
            .map(|&h| {
                numbers
                    .iter()
                    .map(|n| {
                        let env = format!("dnv-{n}");
                        base.cases
                            .iter()
                            .position(|cs| {
                                (cs.labels.wave_heading_deg - h).abs() < 1e-9 && cs.labels.environment == env
                            })
                            .expect("every heading and number is a case")
                    })
                    .collect()
            })
            .collect();
        let criteria = Criteria {
            max_radius: spec.max_offset_fs_m / base.to_full_scale.length,
            max_heading_deg: spec.max_heading_deg,
        };
        Self {
            plan,
            headings,
            numbers,
            criteria,
            case_of,
        }
    }

    /// Static reference: the environment's expected mean load per case (wind, current, mean
    /// wave drift: `model::sim::mean_environment_load`), without the DP loop.
    fn mean_loads(&self, progress: &dyn Progress) -> Vec<[f64; 3]> {
        let base = &self.plan.scenario;
        progress.message(&format!(
            "static reference: mean environmental loads of {} headings x {} numbers",
            self.headings.len(),
            self.numbers.len(),
        ));
        (0..base.cases.len())
            .map(|ci| mean_environment_load(base.vessel_of(ci), &base.cases[ci].condition, &base.settings))
            .collect()
    }

    /// The static numbers per heading for configuration scenario `s`, with the least-squares
    /// and with the capacity-optimal allocation: the highest number up to which every number
    /// holds statically.
    /// Per heading, the static numbers: least squares, capacity-optimal, and capacity-optimal
    /// at rated thrust.
    fn static_numbers(&self, s: &Scenario, mean_load: &[[f64; 3]]) -> Statics {
        let up_to = |holds: &dyn Fn(&Scenario, usize, [f64; 3]) -> bool, h: usize| {
            let mut best = 0;
            for (k, &n) in self.numbers.iter().enumerate() {
                let ci = self.case_of[h][k];
                if !holds(s, ci, mean_load[ci]) {
                    break;
                }
                best = n;
            }
            best
        };
        let n = self.headings.len();
        (
            (0..n).map(|h| up_to(&static_holds, h)).collect(),
            (0..n).map(|h| up_to(&static_optimal_holds, h)).collect(),
            (0..n).map(|h| up_to(&static_rated_holds, h)).collect(),
        )
    }
}

/// Per heading: the static least-squares, capacity-optimal and rated-thrust numbers.
type Statics = (Vec<u32>, Vec<u32>, Vec<u32>);

/// The bisection of one configuration over table indices, per heading: `lo` holds (-1 =
/// nothing tried), `hi` fails; a heading is closed when they are adjacent.
struct Bisection {
    lo: Vec<isize>,
    hi: Vec<isize>,
    tallies: Vec<BTreeMap<usize, Tally>>,
    uncertain: Vec<bool>,
    recorded: Vec<bool>,
    /// The headings this run decides (its shard's, not resumed).
    mine: Vec<bool>,
}

impl Bisection {
    fn new(numbers: usize, mine: Vec<bool>) -> Self {
        let n = mine.len();
        Self {
            lo: vec![-1; n],
            hi: vec![numbers as isize; n],
            tallies: vec![BTreeMap::new(); n],
            uncertain: vec![false; n],
            recorded: vec![false; n],
            mine,
        }
    }

    fn is_open(&self, h: usize) -> bool {
        self.mine[h] && self.hi[h] - self.lo[h] > 1
    }

    /// The result of every heading that closed since the last call.
    fn newly_closed(&mut self, cfg: Config, frame: &Frame, statics: &Statics) -> Vec<HeadingResult> {
        let closed: Vec<usize> = (0..self.mine.len())
            .filter(|&h| self.mine[h] && !self.recorded[h] && !self.is_open(h))
            .collect();
        closed
            .into_iter()
            .map(|h| {
                self.recorded[h] = true;
                let (lo, hi) = (self.lo[h], self.hi[h]);
                HeadingResult {
                    config: cfg,
                    heading_deg: frame.headings[h],
                    number: if lo >= 0 { frame.numbers[lo as usize] } else { 0 },
                    at_number: (lo >= 0).then(|| self.tallies[h][&(lo as usize)].clone()),
                    at_next: self.tallies[h].get(&(hi as usize)).cloned(),
                    uncertain: self.uncertain[h],
                    static_number: statics.0[h],
                    static_optimal_number: statics.1[h],
                    static_rated_number: Some(statics.2[h]),
                    realisations: self.tallies[h].values().map(|t| u64::from(t.seeds)).sum(),
                }
            })
            .collect()
    }

    /// Decide the mid points `mid` (heading, number index) on scenario `s`, adding seeds until
    /// each is decided or has `max_seeds` (the tallies count the realisations run).
    fn decide(
        &mut self,
        mid: &[(usize, usize)],
        s: &Scenario,
        frame: &Frame,
        backend: &dyn Backend,
    ) -> Result<(), CapabilityError> {
        let spec = &frame.plan.spec;
        let lanes = backend.lane_width(s).max(1) as u32;
        // Outcomes of seeds run ahead of their round, per (heading, number index) and seed.
        let mut ahead: BTreeMap<(usize, usize), BTreeMap<u32, crate::outcome::Outcome>> = BTreeMap::new();
        let mut undecided: Vec<(usize, usize)> = mid.to_vec();
        while !undecided.is_empty() {
            // Each unit's next round of seeds, and what must run for it: the seeds not already
            // run ahead, up to the next multiple of the backend's lane width (within
            // `max_seeds`), so its lane vectors are full; the seeds run ahead wait in `ahead`
            // for the unit's next round (the tallies, hence the results, are those of the
            // rounds alone).
            let mut rounds = Vec::new();
            let mut run = Vec::new();
            for &(h, k) in &undecided {
                let from = self.tallies[h].entry(k).or_default().seeds;
                let to = if from == 0 {
                    spec.seeds
                } else {
                    (from + spec.seeds_step).min(spec.max_seeds)
                };
                let ahead = ahead.entry((h, k)).or_default();
                let missing = (from..to).find(|seed| !ahead.contains_key(seed));
                if let Some(first) = missing {
                    let up = to
                        .div_ceil(lanes)
                        .saturating_mul(lanes)
                        .clamp(to, spec.max_seeds.max(to));
                    run.extend((first..up).map(|seed| (h, k, seed)));
                }
                rounds.push((h, k, from..to));
            }
            let real = numbered(run.iter().map(|&(h, k, seed)| (frame.case_of[h][k], seed)));
            let outcomes = backend.run(s, &real, &|_| {})?;
            for (&(h, k, seed), o) in run.iter().zip(outcomes) {
                ahead.entry((h, k)).or_default().insert(seed, o);
            }
            let batch = rounds
                .into_iter()
                .flat_map(|(h, k, seeds)| seeds.map(move |seed| (h, k, seed)));
            for (h, k, seed) in batch {
                let o = &ahead
                    .get_mut(&(h, k))
                    .and_then(|a| a.remove(&seed))
                    .expect("every seed of the round was run");
                let t = self.tallies[h].get_mut(&k).expect("tally made above");
                t.seeds += 1;
                t.radius_fs_m.push(s.to_full_scale.length(o.radius_max));
                t.utilisation.push(o.max_thrust_utilisation);
                if o.failure_time_s > 0.0 {
                    t.excursion_fs_m
                        .push(s.to_full_scale.length(o.radius_max_after_failure));
                    t.recovery_fs_s.push(s.to_full_scale.time(o.recovery_time_s));
                }
                if frame.criteria.holds(o) {
                    t.held += 1;
                } else {
                    t.radius_exceeded += (o.radius_max > frame.criteria.max_radius) as u32;
                    t.heading_exceeded += (o.max_heading_deg > frame.criteria.max_heading_deg) as u32;
                }
            }
            undecided.retain(|&(h, k)| !self.settle(h, k, spec.probability, spec.max_seeds));
            // A decided unit's seeds run ahead are not needed.
            ahead.retain(|&(h, k), _| undecided.contains(&(h, k)));
        }
        Ok(())
    }

    /// Whether number `k` at heading `h` is decided (its interval clear of the requirement, or
    /// `max_seeds` reached, then on the point estimate and marked uncertain); if so, move the
    /// bracket.
    fn settle(&mut self, h: usize, k: usize, probability: f64, max_seeds: u32) -> bool {
        let t = &self.tallies[h][&k];
        let [a, b] = t.interval();
        let decided = a >= probability || b < probability;
        if !decided && t.seeds < max_seeds {
            return false;
        }
        let holds = if decided {
            a >= probability
        } else {
            self.uncertain[h] = true;
            t.probability() >= probability
        };
        if holds {
            self.lo[h] = k as isize;
        } else {
            self.hi[h] = k as isize;
        }
        true
    }
}

/// The signal tables a capability study keeps for its configurations to share (bytes; the
/// least recently used go first).
pub const STUDY_SHARED_BYTES: usize = 1 << 30;

/// [`run_shard`], resuming from and reporting to `resume`.
pub fn run_resumable(
    plan: &Plan,
    backend: &dyn Backend,
    progress: &dyn Progress,
    shard: Option<Shard>,
    mut resume: Resume,
) -> Result<Capability, CapabilityError> {
    let spec = &plan.spec;
    spec.validate()
        .map_err(|(key, message, fix)| CapabilityError::Invalid {
            file: plan.sources.origin.clone(),
            key,
            message,
            fix,
        })?;
    let frame = Frame::new(plan);
    // The configurations of a heading and number sail the same seas (the same seeds, waves and
    // gusts; only the DP differs): their signal tables are made once while they are held
    // (content-keyed, so the results are the same bits), within STUDY_SHARED_BYTES.
    let _seas = crate::model::synthesis::share_signals_within(STUDY_SHARED_BYTES);
    let mean_load = frame.mean_loads(progress);
    let static_realisations = 0;
    let configs = plan.configs();
    let n_head = frame.headings.len();
    let in_shard = |ci: usize, h: usize| shard.is_none_or(|s| s.holds_index((ci * n_head + h) as u64));
    // Units of other shards never count; a resumed unit of this one is taken as it was.
    let own: BTreeSet<(Config, i64)> = configs
        .iter()
        .enumerate()
        .flat_map(|(ci, &cfg)| {
            let frame = &frame;
            (0..n_head)
                .filter(move |&h| in_shard(ci, h))
                .map(move |h| unit_key(cfg, frame.headings[h]))
        })
        .collect();
    let mut finished: BTreeMap<(Config, i64), HeadingResult> = resume
        .done
        .drain(..)
        .map(|r| (unit_key(r.config, r.heading_deg), r))
        .filter(|(k, _)| own.contains(k))
        .collect();
    for (ci, &cfg) in configs.iter().enumerate() {
        // The headings of this configuration still to run in the shard (all of them without one).
        let mine: Vec<bool> = (0..n_head)
            .map(|h| in_shard(ci, h) && !finished.contains_key(&unit_key(cfg, frame.headings[h])))
            .collect();
        if !mine.iter().any(|&m| m) {
            continue;
        }
        let s = plan.scenario_of(cfg);
        let static_numbers = frame.static_numbers(&s, &mean_load);
        let mut b = Bisection::new(frame.numbers.len(), mine);
        loop {
            // Journal every unit that has closed (its answer can no longer change).
            for r in b.newly_closed(cfg, &frame, &static_numbers) {
                if let Some(rec) = resume.record.as_mut() {
                    rec(&r).map_err(|e| CapabilityError::Journal(e.to_string()))?;
                }
                finished.insert(unit_key(cfg, r.heading_deg), r);
            }
            let mid: Vec<(usize, usize)> = (0..n_head)
                .filter(|&h| b.is_open(h))
                .map(|h| (h, ((b.lo[h] + b.hi[h]) / 2) as usize))
                .collect();
            if mid.is_empty() {
                break;
            }
            if resume.stop.is_some_and(|s| s.load(Ordering::SeqCst)) {
                return Err(CapabilityError::Stopped {
                    kept: finished.len(),
                    total: own.len(),
                });
            }
            progress.message(&format!(
                "{}: {} headings open, numbers {}",
                cfg.label(),
                mid.len(),
                mid.iter()
                    .map(|(_, k)| frame.numbers[*k].to_string())
                    .collect::<Vec<_>>()
                    .join(" ")
            ));
            b.decide(&mid, &s, &frame, backend)?;
        }
    }
    // In unit order: configuration-major, then heading.
    let results: Vec<HeadingResult> = plan
        .units()
        .into_iter()
        .filter_map(|(cfg, h)| finished.remove(&unit_key(cfg, h)))
        .collect();
    let realisations = static_realisations + results.iter().map(|r| r.realisations).sum::<u64>();
    Ok(Capability {
        results,
        probability: spec.probability,
        criteria_radius_fs_m: spec.max_offset_fs_m,
        criteria_heading_deg: spec.max_heading_deg,
        realisations,
        static_realisations,
        groups: plan.scenario.vessels[0]
            .redundancy_groups
            .iter()
            .map(|(name, t)| {
                let ids: Vec<String> = t.iter().map(|i| (i + 1).to_string()).collect();
                format!("{name} (thrusters {})", ids.join(", "))
            })
            .collect(),
    })
}

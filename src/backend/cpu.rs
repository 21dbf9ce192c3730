//! The CPU backend on a rayon pool, with two engines: the lanes engine (the default: up to
//! `model::lanes::LANES` realisations of one case stepped together as SIMD) and the reference
//! (`model::sim::simulate`, one realisation a task). Each realisation's result depends on it
//! alone in either engine, so results are bit-identical for any thread count, batch or shard.

use rayon::prelude::*;

use super::{Backend, BackendError};
use crate::model::{lanes, sim::simulate};
use crate::outcome::Outcome;
use crate::scenario::matrix::Realisation;
use crate::scenario::Scenario;

/// Which CPU engine simulates (`--cpu-engine`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum CpuEngine {
    /// Realisations of a case in lockstep, SIMD across them (`model::lanes`); cases it does not
    /// run (the direct sums of the sea) go to the reference.
    #[default]
    Lanes,
    /// One realisation at a time, the scalar f64 reference (`model::sim`), which the golden
    /// hash pins.
    Reference,
}

pub struct CpuBackend {
    pool: rayon::ThreadPool,
    engine: CpuEngine,
    /// The lanes engine's compilation (the widest the CPU runs unless one is asked for).
    build: lanes::Build,
}

impl CpuBackend {
    /// A pool of `threads` workers (0: one per core) on the lanes engine. More than 4 per core
    /// (at least 8) is refused: it only adds contention, and a typo such as 100000 would stall
    /// the machine.
    pub fn new(threads: usize) -> Result<Self, BackendError> {
        Self::with_engine(threads, CpuEngine::default())
    }

    /// The scalar reference engine on `threads` workers.
    pub fn reference(threads: usize) -> Result<Self, BackendError> {
        Self::with_engine(threads, CpuEngine::Reference)
    }

    pub fn with_engine(threads: usize, engine: CpuEngine) -> Result<Self, BackendError> {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let most = (4 * cores).max(8);
        if threads > most {
            return Err(BackendError::Pool(format!(
                "--threads {threads} is more than {most} (4 per core on this machine's {cores}); use 0 for one per core"
            )));
        }
        Ok(Self {
            pool: rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .map_err(|e| BackendError::Pool(e.to_string()))?,
            engine,
            build: lanes::Build::best(),
        })
    }

    /// The lanes engine on its build `build` (`dpmc bench --simd`); an error where this CPU
    /// does not run it.
    pub fn on_build(mut self, build: lanes::Build) -> Result<Self, BackendError> {
        if !build.available() {
            return Err(BackendError::Simd(format!(
                "--simd {}: this CPU lacks its instruction set; use --simd auto (here: {})",
                build.name(),
                lanes::Build::best().name()
            )));
        }
        self.build = build;
        Ok(self)
    }

    pub fn build(&self) -> lanes::Build {
        self.build
    }

    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    pub fn engine(&self) -> CpuEngine {
        self.engine
    }
}

/// The batch's positions in groups the lanes engine steps together: realisations of one case,
/// at most `LANES` a group, in batch order.
fn lane_groups(batch: &[Realisation]) -> Vec<Vec<usize>> {
    let mut open: std::collections::HashMap<usize, usize> = Default::default();
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for (pos, r) in batch.iter().enumerate() {
        let fits = open.get(&r.case).filter(|&&g| groups[g].len() < lanes::LANES);
        match fits {
            Some(&g) => groups[g].push(pos),
            None => {
                open.insert(r.case, groups.len());
                groups.push(vec![pos]);
            }
        }
    }
    groups
}

impl Backend for CpuBackend {
    /// [`lanes::LANES`] where the lanes engine runs the scenario, else 1.
    fn lane_width(&self, scenario: &Scenario) -> usize {
        if self.engine == CpuEngine::Lanes && lanes::runs(&scenario.settings) && !scenario.has_external_controller() {
            lanes::LANES
        } else {
            1
        }
    }

    fn describe(&self) -> String {
        let engine = match self.engine {
            CpuEngine::Lanes => format!("lanes x{} {}", lanes::LANES, self.build.name()),
            CpuEngine::Reference => "reference".to_string(),
        };
        format!("cpu (rayon, {} threads, {engine})", self.threads())
    }

    /// Eight tasks a thread, so that cases of unequal cost (DP against a mooring) balance
    /// across the threads within a batch: a task is one realisation on the reference engine and
    /// a lane group of up to [`lanes::LANES`] on the lanes engine (the runner also caps a batch
    /// at `commit_seconds` of work).
    fn preferred_batch(&self) -> usize {
        let per_task = match self.engine {
            CpuEngine::Lanes => lanes::LANES,
            CpuEngine::Reference => 1,
        };
        (self.threads() * 8 * per_task).max(16)
    }

    /// Blocks of [`lanes::LANES`] seeds, every case of a block before the next block, the cases
    /// of one sea (`Scenario::sea_groups`: the same waves and hull under other methods, winds
    /// or gains) one after the other: a lane group fills with one case's seeds, and while the
    /// run shares signal tables (`model::synthesis::share_signals_within`) the next case of the
    /// sea finds them still held, so each sea is made once.
    fn arrange(&self, scenario: &Scenario, todo: &mut [Realisation]) {
        let sea = scenario.sea_groups();
        todo.sort_by_key(|r| (r.seed / lanes::LANES as u32, sea[r.case], r.case, r.seed));
    }

    fn run(
        &self,
        scenario: &Scenario,
        batch: &[Realisation],
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Vec<Outcome>, BackendError> {
        scenario.validate()?;
        let settings = &scenario.settings;
        let one = |r: &Realisation| {
            let o = simulate(
                scenario.vessel_of(r.case),
                &scenario.cases[r.case].condition,
                settings,
                r.seed,
                None,
            );
            progress(1);
            o
        };
        // A user's controller (`[dp] controller`) runs on the reference engine only.
        if self.lane_width(scenario) == 1 {
            return Ok(self.pool.install(|| batch.par_iter().map(one).collect()));
        }
        let groups = lane_groups(batch);
        let done: Vec<Vec<Outcome>> = self.pool.install(|| {
            groups
                .par_iter()
                .map(|g| {
                    let case = batch[g[0]].case;
                    let seeds: Vec<u32> = g.iter().map(|&p| batch[p].seed).collect();
                    let o = lanes::simulate_on(
                        self.build,
                        scenario.vessel_of(case),
                        &scenario.cases[case].condition,
                        settings,
                        &seeds,
                    );
                    progress(g.len() as u64);
                    o
                })
                .collect()
        });
        let mut out: Vec<Option<Outcome>> = vec![None; batch.len()];
        for (g, o) in groups.iter().zip(done) {
            for (&p, o) in g.iter().zip(o) {
                out[p] = Some(o);
            }
        }
        Ok(out
            .into_iter()
            .map(|o| o.expect("every realisation simulated"))
            .collect())
    }
}

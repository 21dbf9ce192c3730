//! The CPU reference backend: one realisation per task on a rayon pool. Each realisation is
//! computed sequentially and independently, so results are bit-identical for any thread count.

use rayon::prelude::*;

use super::{Backend, BackendError};
use crate::model::sim::simulate;
use crate::outcome::Outcome;
use crate::scenario::matrix::Realisation;
use crate::scenario::Scenario;

pub struct CpuBackend {
    pool: rayon::ThreadPool,
}

impl CpuBackend {
    /// `threads = 0` uses every core.
    /// A pool of `threads` workers (0: one per core). More than 4 per core (at least 8) is
    /// refused: it only adds contention, and a typo such as 100000 would stall the machine.
    pub fn new(threads: usize) -> Result<Self, BackendError> {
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
        })
    }

    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }
}

impl Backend for CpuBackend {
    fn describe(&self) -> String {
        format!("cpu (rayon, {} threads)", self.threads())
    }

    fn preferred_batch(&self) -> usize {
        (self.threads() * 8).max(16)
    }

    fn run(
        &self,
        scenario: &Scenario,
        batch: &[Realisation],
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Vec<Outcome>, BackendError> {
        scenario.validate()?;
        Ok(self.pool.install(|| {
            batch
                .par_iter()
                .map(|r| {
                    let case = &scenario.cases[r.case];
                    let o = simulate(
                        scenario.vessel_of(r.case),
                        &case.condition,
                        &scenario.settings,
                        r.seed,
                        None,
                    );
                    progress(1);
                    o
                })
                .collect()
        }))
    }
}

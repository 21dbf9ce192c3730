//! The CPU reference backend: one realisation per task on a rayon pool. Each realisation is
//! computed sequentially and independently, so results are bit-identical for any thread count.

use rayon::prelude::*;

use super::Backend;
use crate::campaign::Campaign;
use crate::matrix::Realisation;
use crate::model::sim::{simulate, Outcome};

pub struct CpuBackend {
    pool: rayon::ThreadPool,
}

impl CpuBackend {
    /// `threads = 0` uses every core.
    pub fn new(threads: usize) -> anyhow::Result<Self> {
        Ok(Self {
            pool: rayon::ThreadPoolBuilder::new().num_threads(threads).build()?,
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
        campaign: &Campaign,
        batch: &[Realisation],
        progress: &(dyn Fn(u64) + Sync),
    ) -> anyhow::Result<Vec<Outcome>> {
        Ok(self.pool.install(|| {
            batch
                .par_iter()
                .map(|r| {
                    let c = &campaign.conditions[r.condition].condition;
                    let o = simulate(&campaign.vessel, c, &campaign.settings, r.seed, None);
                    progress(1);
                    o
                })
                .collect()
        }))
    }
}

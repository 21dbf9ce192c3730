//! Backends compute outcomes for a list of realisations, in input order, with no I/O.

pub mod cpu;
pub mod gpu;

use crate::campaign::Campaign;
use crate::matrix::Realisation;
use crate::model::sim::Outcome;

/// A way to run realisations.
pub trait Backend {
    /// Short description for logs and the manifest (e.g. "cpu (rayon, 2 threads)").
    fn describe(&self) -> String;
    /// How many realisations the runner should hand over at a time (results are written to disk
    /// after each batch).
    fn preferred_batch(&self) -> usize;
    /// Outcomes of `batch`, in the same order; `progress(n)` is called as realisations finish.
    fn run(
        &self,
        campaign: &Campaign,
        batch: &[Realisation],
        progress: &(dyn Fn(u64) + Sync),
    ) -> anyhow::Result<Vec<Outcome>>;
}

/// `--backend auto` with a GPU: the GPU, and the CPU path if a GPU batch fails (lost device,
/// failed dispatch, incomplete result), said on stderr. Both compute the same model.
pub struct WithFallback {
    pub primary: Box<dyn Backend>,
    pub fallback: Box<dyn Backend>,
    failed: std::sync::atomic::AtomicBool,
}

impl WithFallback {
    pub fn new(primary: Box<dyn Backend>, fallback: Box<dyn Backend>) -> Self {
        Self {
            primary,
            fallback,
            failed: Default::default(),
        }
    }
}

impl Backend for WithFallback {
    fn describe(&self) -> String {
        format!(
            "{} (falls back to {})",
            self.primary.describe(),
            self.fallback.describe()
        )
    }

    fn preferred_batch(&self) -> usize {
        self.primary.preferred_batch()
    }

    fn run(
        &self,
        campaign: &Campaign,
        batch: &[Realisation],
        progress: &(dyn Fn(u64) + Sync),
    ) -> anyhow::Result<Vec<Outcome>> {
        use std::sync::atomic::Ordering;
        if !self.failed.load(Ordering::Relaxed) {
            match self.primary.run(campaign, batch, progress) {
                Ok(o) => return Ok(o),
                Err(e) => {
                    eprintln!(
                        "dpmc: GPU batch failed ({e:#}); continuing on {}",
                        self.fallback.describe()
                    );
                    self.failed.store(true, Ordering::Relaxed);
                }
            }
        }
        self.fallback.run(campaign, batch, progress)
    }
}

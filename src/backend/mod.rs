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
    /// Outcomes of `batch`, in the same order; `progress(n)` is called as realisations finish.
    fn run(
        &self,
        campaign: &Campaign,
        batch: &[Realisation],
        progress: &(dyn Fn(u64) + Sync),
    ) -> anyhow::Result<Vec<Outcome>>;
}

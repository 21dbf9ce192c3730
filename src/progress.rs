//! The one way library code reports what it is doing: a [`Progress`] it is given (the command
//! line shows a bar or lines; a program may ignore it with [`Silent`]). Library code never
//! prints.

use std::path::PathBuf;

/// Told what long work does, as it does it. Every method has a do-nothing default.
pub trait Progress: Sync {
    /// A line of news: a study's round, a diagnosis stage.
    fn message(&self, _msg: &str) {}
    /// Counted work is about to start.
    fn planned(&self, _plan: &Plan) {}
    /// `n` more units of the planned work are finished.
    fn advanced(&self, _n: u64) {}
    /// The planned work is finished and written.
    fn finished(&self, _done: &Done) {}
}

/// A progress that ignores everything.
pub struct Silent;
impl Progress for Silent {}

/// Counted work about to start (a run or a shard of one).
#[derive(Clone, Debug)]
pub struct Plan {
    pub name: String,
    pub cases: usize,
    pub seeds: u32,
    /// Realisations this work holds, and how many of them are already finished.
    pub realisations: usize,
    pub resumed: usize,
    pub backend: String,
    /// `I/N` when the work is one shard.
    pub shard: Option<String>,
}

/// Counted work finished.
#[derive(Clone, Debug)]
pub struct Done {
    pub out: PathBuf,
    pub computed: usize,
    pub wall_seconds: f64,
    pub realisation_steps_per_second: f64,
    /// Realisations that diverged (kept out of the statistics).
    pub diverged: usize,
}

//! Studies: clients of the Scenario -> Backend -> Outcome path that answer an engineer's
//! question. [`capability`] (DP capability polars), [`sweep`] (gain-tuning sweeps),
//! [`calibrate`] (validate / diagnose / twin against measured data), [`regression`] (compare two
//! runs) and [`bench`] (throughput).

pub mod bench;
pub mod calibrate;
pub mod capability;
pub mod regression;
pub mod sweep;

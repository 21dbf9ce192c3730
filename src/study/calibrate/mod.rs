//! Calibration against measurements: the measured data (`measured`), item-by-item comparison
//! (`compare`, `dpmc validate`), the library of named candidate effects (`crate::scenario::effects`,
//! `dpmc effects`, `--effect`), the missing-effect workflow (`diagnose`, `dpmc diagnose`) and
//! twin data that hide a known effect (`twin`, `dpmc twin`). docs/physics.md section 10.

pub mod benchmark;
pub mod compare;
pub mod damping;
pub mod decay;
pub mod decay_fit;
pub mod diagnose;
pub mod inputs;
pub mod measured;
pub mod memo;
pub mod search;
pub mod twin;
pub mod workflow;

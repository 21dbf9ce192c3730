//! dpmc: Monte Carlo campaigns of dynamically positioned and moored vessels.
//!
//! Data flow: campaign file -> [`campaign`] (parse, validate, resolve to SI at the campaign scale)
//! -> [`matrix`] (realisations in a fixed order) -> [`backend`] (CPU reference or GPU) ->
//! per-realisation [`model::sim::Outcome`]s -> [`stats`] -> [`report`].

pub mod backend;
pub mod bench;
pub mod campaign;
pub mod hydro;
pub mod matrix;
pub mod model;
pub mod report;
pub mod rng;
pub mod runner;
pub mod stats;
pub mod units;

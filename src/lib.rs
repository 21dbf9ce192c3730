//! dpmc: Monte Carlo campaigns of dynamically positioned and moored vessels, as a library.
//!
//! Data flow (ARCHITECTURE.md): campaign file -> [`campaign`] (parse, validate, resolve to SI at
//! the campaign scale) -> [`scenario::Scenario`] (vessels, cases, settings; built, edited or
//! derived in code) -> [`matrix`] (realisations in a fixed order) -> [`backend`] (CPU reference
//! or GPU) -> per-realisation [`outcome::Outcome`]s -> [`summary`] (statistics as data, with
//! exporters) and [`report`] (rows) -> [`run`] (the run store on disk).

pub mod backend;
pub mod bench;
pub mod calibrate;
pub mod campaign;
pub mod capability;
pub mod design_report;
pub mod hydro;
pub mod matrix;
pub mod model;
pub mod outcome;
pub mod plot;
pub mod regression;
pub mod report;
pub mod rng;
pub mod run;
pub mod scenario;
pub mod stats;
pub mod summary;
pub mod sweep;
pub mod units;

//! dpmc: Monte Carlo campaigns of dynamically positioned and moored vessels, as a library.
//!
//! The modules are listed in data-flow order (ARCHITECTURE.md); each imports only those above it:
//! leaves ([`io`], [`progress`], [`units`], [`rng`]) -> [`outcome`] (what one realisation reports) ->
//! [`hydro`] (hydrodynamic databases) -> [`model`] (the physics of one realisation) ->
//! [`scenario`] (what the engine runs, its matrix and the effect library) -> [`campaign`] (the
//! TOML input layer, which resolves to a Scenario) and [`backend`] (CPU reference or GPU) ->
//! [`stats`] (numbers and summaries as data) -> [`report`] (exporters: CSV, JSON, Markdown,
//! plots) -> [`run`] (the run store on disk) -> [`study`] (capability, sweeps, calibration,
//! regression, benchmarks).

pub mod io;
pub mod progress;
pub mod rng;
pub mod units;

pub mod outcome;

pub mod hydro;
pub mod model;

pub mod scenario;

pub mod backend;
pub mod campaign;

pub mod stats;

pub mod report;

pub mod run;

pub mod study;

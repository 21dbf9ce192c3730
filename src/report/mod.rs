//! Exporters of results: `realisations.csv` rows ([`rows`]), the design report `report.md` with
//! its plots ([`design`]) and the plotting layer itself ([`plot`]).

pub mod design;
pub mod plot;
pub mod rows;

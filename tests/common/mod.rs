//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use dpmc::campaign::Campaign;

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn vessel_path() -> PathBuf {
    repo().join("data/vessels/drillship-1to40.toml")
}

/// Write a campaign whose body is `body` (methods, headings, environments...) with the drillship
/// vessel, and load it.
pub fn campaign(dir: &Path, name: &str, body: &str) -> Campaign {
    let text = format!("vessel = {:?}\n{body}", vessel_path().display().to_string());
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    Campaign::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// A model-scale `[campaign]` + `[time]` block.
pub fn header(seeds: u32, dt: f64, duration: f64, warmup: f64) -> String {
    format!(
        "[campaign]\nname = \"test\"\nseed = 7\nseeds = {seeds}\nscale = \"model\"\nlambda = 40.0\ng = 9.808\n\
         [time]\ndt_s = {dt}\nduration_s = {duration}\nwarmup_s = {warmup}\n"
    )
}

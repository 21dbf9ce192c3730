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

/// The steady-offset case: a 0.05 m/s beam current on mooring S2 and on DP, started at the set
/// point; returns the campaign and the expected steady sway force (N): cross-flow drag
/// 0.5 rho T C_D L V^2 plus linear damping D V, from the vessel file's numbers (T 0.3 m, L 5.053 m,
/// C_D 0.65, fresh water).
pub fn steady_current_case(dir: &Path) -> (Campaign, f64) {
    let body = format!(
        "methods = [\"mooring_s2\", \"dp\"]\nheadings_deg = [0.0]\n{}[[environment]]\nname = \"current\"\n\
         current = {{ speed_mps = 0.05, direction_deg = 90.0 }}\n",
        header(1, 0.05, 200.0, 400.0)
    );
    let mut c = campaign(dir, "offset", &body);
    // Start away from the equilibrium so the test checks where the system settles.
    c.settings.initial_offset = Some([0.0; 3]);
    let (rho, t, cd, l, v) = (1000.0, 0.3, 0.65, 5.053, 0.05);
    let f = -(0.5 * rho * t * cd * l * v * v + c.vessel.linear_damping[1] * v); // pushes to port
    (c, f)
}

/// Mooring S2 sway stiffness (Table 11) and DP sway P gain (Table 12), N/m.
pub const SWAY_STIFFNESS: [f64; 2] = [619.0, 151.4];

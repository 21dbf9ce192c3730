//! Study plans: the parameters of the studies a campaign may carry beyond its realisations,
//! as plain data. The campaign layer reads them from its TOML (`[capability]`) and checks them
//! at load; the studies take them with a Scenario, so a study can be planned in code as a
//! Scenario is built in code.

use serde::{Deserialize, Serialize};

/// One row of a capability environment table, full scale: wind (m/s, 10 m), Hs (m), Tp (s),
/// current (m/s).
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct EnvironmentRow {
    pub number: u32,
    pub wind_mps: f64,
    pub hs_m: f64,
    pub tp_s: f64,
    pub current_mps: f64,
}

/// DNV-ST-0111 (2021) DP capability numbers 1-11 (wind, Hs, Tp, current; full scale).
pub fn dnv_table() -> Vec<EnvironmentRow> {
    const T: [(f64, f64, f64, f64); 11] = [
        (1.5, 0.1, 3.5, 0.25),
        (3.4, 0.4, 4.5, 0.5),
        (5.4, 0.8, 5.5, 0.75),
        (7.9, 1.3, 6.5, 0.75),
        (10.7, 2.1, 7.5, 0.75),
        (13.8, 3.1, 8.5, 0.75),
        (17.1, 4.2, 9.0, 0.75),
        (20.7, 5.7, 10.0, 0.75),
        (24.4, 7.4, 10.5, 0.75),
        (28.4, 9.5, 11.5, 0.75),
        (32.6, 12.1, 12.0, 0.75),
    ];
    T.iter()
        .enumerate()
        .map(|(i, &(w, h, t, c))| EnvironmentRow {
            number: i as u32 + 1,
            wind_mps: w,
            hs_m: h,
            tp_s: t,
            current_mps: c,
        })
        .collect()
}

/// The `[capability]` table of a campaign.
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CapabilitySpec {
    /// Heading step (deg); headings 0, step, ... below 360.
    #[serde(default = "d_step")]
    pub heading_step_deg: f64,
    /// Largest excursion of the measurement point allowed, full scale (m).
    #[serde(default = "d_offset")]
    pub max_offset_fs_m: f64,
    /// Largest |heading| allowed (deg).
    #[serde(default = "d_heading")]
    pub max_heading_deg: f64,
    /// Required probability of holding over a record.
    #[serde(default = "d_probability")]
    pub probability: f64,
    /// Seeds at the first look, the step by which they are added, and the most per decision.
    #[serde(default = "d_seeds")]
    pub seeds: u32,
    #[serde(default = "d_seeds")]
    pub seeds_step: u32,
    #[serde(default = "d_max_seeds")]
    pub max_seeds: u32,
    /// No longer used: the static reference is the environment's expected mean load, computed
    /// without records (kept so that campaign files that set it still load).
    #[serde(default = "d_static_seeds")]
    pub static_seeds: u32,
    /// Run every single-thruster failure as well as the intact vessel.
    #[serde(default = "d_true")]
    pub single_failures: bool,
    /// Run each single failure also as a transient: the intact vessel past its warm-up, the
    /// thruster lost at a time drawn per realisation in the first `transient_window_fs_s` of
    /// the record, then a whole record after it.
    #[serde(default = "d_true")]
    pub transients: bool,
    /// Run the loss of each of the vessel's redundancy groups (`[[redundancy_group]]` in the
    /// vessel file: every thruster a switchboard feeds), steady; none without groups.
    #[serde(default = "d_true")]
    pub group_failures: bool,
    /// The window of failure times, full scale (s); the transient's record is this much longer.
    #[serde(default = "d_window")]
    pub transient_window_fs_s: f64,
    /// From the failure to the DP's reallocation without the thruster, full scale (s).
    #[serde(default)]
    pub failure_detection_fs_s: f64,
    /// NPD gusts on the wind (DNV-ST-0111 Level 3 asks for wind dynamics).
    #[serde(default = "d_true")]
    pub gusts: bool,
    /// The environment table, full scale (default: DNV-ST-0111's numbers 1-11).
    #[serde(default)]
    pub table: Vec<EnvironmentRow>,
}

fn d_step() -> f64 {
    10.0
}
fn d_offset() -> f64 {
    5.0
}
fn d_heading() -> f64 {
    3.0
}
fn d_probability() -> f64 {
    0.9
}
fn d_seeds() -> u32 {
    10
}
fn d_max_seeds() -> u32 {
    40
}
fn d_static_seeds() -> u32 {
    2
}
fn d_true() -> bool {
    true
}
fn d_window() -> f64 {
    600.0
}

impl Default for CapabilitySpec {
    fn default() -> Self {
        toml::from_str("").expect("every key has a default")
    }
}

impl CapabilitySpec {
    /// The headings of the study: 0, step, ... below 360 (deg).
    pub fn headings(&self) -> Vec<f64> {
        let n = (360.0 / self.heading_step_deg).round().max(1.0) as usize;
        (0..n).map(|i| i as f64 * self.heading_step_deg).collect()
    }

    /// The environment table: the campaign's own, or DNV-ST-0111's numbers 1-11.
    pub fn rows(&self) -> Vec<EnvironmentRow> {
        if self.table.is_empty() {
            dnv_table()
        } else {
            self.table.clone()
        }
    }

    /// A value the study cannot use: (key in `[capability]`, what is wrong, the fix).
    pub fn validate(&self) -> Result<(), (&'static str, String, &'static str)> {
        if !(self.heading_step_deg > 0.0 && self.heading_step_deg <= 180.0) {
            return Err((
                "heading_step_deg",
                format!("{} is not in (0, 180]", self.heading_step_deg),
                "e.g. 10",
            ));
        }
        if !(self.probability > 0.0 && self.probability < 1.0) {
            return Err((
                "probability",
                format!("{} is not in (0, 1)", self.probability),
                "e.g. 0.9",
            ));
        }
        if !(self.transient_window_fs_s > 0.0 && self.transient_window_fs_s.is_finite()) {
            return Err((
                "transient_window_fs_s",
                format!("{} is not a positive time", self.transient_window_fs_s),
                "e.g. 600 (s, full scale)",
            ));
        }
        if !(self.failure_detection_fs_s >= 0.0 && self.failure_detection_fs_s.is_finite()) {
            return Err((
                "failure_detection_fs_s",
                format!("{} is not a time >= 0", self.failure_detection_fs_s),
                "e.g. 0 (an immediate trip signal) or 2 (s, full scale)",
            ));
        }
        if self.seeds == 0 || self.max_seeds < self.seeds || self.seeds_step == 0 {
            return Err((
                "seeds",
                format!(
                    "seeds {}, seeds_step {}, max_seeds {}",
                    self.seeds, self.seeds_step, self.max_seeds
                ),
                "give seeds >= 1, seeds_step >= 1 and max_seeds >= seeds",
            ));
        }
        Ok(())
    }
}

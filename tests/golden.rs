//! The golden test: the SHA-256 of the outcome table of a small fixed campaign
//! (`tests/data/golden.toml`) on the CPU reference path. It pins every result: a refactor must
//! leave it unchanged, and an intentional physics change updates `GOLDEN_SHA256` in the same
//! commit, with the reason in the history below (like rapier's determinism hashes).
//!
//! History:
//! - 2d7b3da7...: initial value, taken before the "engine as a library" refactor (commit after
//!   9234810); unchanged by that refactor.
//! - 6206635e...: WAMIT `.1` PER = -1 is the zero-frequency limit (it was read as infinite
//!   frequency): the vessel and observer get A(0), 27% more sway and 22% more yaw inertia.
//! - eb050366...: the sea and gusts on the record's own frequency grid (every grid frequency in
//!   the band, synthesised by inverse FFT) instead of 60 random-frequency components and 16
//!   log-spaced gust components; the golden campaign now uses the default sea and `gusts = true`.
//! - d8c3d359...: round-off-level changes for speed: `wrap` returns an in-range angle unchanged
//!   (as the GPU does), a thruster within one step of its commanded azimuth arrives exactly and
//!   uses the allocated force's direction instead of sin/cos, wind speed by sqrt instead of hypot.
//! - 61614878...: azimuth slews reduce thrust by max(0, cos(remaining error)) (the new default
//!   `slew_policy`), and an exact 180 deg reversal turns outboard and then alternates instead of
//!   always the same way. (The calm-water observer fallback fix does not touch this campaign.)
//! - 3f1fbcea...: the shipped drillship vessel file is calibrated against the paper's mooring
//!   data (docs/diagnosis-paper.md): drift loads x [0.51, 0.91, 1.0] (new `hydro.drift_scale`)
//!   and LF damping time constants 13.0 s instead of the 23.7 s ESTIMATE (reverted below). (The inflow loss, the
//!   sandwich intervals and QAICc added since do not touch this campaign.)
//! - cae95c45...: the linear LF damping acts on the velocity over ground, not on the velocity
//!   relative to the water: on the relative velocity it added D U_c to the mean current load
//!   (about ten times the drag's at 0.75 m/s full scale); this campaign has a 0.02 m/s current.
//! - d2bbd2b9...: the LF damping back to the 23.7 s ESTIMATE: with the stricter support rule
//!   (an effect whose interval holds its no-effect value is not named) the paper diagnosis no
//!   longer supports lf_damping; the drift factors stay.
//! - ff295cf9...: the observer's LF noise is set by the wave-filtering rule (the widest LF band
//!   that passes at most 10% of wave-frequency motion at the peak; 0.18 m s^-1.5 at 1:40 instead
//!   of the 0.002 ESTIMATE, whose velocity estimate lagged 63-81 deg at the controller's natural
//!   frequency and cancelled the D action), the bias noise ESTIMATE 30x (a calm-water step then
//!   returns as with the ideal observer), and the stationary Kalman gain by the doubling
//!   algorithm (the plain recursion stopped before the slow bias mode converged).
//! - 272163ae...: damping counted once: the linear LF damping is the part the cross-flow drag
//!   does not give (docs/physics.md section 4), 23.7 / 33.7 / 44.2 s at 1:40 instead of 23.7 s
//!   on every axis, where the drag added 24-30% to sway and 39-47% to yaw damping in beam seas.
//! - ec5a7f48...: the shipped vessel on the drillship's own hull (Capytaine, from Table 3:
//!   `data/hydro/drillship.nc`, docs/hydrodynamics.md) instead of the stand-in FPSO database, and
//!   no drift factor (`hydro.drift_scale` neutral; the FPSO and its factors stay as
//!   `data/vessels/drillship-1to40-fpso.toml`).
//! - cfa5acf7...: Blendermann's cross-force denominator takes the longitudinal coefficient on
//!   the lateral-area basis, CDl = CDl_AF A_F / A_L (MSS `blendermann94.m`), on the CPU, the lanes
//!   engine and the shader: oblique wind loads were 1.7% low at 45 deg; this campaign's beam wind
//!   is oblique only by the vessel's yaw and the gusts, so its bits move and little else.

mod common;

use sha2::{Digest, Sha256};
use std::process::Command;

/// The columns the hash covers, by name: the index, seed and labels, and every per-realisation
/// statistic that existed when the hash was taken. Columns added later do not change it; a column
/// listed here that disappears fails the test.
const GOLDEN_COLUMNS: &[&str] = &[
    "index",
    "seed",
    "method",
    "wave_heading_deg",
    "environment",
    "wind",
    "gain_set",
    "mean_fx_n",
    "mean_fy_n",
    "mean_mz_nm",
    "sd_fx_n",
    "sd_fy_n",
    "sd_mz_nm",
    "mean_fx_delivered_n",
    "mean_fy_delivered_n",
    "mean_mz_delivered_nm",
    "max_force_n",
    "mean_x_m",
    "mean_y_m",
    "sd_x_m",
    "sd_y_m",
    "sd_position_m",
    "radius_max_m",
    "sd_heading_deg",
    "max_heading_deg",
    "max_thrust_utilisation",
    "hs_components_m",
    "hs_record_m",
    "mean_force_n",
    "radius_max_fs_m",
    "mean_force_fs_kn",
];

const GOLDEN_SHA256: &str = "cfa5acf7dec5b0b21146999bfe981dc9aeb74bb744ba4ece458c44531c3f7777";

/// SHA-256 of the golden columns of a realisations.csv, one line per row, fields joined by commas.
fn table_hash(csv_text: &str) -> String {
    let mut rdr = csv::Reader::from_reader(csv_text.as_bytes());
    let header = rdr.headers().unwrap().clone();
    let idx: Vec<usize> = GOLDEN_COLUMNS
        .iter()
        .map(|c| {
            header
                .iter()
                .position(|h| h == *c)
                .unwrap_or_else(|| panic!("realisations.csv lacks column {c}"))
        })
        .collect();
    let mut h = Sha256::new();
    let mut rows = 0;
    for rec in rdr.records() {
        let rec = rec.unwrap();
        let line: Vec<&str> = idx.iter().map(|&i| &rec[i]).collect();
        h.update(line.join(",").as_bytes());
        h.update(b"\n");
        rows += 1;
    }
    assert_eq!(
        rows,
        3 * 2 * 2 * 2,
        "golden campaign: 3 methods x 2 headings x 2 environments x 2 seeds"
    );
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

#[test]
fn golden_outcome_table_is_unchanged() {
    let out = tempfile::tempdir().unwrap();
    let campaign = common::repo().join("tests/data/golden.toml");
    let status = Command::new(env!("CARGO_BIN_EXE_dpmc"))
        .args(["run", campaign.to_str().unwrap(), "--out", out.path().to_str().unwrap()])
        .args(["--backend", "cpu", "--cpu-engine", "reference", "--threads", "2"])
        .output()
        .unwrap();
    assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stderr));
    let text = std::fs::read_to_string(out.path().join("realisations.csv")).unwrap();
    let hash = table_hash(&text);
    assert_eq!(
        hash, GOLDEN_SHA256,
        "the CPU outcome table of tests/data/golden.toml changed; if the physics change is intended, \
         update GOLDEN_SHA256 and say why in tests/golden.rs"
    );
}

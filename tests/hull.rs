//! The drillship's own hulls (`data/hydro/drillship.nc`, and the second, rounded entrances and
//! bow flare, `data/hydro/drillship-rounded-flare.nc`; `tools/capytaine/drillship.py`) against
//! the paper's particulars and decay tests, read the way dpmc reads them (no Python needed):
//! displacement (Table 3), the free roll period it was set to and the free pitch period it was
//! not (Table 25, `data/drillship-1to40/decay.csv`), and drift that is physical (astern in head
//! seas, along the waves abeam, below total reflection off the hull's length and beam).

mod common;

use std::f64::consts::PI;

use dpmc::hydro::capytaine;
use dpmc::hydro::WamitDatabase;

/// Both parametric hulls' datasets.
const HULLS: [&str; 2] = ["data/hydro/drillship.nc", "data/hydro/drillship-rounded-flare.nc"];

fn hull(file: &str) -> (WamitDatabase, netcdf_reader::NcFile) {
    let path = common::repo().join(file);
    let db = capytaine::load(&path, None).unwrap_or_else(|e| panic!("{e}"));
    let nc = netcdf_reader::NcFile::from_vec(std::fs::read(&path).unwrap()).unwrap();
    (db, nc)
}

/// Diagonal `dof` (0-based, the dataset's dof order is Surge..Yaw) of a 6x6 dataset matrix.
fn diagonal(nc: &netcdf_reader::NcFile, name: &str, dof: usize) -> f64 {
    let dofs = nc.read_variable_as_strings("influenced_dof").unwrap();
    assert_eq!(dofs, ["Surge", "Sway", "Heave", "Roll", "Pitch", "Yaw"]);
    nc.read_variable_as_f64(name).unwrap()[[dof, dof]]
}

/// Free decay period (s, full scale) from Table 25.
fn decay_period(mode: &str) -> f64 {
    let text = std::fs::read_to_string(common::repo().join("data/drillship-1to40/decay.csv")).unwrap();
    text.lines()
        .find(|l| l.starts_with(&format!("T25,free,{mode},")))
        .and_then(|l| l.split(',').nth(4))
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no free {mode} row in decay.csv"))
}

/// Natural period (s) of mode `dof`: T = 2 pi sqrt((M + A(w)) / C), iterated on A(w).
fn natural_period(db: &WamitDatabase, nc: &netcdf_reader::NcFile, dof: usize) -> f64 {
    let rho = nc.read_variable_as_f64("rho").unwrap().iter().copied().next().unwrap();
    let (m, c) = (
        diagonal(nc, "inertia_matrix", dof),
        diagonal(nc, "hydrostatic_stiffness", dof),
    );
    let r = &db.radiation;
    let added = |t: f64| {
        let k = r.periods.partition_point(|&p| p < t).clamp(1, r.periods.len() - 1);
        let f = ((t - r.periods[k - 1]) / (r.periods[k] - r.periods[k - 1])).clamp(0.0, 1.0);
        rho * ((1.0 - f) * r.added_mass[k - 1][dof][dof] + f * r.added_mass[k][dof][dof])
    };
    let mut t = 2.0 * PI * (m / c).sqrt();
    for _ in 0..50 {
        t = 2.0 * PI * ((m + added(t)) / c).sqrt();
    }
    t
}

#[test]
fn the_hull_displaces_the_drillships_mass() {
    // The first hull meets the displacement exactly; the second within 0.2% (its bilge radius
    // is at the fit's lower bound, drillship.py).
    for (file, tolerance) in HULLS.into_iter().zip([1e-3, 2e-3]) {
        let (_, nc) = hull(file);
        let mass = diagonal(&nc, "inertia_matrix", 0);
        assert!(
            (mass / 99_843e3 - 1.0).abs() < tolerance,
            "{file}: displaced mass {mass} kg vs Table 3's 99,843 t"
        );
    }
}

#[test]
fn roll_and_pitch_periods_are_the_decay_tests() {
    for file in HULLS {
        roll_and_pitch_periods_of(file);
    }
}

fn roll_and_pitch_periods_of(file: &str) {
    let (db, nc) = hull(file);
    let roll = natural_period(&db, &nc, 3);
    let pitch = natural_period(&db, &nc, 4);
    // Roll was set through k_xx (drillship.py), so it must be met closely; pitch is a prediction
    // from Table 24's k_yy and the hull's own added mass and waterplane.
    let (want_roll, want_pitch) = (decay_period("roll"), decay_period("pitch"));
    assert!(
        (roll / want_roll - 1.0).abs() < 0.02,
        "{file}: roll {roll:.2} s vs {want_roll} s"
    );
    assert!(
        (pitch / want_pitch - 1.0).abs() < 0.10,
        "{file}: pitch {pitch:.2} s vs {want_pitch} s"
    );
}

#[test]
fn the_drift_is_physical() {
    for file in HULLS {
        drift_is_physical(file);
    }
}

fn drift_is_physical(file: &str) {
    let (db, _) = hull(file);
    let h = |deg: f64| db.drift.headings.iter().position(|&b| (b - deg).abs() < 1e-6).unwrap();
    let (length, beam) = (202.0, 45.0);
    let largest = db
        .drift
        .values
        .iter()
        .flatten()
        .map(|v| v[1][0].abs())
        .fold(0.0, f64::max);
    for (p, period) in db.drift.periods.iter().enumerate() {
        let (head, beam_sea) = (db.drift.values[p][h(180.0)][0][0], db.drift.values[p][h(90.0)][1][0]);
        // Non-dimensional by rho g A^2 (ULEN 1 m); total reflection gives half the width met.
        assert!(
            head <= 1e-3 * largest && head >= -0.5 * beam * 1.05,
            "{file}: period {period:.2} s: head-sea surge {head}"
        );
        assert!(
            beam_sea >= -1e-3 * largest && beam_sea <= 0.5 * length * 1.05,
            "{file}: period {period:.2} s: beam-sea sway {beam_sea}"
        );
    }
}

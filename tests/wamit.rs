//! The WAMIT reader against spot values of the MSS FPSO files (data/wamit/mss-fpso).

mod common;

use dpmc::hydro::{Hydro, WamitDatabase};

fn db() -> WamitDatabase {
    WamitDatabase::load(&common::repo().join("data/wamit/mss-fpso"), None).unwrap()
}

#[test]
fn spot_values_of_the_shared_files() {
    let d = db();
    assert_eq!(d.stem, "fpso");
    // fpso.1: "-0.100000E+01 1 1 7.748953E+03" (PER = -1: zero frequency),
    // "0.000000E+00 2 2 2.072164E+04" (PER = 0: infinite frequency),
    // "0.949000E+01 2 2 3.987750E+04 6.643759E+04".
    assert_eq!(d.radiation.added_mass_zero.unwrap()[0][0], 7.748953e3);
    assert_eq!(d.radiation.added_mass_infinite.unwrap()[1][1], 2.072164e4);
    let k = d.radiation.periods.iter().position(|p| *p == 9.49).unwrap();
    assert_eq!(d.radiation.added_mass[k][1][1], 3.987750e4);
    assert_eq!(d.radiation.damping[k][1][1], 6.643759e4);
    assert_eq!(d.radiation.periods.len(), 58);
    // fpso.4: "0.105000E+01 0.000000E+00 1 2.906400E-05 -1.387638E+02 -2.185608E-05 -1.915797E-05".
    assert_eq!(d.raos.values[0][0][0], [-2.185608e-5, -1.915797e-5]);
    assert_eq!(d.raos.headings.len(), 19);
    // fpso.9 at 10.44 s, BETA 0: surge 1.778474E+01; BETA 10: yaw -4.523018E+02.
    let p = d.drift.periods.iter().position(|x| *x == 10.44).unwrap();
    assert_eq!(d.drift.values[p][0][0][0], 1.778474e1);
    assert_eq!(d.drift.values[p][1][5][0], -4.523018e2);
    // fpso.3 first row: Re 1.071893E+01.
    assert_eq!(d.excitation.as_ref().unwrap().values[0][0][0][0], 1.071893e1);
    // fpso.hst: C33 = 8.316730E+03.
    assert_eq!(d.hydrostatics.unwrap()[2][2], 8.316730e3);
}

/// The two limits are where the frequency-dependent rows converge: the longest period (163.9 s)
/// toward zero frequency, the shortest (1.05 s) toward infinite frequency, in sway and yaw.
#[test]
fn added_mass_limits_match_the_long_and_short_period_rows() {
    let d = db();
    let r = &d.radiation;
    let (zero, inf) = (r.added_mass_zero.unwrap(), r.added_mass_infinite.unwrap());
    let longest = r
        .periods
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .unwrap()
        .0;
    let shortest = r
        .periods
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .unwrap()
        .0;
    for m in [1, 5] {
        let (lo, hi) = (r.added_mass[longest][m][m], r.added_mass[shortest][m][m]);
        assert!(
            (lo / zero[m][m] - 1.0).abs() < 0.02,
            "mode {m}: {lo} vs A(0) {}",
            zero[m][m]
        );
        assert!(
            (hi / inf[m][m] - 1.0).abs() < 0.05,
            "mode {m}: {hi} vs A(inf) {}",
            inf[m][m]
        );
        assert!(
            zero[m][m] > 1.2 * inf[m][m],
            "mode {m}: A(0) is the larger in sway and yaw"
        );
    }
}

/// Dimensional values at the database's own scale (s = 1), in body axes: head-sea surge drift at
/// 10.44 s is rho g L Fbar (pushing aft); the zero-frequency (PER = -1) surge added mass is rho Abar.
#[test]
fn dimensionalisation_and_axes() {
    let h = Hydro::new(db(), 200.0, 200.0, 1.0, 1025.0, 9.81, [0.0; 3]);
    let a = h.added_mass_3dof(dpmc::hydro::AddedMassLimit::ZeroFrequency).unwrap();
    assert!((a[0][0] - 1025.0 * 7.748953e3).abs() < 1e-6);
    // Head seas (theta = 0, BETA = 180): mean drift pushes aft.
    let w = 2.0 * std::f64::consts::PI / 10.44;
    let f_head = h.drift_coefficient(w, 0.0);
    assert!(f_head[0] < 0.0);
    // Following seas (theta = 180 deg, BETA = 0) reproduce the file's +17.78 rho g.
    let f_follow = h.drift_coefficient(w, std::f64::consts::PI);
    assert!((f_follow[0] - 1025.0 * 9.81 * 1.778474e1).abs() < 1e-6 * f_follow[0].abs());
    // Beam seas from starboard push to port (body y < 0), and from port to starboard.
    let w9 = 2.0 * std::f64::consts::PI / 9.49;
    assert!(h.drift_coefficient(w9, std::f64::consts::FRAC_PI_2)[1] < 0.0);
    let stbd = h.drift_coefficient(w9, std::f64::consts::FRAC_PI_2)[1];
    let port = h.drift_coefficient(w9, -std::f64::consts::FRAC_PI_2)[1];
    assert!((stbd + port).abs() < 1e-9 * stbd.abs());
    // Froude: at 1:40 (s = 1/40) database periods are T / sqrt(s).
    let hm = Hydro::new(db(), 200.0, 5.0, 1.0, 1000.0, 9.81, [0.0; 3]);
    assert!((hm.target_omega(10.44) - 2.0 * std::f64::consts::PI / (10.44 / 40f64.sqrt())).abs() < 1e-9);
}

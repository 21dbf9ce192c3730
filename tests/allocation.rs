//! Thrust allocation on the drillship's six azimuth thrusters.

mod common;

use dpmc::model::allocation::{Allocation, Allocator, KeepOut};
use dpmc::model::thrusters::wrap;
use dpmc::rng::{draw, uniform_open, Stream};

fn thrusters() -> Vec<dpmc::model::thrusters::Thruster> {
    let body = format!(
        "methods = [\"dp\"]\nheadings_deg = [0.0]\n{}[[environment]]\nname = \"calm\"\n",
        common::header(1, 0.05, 1.0, 0.0)
    );
    common::campaign(&body).scenario.vessels[0].thrusters.clone()
}

/// Net force of an allocation computed from its thrusts and azimuths.
fn net(th: &[dpmc::model::thrusters::Thruster], a: &Allocation) -> [f64; 3] {
    let mut f = [0.0; 3];
    for (t, (&thr, &az)) in th.iter().zip(a.thrust.iter().zip(&a.azimuth)) {
        let (fx, fy) = (thr * az.cos(), thr * az.sin());
        f[0] += fx;
        f[1] += fy;
        f[2] += t.x * fy - t.y * fx;
    }
    f
}

#[test]
fn unsaturated_demands_are_met_exactly() {
    let th = thrusters();
    let alloc = Allocator::new(&th, vec![]);
    let mut a = Allocation::default();
    for tau in [[10.0, 0.0, 0.0], [0.0, -30.0, 0.0], [3.0, 5.0, 4.0], [-8.0, 12.0, -6.0]] {
        alloc.allocate(tau, &[0.0; 6], &mut a);
        let f = net(&th, &a);
        for k in 0..3 {
            assert!((f[k] - tau[k]).abs() < 1e-9, "{tau:?} -> {f:?}");
        }
    }
}

#[test]
fn caps_and_keepout_zones_are_never_violated() {
    let th = thrusters();
    let groups = vec![vec![0, 1, 2], vec![3, 4, 5]];
    let zones = KeepOut::for_groups(&th, &groups, 15f64.to_radians());
    assert_eq!(zones.len(), 12);
    let alloc = Allocator::new(&th, zones.clone());
    let mut a = Allocation::default();
    let mut met = 0;
    for i in 0..5000u32 {
        let r = draw(99, 0, Stream::WaveComponents, i);
        let scale = [60.0, 150.0, 120.0];
        let tau: [f64; 3] = std::array::from_fn(|k| (2.0 * uniform_open(r[k]) - 1.0) * scale[k]);
        alloc.allocate(tau, &[0.0; 6], &mut a);
        for (j, t) in th.iter().enumerate() {
            assert!(
                a.thrust[j] <= t.max_thrust * (1.0 + 1e-12),
                "cap violated: {}",
                a.thrust[j]
            );
            if a.thrust[j] > 0.0 {
                for z in zones.iter().filter(|z| z.thruster == j) {
                    let off = wrap(a.azimuth[j] - z.centre).abs();
                    assert!(
                        off >= z.half_width - 1e-6,
                        "thruster {j} at {:.2} deg inside zone centred {:.2}",
                        a.azimuth[j].to_degrees(),
                        z.centre.to_degrees()
                    );
                }
            }
        }
        // With redistribution, most moderate demands are still met exactly.
        let f = net(&th, &a);
        if (0..3).all(|k| (f[k] - tau[k]).abs() < 1e-6) {
            met += 1;
        }
    }
    assert!(met > 1000, "only {met} of 5000 demands met exactly");
}

/// The bow thruster 1 may not point its race at 2 or 3: thrust azimuth near bearing + 180 deg.
#[test]
fn keepout_zone_geometry_matches_the_paper() {
    let th = thrusters();
    let zones = KeepOut::for_groups(&th, &[vec![1, 2]], 15f64.to_radians());
    // Thrusters 2 and 3 (indices 1, 2) are athwartship at y = -/+0.33: 2's race must not go to
    // starboard (towards 3), so 2 may not thrust towards port (azimuth -90 deg).
    let z = zones.iter().find(|z| z.thruster == 1).unwrap();
    assert!((z.centre.to_degrees() + 90.0).abs() < 1e-9, "{}", z.centre.to_degrees());
}

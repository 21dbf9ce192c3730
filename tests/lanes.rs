//! The lanes engine (`model::lanes`, the CPU default) against the scalar reference
//! (`model::sim`): every outcome column of every kernel feature within a stated tolerance, and
//! each realisation's result independent of the realisations it is stepped with.
//!
//! Tolerance: the two engines differ only by round-off (Cephes sin/cos/atan2/ln within 2 ulp
//! against libm, and operation order), which a stable closed loop keeps at that size, so means
//! agree to 1e-9 relative. Maxima, SDs and path lengths get 1e-6: a near-tie of a discrete event
//! (a keep-out projection, an exact reversal, the exceedance radius) can resolve the other way.

mod common;

use dpmc::backend::cpu::CpuBackend;
use dpmc::backend::Backend;
use dpmc::outcome::{columns_for, Outcome};
use dpmc::scenario::Scenario;

/// Every kernel feature at once (`common::every_feature`) and the calibration effects' terms, on
/// `vessel`.
fn every_feature(seeds: u32, duration: f64, vessel: &std::path::Path) -> Scenario {
    let c = common::campaign_with_vessel(&common::every_feature(seeds, duration, 80), vessel).scenario;
    common::with_effect_terms(&c)
}

fn run(engine: &CpuBackend, s: &Scenario, batch: &[dpmc::scenario::matrix::Realisation]) -> Vec<Outcome> {
    engine.run(s, batch, &|_| {}).unwrap()
}

/// The largest relative difference of each column over every realisation, and the check.
fn compare(reference: &[Outcome], lanes: &[Outcome], thrusters: usize) -> f64 {
    let mut worst = 0.0f64;
    for (a, b) in reference.iter().zip(lanes) {
        assert_eq!(a.diverged_at_s, b.diverged_at_s);
        for col in columns_for(thrusters) {
            let (x, y) = (col.get(a), col.get(b));
            if x.is_nan() && y.is_nan() {
                continue;
            }
            let loose = col.name.starts_with("sd_")
                || col.name.starts_with("max_")
                || col.name.contains("peak")
                || col.name.contains("travel")
                || col.name.contains("radius")
                || col.name.contains("recovery");
            let rel = if loose { 1e-6 } else { 1e-9 };
            let scale = x.abs().max(y.abs());
            let d = (x - y).abs();
            worst = worst.max(d / scale.max(1e-300));
            assert!(d <= rel * scale + 1e-12, "{}: reference {x} lanes {y}", col.name);
        }
    }
    worst
}

#[test]
fn lanes_match_the_reference_for_every_feature() {
    let dir = tempfile::tempdir().unwrap();
    // The drillship with Blendermann wind coefficients, then with a wind table.
    for vessel in [common::vessel_path(), common::vessel_with_wind_table(dir.path())] {
        let s = every_feature(5, 60.0, &vessel);
        let batch = s.realisations(5).unwrap();
        let reference = run(&CpuBackend::reference(2).unwrap(), &s, &batch);
        let lanes = run(&CpuBackend::new(2).unwrap(), &s, &batch);
        let worst = compare(&reference, &lanes, s.max_thrusters());
        eprintln!(
            "every feature, {} realisations: worst relative difference {worst:.2e}",
            batch.len()
        );
    }
}

/// A realisation's outcome is the same whichever realisations share its lane vector: the batch
/// run whole, in reverse, and one realisation at a time give identical bits.
#[test]
fn a_lane_does_not_depend_on_its_neighbours() {
    let s = every_feature(6, 20.0, &common::vessel_path());
    let batch = s.realisations(6).unwrap();
    let lanes = CpuBackend::new(2).unwrap();
    let whole = run(&lanes, &s, &batch);
    let mut reversed: Vec<_> = batch.iter().rev().cloned().collect();
    let mut back = run(&lanes, &s, &reversed);
    back.reverse();
    reversed.reverse();
    let alone: Vec<Outcome> = batch
        .iter()
        .flat_map(|r| run(&lanes, &s, std::slice::from_ref(r)))
        .collect();
    for ((a, b), c) in whole.iter().zip(&back).zip(&alone) {
        for col in columns_for(s.max_thrusters()) {
            let (x, y, z) = (col.get(a), col.get(b), col.get(c));
            assert!(
                x.to_bits() == y.to_bits() && x.to_bits() == z.to_bits(),
                "{}: {x} {y} {z}",
                col.name
            );
        }
    }
}

/// Every SIMD build of the engine this CPU runs (AVX2+FMA, AVX-512) gives the bits of the
/// portable build (libm's `fma` for its fused multiply-adds) for every case of every feature:
/// the same IEEE operations and one rounding per multiply-add, so results do not depend on the
/// CPU. In CI the AVX2 build must be compared; a CPU without AVX-512 says so and skips that one.
#[test]
fn every_simd_build_gives_the_portable_builds_bits() {
    use dpmc::model::lanes::{self, Build};
    let simd: Vec<Build> = [Build::Avx2, Build::Avx512]
        .into_iter()
        .filter(|b| {
            let on = b.available();
            if !on {
                eprintln!("skipped: this CPU does not run the lanes engine's {} build", b.name());
            }
            on
        })
        .collect();
    if simd.is_empty() {
        assert!(
            std::env::var_os("DPMC_CI").is_none() || !cfg!(target_arch = "x86_64"),
            "DPMC_CI is set but this x86-64 CPU lacks AVX2 or FMA: the SIMD builds cannot be checked"
        );
        eprintln!("skipped: no SIMD build of the lanes engine runs here, so nothing is compared");
        return;
    }
    let s = every_feature(3, 20.0, &common::vessel_path());
    let seeds = [0, 1, 2];
    let mut compared = vec![0; simd.len()];
    for (i, case) in s.cases.iter().enumerate() {
        let (v, c) = (s.vessel_of(i), &case.condition);
        let portable = lanes::simulate_on(Build::Portable, v, c, &s.settings, &seeds);
        for (n, &build) in compared.iter_mut().zip(&simd) {
            let fast = lanes::simulate_on(build, v, c, &s.settings, &seeds);
            for (a, b) in fast.iter().zip(&portable) {
                for col in columns_for(s.max_thrusters()) {
                    let (x, y) = (col.get(a), col.get(b));
                    assert!(
                        x.to_bits() == y.to_bits(),
                        "{} build, {}: {x} {y}",
                        build.name(),
                        col.name
                    );
                    *n += 1;
                }
            }
        }
    }
    for (n, build) in compared.iter().zip(&simd) {
        assert!(*n > 100, "{}: compared {n} values", build.name());
    }
}

/// A diverging case (a mooring a million times too stiff for the step) diverges on both engines
/// within a step of each other (the instability amplifies the engines' round-off, 1e-15 rad of
/// heading, about 1,600-fold a step), and the case beside it agrees as every case does.
#[test]
fn lanes_diverge_where_the_reference_does() {
    let s = common::diverging_case(3).1.scenario;
    let batch = s.realisations(3).unwrap();
    let reference = run(&CpuBackend::reference(1).unwrap(), &s, &batch);
    let lanes = run(&CpuBackend::new(1).unwrap(), &s, &batch);
    for (r, (a, b)) in batch.iter().zip(reference.iter().zip(&lanes)) {
        if r.case == 1 {
            let (ta, tb) = (
                a.diverged_at_s.expect("reference diverges"),
                b.diverged_at_s.expect("lanes diverge"),
            );
            assert!(
                (ta - tb).abs() <= s.settings.dt * 1.001,
                "diverged at {ta} s and {tb} s"
            );
        } else {
            compare(std::slice::from_ref(a), std::slice::from_ref(b), s.max_thrusters());
        }
    }
}

/// Thrusters failing during the record (the capability transient) with every DP feature on,
/// one thruster and a redundancy group's two at once: the lanes stop the thrusters at each
/// lane's own failure step and hand each lane to the reference allocator from its own
/// detection on; every column agrees with the reference. (The group here is thrusters 3 and
/// 6, 0-based 2 and 5; losing 2 and 5 1-based instead leaves a weakly held yaw on this case in
/// which the two engines' last-bit differences grow to 6e-7 relative over the record, where a
/// mishandled thruster would differ at O(1).)
#[test]
fn lanes_match_the_reference_through_a_thruster_failure() {
    let base = common::campaign(&common::every_feature(4, 40.0, 60)).scenario;
    for failed in [&[1][..], &[2, 5]] {
        let c = dpmc::study::capability::fail_together_during_record(&base, failed, 20.0, 0.5);
        assert!(c.has_failure());
        eprintln!("failed thrusters {failed:?}");
        let batch = c.realisations(4).unwrap();
        let reference = run(&CpuBackend::reference(2).unwrap(), &c, &batch);
        let lanes = run(&CpuBackend::new(2).unwrap(), &c, &batch);
        let times: std::collections::BTreeSet<u64> = lanes.iter().map(|o| (o.failure_time_s * 1e3) as u64).collect();
        assert!(
            times.len() > 2,
            "failure times differ between the lanes of a vector: {times:?}"
        );
        assert!(lanes.iter().any(|o| o.radius_max_after_failure > 0.0));
        compare(&reference, &lanes, c.max_thrusters());
    }
}

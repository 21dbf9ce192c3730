//! The GPU path: shaders validate (no GPU needed), the parameter layout matches the WGSL, and on a
//! real adapter (lavapipe in CI) Philox streams are bit-identical and every kernel feature agrees
//! with the CPU reference.
//!
//! Without an adapter these tests fail where `DPMC_CI` is set (CI installs lavapipe) and
//! elsewhere print why they were skipped.

mod common;

use dpmc::backend::cpu::CpuBackend;
use dpmc::backend::gpu::layout;
use dpmc::backend::gpu::layout::{GpuCondition, GpuGlobals, GpuState};
use dpmc::backend::gpu::{self, GpuContext};
use dpmc::backend::Backend;
use dpmc::outcome::{columns_for, Outcome, Quantity};

fn module(src: &str) -> naga::Module {
    let m = naga::front::wgsl::parse_str(src).unwrap_or_else(|e| panic!("{}", e.emit_to_string(src)));
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
        .validate(&m)
        .unwrap_or_else(|e| panic!("{e:?}"));
    m
}

#[test]
fn every_shader_validates() {
    module(&gpu::sim_source());
    module(&gpu::philox_test_source());
    module(gpu::signals::FFT_WGSL);
}

/// fft.wgsl's parameter struct matches `signals::FftParams`.
#[test]
fn fft_parameter_layout_matches_wgsl() {
    let m = module(gpu::signals::FFT_WGSL);
    let (_, t) = m
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some("FftParams"))
        .expect("FftParams in fft.wgsl");
    let naga::TypeInner::Struct { members, span } = &t.inner else {
        panic!()
    };
    assert_eq!(*span as usize, std::mem::size_of::<gpu::signals::FftParams>());
    let names: Vec<String> = members.iter().map(|mm| mm.name.clone().unwrap()).collect();
    assert_eq!(
        names,
        [
            "n_fft",
            "log2n",
            "stage",
            "n_realisations",
            "total_steps",
            "n_wave",
            "n_gust",
            "log2n1"
        ]
    );
    use gpu::signals::FftParams as F;
    let offsets = [
        std::mem::offset_of!(F, n_fft),
        std::mem::offset_of!(F, log2n),
        std::mem::offset_of!(F, stage),
        std::mem::offset_of!(F, n_realisations),
        std::mem::offset_of!(F, total_steps),
        std::mem::offset_of!(F, n_wave),
        std::mem::offset_of!(F, n_gust),
        std::mem::offset_of!(F, log2n1),
    ];
    assert_eq!(members.iter().map(|mm| mm.offset as usize).collect::<Vec<_>>(), offsets);
}

/// Each Rust struct has the WGSL struct's size, and every field the WGSL member's offset.
#[test]
fn parameter_layout_matches_wgsl() {
    let m = module(&gpu::sim_source());
    let find = |name: &str| {
        m.types
            .iter()
            .find_map(|(_, t)| match (&t.name, &t.inner) {
                (Some(n), naga::TypeInner::Struct { members, span }) if n == name => Some((
                    members
                        .iter()
                        .map(|mm| (mm.name.clone().unwrap(), mm.offset as usize))
                        .collect::<Vec<_>>(),
                    *span as usize,
                )),
                _ => None,
            })
            .unwrap_or_else(|| panic!("no struct {name} in sim.wgsl"))
    };
    macro_rules! check {
        ($ty:ty, $name:literal, [$($field:ident),*]) => {{
            let (members, span) = find($name);
            assert_eq!(span, std::mem::size_of::<$ty>(), "{} size", $name);
            let rust: Vec<(String, usize)> = vec![$((stringify!($field).to_string(), std::mem::offset_of!($ty, $field))),*];
            assert_eq!(members, rust, "{} fields", $name);
        }};
    }
    check!(
        GpuGlobals,
        "Globals",
        [
            steps_per_dispatch,
            total_steps,
            warm_steps,
            n_realisations,
            dt,
            exceedance_radius2,
            pad0,
            pad1
        ]
    );
    check!(
        GpuCondition,
        "Condition",
        [
            m_inv,
            added,
            body,
            damping,
            wind_geom,
            wind_cd,
            wind,
            current,
            drag,
            holding,
            stiffness,
            gain_d,
            gain_i,
            integral_bound,
            obs_phi,
            obs_gamma,
            obs_gain,
            thrusters,
            zones,
            losses,
            pairs,
            wind_table,
            air,
            sensor
        ]
    );
    check!(
        layout::Sensor,
        "Sensor",
        [heading_offset, delay_steps, ideal_observer, pad2]
    );
    check!(layout::Body, "Body", [mass, inertia_z, mp_x, mp_y]);
    check!(
        layout::WindGeometry,
        "WindGeometry",
        [frontal_area, lateral_area, length_overall, lateral_centroid]
    );
    check!(
        layout::WindDrag,
        "WindDrag",
        [cd_transverse, cd_longitudinal_bow, cd_longitudinal_stern, delta]
    );
    check!(layout::WindCase, "WindCase", [speed, direction, present, table_entries]);
    check!(layout::CurrentCase, "CurrentCase", [speed, direction, present, pad]);
    check!(
        layout::HullDrag,
        "HullDrag",
        [
            rho,
            viscosity,
            length,
            draft,
            wetted_surface,
            form_factor,
            cross_flow_cd,
            pad
        ]
    );
    check!(
        layout::HoldingCase,
        "HoldingCase",
        [dp, wind_feedforward, thrusters, slew_reduce]
    );
    check!(
        layout::ThrusterParams,
        "ThrusterParams",
        [
            x,
            y,
            bollard_k,
            max_thrust,
            rpm_time_constant,
            azimuth_rate,
            zones,
            pairs,
            diameter,
            pad0,
            pad1,
            pad2
        ]
    );
    check!(layout::Zone, "Zone", [centre, half_width, pad0, pad1]);
    check!(layout::Pair, "Pair", [upstream, bearing, axial_factor, pad]);
    check!(
        layout::Losses,
        "Losses",
        [uniform_efficiency, hull_efficiency, interaction, inflow_kt_slope]
    );
    check!(layout::Air, "Air", [rho, pad0, pad1, pad2]);
    check!(
        GpuState,
        "State",
        [
            eta,
            nu,
            obs,
            integral,
            rps,
            azimuth,
            acc,
            shift,
            maxima,
            thruster_utilisation,
            thruster_peak,
            rest,
            counters,
            flags,
            drift_damping,
            delay
        ]
    );
}

/// Each shader binds its `BINDINGS[i]` at group 0, binding i, and nothing else.
#[test]
fn bind_group_slots_match_their_names() {
    check_bindings(&gpu::sim_source(), &layout::BINDINGS);
    check_bindings(gpu::signals::FFT_WGSL, &gpu::signals::BINDINGS);
}

fn check_bindings(src: &str, names: &[&str]) {
    let m = module(src);
    let mut bound: Vec<(u32, String)> = m
        .global_variables
        .iter()
        .filter_map(|(_, v)| {
            v.binding
                .as_ref()
                .map(|b| (b.group, b.binding, v.name.clone().unwrap()))
        })
        .map(|(group, binding, name)| {
            assert_eq!(group, 0, "{name} is not in group 0");
            (binding, name)
        })
        .collect();
    bound.sort();
    let expected: Vec<(u32, String)> = names
        .iter()
        .enumerate()
        .map(|(i, n)| (i as u32, n.to_string()))
        .collect();
    assert_eq!(bound, expected);
}

/// The WGSL accumulator and maximum slot constants (Q_*, M_*) equal `outcome::slot`.
#[test]
fn accumulator_slots_match_their_names() {
    let m = module(&gpu::sim_source());
    for (name, value) in dpmc::outcome::slot::WGSL_NAMES {
        let (_, c) = m
            .constants
            .iter()
            .find(|(_, c)| c.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("sim.wgsl has no constant {name}"));
        let lit = match &m.global_expressions[c.init] {
            naga::Expression::Literal(naga::Literal::U32(v)) => *v as usize,
            other => panic!("{name}: not a u32 literal: {other:?}"),
        };
        assert_eq!(lit, value, "{name}");
    }
}

/// A device, or None with a clear message (a failure under CI, where lavapipe is installed).
fn context() -> Option<GpuContext> {
    common::gpu_context()
}

#[test]
fn philox_streams_are_bit_identical() {
    let Some(ctx) = context() else { return };
    let mut keys = Vec::new();
    for i in 0..4096u32 {
        let c = [i.wrapping_mul(2_654_435_761), i % 7, i / 3, u32::MAX - i];
        let k = [i.wrapping_mul(40_503), 0xdead_beef ^ i];
        keys.push((c, k));
    }
    let gpu_words = gpu::philox_on_gpu(&ctx, &keys).unwrap();
    for ((c, k), g) in keys.iter().zip(&gpu_words) {
        assert_eq!(*g, dpmc::rng::philox4x32_10(*c, *k), "counter {c:?} key {k:?}");
    }
}

/// Relative-plus-absolute agreement of one statistic.
fn close(name: &str, cpu: f64, gpu: f64, rel: f64, abs: f64) {
    assert!(
        (cpu - gpu).abs() <= rel * cpu.abs() + abs,
        "{name}: cpu {cpu} gpu {gpu}"
    );
}

/// Every column of the outcome table, with a tolerance by quantity (f32 on the GPU against f64
/// on the CPU; maxima and standard deviations are more sensitive than means).
fn compare(c: &Outcome, g: &Outcome, thrusters: usize, scale_force: f64, scale_pos: f64) {
    let mut n = 0;
    for col in columns_for(thrusters) {
        let (a, b) = (col.get(c), col.get(g));
        let sd_or_max = col.name.starts_with("sd_") || col.name.starts_with("max_") || col.name.contains("peak");
        let (rel, abs) = match col.quantity {
            Quantity::Force if sd_or_max => (5e-3, 2e-3 * scale_force),
            Quantity::Force => (1e-3, 1e-4 * scale_force),
            Quantity::Position if sd_or_max => (5e-3, 1e-3 * scale_pos),
            Quantity::Position => (1e-3, 1e-3 * scale_pos),
            // A path length: a near-tie of the keep-out projection that f32 resolves the other
            // way adds or removes a whole slew (seen: 1.4% over a 120 s record, every other
            // column within 1e-4).
            Quantity::Angle if col.name == "azimuth_travel_deg" => (2e-2, 1.0),
            Quantity::Angle => (1e-2, 1e-3),
            Quantity::Fraction if col.name == "time_outside_radius" => (0.0, 2e-3),
            Quantity::Fraction => (5e-3, 1e-4),
            Quantity::Power => (2e-3, 1e-3),
            Quantity::Wave => (1e-3, 1e-5),
            // The failure time is the host's; the recovery time ends at a step's end, so one step
            // of the radius criterion resolved the other way by f32 moves it by dt.
            Quantity::Time => (1e-3, 0.051),
        };
        close(&col.name, a, b, rel, abs);
        n += 1;
    }
    assert!(n >= 28 + 2 * thrusters.min(1));
}

/// Every kernel feature at once (`common::every_feature`), 2 seeds.
fn every_feature(duration: f64, components: usize) -> String {
    common::every_feature(2, duration, components)
}

#[test]
fn gpu_matches_cpu_for_every_feature() {
    let Some(ctx) = context() else { return };
    let dir = tempfile::tempdir().unwrap();
    let table = common::vessel_with_wind_table(dir.path());
    // The drillship with Blendermann wind coefficients, then with a wind table.
    for vessel in [common::vessel_path(), table] {
        let c = common::campaign_with_vessel(&every_feature(120.0, 80), &vessel).scenario;
        // The calibration effects' kernel terms as well: heading-sensor bias, delay, inflow loss.
        let c = common::with_effect_terms(&c);
        let batch = c.realisations(2).unwrap();
        let cpu = CpuBackend::new(2).unwrap().run(&c, &batch, &|_| {}).unwrap();
        let (gpu, _) = ctx.run_timed(&c, &batch).unwrap();
        for (i, (a, b)) in cpu.iter().zip(&gpu).enumerate() {
            eprintln!("{:?}\n cpu {a:?}\n gpu {b:?}", c.cases[batch[i].case].labels);
            compare(a, b, c.max_thrusters(), 30.0, 0.5);
        }
    }
}

/// Both FFT paths of fft.wgsl: the four-step transform in workgroup memory (the default: two
/// passes for the every-feature record's 4,096 bins, 64 x 64) and the radix-2 Stockham stages
/// (one pass per stage, kept for grids above TILE^2 bins and forced here by a tile of 1) agree
/// with the CPU on every column, and with each other more closely than with the f64 reference.
#[test]
fn gpu_fft_paths_agree_with_the_cpu_and_each_other() {
    let Some(mut ctx) = context() else { return };
    assert_eq!(gpu::signals::four_step_split(4096, gpu::signals::TILE), Some(6));
    assert_eq!(gpu::signals::four_step_split(65_536, gpu::signals::TILE), Some(8));
    assert_eq!(gpu::signals::four_step_split(1 << 21, gpu::signals::TILE), None);
    assert_eq!(gpu::signals::four_step_split(4096, 1), None);
    let c = common::campaign(&every_feature(120.0, 80)).scenario;
    let batch = c.realisations(2).unwrap();
    let cpu = CpuBackend::new(2).unwrap().run(&c, &batch, &|_| {}).unwrap();
    let mut by_path = Vec::new();
    for tile in [gpu::signals::TILE, 1] {
        ctx.fft_tile = tile;
        let (gpu, _) = ctx.run_timed(&c, &batch).unwrap();
        for (a, b) in cpu.iter().zip(&gpu) {
            compare(a, b, c.max_thrusters(), 30.0, 0.5);
        }
        by_path.push(gpu);
    }
    for (a, b) in by_path[0].iter().zip(&by_path[1]) {
        close("mean_force_y", a.mean_force[1], b.mean_force[1], 1e-4, 1e-4);
        close("sd_position", a.sd_position, b.sd_position, 1e-4, 1e-6);
        close("hs_record", a.hs_record, b.hs_record, 1e-4, 1e-7);
    }
}

/// DP tuned from targets (`[tuning.tuned]`) with integral action held at its anti-windup bound:
/// a 0.6 m/s beam current (about 180 N of drag) against 120 N of thrust, so the integral starts
/// clamped and stays there while the vessel is pushed off.
#[test]
fn gpu_matches_cpu_with_the_integral_at_its_anti_windup_bound() {
    let Some(ctx) = context() else { return };
    let body = format!(
        "methods = [\"dp\"]\nheadings_deg = [90.0]\ngain_sets = [\"tuned\"]\n{}\
         [waves]\nhs_m = 0.092\ntp_s = 1.534\ncomponents = 40\n\
         [[environment]]\nname = \"overload\"\ncurrent = {{ speed_mps = 0.6, direction_deg = 90.0 }}\n",
        common::header(2, 0.05, 20.0, 2.0)
    );
    let c = common::campaign(&body).scenario;
    let dpmc::model::Holding::Dp(dp) = &c.cases[0].condition.holding else {
        panic!()
    };
    assert!(
        dp.gains.i[1] > 0.0 && dp.integral_limit[1] < 150.0,
        "{:?}",
        dp.integral_limit
    );
    let batch = c.realisations(2).unwrap();
    let cpu = CpuBackend::new(2).unwrap().run(&c, &batch, &|_| {}).unwrap();
    let (gpu, _) = ctx.run_timed(&c, &batch).unwrap();
    for (a, b) in cpu.iter().zip(&gpu) {
        assert!(
            a.mean_force[1].abs() > 100.0,
            "the demand is at the thrusters' capacity: {a:?}"
        );
        compare(a, b, c.max_thrusters(), 30.0, 0.5);
    }
}

/// Thrusters failing during the record (the capability transient) with every DP feature on,
/// one thruster and then a redundancy group's two at once (the kernel's failure mask): keep-out
/// zones and interaction pairs still name the lost thrusters, the allocator leaves them out
/// after the detection delay, and the failure time is drawn per realisation.
#[test]
fn gpu_matches_cpu_through_a_thruster_failure() {
    let Some(ctx) = context() else { return };
    let base = common::campaign(&every_feature(60.0, 60)).scenario;
    for failed in [&[1][..], &[1, 4]] {
        gpu_matches_cpu_through(&ctx, &base, failed);
    }
}

fn gpu_matches_cpu_through(ctx: &GpuContext, base: &dpmc::scenario::Scenario, failed: &[usize]) {
    let c = dpmc::study::capability::fail_together_during_record(base, failed, 20.0, 0.5);
    assert!(c.has_failure());
    let batch = c.realisations(2).unwrap();
    let cpu = CpuBackend::new(2).unwrap().run(&c, &batch, &|_| {}).unwrap();
    let (gpu, _) = ctx.run_timed(&c, &batch).unwrap();
    let dp_rows = batch.iter().filter(|r| c.cases[r.case].labels.method == "dp").count();
    let times: std::collections::BTreeSet<u64> = cpu.iter().map(|o| (o.failure_time_s * 1e3) as u64).collect();
    assert!(times.len() > 2, "the failure time is drawn per realisation: {times:?}");
    for (i, (a, b)) in cpu.iter().zip(&gpu).enumerate() {
        if c.cases[batch[i].case].labels.method == "dp" {
            assert!(
                a.failure_time_s >= 5.0 && a.failure_time_s <= 25.0 && a.radius_max_after_failure > 0.0,
                "{a:?}"
            );
        }
        compare(a, b, c.max_thrusters(), 30.0, 0.5);
    }
    assert!(dp_rows >= 4);
}

/// A full 3-hour model-scale record (34,152 + warm-up steps): a truncated loop or a drifting
/// phase cannot pass. Long-crested, so the kernel's factored wave layout is the one tested here
/// (the every-feature test, with spreading, tests the per-realisation layout).
#[test]
fn gpu_matches_cpu_over_a_full_length_record() {
    let Some(ctx) = context() else { return };
    let body = format!(
        "methods = [\"dp\", \"mooring_s2\"]\nheadings_deg = [90.0]\n{}[waves]\nhs_m = 0.092\ntp_s = 1.534\ncomponents = 100\n\
         [[environment]]\nname = \"beam\"\nwind = {{ speed_mps = 1.79, direction_deg = 90.0 }}\n",
        common::header(2, 0.05, 1707.6, 20.0)
    );
    let c = common::campaign(&body).scenario;
    let batch = c.realisations(2).unwrap();
    let cpu = CpuBackend::new(2).unwrap().run(&c, &batch, &|_| {}).unwrap();
    let (gpu, _) = ctx.run_timed(&c, &batch).unwrap();
    for (a, b) in cpu.iter().zip(&gpu) {
        compare(a, b, c.max_thrusters(), 30.0, 0.5);
    }
}

/// One GPU batch holding cases of two vessels (the second with a different mass, damping and
/// air density) agrees with the CPU case by case.
#[test]
fn gpu_batch_with_cases_of_two_vessels_matches_cpu() {
    let Some(ctx) = context() else { return };
    let base = common::campaign(&every_feature(40.0, 40)).scenario;
    let other = base.map_vessels("variant", 1.0, |v| {
        v.mass *= 1.2;
        v.rho_air = 1.3;
        for d in &mut v.linear_damping {
            *d *= 1.5;
        }
    });
    let both = base.merged_with(&other);
    let batch = both.realisations(1).unwrap();
    let cpu = CpuBackend::new(2).unwrap().run(&both, &batch, &|_| {}).unwrap();
    let (gpu, _) = ctx.run_timed(&both, &batch).unwrap();
    let half = batch.len() / 2;
    assert_ne!(cpu[0], cpu[half], "the two vessels differ");
    for (a, b) in cpu.iter().zip(&gpu) {
        compare(a, b, both.max_thrusters(), 30.0, 0.5);
    }
}

/// GPU faults (issue 7), injected at chosen dispatch attempts: a transient failure is retried on
/// the GPU; a repeated one falls back to the CPU under `--backend auto` and stops the run with its
/// finished batches kept under `--backend gpu`; the manifest records what happened.
#[test]
fn gpu_faults_are_retried_fall_back_or_stop_with_the_work_kept() {
    use common::run;
    use dpmc::backend::gpu::GpuBackend;
    use dpmc::backend::WithFallback;
    use dpmc::progress::Silent;
    use dpmc::run::RunOptions;
    if context().is_none() {
        return;
    }
    let body = format!(
        "methods = [\"dp\", \"mooring_s2\"]\nheadings_deg = [90.0]\n{}[waves]\nhs_m = 0.092\ntp_s = 1.534\ncomponents = 40\n\
         [[environment]]\nname = \"beam\"\nwind = {{ speed_mps = 1.79, direction_deg = 90.0 }}\n",
        common::header(8, 0.05, 30.0, 5.0)
    );
    let c = common::campaign(&body);
    let batch = c.scenario.realisations(8).unwrap();
    let cpu_rows = CpuBackend::new(2).unwrap().run(&c.scenario, &batch, &|_| {}).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let opts = |name: &str| RunOptions {
        max_batch: Some(4),
        ..RunOptions::new(dir.path().join(name))
    };
    let rows = |name: &str| -> Vec<Outcome> {
        let text = std::fs::read_to_string(dir.path().join(name).join("realisations.csv")).unwrap();
        dpmc::run::store::rows_of_csv(&text, &batch)
            .unwrap()
            .into_iter()
            .map(|(_, o)| o)
            .collect()
    };
    let manifest = |name: &str| std::fs::read_to_string(dir.path().join(name).join("manifest.toml")).unwrap();

    // Transient: attempt 2 fails, its retry (attempt 3) succeeds; every row is a GPU row.
    let gpu = GpuBackend::with_failures(context().unwrap(), vec![2]);
    run(&c, &gpu, &opts("transient"), &Silent).unwrap();
    for (a, b) in cpu_rows.iter().zip(rows("transient")) {
        compare(a, &b, c.scenario.max_thrusters(), 30.0, 0.5);
    }
    let m = manifest("transient");
    assert!(
        m.contains("injected failure of dispatch 2") && m.contains("retried on the GPU: ok"),
        "{m}"
    );

    // Repeated, --backend auto: the batch and the rest run on the CPU, bit-identical to it there.
    let auto = WithFallback::new(
        Box::new(GpuBackend::with_failures(context().unwrap(), vec![2, 3])),
        Box::new(CpuBackend::new(2).unwrap()),
        Box::new(|_| {}),
    );
    run(&c, &auto, &opts("fallback"), &Silent).unwrap();
    let got = rows("fallback");
    assert_eq!(got.len(), 16);
    for (i, (a, b)) in cpu_rows.iter().zip(&got).enumerate() {
        if i < 4 {
            compare(a, b, c.scenario.max_thrusters(), 30.0, 0.5);
        } else {
            assert_eq!(a, b, "row {i} ran on the CPU");
        }
    }
    let m = manifest("fallback");
    assert!(
        m.contains("failed again") && m.contains("the rest of the run on cpu"),
        "{m}"
    );

    // Repeated, --backend gpu: the run stops, keeps the first batch, and resumes to the end.
    let only = GpuBackend::with_failures(context().unwrap(), vec![2, 3]);
    let e = run(&c, &only, &opts("stopped"), &Silent).unwrap_err().to_string();
    assert!(
        e.contains("4 of 16 realisations are finished and kept") && e.contains("rerun"),
        "{e}"
    );
    let healthy = GpuBackend::with_failures(context().unwrap(), vec![]);
    let report = run(&c, &healthy, &opts("stopped"), &Silent).unwrap();
    assert_eq!((report.resumed, report.computed), (4, 12));
    for (a, b) in cpu_rows.iter().zip(rows("stopped")) {
        compare(a, &b, c.scenario.max_thrusters(), 30.0, 0.5);
    }
}

/// A realisation that diverges on the GPU (a mooring far too stiff for the step) comes back
/// non-finite and is kept out of the statistics, as on the CPU.
#[test]
fn a_diverging_realisation_is_detected_on_the_gpu() {
    let Some(ctx) = context() else { return };
    let c = common::diverging_case(2).1.scenario;
    let batch = c.realisations(2).unwrap();
    let (gpu, _) = ctx.run_timed(&c, &batch).unwrap();
    let rows: Vec<_> = batch.iter().copied().zip(gpu).collect();
    let s = dpmc::stats::summary::summarise(&c, &rows);
    assert_eq!(
        s.diverged.iter().map(|d| d.case).collect::<Vec<_>>(),
        vec![1, 1],
        "{:?}",
        s.diverged
    );
    assert_eq!(s.cases.len(), 1);
}

/// The GPU path commits in bounded batches (issue 7: a run of 4,096-realisation batches killed
/// before its first batch ended kept nothing): the first batch is at most 256 realisations and
/// later ones are sized to `commit_seconds` of work.
#[test]
fn gpu_runs_commit_in_bounded_batches() {
    use common::run;
    use dpmc::backend::gpu::GpuBackend;
    use dpmc::progress::Progress;
    use dpmc::run::RunOptions;
    use std::sync::Mutex;
    let Some(ctx) = context() else { return };
    struct Batches(Mutex<Vec<u64>>);
    impl Progress for Batches {
        fn advanced(&self, n: u64) {
            self.0.lock().unwrap().push(n);
        }
    }
    let body = format!(
        "methods = [\"mooring_s2\"]\nheadings_deg = [90.0]\n{}[waves]\nhs_m = 0.092\ntp_s = 1.534\ncomponents = 20\n\
         [[environment]]\nname = \"beam\"\n",
        common::header(300, 0.05, 5.0, 0.0)
    );
    let c = common::campaign(&body);
    let dir = tempfile::tempdir().unwrap();
    let seen = Batches(Mutex::new(Vec::new()));
    let opts = RunOptions {
        commit_seconds: 1e-4,
        ..RunOptions::new(dir.path())
    };
    run(&c, &GpuBackend::with_failures(ctx, vec![]), &opts, &seen).unwrap();
    let b = seen.0.into_inner().unwrap();
    assert_eq!(b.iter().sum::<u64>(), 300);
    assert!(b[0] <= 256 && b.len() >= 2, "batches {b:?}");
}

/// `scripts/gpu-check.sh --reduced` (the hardware check at a size lavapipe runs): bench at three
/// sizes with the timing split into the signals pass and the time loop, the CPU reference in the
/// same run, both FFTs at the middle size, and the drillship campaign on the GPU, in a report.
#[test]
fn the_gpu_check_script_runs_reduced() {
    let Some(_ctx) = context() else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = std::process::Command::new("bash")
        .arg(common::repo().join("scripts/gpu-check.sh"))
        .arg("--reduced")
        .env("DPMC_BIN", env!("CARGO_BIN_EXE_dpmc"))
        .env("OUT", dir.path())
        .output()
        .unwrap();
    let log = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{log}\n{}", String::from_utf8_lossy(&out.stderr));
    let report = std::fs::read_to_string(dir.path().join("gpu-check.md")).unwrap();
    let benches: Vec<&str> = report.lines().filter(|l| l.starts_with("bench backend=gpu")).collect();
    assert_eq!(
        benches.len(),
        5,
        "three sizes, then both FFTs at the middle one: {report}"
    );
    assert!(benches
        .iter()
        .all(|l| l.contains("signals_seconds_median=") && l.contains("loop_seconds_median=")));
    assert!(
        benches[3].contains("fft=four-step") && benches[4].contains("fft=stockham"),
        "{report}"
    );
    assert!(report.contains("baseline (CPU, lanes engine, same run)"), "{report}");
    assert!(
        report.contains("realisations in") && report.contains("1 seeds"),
        "{report}"
    );
}

//! A user's DP controller in the loop through dpmc's C ABI (`include/dpmc_controller.h`,
//! docs/controller.md). The example controllers (C, built here by `cc`; Rust, a `cdylib` built
//! here by `cargo`) re-implement the built-in PD(+I) law, so on the reference engine they must
//! give the built-in's outcomes bit for bit, through every kernel feature and a thruster
//! failure; a controller parameter must reach the controller, a sweep and a capability study
//! must run it, thruster commands must drive the thrusters, and a bad library or configuration
//! must be refused with the key, the file and the fix.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use dpmc::backend::cpu::CpuBackend;
use dpmc::backend::Backend;
use dpmc::campaign::Campaign;
use dpmc::model::{failure_mask, Holding, ThrusterFailure};

/// Where the example libraries are built (under target/, out of the source tree).
fn build_dir() -> PathBuf {
    common::repo().join("target/controller-examples")
}

fn library_name(stem: &str) -> String {
    format!("{}{stem}{}", std::env::consts::DLL_PREFIX, std::env::consts::DLL_SUFFIX)
}

/// Compile the C source `source` into a shared library `stem` with `cc`.
fn compile_c(stem: &str, source: &Path) -> PathBuf {
    let dir = build_dir().join("c");
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join(library_name(stem));
    let result = Command::new("cc")
        .args(["-O2", "-ffp-contract=off", "-Wall", "-shared", "-fPIC", "-I"])
        .arg(common::repo().join("include"))
        .arg("-o")
        .arg(&out)
        .arg(source)
        .output()
        .unwrap_or_else(|e| panic!("cannot run `cc` (a C compiler is needed: apt-get install gcc): {e}"));
    assert!(
        result.status.success(),
        "cc {}: {}",
        source.display(),
        String::from_utf8_lossy(&result.stderr)
    );
    out
}

/// The C example controller (examples/controllers/pd.c), built once per test process.
fn c_library() -> PathBuf {
    static LIB: OnceLock<PathBuf> = OnceLock::new();
    LIB.get_or_init(|| compile_c("pd_controller", &common::repo().join("examples/controllers/pd.c")))
        .clone()
}

/// The Rust example controller (examples/controllers/rust-pd, a cdylib), built once.
fn rust_library() -> PathBuf {
    static LIB: OnceLock<PathBuf> = OnceLock::new();
    LIB.get_or_init(|| {
        let target = build_dir().join("rust");
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let result = Command::new(cargo)
            .args(["build", "--release", "--offline", "--manifest-path"])
            .arg(common::repo().join("examples/controllers/rust-pd/Cargo.toml"))
            .arg("--target-dir")
            .arg(&target)
            .output()
            .unwrap();
        assert!(
            result.status.success(),
            "cargo build of examples/controllers/rust-pd: {}",
            String::from_utf8_lossy(&result.stderr)
        );
        target.join("release").join(library_name("dpmc_rust_pd"))
    })
    .clone()
}

/// A C controller from `source` (written to a file named `stem`.c), built into a library.
fn c_from_text(stem: &str, source: &str) -> PathBuf {
    let dir = build_dir().join("c");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join(format!("{stem}.c"));
    std::fs::write(&file, source).unwrap();
    compile_c(stem, &file)
}

/// Every kernel feature (keep-out, the three losses, wind feedforward, integral action, a
/// spread sea with drift damping, gusts, current), with `[dp] controller` set to `controller`
/// (a TOML inline table) where given, and `extra` appended.
fn every_feature(controller: Option<&str>, extra: &str) -> String {
    let body = common::every_feature(3, 40.0, 40) + extra;
    match controller {
        Some(c) => body.replacen("[dp]\n", &format!("[dp]\ncontroller = {c}\n"), 1),
        None => body,
    }
}

fn library_table(lib: &Path) -> String {
    format!("{{ library = {:?} }}", lib.display().to_string())
}

/// Every case's DP loses thrusters 2 and 5 (0-based 1 and 4) at a drawn time in 10-20 s and
/// detects it 1 s later.
fn with_failure(mut c: Campaign) -> Campaign {
    for case in &mut c.scenario.cases {
        if let Holding::Dp(d) = &mut case.condition.holding {
            d.failure = Some(ThrusterFailure {
                thrusters: failure_mask(&[1, 4]),
                window: [10.0, 20.0],
                detection_delay: 1.0,
                observe: 20.0,
            });
        }
    }
    c
}

/// The outcomes of every realisation (3 seeds a case), each as its Debug text: equal texts
/// are equal bits (Rust prints the shortest string that reads back to the same f64).
fn outcomes(c: &Campaign, backend: &dyn Backend) -> Vec<String> {
    let batch = c.scenario.realisations(3).unwrap();
    let out = backend.run(&c.scenario, &batch, &|_| {}).unwrap();
    out.iter().map(|o| format!("{o:?}")).collect()
}

#[test]
fn the_example_controllers_equal_the_built_in_bit_for_bit() {
    let reference = CpuBackend::reference(2).unwrap();
    let built_in = common::campaign(&every_feature(None, ""));
    let want = outcomes(&built_in, &reference);
    let want_failed = outcomes(&with_failure(built_in), &reference);
    for lib in [c_library(), rust_library()] {
        let c = common::campaign(&every_feature(Some(&library_table(&lib)), ""));
        assert!(c.scenario.has_external_controller());
        let got = outcomes(&c, &reference);
        assert_eq!(got.len(), want.len());
        for (i, (g, w)) in got.iter().zip(&want).enumerate() {
            assert_eq!(g, w, "{}: realisation {i}", lib.display());
        }
        // The lanes engine hands a user's controller to the reference: the same bits.
        assert_eq!(
            outcomes(&c, &CpuBackend::new(2).unwrap()),
            want,
            "{} on the lanes engine",
            lib.display()
        );
        // Through the loss of two thrusters, reallocated after the detection delay.
        assert_eq!(
            outcomes(&with_failure(c), &reference),
            want_failed,
            "{} with a failure",
            lib.display()
        );
    }
    // The failure changes the outcomes (the comparison above is not of two intact runs).
    assert_ne!(want, want_failed);
}

#[test]
fn a_gain_set_parameter_reaches_the_controller() {
    // p_scale = 2 doubles the controller's P gains: the built-in with doubled P gains, bit for
    // bit (doubling is exact in binary).
    let scaled = every_feature(
        Some(&library_table(&c_library())),
        "[gains.pid.controller]\np_scale = 2.0\n",
    );
    let doubled = every_feature(None, "").replace(
        "[gains.pid]\np_surge_n_per_m = 150.0\nd_surge_ns_per_m = 427.2\np_sway_n_per_m = 151.4\nd_sway_ns_per_m = 980.6\n\
         p_yaw_nm_per_deg = 13.6\n",
        "[gains.pid]\np_surge_n_per_m = 300.0\nd_surge_ns_per_m = 427.2\np_sway_n_per_m = 302.8\nd_sway_ns_per_m = 980.6\n\
         p_yaw_nm_per_deg = 27.2\n",
    );
    assert!(doubled.contains("302.8"), "the gain set was rewritten");
    let reference = CpuBackend::reference(2).unwrap();
    let (got, want) = (
        outcomes(&common::campaign(&scaled), &reference),
        outcomes(&common::campaign(&doubled), &reference),
    );
    assert_eq!(got, want);
    let plain = outcomes(&common::campaign(&every_feature(None, "")), &reference);
    assert_ne!(got, plain, "the parameter changes the pid cases");
}

#[test]
fn a_sweep_runs_the_controller_over_its_parameter() {
    let body = every_feature(
        Some(&library_table(&c_library())),
        "[gains.pid.controller]\np_scale = 1.0\n[sweep]\nbase_gain_set = \"pid\"\n\
         [[sweep.param]]\nname = \"controller.p_scale\"\nmin = 0.25\nmax = 1.0\nsteps = 2\n",
    )
    .replace(
        "methods = [\"dp\", \"mooring_s1\", \"mooring_s2\"]",
        "methods = [\"dp\"]",
    );
    let c = common::campaign(&body);
    let out = tempfile::tempdir().unwrap();
    common::run(
        &c,
        &CpuBackend::new(2).unwrap(),
        &dpmc::run::RunOptions::new(out.path().to_path_buf()),
        &dpmc::progress::Silent,
    )
    .unwrap();
    let mut r = csv::Reader::from_path(out.path().join("sweep.csv")).unwrap();
    let h = r.headers().unwrap().clone();
    let col = |n: &str| {
        h.iter()
            .position(|x| x == n)
            .unwrap_or_else(|| panic!("no column {n} in {h:?}"))
    };
    let rows: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
    assert_eq!(rows.len(), 3, "two points and the reference");
    let radius = |i: usize| rows[i][col("radius_p90_worst_m")].parse::<f64>().unwrap();
    assert_eq!(rows[1][col("controller.p_scale")].parse::<f64>().unwrap(), 1.0);
    assert_eq!(&rows[2][0], "pid");
    // The point at p_scale 1 is the reference gain set, and the other point's value reached
    // the controller (what it does there is a_gain_set_parameter_reaches_the_controller's).
    assert_eq!(radius(1), radius(2), "p_scale 1 is the base gain set");
    assert_ne!(radius(0), radius(1), "p_scale 0.25 changes the watch circle");
}

#[test]
fn a_capability_study_runs_the_controller() {
    use dpmc::study::capability::{self, CapabilitySpec, EnvironmentRow};
    let study = |controller: Option<&str>| {
        let head = match controller {
            Some(c) => format!("[dp]\ncontroller = {c}\n"),
            None => String::new(),
        };
        let body = format!(
            "methods = [\"dp\"]\nheadings_deg = [0.0]\n{}{head}[[environment]]\nname = \"x\"\n",
            common::header(1, 0.05, 60.0, 30.0)
        );
        let c = common::campaign(&body);
        let spec = CapabilitySpec {
            heading_step_deg: 90.0,
            max_offset_fs_m: 40.0,
            max_heading_deg: 10.0,
            probability: 0.9,
            seeds: 2,
            seeds_step: 1,
            max_seeds: 2,
            static_seeds: 1,
            single_failures: false,
            transients: false,
            group_failures: true,
            transient_window_fs_s: 600.0,
            failure_detection_fs_s: 0.0,
            gusts: false,
            table: [0.2, 0.38, 0.47, 0.55]
                .iter()
                .enumerate()
                .map(|(i, v)| EnvironmentRow {
                    number: i as u32 + 1,
                    wind_mps: 0.0,
                    hs_m: 0.0,
                    tp_s: 0.0,
                    current_mps: v * 40f64.sqrt(),
                })
                .collect(),
        };
        let plan = common::capability_plan(&c, spec);
        assert_eq!(plan.scenario.has_external_controller(), controller.is_some());
        // The reference engine for both (the lanes engine agrees with it to round-off only).
        let r = capability::run(&plan, &CpuBackend::reference(2).unwrap(), &dpmc::progress::Silent).unwrap();
        format!("{:?}", r.results)
    };
    let built_in = study(None);
    assert_eq!(study(Some(&library_table(&c_library()))), built_in);
    assert_eq!(study(Some(&library_table(&rust_library()))), built_in);
}

#[test]
fn thruster_commands_drive_the_thrusters() {
    // Every thruster commanded abeam at twice its maximum (clamped to it): the demand dpmc
    // records is their force, (0, sum T_max, sum x T_max), at every step (the outcome's
    // stationkeeping force is its negation, as a load cell reads the environment's).
    let lib = c_from_text(
        "abeam",
        "#include \"dpmc_controller.h\"\n#include <stdlib.h>\n\
         uint32_t dpmc_controller_abi_version(void) { return DPMC_CONTROLLER_ABI_VERSION; }\n\
         typedef struct { double max[DPMC_MAX_THRUSTERS]; } st;\n\
         void *dpmc_controller_create(const dpmc_controller_setup *s, char *e, size_t n) {\n\
           (void)e; (void)n; st *x = calloc(1, sizeof *x);\n\
           for (uint32_t i = 0; i < s->n_thrusters; i++) x->max[i] = s->max_thrust[i];\n  return x; }\n\
         int32_t dpmc_controller_step(void *p, const dpmc_controller_input *in, dpmc_controller_output *o) {\n\
           st *x = p; o->thruster_commands = 1;\n\
           for (uint32_t i = 0; i < in->n_thrusters; i++) { o->thrust[i] = 2.0 * x->max[i]; o->azimuth[i] = 1.5707963267948966; }\n\
           return 0; }\n\
         void dpmc_controller_destroy(void *p) { free(p); }\n",
    );
    let body = format!(
        "methods = [\"dp\"]\nheadings_deg = [0.0]\n{}[dp]\ncontroller = {}\n[[environment]]\nname = \"calm\"\n",
        common::header(1, 0.05, 20.0, 5.0),
        library_table(&lib)
    );
    let c = common::campaign(&body);
    let v = &c.scenario.vessels[0];
    let sum_max: f64 = v.thrusters.iter().map(|t| t.max_thrust).sum();
    let sum_moment: f64 = v.thrusters.iter().map(|t| t.x * t.max_thrust).sum();
    let batch = c.scenario.realisations(1).unwrap();
    let o = &CpuBackend::reference(1)
        .unwrap()
        .run(&c.scenario, &batch, &|_| {})
        .unwrap()[0];
    assert!(
        (o.mean_force[1] + sum_max).abs() < 1e-9 * sum_max,
        "{:?} against {sum_max}",
        o.mean_force
    );
    assert!(
        (o.mean_force[2] + sum_moment).abs() < 1e-9 * sum_max,
        "{:?} against {sum_moment}",
        o.mean_force
    );
    assert!(o.mean_force[0].abs() < 1e-9 * sum_max);
    for i in 0..v.thrusters.len() {
        assert!((o.thruster_mean_utilisation[i] - 1.0).abs() < 1e-12, "thruster {i}");
    }
    // The thrusters turn abeam and push: the vessel is pushed to starboard.
    assert!(-o.mean_delivered[1] > 0.5 * sum_max, "{:?}", o.mean_delivered);
    assert!(o.mean_position[1] > 0.0, "{:?}", o.mean_position);
}

/// The campaign error of `body`'s text, as dpmc prints it.
fn refused(body: &str) -> String {
    let text = format!("vessel = {:?}\n{body}", common::vessel_path().display().to_string());
    match Campaign::from_str(&text, &common::repo()) {
        Ok(_) => panic!("accepted:\n{body}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn a_bad_controller_is_refused_with_the_key_and_the_fix() {
    let with = |table: &str, extra: &str| every_feature(Some(table), extra);
    let e = refused(&with("{ library = \"no/such/libcontroller.so\" }", ""));
    assert!(
        e.contains("dp.controller.library") && e.contains("no/such/libcontroller.so"),
        "{e}"
    );
    let old = c_from_text(
        "abi99",
        "#include <stdint.h>\nuint32_t dpmc_controller_abi_version(void) { return 99; }\n",
    );
    let e = refused(&with(&library_table(&old), ""));
    assert!(e.contains("version 99") && e.contains("version 1"), "{e}");
    let partial = c_from_text(
        "partial",
        "#include \"dpmc_controller.h\"\nuint32_t dpmc_controller_abi_version(void) { return DPMC_CONTROLLER_ABI_VERSION; }\n",
    );
    let e = refused(&with(&library_table(&partial), ""));
    assert!(e.contains("dpmc_controller_create"), "{e}");
    let lib = c_library();
    let e = refused(&with(&library_table(&lib), "[gains.pid.controller]\ngain = 1.0\n"));
    assert!(
        e.contains("dp.controller") && e.contains("unknown parameter `gain`"),
        "{e}"
    );
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("pd.conf");
    std::fs::write(&config, "p_scale = -1\n").unwrap();
    let table = format!(
        "{{ library = {:?}, config = {:?} }}",
        lib.display().to_string(),
        config.display().to_string()
    );
    let e = refused(&with(&table, ""));
    assert!(e.contains("refused to start") && e.contains("p_scale"), "{e}");
    let missing = format!(
        "{{ library = {:?}, config = \"no-such.conf\" }}",
        lib.display().to_string()
    );
    assert!(refused(&with(&missing, "")).contains("dp.controller.config"));
    let e = refused(&every_feature(None, "[gains.pid.controller]\np_scale = 2.0\n"));
    assert!(
        e.contains("gains.pid.controller") && e.contains("without a controller"),
        "{e}"
    );
    // The GPU path refuses it, saying why.
    let c = common::campaign(&with(&library_table(&lib), ""));
    let case = &c.scenario.cases[0];
    let why = dpmc::backend::gpu::layout::unsupported(&c.scenario.vessels[0], &case.condition, c.scenario.settings.dt)
        .expect("refused on the GPU");
    assert!(why.contains("CPU only") && why.contains("--backend cpu"), "{why}");
}

#[test]
fn the_library_is_an_input_of_the_fingerprint() {
    let lib = c_library();
    let c = common::campaign(&every_feature(Some(&library_table(&lib)), ""));
    let name = format!("data:{}", lib.file_name().unwrap().to_string_lossy());
    let texts = c.sources().texts;
    let hash = texts.iter().find(|(n, _)| *n == name).map(|(_, h)| h.clone());
    let hash = hash.unwrap_or_else(|| panic!("no {name} in {:?}", texts.iter().map(|t| &t.0).collect::<Vec<_>>()));
    assert!(hash.contains("fnv1a64"), "{hash}");
}

#[test]
fn the_abi_layouts_are_the_c_compilers() {
    use dpmc::model::controller::{ControllerInput, ControllerOutput};
    use std::mem::{offset_of, size_of};
    let (setup_size, setup) = dpmc::campaign::controller::setup_layout();
    let mut c =
        String::from("#include <stdio.h>\n#include <stddef.h>\n#include \"dpmc_controller.h\"\nint main(void) {\n");
    c += "printf(\"setup %zu\\n\", sizeof(dpmc_controller_setup));\n";
    for (f, _) in &setup {
        c += &format!("printf(\"setup.{f} %zu\\n\", offsetof(dpmc_controller_setup, {f}));\n");
    }
    c += "printf(\"input %zu\\ninput.azimuth %zu\\ninput.lost_thrusters %zu\\ninput.n_thrusters %zu\\n\", \
          sizeof(dpmc_controller_input), offsetof(dpmc_controller_input, azimuth), \
          offsetof(dpmc_controller_input, lost_thrusters), offsetof(dpmc_controller_input, n_thrusters));\n";
    c += "printf(\"output %zu\\noutput.thruster_commands %zu\\noutput.azimuth %zu\\n\", \
          sizeof(dpmc_controller_output), offsetof(dpmc_controller_output, thruster_commands), \
          offsetof(dpmc_controller_output, azimuth));\nreturn 0; }\n";
    let dir = build_dir().join("c");
    std::fs::create_dir_all(&dir).unwrap();
    let (src, exe) = (dir.join("layout.c"), dir.join("layout"));
    std::fs::write(&src, c).unwrap();
    let built = Command::new("cc")
        .arg("-I")
        .arg(common::repo().join("include"))
        .arg("-o")
        .arg(&exe)
        .arg(&src)
        .output()
        .unwrap();
    assert!(built.status.success(), "{}", String::from_utf8_lossy(&built.stderr));
    let printed = String::from_utf8(Command::new(&exe).output().unwrap().stdout).unwrap();
    let mut want = format!("setup {setup_size}\n");
    for (f, o) in &setup {
        want += &format!("setup.{f} {o}\n");
    }
    want += &format!(
        "input {}\ninput.azimuth {}\ninput.lost_thrusters {}\ninput.n_thrusters {}\n",
        size_of::<ControllerInput>(),
        offset_of!(ControllerInput, azimuth),
        offset_of!(ControllerInput, lost_thrusters),
        offset_of!(ControllerInput, n_thrusters)
    );
    want += &format!(
        "output {}\noutput.thruster_commands {}\noutput.azimuth {}\n",
        size_of::<ControllerOutput>(),
        offset_of!(ControllerOutput, thruster_commands),
        offset_of!(ControllerOutput, azimuth)
    );
    assert_eq!(printed, want);
}

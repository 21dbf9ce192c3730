//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use dpmc::campaign::Campaign;
use dpmc::scenario::Scenario;

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn vessel_path() -> PathBuf {
    repo().join("data/vessels/drillship-1to40.toml")
}

/// The drillship on the stand-in MSS FPSO WAMIT database (with its calibrated drift factors).
pub fn fpso_vessel_path() -> PathBuf {
    repo().join("data/vessels/drillship-1to40-fpso.toml")
}

/// A campaign whose body is `body` (methods, headings, environments...) with the drillship
/// vessel, resolved from text (no file is written).
pub fn campaign(body: &str) -> Campaign {
    campaign_with_vessel(body, &vessel_path())
}

/// As [`campaign`], with another vessel file.
pub fn campaign_with_vessel(body: &str, vessel: &Path) -> Campaign {
    let text = format!("vessel = {:?}\n{body}", vessel.display().to_string());
    Campaign::from_str(&text, &repo()).unwrap_or_else(|e| panic!("{e}"))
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
/// 0.5 rho T C_D L V^2 (the linear LF damping acts on motion over ground, not on the current), from the vessel file's numbers (T 0.3 m, L 5.053 m,
/// C_D 0.65, fresh water).
pub fn steady_current_case() -> (Scenario, f64) {
    let body = format!(
        "methods = [\"mooring_s2\", \"dp\"]\nheadings_deg = [0.0]\n{}[[environment]]\nname = \"current\"\n\
         current = {{ speed_mps = 0.05, direction_deg = 90.0 }}\n",
        header(1, 0.05, 200.0, 400.0)
    );
    let mut c = campaign(&body);
    // Start away from the equilibrium so the test checks where the system settles.
    c.scenario.settings.initial_offset = Some([0.0; 3]);
    let (rho, t, cd, l, v) = (1000.0, 0.3, 0.65, 5.053, 0.05);
    // Cross-flow drag only: the linear LF damping acts on the motion over ground, not the current.
    let f = -(0.5 * rho * t * cd * l * v * v); // pushes to port
    (c.scenario, f)
}

/// Mooring S2 sway stiffness (Table 11) and DP sway P gain (Table 12), N/m.
pub const SWAY_STIFFNESS: [f64; 2] = [619.0, 151.4];

/// The drillship with a wind coefficient table instead of Blendermann's formulas (values shaped
/// like a drillship's: CX from -0.8 ahead to +0.7 astern, CY peaking at -1.0 abeam).
pub fn vessel_with_wind_table(dir: &Path) -> PathBuf {
    let text = vessel_text_anywhere(&vessel_path());
    let table = "\n[wind.table]\nangle_deg = [0, 30, 60, 90, 120, 150, 180]\n\
                 cx = [-0.80, -0.70, -0.35, 0.0, 0.30, 0.60, 0.70]\n\
                 cy = [0.0, -0.55, -0.90, -1.0, -0.88, -0.50, 0.0]\n\
                 cn = [0.0, -0.08, -0.06, 0.0, 0.05, 0.06, 0.0]\n";
    let path = dir.join("vessel-table.toml");
    std::fs::write(&path, text + table).unwrap();
    path
}

/// Run the `dpmc` binary with `args`; panics with its stderr unless it succeeds.
pub fn dpmc_ok(args: &[&str]) -> std::process::Output {
    let out = dpmc().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Run the `dpmc` binary with `args`; panics unless it fails, and returns its stderr.
pub fn dpmc_refused(args: &[&str]) -> String {
    let out = dpmc().args(args).output().unwrap();
    assert!(!out.status.success(), "{args:?} must be refused");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// The `dpmc` binary built for the tests.
pub fn dpmc() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_dpmc"))
}

/// A small, complete campaign file: DP and mooring S1 at 45 and 90 deg in one beam environment
/// (JONSWAP Hs 0.092 m, Tp 1.534 s, 60 components; 1.79 m/s wind with 16 gust components),
/// model scale, dt 0.05 s, 5 s warm-up; named `name`, with `seeds` and a `duration` s record.
pub fn small_campaign_text(name: &str, vessel: &Path, seeds: u32, duration: f64) -> String {
    format!(
        "vessel = {:?}\nmethods = [\"dp\", \"mooring_s1\"]\nheadings_deg = [45.0, 90.0]\n\
         [campaign]\nname = \"{name}\"\nseed = 7\nseeds = {seeds}\nscale = \"model\"\nlambda = 40.0\ng = 9.808\n\
         [time]\ndt_s = 0.05\nduration_s = {duration:?}\nwarmup_s = 5.0\n\
         [waves]\nhs_m = 0.092\ntp_s = 1.534\ncomponents = 60\n\
         [[environment]]\nname = \"beam\"\nwind = {{ label = \"beam\", speed_mps = 1.79, direction_deg = 90.0, gust_components = 16 }}\n",
        vessel.display().to_string()
    )
}

/// The text of a shipped vessel file with its database path made absolute, so the text works
/// from any folder.
pub fn vessel_text_anywhere(vessel: &Path) -> String {
    let text = std::fs::read_to_string(vessel).unwrap();
    let data = repo().join("data").display().to_string();
    text.replace("\"../wamit/", &format!("\"{data}/wamit/"))
        .replace("\"../hydro/", &format!("\"{data}/hydro/"))
}

/// A copy of the drillship on the FPSO WAMIT database (`dir/vessels/drillship.toml`) and its
/// WAMIT folder, so that a test may change a data file.
pub fn vessel_copy(dir: &Path) -> PathBuf {
    let wamit = dir.join("wamit/mss-fpso");
    std::fs::create_dir_all(&wamit).unwrap();
    for e in std::fs::read_dir(repo().join("data/wamit/mss-fpso")).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, wamit.join(p.file_name().unwrap())).unwrap();
    }
    std::fs::create_dir_all(dir.join("vessels")).unwrap();
    let v = dir.join("vessels/drillship.toml");
    std::fs::copy(fpso_vessel_path(), &v).unwrap();
    v
}

/// A campaign run to disk as `dpmc run` runs it: its scenario and sources, with every exporter
/// of a whole run (the sweep tables included).
pub fn run(
    c: &Campaign,
    backend: &dyn dpmc::backend::Backend,
    opts: &dpmc::run::RunOptions,
    progress: &dyn dpmc::progress::Progress,
) -> Result<dpmc::run::RunReport, dpmc::run::RunError> {
    let opts = with_run_exporters(opts);
    dpmc::run::run(&c.scenario, &c.sources(), backend, &opts, progress)
}

/// [`run`] to a target precision (`run --target-ci`).
pub fn run_to_target(
    c: &Campaign,
    backend: &dyn dpmc::backend::Backend,
    opts: &dpmc::run::RunOptions,
    target: &dpmc::run::Target,
    cap: u32,
    progress: &dyn dpmc::progress::Progress,
) -> Result<dpmc::run::RunReport, dpmc::run::RunError> {
    let opts = with_run_exporters(opts);
    dpmc::run::run_to_target(&c.scenario, &c.sources(), backend, &opts, target, cap, progress)
}

fn with_run_exporters(opts: &dpmc::run::RunOptions) -> dpmc::run::RunOptions {
    dpmc::run::RunOptions {
        out: opts.out.clone(),
        seeds: opts.seeds,
        fresh: opts.fresh,
        shard: opts.shard,
        stop: opts.stop.clone(),
        commit_seconds: opts.commit_seconds,
        max_batch: opts.max_batch,
        exporters: dpmc::study::run_exporters(),
    }
}

/// Merge a run's shards as `dpmc merge` does.
pub fn merge(args: &[PathBuf], c: &Campaign, out: &Path) -> Result<dpmc::run::merge::Merged, dpmc::run::RunError> {
    let runs = dpmc::run::merge::RunShards {
        scenario: &c.scenario,
        sources: c.sources(),
        exporters: dpmc::study::run_exporters(),
    };
    dpmc::run::merge::merge(args, &[&runs], out)
}

/// The capability study of campaign `c` with `spec`.
pub fn capability_plan(c: &Campaign, spec: dpmc::scenario::plan::CapabilitySpec) -> dpmc::study::capability::Plan<'_> {
    dpmc::study::capability::Plan {
        origin: &c.scenario,
        scenario: c.capability_scenario(&spec).unwrap_or_else(|e| panic!("{e}")),
        spec,
        sources: c.sources(),
    }
}

/// A device, or None with a clear message (a failure under CI, where lavapipe is installed).
/// Mesa's Vulkan loader warns on every adapter query when XDG_RUNTIME_DIR is unset (headless
/// machines); it needs only a writable folder. Set once, before the first query, as `dpmc` does.
pub fn quiet_vulkan() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
            std::env::set_var("XDG_RUNTIME_DIR", std::env::temp_dir());
        }
    });
}

/// A line the test harness does not capture: a skip must show in the normal output.
pub fn say_uncaptured(line: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "{line}");
}

pub fn gpu_context() -> Option<dpmc::backend::gpu::GpuContext> {
    use dpmc::backend::gpu::{self, AdapterChoice, GpuContext};
    quiet_vulkan();
    let choice = match std::env::var("DPMC_ADAPTER") {
        Ok(name) => AdapterChoice::Named(name),
        Err(_) => {
            let any_hw = gpu::adapters().iter().any(|a| gpu::is_hardware(&a.get_info()));
            if any_hw {
                AdapterChoice::Hardware
            } else {
                AdapterChoice::Named(String::new())
            }
        }
    };
    match GpuContext::new(&choice) {
        Ok(c) => {
            eprintln!("GPU tests on {}", c.describe());
            Some(c)
        }
        Err(e) => {
            if std::env::var_os("DPMC_CI").is_some() {
                panic!("DPMC_CI is set but no wgpu adapter is usable: {e:#}");
            }
            say_uncaptured(&format!(
                "SKIPPED (no wgpu adapter: {e:#}); install mesa-vulkan-drivers to run the GPU tests"
            ));
            None
        }
    }
}

/// Stops a run (as SIGINT does) once the first realisation has finished.
pub struct StopAfterFirst(pub std::sync::Arc<std::sync::atomic::AtomicBool>);

impl dpmc::progress::Progress for StopAfterFirst {
    fn advanced(&self, _n: u64) {
        self.0.store(true, std::sync::atomic::Ordering::SeqCst);
    }
}

/// Run `cmd`: its stdout, or an error with the command and its output.
pub fn command_ok(cmd: &mut std::process::Command) -> Result<String, String> {
    let what = format!("{cmd:?}");
    let o = cmd.output().map_err(|e| format!("{what}: {e}"))?;
    if o.status.success() {
        Ok(String::from_utf8_lossy(&o.stdout).to_string())
    } else {
        Err(format!(
            "{what}: {}\n{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        ))
    }
}

/// A Python venv of its own under target/`name` (kept between runs), with `packages` pip-installed
/// into it unless every argument list in `checks` already runs with its interpreter. Not
/// `--system-site-packages`: what a test needs is installed where it can see it.
pub fn venv(name: &str, checks: &[&[&str]], packages: &[&str]) -> Result<PathBuf, String> {
    let dir = repo().join("target").join(name);
    let py = dir.join("bin/python");
    if !py.exists() {
        command_ok(std::process::Command::new("python3").args(["-m", "venv"]).arg(&dir))?;
    }
    let have = checks
        .iter()
        .all(|args| command_ok(std::process::Command::new(&py).args(*args)).is_ok());
    if !have {
        command_ok(
            std::process::Command::new(&py)
                .args(["-m", "pip", "install", "-q"])
                .args(packages),
        )?;
    }
    Ok(py)
}

/// A campaign body with every kernel feature at once: DP with keep-out zones, all three loss
/// effects, wind feed-forward and integral action; both moorings; a spread sea with drift
/// damping; NPD gusts; current (`seeds` per condition, dt 0.05 s, 5 s warm-up).
pub fn every_feature(seeds: u32, duration: f64, components: usize) -> String {
    format!(
        "methods = [\"dp\", \"mooring_s1\", \"mooring_s2\"]\nheadings_deg = [30.0, 90.0]\ngain_sets = [\"dp\", \"pid\"]\n{}\
         [gains.pid]\np_surge_n_per_m = 150.0\nd_surge_ns_per_m = 427.2\np_sway_n_per_m = 151.4\nd_sway_ns_per_m = 980.6\n\
         p_yaw_nm_per_deg = 13.6\nd_yaw_nms_per_deg = 100.0\ni_surge_n_per_ms = 5.0\ni_sway_n_per_ms = 5.0\ni_yaw_nm_per_degs = 0.5\n\
         [waves]\nhs_m = 0.092\ntp_s = 1.534\ncomponents = {components}\nspreading_s = 6.0\ndrift_damping = true\n\
         [dp]\nkeepout = true\nwind_feedforward = true\n[dp.losses]\nuniform_efficiency = 0.95\nthruster_hull = 0.97\nthruster_interaction = true\n\
         [[environment]]\nname = \"all\"\nwind = {{ speed_mps = 1.79, direction_deg = 60.0, relative_to = \"waves\", gust_components = 24 }}\n\
         current = {{ speed_mps = 0.03, direction_deg = 100.0 }}\n",
        header(seeds, 0.05, duration, 5.0)
    )
}

/// `s` with the calibration effects' kernel terms on: heading-sensor bias, delay, inflow loss.
pub fn with_effect_terms(s: &Scenario) -> Scenario {
    let effects = ["heading_offset=2", "control_delay=0.3", "inflow_loss=1.2"].map(String::from);
    dpmc::scenario::effects::apply_all(s, &dpmc::scenario::effects::parse(&effects).unwrap())
}

/// Two moorings in a calm sea with a 0.05 m/s beam current, `seeds` per condition, 20 s: the
/// clean campaign, and the same with case 1's mooring a million times too stiff for the 0.05 s
/// step, so that case diverges.
pub fn diverging_case(seeds: u32) -> (Campaign, Campaign) {
    let clean = campaign(&format!(
        "methods = [\"mooring_s1\", \"mooring_s2\"]\nheadings_deg = [90.0]\n{}[[environment]]\nname = \"calm\"\n\
         current = {{ speed_mps = 0.05, direction_deg = 90.0 }}\n",
        header(seeds, 0.05, 20.0, 0.0)
    ));
    let mut stiff = clean.clone();
    let dpmc::model::Holding::Mooring { stiffness } = &mut stiff.scenario.cases[1].condition.holding else {
        panic!("case 1 is a mooring")
    };
    *stiffness = [1e9, 1e9, 1e9];
    (clean, stiff)
}

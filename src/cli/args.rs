//! The command line's arguments: one `Command` per subcommand, and the argument groups shared
//! by several (`EngineArgs` on every command that simulates, `DataArgs` on those that compare
//! with measured data).

use std::path::PathBuf;
use std::sync::Arc;

use clap::{Parser, Subcommand, ValueEnum};
use dpmc::backend::{Backend, Choice};

#[derive(Parser)]
#[command(
    name = "dpmc",
    version,
    about = "Monte Carlo stationkeeping campaigns for DP and moored vessels"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum BackendChoice {
    /// The CPU reference path (rayon).
    Cpu,
    /// A GPU through wgpu: a hardware GPU, or the adapter named by --adapter.
    Gpu,
    /// A hardware GPU when present, else the CPU path (software adapters only by name).
    Auto,
}

#[derive(Subcommand)]
pub enum Command {
    /// Run a campaign (default: campaigns/drillship-1to40.toml, the paper's programme).
    Run(RunArgs),
    /// Regression check: did any statistic of NEW move from BASELINE by more than its tolerance,
    /// judged against both runs' Monte Carlo intervals? Exit 0: no; 1: yes; 2: error.
    Compare(CompareArgs),
    /// Combine the shards of a run (`run --shard`) into the outputs of a single run; refuses
    /// shards of different campaigns, versions, seeds or inputs, and names missing ones.
    Merge(MergeArgs),
    /// DP capability polar: per heading, the highest DNV-ST-0111 number held with the campaign's
    /// required probability, intact and with each single thruster failed, and a static reference.
    Capability(CapabilityArgs),
    /// List the library of named candidate effects (used by --effect, twin and diagnose).
    Effects,
    /// Compare a campaign with measured data item by item (S, D, E, u, z, chi2).
    Validate(DataRunArgs),
    /// Write twin data: simulated statistics in the measured format, optionally hiding effects.
    Twin(TwinArgs),
    /// The missing-effect workflow: find the gap, name the effect, add it, show the gap shrink.
    Diagnose(DataRunArgs),
    /// Validate a campaign file and print its matrix, without running it.
    Check(CheckArgs),
    /// List the GPU adapters wgpu sees and whether dpmc would use them.
    Info,
    /// Benchmark the reference configuration (3 h full scale, 200 components, DP).
    Bench(BenchArgs),
    /// Print a shell completion script (e.g. `dpmc completions bash > /etc/bash_completion.d/dpmc`).
    Completions {
        /// The shell.
        #[arg(value_enum)]
        shell: clap_complete::Shell,
    },
    /// Print a manual page (roff): the whole command line's, e.g. `dpmc man > dpmc.1; man
    /// ./dpmc.1`, or one subcommand's, e.g. `dpmc man run > dpmc-run.1` (the pages the main
    /// one cites as dpmc-run(1) and so on).
    Man {
        /// The subcommand whose page to print (run, diagnose, capability, ...); none for the
        /// main page.
        subcommand: Option<String>,
    },
    /// Print the JSON Schema of a campaign or vessel file (for editors that validate TOML
    /// against a schema, e.g. Taplo / Even Better TOML); copies are in docs/schema/.
    Schema {
        /// Which file.
        #[arg(value_enum)]
        file: SchemaFile,
    },
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum SchemaFile {
    Campaign,
    Vessel,
}

/// The arguments of `dpmc run`.
#[derive(clap::Args)]
pub struct RunArgs {
    /// The campaign file (TOML); default: ./campaigns/drillship-1to40.toml, else the built-in
    /// copy of the paper's programme.
    pub campaign: Option<PathBuf>,
    /// Output folder for realisations.csv, the summaries, report and manifest.toml (default
    /// results/<campaign name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Wave seeds per condition (overrides the campaign's `seeds`).
    #[arg(long)]
    pub seeds: Option<u32>,
    #[command(flatten)]
    pub engine: EngineArgs,
    /// Discard partial results of an interrupted run in --out (or finished results of
    /// another campaign) instead of resuming them or refusing.
    #[arg(long)]
    pub fresh: bool,
    /// Instead of the campaign, simulate the one realisation with this index (the `index`
    /// column of realisations.csv, with --seeds as given) on the CPU reference path and write its
    /// time series to --out/trace-INDEX.csv.
    #[arg(long, value_name = "INDEX")]
    pub trace: Option<u64>,
    /// With --trace: keep every this many steps.
    #[arg(long, default_value_t = 1, value_name = "STEPS")]
    pub trace_every: usize,
    /// Run one shard of the matrix, I/N (1 <= I <= N), into --out/shard-I-of-N; `auto` reads
    /// a Slurm job array (SLURM_ARRAY_TASK_ID) or a Kubernetes Indexed Job
    /// (JOB_COMPLETION_INDEX, with DPMC_SHARDS). Combine the shards with `dpmc merge`.
    #[arg(long)]
    pub shard: Option<String>,
    /// Print the summary table when done.
    #[arg(long)]
    pub print: bool,
    /// Apply a library effect: NAME=VALUE or NAME.PARAM=VALUE (repeatable; `dpmc effects`).
    #[arg(long = "effect")]
    pub effects: Vec<String>,
    /// Add seeds per condition (in their fixed order) until the 95% half-widths of the
    /// --ci-stat statistics are at most this fraction of their means; the campaign's `seeds`
    /// (or --seeds) is the first look and --max-seeds the cap.
    #[arg(long)]
    pub target_ci: Option<f64>,
    /// Statistics the target judges (repeatable; default mean_force_n, sd_position_m,
    /// radius_max_mean_m).
    #[arg(long = "ci-stat")]
    pub ci_stats: Vec<String>,
    /// Most seeds per condition with --target-ci.
    #[arg(long, default_value_t = 200)]
    pub max_seeds: u32,
    /// After the run, compare it with the run in this folder as `dpmc compare` does (default
    /// statistics and tolerance); exit 1 when a statistic moved.
    #[arg(long)]
    pub baseline: Option<PathBuf>,
    /// With --baseline: compare the conditions both runs have instead of refusing (exit 2)
    /// where one is in one run only.
    #[arg(long, requires = "baseline")]
    pub allow_missing: bool,
    #[command(flatten)]
    pub calibration: CalibrationArgs,
}

/// The arguments of `dpmc compare`.
#[derive(clap::Args)]
pub struct CompareArgs {
    /// The output folder of the reference run (holding summary.csv).
    pub baseline: PathBuf,
    /// The output folder of the run to check against it.
    pub new: PathBuf,
    /// A statistic (a summary.csv column) to check, NAME or NAME=REL_TOL (repeatable); default:
    /// mean_fx_n, mean_fy_n, mean_mz_nm, sd_position_m, radius_max_mean_m, radius_max_p90_m.
    #[arg(long = "stat")]
    pub stats: Vec<String>,
    /// Relative tolerance of the statistics named without one.
    #[arg(long, default_value_t = dpmc::study::regression::DEFAULT_REL_TOL)]
    pub rel_tol: f64,
    /// An absolute limit on the new run, NAME=MAX (repeatable): fails when the statistic plus its
    /// 95% half-width exceeds MAX, e.g. `--max radius_max_p90_m=0.8` (campaign units).
    #[arg(long = "max")]
    pub limits: Vec<String>,
    /// Also write the table (Markdown) here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Compare the conditions both runs have, listing the others, instead of refusing (exit 2)
    /// where a condition is in one run only.
    #[arg(long)]
    pub allow_missing: bool,
}

/// The arguments of `dpmc merge`.
#[derive(clap::Args)]
pub struct MergeArgs {
    /// Shard folders, or the --out of the sharded run (holding shard-I-of-N folders).
    #[arg(required = true)]
    pub shards: Vec<PathBuf>,
    /// Output folder of the merged run.
    #[arg(long)]
    pub out: PathBuf,
    /// The campaign the shards ran (default: the path recorded in their manifest).
    #[arg(long)]
    pub campaign: Option<PathBuf>,
    /// The --effect flags the shards ran with.
    #[arg(long = "effect")]
    pub effects: Vec<String>,
    /// The --calibration flags the shards ran with (a calibrated run's shards hold its draws).
    #[command(flatten)]
    pub calibration: CalibrationArgs,
    /// The capability shards ran with --no-transients.
    #[arg(long)]
    pub no_transients: bool,
}

/// The arguments of `dpmc capability`.
#[derive(clap::Args)]
pub struct CapabilityArgs {
    /// The campaign file with a [capability] table.
    pub campaign: PathBuf,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub engine: EngineArgs,
    /// Run one shard of the study's (configuration, heading) units, I/N or `auto` (as for
    /// `run`), into --out/shard-I-of-N; combine with `dpmc merge`.
    #[arg(long)]
    pub shard: Option<String>,
    /// Discard the journal of an interrupted study in --out instead of resuming it.
    #[arg(long)]
    pub fresh: bool,
    /// Run nothing but a short pilot: print the study's size (units, realisations and steps,
    /// fewest and most) and the wall time it will take on the chosen backend.
    #[arg(long)]
    pub dry_run: bool,
    /// Realisations in the --dry-run pilot.
    #[arg(long, default_value_t = 4)]
    pub pilot: usize,
    /// Skip the transient of each single failure (as `[capability] transients = false`).
    #[arg(long)]
    pub no_transients: bool,
    /// `--calibration DIAGNOSIS_JSON`: the study at the calibration's point values and once per
    /// draw (--out/draw-NN), and per heading how far the draws move each number
    /// (--out/calibration.md); --discrepancy does not apply to a capability study.
    #[command(flatten)]
    pub calibration: CalibrationArgs,
}

/// The arguments of `dpmc validate` and `dpmc diagnose`: a campaign against measured data.
#[derive(clap::Args)]
pub struct DataRunArgs {
    /// The campaign file whose cases the measured items are compared with.
    pub campaign: PathBuf,
    #[command(flatten)]
    pub data: DataArgs,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// `diagnose`: discard the journal of an interrupted diagnosis in --out instead of resuming
    /// from it.
    #[arg(long)]
    pub fresh: bool,
    #[command(flatten)]
    pub engine: EngineArgs,
}

/// The arguments of `dpmc twin`.
#[derive(clap::Args)]
pub struct TwinArgs {
    /// The campaign whose cases simulate the twin's items.
    pub campaign: PathBuf,
    /// The measured file whose items (and units) the twin repeats.
    #[arg(long, default_value = "data/drillship-1to40/stationkeeping.csv")]
    pub items: PathBuf,
    /// Table 23-style uncertainties (default: uncertainty.csv beside --items).
    #[arg(long)]
    pub uncertainty: Option<PathBuf>,
    /// Effects hidden in the twin (NAME=VALUE or NAME.PARAM=VALUE; see `dpmc effects`).
    #[arg(long = "effect")]
    pub effects: Vec<String>,
    /// Wave seeds per item. 1 (the default): one record per item as a basin gives it, each sea
    /// state (heading) one seed shared by its methods and winds, read back with the uncertainty
    /// file as measured data. More: each value the mean over these seeds (with `u_abs` and
    /// `sea`).
    #[arg(long, default_value_t = 1)]
    pub seeds: u32,
    /// First wave seed (use seeds disjoint from those `diagnose` uses).
    #[arg(long, default_value_t = 10_000)]
    pub seed_offset: u32,
    /// `paper`: the errors a basin's data carry, drawn from the uncertainty file: per item its
    /// stated measurement uncertainty; with one record per item also a load-cell factor per
    /// instrument, the tracking's heading offset, and Hs and Tp per sea state and the wind speed
    /// (the truth simulated at the drawn inputs).
    #[arg(long, default_value = "none")]
    pub noise: String,
    /// A structural difference of the twin's truth from the campaign diagnosed (repeatable):
    /// short-crested, pierson-moskowitz, half-step, steady-wind.
    #[arg(long = "variant")]
    pub variants: Vec<String>,
    /// The twin file to write (measured format).
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub engine: EngineArgs,
}

/// The arguments of `dpmc check`.
#[derive(clap::Args)]
pub struct CheckArgs {
    /// The campaign file to check.
    pub campaign: PathBuf,
    /// Wave seeds per condition for the printed matrix (default: the campaign's).
    #[arg(long)]
    pub seeds: Option<u32>,
    /// Seed budget: run a short pilot (--pilot-seeds per condition, full records) and say how
    /// many seeds each condition needs for 95% half-widths of at most this fraction of the
    /// means of the --ci-stat statistics, and the expected wall time on the chosen backend.
    #[arg(long)]
    pub budget: Option<f64>,
    /// Seeds per condition of the --budget pilot.
    #[arg(long, default_value_t = 4)]
    pub pilot_seeds: u32,
    /// Statistics the budget judges (repeatable; default mean_force_n, sd_position_m,
    /// radius_max_mean_m), as for `run --target-ci`.
    #[arg(long = "ci-stat")]
    pub ci_stats: Vec<String>,
    #[command(flatten)]
    pub engine: EngineArgs,
}

/// The arguments of `dpmc bench`.
#[derive(clap::Args)]
pub struct BenchArgs {
    #[arg(long, value_enum, default_value_t = BackendChoice::Cpu)]
    pub backend: BackendChoice,
    #[arg(long)]
    pub adapter: Option<String>,
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Realisations to time (default: 48 per thread on the CPU, 10,000 on a GPU).
    #[arg(long)]
    pub realisations: Option<u32>,
    /// Timed repeats; the line gives the median and the best.
    #[arg(long, default_value_t = 3)]
    pub repeats: usize,
    /// Skip the trigonometric baseline.
    #[arg(long)]
    pub no_baseline: bool,
    /// The GPU's FFT: `four-step` (two passes in workgroup memory), `stockham` (one pass per
    /// radix-2 stage), or `auto` (four-step on a hardware GPU, Stockham on a software adapter).
    #[arg(long, value_enum, default_value_t = GpuFft::Auto)]
    pub gpu_fft: GpuFft,
    /// The CPU lanes engine's build: `auto` (the widest this CPU runs), `avx512`, `avx2` or
    /// `portable`. Every build gives the same bits; this compares their speed.
    #[arg(long, value_enum, default_value_t = Simd::Auto)]
    pub simd: Simd,
}

/// The lanes engine's build (`dpmc bench --simd`).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Simd {
    Auto,
    Avx512,
    Avx2,
    Portable,
}

/// The FFT of the GPU's signals pass (`dpmc bench --gpu-fft`).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum GpuFft {
    Auto,
    FourStep,
    Stockham,
}

/// A calibration's uncertainty carried into the results (docs/physics.md section 14).
#[derive(clap::Args, Debug, Clone)]
pub struct CalibrationArgs {
    /// A diagnosis.json of `dpmc diagnose`: run at its named effects' point values and at
    /// --calibration-draws draws from their fitted distribution on the same seeds, and state each
    /// statistic with its sampling interval and with sampling + calibration (calibration.md).
    /// Give the campaign the diagnosis calibrated (without the effects set).
    #[arg(long, value_name = "DIAGNOSIS_JSON")]
    pub calibration: Option<std::path::PathBuf>,
    /// Latin-hypercube draws of the calibrated effects (each runs every case and seed once more).
    #[arg(long, default_value_t = 8, value_name = "N")]
    pub calibration_draws: usize,
    /// With --calibration: add the diagnosis's model discrepancy (what the named effects leave
    /// unexplained, per measured quantity) to the predictive intervals of those statistics.
    #[arg(long, requires = "calibration")]
    pub discrepancy: bool,
}

/// Where realisations run: threads, backend and adapter.
#[derive(clap::Args, Debug)]
pub struct EngineArgs {
    /// Worker threads (0 = all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
    /// Use the wgpu adapter whose name contains this text (e.g. "llvmpipe", "H100").
    #[arg(long)]
    pub adapter: Option<String>,
    /// The CPU engine: `lanes` (realisations of a case stepped together as SIMD) or
    /// `reference` (one at a time, scalar; the golden hash's). They agree to round-off.
    #[arg(long, value_enum, default_value_t = CpuEngineChoice::Lanes)]
    pub cpu_engine: CpuEngineChoice,
}

/// `--cpu-engine`.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum CpuEngineChoice {
    Lanes,
    Reference,
}

impl EngineArgs {
    /// The backend asked for; what `auto` falls back to is said on stderr.
    pub fn backend(&self) -> anyhow::Result<Box<dyn Backend>> {
        let choice = match self.backend {
            BackendChoice::Cpu => Choice::Cpu,
            BackendChoice::Gpu => Choice::Gpu,
            BackendChoice::Auto => Choice::Auto,
        };
        let say = Arc::new(|msg: &str| eprintln!("dpmc: {msg}"));
        let engine = match self.cpu_engine {
            CpuEngineChoice::Lanes => dpmc::backend::cpu::CpuEngine::Lanes,
            CpuEngineChoice::Reference => dpmc::backend::cpu::CpuEngine::Reference,
        };
        Ok(dpmc::backend::select(
            choice,
            self.adapter.as_deref(),
            self.threads,
            engine,
            say,
        )?)
    }
}

/// Measured data and how to simulate it.
#[derive(clap::Args, Clone, Debug)]
pub struct DataArgs {
    /// Measured statistics in the long format (method, wind, wave_heading, quantity, value, unit, scale).
    #[arg(long)]
    pub measured: PathBuf,
    /// Table 23-style uncertainties (default: uncertainty.csv beside the measured file).
    #[arg(long)]
    pub uncertainty: Option<PathBuf>,
    /// Wave seeds per case (common to every candidate).
    #[arg(long, default_value_t = 8)]
    pub seeds: u32,
    /// Effects applied before comparing (NAME=VALUE or NAME.PARAM=VALUE).
    #[arg(long = "effect")]
    pub effects: Vec<String>,
    /// Use only these quantities (repeatable: mean_fx, mean_fy, mean_force, sd_position,
    /// mean_heading); default all.
    #[arg(long = "quantity")]
    pub quantities: Vec<String>,
}

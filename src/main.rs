//! The `dpmc` command line: parse -> validate into a campaign -> run on a backend -> report.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};

use dpmc::backend::cpu::CpuBackend;
use dpmc::backend::gpu::{AdapterChoice, GpuBackend, GpuContext};
use dpmc::backend::{Backend, WithFallback};
use dpmc::campaign::Campaign;
use dpmc::run as runner;
use dpmc::run::{Monitor, RunPlan, RunReport};
use dpmc::study::bench;

/// The command line's view of a run: a progress bar on a terminal, else (CI, nohup, Slurm logs)
/// a line with count, rate and ETA every `DPMC_PROGRESS_SECONDS` (default 30) seconds.
struct CliMonitor {
    bar: indicatif::ProgressBar,
    lines: Option<ProgressLines>,
}

/// Progress as plain lines.
struct ProgressLines {
    every: std::time::Duration,
    start: std::time::Instant,
    state: std::sync::Mutex<(u64, u64, u64, std::time::Instant)>, // done, total, at start, last line
}

impl ProgressLines {
    fn line(&self, done: u64, total: u64, at_start: u64) -> String {
        let secs = self.start.elapsed().as_secs_f64();
        let rate = (done - at_start) as f64 / secs.max(1e-9);
        let left = total.saturating_sub(done);
        let eta = if rate > 0.0 {
            format_duration(left as f64 / rate)
        } else {
            "unknown".into()
        };
        format!(
            "dpmc: {done}/{total} realisations ({:.0}%), {rate:.2}/s, elapsed {}, ETA {eta}",
            100.0 * done as f64 / total.max(1) as f64,
            format_duration(secs)
        )
    }
}

fn format_duration(s: f64) -> String {
    let s = s.round() as u64;
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, (s % 3600) / 60)
    } else if s >= 60 {
        format!("{}m{:02}s", s / 60, s % 60)
    } else {
        format!("{s}s")
    }
}

impl CliMonitor {
    fn new() -> Self {
        use std::io::IsTerminal;
        if !std::io::stderr().is_terminal() {
            let every = std::env::var("DPMC_PROGRESS_SECONDS")
                .ok()
                .and_then(|v| v.parse::<f64>().ok())
                .filter(|v| *v > 0.0)
                .unwrap_or(30.0);
            let now = std::time::Instant::now();
            return Self {
                bar: indicatif::ProgressBar::hidden(),
                lines: Some(ProgressLines {
                    every: std::time::Duration::from_secs_f64(every),
                    start: now,
                    state: std::sync::Mutex::new((0, 0, 0, now)),
                }),
            };
        }
        let bar = indicatif::ProgressBar::new(0);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} realisations  {per_sec}  elapsed {elapsed}  left {eta}",
            )
            .unwrap(),
        );
        Self { bar, lines: None }
    }
}

impl Monitor for CliMonitor {
    fn planned(&self, p: &RunPlan) {
        let shard = p.shard.map_or(String::new(), |s| format!(" (shard {s})"));
        eprintln!(
            "dpmc: campaign `{}`{shard}: {} conditions x {} seeds; {} realisations here ({} already done) on {}",
            p.name, p.cases, p.seeds, p.realisations, p.resumed, p.backend
        );
        self.bar.set_length(p.realisations as u64);
        self.bar.set_position(p.resumed as u64);
        if let Some(l) = &self.lines {
            let mut st = l.state.lock().unwrap();
            *st = (
                p.resumed as u64,
                p.realisations as u64,
                p.resumed as u64,
                std::time::Instant::now(),
            );
        }
    }
    fn advanced(&self, n: u64) {
        self.bar.inc(n);
        if let Some(l) = &self.lines {
            let mut st = l.state.lock().unwrap();
            st.0 += n;
            if st.3.elapsed() >= l.every || st.0 == st.1 {
                st.3 = std::time::Instant::now();
                eprintln!("{}", l.line(st.0, st.1, st.2));
            }
        }
    }
    fn finished(&self, r: &RunReport) {
        self.bar.finish_and_clear();
        eprintln!(
            "dpmc: {} realisations in {:.1} s ({:.3e} realisation-steps/s); wrote {}",
            r.computed,
            r.wall_seconds,
            r.realisation_steps_per_second,
            r.out.display()
        );
        if !r.summary.diverged.is_empty() {
            eprintln!(
                "dpmc: warning: {} realisation(s) diverged and are kept out of the statistics; see {}",
                r.summary.diverged.len(),
                r.out.join("diverged.csv").display()
            );
        }
    }
}

/// SIGINT/SIGTERM set a flag the run checks between batches (a second SIGINT exits at once).
fn stop_flag() -> anyhow::Result<std::sync::Arc<std::sync::atomic::AtomicBool>> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [SIGINT, SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(sig, 130, flag.clone())?;
        signal_hook::flag::register(sig, flag.clone())?;
    }
    Ok(flag)
}

/// Exit status of a run stopped by a signal (128 + SIGINT).
const STOPPED: u8 = 130;

#[derive(Parser)]
#[command(
    name = "dpmc",
    version,
    about = "Monte Carlo stationkeeping campaigns for DP and moored vessels"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
enum BackendChoice {
    /// The CPU reference path (rayon).
    Cpu,
    /// A GPU through wgpu: a hardware GPU, or the adapter named by --adapter.
    Gpu,
    /// A hardware GPU when present, else the CPU path (software adapters only by name).
    Auto,
}

/// Build the backend a user asked for, saying which one runs and why.
fn make_backend(choice: BackendChoice, adapter: Option<&str>, threads: usize) -> anyhow::Result<Box<dyn Backend>> {
    let gpu = || -> anyhow::Result<Box<dyn Backend>> {
        let pick = match adapter {
            Some(name) => AdapterChoice::Named(name.to_string()),
            None => AdapterChoice::Hardware,
        };
        Ok(Box::new(GpuBackend::new(GpuContext::new(&pick)?)))
    };
    match choice {
        BackendChoice::Cpu => Ok(Box::new(CpuBackend::new(threads)?)),
        BackendChoice::Gpu => gpu(),
        BackendChoice::Auto => match gpu() {
            Ok(b) => Ok(Box::new(WithFallback::new(
                b,
                Box::new(CpuBackend::new(threads)?),
                Box::new(|e| eprintln!("dpmc: GPU batch failed ({e}); continuing on the CPU")),
            ))),
            Err(e) => {
                eprintln!("dpmc: backend auto: no GPU used ({e:#}); running on the CPU");
                Ok(Box::new(CpuBackend::new(threads)?))
            }
        },
    }
}

#[derive(Subcommand)]
enum Command {
    /// Run a campaign (default: campaigns/drillship-1to40.toml, the paper's programme).
    Run {
        campaign: Option<PathBuf>,
        /// Output folder for realisations.csv, the summaries, report and manifest.toml (default
        /// results/<campaign name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Wave seeds per condition (overrides the campaign's `seeds`).
        #[arg(long)]
        seeds: Option<u32>,
        #[command(flatten)]
        engine: EngineArgs,
        /// Discard partial results of an interrupted run in --out (or finished results of
        /// another campaign) instead of resuming them or refusing.
        #[arg(long)]
        fresh: bool,
        /// Run one shard of the matrix, I/N (1 <= I <= N), into --out/shard-I-of-N; `auto` reads
        /// a Slurm job array (SLURM_ARRAY_TASK_ID) or a Kubernetes Indexed Job
        /// (JOB_COMPLETION_INDEX, with DPMC_SHARDS). Combine the shards with `dpmc merge`.
        #[arg(long)]
        shard: Option<String>,
        /// Print the summary table when done.
        #[arg(long)]
        print: bool,
        /// Apply a library effect: NAME=VALUE or NAME.PARAM=VALUE (repeatable; `dpmc effects`).
        #[arg(long = "effect")]
        effects: Vec<String>,
        /// Add seeds per condition (in their fixed order) until the 95% half-widths of the
        /// --ci-stat statistics are at most this fraction of their means; the campaign's `seeds`
        /// (or --seeds) is the first look and --max-seeds the cap.
        #[arg(long)]
        target_ci: Option<f64>,
        /// Statistics the target judges (repeatable; default mean_force_n, sd_position_m,
        /// radius_max_mean_m).
        #[arg(long = "ci-stat")]
        ci_stats: Vec<String>,
        /// Most seeds per condition with --target-ci.
        #[arg(long, default_value_t = 200)]
        max_seeds: u32,
        /// After the run, compare it with the run in this folder as `dpmc compare` does (default
        /// statistics and tolerance); exit 1 when a statistic moved.
        #[arg(long)]
        baseline: Option<PathBuf>,
    },
    /// Regression check: did any statistic of NEW move from BASELINE by more than its tolerance,
    /// judged against both runs' Monte Carlo intervals? Exit 0: no; 1: yes; 2: error.
    Compare {
        baseline: PathBuf,
        new: PathBuf,
        /// A statistic (a summary.csv column) to check, NAME or NAME=REL_TOL (repeatable); default:
        /// mean_fx_n, mean_fy_n, mean_mz_nm, sd_position_m, radius_max_mean_m, radius_max_p90_m.
        #[arg(long = "stat")]
        stats: Vec<String>,
        /// Relative tolerance of the statistics named without one.
        #[arg(long, default_value_t = dpmc::study::regression::DEFAULT_REL_TOL)]
        rel_tol: f64,
        /// An absolute limit on the new run, NAME=MAX (repeatable): fails when the statistic plus its
        /// 95% half-width exceeds MAX, e.g. `--max radius_max_p90_m=0.8` (campaign units).
        #[arg(long = "max")]
        limits: Vec<String>,
        /// Also write the table (Markdown) here.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Combine the shards of a run (`run --shard`) into the outputs of a single run; refuses
    /// shards of different campaigns, versions, seeds or inputs, and names missing ones.
    Merge {
        /// Shard folders, or the --out of the sharded run (holding shard-I-of-N folders).
        #[arg(required = true)]
        shards: Vec<PathBuf>,
        #[arg(long)]
        out: PathBuf,
        /// The campaign the shards ran (default: the path recorded in their manifest).
        #[arg(long)]
        campaign: Option<PathBuf>,
        /// The --effect flags the shards ran with.
        #[arg(long = "effect")]
        effects: Vec<String>,
    },
    /// DP capability polar: per heading, the highest DNV-ST-0111 number held with the campaign's
    /// required probability, intact and with each single thruster failed, and a static reference.
    Capability {
        campaign: PathBuf,
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        engine: EngineArgs,
        /// Run one shard of the study's (configuration, heading) units, I/N or `auto` (as for
        /// `run`), into --out/shard-I-of-N; combine with `dpmc merge`.
        #[arg(long)]
        shard: Option<String>,
        /// Discard the journal of an interrupted study in --out instead of resuming it.
        #[arg(long)]
        fresh: bool,
    },
    /// List the library of named candidate effects (used by --effect, twin and diagnose).
    Effects,
    /// Compare a campaign with measured data item by item (S, D, E, u, z, chi2).
    Validate {
        campaign: PathBuf,
        #[command(flatten)]
        data: DataArgs,
        #[arg(long)]
        out: PathBuf,
    },
    /// Write twin data: simulated statistics in the measured format, optionally hiding effects.
    Twin {
        campaign: PathBuf,
        /// The measured file whose items (and units) the twin repeats.
        #[arg(long, default_value = "data/drillship-1to40/stationkeeping.csv")]
        items: PathBuf,
        #[arg(long)]
        uncertainty: Option<PathBuf>,
        #[arg(long = "effect")]
        effects: Vec<String>,
        #[arg(long, default_value_t = 8)]
        seeds: u32,
        /// First wave seed (use seeds disjoint from those `diagnose` uses).
        #[arg(long, default_value_t = 10_000)]
        seed_offset: u32,
        /// `paper`: add Gaussian noise at each item's stated measurement uncertainty.
        #[arg(long, default_value = "none")]
        noise: String,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// The missing-effect workflow: find the gap, name the effect, add it, show the gap shrink.
    Diagnose {
        campaign: PathBuf,
        #[command(flatten)]
        data: DataArgs,
        #[arg(long)]
        out: PathBuf,
    },
    /// Validate a campaign file and print its matrix, without running it.
    Check {
        campaign: PathBuf,
        #[arg(long)]
        seeds: Option<u32>,
    },
    /// List the GPU adapters wgpu sees and whether dpmc would use them.
    Info,
    /// Benchmark the reference configuration (3 h full scale, 200 components, DP).
    Bench {
        #[arg(long, value_enum, default_value_t = BackendChoice::Cpu)]
        backend: BackendChoice,
        #[arg(long)]
        adapter: Option<String>,
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Realisations to time (default: 48 per thread on the CPU, 10,000 on a GPU).
        #[arg(long)]
        realisations: Option<u32>,
        /// Timed repeats; the line gives the median and the best.
        #[arg(long, default_value_t = 3)]
        repeats: usize,
        /// Skip the trigonometric baseline.
        #[arg(long)]
        no_baseline: bool,
    },
}

/// Where realisations run: threads, backend and adapter.
#[derive(clap::Args, Debug)]
struct EngineArgs {
    /// Worker threads (0 = all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    backend: BackendChoice,
    /// Use the wgpu adapter whose name contains this text (e.g. "llvmpipe", "H100").
    #[arg(long)]
    adapter: Option<String>,
}

impl EngineArgs {
    fn backend(&self) -> anyhow::Result<Box<dyn Backend>> {
        make_backend(self.backend, self.adapter.as_deref(), self.threads)
    }
}

/// Measured data and how to simulate it.
#[derive(clap::Args, Clone, Debug)]
struct DataArgs {
    /// Measured statistics in the long format (method, wind, wave_heading, quantity, value, unit, scale).
    #[arg(long)]
    measured: PathBuf,
    /// Table 23-style uncertainties (default: uncertainty.csv beside the measured file).
    #[arg(long)]
    uncertainty: Option<PathBuf>,
    /// Wave seeds per case (common to every candidate).
    #[arg(long, default_value_t = 8)]
    seeds: u32,
    /// Effects applied before comparing (NAME=VALUE or NAME.PARAM=VALUE).
    #[arg(long = "effect")]
    effects: Vec<String>,
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Use only these quantities (repeatable: mean_fx, mean_fy, mean_force, sd_position); default all.
    #[arg(long = "quantity")]
    quantities: Vec<String>,
}

impl DataArgs {
    /// The campaign with the effects, the selected items, the uncertainties and a CPU backend.
    fn load(
        &self,
        campaign: &Path,
    ) -> anyhow::Result<(
        Campaign,
        Vec<dpmc::study::calibrate::measured::Item>,
        dpmc::study::calibrate::measured::Uncertainties,
        CpuBackend,
    )> {
        let (c, items, unc) = load_data(
            campaign,
            &self.measured,
            self.uncertainty.as_deref(),
            &self.effects,
            &self.quantities,
        )?;
        Ok((c, items, unc, CpuBackend::new(self.threads)?))
    }
}

/// The campaign with effects applied, its measured items and uncertainties.
fn load_data(
    campaign: &Path,
    measured: &Path,
    uncertainty: Option<&Path>,
    effects: &[String],
    quantities: &[String],
) -> anyhow::Result<(
    Campaign,
    Vec<dpmc::study::calibrate::measured::Item>,
    dpmc::study::calibrate::measured::Uncertainties,
)> {
    use dpmc::scenario::effects as fx;
    use dpmc::study::calibrate::measured;
    let mut c = Campaign::load(campaign)?;
    c.scenario = fx::apply_all(&c.scenario, &fx::parse(effects)?);
    let unc_path = uncertainty
        .map(Path::to_path_buf)
        .unwrap_or_else(|| measured.parent().unwrap_or(Path::new(".")).join("uncertainty.csv"));
    let unc = measured::Uncertainties::load(&unc_path)?;
    let cs = &c.spec.campaign;
    let lambda = if cs.scale == dpmc::campaign::Scale::Model {
        cs.lambda
    } else {
        1.0
    };
    let scale = measured::DataScale {
        lambda,
        g: cs.g,
        density_ratio: cs.rho_water_full / cs.rho_water_model,
    };
    let mut items = measured::load(measured, &unc, scale, false)?;
    if !quantities.is_empty() {
        for q in quantities {
            if measured::Quantity::parse(q).is_none() {
                anyhow::bail!("--quantity {q}: use mean_fx, mean_fy, mean_force or sd_position");
            }
        }
        items.retain(|i| quantities.iter().any(|q| q == i.quantity.name()));
    }
    Ok((c, items, unc))
}

/// A runnable campaign file: `campaign` with its vessel path made absolute and `effects` set.
fn calibrated_campaign(c: &Campaign, effects: &[dpmc::scenario::effects::Applied]) -> String {
    let list: Vec<String> = effects
        .iter()
        .flat_map(|a| a.parameters.iter().map(move |(k, v)| format!("\"{}.{k}={v}\"", a.name)))
        .collect();
    let vessel = std::fs::canonicalize(&c.vessel_path).unwrap_or(c.vessel_path.clone());
    let mut out = format!(
        "# Calibrated by `dpmc diagnose` from {}: the named effects are set below.\n",
        c.path.display()
    );
    for line in c.text.lines() {
        let t = line.trim_start();
        if t.starts_with("vessel") && t.contains('=') && !t.starts_with("vessel_") {
            out += &format!(
                "vessel = {:?}\neffects = [{}]\n",
                vessel.display().to_string(),
                list.join(", ")
            );
        } else if t.starts_with("effects") && t.contains('=') {
            continue;
        } else {
            out += line;
            out += "\n";
        }
    }
    out
}

/// A campaign with `--effect` flags applied; the effects are inputs, so they go into the
/// fingerprint and the manifest (as a comment in the campaign text).
fn load_with_effects(path: &Path, effects: &[String]) -> anyhow::Result<Campaign> {
    let mut campaign = Campaign::load(path)?;
    if !effects.is_empty() {
        let fx = dpmc::scenario::effects::parse(effects)?;
        campaign.scenario = dpmc::scenario::effects::apply_all(&campaign.scenario, &fx);
        campaign
            .text
            .push_str(&format!("\n# --effect {}\n", effects.join(" --effect ")));
    }
    Ok(campaign)
}

/// The campaign path recorded in the first finished shard's manifest.
fn recorded_campaign(shards: &[PathBuf]) -> anyhow::Result<PathBuf> {
    for d in runner::merge::shard_dirs(shards)? {
        if let Some(m) = runner::Manifest::read(&d)? {
            return Ok(PathBuf::from(m.campaign_path));
        }
    }
    anyhow::bail!("no finished shard found to read the campaign from; pass --campaign FILE")
}

fn repo_root() -> PathBuf {
    let compiled = Path::new(env!("CARGO_MANIFEST_DIR"));
    if compiled.join("campaigns").exists() {
        compiled.to_path_buf()
    } else {
        PathBuf::from(".")
    }
}

fn default_campaign() -> PathBuf {
    let local = PathBuf::from("campaigns/drillship-1to40.toml");
    if local.exists() {
        local
    } else {
        repo_root().join("campaigns/drillship-1to40.toml")
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Run {
            campaign,
            out,
            seeds,
            engine,
            fresh,
            print,
            effects,
            baseline,
            target_ci,
            ci_stats,
            max_seeds,
            shard,
        } => {
            let path = campaign.unwrap_or_else(default_campaign);
            let campaign = load_with_effects(&path, &effects)?;
            let out = out.unwrap_or_else(|| runner::default_out(&campaign.scenario.name));
            let shard = shard
                .map(|s| runner::Shard::parse(&s, &|k| std::env::var(k).ok()))
                .transpose()?;
            if shard.is_some() && baseline.is_some() {
                anyhow::bail!(
                    "--baseline compares a whole run: merge the shards (dpmc merge), then dpmc compare BASE MERGED"
                );
            }
            let backend = engine.backend()?;
            let opts = runner::RunOptions {
                seeds,
                fresh,
                shard,
                stop: Some(stop_flag()?),
                ..runner::RunOptions::new(out.clone())
            };
            let report = match target_ci {
                None => runner::run(&campaign, backend.as_ref(), &opts, &CliMonitor::new())?,
                Some(rel) => {
                    if !(rel > 0.0 && rel.is_finite()) {
                        anyhow::bail!("--target-ci {rel}: give a positive fraction, e.g. 0.05");
                    }
                    let start = seeds.unwrap_or(campaign.scenario.seeds);
                    let target = runner::Target {
                        rel,
                        stats: if ci_stats.is_empty() {
                            runner::Target::DEFAULT_STATS.iter().map(|s| s.to_string()).collect()
                        } else {
                            ci_stats
                        },
                        start,
                        step: start,
                    };
                    runner::run_to_target(
                        &campaign,
                        backend.as_ref(),
                        &opts,
                        &target,
                        max_seeds.max(start),
                        &CliMonitor::new(),
                    )?
                }
            };
            if print {
                use dpmc::stats::summary::SummaryExporter;
                print!(
                    "{}",
                    String::from_utf8(dpmc::stats::summary::MarkdownSummary.export(&report.summary)?)?
                );
            }
            if let Some(base) = baseline {
                regression_check(&base, &out, &[], dpmc::study::regression::DEFAULT_REL_TOL, &[], None)?;
            }
        }
        Command::Merge {
            shards,
            out,
            campaign,
            effects,
        } => {
            let path = match campaign {
                Some(p) => p,
                None => recorded_campaign(&shards)?,
            };
            let c = load_with_effects(&path, &effects)?;
            let m = runner::merge::merge(&shards, &c, &out)?;
            eprintln!(
                "dpmc: merged {} shards ({} realisations) of `{}` into {}",
                m.shards,
                m.realisations,
                c.scenario.name,
                m.out.display()
            );
        }
        Command::Capability {
            campaign,
            out,
            engine,
            shard,
            fresh,
        } => {
            use dpmc::study::capability;
            let c = Campaign::load(&campaign)?;
            let spec = c.spec.capability.clone().unwrap_or_default();
            let shard = shard
                .map(|s| runner::Shard::parse(&s, &|k| std::env::var(k).ok()))
                .transpose()?;
            let backend = engine.backend()?;
            struct Say(std::time::Instant);
            impl capability::Progress for Say {
                fn message(&self, msg: &str) {
                    eprintln!("dpmc: [{:6.1} s] {msg}", self.0.elapsed().as_secs_f64());
                }
            }
            let stop = stop_flag()?;
            let say = Say(std::time::Instant::now());
            let study = capability::run_to_disk(&c, &spec, backend.as_ref(), &say, shard, &out, fresh, Some(&stop))?;
            match shard {
                Some(s) => eprintln!(
                    "dpmc: shard {s} of the capability study written to {}",
                    s.folder(&out).display()
                ),
                None => print!(
                    "{}",
                    capability::to_markdown(&study, &format!("DP capability of {}", c.scenario.name))
                ),
            }
        }
        Command::Compare {
            baseline,
            new,
            stats,
            rel_tol,
            limits,
            out,
        } => regression_check(&baseline, &new, &stats, rel_tol, &limits, out.as_deref())?,
        Command::Check { campaign, seeds } => {
            let c = Campaign::load(&campaign)?;
            let seeds = seeds.unwrap_or(c.scenario.seeds);
            let n = c.realisations(seeds)?.len();
            println!(
                "{}: ok: {} conditions x {seeds} seeds = {n} realisations",
                campaign.display(),
                c.scenario.cases.len()
            );
            let tp_min = c
                .scenario
                .cases
                .iter()
                .filter_map(|k| k.condition.waves.as_ref())
                .map(|w| 2.0 * std::f64::consts::PI / w.spectrum.peak_omega())
                .fold(f64::INFINITY, f64::min);
            let dt = c.scenario.settings.dt;
            println!(
                "  step {dt} s, {} recorded steps{}",
                c.scenario.settings.record_steps(),
                if tp_min.is_finite() {
                    format!(", {:.1} steps per shortest peak period ({tp_min:.3} s)", tp_min / dt)
                } else {
                    String::new()
                }
            );
            for (name, hash) in c.sources().texts.iter().filter(|(n, _)| n.starts_with("data:")) {
                println!("  input {name}: {hash}");
            }
            for (i, e) in c.scenario.cases.iter().enumerate() {
                let l = &e.labels;
                println!(
                    "  {i:4}  {:12} heading {:6.1}  env {:10} wind {:8} gains {}",
                    l.method, l.wave_heading_deg, l.environment, l.wind, l.gain_set
                );
            }
        }
        Command::Info => info(),
        Command::Effects => {
            for e in dpmc::scenario::effects::LIBRARY {
                println!("{} ({:?} stage): {}", e.name, e.stage, e.doc);
                for p in e.params {
                    println!(
                        "    {}.{} = {} (neutral; {} to {} {}{})",
                        e.name,
                        p.name,
                        p.neutral,
                        p.lo,
                        p.hi,
                        p.unit,
                        if p.log { ", log scale" } else { "" }
                    );
                }
            }
        }
        Command::Validate { campaign, data, out } => {
            use dpmc::study::calibrate::compare;
            let (c, items, unc, cpu) = data.load(&campaign)?;
            let seeds: Vec<u32> = (0..data.seeds).collect();
            eprintln!(
                "dpmc: validating {} items of {} with {} seeds per case",
                items.len(),
                data.measured.display(),
                seeds.len()
            );
            let sim = compare::simulate(&c.scenario, &items, &seeds, &cpu, &|_| {})?;
            let cmp = compare::compare(&items, &sim, &unc);
            std::fs::create_dir_all(&out)?;
            dpmc::io::write_atomic(&out.join("validation.csv"), &compare::to_csv(&cmp)?)?;
            let mut md = compare::to_markdown(
                &cmp,
                &format!(
                    "Validation of {} against {}",
                    campaign.display(),
                    data.measured.display()
                ),
            );
            let decay_file = data.measured.parent().unwrap_or(Path::new(".")).join("decay.csv");
            if decay_file.exists() {
                let rows = dpmc::study::calibrate::decay::decay_tests(&c.scenario, &decay_file)?;
                md += &dpmc::study::calibrate::decay::to_markdown(&rows);
            }
            let scale = if c.scenario.to_full_scale.length > 1.0 {
                "model"
            } else {
                "full"
            };
            let plots = compare::plots(&cmp, &out, "validation", scale)?;
            md += &dpmc::report::plot::markdown_links(&plots, &out);
            dpmc::io::write_atomic(&out.join("validation.md"), md.as_bytes())?;
            print!("{md}");
        }
        Command::Twin {
            campaign,
            items,
            uncertainty,
            effects,
            seeds,
            seed_offset,
            noise,
            out,
            threads,
        } => {
            use dpmc::study::calibrate::twin;
            let (c, mut items, _) = load_data(&campaign, &items, uncertainty.as_deref(), &effects, &[])?;
            let all = items.len();
            items.retain(|i| dpmc::study::calibrate::compare::case_of(&c.scenario, i).is_ok());
            if items.is_empty() {
                anyhow::bail!("no item of the measured file has a case in {}", campaign.display());
            }
            if items.len() < all {
                eprintln!(
                    "dpmc: {} of {all} items have a case in this campaign; the twin has those",
                    items.len()
                );
            }
            let noise = match noise.as_str() {
                "none" => None,
                "paper" => Some(seed_offset),
                other => anyhow::bail!("--noise {other}: use `none` or `paper`"),
            };
            let seeds: Vec<u32> = (seed_offset..seed_offset + seeds).collect();
            let values = twin::twin_values(&c.scenario, &items, &seeds, &CpuBackend::new(threads)?, noise)?;
            let sea = format!(
                "campaign seed {} wave seeds {seed_offset}-{}",
                c.scenario.settings.campaign_seed,
                seed_offset + seeds.len() as u32 - 1
            );
            dpmc::io::write_atomic(&out, &twin::to_csv(&items, &values, &sea)?)?;
            eprintln!("dpmc: wrote {} twin items to {}", items.len(), out.display());
        }
        Command::Diagnose { campaign, data, out } => {
            use dpmc::study::calibrate::{compare, diagnose};
            let (c, items, unc, cpu) = data.load(&campaign)?;
            let opts = diagnose::Options {
                seeds: (0..data.seeds).collect(),
                ..Default::default()
            };
            let started = std::time::Instant::now();
            let d = diagnose::diagnose(&c.scenario, &items, &unc, &cpu, &opts, &|msg| {
                eprintln!("dpmc: [{:6.1} s] {msg}", started.elapsed().as_secs_f64())
            })?;
            std::fs::create_dir_all(&out)?;
            let effects: Vec<_> = d.effects.iter().map(|f| f.applied.clone()).collect();
            let calibrated = calibrated_campaign(&c, &effects);
            dpmc::io::write_atomic(&out.join("calibrated.toml"), calibrated.as_bytes())?;
            // Rerun with fresh seeds, base and calibrated, to show the gap shrink.
            let fresh: Vec<u32> = (50_000..50_000 + data.seeds).collect();
            let recal = Campaign::from_str(&calibrated, &out)?;
            let before = compare::compare(
                &items,
                &compare::simulate(&c.scenario, &items, &fresh, &cpu, &|_| {})?,
                &unc,
            );
            let after = compare::compare(
                &items,
                &compare::simulate(&recal.scenario, &items, &fresh, &cpu, &|_| {})?,
                &unc,
            );
            let mut json = serde_json::to_value(&d)?;
            json["fresh_seeds"] = serde_json::json!({ "gap_before": before.chi2, "gap_after": after.chi2 });
            dpmc::io::write_atomic(&out.join("diagnosis.json"), &serde_json::to_vec_pretty(&json)?)?;
            let mut md = diagnose::to_markdown(
                &d,
                &format!(
                    "Diagnosis of {} against {}",
                    campaign.display(),
                    data.measured.display()
                ),
            );
            md += &format!(
                "\n## Rerun of `calibrated.toml` with fresh seeds\n\nGap mean(z^2): {:.2} before, {:.2} after.\n",
                before.chi2, after.chi2
            );
            let scale = if c.scenario.to_full_scale.length > 1.0 {
                "model"
            } else {
                "full"
            };
            let mut plots = compare::plot_z(&before, &after, &out.join("gap-before-after"))?;
            plots.extend(compare::plots(&before, &out, "before", scale)?);
            plots.extend(compare::plots(&after, &out, "after", scale)?);
            md += &dpmc::report::plot::markdown_links(&plots, &out);
            dpmc::io::write_atomic(&out.join("diagnosis.md"), md.as_bytes())?;
            print!("{md}");
        }
        Command::Bench {
            backend,
            adapter,
            threads,
            realisations,
            repeats,
            no_baseline,
        } => {
            let reference = bench::reference_campaign(&repo_root())?.scenario;
            let base = bench::baseline(&reference);
            let (comps, base_comps) = (bench::components(&reference), bench::components(&base));
            let cpu = CpuBackend::new(threads)?;
            if backend == BackendChoice::Cpu {
                let r = realisations.unwrap_or(48 * cpu.threads() as u32);
                if !no_baseline {
                    let t = bench::time_backend(&base, &cpu, r, repeats)?;
                    println!(
                        "baseline (previous engine: 200 components summed every step): {}",
                        bench::line("cpu", cpu.threads(), base_comps, &t)
                    );
                }
                let t = bench::time_backend(&reference, &cpu, r, repeats)?;
                println!("{}", bench::line("cpu", cpu.threads(), comps, &t));
            } else {
                let pick = match adapter {
                    Some(name) => AdapterChoice::Named(name),
                    None => AdapterChoice::Hardware,
                };
                let ctx = GpuContext::new(&pick)?;
                let r = realisations.unwrap_or(10_000);
                eprintln!("bench on {}", ctx.describe());
                if !no_baseline {
                    let rc = (4 * cpu.threads() as u32).min(r);
                    let t = bench::time_backend(&reference, &cpu, rc, 1)?;
                    println!(
                        "baseline (CPU reference, same run): {}",
                        bench::line("cpu", cpu.threads(), comps, &t)
                    );
                }
                let (t, how) = bench::time_gpu(&reference, &ctx, r, repeats)?;
                println!("{} timing={how}", bench::line("gpu", 0, comps, &t));
            }
        }
    }
    Ok(())
}

fn info() {
    let adapters = dpmc::backend::gpu::adapters();
    if adapters.is_empty() {
        println!("wgpu sees no adapter: no Vulkan/Metal/DX12/GL driver is installed or visible.");
        println!("  On a GPU server install the vendor's Vulkan ICD (NVIDIA: nvidia_icd.json); for a software");
        println!("  adapter install mesa-vulkan-drivers (lavapipe). `--backend auto` runs on the CPU.");
        return;
    }
    for a in &adapters {
        let i = a.get_info();
        let l = a.limits();
        let hw = dpmc::backend::gpu::is_hardware(&i);
        println!(
            "{} [{:?}, {:?}] driver: {} {}",
            i.name, i.device_type, i.backend, i.driver, i.driver_info
        );
        println!(
            "  max storage binding {} MiB, max buffer {} MiB, max workgroups/dim {}, max invocations/workgroup {}, timestamps: {}",
            l.max_storage_buffer_binding_size >> 20,
            l.max_buffer_size >> 20,
            l.max_compute_workgroups_per_dimension,
            l.max_compute_invocations_per_workgroup,
            a.features().contains(wgpu::Features::TIMESTAMP_QUERY)
        );
        if hw {
            println!("  used by --backend gpu and --backend auto");
        } else {
            println!(
                "  software adapter: slower than the CPU path, used only with --adapter {:?}",
                i.name.split_whitespace().next().unwrap_or("")
            );
        }
    }
    if !adapters.iter().any(|a| dpmc::backend::gpu::is_hardware(&a.get_info())) {
        println!("no hardware GPU: `--backend auto` runs on the CPU.");
    }
}

/// A regression check failed: statistics moved (exit code 1, unlike other errors).
#[derive(Debug, thiserror::Error)]
#[error("{0} check(s) failed: statistics moved beyond their tolerance or limits exceeded")]
struct Regressed(usize);

/// `dpmc compare`: print the table, write it to `out`, fail with [`Regressed`] when moved.
fn regression_check(
    base: &Path,
    new: &Path,
    stats: &[String],
    rel_tol: f64,
    limits: &[String],
    out: Option<&Path>,
) -> anyhow::Result<()> {
    use dpmc::study::regression;
    let checks = stats
        .iter()
        .map(|s| regression::parse_check(s, rel_tol))
        .collect::<Result<Vec<_>, _>>()?;
    let limits = limits
        .iter()
        .map(|s| regression::parse_limit(s))
        .collect::<Result<Vec<_>, _>>()?;
    let mut c = regression::compare(base, new, &checks)?;
    c.limits = regression::check_limits(new, &limits)?;
    let md = format!(
        "# dpmc compare

Baseline {}, new {}. A statistic moved when |new - baseline| > tol |baseline| + sqrt(h_b^2 + h_n^2), h the 95% half-widths.

{}",
        base.display(),
        new.display(),
        c.to_markdown()
    );
    print!("{md}");
    if let Some(path) = out {
        dpmc::io::write_atomic(path, md.as_bytes())?;
    }
    let moved = c.failures();
    if moved > 0 {
        return Err(Regressed(moved).into());
    }
    Ok(())
}

/// An error and its causes, each said once: a cause whose text the message already contains
/// (an I/O error quoted by the error that wraps it) is not repeated.
fn error_text(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let c = cause.to_string();
        if !text.contains(&c) {
            if !text.is_empty() {
                text += ": ";
            }
            text += &c;
        }
    }
    text
}

fn main() -> ExitCode {
    // Mesa's Vulkan loader complains on every adapter query when XDG_RUNTIME_DIR is unset (as on
    // headless servers); it only needs a writable folder. Set before any thread starts.
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        std::env::set_var("XDG_RUNTIME_DIR", std::env::temp_dir());
    }
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.downcast_ref::<Regressed>().is_some() => {
            eprintln!("dpmc: {e}");
            ExitCode::from(1)
        }
        Err(e) if e.downcast_ref::<runner::Interrupted>().is_some() => {
            let cmd: Vec<String> = std::env::args().collect();
            eprintln!("dpmc: {e}\ndpmc: resume with: {}", cmd.join(" "));
            ExitCode::from(STOPPED)
        }
        Err(e) => {
            eprintln!("Error: {}", error_text(&e));
            ExitCode::from(2)
        }
    }
}

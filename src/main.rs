//! The `dpmc` command line: parse -> validate into a campaign -> run on a backend -> report.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};

use dpmc::backend::cpu::CpuBackend;
use dpmc::backend::gpu::{AdapterChoice, GpuBackend, GpuContext};
use dpmc::backend::{Backend, WithFallback};
use dpmc::campaign::Campaign;
use dpmc::run::{Monitor, RunPlan, RunReport};
use dpmc::{bench, run as runner};

/// The command line's view of a run: a progress bar on stderr and a line at each end.
struct CliMonitor {
    bar: indicatif::ProgressBar,
}

impl CliMonitor {
    fn new() -> Self {
        let bar = indicatif::ProgressBar::new(0);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} realisations  {per_sec}  elapsed {elapsed}  left {eta}",
            )
            .unwrap(),
        );
        Self { bar }
    }
}

impl Monitor for CliMonitor {
    fn planned(&self, p: &RunPlan) {
        eprintln!(
            "dpmc: campaign `{}`: {} conditions x {} seeds = {} realisations ({} already done) on {}",
            p.name, p.cases, p.seeds, p.realisations, p.resumed, p.backend
        );
        self.bar.set_length(p.realisations as u64);
        self.bar.set_position(p.resumed as u64);
    }
    fn advanced(&self, n: u64) {
        self.bar.inc(n);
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
    }
}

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
        Ok(Box::new(GpuBackend {
            context: GpuContext::new(&pick)?,
        }))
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
        /// Output folder for realisations.csv, summary.csv and manifest.toml.
        #[arg(long, default_value = "results/drillship")]
        out: PathBuf,
        /// Wave seeds per condition (overrides the campaign's `seeds`).
        #[arg(long)]
        seeds: Option<u32>,
        /// Worker threads (0 = all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
        backend: BackendChoice,
        /// Use the wgpu adapter whose name contains this text (e.g. "llvmpipe", "H100").
        #[arg(long)]
        adapter: Option<String>,
        /// Discard partial results of an interrupted run in --out instead of resuming them.
        #[arg(long)]
        fresh: bool,
        /// Print the summary table when done.
        #[arg(long)]
        print: bool,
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
            threads,
            backend,
            adapter,
            fresh,
            print,
        } => {
            let path = campaign.unwrap_or_else(default_campaign);
            let campaign = Campaign::load(&path)?;
            let backend = make_backend(backend, adapter.as_deref(), threads)?;
            let report = runner::run(
                &campaign,
                backend.as_ref(),
                &runner::RunOptions {
                    out: out.clone(),
                    seeds,
                    fresh,
                },
                &CliMonitor::new(),
            )?;
            if print {
                use dpmc::summary::SummaryExporter;
                print!(
                    "{}",
                    String::from_utf8(dpmc::summary::MarkdownSummary.export(&report.summary)?)?
                );
            }
        }
        Command::Check { campaign, seeds } => {
            let c = Campaign::load(&campaign)?;
            let seeds = seeds.unwrap_or(c.scenario.seeds);
            let n = c.realisations(seeds)?.len();
            println!(
                "{}: ok: {} conditions x {seeds} seeds = {n} realisations",
                campaign.display(),
                c.scenario.cases.len()
            );
            for (i, e) in c.scenario.cases.iter().enumerate() {
                let l = &e.labels;
                println!(
                    "  {i:4}  {:12} heading {:6.1}  env {:10} wind {:8} gains {}",
                    l.method, l.wave_heading_deg, l.environment, l.wind, l.gain_set
                );
            }
        }
        Command::Info => info(),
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

fn main() -> ExitCode {
    // Mesa's Vulkan loader complains on every adapter query when XDG_RUNTIME_DIR is unset (as on
    // headless servers); it only needs a writable folder. Set before any thread starts.
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        std::env::set_var("XDG_RUNTIME_DIR", std::env::temp_dir());
    }
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("Error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

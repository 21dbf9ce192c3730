//! The `dpmc` command line: parse -> validate into a campaign -> run on a backend -> report.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};

use dpmc::backend::cpu::CpuBackend;
use dpmc::backend::Backend;
use dpmc::campaign::Campaign;
use dpmc::{bench, runner};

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

#[derive(Clone, Copy, Debug, ValueEnum)]
enum BackendChoice {
    Cpu,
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
        #[arg(long, value_enum, default_value_t = BackendChoice::Cpu)]
        backend: BackendChoice,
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
    /// Benchmark the reference configuration (3 h full scale, 200 components, DP).
    Bench {
        #[arg(long, value_enum, default_value_t = BackendChoice::Cpu)]
        backend: BackendChoice,
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Realisations to time (default: 2 per thread).
        #[arg(long)]
        realisations: Option<u32>,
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
            fresh,
            print,
        } => {
            let path = campaign.unwrap_or_else(default_campaign);
            let campaign = Campaign::load(&path)?;
            let backend: Box<dyn Backend> = match backend {
                BackendChoice::Cpu => Box::new(CpuBackend::new(threads)?),
            };
            let summary = runner::run(
                &campaign,
                backend.as_ref(),
                &runner::RunOptions {
                    out,
                    seeds,
                    fresh,
                    progress: true,
                },
            )?;
            if print {
                print!("{summary}");
            }
        }
        Command::Check { campaign, seeds } => {
            let c = Campaign::load(&campaign)?;
            let seeds = seeds.unwrap_or(c.spec.campaign.seeds);
            let n = dpmc::matrix::expand(&c, seeds)?.len();
            println!(
                "{}: ok: {} conditions x {seeds} seeds = {n} realisations",
                campaign.display(),
                c.conditions.len()
            );
            for (i, e) in c.conditions.iter().enumerate() {
                let l = &e.labels;
                println!(
                    "  {i:4}  {:12} heading {:6.1}  env {:10} wind {:8} gains {}",
                    l.method, l.wave_heading_deg, l.environment, l.wind, l.gain_set
                );
            }
        }
        Command::Bench {
            backend,
            threads,
            realisations,
            no_baseline,
        } => {
            let campaign = bench::reference_campaign(&repo_root())?;
            let cpu = match backend {
                BackendChoice::Cpu => CpuBackend::new(threads)?,
            };
            let r = realisations.unwrap_or(2 * cpu.threads() as u32);
            let comps = campaign.spec.waves.as_ref().map_or(0, |w| w.components);
            if !no_baseline {
                let mut base = campaign.clone();
                base.settings.exact_wave_sums = true;
                let (s, steps) = bench::time_backend(&base, &cpu, r)?;
                println!(
                    "baseline (sin/cos per component per step): {}",
                    bench::line("cpu", cpu.threads(), r, steps, comps, s)
                );
            }
            let (s, steps) = bench::time_backend(&campaign, &cpu, r)?;
            println!("{}", bench::line("cpu", cpu.threads(), r, steps, comps, s));
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("Error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

//! `dpmc bench`: throughput of the reference configuration, with its baseline in the same run.

use super::args::{BackendChoice, BenchArgs, GpuFft, Simd};
use super::progress::CliProgress;
use dpmc::backend::gpu::AdapterChoice;
use dpmc::campaign::Campaign;
use dpmc::model::lanes::Build;
use dpmc::study::bench;

pub fn run(a: BenchArgs) -> super::Done {
    let repo = super::builtin::data_root()?;
    let text = bench::reference_campaign(&repo.join("data/vessels/drillship-1to40.toml"));
    let reference = Campaign::from_str(&text, &repo)?.scenario;
    let gpu = (a.backend != BackendChoice::Cpu).then(|| match a.adapter {
        Some(name) => AdapterChoice::Named(name),
        None => AdapterChoice::Hardware,
    });
    let opts = bench::Options {
        gpu,
        threads: a.threads,
        realisations: a.realisations,
        repeats: a.repeats,
        baseline: !a.no_baseline,
        fft_tile: match a.gpu_fft {
            GpuFft::Auto => None,
            GpuFft::FourStep => Some(dpmc::backend::gpu::signals::TILE),
            GpuFft::Stockham => Some(1),
        },
        lanes_build: match a.simd {
            Simd::Auto => None,
            Simd::Avx512 => Some(Build::Avx512),
            Simd::Avx2 => Some(Build::Avx2),
            Simd::Portable => Some(Build::Portable),
        },
    };
    for line in bench::run(&reference, &opts, &CliProgress::new())? {
        println!("{line}");
    }
    Ok(())
}

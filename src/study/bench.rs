//! `dpmc bench`: the reference configuration (the drillship at full scale, a 3-hour realisation,
//! the DP method, beam seas and beam wind), timed on a backend with repeats (min and median), and
//! a baseline computed in the same run: the previous engine's sea, 200 random-frequency
//! components summed directly every step. Throughput is realisation-steps per second.

use std::path::Path;
use std::time::Instant;

use crate::backend::{Backend, BackendError};
use crate::model::Synthesis;
use crate::scenario::matrix::Realisation;
use crate::scenario::Scenario;

/// The reference campaign's text: the drillship (vessel file `vessel`) at full scale, one
/// condition. The command line resolves it into the reference scenario.
pub fn reference_campaign(vessel: &Path) -> String {
    format!(
        r#"
vessel = "{vessel}"
methods = ["dp"]
headings_deg = [90.0]
gain_sets = ["dp"]
[campaign]
name = "bench-reference"
seed = 1
seeds = 1
scale = "full"
lambda = 40.0
g = 9.808
[time]
dt_s = 0.31623
duration_s = 10800.0
warmup_s = 0.0
[waves]
hs_m = 3.66
tp_s = 9.7
gamma = 3.3
[[environment]]
name = "beam"
wind = {{ label = "beam", speed_mps = 11.32, direction_deg = 90.0 }}
"#,
        vessel = vessel.display()
    )
}

/// The baseline: the reference with the previous engine's sea (200 components, direct sums).
pub fn baseline(reference: &Scenario) -> Scenario {
    let mut s = reference.clone();
    s.settings.synthesis = Synthesis::DirectSum;
    for c in &mut s.cases {
        if let Some(w) = c.condition.waves.as_mut() {
            w.components = Some(200);
        }
    }
    s
}

/// Wave components of the reference's first case (the record's grid in its band).
pub fn components(scenario: &Scenario) -> usize {
    let st = crate::model::sim::start(
        scenario.vessel_of(0),
        &scenario.cases[0].condition,
        &scenario.settings,
        0,
    );
    st.waves.map_or(0, |h| h.bins.len())
}

/// Wave seeds 0..n of the reference's single condition.
pub fn reference_batch(n: u32) -> Vec<Realisation> {
    (0..n)
        .map(|seed| Realisation {
            index: seed as u64,
            case: 0,
            seed,
        })
        .collect()
}

/// Timings of `repeats` runs of `realisations` realisations.
#[derive(Clone, Debug)]
pub struct Timing {
    pub realisations: u32,
    pub steps: u64,
    pub seconds: Vec<f64>,
}

impl Timing {
    pub fn min(&self) -> f64 {
        self.seconds.iter().cloned().fold(f64::INFINITY, f64::min)
    }
    pub fn median(&self) -> f64 {
        let mut v = self.seconds.clone();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    }
    /// Realisation-steps per second at a given time.
    pub fn rate(&self, seconds: f64) -> f64 {
        self.realisations as f64 * self.steps as f64 / seconds
    }
}

/// Time `realisations` realisations on `backend`, `repeats` times.
pub fn time_backend(
    scenario: &Scenario,
    backend: &dyn Backend,
    realisations: u32,
    repeats: usize,
) -> Result<Timing, BackendError> {
    let batch = reference_batch(realisations);
    let mut seconds = Vec::new();
    for _ in 0..repeats.max(1) {
        let start = Instant::now();
        backend.run(scenario, &batch, &|_| {})?;
        seconds.push(start.elapsed().as_secs_f64());
    }
    Ok(Timing {
        realisations,
        steps: scenario.settings.total_steps(),
        seconds,
    })
}

/// Time `realisations` realisations on a GPU context: (timing, how it was timed, the median
/// seconds of the signals pass; the rest is the time loop).
pub fn time_gpu(
    scenario: &Scenario,
    ctx: &crate::backend::gpu::GpuContext,
    realisations: u32,
    repeats: usize,
) -> Result<(Timing, &'static str, f64), BackendError> {
    let batch = reference_batch(realisations);
    let (mut seconds, mut signals) = (Vec::new(), Vec::new());
    let mut how = "wall";
    for _ in 0..repeats.max(1) {
        let (_, t) = ctx.run_timed(scenario, &batch)?;
        seconds.push(t.seconds);
        signals.push(t.signals_seconds);
        how = t.how;
    }
    signals.sort_by(f64::total_cmp);
    let signals_median = signals[signals.len() / 2];
    Ok((
        Timing {
            realisations,
            steps: scenario.settings.total_steps(),
            seconds,
        },
        how,
        signals_median,
    ))
}

/// A benchmark line: median and min throughput.
pub fn line(backend: &str, threads: usize, components: usize, t: &Timing) -> String {
    format!(
        "bench backend={backend} threads={threads} realisations={} steps={} components={components} repeats={} seconds_median={:.3} seconds_min={:.3} realisation_steps_per_s={:.4e} realisation_steps_per_s_best={:.4e}",
        t.realisations,
        t.steps,
        t.seconds.len(),
        t.median(),
        t.min(),
        t.rate(t.median()),
        t.rate(t.min())
    )
}

/// What `dpmc bench` measures.
#[derive(Clone, Debug)]
pub struct Options {
    /// The GPU adapter to time (`None`: the CPU path).
    pub gpu: Option<crate::backend::gpu::AdapterChoice>,
    pub threads: usize,
    /// Realisations to time (default: 48 per thread on the CPU, 10,000 on a GPU).
    pub realisations: Option<u32>,
    pub repeats: usize,
    /// Time the baseline in the same run (the previous engine on the CPU; the CPU reference
    /// beside a GPU).
    pub baseline: bool,
    /// The GPU's FFT: the longest transform in workgroup memory (`GpuContext::fft_tile`; 1 for
    /// the Stockham stages); `None`: the adapter's default.
    pub fft_tile: Option<usize>,
    /// The lanes engine's build (`None`: the widest this CPU runs).
    pub lanes_build: Option<crate::model::lanes::Build>,
}

/// Run the benchmark of `reference` (the scenario of [`reference_campaign`]): the lines to
/// print, the baseline first. `progress` is told which GPU is timed.
pub fn run(
    reference: &Scenario,
    opts: &Options,
    progress: &dyn crate::progress::Progress,
) -> Result<Vec<String>, BackendError> {
    let base = baseline(reference);
    let (comps, base_comps) = (components(reference), components(&base));
    let mut cpu = crate::backend::cpu::CpuBackend::new(opts.threads)?;
    if let Some(build) = opts.lanes_build {
        cpu = cpu.on_build(build)?;
    }
    let mut lines = Vec::new();
    let Some(pick) = &opts.gpu else {
        let r = opts.realisations.unwrap_or(48 * cpu.threads() as u32);
        if opts.baseline {
            let t = time_backend(&base, &cpu, r, opts.repeats)?;
            lines.push(format!(
                "baseline (previous engine: 200 components summed every step): {}",
                line("cpu", cpu.threads(), base_comps, &t)
            ));
            let scalar = crate::backend::cpu::CpuBackend::reference(opts.threads)?;
            let t = time_backend(reference, &scalar, r, opts.repeats)?;
            lines.push(format!(
                "baseline (reference engine: one realisation at a time, scalar f64): {}",
                line("cpu-reference", scalar.threads(), comps, &t)
            ));
        }
        let t = time_backend(reference, &cpu, r, opts.repeats)?;
        lines.push(format!(
            "{} engine=lanes build={}",
            line("cpu", cpu.threads(), comps, &t),
            cpu.build().name()
        ));
        return Ok(lines);
    };
    let mut ctx = crate::backend::gpu::GpuContext::new(pick)?;
    if let Some(tile) = opts.fft_tile {
        ctx.fft_tile = tile;
    }
    let fft = match crate::backend::gpu::signals::four_step_split(
        crate::model::waves::fft_len(reference.settings.total_steps()),
        ctx.fft_tile,
    ) {
        Some(_) => "four-step",
        None => "stockham",
    };
    let r = opts.realisations.unwrap_or(10_000);
    progress.message(&format!("bench on {}", ctx.describe()));
    if opts.baseline {
        let rc = (4 * cpu.threads() as u32).min(r);
        let t = time_backend(reference, &cpu, rc, 1)?;
        lines.push(format!(
            "baseline (CPU, lanes engine, same run): {}",
            line("cpu", cpu.threads(), comps, &t)
        ));
    }
    let (t, how, signals) = time_gpu(reference, &ctx, r, opts.repeats)?;
    lines.push(format!(
        "{} timing={how} fft={fft} signals_seconds_median={signals:.3} loop_seconds_median={:.3}",
        line("gpu", 0, comps, &t),
        t.median() - signals
    ));
    Ok(lines)
}

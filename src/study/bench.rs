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
    /// Per repeat, where the OS reports it: this process's CPU seconds (user + system, all its
    /// threads) and the seconds the hypervisor took from this machine's CPUs (`steal`).
    pub clock: Vec<Option<CpuSpent>>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

impl Timing {
    pub fn min(&self) -> f64 {
        self.seconds.iter().cloned().fold(f64::INFINITY, f64::min)
    }
    pub fn median(&self) -> f64 {
        median(self.seconds.clone())
    }
    /// Realisation-steps per second at a given time.
    pub fn rate(&self, seconds: f64) -> f64 {
        self.realisations as f64 * self.steps as f64 / seconds
    }
    /// Median over the repeats of the process's CPU seconds and of the share (%) of the
    /// machine's CPU time the hypervisor stole; `None` where the OS does not say.
    pub fn cpu(&self) -> Option<(f64, f64)> {
        let c: Vec<CpuSpent> = self.clock.iter().copied().collect::<Option<_>>()?;
        if c.is_empty() {
            return None;
        }
        let stolen = c
            .iter()
            .zip(&self.seconds)
            .map(|(c, &s)| 100.0 * c.steal_s / (s * c.cpus.max(1) as f64));
        Some((
            median(c.iter().map(|c| c.process_s).collect()),
            median(stolen.collect()),
        ))
    }
}

/// CPU time spent between two readings of [`cpu_now`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CpuSpent {
    pub process_s: f64,
    pub steal_s: f64,
    /// The machine's CPUs that `/proc/stat` counts steal over (its `cpuN` lines; a cgroup's or
    /// an affinity mask's share of them is not what the hypervisor steals from).
    pub cpus: usize,
}

/// This process's CPU seconds so far (`getrusage`: user + system of every thread) and the
/// machine's steal seconds so far (the `steal` column of `/proc/stat`'s `cpu` line, in clock
/// ticks, summed over its CPUs: time a virtual machine's CPUs were ready to run and the
/// hypervisor ran something else). `None` off Linux.
pub fn cpu_now() -> Option<CpuSpent> {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: getrusage writes one plain struct that we own.
        let mut u: libc::rusage = unsafe { std::mem::zeroed() };
        if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) } != 0 {
            return None;
        }
        let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
        // SAFETY: sysconf reads a constant.
        let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
        let stat = std::fs::read_to_string("/proc/stat").ok()?;
        let (steal, cpus) = steal_ticks(&stat)?;
        Some(CpuSpent {
            process_s: secs(u.ru_utime) + secs(u.ru_stime),
            steal_s: steal as f64 / hz.max(1) as f64,
            cpus,
        })
    }
    #[cfg(not(target_os = "linux"))]
    {
        None
    }
}

/// The steal ticks of `/proc/stat`'s aggregate `cpu` line (its 8th number: user nice system
/// idle iowait irq softirq steal, proc(5); 0 where a kernel too old to count steal stops sooner)
/// and the number of CPUs it sums (the `cpuN` lines).
fn steal_ticks(stat: &str) -> Option<(u64, usize)> {
    let line = stat.lines().find(|l| l.starts_with("cpu "))?;
    let n: Vec<u64> = line.split_whitespace().skip(1).map_while(|x| x.parse().ok()).collect();
    let cpus = stat
        .lines()
        .filter(|l| {
            l.strip_prefix("cpu")
                .is_some_and(|r| r.starts_with(|c: char| c.is_ascii_digit()))
        })
        .count();
    (n.len() >= 4).then(|| (n.get(7).copied().unwrap_or(0), cpus))
}

impl CpuSpent {
    fn since(self, start: CpuSpent) -> CpuSpent {
        CpuSpent {
            process_s: self.process_s - start.process_s,
            steal_s: self.steal_s - start.steal_s,
            cpus: self.cpus,
        }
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
    let (mut seconds, mut clock) = (Vec::new(), Vec::new());
    for _ in 0..repeats.max(1) {
        let (start, cpu) = (Instant::now(), cpu_now());
        backend.run(scenario, &batch, &|_| {})?;
        seconds.push(start.elapsed().as_secs_f64());
        clock.push(cpu.zip(cpu_now()).map(|(a, b)| b.since(a)));
    }
    Ok(Timing {
        realisations,
        steps: scenario.settings.total_steps(),
        seconds,
        clock,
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
    let (mut seconds, mut signals, mut clock) = (Vec::new(), Vec::new(), Vec::new());
    let mut how = "wall";
    for _ in 0..repeats.max(1) {
        let cpu = cpu_now();
        let (_, t) = ctx.run_timed(scenario, &batch)?;
        clock.push(cpu.zip(cpu_now()).map(|(a, b)| b.since(a)));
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
            clock,
        },
        how,
        signals_median,
    ))
}

/// A benchmark line: median and min throughput, then (where the OS says) the median CPU
/// seconds of the process and the median share of the machine's CPU time stolen by a
/// hypervisor: a virtual machine's wall-clock throughput falls with its steal, not with the code.
pub fn line(backend: &str, threads: usize, components: usize, t: &Timing) -> String {
    let cpu = t.cpu().map_or(String::new(), |(process, steal)| {
        format!(" cpu_seconds_median={process:.3} steal_percent_median={steal:.1}")
    });
    format!(
        "bench backend={backend} threads={threads} realisations={} steps={} components={components} repeats={} seconds_median={:.3} seconds_min={:.3} realisation_steps_per_s={:.4e} realisation_steps_per_s_best={:.4e}{cpu}",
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
        let mut baselines = Vec::new();
        if opts.baseline {
            let t = time_backend(&base, &cpu, r, opts.repeats)?;
            lines.push(format!(
                "baseline (previous engine: 200 components summed every step): {}",
                line("cpu", cpu.threads(), base_comps, &t)
            ));
            baselines.push(("previous_engine", t));
            let scalar = crate::backend::cpu::CpuBackend::reference(opts.threads)?;
            let t = time_backend(reference, &scalar, r, opts.repeats)?;
            lines.push(format!(
                "baseline (reference engine: one realisation at a time, scalar f64): {}",
                line("cpu-reference", scalar.threads(), comps, &t)
            ));
            baselines.push(("reference_engine", t));
        }
        let t = time_backend(reference, &cpu, r, opts.repeats)?;
        // Same-run ratios of the medians: what survives a machine whose speed wanders.
        let ratios: String = baselines
            .iter()
            .map(|(name, b)| format!(" vs_{name}={:.2}x", t.rate(t.median()) / b.rate(b.median())))
            .collect();
        lines.push(format!(
            "{} engine=lanes build={}{ratios}",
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The steal column is the 8th number of the aggregate line, whatever follows it, summed
    /// over the `cpuN` lines; a kernel that lists only four columns counts no steal.
    #[test]
    fn steal_is_read_from_the_aggregate_cpu_line() {
        let stat = "cpu  4705 150 1120 16250 520 0 26 377 0 0\ncpu0 2300 70 560 8100 260 0 13 190 0 0\ncpu1 2405 80 560 8150 260 0 13 187 0 0\nintr 1\ncpufreq 0\n";
        assert_eq!(steal_ticks(stat), Some((377, 2)));
        assert_eq!(steal_ticks("cpu  1 2 3 4\ncpu0 1 2 3 4\n"), Some((0, 1)));
        assert_eq!(steal_ticks("cpu0 1 2 3 4 5 6 7 8\n"), None);
    }

    /// A thread that spins for 0.2 s of its own CPU time shows at least that in the process's
    /// CPU seconds, and no more CPU than the wall clock allows the machine's cores.
    #[cfg(target_os = "linux")]
    #[test]
    fn the_process_cpu_clock_counts_a_busy_thread() {
        let (t0, c0) = (Instant::now(), cpu_now().expect("getrusage and /proc/stat on Linux"));
        let mut x = 1.0f64;
        while cpu_now().unwrap().since(c0).process_s < 0.2 {
            for _ in 0..10_000 {
                x = std::hint::black_box(x * 1.000_000_1);
            }
        }
        let spent = cpu_now().unwrap().since(c0);
        let wall = t0.elapsed().as_secs_f64();
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get()) as f64;
        assert!(
            spent.process_s >= 0.2 && spent.process_s <= wall * cores + 0.02,
            "{spent:?} in {wall} s"
        );
        assert!(spent.steal_s >= 0.0, "{spent:?}");
    }
}

//! `dpmc bench`: the reference configuration (the drillship at full scale, a 3-hour realisation,
//! 200 wave components, the DP method, beam seas), timed on a backend, with a baseline computed
//! in the same run: the same physics with the wave sums evaluated by one sin/cos per component
//! per step instead of the phasor recurrence.

use std::path::Path;
use std::time::Instant;

use crate::backend::Backend;
use crate::campaign::Campaign;
use crate::matrix::Realisation;
use crate::scenario::Scenario;

/// The reference campaign text: the drillship campaign at full scale, one condition.
pub fn reference_campaign(repo: &Path) -> anyhow::Result<Campaign> {
    let text = format!(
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
components = 200
[[environment]]
name = "beam"
wind = {{ label = "beam", speed_mps = 11.32, direction_deg = 90.0 }}
"#,
        vessel = repo.join("data/vessels/drillship-1to40.toml").display()
    );
    Ok(Campaign::from_str(&text, repo)?)
}

/// Wave seeds 0..n of the reference's single condition.
fn reference_batch(n: u32) -> Vec<Realisation> {
    (0..n)
        .map(|seed| Realisation {
            index: seed as u64,
            condition: 0,
            seed,
        })
        .collect()
}

/// Time `realisations` realisations of the reference on `backend`; returns (seconds, steps).
pub fn time_backend(scenario: &Scenario, backend: &dyn Backend, realisations: u32) -> anyhow::Result<(f64, u64)> {
    let batch = reference_batch(realisations);
    let start = Instant::now();
    backend.run(scenario, &batch, &|_| {})?;
    let secs = start.elapsed().as_secs_f64();
    let steps = scenario.settings.warmup_steps() + scenario.settings.record_steps();
    Ok((secs, steps))
}

/// The benchmark's last line.
pub fn line(backend: &str, threads: usize, realisations: u32, steps: u64, components: usize, seconds: f64) -> String {
    format!(
        "bench backend={backend} threads={threads} realisations={realisations} steps={steps} components={components} seconds={seconds:.3} realisation_steps_per_s={:.4e}",
        realisations as f64 * steps as f64 / seconds
    )
}

/// Time `realisations` realisations on a GPU context: (GPU seconds, steps, how it was timed).
pub fn time_gpu(
    scenario: &Scenario,
    ctx: &crate::backend::gpu::GpuContext,
    realisations: u32,
) -> anyhow::Result<(f64, u64, &'static str)> {
    let batch = reference_batch(realisations);
    let (_, secs, how) = ctx.run_timed(scenario, &batch)?;
    let steps = scenario.settings.warmup_steps() + scenario.settings.record_steps();
    Ok((secs, steps, how))
}

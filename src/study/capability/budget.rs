//! The budget of a capability study before it runs (`dpmc capability --dry-run`): how many
//! realisations and realisation-steps the bisection can take, and the wall time at the rate a
//! short pilot measures on the chosen backend.

use super::Plan;
use crate::backend::{Backend, BackendError};
use crate::scenario::matrix::numbered;

/// What a study will cost: bounds, since the seeds each decision takes depend on the results.
#[derive(Clone, Debug)]
pub struct Budget {
    /// (configuration, heading) units, and the numbers of the table.
    pub units: usize,
    pub numbers: usize,
    /// Numbers the bisection visits per unit: floor and ceil of log2(numbers + 1).
    pub visits: [usize; 2],
    /// Seeds per visited number: at least `seeds`, at most `max_seeds`.
    pub seeds: [u32; 2],
    /// Realisations and realisation-steps, fewest and most.
    pub realisations: [u64; 2],
    pub steps: [u64; 2],
    /// The pilot: realisations run and the measured realisation-steps per second.
    pub pilot_realisations: usize,
    pub steps_per_second: f64,
}

impl Budget {
    /// The wall time (s), fewest and most, at the pilot's rate.
    pub fn wall_seconds(&self) -> [f64; 2] {
        self.steps.map(|s| s as f64 / self.steps_per_second.max(1e-9))
    }
}

/// The budget of `plan`, with a pilot of `pilot` realisations of the intact vessel at the middle
/// number of the first heading run on `backend` (its rate is taken for every configuration).
pub fn budget(plan: &Plan, backend: &dyn Backend, pilot: usize) -> Result<Budget, BackendError> {
    let spec = &plan.spec;
    let headings = spec.headings().len();
    let numbers = spec.rows().len();
    let log = ((numbers + 1) as f64).log2();
    let visits = [log.floor() as usize, log.ceil() as usize];
    let seeds = [spec.seeds, spec.max_seeds];
    let (mut realisations, mut steps) = ([0u64; 2], [0u64; 2]);
    for cfg in plan.configs() {
        let per = plan.steps_of(cfg);
        for k in 0..2 {
            let n = (headings * visits[k]) as u64 * u64::from(seeds[k]);
            realisations[k] += n;
            steps[k] += n * per;
        }
    }
    let s = &plan.scenario;
    let middle = format!("dnv-{}", spec.rows()[numbers / 2].number);
    let case = s.cases.iter().position(|c| c.labels.environment == middle).unwrap_or(0);
    let batch = numbered((0..pilot.max(1) as u32).map(|seed| (case, seed)));
    let clock = std::time::Instant::now();
    backend.run(s, &batch, &|_| {})?;
    let wall = clock.elapsed().as_secs_f64();
    Ok(Budget {
        units: plan.units().len(),
        numbers,
        visits,
        seeds,
        realisations,
        steps,
        pilot_realisations: batch.len(),
        steps_per_second: (batch.len() as u64 * s.settings.total_steps()) as f64 / wall.max(1e-9),
    })
}

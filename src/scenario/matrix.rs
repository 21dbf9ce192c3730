//! The matrix, in one place: the cells of a campaign (methods x headings x environments x gain
//! sets, in the campaign's order) and the realisations of a scenario (cases x wave seeds, seed
//! innermost). A realisation's index is `case * seeds + seed`; its sea depends only on (campaign
//! seed, wave seed), so seed k is the same sea in every case (common random numbers for
//! comparisons between cases).

use crate::scenario::{Scenario, ScenarioError};

/// One simulation: a case and a wave seed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Realisation {
    pub index: u64,
    /// Index into `Scenario::cases`.
    pub case: usize,
    pub seed: u32,
}

/// One cell of a campaign's cartesian product, as indices into its lists. `gain_set` is `None`
/// for a method without gains (moorings).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Cell {
    pub method: usize,
    pub heading: usize,
    pub environment: usize,
    pub gain_set: Option<usize>,
}

/// The cells in campaign order: method outermost, then heading, environment, gain set.
/// `uses_gains(m)` says whether method `m` runs once per gain set.
pub fn cells(
    methods: usize,
    headings: usize,
    environments: usize,
    gain_sets: usize,
    uses_gains: impl Fn(usize) -> bool,
) -> Vec<Cell> {
    let mut out = Vec::new();
    for method in 0..methods {
        let sets: Vec<Option<usize>> = if uses_gains(method) {
            (0..gain_sets).map(Some).collect()
        } else {
            vec![None]
        };
        for heading in 0..headings {
            for environment in 0..environments {
                for &gain_set in &sets {
                    out.push(Cell {
                        method,
                        heading,
                        environment,
                        gain_set,
                    });
                }
            }
        }
    }
    out
}

/// The realisations of `scenario` with `seeds` wave seeds per case, refusing more than its
/// `max_realisations`.
pub fn expand(scenario: &Scenario, seeds: u32) -> Result<Vec<Realisation>, ScenarioError> {
    if seeds == 0 {
        return Err(ScenarioError::NoSeeds {
            scenario: scenario.name.clone(),
        });
    }
    let n = scenario.cases.len() as u64 * seeds as u64;
    if n > scenario.max_realisations {
        return Err(ScenarioError::TooLarge {
            scenario: scenario.name.clone(),
            cases: scenario.cases.len(),
            seeds,
            count: n,
            max: scenario.max_realisations,
        });
    }
    Ok(numbered(
        (0..scenario.cases.len()).flat_map(|c| (0..seeds).map(move |s| (c, s))),
    ))
}

/// Realisations of (case, seed) pairs, indexed in the order given (a batch built in code).
pub fn numbered(pairs: impl IntoIterator<Item = (usize, u32)>) -> Vec<Realisation> {
    pairs
        .into_iter()
        .enumerate()
        .map(|(i, (case, seed))| Realisation {
            index: i as u64,
            case,
            seed,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_follow_campaign_order_and_gain_sets_only_where_used() {
        let c = cells(2, 2, 1, 3, |m| m == 0);
        assert_eq!(c.len(), 2 * 3 + 2);
        assert_eq!(
            c[0],
            Cell {
                method: 0,
                heading: 0,
                environment: 0,
                gain_set: Some(0)
            }
        );
        assert_eq!(c[2].gain_set, Some(2));
        assert_eq!(c[3].heading, 1);
        assert_eq!(
            c[6],
            Cell {
                method: 1,
                heading: 0,
                environment: 0,
                gain_set: None
            }
        );
    }
}

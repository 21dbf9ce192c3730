//! The realisation matrix: conditions (methods x headings x environments x gain sets, in the
//! campaign's order) x wave seeds, seed innermost. A realisation's index is
//! `condition * seeds + seed`; its sea depends only on (campaign seed, wave seed), so seed k is
//! the same sea in every condition (common random numbers for comparisons between conditions).

use crate::campaign::{invalid, Campaign, CampaignError};

/// One simulation: a condition and a wave seed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Realisation {
    pub index: u64,
    pub condition: usize,
    pub seed: u32,
}

/// Expand a campaign with `seeds` wave seeds per condition, refusing more than the campaign's
/// `max_realisations`.
pub fn expand(campaign: &Campaign, seeds: u32) -> Result<Vec<Realisation>, CampaignError> {
    let n = campaign.realisation_count(seeds);
    let max = campaign.spec.campaign.max_realisations;
    if n > max {
        return Err(invalid(
            &campaign.path,
            "campaign.max_realisations",
            format!(
                "{} conditions x {seeds} seeds = {n} realisations, more than the guard of {max}",
                campaign.conditions.len()
            ),
            "use fewer seeds, headings or environments, or raise max_realisations",
        ));
    }
    Ok((0..campaign.conditions.len())
        .flat_map(|c| (0..seeds).map(move |s| (c, s)))
        .enumerate()
        .map(|(i, (condition, seed))| Realisation {
            index: i as u64,
            condition,
            seed,
        })
        .collect())
}

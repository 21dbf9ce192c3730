//! The capability study's scenario, derived from a campaign: the campaign's vessel, DP and time
//! settings with one environment per row of the capability table (`scenario::plan`).

use std::path::Path;

use super::schema::{CampaignFile, CurrentSpec, EnvironmentSpec, RelativeTo, WaveSpec, WindSpec};
use super::{Campaign, CampaignError};
use crate::scenario::plan::CapabilitySpec;
use crate::scenario::Scenario;

impl Campaign {
    /// The capability scenario: the campaign's vessel, DP and time settings, DP only with its first
    /// gain set, every heading, one environment per table row (wind, waves and current collinear,
    /// from the wave heading), converted to the campaign's scale; resolved as the campaign itself is,
    /// so its checks and errors are the campaign's.
    pub fn capability_scenario(&self, spec: &CapabilitySpec) -> Result<Scenario, CampaignError> {
        let mut f: CampaignFile = self.spec.clone();
        f.methods = vec!["dp".into()];
        f.gain_sets.truncate(1);
        f.headings_deg = spec.headings();
        f.wave_overrides.clear();
        f.capability = None;
        f.sweep = None;
        let to_campaign = f.campaign.to_full_scale().inverse();
        let (len, time) = (to_campaign.length(1.0), to_campaign.time(1.0));
        let gamma = f.waves.as_ref().map_or(3.3, |w| w.gamma);
        let base_waves = f.waves.clone();
        f.environments = spec
            .rows()
            .iter()
            .map(|r| EnvironmentSpec {
                name: format!("dnv-{}", r.number),
                waves: (r.hs_m > 0.0).then(|| WaveSpec {
                    hs_m: r.hs_m * len,
                    tp_s: r.tp_s * time,
                    gamma,
                    ..base_waves
                        .clone()
                        .unwrap_or_else(|| toml::from_str("hs_m = 1.0\ntp_s = 1.0").expect("minimal waves"))
                }),
                no_waves: r.hs_m <= 0.0,
                wind: (r.wind_mps > 0.0).then(|| WindSpec {
                    label: Some(format!("dnv-{}", r.number)),
                    speed_mps: r.wind_mps * len / time,
                    direction_deg: 0.0,
                    relative_to: RelativeTo::Waves,
                    gusts: spec.gusts,
                    gust_components: None,
                    gust_height_fs_m: 10.0,
                }),
                current: (r.current_mps > 0.0).then(|| CurrentSpec {
                    speed_mps: r.current_mps * len / time,
                    direction_deg: 0.0,
                    relative_to: RelativeTo::Waves,
                }),
            })
            .collect();
        let base_dir = self.path.parent().unwrap_or(Path::new("."));
        let mut built = Self::resolve_file(f, String::new(), &self.path, base_dir)?.scenario;
        built.name = format!("{}-capability", self.scenario.name);
        Ok(built)
    }
}

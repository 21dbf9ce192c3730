//! Unit tests of the parts that need no simulation.

use super::*;
use crate::scenario::effects::Applied;

/// A ranked fit of `candidate` (effect `effect`) with QAICc gain `gain`.
fn fit(candidate: &str, effect: &str, gain: f64) -> Fit {
    Fit {
        candidate: candidate.to_string(),
        stage: Stage::Environment,
        applied: Applied {
            name: effect.to_string(),
            parameters: Default::default(),
        },
        chi2_before: 0.0,
        chi2_after: 0.0,
        items: 18,
        k: 1,
        aicc_gain: gain,
        p_value: 1.0,
        critical_p: 0.01,
        span_rank: 1,
        interval: Default::default(),
        free: Vec::new(),
        covariance: Vec::new(),
        profile_interval: Default::default(),
        alternative: Default::default(),
        alternative_chi2: 0.0,
        loho_improved: 0,
        loho_tried: 0,
        loho_fall: 0.0,
        supported: false,
        refined: true,
    }
}

/// The focused benchmark's twin 2 (a current from 29 deg named `wave_direction_offset`):
/// its ranking gives the drift scale (+0.02), the current (-1.93) and the wind scale (-2.58)
/// as rivals, each effect once by its best variant; a candidate more than 2 ln 9 below
/// (`wave_drift_damping`, -4.82), one without gain, a family member and a
/// confounded partner are not rivals.
#[test]
fn rivals_are_other_effects_within_nine_to_one_of_a_name() {
    assert!((RIVAL_AICC - 2.0 * 9f64.ln()).abs() < 1e-12);
    let fits = vec![
        fit("drift_scale(value)", "drift_scale", 6.34),
        fit("wave_direction_offset", "wave_direction_offset", 6.32),
        fit("current", "current", 4.39),
        fit("drift_scale(surge,sway)", "drift_scale", 4.37),
        fit("wind_scale", "wind_scale", 3.74),
        fit("wave_drift_damping", "wave_drift_damping", 1.50),
        fit("lf_damping", "lf_damping", -1.0),
    ];
    let chosen = vec![fits[1].clone()];
    let r = rivals(Stage::Environment, &fits, &chosen, &[], &[]);
    let got: Vec<(&str, f64)> = r.iter().map(|r| (r.rival.as_str(), r.gain_difference)).collect();
    assert_eq!(got.len(), 3, "{got:?}");
    assert_eq!(got[0].0, "drift_scale(value)");
    assert!((got[0].1 - 0.02).abs() < 1e-9);
    assert_eq!(got[1].0, "current");
    assert!((got[1].1 + 1.93).abs() < 1e-9);
    assert_eq!(got[2].0, "wind_scale");
    assert!((got[2].1 + 2.58).abs() < 1e-9);
    // Held together already: not rivals.
    let confounded = vec![("wave_direction_offset".to_string(), "current".to_string(), 0.97)];
    let family = Family {
        stage: Stage::Environment,
        members: vec!["wave_direction_offset".into(), "drift_scale(value)".into()],
        size_percent: 0.0,
        size_interval_percent: [0.0; 2],
        separating_item: String::new(),
        separation_u: 0.0,
    };
    let r = rivals(Stage::Environment, &fits, &chosen, &[family], &confounded);
    assert_eq!(
        r.iter().map(|r| r.rival.as_str()).collect::<Vec<_>>(),
        ["drift_scale(surge,sway)", "wind_scale"],
        "the other drift-scale variant is still a rival when its sibling is family"
    );
    // Nothing named, nothing rivals; a clear winner has no rival.
    assert!(rivals(Stage::Environment, &fits, &[], &[], &[]).is_empty());
    let clear = vec![fit("wind_scale", "wind_scale", 12.0), fit("current", "current", 4.0)];
    assert!(rivals(Stage::Environment, &clear, &clear[..1], &[], &[]).is_empty());
}

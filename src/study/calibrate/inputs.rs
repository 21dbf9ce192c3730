//! The basin's inputs as a scenario edit: the wave height and peak period of one sea state (a
//! heading) and the wind speed, scaled by a factor. The diagnosis simulates the items'
//! sensitivity to them (its nuisance parameters), and a basin-like twin draws them from their
//! stated calibration (Table 23: Hs 1.2%, Tp 3.6%, wind speed 1.56%).

use crate::scenario::Scenario;

/// An input of the basin.
#[derive(Clone, Copy, Debug)]
pub enum Input {
    /// The significant wave height of the sea coming from this heading (deg).
    Hs(f64),
    /// The peak period of the sea coming from this heading (deg).
    Tp(f64),
    /// The mean wind speed of every case with wind (and its gusts' 1-hour mean).
    Wind,
}

/// `s` with `input` scaled by the factor `f`.
pub fn perturbed(s: &Scenario, input: Input, f: f64) -> Scenario {
    let mut s = s.clone();
    for c in &mut s.cases {
        match input {
            Input::Hs(h) | Input::Tp(h) if (c.labels.wave_heading_deg - h).abs() < 1e-9 => {
                if let Some(w) = c.condition.waves.as_mut() {
                    let j = &w.spectrum;
                    let (hs, tp) = match input {
                        Input::Hs(_) => (j.hs * f, j.tp),
                        _ => (j.hs, j.tp * f),
                    };
                    w.spectrum = crate::model::waves::Jonswap::new(hs, tp, j.gamma);
                }
            }
            Input::Wind => {
                if let Some(w) = c.condition.wind.as_mut() {
                    w.speed *= f;
                    if let Some(g) = w.gust.as_mut() {
                        g.mean_speed_fs *= f;
                    }
                }
            }
            _ => {}
        }
    }
    s
}

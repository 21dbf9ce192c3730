//! `dpmc check CAMPAIGN`: validate a campaign file and print its matrix, without running it.

use super::args::CheckArgs;
use dpmc::campaign::Campaign;

pub fn run(a: CheckArgs) -> super::Done {
    let c = Campaign::load(&a.campaign)?;
    let seeds = a.seeds.unwrap_or(c.scenario.seeds);
    let n = c.realisations(seeds)?.len();
    println!(
        "{}: ok: {} conditions x {seeds} seeds = {n} realisations",
        a.campaign.display(),
        c.scenario.cases.len()
    );
    let tp_min = c
        .scenario
        .cases
        .iter()
        .filter_map(|k| k.condition.waves.as_ref())
        .map(|w| 2.0 * std::f64::consts::PI / w.spectrum.peak_omega())
        .fold(f64::INFINITY, f64::min);
    let dt = c.scenario.settings.dt;
    println!(
        "  step {dt} s, {} recorded steps{}",
        c.scenario.settings.record_steps(),
        if tp_min.is_finite() {
            format!(", {:.1} steps per shortest peak period ({tp_min:.3} s)", tp_min / dt)
        } else {
            String::new()
        }
    );
    for (name, hash) in c.sources().texts.iter().filter(|(n, _)| n.starts_with("data:")) {
        println!("  input {name}: {hash}");
    }
    for (i, e) in c.scenario.cases.iter().enumerate() {
        let l = &e.labels;
        println!(
            "  {i:4}  {:12} heading {:6.1}  env {:10} wind {:8} gains {}",
            l.method, l.wave_heading_deg, l.environment, l.wind, l.gain_set
        );
    }
    Ok(())
}

//! The engine as a library: build a Scenario from the shipped campaign, derive a variant with 90%
//! thrust efficiency, run both on the CPU and compare the mean sway force of the beam-sea DP case.
use dpmc::backend::{cpu::CpuBackend, Backend};
use dpmc::campaign::Campaign;
use dpmc::stats::summary::summarise;

fn main() -> anyhow::Result<()> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("campaigns/drillship-1to40.toml");
    let mut base = Campaign::load(&path)?.scenario;
    base.cases
        .retain(|c| c.labels.method == "dp" && c.labels.wave_heading_deg == 90.0 && c.labels.environment == "none");
    base.settings.duration = 300.0; // 5 min model scale: an example, not a study
    let variant = base.with_thrust_efficiency(0.9);
    let cpu = CpuBackend::new(0)?;
    for (name, s) in [("100% thrust", &base), ("90% thrust", &variant)] {
        let batch = s.realisations(4)?;
        let rows: Vec<_> = batch.iter().copied().zip(cpu.run(s, &batch, &|_| {})?).collect();
        let fy = summarise(s, &rows).cases[0].metric("mean_fy_n").cloned().unwrap();
        println!("{name}: mean sway force {:.2} ± {:.2} N over 4 seeds", fy.mean, fy.ci95);
    }
    Ok(())
}

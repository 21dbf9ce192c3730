//! Print a coarse time trace of one realisation: `cargo run --release --example trace -- CAMPAIGN CONDITION SEED [EVERY_S]`.
use dpmc::campaign::Campaign;
use dpmc::model::sim::{simulate, Trace};

fn main() -> anyhow::Result<()> {
    let a: Vec<String> = std::env::args().collect();
    let c = Campaign::load(std::path::Path::new(&a[1]))?;
    let ci: usize = a[2].parse()?;
    let seed: u32 = a[3].parse()?;
    let every: f64 = a.get(4).map_or(Ok(10.0), |s| s.parse())?;
    let mut tr = Trace::default();
    let o = simulate(&c.vessel, &c.conditions[ci].condition, &c.settings, seed, Some(&mut tr));
    println!("{:?}\n{o:?}", c.conditions[ci].labels);
    let k = (every / c.settings.dt).round() as usize;
    for i in (0..tr.t.len()).step_by(k.max(1)) {
        let (e, m, s, f) = (tr.eta[i], tr.measured[i], tr.estimate[i], tr.force[i]);
        println!(
            "t {:8.2}  cg {:7.3} {:7.3} psi {:7.2}  meas {:7.3} {:7.3}  est {:7.3} {:7.3} {:7.2}  F {:8.2} {:8.2} {:8.2}",
            tr.t[i], e[0], e[1], e[2].to_degrees(), m[0], m[1], s[0], s[1], s[2].to_degrees(), f[0], f[1], f[2]
        );
    }
    Ok(())
}

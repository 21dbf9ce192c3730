//! Print a coarse time trace of one realisation through the library API:
//! `cargo run --release --example trace -- CAMPAIGN CASE SEED [EVERY_S]`.
use dpmc::campaign::Campaign;
use dpmc::scenario::matrix::Realisation;

fn main() -> anyhow::Result<()> {
    let a: Vec<String> = std::env::args().collect();
    let s = Campaign::load(std::path::Path::new(&a[1]))?.scenario;
    let (case, seed): (usize, u32) = (a[2].parse()?, a[3].parse()?);
    let every: f64 = a.get(4).map_or(Ok(10.0), |s| s.parse())?;
    let r = Realisation {
        index: 0,
        case: case,
        seed,
    };
    let (o, tr) = s.trace(&r, (every / s.settings.dt).round() as usize);
    println!("{:?}\n{o:?}", s.cases[case].labels);
    for i in 0..tr.t.len() {
        let (e, m, est, f) = (tr.eta[i], tr.measured[i], tr.estimate[i], tr.force[i]);
        println!(
            "t {:8.2}  cg {:7.3} {:7.3} psi {:7.2}  meas {:7.3} {:7.3}  est {:7.3} {:7.3} {:7.2}  F {:8.2} {:8.2} {:8.2}",
            tr.t[i], e[0], e[1], e[2].to_degrees(), m[0], m[1], est[0], est[1], est[2].to_degrees(), f[0], f[1], f[2]
        );
    }
    Ok(())
}

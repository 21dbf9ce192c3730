//! A `[sweep]` campaign end to end: a 2 x 2 grid of sway gains becomes four gain sets with
//! `param_` columns, `sweep.csv` lists every point with the Pareto front marked, and the stiffer
//! sway gain gives the smaller watch circle in beam seas (the physics the trade-off rests on).

mod common;

use dpmc::backend::cpu::CpuBackend;
use dpmc::run::{run, RunOptions, Silent};

#[test]
fn a_grid_sweep_runs_every_point_and_marks_the_front() {
    let body = format!(
        "methods = [\"dp\"]\nheadings_deg = [90.0]\n{}[waves]\nhs_m = 0.092\ntp_s = 1.534\n[[environment]]\nname = \"none\"\n\
         [sweep]\nbase_gain_set = \"dp\"\n\
         [[sweep.param]]\nname = \"p_sway_n_per_m\"\nmin = 40.0\nmax = 300.0\nsteps = 2\n\
         [[sweep.param]]\nname = \"d_sway_ns_per_m\"\nmin = 600.0\nmax = 1200.0\nsteps = 2\n",
        common::header(6, 0.05, 300.0, 60.0)
    );
    let c = common::campaign(&body);
    assert_eq!(c.scenario.cases.len(), 4);
    let out = tempfile::tempdir().unwrap();
    run(
        &c,
        &CpuBackend::new(2).unwrap(),
        &RunOptions {
            out: out.path().to_path_buf(),
            seeds: None,
            fresh: false,
        },
        &Silent,
    )
    .unwrap();
    let summary = std::fs::read_to_string(out.path().join("summary.csv")).unwrap();
    assert!(summary.lines().next().unwrap().contains("param_p_sway_n_per_m"));
    let mut r = csv::Reader::from_path(out.path().join("sweep.csv")).unwrap();
    let h = r.headers().unwrap().clone();
    let col = |n: &str| h.iter().position(|x| x == n).unwrap();
    let rows: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
    assert_eq!(rows.len(), 4);
    let get = |row: &csv::StringRecord, n: &str| row[col(n)].parse::<f64>().unwrap();
    assert!(rows.iter().any(|row| &row[col("pareto")] == "true"));
    // Same D, P 40 against P 300: the stiffer loop keeps the smaller watch circle.
    for d in [600.0, 1200.0] {
        let at = |p: f64| {
            rows.iter()
                .find(|row| get(row, "p_sway_n_per_m") == p && get(row, "d_sway_ns_per_m") == d)
                .map(|row| get(row, "radius_p90_worst_m"))
                .unwrap()
        };
        assert!(
            at(300.0) < at(40.0),
            "D {d}: P 300 gives {} vs P 40 {}",
            at(300.0),
            at(40.0)
        );
    }
    assert!(out.path().join("plots/sweep-pareto.png").exists());
    assert!(std::fs::read_to_string(out.path().join("sweep.md"))
        .unwrap()
        .contains("Pareto front"));
}

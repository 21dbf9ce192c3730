//! The shipped study campaigns, each run in a short form: the uncalibrated paper campaign
//! (what the shipped diagnosis ran on), the full-scale capability study and the gain sweep.

mod common;

use dpmc::backend::{cpu::CpuBackend, Backend};
use dpmc::campaign::Campaign;

fn load(name: &str) -> Campaign {
    Campaign::load(&common::repo().join("campaigns").join(name)).unwrap_or_else(|e| panic!("{e}"))
}

/// `drillship-1to40-estimates.toml` is the paper campaign on the FPSO vessel before its
/// calibration: the same cases as the shipped campaign, and the drift loads of the stand-in hull
/// unscaled (the FPSO vessel file has drift x 0.51 in surge), so its head-sea mean surge force is
/// about 1 / 0.51 of the calibrated FPSO's. The shipped campaign's own hull has no drift factor.
#[test]
fn the_estimates_campaign_is_the_paper_campaign_before_calibration() {
    let dir = common::repo().join("campaigns");
    let text = std::fs::read_to_string(dir.join("drillship-1to40.toml")).unwrap();
    let on_fpso = text.replace("drillship-1to40.toml\"", "drillship-1to40-fpso.toml\"");
    assert_ne!(
        text, on_fpso,
        "the shipped campaign names data/vessels/drillship-1to40.toml"
    );
    let (mut est, mut cal) = (
        load("drillship-1to40-estimates.toml").scenario,
        Campaign::from_str(&on_fpso, &dir)
            .unwrap_or_else(|e| panic!("{e}"))
            .scenario,
    );
    assert_eq!(load("drillship-1to40.toml").scenario.vessels[0].drift_scale, [1.0; 3]);
    assert_eq!(est.cases.len(), cal.cases.len());
    assert_eq!(est.vessels[0].drift_scale, [1.0; 3]);
    assert_eq!(cal.vessels[0].drift_scale, [0.51, 0.91, 1.0]);
    for s in [&mut est, &mut cal] {
        s.settings.duration = 300.0;
        s.settings.warmup = 60.0;
    }
    let head = est
        .cases
        .iter()
        .position(|c| {
            c.labels.method == "mooring_s2" && c.labels.wave_heading_deg == 0.0 && c.labels.environment == "none"
        })
        .unwrap();
    let cpu = CpuBackend::new(2).unwrap();
    let fx = |s: &dpmc::scenario::Scenario| {
        let batch = dpmc::scenario::matrix::numbered((0..2).map(|seed| (head, seed)));
        cpu.run(s, &batch, &|_| {})
            .unwrap()
            .iter()
            .map(|o| o.mean_force[0])
            .sum::<f64>()
            / 2.0
    };
    let ratio = fx(&cal) / fx(&est);
    assert!(
        (ratio - 0.51).abs() < 0.05,
        "calibrated / estimate surge drift force {ratio}"
    );
}

/// A shipped capability study cut to four headings, short records, few seeds and no failures.
fn short_capability(c: &mut Campaign) -> Vec<dpmc::study::capability::HeadingResult> {
    c.spec.time.duration_s = 600.0;
    c.spec.time.warmup_s = 120.0;
    let mut spec = c.spec.capability.clone().expect("the campaign has [capability]");
    assert_eq!(
        (spec.heading_step_deg, spec.probability, spec.max_offset_fs_m),
        (10.0, 0.9, 5.0)
    );
    spec.heading_step_deg = 90.0;
    spec.seeds = 2;
    spec.seeds_step = 2;
    spec.max_seeds = 4;
    spec.static_seeds = 1;
    spec.single_failures = false;
    spec.group_failures = false;
    struct Quiet;
    impl dpmc::progress::Progress for Quiet {
        fn message(&self, _: &str) {}
    }
    let r =
        dpmc::study::capability::run(&common::capability_plan(c, spec), &CpuBackend::new(2).unwrap(), &Quiet).unwrap();
    assert_eq!(r.results.len(), 4);
    for h in &r.results {
        assert!(h.number <= 11 && h.static_number <= 11);
        assert!(h.static_number >= h.number, "{h:?}");
    }
    r.results
}

/// `drillship-capability.toml`: the study as shipped, cut to four headings, short records and
/// few seeds; every heading gets a number in 0-11 and the static reference is at or above the
/// time-domain number (the watch circle, not thrust, limits this DP).
#[test]
fn the_capability_campaign_runs() {
    short_capability(&mut load("drillship-capability.toml"));
}

/// `drillship-capability-tuned.toml`: the same study with the vessel's `tuning.tuned` gain set
/// (stiffer than Table 12, with integral action) instead of the paper's gains; run as above.
#[test]
fn the_tuned_capability_campaign_is_the_study_with_the_tuned_controller() {
    let (paper, mut tuned) = (
        load("drillship-capability.toml"),
        load("drillship-capability-tuned.toml"),
    );
    assert_eq!(tuned.spec.gain_sets, ["tuned"]);
    assert_eq!(paper.spec.gain_sets, ["dp"]);
    assert_eq!(
        format!("{:?}", tuned.spec.capability),
        format!("{:?}", paper.spec.capability),
        "the same [capability] study"
    );
    let gains = |c: &Campaign| match &c.scenario.cases[0].condition.holding {
        dpmc::model::Holding::Dp(dp) => dp.gains.clone(),
        _ => panic!("a DP campaign"),
    };
    let (g_paper, g_tuned) = (gains(&paper), gains(&tuned));
    for k in 0..3 {
        assert!(
            g_tuned.p[k] > g_paper.p[k] && g_tuned.i[k] > 0.0,
            "axis {k}: {g_tuned:?} vs {g_paper:?}"
        );
    }
    assert_eq!(g_paper.i, [0.0; 3]);
    short_capability(&mut tuned);
}

/// `drillship-gain-sweep.toml`: 40 Latin-hypercube points x 3 headings, each point a gain set
/// whose swept values lie in their ranges and are written as parameters; run briefly.
#[test]
fn the_gain_sweep_campaign_expands_and_runs() {
    let mut c = load("drillship-gain-sweep.toml");
    // 40 points and the paper's gain set (Table 12, the base) beside them.
    assert_eq!(c.scenario.cases.len(), 41 * 3);
    let points = dpmc::study::sweep::points_of(&c.scenario);
    assert_eq!(points.len(), 40);
    for (_, params) in &points {
        let get = |n: &str| params.iter().find(|(k, _)| k == n).unwrap().1;
        assert!((30.0..=250.0).contains(&get("p_sway_n_per_m")));
        assert!((400.0..=1500.0).contains(&get("d_sway_ns_per_m")));
    }
    c.scenario.settings.duration = 20.0;
    c.scenario.settings.warmup = 0.0;
    let out = tempfile::tempdir().unwrap();
    common::run(
        &c,
        &CpuBackend::new(2).unwrap(),
        &dpmc::run::RunOptions {
            seeds: Some(2),
            ..dpmc::run::RunOptions::new(out.path())
        },
        &dpmc::progress::Silent,
    )
    .unwrap();
    let sweep = std::fs::read_to_string(out.path().join("sweep.csv")).unwrap();
    assert_eq!(sweep.lines().count(), 42);
    assert!(sweep.lines().last().unwrap().starts_with("dp,"), "the reference row");
    let md = std::fs::read_to_string(out.path().join("sweep.md")).unwrap();
    assert!(md.contains("The campaign's own gain set `dp`"), "{md}");
    assert!(sweep.lines().skip(1).any(|l| l.ends_with("true")), "a Pareto front");
}

/// The README cannot go stale: its worked example (`dpmc run --seeds 4`) is run as printed and
/// every number of its table is the output's at the precision printed (3 significant figures).
#[test]
fn the_readme_worked_example_matches_a_fresh_run() {
    let readme = std::fs::read_to_string(common::repo().join("README.md")).unwrap();
    assert!(readme.contains("$ cargo run --release -- run --seeds 4 --out results/example"));
    let header = "| method | wave_heading_deg | wind | seeds |";
    let start = readme.find(header).expect("the README's example table");
    let lines: Vec<&str> = readme[start..].lines().take_while(|l| l.starts_with('|')).collect();
    let cols: Vec<&str> = lines[0].trim_matches('|').split('|').map(str::trim).collect();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("example");
    common::dpmc_ok(&["run", "--seeds", "4", "--out", out.to_str().unwrap()]);
    let mut rdr = csv::Reader::from_path(out.join("summary.csv")).unwrap();
    let head = rdr.headers().unwrap().clone();
    let rows: Vec<csv::StringRecord> = rdr.records().map(Result::unwrap).collect();
    let get = |r: &csv::StringRecord, c: &str| r[head.iter().position(|h| h == c).unwrap()].to_string();
    for line in &lines[2..] {
        let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
        let row = rows
            .iter()
            .find(|r| {
                get(r, "method") == cells[0]
                    && get(r, "wave_heading_deg").parse::<f64>().unwrap() == cells[1].parse::<f64>().unwrap()
                    && get(r, "wind") == cells[2]
            })
            .unwrap_or_else(|| panic!("no summary row for {line}"));
        for (c, cell) in cols.iter().zip(&cells).skip(3) {
            let printed: f64 = cell.parse().unwrap();
            let actual: f64 = get(row, c).parse().unwrap();
            let three = |v: f64| format!("{:.2e}", v).parse::<f64>().unwrap();
            assert!(
                (three(actual) - printed).abs() <= 1e-9 * printed.abs().max(1e-12),
                "README {line}: `{c}` printed {printed}, a fresh run gives {actual}"
            );
        }
    }
}

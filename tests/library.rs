//! The engine as a library: scenarios built from text, derived in code and run without files;
//! backends that never read campaign files; traces; summaries as data.

mod common;

use dpmc::backend::cpu::CpuBackend;
use dpmc::backend::Backend;
use dpmc::campaign::Campaign;
use dpmc::report::summary::{JsonSummary, MarkdownSummary, SummaryExporter};
use dpmc::scenario::matrix::Realisation;
use dpmc::stats::summary::summarise;

/// Every .rs file under a folder.
fn sources(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(sources(&p));
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
    out
}

#[test]
fn no_backend_module_reads_campaign_files() {
    let files = sources(&common::repo().join("src/backend"));
    assert!(files.len() >= 4);
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        assert!(
            !text.contains("crate::campaign"),
            "{} imports crate::campaign",
            f.display()
        );
    }
}

#[test]
fn campaign_text_and_file_give_the_same_scenario() {
    let path = common::repo().join("campaigns/drillship-1to40.toml");
    let from_file = Campaign::load(&path).unwrap().scenario;
    let text = std::fs::read_to_string(&path).unwrap();
    let from_text = Campaign::from_str(&text, path.parent().unwrap()).unwrap().scenario;
    assert_eq!(from_file.cases.len(), 3 * 3 * 3);
    let labels = |s: &dpmc::scenario::Scenario| s.cases.iter().map(|c| c.labels.clone()).collect::<Vec<_>>();
    assert_eq!(labels(&from_file), labels(&from_text));
    // The matrix order: method outermost, then heading, then environment.
    assert_eq!(from_file.cases[1].labels.environment, "head");
    assert_eq!(from_file.cases[3].labels.wave_heading_deg, 45.0);
    assert_eq!(from_file.cases[9].labels.method, "mooring_s1");
}

/// A steady beam current on DP: the thrusters deliver the current load, so with 90% thrust
/// efficiency the DP must command 1 / 0.9 of it (docs/physics.md section 7).
#[test]
fn a_derived_thrust_efficiency_raises_the_commanded_force_by_its_inverse() {
    let (mut base, _) = common::steady_current_case();
    base.cases.retain(|c| c.labels.method == "dp");
    let derived = base.with_thrust_efficiency(0.9);
    assert_eq!(derived.cases[0].params, vec![("uniform_efficiency".to_string(), 0.9)]);
    let cpu = CpuBackend::new(2).unwrap();
    let r = base.realisations(1).unwrap();
    let a = cpu.run(&base, &r, &|_| {}).unwrap()[0];
    let b = cpu.run(&derived, &r, &|_| {}).unwrap()[0];
    assert!(
        (b.mean_delivered[1] / a.mean_delivered[1] - 1.0).abs() < 2e-3,
        "{a:?}\n{b:?}"
    );
    assert!(
        (b.mean_force[1] / a.mean_force[1] - 1.0 / 0.9).abs() < 3e-3,
        "{} {}",
        a.mean_force[1],
        b.mean_force[1]
    );
    // The base scenario is untouched.
    assert!(base.cases[0].params.is_empty());
}

/// Cases of two different vessels in one scenario (one batch) give exactly what each vessel's
/// scenario gives alone.
#[test]
fn cases_of_different_vessels_share_a_batch() {
    let (base, _) = common::steady_current_case();
    let stiffer = base.map_vessels("damping_factor", 2.0, |v| {
        for d in &mut v.linear_damping {
            *d *= 2.0;
        }
    });
    let both = base.merged_with(&stiffer);
    assert_eq!(both.vessels.len(), 2);
    assert_eq!(both.cases.len(), 2 * base.cases.len());
    let cpu = CpuBackend::new(2).unwrap();
    let all = cpu.run(&both, &both.realisations(1).unwrap(), &|_| {}).unwrap();
    let alone = |s: &dpmc::scenario::Scenario| cpu.run(s, &s.realisations(1).unwrap(), &|_| {}).unwrap();
    let (a, b) = (alone(&base), alone(&stiffer));
    assert_eq!(&all[..a.len()], &a[..]);
    assert_eq!(&all[a.len()..], &b[..]);
    assert_ne!(a, b, "twice the damping changes the outcome");
}

#[test]
fn a_trace_is_decimated_and_agrees_with_the_backend() {
    let (s, _) = common::steady_current_case();
    let r = Realisation {
        index: 1,
        case: 1,
        seed: 0,
    };
    let steps = (s.settings.warmup_steps() + s.settings.record_steps()) as usize;
    let (o, tr) = s.trace(&r, 10);
    assert_eq!(tr.t.len(), steps.div_ceil(10));
    assert_eq!(tr.delivered.len(), tr.t.len());
    assert!((tr.t[1] - 10.0 * s.settings.dt).abs() < 1e-12);
    // A trace runs on the reference engine, and agrees with it bit for bit.
    let from_backend = CpuBackend::reference(1).unwrap().run(&s, &[r], &|_| {}).unwrap()[0];
    assert_eq!(o, from_backend);
}

#[test]
fn summaries_are_data_and_every_exporter_writes_them() {
    let (s, _) = common::steady_current_case();
    let batch = s.realisations(1).unwrap();
    let rows: Vec<_> = batch
        .iter()
        .copied()
        .zip(CpuBackend::new(2).unwrap().run(&s, &batch, &|_| {}).unwrap())
        .collect();
    let summary = summarise(&s, &rows);
    assert_eq!(summary.cases.len(), 2);
    let fy = summary.cases[0].metric("mean_fy_n").unwrap();
    assert_eq!(fy.mean, rows[0].1.mean_force[1]);
    assert!(fy.ci95.is_nan(), "one seed has no interval");
    let json: serde_json::Value = serde_json::from_slice(&JsonSummary.export(&summary).unwrap()).unwrap();
    assert_eq!(json["cases"][0]["labels"]["method"], "mooring_s2");
    assert_eq!(json["cases"][0]["metrics"][1]["name"], "mean_fy_n");
    assert_eq!(json["cases"][0]["metrics"][1]["mean"].as_f64().unwrap(), fy.mean);
    assert!(json["cases"][0]["metrics"][1]["ci95"].is_null());
    let md = String::from_utf8(MarkdownSummary.export(&summary).unwrap()).unwrap();
    assert_eq!(
        md.lines()
            .filter(|l| l.starts_with("| mooring_s2") || l.starts_with("| dp"))
            .count(),
        2
    );
}

/// The README quotes `examples/variant.rs` (less its doc comment), and it stays under 30 lines.
#[test]
fn readme_quotes_the_library_example() {
    let example = std::fs::read_to_string(common::repo().join("examples/variant.rs")).unwrap();
    let readme = std::fs::read_to_string(common::repo().join("README.md")).unwrap();
    let body: String = example
        .lines()
        .filter(|l| !l.starts_with("//!"))
        .map(|l| format!("{l}\n"))
        .collect();
    assert!(
        readme.contains(&body),
        "README.md does not quote examples/variant.rs as it is"
    );
    assert!(example.lines().count() < 30);
}

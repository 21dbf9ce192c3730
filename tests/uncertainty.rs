//! `run --calibration`: a diagnosis's fitted effects carried into a run with their uncertainty
//! (docs/physics.md section 14), on the small twin campaign (DP and mooring S2, three headings,
//! calm and beam wind, 150 s records).

mod common;

use std::collections::HashMap;
use std::path::Path;

type Row = HashMap<String, String>;

fn rows(path: &Path) -> Vec<Row> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    r.records()
        .map(|rec| {
            header
                .iter()
                .cloned()
                .zip(rec.unwrap().iter().map(String::from))
                .collect()
        })
        .collect()
}

fn num(r: &Row, k: &str) -> f64 {
    r[k].parse().unwrap_or_else(|_| panic!("{k} = {:?}", r[k]))
}

/// The summary row of `r`'s case at the point values (draw 0).
fn at_point<'a>(summary: &'a [Row], r: &Row) -> &'a Row {
    summary
        .iter()
        .find(|s| {
            s["param_calibration_draw"] == "0"
                && ["method", "wave_heading_deg", "environment"]
                    .iter()
                    .all(|k| s[*k] == r[*k])
        })
        .unwrap()
}

/// A diagnosis.json naming a thrust efficiency of 0.9 with `spread` (a JSON fragment:
/// `covariance` or `interval`), and a model discrepancy of the DP mean force.
fn diagnosis(dir: &Path, spread: &str) -> std::path::PathBuf {
    let p = dir.join("diagnosis.json");
    let text = format!(
        r#"{{"verdict": "named", "effects": [{{"name": "thrust_efficiency", "stage": "propulsion",
            "parameters": {{"value": 0.9}}, {spread}}}],
           "discrepancy": [{{"quantity": "mean_force", "metric": "mean_force_n", "items": 12, "sd": 0.2,
                             "unit": "N", "sd_full_scale": 13120.0}}]}}"#
    );
    std::fs::write(&p, text).unwrap();
    p
}

fn run(dir: &Path, cal: &Path, draws: &str, extra: &[&str]) -> std::path::PathBuf {
    let out = dir.join(format!("run-{draws}-{}", extra.len()));
    run_into(&out, cal, draws, extra);
    out
}

/// `dpmc run` of the small twin campaign, 3 seeds, with `cal` and `draws` into `out`.
fn run_into(out: &Path, cal: &Path, draws: &str, extra: &[&str]) {
    let campaign = common::repo().join("tests/data/twin-small.toml");
    let mut args = vec![
        "run",
        campaign.to_str().unwrap(),
        "--seeds",
        "3",
        "--backend",
        "cpu",
        "--calibration",
        cal.to_str().unwrap(),
        "--calibration-draws",
        draws,
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(extra);
    common::dpmc_ok(&args);
}

/// With zero spread every draw is the point value, so the draws reproduce the point run on
/// the same seeds bit for bit and the intervals with calibration are the sampling ones.
#[test]
fn zero_spread_gives_the_sampling_intervals_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let cal = diagnosis(dir.path(), r#""free": ["value"], "covariance": [[0.0]]"#);
    let out = run(dir.path(), &cal, "3", &[]);
    let table = rows(&out.join("calibration.csv"));
    assert_eq!(table.len(), 12 * 21, "12 cases x 21 statistics");
    for r in &table {
        assert_eq!(r["combined_lo"], r["sampling_lo"], "{r:?}");
        assert_eq!(r["combined_hi"], r["sampling_hi"], "{r:?}");
        assert_eq!(num(r, "calibration_sd"), 0.0, "{r:?}");
        assert_eq!(r["draws"], "3");
    }
    // The summary has the point cases and three identical copies.
    let summary = rows(&out.join("summary.csv"));
    assert_eq!(summary.len(), 48);
    for r in &summary {
        let twin = at_point(&summary, r);
        assert_eq!(r["mean_force_n"], twin["mean_force_n"]);
        assert_eq!(r["radius_max_p90_m"], twin["radius_max_p90_m"]);
    }
}

/// A thrust efficiency known to +-0.05 (95%): the DP must command the environment's mean load
/// divided by the efficiency, so under every draw the mean DP force times the draw's efficiency is
/// the point run's (common seeds), the moorings do not move at all, every interval with
/// calibration holds the sampling one, and the model discrepancy widens the mean force further.
#[test]
fn a_thrust_efficiency_spread_moves_the_dp_force_as_one_over_the_efficiency() {
    let dir = tempfile::tempdir().unwrap();
    // No covariance: an older diagnosis, whose interval gives the spread.
    let cal = diagnosis(dir.path(), r#""interval": {"value": [0.85, 0.95]}"#);
    let out = run(dir.path(), &cal, "8", &["--discrepancy"]);
    let summary = rows(&out.join("summary.csv"));
    let point = |r: &Row| at_point(&summary, r);
    let mut efficiencies = Vec::new();
    for r in summary
        .iter()
        .filter(|r| r["method"] == "dp" && r["param_calibration_draw"] != "0")
    {
        let p = point(r);
        let (eta, eta0) = (num(r, "param_uniform_efficiency"), num(p, "param_uniform_efficiency"));
        assert_eq!(eta0, 0.9);
        efficiencies.push(eta);
        let ratio = num(r, "mean_force_n") * eta / (num(p, "mean_force_n") * eta0);
        assert!((ratio - 1.0).abs() < 0.01, "F eta / F0 eta0 = {ratio}: {r:?}");
    }
    // The draws span the stated distribution (8 strata of the normal of sd 0.05/1.96 about 0.9,
    // in the parameter's search scale).
    let lo = efficiencies.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = efficiencies.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    assert!(lo < 0.875 && hi > 0.925 && lo > 0.82 && hi < 0.98, "{lo} {hi}");
    let table = rows(&out.join("calibration.csv"));
    for r in &table {
        assert!(
            num(r, "combined_lo") <= num(r, "sampling_lo") && num(r, "combined_hi") >= num(r, "sampling_hi"),
            "{r:?}"
        );
        assert!(
            num(r, "predictive_lo") <= num(r, "combined_lo") && num(r, "predictive_hi") >= num(r, "combined_hi"),
            "{r:?}"
        );
        if r["method"] != "dp" {
            assert_eq!(num(r, "calibration_sd"), 0.0, "thrust does not act on a mooring: {r:?}");
        }
        if r["method"] == "dp" && r["stat"] == "mean_force_n" {
            // sd over draws of F0 eta0 / eta_j: about F0 x sd(eta)/eta, sd(eta) = 0.05 / 1.96.
            let rel = num(r, "calibration_sd") / num(r, "point");
            assert!((rel / (0.05 / 1.96 / 0.9) - 1.0).abs() < 0.2, "relative SD {rel}");
            // 13,120 N at full scale is 0.2 N at 1:40 (x 40^3 x 1.025).
            assert!((num(r, "discrepancy_sd") - 0.2).abs() < 1e-9, "{r:?}");
            assert!(num(r, "predictive_hi") > num(r, "combined_hi"));
        }
    }
    let md = std::fs::read_to_string(out.join("calibration.md")).unwrap();
    assert!(
        md.contains("sampling + calibration 95%") && md.contains("predictive 95%"),
        "{md}"
    );
    // The design report is the point run's: one line per case, not one per draw.
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("twin-small"));
}

/// Bad calibration input is refused before any simulation, naming the file, the key and the fix.
#[test]
fn bad_calibrations_name_the_file_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let campaign = common::repo().join("tests/data/twin-small.toml");
    let c = campaign.to_str().unwrap();
    let check = |json: &str, extra: &[&str], expect: &[&str]| {
        let p = dir.path().join("bad.json");
        std::fs::write(&p, json).unwrap();
        let out_dir = dir.path().join("out");
        let mut args = vec![
            "run",
            c,
            "--seeds",
            "1",
            "--calibration",
            p.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
        ];
        args.extend(extra);
        let o = common::dpmc().args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{json}: {err}");
        for e in expect {
            assert!(err.contains(e), "{json}: expected `{e}` in: {err}");
        }
        assert!(!out_dir.join("summary.csv").exists());
    };
    check("not json", &[], &["bad.json", "not JSON"]);
    check("{}", &[], &["bad.json", "`effects`", "Fix:"]);
    check(r#"{"effects": []}"#, &[], &["named no effect", "without --calibration"]);
    check(
        r#"{"effects": [{"name": "no_such_effect", "parameters": {"value": 1}}]}"#,
        &[],
        &["effects[0].parameters", "no_such_effect"],
    );
    check(
        r#"{"effects": [{"name": "thrust_efficiency", "parameters": {"value": 0.9}, "free": ["value"], "covariance": [[0.1, 0.0]]}]}"#,
        &[],
        &["effects[0].covariance", "1 x 1"],
    );
    check(
        r#"{"effects": [{"name": "thrust_efficiency", "parameters": {"value": 0.9}, "free": ["value"]}]}"#,
        &[],
        &["effects[0].interval", "no `covariance`"],
    );
    check(
        r#"{"effects": [{"name": "thrust_efficiency", "parameters": {"value": 0.9}, "free": ["value"], "covariance": [[0.001]]}]}"#,
        &["--effect", "thrust_efficiency=0.8"],
        &["already sets `thrust_efficiency`", "Fix:"],
    );
    check(
        r#"{"effects": [{"name": "thrust_efficiency", "parameters": {"value": 0.9}, "free": ["value"], "covariance": [[0.001]]}]}"#,
        &["--discrepancy"],
        &["has no `discrepancy`", "Fix:"],
    );
}

/// A calibrated run's shards merge, with the same --calibration, into the whole run's files byte
/// for byte (the draws, the summary and the calibration tables); without it the merge is refused
/// and says to give the flags the shards ran with.
#[test]
fn a_calibrated_run_merges_from_its_shards() {
    let dir = tempfile::tempdir().unwrap();
    let cal = diagnosis(dir.path(), r#""free": ["value"], "covariance": [[0.0006]]"#);
    let whole = run(dir.path(), &cal, "2", &["--discrepancy"]);
    let sharded = dir.path().join("sharded");
    for i in ["1/2", "2/2"] {
        run_into(&sharded, &cal, "2", &["--discrepancy", "--shard", i]);
    }
    let merged = dir.path().join("merged");
    let err = common::dpmc_refused(&["merge", sharded.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert!(err.contains("--calibration"), "the refusal names the flag: {err}");
    common::dpmc_ok(&[
        "merge",
        sharded.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
        "--calibration",
        cal.to_str().unwrap(),
        "--calibration-draws",
        "2",
        "--discrepancy",
    ]);
    for f in ["realisations.csv", "summary.csv", "calibration.csv", "calibration.md"] {
        let a = std::fs::read(whole.join(f)).unwrap();
        let b = std::fs::read(merged.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(a == b, "{f} of the merged shards differs from the whole run's");
    }
}

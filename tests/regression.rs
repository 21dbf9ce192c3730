//! `dpmc compare` and `run --baseline` on real runs: two runs of one campaign with different
//! campaign seeds (so different seas) pass; a run with the DP sway gains cut to a quarter (a
//! watch circle about twice as wide) fails, and an absolute watch-circle limit is enforced.

mod common;

use std::path::Path;
use std::process::Command;

/// A DP beam-sea campaign with `seed`, the sway P and D gains times `gain` (written to `dir`).
fn campaign(dir: &Path, seed: u32, gain: f64) -> std::path::PathBuf {
    let vessel = common::vessel_path().display().to_string();
    let text = format!(
        "vessel = {vessel:?}\nmethods = [\"dp\"]\nheadings_deg = [90.0]\ngain_sets = [\"g\"]\n\
         [campaign]\nname = \"regression\"\nseed = {seed}\nseeds = 12\nscale = \"model\"\nlambda = 40.0\ng = 9.808\n\
         [time]\ndt_s = 0.05\nduration_s = 400.0\nwarmup_s = 60.0\n\
         [waves]\nhs_m = 0.092\ntp_s = 1.534\n\
         [gains.g]\np_surge_n_per_m = 150.0\nd_surge_ns_per_m = 427.2\np_sway_n_per_m = {}\nd_sway_ns_per_m = {}\n\
         p_yaw_nm_per_deg = 13.6\nd_yaw_nms_per_deg = 100.0\n\
         [[environment]]\nname = \"none\"\n",
        151.4 * gain,
        980.6 * gain.sqrt()
    );
    let path = dir.join(format!("c-{seed}-{gain}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

fn dpmc(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_dpmc"))
        .args(args)
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .unwrap()
}

fn run(campaign: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "run",
        campaign.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--backend",
        "cpu",
        "--threads",
        "2",
    ];
    args.extend_from_slice(extra);
    dpmc(&args)
}

#[test]
fn compare_passes_other_seeds_and_fails_a_changed_gain() {
    let dir = tempfile::tempdir().unwrap();
    let (base, other, soft) = (
        dir.path().join("base"),
        dir.path().join("other"),
        dir.path().join("soft"),
    );
    assert!(run(&campaign(dir.path(), 1, 1.0), &base, &[]).status.success());
    // Different seas, same model: within the Monte Carlo intervals.
    let o = run(
        &campaign(dir.path(), 2, 1.0),
        &other,
        &["--baseline", base.to_str().unwrap()],
    );
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{text}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(text.contains("Every check passed"), "{text}");
    // A run with an effect is not the same conditions (its summary keys carry the effect's
    // parameter): the gate fails instead of passing with nothing compared.
    let effect = dir.path().join("effect");
    assert!(run(
        &campaign(dir.path(), 1, 1.0),
        &effect,
        &["--effect", "thrust_efficiency=0.8"]
    )
    .status
    .success());
    let o = dpmc(&["compare", base.to_str().unwrap(), effect.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&o.stdout);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{text}");
    assert!(
        text.contains("nothing was compared")
            && text.contains("Only in the new run")
            && err.contains("cannot be judged"),
        "{text}\n{err}"
    );
    // A run with a heading more: refused (exit 2) naming --allow-missing; with it, the heading
    // both have is judged (other seas, same model: passes) and the other listed.
    let wider_campaign = dir.path().join("wider.toml");
    let text = std::fs::read_to_string(campaign(dir.path(), 2, 1.0)).unwrap();
    std::fs::write(
        &wider_campaign,
        text.replace("headings_deg = [90.0]", "headings_deg = [45.0, 90.0]"),
    )
    .unwrap();
    let wider = dir.path().join("wider");
    assert!(run(&wider_campaign, &wider, &[]).status.success());
    let o = dpmc(&["compare", base.to_str().unwrap(), wider.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--allow-missing"));
    let o = dpmc(&[
        "compare",
        base.to_str().unwrap(),
        wider.to_str().unwrap(),
        "--allow-missing",
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{text}");
    assert!(
        text.starts_with("# dpmc compare") && text.contains("listed and not judged"),
        "{text}"
    );
    // Softer sway gains: the watch circle grows beyond tolerance and noise.
    assert!(run(&campaign(dir.path(), 1, 0.25), &soft, &[]).status.success());
    let o = dpmc(&["compare", base.to_str().unwrap(), soft.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{text}");
    assert!(
        text.contains("| radius_max_p90_m |") && text.contains("MOVED"),
        "{text}"
    );
    // An absolute limit between the two P90 radii: the stiff run meets it, the soft one does not.
    let p90 = |dir: &Path| -> f64 {
        let mut r = csv::Reader::from_path(dir.join("summary.csv")).unwrap();
        let i = r
            .headers()
            .unwrap()
            .iter()
            .position(|h| h == "radius_max_p90_m")
            .unwrap();
        r.records().next().unwrap().unwrap()[i].parse().unwrap()
    };
    let (a, b) = (p90(&base), p90(&soft));
    assert!(b > 1.5 * a, "soft gains widen the watch circle: {a} -> {b}");
    let limit = format!("radius_max_p90_m={}", 0.5 * (a + b));
    let ok = dpmc(&[
        "compare",
        base.to_str().unwrap(),
        other.to_str().unwrap(),
        "--max",
        &limit,
    ]);
    assert_eq!(ok.status.code(), Some(0), "{}", String::from_utf8_lossy(&ok.stdout));
    let bad = dpmc(&[
        "compare",
        base.to_str().unwrap(),
        soft.to_str().unwrap(),
        "--stat",
        "mean_fx_n=10",
        "--max",
        &limit,
    ]);
    let text = String::from_utf8_lossy(&bad.stdout);
    assert_eq!(bad.status.code(), Some(1), "{text}");
    assert!(text.contains("EXCEEDED"), "{text}");
    // The documented CI script (examples/ci) on the same inputs: passes, then fails on the
    // soft gains' campaign.
    let bin = Path::new(env!("CARGO_BIN_EXE_dpmc")).parent().unwrap().to_path_buf();
    let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap_or_default());
    let script = common::repo().join("examples/ci/check-watch-circle.sh");
    let limit_value = format!("{}", 0.5 * (a + b));
    let ci = |c: &Path| {
        Command::new("sh")
            .arg(&script)
            .args([c.to_str().unwrap(), base.to_str().unwrap(), &limit_value, "12"])
            .current_dir(dir.path())
            .env("PATH", &path)
            .env("XDG_RUNTIME_DIR", std::env::temp_dir())
            .output()
            .unwrap()
    };
    let good = ci(&campaign(dir.path(), 3, 1.0));
    assert_eq!(good.status.code(), Some(0), "{}", String::from_utf8_lossy(&good.stdout));
    assert!(dir.path().join("results/ci/c-3-1/compare.md").exists());
    let soft_ci = ci(&campaign(dir.path(), 3, 0.25));
    assert_eq!(
        soft_ci.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&soft_ci.stdout)
    );
    // A bad statistic name is an error (exit 2) that names the column.
    let e = dpmc(&[
        "compare",
        base.to_str().unwrap(),
        soft.to_str().unwrap(),
        "--stat",
        "radius_p90",
    ]);
    assert_eq!(e.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&e.stderr).contains("no column `radius_p90`"));
}

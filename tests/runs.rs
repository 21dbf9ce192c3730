//! Whole runs: determinism across threads, every shipped campaign, the command line, bad input,
//! and resuming an interrupted run.

mod common;

use common::dpmc;

use common::run;
use dpmc::backend::cpu::CpuBackend;
use dpmc::backend::Backend;
use dpmc::campaign::Campaign;
use dpmc::progress::Silent;
use dpmc::run::RunOptions;

fn small_body() -> String {
    format!(
        "methods = [\"dp\", \"mooring_s1\"]\nheadings_deg = [45.0, 90.0]\n{}[waves]\nhs_m = 0.092\ntp_s = 1.534\ncomponents = 60\n\
         [dp]\nkeepout = true\n[dp.losses]\nthruster_interaction = true\n\
         [[environment]]\nname = \"beam\"\nwind = {{ label = \"beam\", speed_mps = 1.79, direction_deg = 90.0, gust_components = 16 }}\n\
         current = {{ speed_mps = 0.02, direction_deg = 30.0, relative_to = \"waves\" }}\n",
        common::header(3, 0.05, 60.0, 5.0)
    )
}

#[test]
fn bit_identical_for_one_and_two_threads_and_repeat_runs() {
    let c = common::campaign(&small_body()).scenario;
    let batch = c.realisations(3).unwrap();
    let one = CpuBackend::new(1).unwrap().run(&c, &batch, &|_| {}).unwrap();
    let two = CpuBackend::new(2).unwrap().run(&c, &batch, &|_| {}).unwrap();
    let again = CpuBackend::new(2).unwrap().run(&c, &batch, &|_| {}).unwrap();
    assert_eq!(one, two);
    assert_eq!(two, again);
    // Different seeds are different seas.
    assert_ne!(one[0].mean_force, one[1].mean_force);
    // The same seed is the same sea in every condition: identical realised Hs.
    assert_eq!(one[0].hs_components, one[3].hs_components);
}

/// Every campaign in campaigns/ (drillship-1to40.toml and any other) loads and runs, shortened.
#[test]
fn every_shipped_campaign_runs() {
    let mut n = 0;
    for entry in std::fs::read_dir(common::repo().join("campaigns")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        n += 1;
        let mut c = Campaign::load(&path).unwrap_or_else(|e| panic!("{e}"));
        c.scenario.settings.duration = 10.0 * c.scenario.settings.dt.max(0.05);
        c.scenario.settings.warmup = 0.0;
        let out = tempfile::tempdir().unwrap();
        let report = run(
            &c,
            &CpuBackend::new(2).unwrap(),
            &RunOptions {
                seeds: Some(1),
                ..RunOptions::new(out.path().to_path_buf())
            },
            &Silent,
        )
        .unwrap();
        assert_eq!(report.summary.cases.len(), c.scenario.cases.len());
        let summary = std::fs::read_to_string(out.path().join("summary.csv")).unwrap();
        let mut lines = summary.lines();
        let header = lines.next().unwrap();
        for col in [
            "method",
            "wave_heading_deg",
            "wind",
            "gain_set",
            "seeds",
            "mean_fx_n",
            "mean_fx_n_ci95",
            "mean_fy_n",
            "mean_mz_nm",
            "sd_position_m",
            "radius_max_mean_m",
            "radius_max_mean_m_ci95",
        ] {
            assert!(
                header.split(',').any(|h| h == col),
                "{}: summary lacks {col}",
                path.display()
            );
        }
        assert_eq!(lines.count(), c.scenario.cases.len());
        for f in ["manifest.toml", "realisations.csv", "summary.json", "summary.md"] {
            assert!(out.path().join(f).exists(), "{}: no {f}", path.display());
        }
    }
    // The shipped campaigns, by name (a new file here is picked up by the loop above too).
    for name in [
        "drillship-1to40.toml",
        "drillship-1to40-gains-keepout.toml",
        "drillship-full-scale.toml",
    ] {
        assert!(common::repo().join("campaigns").join(name).exists(), "{name}");
    }
    assert!(n >= 3);
}

/// `dpmc run CAMPAIGN --out OUT --seeds 2 --threads THREADS`.
/// The memory benchmark's campaign (campaigns/memory-scale.toml, BENCHMARKS.md "Peak memory
/// against the realisation count") is what that section says it is, one condition of 300 steps a
/// realisation, and runs unshortened; its outputs are the same bytes whether the batches are
/// the CPU backend's own (eight lane groups a thread) or three realisations each.
#[test]
fn the_memory_benchmark_campaign_runs_the_same_in_any_batches() {
    let c = Campaign::load(&common::repo().join("campaigns/memory-scale.toml")).unwrap_or_else(|e| panic!("{e}"));
    let settings = &c.scenario.settings;
    assert_eq!(c.scenario.cases.len(), 1);
    assert_eq!(settings.warmup_steps() + settings.record_steps(), 300);
    let seeds = 60;
    let outputs = |max_batch: Option<usize>| {
        let out = tempfile::tempdir().unwrap();
        run(
            &c,
            &CpuBackend::new(2).unwrap(),
            &RunOptions {
                seeds: Some(seeds),
                max_batch,
                ..RunOptions::new(out.path().to_path_buf())
            },
            &Silent,
        )
        .unwrap();
        ["realisations.csv", "summary.json"].map(|f| std::fs::read(out.path().join(f)).unwrap())
    };
    let own = outputs(None);
    let threes = outputs(Some(3));
    let rows = std::str::from_utf8(&own[0]).unwrap().lines().count();
    assert_eq!(rows, seeds as usize + 1, "a header and a row a seed");
    assert!(
        own == threes,
        "realisations.csv or summary.json depends on the batch size"
    );
}

fn run_seeds2(campaign: &std::path::Path, out: &std::path::Path, threads: &str) -> std::process::Output {
    let (c, o) = (campaign.to_str().unwrap(), out.to_str().unwrap());
    dpmc()
        .args(["run", c, "--out", o, "--seeds", "2", "--threads", threads])
        .output()
        .unwrap()
}

#[test]
fn bad_input_names_file_key_and_fix() {
    let dir = tempfile::tempdir().unwrap();
    let good = format!(
        "vessel = {:?}\n{}",
        common::vessel_path().display().to_string(),
        small_body()
    );
    let cases = [
        (
            good.replace("tp_s = 1.534", "tp_s = -1.0"),
            "waves.tp_s",
            "greater than zero",
        ),
        (
            good.replace("\"mooring_s1\"", "\"mooring_s9\""),
            "methods[1]",
            "mooring_s1",
        ),
        (
            good.replace("components = 60", "componets = 60"),
            "componets",
            "unknown field",
        ),
        (good.replace("dt_s = 0.05", "dt_s = 0.0"), "time.dt_s", "Fix"),
    ];
    for (i, (text, key, hint)) in cases.iter().enumerate() {
        let path = dir.path().join(format!("bad{i}.toml"));
        std::fs::write(&path, text).unwrap();
        let out = dpmc().args(["check", path.to_str().unwrap()]).output().unwrap();
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains(&format!("bad{i}.toml")) && err.contains(key) && err.contains(hint),
            "case {i}: {err}"
        );
    }
}

#[test]
fn cli_run_writes_outputs_and_resumes_an_interrupted_run() {
    let dir = tempfile::tempdir().unwrap();
    let text = format!(
        "vessel = {:?}\n{}",
        common::vessel_path().display().to_string(),
        small_body()
    );
    let campaign = dir.path().join("c.toml");
    std::fs::write(&campaign, text).unwrap();
    let full = dir.path().join("full");
    assert!(run_seeds2(&campaign, &full, "2").status.success());
    let rows = std::fs::read_to_string(full.join("realisations.csv")).unwrap();
    assert_eq!(rows.lines().count(), 1 + 4 * 2);
    let manifest = std::fs::read_to_string(full.join("manifest.toml")).unwrap();
    let hash = manifest
        .lines()
        .find_map(|l| l.strip_prefix("campaign_hash = "))
        .unwrap()
        .trim_matches('"')
        .to_string();

    // An interrupted run: two finished rows and a third cut off mid-line.
    let part = dir.path().join("part");
    std::fs::create_dir_all(&part).unwrap();
    let lines: Vec<&str> = rows.lines().collect();
    let torn = &lines[3][..lines[3].len() / 2];
    // The finished batch is sealed by its SHA-256 (the run store's integrity line).
    let batch = format!("{}\n{}\n{}\n", lines[0], lines[1], lines[2]);
    std::fs::write(
        part.join("realisations.partial.csv"),
        format!(
            "# dpmc partial {hash}\n{batch}# batch 3 {}\n{torn}",
            dpmc::io::sha256_hex(batch.as_bytes())
        ),
    )
    .unwrap();
    assert!(run_seeds2(&campaign, &part, "1").status.success());
    assert_eq!(std::fs::read_to_string(part.join("realisations.csv")).unwrap(), rows);
    let m2 = std::fs::read_to_string(part.join("manifest.toml")).unwrap();
    assert!(m2.contains("resumed_realisations = 2"), "{m2}");
    assert!(!part.join("realisations.partial.csv").exists());

    // A partial file of another campaign is refused, not mixed in.
    std::fs::write(
        part.join("realisations.partial.csv"),
        "# dpmc partial 0000000000000000\n",
    )
    .unwrap();
    let out = run_seeds2(&campaign, &part, "2");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--fresh"));
}

/// `--target-ci`: seeds are added per condition until the named half-widths are within the
/// target, in the fixed seed order (the rows are those of a plain run with the same seeds), and
/// the manifest records the seeds each condition used.
#[test]
fn target_ci_adds_seeds_where_needed_and_stays_reproducible() {
    use common::run_to_target;
    use dpmc::run::Target;
    let body = format!(
        "methods = [\"dp\", \"mooring_s2\"]\nheadings_deg = [90.0]\n{}[waves]\nhs_m = 0.092\ntp_s = 1.534\n[[environment]]\nname = \"none\"\n",
        common::header(4, 0.05, 200.0, 40.0)
    );
    let c = common::campaign(&body);
    let target = Target {
        rel: 0.02,
        stats: vec!["mean_force_n".into()],
        start: 4,
        step: 4,
    };
    let out = tempfile::tempdir().unwrap();
    let opts = |p: &std::path::Path| RunOptions {
        seeds: None,
        ..RunOptions::new(p.to_path_buf())
    };
    let cpu = CpuBackend::new(2).unwrap();
    let report = run_to_target(&c, &cpu, &opts(out.path()), &target, 24, &Silent).unwrap();
    for case in &report.summary.cases {
        let e = case.metric("mean_force_n").unwrap();
        assert!(
            e.ci95 <= 0.02 * e.mean.abs() || case.seeds == 24,
            "{:?}: {} seeds, half-width {} of {}",
            case.labels.method,
            case.seeds,
            e.ci95,
            e.mean
        );
        assert_eq!(case.seeds % 4, 0);
    }
    let used: Vec<usize> = report.summary.cases.iter().map(|c| c.seeds).collect();
    assert!(used.iter().any(|&n| n > 4), "seeds were added: {used:?}");
    let manifest = std::fs::read_to_string(out.path().join("manifest.toml")).unwrap();
    assert!(manifest.contains("seeds_by_condition"), "{manifest}");
    // Whether each condition met the target is recorded: met exactly where the half-width is
    // within 2% of the mean.
    let m: toml::Value = toml::from_str(&manifest).unwrap();
    let met: Vec<bool> = m["target_met_by_condition"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_bool().unwrap())
        .collect();
    for (case, met) in report.summary.cases.iter().zip(&met) {
        let e = case.metric("mean_force_n").unwrap();
        assert_eq!(*met, e.ci95 <= 0.02 * e.mean.abs(), "{:?}", case.labels.method);
    }
    // The same rows as a plain run of that many seeds, condition by condition.
    let plain = tempfile::tempdir().unwrap();
    let most = report.summary.cases.iter().map(|c| c.seeds).max().unwrap() as u32;
    let full = run(
        &c,
        &cpu,
        &RunOptions {
            seeds: Some(most),
            ..opts(plain.path())
        },
        &Silent,
    )
    .unwrap();
    for (a, b) in report.summary.cases.iter().zip(&full.summary.cases) {
        if a.seeds as u32 == most {
            assert_eq!(a.metric("mean_force_n"), b.metric("mean_force_n"));
        }
    }
    let bad = Target {
        stats: vec!["nope".into()],
        ..target
    };
    let e = run_to_target(&c, &cpu, &opts(out.path()), &bad, 24, &Silent).unwrap_err();
    assert!(e.to_string().contains("--ci-stat nope"), "{e}");
}

/// A thread count far beyond the machine is refused with the fix, not spawned.
#[test]
fn absurd_thread_counts_are_refused() {
    let e = CpuBackend::new(100_000).err().expect("refused");
    assert!(e.to_string().contains("--threads 100000"), "{e}");
    assert!(e.to_string().contains("use 0"), "{e}");
    assert!(CpuBackend::new(2).is_ok());
}

//! Hardening (issue 17): finished results cannot be silently altered (sealed partial batches,
//! sealed shard outputs), writes stay inside `--out` (planted symlinks are replaced, never
//! written through; a symlinked output folder is refused before any work), inputs are checked
//! before any work (a FIFO, a device, an oversized file, a conflicting WAMIT duplicate, a name
//! that would leave the folder), and the default campaign runs without the source tree.

mod common;

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use common::{dpmc, merge, run, small_campaign_text, vessel_copy, StopAfterFirst};
use dpmc::backend::cpu::CpuBackend;
use dpmc::campaign::Campaign;
use dpmc::progress::Silent;
use dpmc::run::{RunOptions, Shard};

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn read(p: impl AsRef<Path>) -> String {
    std::fs::read_to_string(p.as_ref()).unwrap_or_else(|e| panic!("{}: {e}", p.as_ref().display()))
}

/// `dpmc ARGS` with a 60 s guard against a hang; returns (exit code, stderr).
fn dpmc_in_time(args: &[&str]) -> (Option<i32>, String) {
    let mut child = dpmc()
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    for _ in 0..600 {
        if child.try_wait().unwrap().is_some() {
            let o = child.wait_with_output().unwrap();
            return (o.status.code(), String::from_utf8_lossy(&o.stderr).to_string());
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    child.kill().unwrap();
    panic!("dpmc {args:?} hung for 60 s");
}

/// `check` and `run` both refuse `campaign` with exit 2 and every needle in the error, and the
/// run simulated nothing (no partial file, no results).
fn refused_before_work(campaign: &Path, needles: &[&str]) {
    let out = campaign.with_extension("out");
    let c = campaign.to_str().unwrap();
    for args in [
        vec!["check", c],
        vec!["run", c, "--backend", "cpu", "--out", out.to_str().unwrap()],
    ] {
        let (code, err) = dpmc_in_time(&args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        for n in needles {
            assert!(err.contains(n), "{args:?}: `{n}` not in: {err}");
        }
        assert!(!out.join("realisations.partial.csv").exists() && !out.join("realisations.csv").exists());
    }
}

/// `text` with the `field`-th comma-separated field of line `line` (0-based) replaced by `to`.
fn with_field(text: &str, line: usize, field: usize, to: &str) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut fields: Vec<&str> = lines[line].split(',').collect();
    assert_ne!(fields[field], to);
    fields[field] = to;
    lines[line] = fields.join(",");
    lines.join("\n") + "\n"
}

/// A partial file is sealed batch by batch: a number changed (or a NaN typed) in a finished row
/// is refused on resume, naming the file and the lines, with nothing recomputed over it; the
/// original file resumes.
#[test]
fn an_altered_partial_file_is_refused_on_resume() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let campaign = write(
        d,
        "c.toml",
        &small_campaign_text("alter", &common::vessel_path(), 12, 20.0),
    );
    let c = Campaign::load(&campaign).unwrap();
    let out = d.join("out");
    let stop = Arc::new(AtomicBool::new(false));
    let opts = RunOptions {
        stop: Some(stop.clone()),
        ..RunOptions::new(&out)
    };
    run(&c, &CpuBackend::new(1).unwrap(), &opts, &StopAfterFirst(stop)).unwrap_err();
    let partial = out.join("realisations.partial.csv");
    let original = read(&partial);
    let first_row = original.lines().position(|l| !l.starts_with('#')).unwrap() + 1;
    let last_field = original.lines().nth(first_row).unwrap().split(',').count() - 1;
    for to in ["1.5", "NaN"] {
        std::fs::write(&partial, with_field(&original, first_row, last_field, to)).unwrap();
        let (code, err) = dpmc_in_time(&[
            "run",
            campaign.to_str().unwrap(),
            "--backend",
            "cpu",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, Some(2), "{err}");
        for needle in [
            "realisations.partial.csv",
            &format!("lines {first_row}-"),
            "altered",
            "--fresh",
        ] {
            assert!(err.contains(needle), "`{needle}` not in: {err}");
        }
        assert!(!out.join("realisations.csv").exists());
    }
    std::fs::write(&partial, &original).unwrap();
    let report = run(&c, &CpuBackend::new(1).unwrap(), &RunOptions::new(&out), &Silent).unwrap();
    assert!(report.resumed >= 1, "{report:?}");
}

/// Each shard's manifest seals its `realisations.csv`: a changed number, a NaN or a removed row
/// is refused by `merge`, naming the file and the lines; the restored shards merge.
#[test]
fn an_altered_shard_is_refused_by_merge() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let c = Campaign::load(&write(
        d,
        "c.toml",
        &small_campaign_text("seal", &common::vessel_path(), 3, 20.0),
    ))
    .unwrap();
    let out = d.join("out");
    for i in 1..=2 {
        let opts = RunOptions {
            shard: Some(Shard::new(i, 2).unwrap()),
            ..RunOptions::new(&out)
        };
        run(&c, &CpuBackend::new(2).unwrap(), &opts, &Silent).unwrap();
    }
    let table = out.join("shard-2-of-2/realisations.csv");
    let original = read(&table);
    let last_field = original.lines().next().unwrap().split(',').count() - 1;
    let removed: String = original.lines().take(2).map(|l| format!("{l}\n")).collect();
    for (altered, needle) in [
        (with_field(&original, 2, last_field, "1.5"), "lines 2-257"),
        (with_field(&original, 2, last_field, "NaN"), "lines 2-257"),
        (removed, "rows added or removed"),
    ] {
        std::fs::write(&table, altered).unwrap();
        let e = merge(&[out.clone()], &c, &d.join("merged")).unwrap_err().to_string();
        for n in ["shard-2-of-2/realisations.csv", needle, "--fresh"] {
            assert!(e.contains(n), "`{n}` not in: {e}");
        }
        assert!(!d.join("merged/realisations.csv").exists());
    }
    std::fs::write(&table, &original).unwrap();
    merge(&[out], &c, &d.join("merged")).unwrap();
}

/// Symlinks planted inside `--out` are replaced, never written through; a symlinked `plots/`
/// is refused before anything is simulated, and nothing lands in the folder it points to.
#[test]
fn writes_stay_inside_out() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let campaign = write(
        d,
        "c.toml",
        &small_campaign_text("links", &common::vessel_path(), 2, 20.0),
    );
    let outside = d.join("outside");
    std::fs::create_dir_all(&outside).unwrap();
    let victim = write(&outside, "victim.txt", "keep");
    let out = d.join("out");
    std::fs::create_dir_all(out.join("plots")).unwrap();
    for planted in ["plots/force-dp.png", "report.tmp", "report.md.tmp", "summary.csv"] {
        std::os::unix::fs::symlink(&victim, out.join(planted)).unwrap();
    }
    let (code, err) = dpmc_in_time(&[
        "run",
        campaign.to_str().unwrap(),
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(read(&victim), "keep");
    for written in ["plots/force-dp.png", "summary.csv"] {
        let m = std::fs::symlink_metadata(out.join(written)).unwrap();
        assert!(m.is_file() && !m.file_type().is_symlink(), "{written} is still a link");
    }

    let out2 = d.join("out2");
    std::fs::create_dir_all(&out2).unwrap();
    std::os::unix::fs::symlink(&outside, out2.join("plots")).unwrap();
    let (code, err) = dpmc_in_time(&[
        "run",
        campaign.to_str().unwrap(),
        "--backend",
        "cpu",
        "--out",
        out2.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("plots") && err.contains("symbolic link"), "{err}");
    assert_eq!(
        std::fs::read_dir(&outside).unwrap().count(),
        1,
        "files landed outside --out"
    );
    assert!(
        !out2.join("realisations.partial.csv").exists(),
        "it simulated before refusing"
    );
}

/// A FIFO, a device and an oversized file named as WAMIT files are refused at once, by name.
#[test]
fn inputs_that_are_not_regular_bounded_files_are_refused_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let vessel = vessel_copy(d);
    let campaign = write(d, "c.toml", &small_campaign_text("inputs", &vessel, 2, 20.0));
    let f9 = d.join("wamit/mss-fpso/fpso.9");
    let original = std::fs::read(&f9).unwrap();
    std::fs::remove_file(&f9).unwrap();
    assert!(std::process::Command::new("mkfifo")
        .arg(&f9)
        .status()
        .unwrap()
        .success());
    refused_before_work(&campaign, &["fpso.9", "not a regular file"]);
    std::fs::remove_file(&f9).unwrap();
    std::os::unix::fs::symlink("/dev/zero", &f9).unwrap();
    refused_before_work(&campaign, &["fpso.9", "not a regular file"]);
    std::fs::remove_file(&f9).unwrap();
    let big = std::fs::File::create(&f9).unwrap();
    big.set_len(dpmc::io::MAX_INPUT_BYTES + 1).unwrap();
    drop(big);
    refused_before_work(&campaign, &["fpso.9", "input limit"]);
    std::fs::write(&f9, original).unwrap();
    let (code, err) = dpmc_in_time(&["check", campaign.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{err}");
}

/// A WAMIT row repeated with the same values is harmless; repeated with other values it is
/// refused, naming both lines (it used to pass `check` and change the results).
#[test]
fn conflicting_wamit_duplicates_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let vessel = vessel_copy(d);
    let campaign = write(d, "c.toml", &small_campaign_text("dups", &vessel, 2, 20.0));
    let f1 = d.join("wamit/mss-fpso/fpso.1");
    let original = read(&f1);
    let lines = original.lines().count();
    let first = original.lines().next().unwrap().to_string();
    std::fs::write(&f1, format!("{original}{first}\n")).unwrap();
    let (code, err) = dpmc_in_time(&["check", campaign.to_str().unwrap()]);
    assert_eq!(code, Some(0), "an equal duplicate: {err}");
    let last = first.split_whitespace().last().unwrap();
    let conflicting = first.replacen(last, "9.999999E+03", 1);
    std::fs::write(&f1, format!("{original}{conflicting}\n")).unwrap();
    refused_before_work(
        &campaign,
        &[
            &format!("fpso.1:{}", lines + 1),
            "repeats the entry",
            "line 1 ",
            "rerun WAMIT",
        ],
    );
}

/// A mooring name that becomes part of a file name may not hold a path separator: refused at
/// load (it used to fail after the whole simulation, leaving no report).
#[test]
fn a_name_that_would_leave_the_output_folder_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let vessel = vessel_copy(d);
    std::fs::write(
        &vessel,
        read(&vessel).replacen("[mooring.s1]", "[mooring.\"../s1\"]", 1),
    )
    .unwrap();
    let text = small_campaign_text("names", &vessel, 2, 20.0).replacen("\"mooring_s1\"", "\"mooring_../s1\"", 1);
    let campaign = write(d, "c.toml", &text);
    refused_before_work(&campaign, &["methods[1]", "file names", "rename"]);
}

/// `dpmc run` with no campaign, outside any checkout: the built-in default (the paper's
/// programme) is written to the data folder and run, with the same rows as the source tree's.
#[test]
fn the_default_campaign_runs_without_the_source_tree() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = dpmc()
        .current_dir(d)
        .env("XDG_DATA_HOME", d.join("data"))
        .args(["run", "--seeds", "1", "--backend", "cpu", "--out", "builtin"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("built-in default"), "{err}");
    let tree = d.join("tree");
    common::dpmc_ok(&[
        "run",
        common::repo().join("campaigns/drillship-1to40.toml").to_str().unwrap(),
        "--seeds",
        "1",
        "--backend",
        "cpu",
        "--out",
        tree.to_str().unwrap(),
    ]);
    assert_eq!(
        read(d.join("builtin/realisations.csv")),
        read(tree.join("realisations.csv"))
    );
}

/// Shell completions, the man page and the JSON Schemas come from the definitions the program
/// itself uses: the completions and the man page know every subcommand, and the schemas in
/// docs/schema/ are what `dpmc schema` prints now (regenerate them with the command).
#[test]
fn completions_man_page_and_schemas_are_generated_from_the_definitions() {
    let bash = String::from_utf8(common::dpmc_ok(&["completions", "bash"]).stdout).unwrap();
    let man = String::from_utf8(common::dpmc_ok(&["man"]).stdout).unwrap();
    assert!(
        man.starts_with(".ie") || man.contains(".TH dpmc"),
        "{}",
        &man[..200.min(man.len())]
    );
    for sub in [
        "run",
        "merge",
        "capability",
        "diagnose",
        "twin",
        "check",
        "bench",
        "schema",
    ] {
        assert!(bash.contains(sub), "completions lack `{sub}`");
        assert!(man.contains(sub), "the man page lacks `{sub}`");
        // Every page the main one cites, dpmc-SUB(1), exists: `dpmc man SUB`.
        if man.contains(&format!("dpmc\\-{sub}(1)")) || man.contains(&format!("dpmc-{sub}(1)")) {
            let page = String::from_utf8(common::dpmc_ok(&["man", sub]).stdout).unwrap();
            assert!(
                page.contains(&format!(".TH dpmc-{sub}")),
                "dpmc man {sub}: {}",
                &page[..200.min(page.len())]
            );
        }
    }
    assert!(man.contains("(1)"), "the main page cites no subcommand page");
    let e = common::dpmc_refused(&["man", "sail"]);
    assert!(e.contains("`sail`") && e.contains("run"), "{e}");
    for (file, keys) in [
        ("campaign", ["vessel", "methods", "headings_deg", "wave_override"]),
        ("vessel", ["thruster", "mooring", "hydro", "observer"]),
    ] {
        let printed = String::from_utf8(common::dpmc_ok(&["schema", file]).stdout).unwrap();
        let committed = read(common::repo().join(format!("docs/schema/{file}.schema.json")));
        assert_eq!(
            printed.trim(),
            committed.trim(),
            "docs/schema/{file}.schema.json is stale: `dpmc schema {file} > docs/schema/{file}.schema.json`"
        );
        let v: serde_json::Value = serde_json::from_str(&printed).unwrap();
        assert_eq!(
            v["additionalProperties"],
            serde_json::json!(false),
            "unknown keys must be flagged"
        );
        for k in keys {
            assert!(
                v["properties"].get(k).is_some(),
                "{file}: no `{k}` in {}",
                v["properties"]
            );
        }
    }
}

/// `run --trace INDEX` writes that realisation's time series (every step, warm-up included)
/// and nothing else; over the record its mean stationkeeping force is the realisation's
/// `mean_fx_n` in realisations.csv.
#[test]
fn a_trace_is_the_time_series_of_one_realisation() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let campaign = write(
        d,
        "c.toml",
        &small_campaign_text("trace", &common::vessel_path(), 2, 20.0),
    );
    let c = campaign.to_str().unwrap();
    let full = d.join("full");
    common::dpmc_ok(&["run", c, "--backend", "cpu", "--out", full.to_str().unwrap()]);
    let traced = d.join("traced");
    common::dpmc_ok(&["run", c, "--trace", "3", "--out", traced.to_str().unwrap()]);
    assert!(!traced.join("realisations.csv").exists());
    let text = read(traced.join("trace-3.csv"));
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert!(
        (rows.len() as i64 - 500).abs() <= 1,
        "{} rows for 25 s at 0.05 s",
        rows.len()
    );
    let record: Vec<&Vec<f64>> = rows.iter().filter(|r| r[0] > 5.0 + 1e-9).collect();
    let mean_fx = -record.iter().map(|r| r[9]).sum::<f64>() / record.len() as f64;
    let table = read(full.join("realisations.csv"));
    let header: Vec<&str> = table.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "mean_fx_n").unwrap();
    let row: Vec<&str> = table.lines().nth(4).unwrap().split(',').collect();
    assert_eq!(row[0], "3");
    let want: f64 = row[col].parse().unwrap();
    assert!(
        (mean_fx - want).abs() <= 0.02 * want.abs() + 1e-3,
        "trace {mean_fx} vs realisations.csv {want}"
    );
    let (code, err) = dpmc_in_time(&["run", c, "--trace", "99", "--out", traced.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--trace 99") && err.contains("0 to 7"), "{err}");
}

/// Plots that do not mislead: with two headings the per-heading statistics are charts against
/// heading (a polar of two headings reads as a shape that is not there); every condition has a
/// histogram (six to a page) with its P90 and Gumbel MPM marked, the values in the axis's unit;
/// report.md states the environments and the vessel it ran, the gains with their units.
#[test]
fn plots_and_report_show_every_condition_and_what_was_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let text = small_campaign_text("plots", &common::vessel_path(), 3, 20.0).replace(
        "[[environment]]\nname = \"beam\"",
        "[[environment]]\nname = \"calm\"\n\n[[environment]]\nname = \"beam\"",
    );
    let campaign = write(d, "c.toml", &text);
    let out = d.join("out");
    common::dpmc_ok(&[
        "run",
        campaign.to_str().unwrap(),
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    let force = read(out.join("plots/force-dp.svg"));
    assert!(
        force.contains("wave heading (deg, from the bow"),
        "two headings drawn as a polar"
    );
    // 2 methods x 2 headings x 2 environments = 8 conditions: two pages, every one titled.
    let pages: String = ["01", "02"]
        .iter()
        .map(|p| read(out.join(format!("plots/radius-histograms-{p}.svg"))))
        .collect();
    assert!(!out.join("plots/radius-histograms-03.svg").exists());
    for method in ["dp", "mooring_s1"] {
        for env in ["calm", "beam"] {
            for h in ["45 deg", "90 deg"] {
                let title = format!("{method}, environment {env}, gains ");
                assert!(
                    pages.contains(&title) && pages.contains(h),
                    "no histogram of {method} {env} {h}"
                );
            }
        }
    }
    assert_eq!(pages.matches("Gumbel MPM = ").count(), 8);
    assert!(pages.contains(" m\n</text>"), "legend values without their unit");
    let report = read(out.join("report.md"));
    for needle in [
        "## Environments",
        "| calm |",
        "1.79 from 90",
        "## Vessel",
        "springs",
        "Kp",
        " N s/m",
        "| drillship-1to40 |",
    ] {
        assert!(report.contains(needle), "`{needle}` not in report.md");
    }
}

/// A wave override matches its heading modulo 360: one at 315 deg holds for a heading written
/// -45, and leaves the 90 deg heading as the campaign's waves.
#[test]
fn a_wave_override_matches_its_heading_modulo_360() {
    let dir = tempfile::tempdir().unwrap();
    let text = small_campaign_text("override", &common::vessel_path(), 1, 20.0)
        .replace("headings_deg = [45.0, 90.0]", "headings_deg = [-45.0, 90.0]")
        + "\n[[wave_override]]\nheading_deg = 315.0\nhs_m = 0.12\ntp_s = 1.6\n";
    let campaign = write(dir.path(), "c.toml", &text);
    let c = dpmc::campaign::Campaign::load(&campaign).unwrap();
    for case in &c.scenario.cases {
        let hs = case.condition.waves.as_ref().unwrap().spectrum.hs;
        let want = if case.labels.wave_heading_deg == -45.0 {
            0.12
        } else {
            0.092
        };
        assert!((hs - want).abs() < 1e-12, "{:?}: Hs {hs}", case.labels);
    }
}

//! The bad-input gate (issue 7): every bad file below is refused by `dpmc check` AND by `dpmc run`
//! before anything is written, with an error that names the file, the key (or line) and the fix,
//! saying each thing once. Property-based fuzzing of the campaign parser and the WAMIT reader
//! checks that no input panics. A realisation that diverges anyway is kept out of the statistics.

mod common;

use std::path::Path;

use common::{dpmc, vessel_copy};

use proptest::prelude::*;

fn good(vessel: &Path) -> String {
    common::small_campaign_text("bad", vessel, 2, 20.0)
}

/// `good` with `from` replaced by `to` (which must occur).
fn edit(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "`{from}` not in the campaign");
    text.replacen(from, to, 1)
}

/// Both `check` and `run` refuse `campaign` with exit status 2; every `needles` is in the error,
/// no sentence of it is said twice, and `run` wrote no results.
fn refused(campaign: &Path, needles: &[&str]) {
    let out = campaign.with_extension("out");
    for args in [
        vec!["check", campaign.to_str().unwrap()],
        vec![
            "run",
            campaign.to_str().unwrap(),
            "--backend",
            "cpu",
            "--out",
            out.to_str().unwrap(),
        ],
    ] {
        let o = dpmc().args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        for n in needles {
            assert!(err.contains(n), "{args:?}: `{n}` not in: {err}");
        }
        // Said twice: the same clause (between ": " or ". ", paths aside) appears again.
        let sentences: Vec<&str> = err
            .split(": ")
            .flat_map(|s| s.split(". "))
            .map(str::trim)
            .filter(|s| s.len() > 12 && !s.contains('/'))
            .collect();
        for (i, s) in sentences.iter().enumerate() {
            assert!(!sentences[..i].contains(s), "said twice: `{s}` in: {err}");
        }
        assert!(!out.join("realisations.csv").exists() && !out.join("realisations.partial.csv").exists());
    }
}

#[test]
fn bad_campaign_files_are_refused_with_the_key_and_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let g = good(&common::vessel_path());
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "heading-twice-modulo-360",
            edit(&g, "[45.0, 90.0]", "[270.0, -90.0]"),
            vec!["headings_deg[1]", "modulo 360", "Fix"],
        ),
        (
            "heading-405",
            edit(&g, "[45.0, 90.0]", "[45.0, 405.0]"),
            vec!["headings_deg[1]", "outside -180 to 360", "e.g. 45"],
        ),
        (
            "heading-beyond-a-turn",
            edit(&g, "[45.0, 90.0]", "[720.0, 90.0]"),
            vec!["headings_deg[0]", "outside -180 to 360", "e.g. 0"],
        ),
        (
            "nan-heading",
            edit(&g, "[45.0, 90.0]", "[nan, 90.0]"),
            vec!["headings_deg[0]", "NaN", "Fix"],
        ),
        (
            "inf-wind",
            edit(&g, "speed_mps = 1.79", "speed_mps = inf"),
            vec!["environment[0].wind.speed_mps", "inf", "Fix"],
        ),
        (
            "nan-wind-direction",
            edit(&g, "direction_deg = 90.0", "direction_deg = nan"),
            vec!["wind.direction_deg", "NaN"],
        ),
        (
            "dt-10",
            edit(&g, "dt_s = 0.05", "dt_s = 10"),
            vec!["time.dt_s", "peak period", "Fix: use dt_s <="],
        ),
        (
            "dt-0.5",
            edit(&g, "dt_s = 0.05", "dt_s = 0.5"),
            vec!["time.dt_s", "peak period"],
        ),
        (
            "band-edge",
            edit(
                &edit(&g, "dt_s = 0.05", "dt_s = 0.1"),
                "components = 60",
                "components = 60\nomega_max_factor = 8.0",
            ),
            vec!["time.dt_s", "shortest wave period", "omega_max_factor"],
        ),
        ("dt-1.0", edit(&g, "dt_s = 0.05", "dt_s = 1.0"), vec!["time.dt_s"]),
        (
            "short-record",
            edit(&g, "duration_s = 20.0", "duration_s = 0.01"),
            vec!["time.duration_s", "records 0 steps", "Fix"],
        ),
        (
            "duplicate-environment",
            format!("{g}[[environment]]\nname = \"beam\"\n"),
            vec!["environment[1].name", "`beam`", "Fix"],
        ),
        (
            "duplicate-heading",
            edit(&g, "[45.0, 90.0]", "[45.0, 45.0]"),
            vec!["headings_deg[1]", "twice"],
        ),
        (
            "string-number",
            edit(&g, "hs_m = 0.092", "hs_m = \"0.092\""),
            vec!["hs_m", "expected f64", "Fix: write a number"],
        ),
        (
            "float-count",
            edit(&g, "seeds = 2", "seeds = 2.5"),
            vec!["seeds", "Fix: write a whole number"],
        ),
        (
            "bool-typo",
            format!("{g}[dp]\nkeepout = \"yes\"\n"),
            vec!["keepout", "Fix: write true or false"],
        ),
        (
            "unknown-key",
            edit(&g, "components = 60", "componets = 60"),
            vec!["componets", "unknown field", "Fix"],
        ),
        (
            "negative-tp",
            edit(&g, "tp_s = 1.534", "tp_s = -1.0"),
            vec!["waves.tp_s", "greater than zero"],
        ),
        (
            "zero-seeds",
            edit(&g, "seeds = 2", "seeds = 0"),
            vec!["campaign.seeds", "Fix"],
        ),
        (
            "missing-vessel",
            edit(&g, "drillship-1to40.toml", "nope.toml"),
            vec!["nope.toml", "cannot read"],
        ),
    ];
    for (name, text, needles) in &cases {
        let path = dir.path().join(format!("{name}.toml"));
        std::fs::write(&path, text).unwrap();
        let mut n = needles.clone();
        let file = format!("{name}.toml");
        if !name.starts_with("missing") {
            n.push(&file);
        }
        refused(&path, &n);
    }
}

/// Thrusters a vessel cannot have: off the hull (x = 60 m on a 5 m model, y = 25 m on its
/// 0.7 m beam) or two with one id; redundancy groups of thrusters it does not have, of none, or
/// sharing one, or with an available power but no rated power, or a negative one.
#[test]
fn thrusters_off_the_hull_or_with_one_id_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let vessel = vessel_copy(dir.path());
    let original = std::fs::read_to_string(&vessel).unwrap();
    let campaign = dir.path().join("c.toml");
    std::fs::write(&campaign, good(&vessel)).unwrap();
    for (from, to, needles) in [
        ("y_m = -0.33", "y_m = 25.0", vec!["thruster[1].y_m", "half-beam"]),
        (
            "x_from_ap_m = 4.572",
            "x_from_ap_m = 60.0",
            vec!["thruster[0].x_from_ap_m", "off the hull"],
        ),
        ("id = 2", "id = 1", vec!["thruster[1].id", "its own id"]),
    ] {
        std::fs::write(&vessel, edit(&original, from, to)).unwrap();
        refused(&campaign, &needles);
    }
    // Redundancy groups must name the file's thrusters, at least one each, none twice.
    let group = |ids: &str| format!("\n[[redundancy_group]]\nname = \"g\"\nthrusters = [{ids}]\n");
    for (extra, needles) in [
        (group("9"), vec!["redundancy_group[", "thruster id 9", "[[thruster]]"]),
        (group(""), vec!["redundancy_group[", "is empty"]),
        (
            group("1") + &group("1"),
            vec!["redundancy_group[", "also in", "one group"],
        ),
    ] {
        std::fs::write(&vessel, format!("{original}{extra}")).unwrap();
        refused(&campaign, &needles);
    }
    // A group's available power needs the thrusters' rated power, and both must be positive.
    let short = format!("{original}{}available_power_w = 10.0\n", group("1"));
    std::fs::write(&vessel, &short).unwrap();
    refused(
        &campaign,
        &["thrusters.rated_power_w", "is missing", "available_power_w"],
    );
    let rated = edit(
        &short,
        "max_thrust_n = 20.0",
        "max_thrust_n = 20.0\nrated_power_w = 10.0",
    );
    std::fs::write(
        &vessel,
        edit(&rated, "available_power_w = 10.0", "available_power_w = -1.0"),
    )
    .unwrap();
    refused(&campaign, &["redundancy_group[0].available_power_w"]);
}

#[test]
fn bad_vessel_and_wamit_files_are_refused_with_the_file_and_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let vessel = vessel_copy(d);
    let wamit = d.join("wamit/mss-fpso");
    let campaign = d.join("c.toml");
    std::fs::write(&campaign, good(&vessel)).unwrap();
    let original =
        |ext: &str| std::fs::read_to_string(common::repo().join(format!("data/wamit/mss-fpso/fpso.{ext}"))).unwrap();
    let restore = |ext: &str| std::fs::write(wamit.join(format!("fpso.{ext}")), original(ext)).unwrap();
    let head = |ext: &str, frac: f64| {
        let t = original(ext);
        let n = t.lines().count();
        t.lines()
            .take((n as f64 * frac) as usize)
            .collect::<Vec<_>>()
            .join("\n")
            + "\n"
    };
    let ok = dpmc().args(["check", campaign.to_str().unwrap()]).output().unwrap();
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));

    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        ("4", String::new(), vec!["fpso.4", "holds no rows", "rerun WAMIT"]),
        ("4", head("4", 0.5), vec!["fpso.4", "periods", "fpso.1"]),
        ("4", head("4", 0.499), vec!["fpso.4", "incomplete"]),
        ("9", head("9", 0.5), vec!["fpso.9", "periods"]),
        ("1", head("1", 0.7), vec!["fpso.1"]),
        ("3", head("3", 0.3), vec!["fpso.3"]),
        (
            "1",
            original("1").replacen("1", "x", 1),
            vec!["fpso.1:1", "not a number"],
        ),
        ("4", overflow_first_row(&original("4")), vec!["fpso.4:1", "finite"]),
    ];
    for (ext, text, needles) in &cases {
        std::fs::write(wamit.join(format!("fpso.{ext}")), text).unwrap();
        let mut n = needles.clone();
        n.push("hydro.wamit_dir");
        refused(&campaign, &n);
        restore(ext);
    }
    std::fs::remove_file(wamit.join("fpso.1")).unwrap();
    refused(&campaign, &["no WAMIT output", "fpso"]);
    restore("1");

    // The vessel file itself: a non-finite number, a thruster lag the step cannot resolve.
    let v = std::fs::read_to_string(&vessel).unwrap();
    std::fs::write(
        &vessel,
        v.replacen("rpm_time_constant_s = 0.16", "rpm_time_constant_s = nan", 1),
    )
    .unwrap();
    refused(&campaign, &["drillship.toml", "rpm_time_constant_s", "NaN"]);
    std::fs::write(
        &vessel,
        v.replacen("rpm_time_constant_s = 0.16", "rpm_time_constant_s = 0.06", 1),
    )
    .unwrap();
    refused(&campaign, &["time.dt_s", "rpm time constant", "Fix"]);
    // The observer: an explicit LF noise beside the wave-filtering rule's bound, a bound that
    // is not an amplitude ratio.
    std::fs::write(
        &vessel,
        v.replacen(
            "wave_leakage = 0.1",
            "wave_leakage = 0.1\nlf_noise = [0.1, 0.1, 0.01]",
            1,
        ),
    )
    .unwrap();
    refused(
        &campaign,
        &["drillship.toml", "observer.wave_leakage", "remove lf_noise"],
    );
    std::fs::write(&vessel, v.replacen("wave_leakage = 0.1", "wave_leakage = 1.5", 1)).unwrap();
    refused(&campaign, &["observer.wave_leakage", "amplitude ratio"]);
    std::fs::write(&vessel, &v).unwrap();
}

/// The text with the last number of its first row replaced by one that overflows to infinity.
fn overflow_first_row(text: &str) -> String {
    let first = text.lines().next().unwrap();
    let mut tokens: Vec<&str> = first.split_whitespace().collect();
    *tokens.last_mut().unwrap() = "1.0E+999";
    text.replacen(first, &tokens.join(" "), 1)
}

#[test]
fn bad_command_lines_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let campaign = dir.path().join("c.toml");
    std::fs::write(&campaign, good(&common::vessel_path())).unwrap();
    let c = campaign.to_str().unwrap();
    for (args, needle) in [
        (vec!["check", c, "--seeds", "0"], "campaign.seeds"),
        (
            vec!["run", c, "--backend", "cpu", "--threads", "100000"],
            "--threads 100000",
        ),
        (vec!["run", c, "--shard", "4/3"], "--shard 4/3"),
        (vec!["run", c, "--trace", "0", "--trace-every", "0"], "--trace-every 0"),
        (vec!["run", c, "--out", c], "is a file, not a folder"),
        (vec!["run", c, "--shard", "two"], "--shard two"),
        (
            vec!["check", "/no/such/campaign.toml"],
            "cannot read /no/such/campaign.toml",
        ),
    ] {
        let o = dpmc().current_dir(dir.path()).args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        // The OS error is said once, not "X: X".
        assert!(err.matches("No such file or directory").count() <= 1, "{err}");
    }
}

/// A realisation that diverges (here: a mooring far too stiff for the step) is reported with its
/// index, seed and time, and kept out of the statistics; the other cases are untouched.
#[test]
fn a_diverging_realisation_is_reported_and_kept_out_of_the_statistics() {
    let (clean, c) = common::diverging_case(3);
    let out = tempfile::tempdir().unwrap();
    let cpu = dpmc::backend::cpu::CpuBackend::new(2).unwrap();
    let r = common::run(
        &c,
        &cpu,
        &dpmc::run::RunOptions::new(out.path()),
        &dpmc::progress::Silent,
    )
    .unwrap();
    let s = &r.summary;
    assert_eq!(s.diverged.len(), 3, "{:?}", s.diverged);
    for d in &s.diverged {
        assert_eq!(d.case, 1);
        let t = d.time_s.expect("the CPU path records when");
        assert!(t > 0.0 && t < 20.0, "{t}");
    }
    // The diverged case has no statistics; the other is as in a clean run.
    assert_eq!(s.cases.len(), 1);
    let reference = common::run(
        &clean,
        &cpu,
        &dpmc::run::RunOptions::new(out.path().join("clean")),
        &dpmc::progress::Silent,
    )
    .unwrap();
    assert_eq!(s.cases[0].metrics, reference.summary.cases[0].metrics);
    let csv = std::fs::read_to_string(out.path().join("diverged.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "{csv}");
    let md = std::fs::read_to_string(out.path().join("summary.md")).unwrap();
    assert!(md.contains("3 realisation(s) diverged"), "{md}");
    let manifest = std::fs::read_to_string(out.path().join("manifest.toml")).unwrap();
    assert!(manifest.contains("diverged_realisations = 3"), "{manifest}");
}

/// Byte spans of the numeric literals of a TOML text outside comments (after `=`, `[` or `,`).
fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        let code = line.split('#').next().unwrap_or("");
        let bytes = code.as_bytes();
        let mut i = 0;
        while i < bytes.len() {
            let starts = (bytes[i].is_ascii_digit() || bytes[i] == b'-')
                && i > 0
                && matches!(bytes[i - 1], b'=' | b' ' | b'[' | b',')
                && code[..i].contains('=')
                && code[..i].matches('"').count() % 2 == 0;
            if starts {
                let mut j = i + 1;
                while j < bytes.len() && (bytes[j].is_ascii_alphanumeric() || b".-+_".contains(&bytes[j])) {
                    j += 1;
                }
                if code[i..j].parse::<f64>().is_ok() {
                    spans.push((offset + i, offset + j));
                }
                i = j;
            } else {
                i += 1;
            }
        }
        offset += line.len();
    }
    spans
}

/// TOML-ish fragments the fuzzer splices into a good campaign.
fn fragment() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("1e308".to_string()),
        Just("-1".to_string()),
        Just("0".to_string()),
        Just("\"x\"".to_string()),
        Just("[]".to_string()),
        Just("[[environment]]\n".to_string()),
        Just("\n".to_string()),
        Just("=".to_string()),
        Just("{".to_string()),
        any::<f64>().prop_map(|v| format!("{v:?}")),
        any::<u32>().prop_map(|v| v.to_string()),
        "[a-z_\\[\\]=\\.\" 0-9\n]{0,12}",
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, failure_persistence: None, ..ProptestConfig::default() })]

    /// Any edit of a good campaign is loaded or refused, never a panic.
    #[test]
    fn the_campaign_parser_never_panics(at in 0.0f64..1.0, cut in 0usize..12, frag in fragment()) {
        let g = good(&common::vessel_path());
        let mut pos = ((g.len() as f64) * at) as usize;
        while !g.is_char_boundary(pos) { pos -= 1; }
        let mut end = (pos + cut).min(g.len());
        while !g.is_char_boundary(end) { end -= 1; }
        let text = format!("{}{}{}", &g[..pos], frag, &g[end..]);
        let _ = dpmc::campaign::Campaign::from_str(&text, &common::repo());
    }

    /// Any number of a good campaign, or of the vessel file, replaced by any other (extremes,
    /// zero, negatives, tiny) is loaded or refused, never a panic: this reaches past the parser
    /// into validation and resolution, and what loads runs a short realisation without a panic.
    /// (3,000 cases of each fuzz test passed when written; CI runs 96.)
    #[test]
    fn any_number_anywhere_is_loaded_or_refused(
        which in 0usize..400,
        in_vessel in any::<bool>(),
        value in prop_oneof![
            Just(0.0f64), Just(-1.0), Just(1e308), Just(-1e308), Just(1e-300), Just(360.0), Just(-720.0),
            Just(1e6), Just(4e9), any::<f64>().prop_filter("finite", |v| v.is_finite()),
        ],
    ) {
        let dir = tempfile::tempdir().unwrap();
        let vessel = dir.path().join("vessel.toml");
        let vtext = common::vessel_text_anywhere(&common::vessel_path());
        let ctext = good(&vessel);
        let target = if in_vessel { &vtext } else { &ctext };
        let numbers: Vec<(usize, usize)> = number_spans(target);
        let (a, b) = numbers[which % numbers.len()];
        let edited = format!("{}{value:?}{}", &target[..a], &target[b..]);
        let (v, c) = if in_vessel { (edited, ctext.clone()) } else { (vtext.clone(), edited) };
        std::fs::write(&vessel, v).unwrap();
        if let Ok(mut camp) = dpmc::campaign::Campaign::from_str(&c, dir.path()) {
            camp.scenario.settings.duration = 20.0 * camp.scenario.settings.dt;
            camp.scenario.settings.warmup = 0.0;
            use dpmc::backend::Backend;
            let m = camp.scenario.realisations(1).unwrap();
            let _ = dpmc::backend::cpu::CpuBackend::new(1).unwrap().run(&camp.scenario, &m[..1], &|_| {});
        }
    }

    /// Any WAMIT-like text is read or refused, never a panic.
    #[test]
    fn the_wamit_reader_never_panics(
        rows in proptest::collection::vec(proptest::collection::vec(prop_oneof![
            (-2.0f64..400.0).prop_map(|v| format!("{v:.3}")),
            (0u8..8).prop_map(|v| v.to_string()),
            Just("NaN".to_string()),
            Just("1.0D+02".to_string()),
            Just("x".to_string()),
        ], 0..10), 0..40)
    ) {
        let dir = tempfile::tempdir().unwrap();
        let text: String = rows.iter().map(|r| r.join(" ") + "\n").collect();
        for ext in ["1", "3", "4", "9", "hst"] {
            std::fs::write(dir.path().join(format!("f.{ext}")), &text).unwrap();
        }
        let p = |e: &str| dir.path().join(format!("f.{e}"));
        let _ = dpmc::hydro::wamit::read_added_mass_damping(&p("1"));
        let _ = dpmc::hydro::wamit::read_heading_table(&p("4"), 1);
        let _ = dpmc::hydro::wamit::read_heading_table(&p("9"), 2);
        let _ = dpmc::hydro::wamit::read_hydrostatics(&p("hst"));
        let _ = dpmc::hydro::WamitDatabase::load(dir.path(), None);
    }

    /// A damaged Capytaine dataset (the shipped hull's, with bytes changed or cut short) is read
    /// or refused, never a panic.
    #[test]
    fn the_capytaine_reader_never_panics(
        edits in proptest::collection::vec((0.0f64..1.0, any::<u8>()), 1..8),
        cut in prop_oneof![Just(1.0f64), 0.0f64..1.0],
    ) {
        let mut bytes = std::fs::read(common::repo().join("data/hydro/drillship.nc")).unwrap();
        for (at, b) in &edits {
            let i = (*at * (bytes.len() - 1) as f64) as usize;
            bytes[i] = *b;
        }
        bytes.truncate((cut * bytes.len() as f64) as usize);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("hull.nc");
        std::fs::write(&path, &bytes).unwrap();
        let _ = dpmc::hydro::capytaine::load(&path, None);
    }
}

/// A library user printing the whole error chain (`{:#}`) also reads each thing once.
#[test]
fn error_chains_say_each_thing_once() {
    let e = anyhow::Error::from(dpmc::campaign::Campaign::load(Path::new("/no/such/campaign.toml")).unwrap_err());
    let text = format!("{e:#}");
    assert_eq!(text.matches("No such file or directory").count(), 1, "{text}");
    let dir = tempfile::tempdir().unwrap();
    let vessel = vessel_copy(dir.path());
    std::fs::write(dir.path().join("wamit/mss-fpso/fpso.4"), "").unwrap();
    let c = dir.path().join("c.toml");
    std::fs::write(&c, good(&vessel)).unwrap();
    let e = anyhow::Error::from(dpmc::campaign::Campaign::load(&c).unwrap_err());
    let text = format!("{e:#}");
    assert_eq!(text.matches("holds no rows").count(), 1, "{text}");
}

/// A closed pipe ends `dpmc` quietly (SIGPIPE, as any Unix filter), with no panic message: the
/// reader of `dpmc check X | head -1` goes away before the matrix is printed.
#[cfg(unix)]
#[test]
fn a_closed_pipe_ends_quietly() {
    use std::process::Stdio;
    let mut child = dpmc()
        .args([
            "check",
            common::repo().join("campaigns/drillship-1to40.toml").to_str().unwrap(),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_ne!(out.status.code(), Some(101), "{stderr}");
}

/// `run --baseline` with a folder that holds no run is refused before anything is simulated or
/// written (it used to run the whole campaign first).
#[test]
fn a_missing_baseline_is_refused_before_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let campaign = dir.path().join("c.toml");
    std::fs::write(&campaign, good(&common::vessel_path())).unwrap();
    let out = dir.path().join("out");
    let o = dpmc()
        .args([
            "run",
            campaign.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--baseline",
        ])
        .arg(dir.path().join("nonexistent"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("--baseline") && stderr.contains("summary.csv") && stderr.contains("Fix"),
        "{stderr}"
    );
    assert!(!out.exists(), "the run wrote {} before refusing", out.display());
}

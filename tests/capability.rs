//! `dpmc capability` on a case with a hand-computable answer: current only, from the beam, on the
//! model-scale drillship with generous position criteria. The DP holds exactly while its thrust
//! can balance the cross-flow drag 0.5 rho T C_D L V^2: with the least-squares allocation of a
//! pure sway force every thruster points abeam, so the intact capacity is 6 x 20 N = 120 N, i.e.
//! V <= 0.4935 m/s model scale. Head-on, the friction drag is far below capacity.

mod common;

use dpmc::backend::cpu::CpuBackend;
use dpmc::campaign::Campaign;
use dpmc::study::capability::{self, CapabilitySpec, Config, EnvironmentRow};

/// Current-only rows (model-scale speeds, given full scale as the table is).
const CURRENTS: [f64; 6] = [0.2, 0.3, 0.38, 0.42, 0.47, 0.55];

fn study(single_failures: bool) -> capability::Capability {
    let (c, spec) = study_inputs(single_failures);
    struct Quiet;
    impl dpmc::progress::Progress for Quiet {
        fn message(&self, _: &str) {}
    }
    capability::run(&common::capability_plan(&c, spec), &CpuBackend::new(2).unwrap(), &Quiet).unwrap()
}

/// The campaign and capability table of the hand-value study.
fn study_inputs(single_failures: bool) -> (Campaign, CapabilitySpec) {
    let body = format!(
        "methods = [\"dp\"]\nheadings_deg = [0.0]\n{}[[environment]]\nname = \"x\"\n",
        common::header(1, 0.05, 120.0, 60.0)
    );
    let c: Campaign = common::campaign(&body);
    let spec = CapabilitySpec {
        heading_step_deg: 90.0,
        max_offset_fs_m: 40.0, // 1 m model scale: far beyond the steady offsets, reached by drifting off
        max_heading_deg: 10.0,
        probability: 0.9,
        seeds: 2,
        seeds_step: 1,
        max_seeds: 2,
        static_seeds: 1,
        single_failures,
        transients: single_failures,
        group_failures: single_failures,
        transient_window_fs_s: 600.0,
        failure_detection_fs_s: 0.0,
        gusts: false,
        table: CURRENTS
            .iter()
            .enumerate()
            .map(|(i, v)| EnvironmentRow {
                number: i as u32 + 1,
                wind_mps: 0.0,
                hs_m: 0.0,
                tp_s: 0.0,
                current_mps: v * 40f64.sqrt(),
            })
            .collect(),
    };
    (c, spec)
}

/// The hand value: the highest row whose beam drag the capacity covers.
fn hand_number(capacity_n: f64) -> u32 {
    let (rho, t, cd, l) = (1000.0, 0.3, 0.65, 5.053);
    CURRENTS
        .iter()
        .take_while(|v| 0.5 * rho * t * cd * l * *v * *v <= capacity_n)
        .count() as u32
}

#[test]
fn capability_of_a_steady_current_matches_the_hand_value() {
    let c = study(true);
    assert_eq!(hand_number(120.0), 5);
    for r in c.results.iter().filter(|r| r.config == Config::Intact) {
        let beam = (r.heading_deg - 90.0).abs() < 1e-9 || (r.heading_deg - 270.0).abs() < 1e-9;
        let expected = if beam {
            hand_number(120.0)
        } else {
            CURRENTS.len() as u32
        };
        assert_eq!(r.number, expected, "time domain at {} deg: {r:?}", r.heading_deg);
        assert_eq!(r.static_number, expected, "static at {} deg", r.heading_deg);
        if beam {
            assert_eq!(r.at_next.as_ref().unwrap().limiting(), "radius");
        }
    }
    // A failed thruster never raises capability, and abeam five thrusters can give at most
    // 100 N: the worst single failure is at or below the hand value for that capacity.
    for r in c.results.iter().filter(|r| matches!(r.config, Config::Failed(_))) {
        let intact = c
            .results
            .iter()
            .find(|i| i.config == Config::Intact && i.heading_deg == r.heading_deg)
            .unwrap();
        assert!(r.number <= intact.number, "{r:?} above intact {}", intact.number);
        assert!(r.static_number <= intact.static_number);
        assert!(
            r.static_optimal_number <= intact.static_optimal_number,
            "{r:?} vs intact {intact:?}"
        );
    }
    // The capacity-optimal allocation never gives less than the DP's least-squares one.
    for r in &c.results {
        assert!(r.static_optimal_number >= r.static_number, "{r:?}");
    }
    for (h, n, _) in c.worst_failure() {
        if (h - 90.0).abs() < 1e-9 {
            assert!(n <= hand_number(100.0), "worst failure abeam {n}");
        }
    }
    // The transient of a steady current with an immediate reallocation: from the intact
    // equilibrium the five thrusters left hold exactly where they hold steadily (the excursion
    // is millimetres against a 1 m criterion), so through its transient each failure gives its
    // steady number, and every transient record has its excursion and recovery.
    let (worst, transient) = (c.worst_failure(), c.worst_transient());
    assert_eq!(worst.len(), 4);
    for ((h, steady, _), (h2, through, _)) in worst.iter().zip(&transient) {
        assert_eq!(h, h2);
        assert!(
            through <= steady,
            "at {h} deg the transient number {through} is above the steady {steady}"
        );
    }
    let single_transients = transients_hold_their_steady_numbers(&c, |cfg| match cfg {
        Config::Transient(i) => Some(Config::Failed(i)),
        _ => None,
    });
    assert_eq!(single_transients, 4 * 6);
    // A redundancy group lost takes both its thrusters: abeam four are left, 80 N, so the
    // static number is the hand value for 80 N (3) and the time domain is at or below it; no
    // group failure is above the worst single failure at any heading.
    assert_eq!(hand_number(80.0), 3);
    let group = c.worst_group_failure();
    assert_eq!(group.len(), 4);
    for ((h, g, _), (_, single, _)) in group.iter().zip(&worst) {
        assert!(
            g <= single,
            "at {h} deg the group failure {g} is above the single {single}"
        );
    }
    for r in c.results.iter().filter(|r| matches!(r.config, Config::Group(_))) {
        if (r.heading_deg - 90.0).abs() < 1e-9 || (r.heading_deg - 270.0).abs() < 1e-9 {
            assert_eq!(r.static_optimal_number, hand_number(80.0), "{r:?}");
            assert!(r.number <= hand_number(80.0), "{r:?}");
        }
    }
    // A group lost at once during the record: from the intact equilibrium the four thrusters
    // left spin up to their steady share within a second (rpm time constant 0.16 s), so
    // through its transient each group gives its steady number, and every transient record
    // has its excursion and recovery; the worst through its transient is never above the
    // worst steady group failure.
    let group_transient = c.worst_group_transient();
    assert_eq!(group_transient.len(), 4);
    for ((h, steady, _), (h2, through, _)) in group.iter().zip(&group_transient) {
        assert_eq!(h, h2);
        assert!(
            through <= steady,
            "at {h} deg the group transient {through} is above {steady}"
        );
    }
    let group_transients = transients_hold_their_steady_numbers(&c, |cfg| match cfg {
        Config::GroupTransient(g) => Some(Config::Group(g)),
        _ => None,
    });
    assert_eq!(group_transients, 4 * 3);
    let md = capability::to_markdown(&c, "steady current");
    assert!(md.contains("group 1: port switchboard (thrusters 2, 5)"), "{md}");
    assert!(md.contains("## The transient after a thruster failure"), "{md}");
    assert!(
        md.contains("### The transient after a redundancy-group failure"),
        "{md}"
    );
    eprintln!("{md}");
    let csv = String::from_utf8(capability::to_csv(&c).unwrap()).unwrap();
    assert_eq!(
        csv.lines().count(),
        1 + 4 * 19,
        "header + 4 headings x (intact + 6 failures + 6 transients + 3 groups + 3 group transients)"
    );
}

/// A redundancy group short of power: the drillship with every thruster rated 10 W at its 20 N
/// and the port switchboard (thrusters 2 and 5) able to give them 10 W of their 20 W. With P =
/// P_rated (T / T_rated)^1.5 and the power shared by rating, each may give 20 x 0.5^(2/3) =
/// 12.60 N. Abeam, in the hand-value study's steady beam current, every thruster points abeam:
/// - intact: 4 x 20 + 2 x 12.60 = 105.2 N < 108.8 N (row 5's drag), so row 4, where rated
///   thrust (120 N) would hold row 5: limited by power;
/// - the port group lost (the short one): 4 x 20 = 80 N, row 3, the thrusters left at their
///   rated thrust: limited by thrust;
/// - the starboard group lost (3 and 6): 2 x 20 + 2 x 12.60 = 65.2 N, row 2 (71.1 N is row 3's
///   drag), where their rated 80 N would hold row 3: limited by power; the worst group, and
///   never above the worst single failure (losing thruster 6 leaves the stern too weak to
///   balance the bow's moment, so it too holds row 2 only: the capacities add only where the
///   moments balance, as in the three cases above, whose bow and stern lose alike).
#[test]
fn a_group_short_of_power_caps_its_thrusters_thrust() {
    let dir = tempfile::tempdir().unwrap();
    let vessel = dir.path().join("vessel.toml");
    let text = std::fs::read_to_string(common::vessel_path())
        .unwrap()
        .replace("max_thrust_n = 20.0", "max_thrust_n = 20.0\nrated_power_w = 10.0")
        .replace("thrusters = [2, 5]", "thrusters = [2, 5]\navailable_power_w = 10.0")
        .replace(
            "capytaine = \"../hydro/",
            &format!("capytaine = \"{}/data/hydro/", common::repo().display()),
        );
    std::fs::write(&vessel, text).unwrap();
    let (_, mut spec) = study_inputs(true);
    spec.transients = false;
    let body = format!(
        "methods = [\"dp\"]\nheadings_deg = [0.0]\n{}[[environment]]\nname = \"x\"\n",
        common::header(1, 0.05, 120.0, 60.0)
    );
    let c = common::campaign_with_vessel(&body, &vessel);
    let cap = 20.0 * 0.5f64.powf(2.0 / 3.0);
    let thrusters = &c.scenario.vessels[0].thrusters;
    for (i, t) in thrusters.iter().enumerate() {
        let want = if i == 1 || i == 4 { cap } else { 20.0 };
        assert!(
            (t.max_thrust - want).abs() < 1e-9,
            "thruster {}: {} N",
            i + 1,
            t.max_thrust
        );
        assert_eq!(t.rated_thrust, 20.0);
    }
    struct Quiet;
    impl dpmc::progress::Progress for Quiet {}
    let r = capability::run(&common::capability_plan(&c, spec), &CpuBackend::new(2).unwrap(), &Quiet).unwrap();
    let abeam = |cfg: Config| r.result(cfg, 90.0).unwrap_or_else(|| panic!("no {cfg:?} abeam"));
    assert_eq!(
        (
            hand_number(4.0 * 20.0 + 2.0 * cap),
            hand_number(80.0),
            hand_number(40.0 + 2.0 * cap)
        ),
        (4, 3, 2)
    );
    let intact = abeam(Config::Intact);
    assert_eq!(
        (intact.static_optimal_number, intact.static_rated_number),
        (4, Some(5)),
        "{intact:?}"
    );
    assert_eq!((intact.number, intact.limited_by()), (4, "power"), "{intact:?}");
    let port = abeam(Config::Group(0));
    assert_eq!(
        (port.static_optimal_number, port.number, port.limited_by()),
        (3, 3, "thrust"),
        "{port:?}"
    );
    let starboard = abeam(Config::Group(2));
    assert_eq!(
        (
            starboard.static_optimal_number,
            starboard.static_rated_number,
            starboard.number,
            starboard.limited_by()
        ),
        (2, Some(3), 2, "power"),
        "{starboard:?}"
    );
    let worst = r.worst_group_failure();
    let single = r.worst_failure();
    let at = |v: &[(f64, u32, Config)]| *v.iter().find(|w| (w.0 - 90.0).abs() < 1e-9).unwrap();
    assert_eq!(at(&worst).1, 2);
    assert!(at(&single).1 >= 2, "the worst single failure abeam {:?}", at(&single));
    let md = capability::to_markdown(&r, "power");
    assert!(md.contains("| power |"), "{md}");
}

/// What limits a heading, from its numbers alone: held at every number ("-"), the static
/// capacity ending at the number (thrust, or power where rated thrust would hold the next),
/// or the dynamics (the criterion failed most often at the next number).
#[test]
fn each_heading_names_what_limits_it() {
    use capability::{HeadingResult, Tally};
    let next = |radius: u32, heading: u32| Tally {
        seeds: 10,
        held: 10 - radius - heading,
        radius_exceeded: radius,
        heading_exceeded: heading,
        ..Tally::default()
    };
    let unit = |number, optimal, rated, at_next| HeadingResult {
        config: Config::Intact,
        heading_deg: 0.0,
        number,
        at_number: None,
        at_next,
        uncertain: false,
        static_number: optimal,
        static_optimal_number: optimal,
        static_rated_number: rated,
        realisations: 10,
    };
    assert_eq!(unit(11, 11, Some(11), None).limited_by(), "-");
    assert_eq!(unit(4, 4, Some(4), Some(next(5, 0))).limited_by(), "thrust");
    assert_eq!(
        unit(4, 4, None, Some(next(5, 0))).limited_by(),
        "thrust",
        "a study from before the power limit"
    );
    assert_eq!(unit(4, 4, Some(6), Some(next(5, 0))).limited_by(), "power");
    assert_eq!(unit(4, 9, Some(9), Some(next(5, 1))).limited_by(), "watch circle");
    assert_eq!(unit(4, 9, Some(9), Some(next(1, 5))).limited_by(), "heading");
}

/// Every transient of `c` (the configurations `steady_of` maps to their steady one) has the
/// number of its steady configuration at the same heading, and an excursion and a recovery per
/// seed; returns how many there are.
fn transients_hold_their_steady_numbers(
    c: &capability::Capability,
    steady_of: impl Fn(Config) -> Option<Config>,
) -> usize {
    let mut count = 0;
    for r in &c.results {
        let Some(steady) = steady_of(r.config) else { continue };
        let steady = c.result(steady, r.heading_deg).unwrap();
        assert_eq!(r.number, steady.number, "{r:?} against {steady:?}");
        let t = r.at_number.as_ref().or(r.at_next.as_ref()).unwrap();
        assert_eq!(t.excursion_fs_m.len(), t.seeds as usize);
        assert_eq!(t.recovery_fs_s.len(), t.seeds as usize);
        count += 1;
    }
    count
}

/// The static reference balances the environment's mean load, the losses applied once: with a
/// uniform thrust efficiency of 0.75 the static number is the hand value for 0.75 x 120 N abeam
/// (before, the commanded force, which already carries the loss, was divided by it again).
#[test]
fn the_static_reference_counts_a_thrust_loss_once() {
    let (c, spec) = study_inputs(false);
    let plan = dpmc::study::capability::Plan {
        origin: &c.scenario,
        scenario: c.capability_scenario(&spec).unwrap().with_thrust_efficiency(0.75),
        spec,
        sources: c.sources(),
    };
    struct Quiet;
    impl dpmc::progress::Progress for Quiet {}
    let r = capability::run(&plan, &CpuBackend::new(2).unwrap(), &Quiet).unwrap();
    // 90 N covers row 4; counted twice (0.75^2 x 120 N = 67.5 N) it would cover row 2 only.
    assert_eq!((hand_number(0.75 * 120.0), hand_number(0.75 * 0.75 * 120.0)), (4, 2));
    for h in r.results.iter().filter(|h| (h.heading_deg - 90.0).abs() < 1e-9) {
        assert_eq!(h.static_number, hand_number(0.75 * 120.0), "{h:?}");
    }
    assert_eq!(r.static_realisations, 0, "the static reference runs no records");
}

/// `dpmc capability --shard I/N` splits the (configuration, heading) units; `dpmc merge` gives
/// exactly the single study's capability.json and capability.csv, and refuses a missing shard.
/// The hand-value study as a campaign file (60 s records, 2 seeds).
fn current_study_file(single_failures: bool) -> String {
    let mut text = format!(
        "vessel = {:?}\nmethods = [\"dp\"]\nheadings_deg = [0.0]\n{}[[environment]]\nname = \"x\"\n\
         [capability]\nheading_step_deg = 90.0\nmax_offset_fs_m = 40.0\nmax_heading_deg = 10.0\nprobability = 0.9\n\
         seeds = 2\nseeds_step = 1\nmax_seeds = 2\nstatic_seeds = 1\nsingle_failures = {single_failures}\ngusts = false\n",
        common::vessel_path().display().to_string(),
        common::header(1, 0.05, 60.0, 30.0)
    );
    for (i, v) in CURRENTS.iter().enumerate() {
        text += &format!(
            "[[capability.table]]\nnumber = {}\nwind_mps = 0.0\nhs_m = 0.0\ntp_s = 0.0\ncurrent_mps = {}\n",
            i + 1,
            v * 40f64.sqrt()
        );
    }
    text
}

/// `capability --calibration`: a thrust efficiency of 0.95 known to about +-0.06 (95%). Abeam the
/// number under each draw is the hand value for a capacity of efficiency x 120 N, so the draws
/// below 0.907 (108.8 N of drag at row 5) lose a number the point values keep; head-on nothing
/// moves (the friction drag is far below capacity).
#[test]
fn a_calibrated_capability_moves_the_beam_number_as_the_drawn_efficiency_says() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let campaign = d.join("cap.toml");
    std::fs::write(&campaign, current_study_file(false)).unwrap();
    let cal = d.join("diagnosis.json");
    std::fs::write(
        &cal,
        r#"{"effects": [{"name": "thrust_efficiency", "parameters": {"value": 0.95}, "free": ["value"], "covariance": [[0.0036]]}]}"#,
    )
    .unwrap();
    let out = d.join("study");
    let study = || {
        common::dpmc_ok(&[
            "capability",
            campaign.to_str().unwrap(),
            "--backend",
            "cpu",
            "--calibration",
            cal.to_str().unwrap(),
            "--calibration-draws",
            "6",
            "--out",
            out.to_str().unwrap(),
        ])
    };
    study();
    let j: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("calibration.json")).unwrap()).unwrap();
    let eta: Vec<f64> = j["draws"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d[0]["parameters"]["value"].as_f64().unwrap())
        .collect();
    assert_eq!(eta.len(), 7);
    assert_eq!(eta[0], 0.95);
    // The drag of each row abeam is at least 3% from every draw's capacity, so the hand value is
    // not a matter of simulation noise; some draws fall below row 5's drag.
    let drag: Vec<f64> = CURRENTS
        .iter()
        .map(|v| 0.5 * 1000.0 * 0.3 * 0.65 * 5.053 * v * v)
        .collect();
    let clear = |e: f64| drag.iter().all(|f| (f / (120.0 * e) - 1.0).abs() > 0.03);
    assert!(eta.iter().any(|&e| e * 120.0 < drag[4]), "{eta:?}");
    for r in j["headings"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["what"] == "intact")
    {
        let h = r["heading_deg"].as_f64().unwrap();
        let beam = (h - 90.0).abs() < 1e-9 || (h - 270.0).abs() < 1e-9;
        let numbers: Vec<u32> = std::iter::once(&r["point"])
            .chain(r["draws"].as_array().unwrap())
            .map(|n| n.as_u64().unwrap() as u32)
            .collect();
        for (e, n) in eta.iter().zip(&numbers) {
            let expected = if beam {
                hand_number(120.0 * e)
            } else {
                CURRENTS.len() as u32
            };
            if !beam || clear(*e) {
                assert_eq!(*n, expected, "at {h} deg with efficiency {e}: {r}");
            }
        }
    }
    let md = std::fs::read_to_string(out.join("calibration.md")).unwrap();
    assert!(md.contains("The draws move the number at 2 of 4 headings"), "{md}");
    for j in 0..=6 {
        assert!(out.join(format!("draw-{j:02}/capability.json")).exists());
    }
    // The same command again reads every finished draw instead of running it, to the same tables.
    let again = study();
    let log = String::from_utf8_lossy(&again.stderr);
    assert_eq!(log.matches("finished earlier").count(), 7, "{log}");
    assert_eq!(std::fs::read_to_string(out.join("calibration.md")).unwrap(), md);
}

#[test]
fn capability_shards_merge_into_the_single_study() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let campaign = d.join("cap.toml");
    std::fs::write(&campaign, current_study_file(true)).unwrap();
    let c = campaign.to_str().unwrap();
    let dpmc = |args: &[&str]| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_dpmc"))
            .args(args)
            .output()
            .unwrap();
        (o.status.success(), String::from_utf8_lossy(&o.stderr).to_string())
    };
    let single = d.join("single");
    let (ok, err) = dpmc(&["capability", c, "--backend", "cpu", "--out", single.to_str().unwrap()]);
    assert!(ok, "{err}");
    let shards = d.join("shards");
    for i in [1, 3] {
        let (ok, err) = dpmc(&[
            "capability",
            c,
            "--backend",
            "cpu",
            "--shard",
            &format!("{i}/3"),
            "--out",
            shards.to_str().unwrap(),
        ]);
        assert!(ok, "{err}");
    }
    let merged = d.join("merged");
    let (ok, err) = dpmc(&["merge", shards.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert!(!ok && err.contains("2/3") && err.contains("missing"), "{err}");
    let (ok, err) = dpmc(&[
        "capability",
        c,
        "--backend",
        "cpu",
        "--shard",
        "2/3",
        "--out",
        shards.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let (ok, err) = dpmc(&["merge", shards.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert!(ok, "{err}");
    for f in ["capability.json", "capability.csv", "capability.md"] {
        let read = |p: &std::path::Path| std::fs::read_to_string(p.join(f)).unwrap();
        assert_eq!(read(&merged), read(&single), "{f}");
    }
    // Intact + 6 failures + 6 transients + 3 redundancy groups + 3 group transients, 4
    // headings: 76 units, spread over the shards (shard 2 of 3 holds every third from the
    // second: 25).
    let part: dpmc::study::capability::Capability =
        serde_json::from_str(&std::fs::read_to_string(shards.join("shard-2-of-3/capability.json")).unwrap()).unwrap();
    assert_eq!(part.results.len(), 25);
    assert!(std::fs::read_to_string(merged.join("manifest.toml"))
        .unwrap()
        .contains("kind = \"capability\""));
}

/// Shards of a study run with `--no-transients` merge with the same flag into the single
/// `--no-transients` study; without it the merge is refused and names the flag.
#[test]
fn no_transient_capability_shards_merge_with_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let campaign = d.join("cap.toml");
    std::fs::write(&campaign, current_study_file(true)).unwrap();
    let c = campaign.to_str().unwrap();
    let single = d.join("single");
    let shards = d.join("shards");
    let study = |out: &std::path::Path, shard: Option<&str>| {
        let mut args = vec![
            "capability",
            c,
            "--backend",
            "cpu",
            "--no-transients",
            "--out",
            out.to_str().unwrap(),
        ];
        if let Some(s) = shard {
            args.extend(["--shard", s]);
        }
        common::dpmc_ok(&args);
    };
    study(&single, None);
    study(&shards, Some("1/2"));
    study(&shards, Some("2/2"));
    let merged = d.join("merged");
    let err = common::dpmc_refused(&["merge", shards.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert!(err.contains("--no-transients"), "the refusal names the flag: {err}");
    common::dpmc_ok(&[
        "merge",
        shards.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
        "--no-transients",
    ]);
    for f in ["capability.json", "capability.csv", "capability.md"] {
        let read = |p: &std::path::Path| std::fs::read_to_string(p.join(f)).unwrap();
        assert_eq!(read(&merged), read(&single), "{f}");
    }
    // Intact + 6 failures + 3 redundancy groups, 4 headings, no transients: 40 units.
    let whole: dpmc::study::capability::Capability =
        serde_json::from_str(&std::fs::read_to_string(merged.join("capability.json")).unwrap()).unwrap();
    assert_eq!(whole.results.len(), 40);
}

/// A capability study stopped between rounds keeps its finished units in a journal and resumes
/// to the uninterrupted result; a journal of another study is refused.
#[test]
fn a_stopped_capability_study_resumes_to_the_same_result() {
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    let (c, spec) = study_inputs(true);
    let cpu = CpuBackend::new(2).unwrap();
    struct StopAfter<'a>(&'a AtomicBool, AtomicUsize, usize);
    impl dpmc::progress::Progress for StopAfter<'_> {
        fn message(&self, _: &str) {
            if self.1.fetch_add(1, Ordering::SeqCst) + 1 >= self.2 {
                self.0.store(true, Ordering::SeqCst);
            }
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let never = AtomicBool::new(false);
    // A study of `spec` into `out`, stopped by `stop` after `messages` progress messages.
    let study = |spec: &CapabilitySpec, out: &std::path::Path, stop: &AtomicBool, messages: usize| {
        capability::run_to_disk(
            &common::capability_plan(&c, spec.clone()),
            &cpu,
            &StopAfter(stop, AtomicUsize::new(0), messages),
            None,
            out,
            false,
            Some(stop),
        )
    };
    let single = dir.path().join("single");
    study(&spec, &single, &never, usize::MAX).unwrap();

    let out = dir.path().join("stopped");
    let stop = AtomicBool::new(false);
    let e = study(&spec, &out, &stop, 8).unwrap_err();
    let dpmc::run::RunError::Interrupted(i) = &e else {
        panic!("stopped, not {e}")
    };
    assert!(i.kept >= 1 && i.kept < 64, "{i}");
    let journal = std::fs::read_to_string(out.join(capability::JOURNAL)).unwrap();
    assert_eq!(journal.lines().filter(|l| !l.starts_with('#')).count(), i.kept);
    assert!(!out.join("capability.json").exists());

    // Another study (more seeds) into the same folder is refused, not mixed in.
    let other = CapabilitySpec {
        max_seeds: 3,
        seeds: 3,
        ..spec.clone()
    };
    let e = study(&other, &out, &never, usize::MAX).unwrap_err().to_string();
    assert!(e.contains("--fresh"), "{e}");

    let resumed = study(&spec, &out, &never, usize::MAX).unwrap();
    assert_eq!(resumed.results.len(), 76);
    let json = |d: &std::path::Path| std::fs::read_to_string(d.join("capability.json")).unwrap();
    let (a, b): (capability::Capability, capability::Capability) = (
        serde_json::from_str(&json(&single)).unwrap(),
        serde_json::from_str(&json(&out)).unwrap(),
    );
    assert_eq!(
        serde_json::to_string(&a.results).unwrap(),
        serde_json::to_string(&b.results).unwrap()
    );
    assert!(!out.join(capability::JOURNAL).exists());
    // One realisation count however the study ran, the resumed share and the rate in the
    // manifest: the resumed units' realisations are those the journal held, above zero.
    assert_eq!(a.realisations, b.realisations);
    assert_eq!(
        a.realisations,
        a.results.iter().map(|r| r.realisations).sum::<u64>() + a.static_realisations
    );
    let manifest = |d: &std::path::Path| -> toml::Value {
        toml::from_str(&std::fs::read_to_string(d.join("manifest.toml")).unwrap()).unwrap()
    };
    let kept: u64 = journal
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            serde_json::from_str::<capability::HeadingResult>(l)
                .unwrap()
                .realisations
        })
        .sum();
    let (m0, m1) = (manifest(&single), manifest(&out));
    assert!(kept > 0);
    assert_eq!(m1["resumed_realisations"].as_integer(), Some(kept as i64), "{m1}");
    assert_eq!(m0["resumed_realisations"].as_integer(), Some(0));
    assert_eq!(m1["realisations"].as_integer(), Some(b.realisations as i64));
    for m in [&m0, &m1] {
        assert!(m["realisation_steps_per_second"].as_float().unwrap() > 0.0, "{m}");
    }
}

/// `capability --dry-run`'s budget brackets what the study then runs: the realisations of the
/// hand-value study lie between the budget's fewest and most, and the dry run writes nothing.
#[test]
fn the_dry_run_budget_brackets_the_study() {
    let (c, spec) = study_inputs(true);
    let plan = common::capability_plan(&c, spec);
    let cpu = CpuBackend::new(2).unwrap();
    let b = capability::budget(&plan, &cpu, 2).unwrap();
    struct Quiet;
    impl dpmc::progress::Progress for Quiet {}
    let study = capability::run(&plan, &cpu, &Quiet).unwrap();
    assert_eq!(
        b.units,
        4 * 19,
        "4 headings x (intact, 6 failures, 6 transients, 3 groups, 3 group transients)"
    );
    assert_eq!(b.visits, [2, 3], "log2(6 + 1) = 2.8");
    assert!(
        b.realisations[0] <= study.realisations && study.realisations <= b.realisations[1],
        "{} realisations outside the budget {:?}",
        study.realisations,
        b.realisations
    );
    assert!(b.steps_per_second > 0.0 && b.wall_seconds()[0] <= b.wall_seconds()[1]);
    let dir = tempfile::tempdir().unwrap();
    let campaign = dir.path().join("cap.toml");
    std::fs::write(
        &campaign,
        std::fs::read_to_string(common::repo().join("campaigns/drillship-capability-tuned.toml"))
            .unwrap()
            .replace("../data/", &format!("{}/data/", common::repo().display())),
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = common::dpmc_ok(&[
        "capability",
        campaign.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--dry-run",
        "--pilot",
        "2",
        "--backend",
        "cpu",
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        // 36 headings x (intact, 6 failures, 6 transients, 3 redundancy groups, 3 group transients)
        text.contains("684 (configuration, heading) units") && text.contains("min"),
        "{text}"
    );
    assert!(!out.exists(), "a dry run writes nothing");
}

/// `capability.md` names the worst failure as tied where failures tie: at a heading where both
/// failures give the same number, "all 2 tie" with the hardest named (the lower P(hold)); where
/// one is lower, that one alone.
#[test]
fn tied_failures_are_named_as_ties() {
    use capability::{Capability, HeadingResult, Tally};
    let tally = |held: u32| Tally {
        seeds: 10,
        held,
        ..Tally::default()
    };
    let unit = |config, heading_deg, number, held| HeadingResult {
        config,
        heading_deg,
        number,
        at_number: Some(tally(held)),
        at_next: None,
        uncertain: false,
        static_number: number,
        static_optimal_number: number,
        static_rated_number: None,
        realisations: 10,
    };
    let c = Capability {
        results: vec![
            unit(Config::Intact, 0.0, 6, 10),
            unit(Config::Intact, 90.0, 5, 10),
            unit(Config::Failed(0), 0.0, 4, 10),
            unit(Config::Failed(1), 0.0, 4, 9),
            unit(Config::Failed(0), 90.0, 3, 10),
            unit(Config::Failed(1), 90.0, 2, 10),
        ],
        probability: 0.9,
        criteria_radius_fs_m: 5.0,
        criteria_heading_deg: 3.0,
        realisations: 60,
        static_realisations: 0,
        groups: Vec::new(),
    };
    assert_eq!(c.worst_failure_ties(), vec![(2, 2), (1, 2)]);
    let md = capability::to_markdown(&c, "ties");
    let row = |h: &str| {
        md.lines()
            .find(|l| l.starts_with(&format!("| {h} |")))
            .unwrap()
            .to_string()
    };
    assert!(
        row("0").contains("| 4 | all 2 tie (hardest: thruster 2 failed) |"),
        "{}",
        row("0")
    );
    assert!(row("90").contains("| 2 | thruster 2 failed |"), "{}", row("90"));
}

/// The CPU backend, except that it says its lane width is 1: the search then runs exactly its
/// rounds' seeds, none ahead.
struct OneLane(CpuBackend);

impl dpmc::backend::Backend for OneLane {
    fn describe(&self) -> String {
        self.0.describe()
    }
    fn preferred_batch(&self) -> usize {
        self.0.preferred_batch()
    }
    fn run(
        &self,
        s: &dpmc::scenario::Scenario,
        batch: &[dpmc::scenario::matrix::Realisation],
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Vec<dpmc::outcome::Outcome>, dpmc::backend::BackendError> {
        self.0.run(s, batch, progress)
    }
}

#[test]
fn seeds_run_ahead_to_fill_the_lanes_leave_the_study_unchanged() {
    // Rounds of 3 seeds up to 7: the lanes engine runs up to 8 ahead of a round, which must
    // change no tally, number or realisation count.
    let (c, mut spec) = study_inputs(true);
    (spec.seeds, spec.seeds_step, spec.max_seeds) = (3, 2, 7);
    spec.probability = 0.99;
    let plan = common::capability_plan(&c, spec);
    let lanes = CpuBackend::new(2).unwrap();
    assert_eq!(dpmc::backend::Backend::lane_width(&lanes, &plan.scenario), 8);
    let ahead = capability::run(&plan, &lanes, &dpmc::progress::Silent).unwrap();
    let exact = capability::run(&plan, &OneLane(CpuBackend::new(2).unwrap()), &dpmc::progress::Silent).unwrap();
    assert_eq!(format!("{:?}", ahead.results), format!("{:?}", exact.results));
    assert_eq!(ahead.realisations, exact.realisations);
    assert!(
        ahead
            .results
            .iter()
            .any(|r| r.at_number.as_ref().is_some_and(|t| t.seeds > 3)),
        "some unit needed more than one round"
    );
}

//! The diagnosis recovery benchmark (`docs/diagnosis-benchmark.md`): twins with effects hidden
//! at random (`study::calibrate::benchmark`), diagnosed and scored.
//!
//!   cargo run --release --example diagnosis_benchmark -- [TWINS] [OUT] [FIRST] [CAMPAIGN] [FOCUS...]
//!
//! TWINS (default 100) twins from index FIRST (default 0) on CAMPAIGN (default
//! `tests/data/twin-small.toml`, the paper's items on DP and mooring S2, short records, on the
//! FPSO vessel file; `tests/data/twin-own-hull.toml` is the same on the drillship's own hull),
//! 8 diagnosis seeds (`dpmc diagnose`'s default; another eight for every twin). FOCUS (effect
//! names or candidate labels, e.g. `current heading_offset`): every twin hides one of those alone;
//! `nothing`: every twin hides nothing (the false-positive rate on many null twins); `outside`:
//! every twin hides an effect outside the library (the rate of confident wrong names on many). Every
//! finished twin is appended to OUT/twins.jsonl (default results/diagnosis-benchmark) with the build that scored
//! it (a hash of this executable), and a rerun by the same build skips the indices already
//! there, so an interrupted benchmark resumes (another build's journal is refused); `benchmark.md` and
//! `benchmark.csv` are rewritten from all finished twins. With `DIAGNOSES=1` in the environment
//! each twin's diagnosis is written too, as OUT/diagnoses/twin-INDEX.md. With `MEAN_HEADING=1`
//! the items gain the vessel's mean heading of every record (`measured::with_mean_heading`: what
//! a basin that reports it would give; the paper does not publish it).
use std::io::Write;

use dpmc::backend::cpu::CpuBackend;
use dpmc::campaign::Campaign;
use dpmc::study::calibrate::benchmark::{run_twin, to_csv, to_markdown, TwinScore};
use dpmc::study::calibrate::diagnose::{self, Options};
use dpmc::study::calibrate::measured::{self, DataScale, Uncertainties};

/// The benchmark's draws are keyed by this seed.
const SEED: u64 = 2026;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let twins: u32 = args.first().map_or(Ok(100), |s| s.parse())?;
    let out = std::path::PathBuf::from(args.get(1).map_or("results/diagnosis-benchmark", |s| s.as_str()));
    let first: u32 = args.get(2).map_or(Ok(0), |s| s.parse())?;
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let campaign = args
        .get(3)
        .map_or(repo.join("tests/data/twin-small.toml"), std::path::PathBuf::from);
    let focus: Vec<String> = args.iter().skip(4).cloned().collect();
    let c = Campaign::load(&campaign)?;
    let data = repo.join("data/drillship-1to40");
    let unc = Uncertainties::load(&data.join("uncertainty.csv"))?;
    let scale = DataScale {
        lambda: 40.0,
        g: 9.808,
        density_ratio: 1.025,
    };
    let mut items = measured::load(&data.join("stationkeeping.csv"), &unc, scale, false)?;
    items.retain(|i| dpmc::study::calibrate::compare::case_of(&c.scenario, i).is_ok());
    if std::env::var_os("MEAN_HEADING").is_some() {
        items = measured::with_mean_heading(&items, &unc);
    }
    std::fs::create_dir_all(&out)?;
    let journal = out.join("twins.jsonl");
    let mut scores: Vec<TwinScore> = Vec::new();
    let mut done = std::collections::BTreeSet::new();
    // The build that scores: a hash of this executable. A journal written by another build is
    // refused rather than resumed (its scores would be counted beside this build's).
    let build = format!(
        "{:016x}",
        xxhash_rust::xxh3::xxh3_64(&std::fs::read(std::env::current_exe()?)?)
    );
    if let Ok(text) = std::fs::read_to_string(&journal) {
        for line in text.lines().filter(|l| !l.trim().is_empty()) {
            let v: serde_json::Value = serde_json::from_str(line)?;
            let written_by = v["build"].as_str().unwrap_or("an unrecorded build");
            if written_by != build {
                anyhow::bail!(
                    "{}: twin {} was scored by build {written_by}, this is build {build}. Fix: write \
                     to a fresh folder (or delete the journal) to rerun with this build",
                    journal.display(),
                    v["index"]
                );
            }
            done.insert(v["index"].as_u64().unwrap_or(u64::MAX) as u32);
        }
    }
    let backend = CpuBackend::new(0)?;
    // The diagnosis as `dpmc diagnose` runs it by default (8 seeds, each twin its own).
    let opts = Options::default();
    // DIAGNOSES=1: each twin's diagnosis.md as OUT/diagnoses/twin-INDEX.md, to see what it fitted.
    let diagnoses = std::env::var_os("DIAGNOSES").map(|_| out.join("diagnoses"));
    if let Some(dir) = &diagnoses {
        std::fs::create_dir_all(dir)?;
    }
    let mut file = std::fs::OpenOptions::new().create(true).append(true).open(&journal)?;
    let start = std::time::Instant::now();
    for index in first..first + twins {
        if done.contains(&index) {
            continue;
        }
        let (t, diagnosis) = run_twin(
            &c.scenario,
            &items,
            &unc,
            &backend,
            &opts,
            SEED,
            index,
            &focus,
            &dpmc::progress::Silent,
        )?;
        if let Some(dir) = &diagnoses {
            let title = format!("twin {index}: hidden {:?}", t.hidden);
            std::fs::write(
                dir.join(format!("twin-{index}.md")),
                diagnose::to_markdown(&diagnosis, &title),
            )?;
        }
        let mut line = serde_json::to_value(&t)?;
        line["build"] = serde_json::Value::String(build.clone());
        writeln!(file, "{line}")?;
        file.flush()?;
        eprintln!(
            "twin {index} ({:?}): hidden {:?} named {:?} ({:.0} s)",
            t.kind,
            t.hidden.iter().map(|h| &h.candidate).collect::<Vec<_>>(),
            t.named,
            start.elapsed().as_secs_f64()
        );
        scores.push(t);
    }
    // Every finished twin, from the journal (this run's and earlier runs').
    let all: Vec<TwinScore> = std::fs::read_to_string(&journal)?
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(serde_json::from_str)
        .collect::<Result<_, _>>()?;
    let command = format!(
        "{}cargo run --release --example diagnosis_benchmark -- {twins} {} {first}{}",
        if std::env::var_os("MEAN_HEADING").is_some() {
            "MEAN_HEADING=1 "
        } else {
            ""
        },
        out.display(),
        args.get(3).map_or(String::new(), |c| format!(" {c}"))
            + &focus.iter().map(|f| format!(" {f}")).collect::<String>()
    );
    std::fs::write(out.join("benchmark.md"), to_markdown(&all, &command))?;
    std::fs::write(out.join("benchmark.csv"), to_csv(&all)?)?;
    println!("{}", to_markdown(&all, &command));
    Ok(())
}

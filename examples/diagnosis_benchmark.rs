//! The diagnosis benchmark on the user's case (`docs/diagnosis-benchmark.md`,
//! `study::calibrate::benchmark`): basin-like twins of the default campaign, diagnosed as
//! `dpmc diagnose` does by default, and scored.
//!
//!   cargo run --release --example diagnosis_benchmark -- [TWINS] [FIRST] [OUT] [CAMPAIGN]
//!
//! TWINS (default 300) twins from index FIRST (default 1000) on CAMPAIGN (default
//! `campaigns/drillship-1to40.toml`, the paper's 96 items). The detectability limits the sizes
//! are drawn from come from a reference diagnosis of a noise-free twin with nothing hidden,
//! written once to OUT/limits.json (default OUT results/diagnosis-benchmark) and reused.
//! Every finished twin is appended to OUT/twins.jsonl with the build that scored it (a hash of
//! this executable); a rerun by the same build skips the indices already there, so an
//! interrupted benchmark resumes (another build's journal is refused). `benchmark.md` is
//! rewritten from all finished twins; `diagnosis_benchmark render OUT "COMMAND"` rewrites it
//! from the journal alone (of any build), saying COMMAND made it.
use std::io::Write;

use dpmc::backend::cpu::CpuBackend;
use dpmc::campaign::Campaign;
use dpmc::study::calibrate::benchmark::{run_twin, to_markdown, TwinScore, DATA_SEED};
use dpmc::study::calibrate::diagnose::{diagnose_with, Detectability, Options};
use dpmc::study::calibrate::memo::Memo;
use dpmc::study::calibrate::twin::{as_read, basin_values};
use dpmc::study::calibrate::workflow::Data;

/// The benchmark's draws are keyed by this seed.
const SEED: u64 = 2026;

/// Every finished twin of the journal in `out`.
fn journal(out: &std::path::Path) -> anyhow::Result<Vec<TwinScore>> {
    Ok(std::fs::read_to_string(out.join("twins.jsonl"))?
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(serde_json::from_str)
        .collect::<Result<_, _>>()?)
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("render") {
        let out = std::path::PathBuf::from(args.get(1).map_or("results/diagnosis-benchmark", |s| s.as_str()));
        let md = to_markdown(&journal(&out)?, args.get(2).map_or("", |s| s.as_str()));
        std::fs::write(out.join("benchmark.md"), &md)?;
        println!("{md}");
        return Ok(());
    }
    let twins: u32 = args.first().map_or(Ok(300), |s| s.parse())?;
    let first: u32 = args.get(1).map_or(Ok(1000), |s| s.parse())?;
    let out = std::path::PathBuf::from(args.get(2).map_or("results/diagnosis-benchmark", |s| s.as_str()));
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let campaign = args
        .get(3)
        .map_or(repo.join("campaigns/drillship-1to40.toml"), std::path::PathBuf::from);
    let c = Campaign::load(&campaign)?;
    let data = Data::load(
        &repo.join("data/drillship-1to40/stationkeeping.csv"),
        None,
        c.data_scale(),
        &[],
    )?;
    let items: Vec<_> = data
        .items
        .iter()
        .filter(|i| dpmc::study::calibrate::compare::case_of(&c.scenario, i).is_ok())
        .cloned()
        .collect();
    let unc = &data.uncertainties;
    std::fs::create_dir_all(&out)?;
    let backend = CpuBackend::new(0)?;
    let memo = Memo::new();
    // The limits, once: a noise-free null twin's diagnosis.
    let limits_file = out.join("limits.json");
    let limits: Vec<Detectability> = match std::fs::read_to_string(&limits_file) {
        Ok(text) => serde_json::from_str(&text)?,
        Err(_) => {
            eprintln!("reference diagnosis for the detectability limits");
            let values = basin_values(&c.scenario, &items, unc, DATA_SEED - 10, None, &backend)?;
            let reference = as_read(&items, &values, unc);
            let d = diagnose_with(
                &c.scenario,
                &reference,
                unc,
                &backend,
                &Options::default(),
                &memo,
                &dpmc::progress::Silent,
            )?;
            std::fs::write(&limits_file, serde_json::to_vec_pretty(&d.detectability)?)?;
            d.detectability
        }
    };
    let journal = out.join("twins.jsonl");
    let build = format!(
        "{:016x}",
        xxhash_rust::xxh3::xxh3_64(&std::fs::read(std::env::current_exe()?)?)
    );
    let mut done = std::collections::BTreeSet::new();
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
    let mut file = std::fs::OpenOptions::new().create(true).append(true).open(&journal)?;
    let start = std::time::Instant::now();
    for index in first..first + twins {
        if done.contains(&index) {
            continue;
        }
        let (t, _) = run_twin(
            &c.scenario,
            &items,
            unc,
            &backend,
            &memo,
            SEED,
            index,
            &limits,
            &dpmc::progress::Silent,
        )?;
        let mut line = serde_json::to_value(&t)?;
        line["build"] = serde_json::Value::String(build.clone());
        writeln!(file, "{line}")?;
        file.flush()?;
        eprintln!(
            "twin {index}: {:?} {} x{:.2} ({}) -> {} {:?} ({:.0} s)",
            t.draw.candidate,
            t.draw.parameter,
            t.multiple_clamped.unwrap_or(0.0),
            t.draw.variant,
            t.verdict,
            t.named,
            start.elapsed().as_secs_f64()
        );
    }
    let all = self::journal(&out)?;
    let command = format!(
        "cargo run --release --example diagnosis_benchmark -- {twins} {first} {}{}",
        out.display(),
        args.get(3).map_or(String::new(), |c| format!(" {c}"))
    );
    std::fs::write(out.join("benchmark.md"), to_markdown(&all, &command))?;
    println!("{}", to_markdown(&all, &command));
    Ok(())
}

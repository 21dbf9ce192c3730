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
//!
//!   cargo run --release --example diagnosis_benchmark -- draws [FIRST] [N]
//!
//! prints what twins FIRST.. hide and their model error, without running them.
//!
//!   cargo run --release --example diagnosis_benchmark -- bootstrap [TWINS] [FIRST] [OUT]
//!
//! The parametric bootstrap that checks the rule's linear-Gaussian null: TWINS (default 60)
//! basin-like twins of the default campaign with nothing hidden and no model error (noise,
//! shared biases and input errors drawn), from index FIRST (default 5000), each diagnosed in
//! full (the nonlinear fits); per stage the smallest p and its family-wise adjusted p, which
//! must be uniform where the linear-Gaussian null the thresholds come from holds. Appended to
//! OUT/bootstrap.jsonl (default OUT results/diagnosis-bootstrap), summarised in
//! OUT/bootstrap.md.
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
    if args.first().map(String::as_str) == Some("bootstrap") {
        return bootstrap(&args[1..]);
    }
    if args.first().map(String::as_str) == Some("draws") {
        // What twins FIRST.. FIRST + N hide and their model error, without running them.
        let first: u32 = args.get(1).map_or(Ok(1000), |s| s.parse())?;
        let n: u32 = args.get(2).map_or(Ok(10), |s| s.parse())?;
        for index in first..first + n {
            let d = dpmc::study::calibrate::benchmark::draw_twin(SEED, index);
            println!("{index} {} {}", d.candidate.as_deref().unwrap_or("-"), d.variant);
        }
        return Ok(());
    }
    let twins: u32 = args.first().map_or(Ok(300), |s| s.parse())?;
    let first: u32 = args.get(1).map_or(Ok(1000), |s| s.parse())?;
    let out = std::path::PathBuf::from(args.get(2).map_or("results/diagnosis-benchmark", |s| s.as_str()));
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let campaign = args
        .get(3)
        .map_or(repo.join("campaigns/drillship-1to40.toml"), std::path::PathBuf::from);
    let (c, items, data) = case_of(&campaign)?;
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
            let d = diagnose_basin(&c.scenario, &items, unc, DATA_SEED - 10, None, &backend, &memo)?;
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

/// Campaign `campaign` with the paper's measured items it has cases for and their
/// uncertainties, as the benchmark diagnoses them.
fn case_of(
    campaign: &std::path::Path,
) -> anyhow::Result<(Campaign, Vec<dpmc::study::calibrate::measured::Item>, Data)> {
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let c = Campaign::load(campaign)?;
    let data = Data::load(
        &repo.join("data/drillship-1to40/stationkeeping.csv"),
        None,
        c.data_scale(),
        &[],
    )?;
    let items = data
        .items
        .iter()
        .filter(|i| dpmc::study::calibrate::compare::case_of(&c.scenario, i).is_ok())
        .cloned()
        .collect();
    Ok((c, items, data))
}

/// A basin-like twin of `scenario` with nothing hidden (`twin::basin_values` at `data_seed`,
/// with the instruments' and inputs' errors of twin `index` where given), diagnosed as
/// `dpmc diagnose` does by default.
fn diagnose_basin(
    scenario: &dpmc::scenario::Scenario,
    items: &[dpmc::study::calibrate::measured::Item],
    unc: &dpmc::study::calibrate::measured::Uncertainties,
    data_seed: u32,
    index: Option<u32>,
    backend: &CpuBackend,
    memo: &Memo,
) -> anyhow::Result<dpmc::study::calibrate::diagnose::Diagnosis> {
    let values = basin_values(scenario, items, unc, data_seed, index, backend)?;
    let data = as_read(items, &values, unc);
    let d = diagnose_with(
        scenario,
        &data,
        unc,
        backend,
        &Options::default(),
        memo,
        &dpmc::progress::Silent,
    )?;
    Ok(d)
}

/// `bootstrap [TWINS] [FIRST] [OUT]`: null twins diagnosed in full, the stages' adjusted p.
fn bootstrap(args: &[String]) -> anyhow::Result<()> {
    let twins: u32 = args.first().map_or(Ok(60), |s| s.parse())?;
    let first: u32 = args.get(1).map_or(Ok(5000), |s| s.parse())?;
    let out = std::path::PathBuf::from(args.get(2).map_or("results/diagnosis-bootstrap", |s| s.as_str()));
    std::fs::create_dir_all(&out)?;
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let (c, items, data) = case_of(&repo.join("campaigns/drillship-1to40.toml"))?;
    let unc = &data.uncertainties;
    let backend = CpuBackend::new(0)?;
    let memo = Memo::new();
    let journal = out.join("bootstrap.jsonl");
    let done: std::collections::BTreeSet<u64> = std::fs::read_to_string(&journal)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok()?["index"].as_u64())
        .collect();
    let mut file = std::fs::OpenOptions::new().create(true).append(true).open(&journal)?;
    let start = std::time::Instant::now();
    for index in first..first + twins {
        if done.contains(&(index as u64)) {
            continue;
        }
        let d = diagnose_basin(
            &c.scenario,
            &items,
            unc,
            DATA_SEED + 10 * index,
            Some(index),
            &backend,
            &memo,
        )?;
        let stages: Vec<serde_json::Value> = d
            .stages
            .iter()
            .map(|s| {
                serde_json::json!({
                    "stage": s.stage.name(), "smallest_p": s.smallest_p, "adjusted_p": s.adjusted_p,
                    "critical_p": s.critical_p, "overdispersion": s.overdispersion,
                    "gap_significant": s.gap_significant,
                })
            })
            .collect();
        let named: Vec<&str> = d.effects.iter().map(|f| f.candidate.as_str()).collect();
        let line = serde_json::json!({"index": index, "verdict": d.verdict, "named": named, "stages": stages});
        writeln!(file, "{line}")?;
        file.flush()?;
        eprintln!(
            "null twin {index}: {} {named:?} ({:.0} s)",
            d.verdict,
            start.elapsed().as_secs_f64()
        );
    }
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(&journal)?
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(serde_json::from_str)
        .collect::<Result<_, _>>()?;
    let md = bootstrap_markdown(
        &lines,
        &format!("diagnosis_benchmark bootstrap {twins} {first} {}", out.display()),
    );
    std::fs::write(out.join("bootstrap.md"), &md)?;
    println!("{md}");
    Ok(())
}

/// The bootstrap's summary: per stage the adjusted p's deciles, the Kolmogorov-Smirnov distance
/// from uniform with its asymptotic p, and the share at or below the stage's alpha.
fn bootstrap_markdown(lines: &[serde_json::Value], command: &str) -> String {
    let alpha_stage = 1.0 - 0.95f64.powf(1.0 / 3.0);
    let indices: Vec<u64> = lines.iter().filter_map(|l| l["index"].as_u64()).collect();
    let mut md = format!(
        "# Parametric bootstrap of the naming rule's null\n\n`{command}`: {} null twins (indices {}-{}), \
         basin-like, nothing hidden, no model error, each diagnosed in full.\n\n\
         | stage | twins | adjusted p deciles (counts, 0-0.1 ... 0.9-1) | KS D | KS p | adjusted p <= {:.3} |\n|---|---|---|---|---|---|\n",
        lines.len(),
        indices.iter().min().unwrap_or(&0),
        indices.iter().max().unwrap_or(&0),
        alpha_stage
    );
    let stage_names: Vec<String> = lines
        .first()
        .and_then(|l| l["stages"].as_array())
        .map(|a| a.iter().filter_map(|s| s["stage"].as_str().map(String::from)).collect())
        .unwrap_or_default();
    let mut any_named = 0;
    for l in lines {
        if l["stages"]
            .as_array()
            .is_some_and(|a| a.iter().any(|s| s["adjusted_p"].as_f64().unwrap_or(1.0) <= alpha_stage))
        {
            any_named += 1;
        }
    }
    for name in &stage_names {
        let mut p: Vec<f64> = lines
            .iter()
            .filter_map(|l| {
                l["stages"].as_array()?.iter().find(|s| s["stage"] == name.as_str())?["adjusted_p"].as_f64()
            })
            .collect();
        p.sort_by(f64::total_cmp);
        let n = p.len();
        let mut deciles = [0usize; 10];
        for &x in &p {
            deciles[((x * 10.0) as usize).min(9)] += 1;
        }
        let d = p
            .iter()
            .enumerate()
            .map(|(i, &x)| {
                (x - i as f64 / n as f64)
                    .abs()
                    .max(((i + 1) as f64 / n as f64 - x).abs())
            })
            .fold(0.0, f64::max);
        let ks_p = kolmogorov_sf((n as f64).sqrt() * d);
        let low = p.iter().filter(|&&x| x <= alpha_stage).count();
        md += &format!(
            "| {name} | {n} | {} | {d:.3} | {ks_p:.2} | {low} |\n",
            deciles.iter().map(|c| c.to_string()).collect::<Vec<_>>().join(" ")
        );
    }
    let verdicts = |v: &str| lines.iter().filter(|l| l["verdict"] == v).count();
    md += &format!(
        "\nTwins with a stage at or below its alpha (a name, before the interval and leave-one-heading-out checks): \
         {any_named} of {}; verdicts: none {}, named {}, unexplained {}, inconsistent input {}.\n",
        lines.len(),
        verdicts("none"),
        verdicts("named"),
        verdicts("unexplained"),
        verdicts("inconsistent input")
    );
    md
}

/// The Kolmogorov distribution's upper tail at `x` (sqrt(n) D): 2 sum (-1)^(k-1) e^(-2 k^2 x^2).
fn kolmogorov_sf(x: f64) -> f64 {
    if x < 0.2 {
        return 1.0;
    }
    let s: f64 = (1..=100)
        .map(|k| {
            let k = k as f64;
            (if k as u64 % 2 == 1 { 2.0 } else { -2.0 }) * (-2.0 * k * k * x * x).exp()
        })
        .sum();
    s.clamp(0.0, 1.0)
}

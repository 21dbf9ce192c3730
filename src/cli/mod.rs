//! The command line: one file per subcommand, each parse -> one library call -> print.

pub mod args;
mod bench;
mod capability;
mod check;
mod compare;
mod diagnose;
mod info;
mod merge;
mod progress;
mod run;
mod twin;
mod validate;

use std::path::{Path, PathBuf};

use args::Command;
use dpmc::campaign::Campaign;
use dpmc::run::Shard;

/// Exit status of work stopped by a signal (128 + SIGINT).
pub const STOPPED: u8 = 130;

/// A regression check failed: statistics moved (exit code 1, unlike other errors).
#[derive(Debug, thiserror::Error)]
#[error("{0} check(s) failed: statistics moved beyond their tolerance or limits exceeded")]
pub struct Regressed(pub usize);

/// Run one subcommand.
pub fn dispatch(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Run(a) => run::run(a),
        Command::Compare(a) => compare::run(a),
        Command::Merge(a) => merge::run(a),
        Command::Capability(a) => capability::run(a),
        Command::Effects => {
            info::effects();
            Ok(())
        }
        Command::Validate(a) => validate::run(a),
        Command::Twin(a) => twin::run(a),
        Command::Diagnose(a) => diagnose::run(a),
        Command::Check(a) => check::run(a),
        Command::Info => {
            info::adapters();
            Ok(())
        }
        Command::Bench(a) => bench::run(a),
    }
}

/// The exit code of an error: 1 for a regression, 130 for work stopped by a signal (with the
/// command that resumes it), 2 for everything else; the message is printed once.
pub fn exit_code(e: &anyhow::Error) -> u8 {
    if e.downcast_ref::<Regressed>().is_some() {
        eprintln!("dpmc: {e}");
        1
    } else if e.downcast_ref::<dpmc::run::Interrupted>().is_some() {
        let cmd: Vec<String> = std::env::args().collect();
        eprintln!("dpmc: {e}\ndpmc: resume with: {}", cmd.join(" "));
        STOPPED
    } else {
        eprintln!("Error: {}", error_text(e));
        2
    }
}

/// An error and its causes, each said once: a cause whose text the message already contains
/// (an I/O error quoted by the error that wraps it) is not repeated.
fn error_text(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let c = cause.to_string();
        if !text.contains(&c) {
            if !text.is_empty() {
                text += ": ";
            }
            text += &c;
        }
    }
    text
}

/// A campaign file with `--effect` flags applied.
fn load(path: &Path, effects: &[String]) -> anyhow::Result<Campaign> {
    Ok(Campaign::load(path)?.with_effects(effects)?)
}

/// `--shard I/N|auto`, reading the scheduler's variables for `auto`.
fn shard(arg: Option<&str>) -> anyhow::Result<Option<Shard>> {
    arg.map(|s| Shard::parse(s, &|k| std::env::var(k).ok())).transpose()
}

/// The source tree dpmc was built from, where it still exists (the shipped campaigns and data),
/// else the working folder.
fn repo_root() -> PathBuf {
    let compiled = Path::new(env!("CARGO_MANIFEST_DIR"));
    if compiled.join("campaigns").exists() {
        compiled.to_path_buf()
    } else {
        PathBuf::from(".")
    }
}

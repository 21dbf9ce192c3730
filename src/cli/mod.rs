//! The command line: one file per subcommand, each parse -> one library call -> print.

#[macro_use]
mod macros {
    /// Return a [`Failure::Error`] with a formatted message.
    macro_rules! bail {
    ($($t:tt)*) => {
        return Err($crate::cli::Failure::Error(anyhow::anyhow!($($t)*)))
    };
}
}

pub mod args;
mod bench;
mod builtin;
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

use std::path::Path;

use args::Command;
use dpmc::campaign::Campaign;
use dpmc::run::Shard;

/// Exit status of work stopped by a signal (128 + SIGINT).
pub const STOPPED: u8 = 130;

/// Run one subcommand.
pub fn dispatch(command: Command) -> Done {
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
        Command::Completions { shell } => {
            info::completions(shell);
            Ok(())
        }
        Command::Man { subcommand } => info::man(subcommand.as_deref()),
        Command::Schema { file } => {
            info::schema(file);
            Ok(())
        }
    }
}

/// How a subcommand failed, as the exit code needs it: told by the error's type, never by its
/// text.
#[derive(Debug)]
pub enum Failure {
    /// A regression check failed: statistics moved or a limit was exceeded (exit 1).
    Regressed(usize),
    /// Stopped by SIGINT/SIGTERM with the finished work kept (exit 130).
    Stopped(dpmc::run::Interrupted),
    /// Anything else (exit 2); the library's messages say their cause once.
    Error(anyhow::Error),
}

impl From<anyhow::Error> for Failure {
    fn from(e: anyhow::Error) -> Self {
        Self::Error(e)
    }
}

impl From<dpmc::run::RunError> for Failure {
    fn from(e: dpmc::run::RunError) -> Self {
        match e {
            dpmc::run::RunError::Interrupted(i) => Self::Stopped(i),
            e => Self::Error(e.into()),
        }
    }
}

impl From<dpmc::study::calibrate::workflow::WorkflowError> for Failure {
    fn from(e: dpmc::study::calibrate::workflow::WorkflowError) -> Self {
        use dpmc::study::calibrate::{compare::CompareError, workflow::WorkflowError};
        match e {
            WorkflowError::Compare(CompareError::Store(r)) => r.into(),
            e => Self::Error(e.into()),
        }
    }
}

/// The library's other error types: exit 2.
macro_rules! failure_from {
    ($($t:ty),*) => {$(
        impl From<$t> for Failure {
            fn from(e: $t) -> Self {
                Self::Error(e.into())
            }
        }
    )*};
}
failure_from!(
    dpmc::campaign::CampaignError,
    dpmc::backend::BackendError,
    dpmc::report::ReportError,
    dpmc::study::regression::RegressionError,
    dpmc::scenario::ScenarioError,
    dpmc::io::WriteError,
    csv::Error,
    std::io::Error,
    std::string::FromUtf8Error
);

/// What a subcommand returns.
pub type Done = Result<(), Failure>;

/// The command that resumes an interrupted one: the same arguments without `--fresh`, which
/// would discard what the interrupted run kept.
fn resume_command(args: impl Iterator<Item = String>) -> Vec<String> {
    args.filter(|a| a != "--fresh").collect()
}

impl Failure {
    /// Say what happened on stderr and give the exit code.
    pub fn report(self) -> u8 {
        match self {
            Failure::Regressed(n) => {
                eprintln!("dpmc: {n} check(s) failed: statistics moved beyond their tolerance or limits exceeded");
                1
            }
            Failure::Stopped(i) => {
                eprintln!(
                    "dpmc: {i}\ndpmc: resume with: {}",
                    resume_command(std::env::args()).join(" ")
                );
                STOPPED
            }
            Failure::Error(e) => {
                eprintln!("Error: {e}");
                2
            }
        }
    }
}

/// A campaign file with `--effect` flags applied.
fn load(path: &Path, effects: &[String]) -> anyhow::Result<Campaign> {
    Ok(Campaign::load(path)?.with_effects(effects)?)
}

/// The campaign with `--calibration`'s draws (unchanged without it), and the model discrepancy
/// to add with `--discrepancy`.
fn calibrated(
    campaign: Campaign,
    a: &args::CalibrationArgs,
) -> Result<(Campaign, Vec<dpmc::scenario::calibration::MetricDiscrepancy>), Failure> {
    let Some(path) = &a.calibration else {
        return Ok((campaign, Vec::new()));
    };
    let (campaign, cal) = campaign
        .with_calibration(path, a.calibration_draws)
        .map_err(|e| Failure::Error(e.into()))?;
    if a.discrepancy && cal.discrepancy.is_empty() {
        bail!(
            "--discrepancy: {} has no `discrepancy` (a diagnosis written before it was recorded). Fix: rerun `dpmc diagnose`, or drop --discrepancy",
            path.display()
        );
    }
    eprintln!(
        "dpmc: calibration {}: {} at their point values and {} draws ({} fitted parameters), {} cases",
        path.display(),
        cal.point()
            .iter()
            .map(|e| e.name.clone())
            .collect::<Vec<_>>()
            .join(", "),
        a.calibration_draws,
        cal.dimensions(),
        campaign.scenario.cases.len()
    );
    Ok((campaign, if a.discrepancy { cal.discrepancy } else { Vec::new() }))
}

/// `--shard I/N|auto`, reading the scheduler's variables for `auto`.
fn shard(arg: Option<&str>) -> anyhow::Result<Option<Shard>> {
    Ok(arg.map(|s| Shard::parse(s, &|k| std::env::var(k).ok())).transpose()?)
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_resume_hint_drops_fresh() {
        let args = ["dpmc", "run", "c.toml", "--fresh", "--out", "o"].map(String::from);
        assert_eq!(
            super::resume_command(args.into_iter()),
            ["dpmc", "run", "c.toml", "--out", "o"]
        );
    }
}

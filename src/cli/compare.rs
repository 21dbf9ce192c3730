//! `dpmc compare BASELINE NEW`: the regression report; exit 1 when a statistic moved.

use std::path::Path;

use super::args::CompareArgs;
use super::Failure;

pub fn run(a: CompareArgs) -> super::Done {
    check(
        &a.baseline,
        &a.new,
        &a.stats,
        a.rel_tol,
        &a.limits,
        a.out.as_deref(),
        a.allow_missing,
    )
}

/// Print the report of `base` against `new` (and write it to `out`); fail with [`Failure::Regressed`]
/// (exit 1) when a check failed, and with an error (exit 2) when the runs cannot be judged:
/// nothing compared, or a condition in one run only without `allow_missing`.
pub fn check(
    base: &Path,
    new: &Path,
    stats: &[String],
    rel_tol: f64,
    limits: &[String],
    out: Option<&Path>,
    allow_missing: bool,
) -> super::Done {
    let (md, c) = dpmc::study::regression::report(base, new, stats, rel_tol, limits, out, allow_missing)?;
    print!("{md}");
    if let Some(why) = c.incomparable() {
        bail!(
            "dpmc compare: {} and {} cannot be judged: {why}",
            base.display(),
            new.display()
        );
    }
    let failed = c.failures();
    if failed > 0 {
        return Err(Failure::Regressed(failed));
    }
    Ok(())
}

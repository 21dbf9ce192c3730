//! `dpmc compare BASELINE NEW`: the regression report; exit 1 when a statistic moved.

use std::path::Path;

use super::args::CompareArgs;
use super::Failure;

pub fn run(a: CompareArgs) -> super::Done {
    check(&a.baseline, &a.new, &a.stats, a.rel_tol, &a.limits, a.out.as_deref())
}

/// Print the report of `base` against `new` (and write it to `out`); fail with [`Failure::Regressed`]
/// when a check failed.
pub fn check(
    base: &Path,
    new: &Path,
    stats: &[String],
    rel_tol: f64,
    limits: &[String],
    out: Option<&Path>,
) -> super::Done {
    let (md, failed) = dpmc::study::regression::report(base, new, stats, rel_tol, limits, out)?;
    print!("{md}");
    if failed > 0 {
        return Err(Failure::Regressed(failed));
    }
    Ok(())
}

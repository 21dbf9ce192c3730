//! Regression checks between two runs (`dpmc compare BASELINE NEW`): per condition and named
//! statistic, whether it moved by more than its tolerance, judged against the Monte Carlo
//! intervals of both runs. A statistic has moved when |new - base| > tol |base| + sqrt(h_b^2 +
//! h_n^2), with h the 95% half-widths of the two estimates: a change within the runs' own
//! sampling noise never fails, so runs with different seeds, thread counts or backends (CPU or
//! GPU) compare; bit equality is not asked for. Reads `summary.csv`, whose columns are stable.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::report::rows::LABEL_COLUMNS;

/// The statistics compared when none are named: what a DP engineer's acceptance rests on.
pub const DEFAULT_STATS: [&str; 6] = [
    "mean_fx_n",
    "mean_fy_n",
    "mean_mz_nm",
    "sd_position_m",
    "radius_max_mean_m",
    "radius_max_p90_m",
];

/// The default relative tolerance.
pub const DEFAULT_REL_TOL: f64 = 0.05;

/// A statistic to check and its relative tolerance.
#[derive(Clone, Debug, PartialEq)]
pub struct Check {
    pub stat: String,
    pub rel_tol: f64,
}

/// Parse `NAME` or `NAME=REL_TOL` (e.g. `radius_max_p90_m=0.1`); `default_tol` for a bare name.
pub fn parse_check(s: &str, default_tol: f64) -> Result<Check, RegressionError> {
    let (name, tol) = match s.split_once('=') {
        Some((n, t)) => (
            n.trim(),
            t.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v >= 0.0)
                .ok_or_else(|| RegressionError::BadCheck(s.to_string()))?,
        ),
        None => (s.trim(), default_tol),
    };
    if name.is_empty() {
        return Err(RegressionError::BadCheck(s.to_string()));
    }
    Ok(Check {
        stat: name.to_string(),
        rel_tol: tol,
    })
}

#[derive(Debug, thiserror::Error)]
pub enum RegressionError {
    #[error("cannot read {0}: {1}. Fix: give a run's output folder (it has summary.csv)")]
    Read(PathBuf, String),
    #[error("{file}: no column `{stat}`. Fix: name a column of summary.csv, e.g. {known}")]
    NoColumn { file: PathBuf, stat: String, known: String },
    #[error("--stat `{0}`: expected NAME or NAME=REL_TOL with REL_TOL >= 0, e.g. radius_max_p90_m=0.1")]
    BadCheck(String),
    #[error("--max `{0}`: expected NAME=MAX, e.g. radius_max_p90_m=0.8 (campaign units)")]
    BadLimit(String),
    #[error(transparent)]
    Write(#[from] crate::io::WriteError),
}

/// An absolute acceptance limit on the new run: `stat` + its 95% half-width must not exceed `max`
/// ("this gain set still meets its watch circle").
#[derive(Clone, Debug, PartialEq)]
pub struct Limit {
    pub stat: String,
    pub max: f64,
}

/// Parse `NAME=MAX`, e.g. `radius_max_p90_m=0.8`.
pub fn parse_limit(s: &str) -> Result<Limit, RegressionError> {
    let bad = || RegressionError::BadLimit(s.to_string());
    let (n, v) = s.split_once('=').ok_or_else(bad)?;
    let max = v.trim().parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(bad)?;
    if n.trim().is_empty() {
        return Err(bad());
    }
    Ok(Limit {
        stat: n.trim().to_string(),
        max,
    })
}

/// A limit checked on one condition of the new run.
#[derive(Clone, Debug, serde::Serialize)]
pub struct LimitRow {
    pub condition: String,
    pub stat: String,
    pub max: f64,
    pub value: f64,
    pub ci95: f64,
    pub exceeded: bool,
}

/// One statistic of one condition in both runs.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Row {
    pub condition: String,
    pub stat: String,
    pub base: f64,
    pub base_ci95: f64,
    pub new: f64,
    pub new_ci95: f64,
    /// |new - base| allowed: tol |base| + the combined half-width.
    pub allowed: f64,
    pub moved: bool,
}

/// The comparison of two runs.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Comparison {
    pub rows: Vec<Row>,
    pub limits: Vec<LimitRow>,
    pub only_in_base: Vec<String>,
    pub only_in_new: Vec<String>,
    /// Conditions in one run only are listed, not judged (`--allow-missing`).
    pub allow_missing: bool,
}

impl Comparison {
    pub fn moved(&self) -> impl Iterator<Item = &Row> {
        self.rows.iter().filter(|r| r.moved)
    }

    /// Conditions in one run only: they cannot be compared, so a gate cannot pass them.
    pub fn unmatched(&self) -> usize {
        self.only_in_base.len() + self.only_in_new.len()
    }

    /// Statistics moved, limits exceeded and conditions in one run only (unless
    /// `allow_missing`); and one more where nothing at all was checked (a gate that checks
    /// nothing must not pass).
    pub fn failures(&self) -> usize {
        let unmatched = if self.allow_missing { 0 } else { self.unmatched() };
        self.moved().count()
            + self.limits.iter().filter(|l| l.exceeded).count()
            + unmatched
            + usize::from(self.checked() == 0)
    }

    /// Statistics and limits checked.
    pub fn checked(&self) -> usize {
        self.rows.len() + self.limits.len()
    }

    /// Why the two runs cannot be judged by a gate, where they cannot: nothing checked, or (unless
    /// `allow_missing`) a condition in one run only. `dpmc compare` then exits 2, not 1: the
    /// question is not answered, rather than answered no.
    pub fn incomparable(&self) -> Option<String> {
        if self.checked() == 0 {
            Some("nothing was compared: no condition is in both runs and no limit was given".into())
        } else if self.unmatched() > 0 && !self.allow_missing {
            Some(format!(
                "{} condition(s) are in one run only (listed above); pass --allow-missing to judge the conditions both runs have",
                self.unmatched()
            ))
        } else {
            None
        }
    }

    /// A readable table: what moved first, then everything else.
    pub fn to_markdown(&self) -> String {
        let mut s = String::new();
        let n = self.moved().count();
        let exceeded = self.limits.iter().filter(|l| l.exceeded).count();
        s += &if self.failures() == 0 {
            format!(
                "Every check passed: {} statistics within their tolerance, {} limits held{}.\n\n",
                self.rows.len(),
                self.limits.len(),
                if self.unmatched() > 0 {
                    format!(
                        "; {} conditions in one run only, listed and not judged (--allow-missing)",
                        self.unmatched()
                    )
                } else {
                    String::new()
                }
            )
        } else {
            format!(
                "{} check(s) failed: {n} of {} statistics moved beyond their tolerance, {exceeded} of {} limits exceeded, \
                 {} conditions in one run only{}{}.\n\n",
                self.failures(),
                self.rows.len(),
                self.limits.len(),
                self.unmatched(),
                if self.allow_missing && self.unmatched() > 0 {
                    " (listed, not judged: --allow-missing)"
                } else {
                    ""
                },
                if self.rows.is_empty() && self.limits.is_empty() {
                    "; nothing was compared"
                } else {
                    ""
                }
            )
        };
        if self.unmatched() > 0 {
            s += "The runs' conditions do not all match: a condition is keyed by its labels and its `param_` \
                  columns, which an `--effect` or a sweep adds, so a run with an effect is not the same condition \
                  as one without. Compare runs of the same conditions.\n\n";
        }
        s += "| condition | statistic | baseline +- 95% | new +- 95% | change | allowed | verdict |\n|---|---|---|---|---|---|---|\n";
        let mut rows: Vec<&Row> = self.rows.iter().collect();
        rows.sort_by_key(|r| !r.moved);
        for r in rows {
            let change = r.new - r.base;
            let rel = if r.base != 0.0 {
                format!(" ({:+.1}%)", 100.0 * change / r.base.abs())
            } else {
                String::new()
            };
            s += &format!(
                "| {} | {} | {:.4} +- {:.4} | {:.4} +- {:.4} | {:+.4}{rel} | {:.4} | {} |\n",
                r.condition,
                r.stat,
                r.base,
                r.base_ci95,
                r.new,
                r.new_ci95,
                change,
                r.allowed,
                if r.moved { "MOVED" } else { "ok" }
            );
        }
        if !self.limits.is_empty() {
            s += "\n| condition | limit | new +- 95% | verdict |\n|---|---|---|---|\n";
            for l in &self.limits {
                s += &format!(
                    "| {} | {} <= {} | {:.4} +- {:.4} | {} |\n",
                    l.condition,
                    l.stat,
                    l.max,
                    l.value,
                    l.ci95,
                    if l.exceeded { "EXCEEDED" } else { "ok" }
                );
            }
        }
        for c in &self.only_in_base {
            s += &format!("\nOnly in the baseline: {c}");
        }
        for c in &self.only_in_new {
            s += &format!("\nOnly in the new run: {c}");
        }
        if !self.only_in_base.is_empty() || !self.only_in_new.is_empty() {
            s += "\n";
        }
        s
    }
}

/// A run's summary table: header and rows keyed by condition.
struct Table {
    file: PathBuf,
    header: Vec<String>,
    rows: BTreeMap<String, Vec<String>>,
}

impl Table {
    fn load(dir: &Path) -> Result<Self, RegressionError> {
        let file = dir.join("summary.csv");
        let err = |e: &dyn std::fmt::Display| RegressionError::Read(file.clone(), e.to_string());
        let mut rdr = csv::Reader::from_path(&file).map_err(|e| err(&e))?;
        let header: Vec<String> = rdr.headers().map_err(|e| err(&e))?.iter().map(String::from).collect();
        // The condition: the label columns and every parameter column.
        let key_cols: Vec<usize> = header
            .iter()
            .enumerate()
            .filter(|(_, h)| LABEL_COLUMNS.contains(&h.as_str()) || h.starts_with("param_"))
            .map(|(i, _)| i)
            .collect();
        let mut rows = BTreeMap::new();
        for rec in rdr.records() {
            let rec = rec.map_err(|e| err(&e))?;
            let key = key_cols
                .iter()
                .map(|&i| format!("{}={}", header[i], &rec[i]))
                .collect::<Vec<_>>()
                .join(" ");
            rows.insert(key, rec.iter().map(String::from).collect());
        }
        Ok(Self { file, header, rows })
    }

    fn col(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// The value and 95% half-width of `stat` in `row`: `<stat>_ci95`, or half the span of
    /// `<stem>_ci95_lo_m`/`_hi_m` (the bootstrap intervals of the extremes), else 0.
    fn value(&self, row: &[String], stat: &str) -> Result<(f64, f64), RegressionError> {
        let i = self.col(stat).ok_or_else(|| RegressionError::NoColumn {
            file: self.file.clone(),
            stat: stat.into(),
            known: DEFAULT_STATS.join(", "),
        })?;
        let num = |j: usize| row[j].parse::<f64>().unwrap_or(f64::NAN);
        let half = if let Some(j) = self.col(&format!("{stat}_ci95")) {
            num(j)
        } else if let Some(stem) = stat.strip_suffix("_m") {
            match (
                self.col(&format!("{stem}_ci95_lo_m")),
                self.col(&format!("{stem}_ci95_hi_m")),
            ) {
                (Some(lo), Some(hi)) => 0.5 * (num(hi) - num(lo)),
                _ => 0.0,
            }
        } else {
            0.0
        };
        Ok((num(i), if half.is_finite() { half } else { 0.0 }))
    }
}

/// Check the run in `new` against absolute limits.
pub fn check_limits(new: &Path, limits: &[Limit]) -> Result<Vec<LimitRow>, RegressionError> {
    let t = Table::load(new)?;
    let mut out = Vec::new();
    for (cond, row) in &t.rows {
        for l in limits {
            let (v, h) = t.value(row, &l.stat)?;
            out.push(LimitRow {
                condition: cond.clone(),
                stat: l.stat.clone(),
                max: l.max,
                value: v,
                ci95: h,
                exceeded: !(v + h <= l.max),
            });
        }
    }
    Ok(out)
}

/// Compare the runs in `base` and `new` on `checks` (the defaults when empty).
pub fn compare(base: &Path, new: &Path, checks: &[Check]) -> Result<Comparison, RegressionError> {
    let default: Vec<Check> = DEFAULT_STATS
        .iter()
        .map(|s| Check {
            stat: s.to_string(),
            rel_tol: DEFAULT_REL_TOL,
        })
        .collect();
    let checks = if checks.is_empty() { &default } else { checks };
    let (a, b) = (Table::load(base)?, Table::load(new)?);
    let mut rows = Vec::new();
    for (cond, ra) in &a.rows {
        let Some(rb) = b.rows.get(cond) else { continue };
        for c in checks {
            let (va, ha) = a.value(ra, &c.stat)?;
            let (vb, hb) = b.value(rb, &c.stat)?;
            let allowed = c.rel_tol * va.abs() + (ha * ha + hb * hb).sqrt();
            // NaN on either side (e.g. a statistic a one-seed run cannot give) moves unless both are.
            let moved = match (va.is_nan(), vb.is_nan()) {
                (true, true) => false,
                (false, false) => (vb - va).abs() > allowed,
                _ => true,
            };
            rows.push(Row {
                condition: cond.clone(),
                stat: c.stat.clone(),
                base: va,
                base_ci95: ha,
                new: vb,
                new_ci95: hb,
                allowed,
                moved,
            });
        }
    }
    Ok(Comparison {
        rows,
        limits: Vec::new(),
        only_in_base: a.rows.keys().filter(|k| !b.rows.contains_key(*k)).cloned().collect(),
        only_in_new: b.rows.keys().filter(|k| !a.rows.contains_key(*k)).cloned().collect(),
        allow_missing: false,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checks_parse_with_and_without_a_tolerance() {
        assert_eq!(parse_check("radius_max_p90_m=0.1", 0.05).unwrap().rel_tol, 0.1);
        assert_eq!(parse_check("mean_fx_n", 0.05).unwrap().rel_tol, 0.05);
        assert!(parse_check("x=-1", 0.05).is_err());
        assert!(parse_check("=0.1", 0.05).is_err());
    }

    fn write(dir: &Path, rows: &[(&str, f64, f64)]) {
        let mut s = String::from("method,wave_heading_deg,environment,wind,gain_set,seeds,mean_fx_n,mean_fx_n_ci95\n");
        for (m, v, h) in rows {
            s += &format!("{m},0,none,none,dp,10,{v},{h}\n");
        }
        std::fs::write(dir.join("summary.csv"), s).unwrap();
    }

    /// A change inside the runs' intervals passes; one beyond tolerance plus noise fails; a
    /// condition in one run only is reported.
    #[test]
    fn moved_is_judged_against_tolerance_and_both_intervals() {
        let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        write(a.path(), &[("dp", 10.0, 1.0), ("mooring_s1", 5.0, 0.1)]);
        write(b.path(), &[("dp", 11.7, 1.0), ("mooring_s2", 5.0, 0.1)]);
        let checks = [parse_check("mean_fx_n", 0.0).unwrap()];
        let c = compare(a.path(), b.path(), &checks).unwrap();
        assert_eq!(c.rows.len(), 1);
        // 1.7 > sqrt(2) = 1.41: moved with no tolerance ...
        assert!(c.rows[0].moved);
        // ... and not with 5% (0.5 + 1.41 = 1.91).
        let c = compare(a.path(), b.path(), &[parse_check("mean_fx_n=0.05", 0.0).unwrap()]).unwrap();
        assert!(!c.rows[0].moved);
        assert_eq!(c.only_in_base.len(), 1);
        assert_eq!(c.only_in_new.len(), 1);
        assert!(c.to_markdown().contains("Only in the new run"));
        // The conditions in one run only fail the gate, each of them.
        assert_eq!(c.failures(), 2);
        assert!(c.to_markdown().starts_with("2 check(s) failed"), "{}", c.to_markdown());
        // Nothing matching at all: nothing is checked, and that fails too.
        let other = tempfile::tempdir().unwrap();
        write(other.path(), &[("mooring_s2", 5.0, 0.1)]);
        let none = compare(a.path(), other.path(), &checks).unwrap();
        assert!(none.rows.is_empty());
        assert_eq!(none.failures(), 2 + 1 + 1, "{}", none.to_markdown());
        assert!(none.to_markdown().contains("nothing was compared"));
        // Same conditions, nothing moved: passes.
        let same = compare(a.path(), a.path(), &checks).unwrap();
        assert_eq!(same.failures(), 0);
        assert!(same.to_markdown().starts_with("Every check passed"));
        let e = compare(a.path(), b.path(), &[parse_check("nope", 0.0).unwrap()]).unwrap_err();
        assert!(e.to_string().contains("no column `nope`"), "{e}");
    }
}

/// The regression report of `dpmc compare`: the table of `checks` (statistic names, optionally
/// `NAME=REL_TOL`; `rel_tol` for bare names) and `limits` (`NAME=MAX`) between the runs in
/// `base` and `new`, as Markdown (also written to `out` when given), and how many checks failed.
pub fn report(
    base: &Path,
    new: &Path,
    checks: &[String],
    rel_tol: f64,
    limits: &[String],
    out: Option<&Path>,
    allow_missing: bool,
) -> Result<(String, Comparison), RegressionError> {
    let checks = checks
        .iter()
        .map(|s| parse_check(s, rel_tol))
        .collect::<Result<Vec<_>, _>>()?;
    let limits = limits.iter().map(|s| parse_limit(s)).collect::<Result<Vec<_>, _>>()?;
    let mut c = compare(base, new, &checks)?;
    c.limits = check_limits(new, &limits)?;
    c.allow_missing = allow_missing;
    let md = format!(
        "# dpmc compare

Baseline {}, new {}. A statistic moved when |new - baseline| > tol |baseline| + sqrt(h_b^2 + h_n^2), h the 95% half-widths.

{}",
        base.display(),
        new.display(),
        c.to_markdown()
    );
    if let Some(path) = out {
        crate::io::write_atomic(path, md.as_bytes())?;
    }
    Ok((md, c))
}

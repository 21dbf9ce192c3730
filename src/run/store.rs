//! The run store: what a run keeps on disk, and how it survives interruption.
//! - `realisations.partial.csv`: a `# dpmc partial <fingerprint>` line, one `# source <name>
//!   <hash>` line per input (campaign, vessel, each data file), the header, then one row per
//!   finished realisation, appended and fsync'd after each batch. A rerun with the same
//!   fingerprint resumes from it (a row cut short by a kill is dropped and recomputed); a
//!   different fingerprint is refused, naming the inputs that changed.
//! - Final files are written atomically (temporary file, fsync, rename).

use std::io::Write;
use std::path::{Path, PathBuf};

use super::{OrRefuse, RunError};
use crate::io::{fingerprint_of, write_atomic};
use crate::outcome::Outcome;
use crate::report::rows as report;
use crate::scenario::matrix::Realisation;
use crate::scenario::Scenario;

/// An append-only file of finished work that survives interruption: a `# dpmc partial
/// <fingerprint>` line, one `# source <name> <hash>` line per input, then the work, one line per
/// item, appended and fsync'd. Reopened with the same fingerprint it gives back its body (a line
/// cut short by a kill is dropped); with another it is refused, naming the inputs that changed.
pub struct Journal {
    pub path: PathBuf,
    file: std::fs::File,
}

impl Journal {
    /// Open `dir/name`. The body of an earlier journal with the same `fingerprint` (unless
    /// `fresh`; "" otherwise) goes to `parse`, which returns what it read and the body to keep;
    /// the file is rewritten with exactly that body.
    pub fn open<T>(
        dir: &Path,
        name: &str,
        fingerprint: &str,
        inputs: &[(String, String)],
        fresh: bool,
        parse: impl FnOnce(&str) -> Result<(T, Vec<u8>), RunError>,
    ) -> Result<(Self, T), RunError> {
        std::fs::create_dir_all(dir).or_refuse(|| format!("cannot create output folder {}", dir.display()))?;
        let path = dir.join(name);
        let body = if path.exists() && !fresh {
            read_body(&path, fingerprint, inputs)?
        } else {
            String::new()
        };
        let (value, kept) = parse(&body)?;
        let mut bytes = format!("# dpmc partial {fingerprint}\n").into_bytes();
        for (name, text) in inputs {
            bytes.extend(format!("# source {} {:016x}\n", name.replace(' ', "_"), fingerprint_of(text)).bytes());
        }
        bytes.extend(kept);
        write_atomic(&path, &bytes)?;
        let file = std::fs::OpenOptions::new().append(true).open(&path)?;
        Ok((Self { path, file }, value))
    }

    /// Append finished work and flush it to disk.
    pub fn append(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        self.file.write_all(bytes)?;
        self.file.sync_data()
    }

    /// Remove the journal once the final outputs are written.
    pub fn remove(self) -> std::io::Result<()> {
        std::fs::remove_file(&self.path)
    }
}

/// The partial file of a run in progress: a [`Journal`] of `realisations.csv` rows.
pub struct PartialFile {
    pub path: PathBuf,
    journal: Journal,
}

impl PartialFile {
    pub const NAME: &'static str = "realisations.partial.csv";

    /// Open the partial file in `dir`: keep the rows of an earlier run with the same
    /// `fingerprint` (unless `fresh`), rewrite the file with exactly those rows, and return them.
    pub fn open(
        dir: &Path,
        fingerprint: &str,
        inputs: &[(String, String)],
        scenario: &Scenario,
        matrix: &[Realisation],
        fresh: bool,
    ) -> Result<(Self, Vec<(Realisation, Outcome)>), RunError> {
        let (journal, done) = Journal::open(dir, Self::NAME, fingerprint, inputs, fresh, |body| {
            let rows = if body.trim().is_empty() {
                Vec::new()
            } else {
                rows_of_csv(body, matrix)?
            };
            let kept = report::realisations_csv(scenario, &rows)?;
            Ok((rows, kept))
        })?;
        Ok((
            Self {
                path: journal.path.clone(),
                journal,
            },
            done,
        ))
    }

    /// Append finished rows and flush them to disk.
    pub fn append(&mut self, scenario: &Scenario, rows: &[(Realisation, Outcome)]) -> Result<(), RunError> {
        let mut w = csv::WriterBuilder::new().has_headers(false).from_writer(Vec::new());
        for (r, o) in rows {
            w.write_record(report::realisation_record(scenario, r, o))?;
        }
        self.journal.append(&w.into_inner()?)?;
        Ok(())
    }

    /// Remove the partial file once the final outputs are written.
    pub fn remove(self) -> std::io::Result<()> {
        self.journal.remove()
    }
}

/// The body of an interrupted journal with the same fingerprint (its `#` header lines dropped,
/// and a last line cut short by an interruption).
fn read_body(path: &Path, fingerprint: &str, inputs: &[(String, String)]) -> Result<String, RunError> {
    let mut text = std::fs::read_to_string(path).or_refuse(|| format!("cannot read {}", path.display()))?;
    if !text.ends_with('\n') {
        text.truncate(text.rfind('\n').map_or(0, |i| i + 1));
    }
    let first = text.lines().next().unwrap_or("");
    if first.trim() != format!("# dpmc partial {fingerprint}") {
        // Name the inputs whose hash changed, where the file records them.
        let stored: Vec<(&str, &str)> = text
            .lines()
            .take_while(|l| l.starts_with('#'))
            .filter_map(|l| l.strip_prefix("# source ")?.split_once(' '))
            .collect();
        let changed: Vec<String> = inputs
            .iter()
            .filter(|(name, t)| {
                stored
                    .iter()
                    .find(|(n, _)| *n == name.replace(' ', "_"))
                    .is_none_or(|(_, h)| *h != format!("{:016x}", fingerprint_of(t)))
            })
            .map(|(name, _)| name.clone())
            .collect();
        let what = if stored.is_empty() || changed.is_empty() {
            "a different campaign, seed count, shard or dpmc version".to_string()
        } else {
            format!("inputs that have changed since ({})", changed.join(", "))
        };
        refuse!(
            "{} holds partial results of {what}; resuming would mix old and new results. Rerun with --fresh to discard them, or choose another --out",
            path.display()
        );
    }
    let header: usize = text
        .lines()
        .take_while(|l| l.starts_with('#'))
        .map(|l| l.len() + 1)
        .sum();
    Ok(text[header.min(text.len())..].to_string())
}

/// Rows of a realisations table (`realisations.csv` or a partial file; `#` lines skipped) whose
/// index is in `matrix`, parsed back by column name. Rows cut short are skipped.
pub fn rows_of_csv(text: &str, matrix: &[Realisation]) -> Result<Vec<(Realisation, Outcome)>, RunError> {
    let mut rdr = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .flexible(true)
        .from_reader(text.as_bytes());
    let header = rdr.headers()?.clone();
    let stored: Vec<(usize, &crate::outcome::Column)> = header
        .iter()
        .enumerate()
        .filter_map(|(i, h)| crate::outcome::column(h).filter(|c| c.is_stored()).map(|c| (i, c)))
        .collect();
    let mut rows = Vec::new();
    for rec in rdr.records() {
        let Ok(rec) = rec else { continue };
        if rec.len() != header.len() {
            continue;
        }
        let Ok(index) = rec[0].parse::<u64>() else { continue };
        let Some(r) = matrix.get(index as usize) else { continue };
        let mut o = Outcome::default();
        let ok = stored
            .iter()
            .all(|(i, c)| rec[*i].parse::<f64>().map(|v| c.set(&mut o, v)).is_ok());
        if ok {
            rows.push((*r, o));
        }
    }
    Ok(rows)
}

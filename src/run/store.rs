//! The run store: what a run keeps on disk, and how it survives interruption.
//! - `realisations.partial.csv`: a `# dpmc partial <fingerprint>` line, one `# source <name>
//!   <hash>` line per input (campaign, vessel, each data file), the header, then one row per
//!   finished realisation, appended and fsync'd after each batch, each batch closed by a
//!   `# batch <lines> <sha256>` line. A rerun with the same fingerprint resumes from it (a batch
//!   cut short by a kill, without its closing line, is dropped and recomputed); a batch whose
//!   content no longer matches its hash is refused, naming the file and lines; a different
//!   fingerprint is refused, naming the inputs that changed.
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
/// item, appended in batches, each closed by `# batch <lines> <sha256 of the batch>` and
/// fsync'd. Reopened with the same fingerprint it gives back its verified body (a batch cut short
/// by a kill is dropped); an altered batch is refused, naming the file and its lines; another
/// fingerprint is refused, naming the inputs that changed.
pub struct Journal {
    pub path: PathBuf,
    file: std::fs::File,
    /// An exclusive lock on `NAME.lock` beside the journal, held while the journal is open, so a
    /// second process writing the same output refuses at once instead of racing this one.
    _lock: std::fs::File,
}

/// Lock `dir/NAME.lock` for this process (an advisory exclusive lock, released when the file is
/// closed, also by a crash) and write its pid there; refused, naming the folder and the holder's
/// pid, where another process holds it.
fn lock(dir: &Path, name: &str) -> Result<std::fs::File, RunError> {
    use std::io::Write;
    let path = dir.join(format!("{name}.lock"));
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .read(true)
        .write(true)
        .open(&path)
        .or_refuse(|| format!("cannot open the lock {}", path.display()))?;
    match file.try_lock() {
        Ok(()) => {
            // The holder's pid for a second process to name (advisory: the lock is the guard).
            let _ = file.set_len(0).and_then(|_| write!(file, "{}", std::process::id()));
            Ok(file)
        }
        Err(std::fs::TryLockError::WouldBlock) => {
            let holder = std::fs::read_to_string(&path).unwrap_or_default();
            let holder = holder.trim();
            Err(RunError::Refused(format!(
                "another dpmc is writing to {} (process {}, holding {}); wait for it to finish, or give another --out",
                dir.display(),
                if holder.is_empty() { "unknown" } else { holder },
                path.display()
            )))
        }
        Err(std::fs::TryLockError::Error(e)) => Err(RunError::Refused(format!("cannot lock {}: {e}", path.display()))),
    }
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
        let lock = lock(dir, name)?;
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
        bytes.extend(sealed(&kept));
        write_atomic(&path, &bytes)?;
        let file = std::fs::OpenOptions::new().append(true).open(&path)?;
        Ok((
            Self {
                path,
                file,
                _lock: lock,
            },
            value,
        ))
    }

    /// Append finished work (whole lines) as one batch, sealed by its hash, and flush it to disk.
    pub fn append(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        self.file.write_all(&sealed(bytes))?;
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

    /// Write `dest` (`realisations.csv`) from this file: its header, then the rows whose
    /// realisation `keep` accepts, in index order, streamed from disk (a run never holds its
    /// table in memory); returns the seal of what was written.
    pub fn write_sorted(
        &self,
        dest: &Path,
        matrix: &[Realisation],
        keep: &dyn Fn(&Realisation) -> bool,
    ) -> Result<Seal, RunError> {
        use std::io::{BufRead, Read, Seek};
        let file = std::fs::File::open(&self.path)?;
        let mut reader = std::io::BufReader::new(&file);
        let mut header = Vec::new();
        // (index, offset, length) of every row line.
        let mut rows: Vec<(u64, u64, u32)> = Vec::new();
        let (mut offset, mut line) = (0u64, Vec::new());
        loop {
            line.clear();
            let n = reader.read_until(b'\n', &mut line)?;
            if n == 0 {
                break;
            }
            if !line.starts_with(b"#") {
                if header.is_empty() {
                    header = line.clone();
                } else {
                    let field = line.split(|&c| c == b',').next().unwrap_or_default();
                    let index = std::str::from_utf8(field).ok().and_then(|f| f.parse::<u64>().ok());
                    if let Some(r) = index.and_then(|i| matrix.get(i as usize)).filter(|r| keep(r)) {
                        rows.push((r.index, offset, n as u32));
                    }
                }
            }
            offset += n as u64;
        }
        drop(reader);
        rows.sort_unstable_by_key(|r| r.0);
        rows.dedup_by_key(|r| r.0);
        let mut seal = SealBuilder::default();
        crate::io::write_atomic_with(dest, |w| {
            w.write_all(&header)?;
            seal.line(&header);
            let mut buf = Vec::new();
            for &(_, at, len) in &rows {
                buf.resize(len as usize, 0);
                (&file).seek(std::io::SeekFrom::Start(at))?;
                (&file).read_exact(&mut buf)?;
                w.write_all(&buf)?;
                seal.line(&buf);
            }
            Ok(())
        })?;
        Ok(seal.finish(&dest.file_name().unwrap_or_default().to_string_lossy()))
    }

    /// Remove the partial file once the final outputs are written.
    pub fn remove(self) -> std::io::Result<()> {
        self.journal.remove()
    }
}

/// The integrity record of a finished file a shard hands to `merge` (kept in its manifest):
/// the SHA-256 of the whole file and of each block of [`Seal::BLOCK_LINES`] lines after the
/// first (the header), so a check names the lines that changed.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Seal {
    pub file: String,
    /// Lines of the file, its header included.
    pub lines: usize,
    pub sha256: String,
    pub blocks: Vec<String>,
}

impl Seal {
    pub const BLOCK_LINES: usize = 256;

    /// The seal of `bytes`, the content of the file `file` (a name inside the shard's folder).
    pub fn of(file: &str, bytes: &[u8]) -> Self {
        let mut b = SealBuilder::default();
        for line in bytes.split_inclusive(|&c| c == b'\n') {
            b.line(line);
        }
        b.finish(file)
    }

    fn block_hashes(bytes: &[u8]) -> Vec<String> {
        Self::of("", bytes).blocks
    }

    /// Check `bytes`, read from `path`, against the seal: refused, naming the file and the lines
    /// that changed, when they differ.
    pub fn verify(&self, path: &Path, bytes: &[u8]) -> Result<(), RunError> {
        if crate::io::sha256_hex(bytes) == self.sha256 {
            return Ok(());
        }
        let now = Self::block_hashes(bytes);
        let lines = bytes.iter().filter(|&&b| b == b'\n').count();
        let where_ = match (0..now.len().max(self.blocks.len())).find(|&b| now.get(b) != self.blocks.get(b)) {
            _ if lines != self.lines => format!(
                "{lines} lines where the shard wrote {} (rows added or removed); they",
                self.lines
            ),
            Some(b) => format!(
                "lines {}-{}",
                b * Self::BLOCK_LINES + 2,
                (b + 1) * Self::BLOCK_LINES + 1
            ),
            None => "line 1 (the header)".to_string(),
        };
        refuse!(
            "{}: {where_} differ from what the shard wrote (SHA-256 in its manifest.toml): the results were altered or damaged after they were written. Restore the file, or rerun that shard with --fresh, then merge",
            path.display()
        )
    }
}

/// A [`Seal`] built line by line, as a file too large to hold is written.
#[derive(Default)]
pub struct SealBuilder {
    whole: sha2::Sha256,
    block: sha2::Sha256,
    /// Lines fed (the header included) and lines in the open block.
    fed: usize,
    newlines: usize,
    in_block: usize,
    blocks: Vec<String>,
}

impl SealBuilder {
    /// Feed the file's next line (with its `\n`; the last may lack it).
    pub fn line(&mut self, line: &[u8]) {
        use sha2::Digest;
        self.whole.update(line);
        self.newlines += line.iter().filter(|&&c| c == b'\n').count();
        self.fed += 1;
        if self.fed == 1 {
            return;
        }
        self.block.update(line);
        self.in_block += 1;
        if self.in_block == Seal::BLOCK_LINES {
            self.close_block();
        }
    }

    fn close_block(&mut self) {
        use sha2::Digest;
        let done = std::mem::take(&mut self.block).finalize();
        self.blocks.push(done.iter().map(|b| format!("{b:02x}")).collect());
        self.in_block = 0;
    }

    pub fn finish(mut self, file: &str) -> Seal {
        use sha2::Digest;
        if self.in_block > 0 {
            self.close_block();
        }
        Seal {
            file: file.to_string(),
            lines: self.newlines,
            sha256: self.whole.finalize().iter().map(|b| format!("{b:02x}")).collect(),
            blocks: self.blocks,
        }
    }
}

/// The body of an interrupted journal with the same fingerprint (its `#` header lines dropped,
/// and a last line cut short by an interruption).
fn read_body(path: &Path, fingerprint: &str, inputs: &[(String, String)]) -> Result<String, RunError> {
    let mut text = crate::io::read_input(path).or_refuse(|| format!("cannot read {}", path.display()))?;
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
    let header_lines = text.lines().take_while(|l| l.starts_with('#')).count();
    let header: usize = text.lines().take(header_lines).map(|l| l.len() + 1).sum();
    verified_body(path, &text[header.min(text.len())..], header_lines + 1)
}

/// `bytes` (whole lines) followed by the line that seals them: `# batch <lines> <sha256>`.
fn sealed(bytes: &[u8]) -> Vec<u8> {
    if bytes.is_empty() {
        return Vec::new();
    }
    let lines = bytes.iter().filter(|&&b| b == b'\n').count();
    let mut out = bytes.to_vec();
    out.extend(format!("# batch {lines} {}\n", crate::io::sha256_hex(bytes)).bytes());
    out
}

/// The batches of a journal's body (its first line is line `first_line` of the file), each
/// checked against its seal; the lines after the last seal (a batch cut short by a kill) are
/// dropped. A batch that does not match its seal is refused, naming the file and its lines.
fn verified_body(path: &Path, body: &str, first_line: usize) -> Result<String, RunError> {
    let mut out = String::with_capacity(body.len());
    let (mut start, mut line_no, mut batch_first) = (0usize, first_line, first_line);
    let mut pos = 0usize;
    for line in body.split_inclusive('\n') {
        let end = pos + line.len();
        if let Some(seal) = line.strip_prefix("# batch ") {
            let batch = &body[start..pos];
            let mut parts = seal.split_whitespace();
            let lines: Option<usize> = parts.next().and_then(|n| n.parse().ok());
            let hash = parts.next().unwrap_or("");
            let count = batch.matches('\n').count();
            if lines != Some(count) || hash != crate::io::sha256_hex(batch.as_bytes()) {
                refuse!(
                    "{}: lines {batch_first}-{} do not match the hash recorded after them on line {line_no}: the finished results were altered since they were written. Restore the file, or rerun with --fresh to recompute everything",
                    path.display(),
                    line_no.saturating_sub(1).max(batch_first)
                );
            }
            out.push_str(batch);
            start = end;
            batch_first = line_no + 1;
        }
        pos = end;
        line_no += 1;
    }
    Ok(out)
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A second writer of the same journal is refused while the first holds it (two runs into
    /// one --out), naming the holder's pid, and may open it once the first is closed.
    #[test]
    fn a_second_writer_of_a_journal_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let parse = |_: &str| Ok(((), Vec::new()));
        let (first, ()) = Journal::open(dir.path(), "x.partial", "fp", &[], false, parse).unwrap();
        let second = Journal::open(dir.path(), "x.partial", "fp", &[], false, parse);
        let err = second.err().expect("refused while the first is open").to_string();
        assert!(err.contains("another dpmc is writing to"), "{err}");
        assert!(
            err.contains(&format!("process {}", std::process::id())),
            "the holder not named: {err}"
        );
        drop(first);
        assert!(Journal::open(dir.path(), "x.partial", "fp", &[], false, parse).is_ok());
    }
}

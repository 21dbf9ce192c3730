//! Small I/O helpers shared by the input layer and the run store: a stable content hash of
//! inputs, and atomic file writes (a crash never leaves a half-written output).

use std::path::{Path, PathBuf};

/// A file that could not be written (the OS error said once, in the message).
#[derive(Debug, thiserror::Error)]
#[error("cannot write {}: {cause}", .path.display())]
pub struct WriteError {
    pub path: PathBuf,
    pub cause: std::io::Error,
}

/// A file that could not be read.
#[derive(Debug, thiserror::Error)]
#[error("cannot read {}: {cause}", .path.display())]
pub struct ReadError {
    pub path: PathBuf,
    pub cause: std::io::Error,
}

/// The largest input file dpmc reads (bytes): far above any campaign, vessel, measured table
/// or WAMIT database (the stand-in FPSO's largest file is under 2 MB), far below a mistake
/// such as `/dev/zero` or a log named by accident.
pub const MAX_INPUT_BYTES: u64 = 512 << 20;

/// Read an input file's bytes: only a regular file (a FIFO, device or folder is refused before
/// it is opened, so nothing hangs), at most [`MAX_INPUT_BYTES`]. The error says why, for the
/// caller to put beside the file's name.
pub fn read_input_bytes(path: &Path) -> std::io::Result<Vec<u8>> {
    use std::io::Read;
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        let what = if meta.is_dir() {
            "a folder"
        } else {
            "not a regular file (a pipe, device or socket)"
        };
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("{what}; name a regular file"),
        ));
    }
    let too_big = || {
        std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!(
                "larger than dpmc's input limit of {} MiB; is this the right file?",
                MAX_INPUT_BYTES >> 20
            ),
        )
    };
    if meta.len() > MAX_INPUT_BYTES {
        return Err(too_big());
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    std::fs::File::open(path)?
        .take(MAX_INPUT_BYTES + 1)
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        return Err(too_big());
    }
    Ok(bytes)
}

/// Read an input file's text (see [`read_input_bytes`]).
pub fn read_input(path: &Path) -> std::io::Result<String> {
    String::from_utf8(read_input_bytes(path)?)
        .map_err(|_| std::io::Error::new(std::io::ErrorKind::InvalidData, "not UTF-8 text"))
}

/// Read a file to text (an input, see [`read_input`]), naming it when that fails.
pub fn read_text(path: &Path) -> Result<String, ReadError> {
    read_input(path).map_err(|cause| ReadError {
        path: path.to_path_buf(),
        cause,
    })
}

/// Create a folder (and its parents), naming it when that fails.
pub fn create_dir(path: &Path) -> Result<(), WriteError> {
    std::fs::create_dir_all(path).map_err(|cause| WriteError {
        path: path.to_path_buf(),
        cause,
    })
}

/// FNV-1a 64-bit: a stable fingerprint of what the results depend on.
pub fn fingerprint(parts: &[&[u8]]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in parts {
        for b in p.iter().chain(&[0xff]) {
            h ^= *b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

/// SHA-256 of `bytes`, lower-case hex: the integrity hash of finished results (journal
/// batches, shard outputs).
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// Write a file atomically and never through an existing path: to a temporary file created new
/// beside it (`O_EXCL`, so a planted file or symlink of that name is never followed), fsync, then
/// renamed over `path` (a symlink at `path` is replaced, not written through).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// [`write_atomic`] of what `fill` writes (buffered), for a file too large to build in memory.
pub fn write_atomic_with(
    path: &Path,
    fill: impl FnOnce(&mut dyn std::io::Write) -> std::io::Result<()>,
) -> Result<(), WriteError> {
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let write = || -> std::io::Result<()> {
        let mut attempt = 0;
        let (tmp, f) = loop {
            let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            let tmp = path.with_file_name(format!(".{name}.{}.{n}.tmp", std::process::id()));
            match std::fs::OpenOptions::new().write(true).create_new(true).open(&tmp) {
                Ok(f) => break (tmp, f),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && attempt < 16 => attempt += 1,
                Err(e) => return Err(e),
            }
        };
        let mut w = std::io::BufWriter::new(f);
        let done = fill(&mut w)
            .and_then(|_| w.into_inner().map_err(|e| e.into_error()))
            .and_then(|f| f.sync_all())
            .and_then(|_| std::fs::rename(&tmp, path));
        if done.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        done
    };
    write().map_err(|cause| WriteError {
        path: path.to_path_buf(),
        cause,
    })
}

/// Create the folder `dir` that dpmc names inside an output folder (`plots/`, `shard-1-of-4/`),
/// and its parents: refused when it is a symlink (or anything but a folder), so outputs cannot be
/// redirected outside `--out`. The `--out` folder itself is the user's and may be a link.
pub fn create_output_subdir(dir: &Path) -> Result<(), WriteError> {
    check_output_subdir(dir)?;
    create_dir(dir)
}

/// The check of [`create_output_subdir`] alone, for work to make before it simulates anything:
/// `dir` is absent or a real folder.
pub fn check_output_subdir(dir: &Path) -> Result<(), WriteError> {
    let refuse = |why: &str| WriteError {
        path: dir.to_path_buf(),
        cause: std::io::Error::other(format!(
            "{why}; dpmc writes only into folders it creates inside --out: remove it, or choose another --out"
        )),
    };
    match std::fs::symlink_metadata(dir) {
        Ok(m) if m.file_type().is_symlink() => Err(refuse("it is a symbolic link")),
        Ok(m) if !m.is_dir() => Err(refuse("it exists and is not a folder")),
        _ => Ok(()),
    }
}

/// The fingerprint of one input's text.
pub fn fingerprint_of(text: &str) -> u64 {
    fingerprint(&[text.as_bytes()])
}

/// The inputs a run's results depend on, beyond the scenario: named source texts (campaign
/// file, vessel file, one line per data file with its content hash) that go into the
/// fingerprint and the manifest.
#[derive(Clone, Debug)]
pub struct Sources {
    pub origin: String,
    pub texts: Vec<(String, String)>,
}

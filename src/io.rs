//! Small I/O helpers shared by the input layer and the run store: a stable content hash of
//! inputs, and atomic file writes (a crash never leaves a half-written output).

use std::io::Write;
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

/// Read a file to text, naming it when that fails.
pub fn read_text(path: &Path) -> Result<String, ReadError> {
    std::fs::read_to_string(path).map_err(|cause| ReadError {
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

/// Write a file atomically: to `<path>.tmp`, fsync, then rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    let tmp = path.with_extension("tmp");
    let write = || -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    };
    write().map_err(|cause| WriteError {
        path: path.to_path_buf(),
        cause,
    })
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

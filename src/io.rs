//! Small I/O helpers shared by the input layer and the run store: a stable content hash of
//! inputs, and atomic file writes (a crash never leaves a half-written output).

use std::io::Write;
use std::path::Path;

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

/// Write a file atomically: to `<path>.tmp`, then rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = path.with_extension("tmp");
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(tmp, path)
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

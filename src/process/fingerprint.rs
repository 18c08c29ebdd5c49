//! Input fingerprints for the run manifest: which bytes a result came from, at a cost chosen by
//! `--checksum`.
//!
//! - `quick` (default): size + modification time + BLAKE3 of the first and last MiB (the LAS
//!   header, VLRs and point tail, or the PLY header). Reads at most 2 MiB per file, so it costs
//!   nothing next to the run; it notices a replaced, truncated, regrown or re-exported file, but
//!   not a same-size edit in the middle that also kept the modification time.
//! - `blake3`: BLAKE3 of the whole file, memory-mapped and hashed on all cores (rayon).
//! - `full`: the whole-file BLAKE3 and the whole-file SHA-256 (the `sha256` key older manifests
//!   always had; SHA-256 runs on one core at about 0.7 GB/s here).
//!
//! Every entry carries `fingerprint`, a string that is equal for two runs exactly when their
//! inputs match under the mode used (`merge` compares it between parts).

use orchard_core::{Error, Result};
use orchard_io::checksum::sha256_file;
use serde::{Deserialize, Serialize};
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// How much of an input file the manifest's fingerprint covers (`--checksum`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChecksumMode {
    /// Size + modification time + BLAKE3 of the first and last MiB.
    #[default]
    Quick,
    /// BLAKE3 of the whole file, multi-threaded.
    Blake3,
    /// BLAKE3 and SHA-256 of the whole file.
    Full,
}

impl ChecksumMode {
    /// Parses `quick`, `blake3` or `full`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "quick" => Ok(ChecksumMode::Quick),
            "blake3" => Ok(ChecksumMode::Blake3),
            "full" => Ok(ChecksumMode::Full),
            other => Err(Error::param(
                "checksum",
                format!("`{other}` is not a checksum mode (quick, blake3, full)"),
            )),
        }
    }

    /// The mode's name as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            ChecksumMode::Quick => "quick",
            ChecksumMode::Blake3 => "blake3",
            ChecksumMode::Full => "full",
        }
    }

    /// What the fingerprint covers, in words (for the manifest).
    pub fn description(self) -> &'static str {
        match self {
            ChecksumMode::Quick => {
                "size + modification time + BLAKE3 of the first and last MiB of each file"
            }
            ChecksumMode::Blake3 => "BLAKE3 of each whole file",
            ChecksumMode::Full => "BLAKE3 and SHA-256 of each whole file",
        }
    }
}

/// Bytes hashed at each end of a file in `quick` mode.
pub const QUICK_SAMPLE: u64 = 1 << 20;

/// One input of a run, for the manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputFile {
    /// Path as given.
    pub path: PathBuf,
    /// File name.
    pub name: String,
    /// Size, bytes.
    pub bytes: u64,
    /// SHA-256 of the whole file, lower-case hex (`--checksum full` only, else null).
    pub sha256: Option<String>,
    /// The checksum mode this entry was made with.
    pub checksum: ChecksumMode,
    /// Modification time, nanoseconds since the Unix epoch (null where the file system has none).
    pub modified_unix_ns: Option<u128>,
    /// BLAKE3 of the first and last [`QUICK_SAMPLE`] bytes (the whole file when smaller), hex.
    pub ends_blake3: String,
    /// BLAKE3 of the whole file, hex (`blake3` and `full` modes, else null).
    pub blake3: Option<String>,
    /// `MODE:HEX`: equal for two runs exactly when their inputs match under the mode.
    pub fingerprint: String,
}

impl InputFile {
    /// Compares the content identity of two entries (not the path): same mode and fingerprint.
    pub fn same_content(&self, other: &InputFile) -> bool {
        self.checksum == other.checksum && self.fingerprint == other.fingerprint
    }
}

/// BLAKE3 of the first and last `QUICK_SAMPLE` bytes (each byte once when they overlap).
fn ends_hash(f: &mut std::fs::File, len: u64, path: &Path) -> Result<String> {
    let io = |e| Error::io(path, e);
    let mut h = blake3::Hasher::new();
    let head = len.min(QUICK_SAMPLE);
    let mut buf = vec![0u8; head as usize];
    f.seek(SeekFrom::Start(0)).map_err(io)?;
    f.read_exact(&mut buf).map_err(io)?;
    h.update(&buf);
    let tail_start = len.saturating_sub(QUICK_SAMPLE).max(head);
    if tail_start < len {
        let mut tail = vec![0u8; (len - tail_start) as usize];
        f.seek(SeekFrom::Start(tail_start)).map_err(io)?;
        f.read_exact(&mut tail).map_err(io)?;
        h.update(&tail);
    }
    Ok(h.finalize().to_hex().to_string())
}

/// Describes one input file under `mode` (see the module docs for what each mode reads).
pub fn describe_input(path: &Path, mode: ChecksumMode) -> Result<InputFile> {
    let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let meta = f.metadata().map_err(|e| Error::io(path, e))?;
    let bytes = meta.len();
    let modified_unix_ns = meta
        .modified()
        .ok()
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map(|d| d.as_nanos());
    let ends_blake3 = ends_hash(&mut f, bytes, path)?;
    let blake3 = match mode {
        ChecksumMode::Quick => None,
        ChecksumMode::Blake3 | ChecksumMode::Full => {
            let mut h = blake3::Hasher::new();
            h.update_mmap_rayon(path).map_err(|e| Error::io(path, e))?;
            Some(h.finalize().to_hex().to_string())
        }
    };
    let sha256 = match mode {
        ChecksumMode::Full => Some(sha256_file(path)?),
        _ => None,
    };
    let fingerprint = match (&blake3, modified_unix_ns) {
        (Some(b), _) => format!("blake3:{b}"),
        (None, mtime) => {
            let mut h = blake3::Hasher::new();
            h.update(&bytes.to_le_bytes());
            h.update(&mtime.unwrap_or(0).to_le_bytes());
            h.update(ends_blake3.as_bytes());
            format!("quick:{}", h.finalize().to_hex())
        }
    };
    Ok(InputFile {
        path: path.to_path_buf(),
        name: path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        bytes,
        sha256,
        checksum: mode,
        modified_unix_ns,
        ends_blake3,
        blake3,
        fingerprint,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file_with(bytes: &[u8]) -> tempfile::NamedTempFile {
        use std::io::Write;
        let mut f = tempfile::NamedTempFile::new().unwrap();
        f.write_all(bytes).unwrap();
        f.flush().unwrap();
        f
    }

    #[test]
    fn full_mode_gives_the_known_sha256_and_blake3() {
        let f = file_with(b"abc");
        let d = describe_input(f.path(), ChecksumMode::Full).unwrap();
        assert_eq!(
            d.sha256.as_deref(),
            Some("ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad")
        );
        assert_eq!(
            d.blake3.as_deref(),
            Some("6437b3ac38465133ffb63b75273a8db548c558465d79db03fd359c6cd5bd9d85")
        );
        assert_eq!(d.bytes, 3);
        assert_eq!(d.fingerprint, format!("blake3:{}", d.blake3.unwrap()));
    }

    #[test]
    fn quick_mode_sees_the_ends_but_reads_no_more() {
        // 3 MiB: a change in the middle MiB is outside the sample, a change at the end is not.
        let n = 3 * QUICK_SAMPLE as usize;
        let a: Vec<u8> = (0..n).map(|i| (i % 251) as u8).collect();
        let fa = file_with(&a);
        let qa = describe_input(fa.path(), ChecksumMode::Quick).unwrap();
        assert!(qa.sha256.is_none() && qa.blake3.is_none());
        assert!(qa.fingerprint.starts_with("quick:"));
        let mut tail = a.clone();
        tail[n - 1] ^= 1;
        let ft = file_with(&tail);
        let qt = describe_input(ft.path(), ChecksumMode::Quick).unwrap();
        assert_ne!(qa.ends_blake3, qt.ends_blake3);
        let mut mid = a.clone();
        mid[n / 2] ^= 1;
        let fm = file_with(&mid);
        let qm = describe_input(fm.path(), ChecksumMode::Quick).unwrap();
        assert_eq!(qa.ends_blake3, qm.ends_blake3);
        // The whole-file hash sees the middle.
        let ba = describe_input(fa.path(), ChecksumMode::Blake3).unwrap();
        let bm = describe_input(fm.path(), ChecksumMode::Blake3).unwrap();
        assert!(!ba.same_content(&bm));
        assert!(ba.same_content(&describe_input(fa.path(), ChecksumMode::Blake3).unwrap()));
    }

    #[test]
    fn small_files_are_hashed_once_and_modes_parse() {
        let f = file_with(b"");
        let d = describe_input(f.path(), ChecksumMode::Quick).unwrap();
        assert_eq!(d.ends_blake3, blake3::hash(b"").to_hex().to_string());
        assert_eq!(ChecksumMode::parse("full").unwrap(), ChecksumMode::Full);
        assert!(ChecksumMode::parse("md5").is_err());
    }
}

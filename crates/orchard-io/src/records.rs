//! Fixed-size point records of an uncompressed file (LAS, binary PLY), read by position.
//!
//! Where every point is a record of the same length at a known place in the file, a reader
//! needs no shared stream: every thread maps (or reads) its own range of records and decodes
//! it at once. [`RecordFile`] is that file; [`PointRecords`] adds how one record gives x, y, z
//! and colour, so a one-pass parallel stage (clip, ground) is written once for both formats.

use orchard_core::{Error, Result};
use std::path::{Path, PathBuf};

/// An open file whose points are `count` records of `record_len` bytes from `data_offset`.
pub struct RecordFile {
    path: PathBuf,
    file: std::fs::File,
    data_offset: u64,
    record_len: usize,
    count: u64,
}

impl RecordFile {
    /// Opens `path` for records at `data_offset` (bytes), `record_len` bytes each (≥ 1),
    /// `count` of them. Whether the file holds them all is checked on every read.
    pub fn open(path: &Path, data_offset: u64, record_len: usize, count: u64) -> Result<Self> {
        let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        Ok(RecordFile {
            path: path.to_path_buf(),
            file,
            data_offset,
            record_len: record_len.max(1),
            count,
        })
    }

    /// Number of point records.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Bytes per record.
    pub fn record_len(&self) -> usize {
        self.record_len
    }

    /// Byte offset of the first record in the file.
    pub fn data_offset(&self) -> u64 {
        self.data_offset
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Size of the file now, bytes.
    pub fn file_len(&self) -> Result<u64> {
        Ok(self
            .file
            .metadata()
            .map_err(|e| Error::io(&self.path, e))?
            .len())
    }

    /// Calls `f` with the raw bytes of records `first .. first + n`. The range is mapped from
    /// the file (read-only, populated at once, unmapped when `f` returns, so memory stays
    /// bounded by the ranges in use): the kernel's copy into a read buffer, about a third of
    /// the system time of a clip, is saved. Falls back to [`RecordFile::read`] into `buf`
    /// when the file cannot be mapped.
    ///
    /// The file's length is checked before every map, so a file cut short since it was opened
    /// gives an error. A file truncated by another program in the instant between that check
    /// and the end of `f` would end the process with SIGBUS, the usual risk of memory maps.
    pub fn with_slice<T>(
        &self,
        first: u64,
        n: usize,
        buf: &mut Vec<u8>,
        f: impl FnOnce(&[u8]) -> T,
    ) -> Result<T> {
        self.check_range(first, n)?;
        let at = self.data_offset + first * self.record_len as u64;
        let len = n * self.record_len;
        let size = self.file_len()?;
        if at + len as u64 > size {
            return Err(Error::bad_input(
                &self.path,
                format!("the file was cut short while being read ({size} bytes left)"),
            ));
        }
        if len == 0 {
            return Ok(f(&[]));
        }
        let map = crate::os::map_read_only(&self.file, at, len);
        match map {
            Ok(m) => Ok(f(&m)),
            Err(_) => {
                self.read(first, n, buf)?;
                Ok(f(buf))
            }
        }
    }

    /// Reads records `first .. first + n` into `buf` (resized to `n × record_len()` bytes).
    pub fn read(&self, first: u64, n: usize, buf: &mut Vec<u8>) -> Result<()> {
        self.check_range(first, n)?;
        buf.resize(n * self.record_len, 0);
        let at = self.data_offset + first * self.record_len as u64;
        read_exact_at(&self.file, buf, at).map_err(|e| Error::io(&self.path, e))
    }

    fn check_range(&self, first: u64, n: usize) -> Result<()> {
        if first + n as u64 > self.count {
            return Err(Error::bad_input(
                &self.path,
                format!(
                    "records {first}..{} past the end ({})",
                    first + n as u64,
                    self.count
                ),
            ));
        }
        Ok(())
    }
}

pub use crate::os::prefetch;

/// Bytes ahead of the current record that [`prefetch`] asks for.
pub const PREFETCH_AHEAD: usize = 2048;

/// Point records of one format: where they are, and how one record gives its point.
pub trait PointRecords: Sync {
    /// The file and the records' place in it.
    fn file(&self) -> &RecordFile;

    /// World coordinates of one record (cloud units: metres or CRS units).
    fn xyz(&self, rec: &[u8]) -> [f64; 3];

    /// Raw colour of one record, as the chunk reader gives it (`[0; 3]` without colour).
    fn rgb(&self, rec: &[u8]) -> [u16; 3];

    /// Number of point records.
    fn count(&self) -> u64 {
        self.file().count()
    }

    /// Bytes per record.
    fn record_len(&self) -> usize {
        self.file().record_len()
    }

    /// Byte offset of the first record.
    fn data_offset(&self) -> u64 {
        self.file().data_offset()
    }

    /// [`RecordFile::with_slice`].
    fn with_slice<T>(
        &self,
        first: u64,
        n: usize,
        buf: &mut Vec<u8>,
        f: impl FnOnce(&[u8]) -> T,
    ) -> Result<T> {
        self.file().with_slice(first, n, buf, f)
    }

    /// [`RecordFile::read`].
    fn read(&self, first: u64, n: usize, buf: &mut Vec<u8>) -> Result<()> {
        self.file().read(first, n, buf)
    }

    /// The largest absolute value of x, y or z among the first `n` records (0 for none), and
    /// which axis (0, 1, 2) it is on: what the coordinates' precision is judged by.
    fn max_abs_coordinate(&self, n: u64) -> Result<(f64, usize)> {
        let n = n.min(self.count()) as usize;
        let len = self.record_len();
        let mut buf = Vec::new();
        self.with_slice(0, n, &mut buf, |b| {
            b.chunks_exact(len)
                .flat_map(|r| self.xyz(r).into_iter().enumerate())
                .map(|(axis, v)| (v.abs(), axis))
                .filter(|(v, _)| v.is_finite())
                .fold((0.0, 0), |a, b| if b.0 > a.0 { b } else { a })
        })
    }

    /// The largest raw colour channel value among the first `n` records (0 without colour),
    /// read by position on all cores: what the colour depth is found from.
    fn max_colour(&self, n: u64) -> Result<u16> {
        use rayon::prelude::*;
        const SLICE: u64 = 1 << 16;
        let n = n.min(self.count());
        let len = self.record_len();
        (0..n.div_ceil(SLICE))
            .into_par_iter()
            .map_init(Vec::new, |buf, s| -> Result<u16> {
                let first = s * SLICE;
                let m = SLICE.min(n - first) as usize;
                self.with_slice(first, m, buf, |b| {
                    b.chunks_exact(len)
                        .map(|r| self.rgb(r).into_iter().max().unwrap_or(0))
                        .max()
                        .unwrap_or(0)
                })
            })
            .try_reduce(|| 0, |a, b| Ok(a.max(b)))
    }
}

#[cfg(unix)]
fn read_exact_at(file: &std::fs::File, buf: &mut [u8], at: u64) -> std::io::Result<()> {
    use std::os::unix::fs::FileExt;
    file.read_exact_at(buf, at)
}

#[cfg(windows)]
fn read_exact_at(file: &std::fs::File, mut buf: &mut [u8], mut at: u64) -> std::io::Result<()> {
    use std::os::windows::fs::FileExt;
    while !buf.is_empty() {
        match file.seek_read(buf, at) {
            Ok(0) => return Err(std::io::ErrorKind::UnexpectedEof.into()),
            Ok(n) => {
                buf = &mut buf[n..];
                at += n as u64;
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

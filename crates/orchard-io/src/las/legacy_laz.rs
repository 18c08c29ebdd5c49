//! Opening LAS/LAZ files with the las crate, including LAZ written by the legacy point-wise
//! LASzip compressor (LASzip 1.x: one arithmetic-coded stream, no chunks, no chunk table).
//!
//! The laz crate decodes chunked LAZ on all cores, but its parallel decoder refuses point-wise
//! files; its sequential decoder reads them. Some LASzip 1.x writers also stored a chunk size
//! of 0 in the laszip VLR, which the laz crate takes for "variable-size chunks" and then panics
//! for want of a chunk table, although a point-wise stream has no chunks at all: for those
//! files the field is read as a fixed size, which the point-wise decoder ignores.

use crate::laz_count::{laszip_vlr_at, LazLayout};
use las::Reader;
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::Path;

/// The laz crate's compressor code of the legacy point-wise coder.
const POINT_WISE: u16 = 1;

/// Offset of the chunk size (u32) within the laszip VLR's data, bytes: after the compressor
/// (u16), coder (u16), version major and minor (u8 each), revision (u16) and options (u32).
const CHUNK_SIZE_AT: u64 = 12;

/// The chunk size the laz crate reads as "variable" (0 is mapped to it).
const VARIABLE: u32 = u32::MAX;

/// Any fixed chunk size: the point-wise decoder never uses it.
const FIXED: u32 = 50_000;

/// Opens `path` with the las crate: chunked LAZ is decoded on all cores, point-wise LAZ by the
/// sequential decoder. Call it inside the caller's panic guard, or after
/// [`super::LasSource::open`] has checked the file: the decoders can panic on corrupt data.
pub fn open_reader(path: &Path) -> las::Result<Reader> {
    match Reader::from_path(path) {
        Err(las::Error::LasZipError(laz::LasZipError::UnsupportedCompressorType(
            laz::laszip::CompressorType::PointWise,
        ))) => open_point_wise(path),
        r => r,
    }
}

/// Opens a point-wise LAZ file with the sequential decoder, its VLR's chunk size read as fixed.
fn open_point_wise(path: &Path) -> las::Result<Reader> {
    let sequential = las::ReaderOptions::default().with_laz_parallelism(las::LazParallelism::No);
    let patch = chunk_size_patch(path)?;
    let file = BufReader::new(File::open(path)?);
    Reader::with_options(Patched::new(file, patch), sequential)
}

/// Where the laszip VLR's chunk size lies and the bytes to read there instead, when the file is
/// point-wise LAZ with a "variable" (0 or u32::MAX) chunk size; `None` otherwise.
fn chunk_size_patch(path: &Path) -> las::Result<Option<(u64, [u8; 4])>> {
    // a header the shared check cannot read is left to the las crate, which names the problem
    let Ok((h, _)) = super::read_raw_header(path) else {
        return Ok(None);
    };
    let layout = LazLayout {
        header_size: h.header_size as u64,
        n_vlrs: h.n_vlrs,
        data_offset: h.offset_to_points as u64,
        declared: h.n_points,
    };
    let mut f = File::open(path)?;
    let Some((at, data)) = laszip_vlr_at(&mut f, &layout) else {
        return Ok(None);
    };
    let Some(field) = data.get(CHUNK_SIZE_AT as usize..CHUNK_SIZE_AT as usize + 4) else {
        return Ok(None);
    };
    let compressor = u16::from_le_bytes([data[0], data[1]]);
    let size = u32::from_le_bytes([field[0], field[1], field[2], field[3]]);
    Ok(
        (compressor == POINT_WISE && (size == 0 || size == VARIABLE))
            .then(|| (at + CHUNK_SIZE_AT, FIXED.to_le_bytes())),
    )
}

/// A reader that returns the file's bytes with at most one short run replaced.
struct Patched<R> {
    inner: R,
    /// The inner reader's position, bytes from the start.
    pos: u64,
    /// Where the replacement starts and its bytes.
    patch: Option<(u64, [u8; 4])>,
}

impl<R: Read + Seek> Patched<R> {
    fn new(inner: R, patch: Option<(u64, [u8; 4])>) -> Self {
        Patched {
            inner,
            pos: 0,
            patch,
        }
    }
}

impl<R: Read + Seek> Read for Patched<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        if let Some((at, bytes)) = self.patch {
            for (k, b) in bytes.iter().enumerate() {
                let p = at + k as u64;
                if p >= self.pos && p < self.pos + n as u64 {
                    buf[(p - self.pos) as usize] = *b;
                }
            }
        }
        self.pos += n as u64;
        Ok(n)
    }
}

impl<R: Read + Seek> Seek for Patched<R> {
    fn seek(&mut self, to: SeekFrom) -> std::io::Result<u64> {
        self.pos = self.inner.seek(to)?;
        Ok(self.pos)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    #[test]
    fn the_patched_bytes_replace_the_files_wherever_a_read_starts_and_ends() {
        let data: Vec<u8> = (0..64u8).collect();
        let patch = Some((10, [200, 201, 202, 203]));
        for step in 1..=9 {
            let mut r = Patched::new(Cursor::new(data.clone()), patch);
            let mut out = Vec::new();
            let mut buf = vec![0u8; step];
            loop {
                let n = r.read(&mut buf).unwrap();
                if n == 0 {
                    break;
                }
                out.extend_from_slice(&buf[..n]);
            }
            let mut want = data.clone();
            want[10..14].copy_from_slice(&[200, 201, 202, 203]);
            assert_eq!(out, want, "reads of {step} bytes");
        }
        let mut r = Patched::new(Cursor::new(data.clone()), patch);
        r.seek(SeekFrom::Start(12)).unwrap();
        let mut two = [0u8; 4];
        r.read_exact(&mut two).unwrap();
        assert_eq!(two, [202, 203, 14, 15]);
    }
}

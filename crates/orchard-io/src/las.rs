//! LAS 1.0–1.4 and LAZ/COPC clouds, streamed in chunks with the las crate's columnar
//! `PointData` API (`fill_points` + `x()`/`rgb()`), which is 4–5× faster than decoding one
//! `las::Point` at a time.
//!
//! Before the las crate sees a file, its header is checked against the file's size: a VLR
//! count or point count that cannot fit (hostile or truncated files) is an error naming the file,
//! never an attempt to allocate gigabytes. The LAZ decompressor panics on some corrupt files;
//! every call into it is contained and turned into an error.

mod laz_chunks;
mod legacy_laz;

pub use legacy_laz::open_reader;

use crate::records::{PointRecords, RecordFile};
use las::{PointData, PointDataBuilder, Reader};
use orchard_core::cloud::{Bounds, CloudFormat, CloudInfo, ColourDepth, PointChunk};
use orchard_core::crs::{self, Crs};
use orchard_core::{Error, Result};
use std::io::{Read, Seek, SeekFrom};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

/// Sizes of the standard point records by format 0–10, bytes.
const RECORD_LEN: [u16; 11] = [20, 28, 26, 34, 57, 63, 30, 36, 38, 59, 67];

/// What the fixed part of a LAS header says, read without the las crate.
#[derive(Debug, Clone, Copy)]
struct RawHeader {
    version: (u8, u8),
    header_size: u16,
    offset_to_points: u32,
    n_vlrs: u32,
    format: u8,
    compressed: bool,
    record_len: u16,
    n_points: u64,
    /// The point data format byte as stored (compression bits included).
    format_byte: u8,
    /// The legacy 32-bit point count and, from LAS 1.4, the 64-bit one.
    legacy_points: u32,
    big_points: Option<u64>,
    /// Scale and offset per axis.
    scale: [f64; 3],
    offset: [f64; 3],
    /// From LAS 1.4: the start of the first extended VLR and their number.
    evlrs: Option<(u64, u32)>,
}

fn read_raw_header(path: &Path) -> Result<(RawHeader, u64)> {
    let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let file_len = f.metadata().map_err(|e| Error::io(path, e))?.len();
    let mut buf = vec![0u8; 375];
    let mut got = 0;
    while got < buf.len() {
        match f.read(&mut buf[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) => return Err(Error::io(path, e)),
        }
    }
    if got < 227 || &buf[0..4] != b"LASF" {
        return Err(Error::bad_input(
            path,
            "not a LAS/LAZ file (no LASF signature or header shorter than 227 bytes)",
        ));
    }
    let u16_at = |o: usize| u16::from_le_bytes([buf[o], buf[o + 1]]);
    let u32_at = |o: usize| u32::from_le_bytes([buf[o], buf[o + 1], buf[o + 2], buf[o + 3]]);
    let version = (buf[24], buf[25]);
    let header_size = u16_at(94);
    let format_byte = buf[104];
    let f64_at = |o: usize| f64::from_le_bytes(buf[o..o + 8].try_into().unwrap_or([0; 8]));
    let legacy_points = u32_at(107);
    let mut n_points = legacy_points as u64;
    let mut big_points = None;
    let u64_at = |o: usize| u64::from_le_bytes(buf[o..o + 8].try_into().unwrap_or([0; 8]));
    let evlrs = (version >= (1, 4) && got >= 247).then(|| (u64_at(235), u32_at(243)));
    if version >= (1, 4) && got >= 255 && header_size >= 375 {
        let big = u64_at(247);
        big_points = Some(big);
        if big > 0 {
            n_points = big;
        }
    }
    Ok((
        RawHeader {
            version,
            header_size,
            offset_to_points: u32_at(96),
            n_vlrs: u32_at(100),
            format: format_byte & 0x3f,
            compressed: format_byte & 0xc0 != 0,
            record_len: u16_at(105),
            n_points,
            format_byte,
            legacy_points,
            big_points,
            scale: [f64_at(131), f64_at(139), f64_at(147)],
            offset: [f64_at(155), f64_at(163), f64_at(171)],
            evlrs,
        },
        file_len,
    ))
}

/// The point count a LAS/LAZ header declares, read without decoding any point (for progress
/// bars); `None` when the file is not LAS.
pub fn header_point_count(path: &Path) -> Option<u64> {
    read_raw_header(path).ok().map(|(h, _)| h.n_points)
}

/// Checks the header's numbers against the file size before anything allocates by them.
/// Returns the number of complete point records after the header's count (uncompressed files;
/// 0 for LAZ, whose record count only the decompressor knows).
fn validate(path: &Path, h: &RawHeader, file_len: u64) -> Result<u64> {
    if h.version.0 != 1 || h.version.1 > 4 {
        return Err(Error::bad_input(
            path,
            format!("unsupported LAS version {}.{}", h.version.0, h.version.1),
        ));
    }
    // The las crate reads the whole header of the version before it looks for VLRs, whatever
    // the header size says; a smaller size would make it and our own checks (which start at
    // the header size) look at different bytes.
    let full = match h.version.1 {
        0..=2 => 227,
        3 => 235,
        _ => 375,
    };
    if h.header_size < full {
        return Err(Error::bad_input(
            path,
            format!(
                "header size {} is smaller than the {full} bytes of a LAS {}.{} header: corrupt header",
                h.header_size, h.version.0, h.version.1
            ),
        ));
    }
    if h.format > 10 {
        // Bits 6 and 7 mark LAZ compression; a byte with them set reads as a compressed format.
        let how = if h.compressed {
            format!(
                " (as LAZ: format {} with compression bits 0x{:02x})",
                h.format,
                h.format_byte & 0xc0
            )
        } else {
            String::new()
        };
        return Err(Error::bad_input(
            path,
            format!(
                "unknown point data format {}{how}: LAS defines formats 0 to 10",
                h.format_byte
            ),
        ));
    }
    if h.record_len < RECORD_LEN[h.format as usize] {
        return Err(Error::bad_input(
            path,
            format!(
                "point record length {} is shorter than format {} needs ({})",
                h.record_len, h.format, RECORD_LEN[h.format as usize]
            ),
        ));
    }
    if h.offset_to_points < h.header_size as u32 {
        return Err(Error::bad_input(
            path,
            format!(
                "point data offset {} lies inside the {}-byte header: corrupt header",
                h.offset_to_points, h.header_size
            ),
        ));
    }
    if (h.offset_to_points as u64) > file_len {
        return Err(Error::bad_input(
            path,
            format!(
                "point data offset {} lies outside the file ({} bytes): truncated or corrupt header",
                h.offset_to_points, file_len
            ),
        ));
    }
    let vlr_space = (h.offset_to_points - h.header_size as u32) as u64;
    if h.n_vlrs as u64 * 54 > vlr_space {
        return Err(Error::bad_input(
            path,
            format!(
                "header declares {} VLRs but only {} bytes lie between header and points: corrupt header",
                h.n_vlrs, vlr_space
            ),
        ));
    }
    validate_numbers(path, h)?;
    check_evlrs(path, h, file_len)?;
    if !h.compressed {
        let data = file_len - h.offset_to_points as u64;
        let have = data / h.record_len as u64;
        if have < h.n_points {
            return Err(Error::bad_input(
                path,
                format!(
                    "truncated: header says {} points but the file holds {} complete point records",
                    h.n_points, have
                ),
            ));
        }
        return Ok(have - h.n_points);
    }
    laz_chunks::check(path, h, file_len)?;
    Ok(0)
}

/// Checks that every extended VLR (LAS 1.4) lies inside the file: the `las` crate allocates each
/// one's data by its 64-bit length before reading it.
fn check_evlrs(path: &Path, h: &RawHeader, file_len: u64) -> Result<()> {
    let Some((start, count)) = h.evlrs.filter(|&(_, n)| n > 0) else {
        return Ok(());
    };
    let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut pos = start;
    for k in 0..count {
        let mut head = [0u8; 60];
        let complete = pos.checked_add(60).is_some_and(|end| end <= file_len)
            && f.seek(SeekFrom::Start(pos)).is_ok()
            && f.read_exact(&mut head).is_ok();
        let length = u64::from_le_bytes(head[20..28].try_into().unwrap_or([0; 8]));
        let end = pos.checked_add(60).and_then(|p| p.checked_add(length));
        if !complete || end.is_none_or(|e| e > file_len) {
            return Err(Error::bad_input(
                path,
                format!(
                    "extended VLR {} of {count} (at byte {pos}) does not fit in the file ({file_len} bytes): truncated, or a corrupt EVLR offset, count or length in the header",
                    k + 1
                ),
            ));
        }
        pos = end.unwrap_or(file_len);
    }
    Ok(())
}

/// The warning for `extra` point records beyond the header's count: they are not read, as
/// laspy and PDAL read only the points a header declares (the header may be stale, or the
/// tail may be padding or another tool's data).
fn extra_records_warning(path: &Path, declared: u64, extra: u64) -> Option<String> {
    (extra > 0).then(|| {
        format!(
            "{}: the header declares {declared} points but {extra} more complete point record(s) follow them; only the declared {declared} are read (as laspy and PDAL do); if the header is stale, rewrite it (e.g. las2las or PDAL)",
            path.display()
        )
    })
}

/// The warning for a LAZ file whose chunk table holds more points than its header declares.
fn laz_points_beyond(path: &Path, h: &RawHeader) -> Option<String> {
    if !h.compressed {
        return None;
    }
    let layout = crate::laz_count::LazLayout {
        header_size: h.header_size as u64,
        n_vlrs: h.n_vlrs,
        data_offset: h.offset_to_points as u64,
        declared: h.n_points,
    };
    crate::laz_count::points_beyond_header(path, &layout)
        .map(|b| crate::laz_count::warning(path, h.n_points, b))
}

/// The most bytes of point records one read asks the las crate for.
const MAX_FILL_BYTES: usize = 1 << 28;

/// Coordinates beyond this magnitude (cloud units) keep less than about 0.1 mm in f64.
pub const MAX_COORDINATE: f64 = 1e11;

/// Checks the header's scales, offsets and point counts: a zero or non-finite scale, an
/// offset so large that f64 coordinates lose their precision, and LAS 1.4 legacy and 64-bit
/// counts that disagree are errors (each would give silently wrong points).
fn validate_numbers(path: &Path, h: &RawHeader) -> Result<()> {
    for (axis, (&s, &o)) in ["x", "y", "z"].iter().zip(h.scale.iter().zip(&h.offset)) {
        if !(s.is_finite() && s != 0.0) {
            return Err(Error::bad_input(
                path,
                format!("the header's {axis} scale is {s}: every coordinate would be wrong (corrupt header)"),
            ));
        }
        let reach = o.abs() + s.abs() * i32::MAX as f64;
        if !o.is_finite() || o.abs() > MAX_COORDINATE {
            return Err(Error::bad_input(
                path,
                format!(
                    "the header's {axis} offset is {o:e}: coordinates that large keep only {:.2e} units of precision; shift the cloud to a local origin first (e.g. PDAL filters.transformation)",
                    reach.max(o.abs()) * f64::EPSILON
                ),
            ));
        }
    }
    if let Some(big) = h.big_points {
        if h.legacy_points != 0 && u64::from(h.legacy_points) != big {
            return Err(Error::bad_input(
                path,
                format!(
                    "the header's legacy point count ({}) and its 64-bit count ({big}) disagree (LAS 1.4 requires them equal or the legacy one 0): corrupt header; rewrite it (e.g. las2las or PDAL)",
                    h.legacy_points
                ),
            ));
        }
    }
    Ok(())
}

/// Reads up to `n` points of `reader` (opened on `path`) into `buffer` with the decoder's panics
/// contained and its errors explained as every LAS reader here explains them (a file that ends
/// early, corrupt compressed data); returns how many were read, 0 at the end.
pub fn fill_points(
    path: &Path,
    reader: &mut Reader,
    n: u64,
    buffer: &mut PointData,
) -> Result<u64> {
    contained(path, "cannot read points", || reader.fill_points(n, buffer))
}

/// Runs `f`, turning a panic inside the las/laz crates into an error naming the file.
fn contained<T>(path: &Path, what: &str, f: impl FnOnce() -> las::Result<T>) -> Result<T> {
    let _quiet = crate::QuietPanics::new();
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(
            las::Error::Io(e) | las::Error::LasZipError(laz::LasZipError::IoError(e)),
        )) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
            Err(Error::bad_input(
                path,
                format!("{what}: the file ends early ({e}): truncated, corrupt compressed data, or a count in its header (VLRs, points) larger than what it holds"),
            ))
        }
        Ok(Err(e)) => Err(Error::bad_input(path, format!("{what}: {e}"))),
        Err(p) => {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "decoder panicked".to_string());
            Err(Error::bad_input(
                path,
                format!("{what}: corrupt or unsupported compressed data ({msg})"),
            ))
        }
    }
}

/// A LAS/LAZ file opened for chunked reading.
pub struct LasSource {
    path: PathBuf,
    reader: Reader,
    buffer: PointData,
    info: CloudInfo,
    remaining: u64,
    /// The buffer holds the first chunk, read (not yet decoded) at open time to find the
    /// colour depth.
    pending: bool,
    /// Where the point records start in the file, bytes.
    data_offset: u64,
    /// Bytes per point record.
    record_len: usize,
    /// LAZ-compressed (records reachable only through the decompressor).
    compressed: bool,
    /// The las crate's header, for writers that copy the format, transforms and VLRs.
    header: las::Header,
    /// Byte offset of red within a record, when the format has colour.
    rgb_offset: Option<usize>,
    /// Scale and offset per axis.
    scale_offset: [(f64, f64); 3],
}

/// The largest colour channel value among raw records.
fn rgb_max(bytes: &[u8], rec: usize, o: usize) -> u16 {
    bytes
        .chunks_exact(rec)
        .map(|r| record_rgb(r, o).into_iter().max().unwrap_or(0))
        .max()
        .unwrap_or(0)
}

/// Byte offset of the RGB triple in point formats 0–10 (`None` without colour).
fn rgb_offset(format: u8) -> Option<usize> {
    match format {
        2 => Some(20),
        3 | 5 => Some(28),
        7 | 8 | 10 => Some(30),
        _ => None,
    }
}

/// Decodes x, y, z and RGB of every record in one pass over the raw bytes (the record layout is
/// fixed by the LAS specification: i32 x, y, z at bytes 0, 4, 8; u16 r, g, b at the format's
/// colour offset). One pass instead of one per field keeps decoding near memory speed.
fn decode_records(
    pd: &PointData,
    rgb_offset: Option<usize>,
    so: &[(f64, f64); 3],
    out: &mut PointChunk,
) {
    use rayon::prelude::*;
    let rec = pd.record_len().max(1);
    let bytes = pd.raw_bytes();
    let n = bytes.len() / rec;
    out.x.resize(n, 0.0);
    out.y.resize(n, 0.0);
    out.z.resize(n, 0.0);
    if rgb_offset.is_some() {
        out.rgb.resize(n, [0; 3]);
    }
    // Decoded in parallel slices of 64 Ki records; every slice writes its own output range, so
    // the result does not depend on the thread count.
    const SLICE: usize = 1 << 16;
    out.x
        .par_chunks_mut(SLICE)
        .zip(out.y.par_chunks_mut(SLICE))
        .zip(out.z.par_chunks_mut(SLICE))
        .zip(bytes.par_chunks(SLICE * rec))
        .for_each(|(((xs, ys), zs), raw)| {
            for (i, r) in raw.chunks_exact(rec).enumerate() {
                [xs[i], ys[i], zs[i]] = record_xyz(r, so);
            }
        });
    if let Some(o) = rgb_offset {
        out.rgb
            .par_chunks_mut(SLICE)
            .zip(bytes.par_chunks(SLICE * rec))
            .for_each(|(rgb, raw)| {
                for (i, r) in raw.chunks_exact(rec).enumerate() {
                    rgb[i] = record_rgb(r, o);
                }
            });
    }
}

/// World x, y, z of one raw record: i32 at bytes 0, 4, 8 (every point format), then
/// `offset + scale · n` per axis.
#[inline(always)]
pub fn record_xyz(rec: &[u8], so: &[(f64, f64); 3]) -> [f64; 3] {
    // One fixed-size array, so each i32 is one load without bounds checks.
    let Some(h) = rec.first_chunk::<12>() else {
        return [f64::NAN; 3];
    };
    let i32_at = |o: usize| i32::from_le_bytes([h[o], h[o + 1], h[o + 2], h[o + 3]]);
    [
        so[0].1 + so[0].0 * i32_at(0) as f64,
        so[1].1 + so[1].0 * i32_at(4) as f64,
        so[2].1 + so[2].0 * i32_at(8) as f64,
    ]
}

/// The header's (scale, offset) per axis, in the form [`record_xyz`] takes.
pub fn scale_offset(t: &las::Vector<las::Transform>) -> [(f64, f64); 3] {
    [
        (t.x.scale, t.x.offset),
        (t.y.scale, t.y.offset),
        (t.z.scale, t.z.offset),
    ]
}

/// Raw colour of one record, its RGB triple starting at byte `o`.
#[inline(always)]
pub(crate) fn record_rgb(rec: &[u8], o: usize) -> [u16; 3] {
    let Some(c) = rec.get(o..).and_then(|r| r.first_chunk::<6>()) else {
        return [0; 3];
    };
    let u16_at = |o: usize| u16::from_le_bytes([c[o], c[o + 1]]);
    [u16_at(0), u16_at(2), u16_at(4)]
}

impl LasSource {
    /// Opens a LAS/LAZ/COPC file, checks its header, reads its CRS and first chunk.
    pub fn open(path: &Path, chunk_size: usize) -> Result<Self> {
        let (raw, file_len) = read_raw_header(path)?;
        let extra = validate(path, &raw, file_len)?;
        let p = path.to_path_buf();
        let reader = contained(path, "cannot open", || open_reader(&p))?;
        let header = reader.header().clone();
        let format = *header.point_format();
        let fmt = format
            .to_u8()
            .map_err(|e| Error::bad_input(path, e.to_string()))?;
        let copc = header
            .all_vlrs()
            .any(|v| v.user_id.trim_end_matches('\0') == "copc" && v.record_id == 1);
        let b = header.bounds();
        let t = *header.transforms();
        let info = CloudInfo {
            path: path.to_path_buf(),
            format: CloudFormat::Las {
                version: format!("{}.{}", header.version().major, header.version().minor),
                point_format: fmt,
                compressed: format.is_compressed,
                copc,
            },
            point_count: header.number_of_points(),
            bounds: Bounds {
                min: [b.min.x, b.min.y, b.min.z],
                max: [b.max.x, b.max.y, b.max.z],
            },
            crs: crs_of(&header),
            has_colour: format.has_color,
            colour_depth: None,
            extra_dims: extra_dims(&header, raw.record_len, fmt),
            scale: Some([t.x.scale, t.y.scale, t.z.scale]),
            offset: Some([t.x.offset, t.y.offset, t.z.offset]),
            warnings: extra_records_warning(path, raw.n_points, extra)
                .into_iter()
                .chain(laz_points_beyond(path, &raw))
                .collect(),
        };
        let buffer = PointDataBuilder::new().for_header(&header).build();
        let mut src = LasSource {
            path: path.to_path_buf(),
            reader,
            buffer,
            remaining: header.number_of_points(),
            info,
            pending: false,
            data_offset: raw.offset_to_points as u64,
            record_len: raw.record_len as usize,
            compressed: raw.compressed || format.is_compressed,
            rgb_offset: if format.has_color {
                rgb_offset(fmt)
            } else {
                None
            },
            scale_offset: scale_offset(&t),
            header,
        };
        if let Some(o) = src.rgb_offset {
            // The colour depth from the largest channel value among the first chunk's points.
            let rec = src.record_len.max(1);
            let max = match src.records()? {
                // Uncompressed: read by position, leaving the stream untouched.
                Some(records) => records.max_colour(chunk_size as u64)?,
                // Compressed: the first chunk is decompressed once and kept for `read_chunk`.
                None => {
                    src.fill_next(chunk_size)?;
                    src.pending = true;
                    rgb_max(src.buffer.raw_bytes(), rec, o)
                }
            };
            src.info.colour_depth = Some(ColourDepth::from_max(max));
        }
        Ok(src)
    }

    /// What the file says of itself.
    pub fn info(&self) -> &CloudInfo {
        &self.info
    }

    /// The las crate's header (format, transforms, VLRs), for writers that keep them.
    pub fn las_header(&self) -> &las::Header {
        &self.header
    }

    /// Reads up to `max` points into `out` (cleared first); returns how many; 0 at the end.
    /// The first call returns the chunk read at open time, whatever `max`.
    pub fn read_chunk(&mut self, max: usize, out: &mut PointChunk) -> Result<usize> {
        out.clear();
        if !std::mem::take(&mut self.pending) && self.fill_next(max)? == 0 {
            return Ok(0);
        }
        decode_records(&self.buffer, self.rgb_offset, &self.scale_offset, out);
        Ok(out.len())
    }

    /// Reads the next (up to) `max` raw point records, in the file's own format and record
    /// length; empty at the end. The first call returns the chunk read at open time.
    pub fn read_raw_records(&mut self, max: usize) -> Result<&[u8]> {
        if !std::mem::take(&mut self.pending) && self.fill_next(max)? == 0 {
            return Ok(&[]);
        }
        Ok(self.buffer.raw_bytes())
    }

    /// The point records of an uncompressed file, for reading by position on many threads
    /// ([`LasRecords`]); `None` for LAZ/COPC, whose records only the decompressor can reach.
    pub fn records(&self) -> Result<Option<LasRecords>> {
        if self.compressed {
            return Ok(None);
        }
        let file = RecordFile::open(
            &self.path,
            self.data_offset,
            self.record_len.max(1),
            self.info.point_count,
        )?;
        Ok(Some(LasRecords {
            file,
            rgb_offset: self.rgb_offset,
            scale_offset: self.scale_offset,
        }))
    }

    /// Reads the next `max` raw records into the buffer; returns how many.
    fn fill_next(&mut self, max: usize) -> Result<u64> {
        // At most 256 MB of records at a time, whatever the record length: the las crate sizes
        // its buffer by points × record length before it reads.
        let max = max.min(MAX_FILL_BYTES / self.record_len.max(1)).max(1);
        let n = (max as u64).min(self.remaining);
        if n == 0 {
            return Ok(0);
        }
        let (reader, buffer, path) = (&mut self.reader, &mut self.buffer, &self.path);
        let got = contained(path, "cannot read points", || reader.fill_points(n, buffer))?;
        if got < n {
            return Err(Error::bad_input(
                path,
                format!(
                    "truncated: header says {} points, data ended after {}",
                    self.info.point_count,
                    self.info.point_count - self.remaining + got
                ),
            ));
        }
        self.remaining -= got;
        Ok(got)
    }
}

/// The point records of an uncompressed LAS file, read by position on many threads
/// ([`RecordFile`]): every thread reads and decodes its own part of the file in one pass, with
/// no shared reading thread and no intermediate chunk of coordinates. The file's size was
/// checked against the header when it was opened, so every record in `0..count()` exists.
pub struct LasRecords {
    file: RecordFile,
    rgb_offset: Option<usize>,
    scale_offset: [(f64, f64); 3],
}

impl LasRecords {
    /// Whether the records carry RGB.
    pub fn has_colour(&self) -> bool {
        self.rgb_offset.is_some()
    }

    /// Scale and offset per axis (x, y, z): world = scale · stored integer + offset.
    pub fn scale_offset(&self) -> [(f64, f64); 3] {
        self.scale_offset
    }
}

impl PointRecords for LasRecords {
    fn file(&self) -> &RecordFile {
        &self.file
    }

    #[inline(always)]
    fn xyz(&self, rec: &[u8]) -> [f64; 3] {
        record_xyz(rec, &self.scale_offset)
    }

    #[inline(always)]
    fn rgb(&self, rec: &[u8]) -> [u16; 3] {
        self.rgb_offset.map_or([0; 3], |o| record_rgb(rec, o))
    }
}

/// The CRS from the WKT VLR (2112) or the GeoTIFF key directory (34735); when both are present
/// and name EPSG codes, the WKT wins (LAS 1.4 makes it authoritative).
fn crs_of(header: &las::Header) -> Option<Crs> {
    let mut wkt = None;
    let mut geotiff = None;
    for v in header.all_vlrs() {
        if v.user_id.trim_end_matches('\0') != "LASF_Projection" {
            continue;
        }
        match v.record_id {
            2112 => wkt = Crs::from_wkt(&String::from_utf8_lossy(&v.data)),
            34735 => {
                let keys: Vec<u16> = v
                    .data
                    .chunks_exact(2)
                    .map(|c| u16::from_le_bytes([c[0], c[1]]))
                    .collect();
                geotiff = crs::from_geotiff_keys(&keys);
            }
            _ => {}
        }
    }
    match (wkt, geotiff) {
        (Some(w), Some(g)) if w.epsg.is_none() => Some(Crs { epsg: g.epsg, ..w }),
        (Some(w), _) => Some(w),
        (None, g) => g,
    }
}

/// Names of extra-byte dimensions (LASF_Spec VLR 4), or a count when the record holds
/// undescribed bytes.
fn extra_dims(header: &las::Header, record_len: u16, format: u8) -> Vec<String> {
    let mut names = Vec::new();
    for v in header.all_vlrs() {
        if v.user_id.trim_end_matches('\0') == "LASF_Spec" && v.record_id == 4 {
            for d in v.data.chunks_exact(192) {
                let name = String::from_utf8_lossy(&d[4..36])
                    .trim_end_matches('\0')
                    .to_string();
                names.push(name);
            }
        }
    }
    let extra = record_len.saturating_sub(RECORD_LEN[format as usize]);
    if names.is_empty() && extra > 0 {
        names.push(format!("{extra} undescribed extra bytes"));
    }
    names
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::write::{write_cloud, WriteOptions};
    use orchard_core::cloud::PointChunk;

    fn small_las(dir: &Path, n: usize) -> PathBuf {
        let mut pts = PointChunk::default();
        for i in 0..n {
            let f = i as f64;
            pts.push(
                f * 0.01,
                100.0 - f * 0.02,
                f * 0.003,
                Some([i as u16, 7, 9]),
            );
        }
        let path = dir.join("cloud.las");
        let opts = WriteOptions {
            scale: [0.001; 3],
            ..Default::default()
        };
        write_cloud(&path, &pts, &opts, false).unwrap();
        path
    }

    #[test]
    fn mapped_slices_equal_positional_reads_and_a_shrunk_file_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let path = small_las(dir.path(), 1000);
        let src = LasSource::open(&path, 256).unwrap();
        let records = src.records().unwrap().expect("uncompressed");
        assert_eq!(records.count(), 1000);
        let mut buf = Vec::new();
        let mut spare = Vec::new();
        // Unaligned starts, one record, the last record, nothing.
        for (first, n) in [(0u64, 1000usize), (7, 333), (999, 1), (500, 0)] {
            records.read(first, n, &mut buf).unwrap();
            let got = records
                .with_slice(first, n, &mut spare, |b| b.to_vec())
                .unwrap();
            assert_eq!(got, buf, "records {first}+{n}");
        }
        let xyz = records
            .with_slice(10, 1, &mut spare, |b| records.xyz(b))
            .unwrap();
        assert!((xyz[0] - 0.1).abs() < 1e-9 && (xyz[1] - 99.8).abs() < 1e-9);
        assert!(records.with_slice(990, 11, &mut spare, |_| ()).is_err());
        // Cut the file short behind the reader's back: an error, not a crash.
        let f = std::fs::OpenOptions::new().write(true).open(&path).unwrap();
        f.set_len(records.data_offset() + 500 * records.record_len() as u64)
            .unwrap();
        let err = records
            .with_slice(400, 200, &mut spare, |_| ())
            .unwrap_err()
            .to_string();
        assert!(err.contains("cut short"), "{err}");
        assert!(records.with_slice(0, 500, &mut spare, |_| ()).is_ok());
    }

    #[test]
    fn records_beyond_the_header_count_are_left_unread_with_a_warning() {
        let dir = tempfile::tempdir().unwrap();
        let path = small_las(dir.path(), 10);
        let src = LasSource::open(&path, 256).unwrap();
        assert!(src.info().warnings.is_empty(), "{:?}", src.info().warnings);
        // The legacy count (byte 107) says 7 of the 10 records.
        let mut bytes = std::fs::read(&path).unwrap();
        bytes[107..111].copy_from_slice(&7u32.to_le_bytes());
        std::fs::write(&path, &bytes).unwrap();
        let (info, pts) = crate::CloudReader::read_all(&path).unwrap();
        assert_eq!((info.point_count, pts.len()), (7, 7));
        assert_eq!(info.warnings.len(), 1, "{:?}", info.warnings);
        let w = &info.warnings[0];
        assert!(w.contains("declares 7 points but 3 more"), "{w}");
    }

    #[test]
    fn laz_points_beyond_the_header_count_are_left_unread_with_a_warning() {
        let dir = tempfile::tempdir().unwrap();
        let mut pts = PointChunk::default();
        for i in 0..120_000 {
            let f = i as f64;
            pts.push(f * 1e-3, 5.0 + (f * 0.37).sin(), f * 1e-4, Some([9, 8, 7]));
        }
        let path = dir.path().join("cloud.laz");
        let opts = WriteOptions {
            scale: [0.001; 3],
            ..Default::default()
        };
        write_cloud(&path, &pts, &opts, false).unwrap();
        let (info, _) = crate::CloudReader::read_all(&path).unwrap();
        assert!(info.warnings.is_empty(), "{:?}", info.warnings);
        // The legacy count (byte 107) says 10 of the 120 000 points.
        let mut bytes = std::fs::read(&path).unwrap();
        bytes[107..111].copy_from_slice(&10u32.to_le_bytes());
        std::fs::write(&path, &bytes).unwrap();
        let (info, read) = crate::CloudReader::read_all(&path).unwrap();
        assert_eq!((info.point_count, read.len()), (10, 10));
        assert_eq!(info.warnings.len(), 1, "{:?}", info.warnings);
        let w = &info.warnings[0];
        // fixed chunks of 50 000: three chunks hold more than 100 000 points
        assert!(
            w.contains("declares 10 points but its compressed data hold at least 99991 more"),
            "{w}"
        );
    }

    #[test]
    fn an_unknown_point_format_is_named_by_its_header_byte() {
        let dir = tempfile::tempdir().unwrap();
        let path = small_las(dir.path(), 3);
        let mut bytes = std::fs::read(&path).unwrap();
        for (byte, says) in [(99u8, "format 99 (as LAZ: format 35"), (11, "format 11:")] {
            bytes[104] = byte;
            std::fs::write(&path, &bytes).unwrap();
            let e = LasSource::open(&path, 256).err().unwrap().to_string();
            assert!(e.contains(says), "{e}");
        }
    }
}

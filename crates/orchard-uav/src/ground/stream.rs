//! The two streaming passes over a LAS/LAZ file, and the labelled-LAS writer.
//!
//! An uncompressed LAS is read **by position** on all cores ([`LasRecords`], [`PointRecords`]: every task maps
//! its own slice of [`CHUNK_POINTS`] records and works on it at once): pass 1 cuts the file into
//! contiguous parts whose rasters are merged in file order, so the raster is that of one
//! sequential pass to the bit ([`Raster::merge_later`]); pass 2 counts or labels every slice in
//! parallel and writes labelled slices in file order, a byte copy of the input with the class
//! bits set. A LAZ file is decompressed in order: pass 1 and the labels-only pass 2 read it in
//! the calling thread, chunk by chunk, and LAZ on either side of a labelled copy goes through
//! the las crate's reader and writer, each in its own thread. x, y, z are taken straight from
//! the raw records (the first three little-endian i32 of every point format, with the header's
//! scale and offset, [`record_xyz`]), so no coordinate arrays are built.
//! [`for_each_xyz_chunk`] gives decoded arrays to other callers.
//!
//! The writer copies every record byte for byte and changes only the classification: ground
//! → 2, below ground → 7 ("low point, noise"), and an above-ground point that was 2 or 7 → 1
//! (unclassified); other classes of above-ground points are kept. The classification sits in the
//! low 5 bits of byte 15 in point formats 0–5 (the flag bits above it are kept) and in byte 16
//! in formats 6–10.

use super::raster::Raster;
use super::{model_from_raster, CsfParams, GroundCounts, GroundModel, PointClass};
use las::{PointData, PointDataBuilder, Reader};
use orchard_core::progress::Progress;
use orchard_core::{Error, Result};
use orchard_io::las::LasRecords;
use orchard_io::ply::PlyRecords;
use orchard_io::records::{prefetch, PointRecords, PREFETCH_AHEAD};
use std::path::Path;

mod labelled;
pub(crate) use labelled::output_header;
pub use labelled::write_labelled_las;

/// Points per chunk (a slice read by position, or one read of an uncompressed stream).
pub const CHUNK_POINTS: u64 = 1 << 16;

/// Points per read of a LAZ file: many LAZ chunks (commonly 50 000 points each) per read, so
/// that the parallel decompressor has work for every core.
pub const LAZ_CHUNK_POINTS: u64 = 1 << 20;

/// Points per read for this reader.
fn chunk_points(reader: &Reader) -> u64 {
    if reader.header().point_format().is_compressed {
        LAZ_CHUNK_POINTS
    } else {
        CHUNK_POINTS
    }
}

/// LAS classification written for ground points.
pub const CLASS_GROUND: u8 = 2;
/// LAS classification written for below-ground points ("low point (noise)").
pub const CLASS_LOW_NOISE: u8 = 7;
/// LAS classification written for above-ground points that were ground or noise before.
pub const CLASS_UNCLASSIFIED: u8 = 1;

pub(crate) fn open(path: &Path) -> Result<Reader> {
    // The shared reader checks the header against the file size and decodes a first chunk with
    // decoder panics contained, so corrupt or truncated files fail here with a clear message.
    orchard_io::las::LasSource::open(path, 4096)?;
    orchard_io::las::open_reader(path)
        .map_err(|e| Error::bad_input(path, format!("cannot read as LAS/LAZ: {e}")))
}

pub(crate) fn read_err(path: &Path, e: las::Error) -> Error {
    Error::bad_input(path, format!("cannot read points: {e}"))
}

/// Whether `path` is a PLY file (by its first bytes, as the cloud reader decides).
pub(crate) fn is_ply(path: &Path) -> Result<bool> {
    use std::io::Read;
    let mut magic = [0u8; 4];
    let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let n = f.read(&mut magic).map_err(|e| Error::io(path, e))?;
    Ok(n >= 3 && &magic[..3] == b"ply")
}

/// Number of points and x–y–z bounds: from the header of a LAS/LAZ file; from the points of a
/// PLY file (which states no bounds), read once more (by position on all cores when binary).
pub fn header_bounds(path: &Path) -> Result<(u64, [f64; 3], [f64; 3])> {
    if is_ply(path)? {
        return ply_bounds(path);
    }
    let r = open(path)?;
    let h = r.header();
    let b = h.bounds();
    Ok((
        h.number_of_points(),
        [b.min.x, b.min.y, b.min.z],
        [b.max.x, b.max.y, b.max.z],
    ))
}

/// Decodes x, y, z of one chunk into the reused vectors: one pass over the raw records (x, y, z
/// are the first three little-endian i32 of every point format), with the header's transforms.
fn decode_xyz(pd: &PointData, xs: &mut Vec<f64>, ys: &mut Vec<f64>, zs: &mut Vec<f64>) {
    let t = *pd.transforms();
    let len = pd.record_len();
    xs.clear();
    ys.clear();
    zs.clear();
    xs.reserve(pd.len());
    ys.reserve(pd.len());
    zs.reserve(pd.len());
    for rec in pd.raw_bytes().chunks_exact(len) {
        let (x, y, z) = record_xyz(rec, &t);
        xs.push(x);
        ys.push(y);
        zs.push(z);
    }
}

/// World x, y, z (cloud units) of one raw point record with the header's transforms
/// ([`orchard_io::las::record_xyz`]).
#[inline(always)]
pub fn record_xyz(rec: &[u8], t: &las::Vector<las::Transform>) -> (f64, f64, f64) {
    let [x, y, z] = orchard_io::las::record_xyz(rec, &orchard_io::las::scale_offset(t));
    (x, y, z)
}

/// Streams the file chunk by chunk (raw records) to `f`, in file order: a reader thread fills
/// the next chunk while `f` works on the current one (two buffers in turn). Returns the number
/// of points read. Used where `f` is slow (the labelled-LAS writer).
fn stream_chunks(path: &Path, mut f: impl FnMut(&PointData) -> Result<()>) -> Result<u64> {
    use std::sync::mpsc::sync_channel;
    let (full_tx, full_rx) = sync_channel::<Result<PointData>>(1);
    let (empty_tx, empty_rx) = sync_channel::<PointData>(2);
    std::thread::scope(|s| {
        s.spawn(move || {
            // The las reader is not `Send`: it lives in this thread.
            let mut reader = match open(path) {
                Ok(r) => r,
                Err(e) => {
                    let _ = full_tx.send(Err(e));
                    return;
                }
            };
            let mut spare: Vec<PointData> = (0..2)
                .map(|_| PointDataBuilder::new().for_header(reader.header()).build())
                .collect();
            while let Some(mut c) = spare.pop().or_else(|| empty_rx.recv().ok()) {
                let n = chunk_points(&reader);
                match orchard_io::las::fill_points(path, &mut reader, n, &mut c) {
                    Ok(0) => break,
                    Ok(_) => {
                        if full_tx.send(Ok(c)).is_err() {
                            break;
                        }
                    }
                    Err(e) => {
                        let _ = full_tx.send(Err(e));
                        break;
                    }
                }
            }
        });
        let mut total = 0;
        for item in full_rx.iter() {
            let c = item?;
            total += c.len() as u64;
            f(&c)?;
            let _ = empty_tx.send(c);
        }
        Ok(total)
    })
}

/// As [`stream_chunks`], reading in the calling thread (no reader thread): each chunk is read
/// into one buffer and worked on while it is still in this core's cache.
fn stream_chunks_here(path: &Path, mut f: impl FnMut(&PointData) -> Result<()>) -> Result<u64> {
    let mut reader = open(path)?;
    let mut c = PointDataBuilder::new().for_header(reader.header()).build();
    let mut total = 0;
    loop {
        let n = chunk_points(&reader);
        match orchard_io::las::fill_points(path, &mut reader, n, &mut c)? {
            0 => break,
            n => {
                total += n;
                f(&c)?;
            }
        }
    }
    Ok(total)
}

/// Calls `f` with x, y, z (world coordinates, cloud units) of every chunk of the file, in file
/// order. Returns the number of points read.
pub fn for_each_xyz_chunk(
    path: &Path,
    mut f: impl FnMut(&[f64], &[f64], &[f64]) -> Result<()>,
) -> Result<u64> {
    let (mut xs, mut ys, mut zs) = (Vec::new(), Vec::new(), Vec::new());
    stream_chunks(path, |pd| {
        decode_xyz(pd, &mut xs, &mut ys, &mut zs);
        f(&xs, &ys, &zs)
    })
}

/// Pass 1 and the simulation: the ground model of the cloud in `path` (LAS or LAZ).
pub fn build_ground_model(
    path: &Path,
    params: &CsfParams,
    reporter: &dyn Progress,
) -> Result<GroundModel> {
    let (raster, mut warnings) = raster_las(path, params, reporter)?;
    let mut model = model_from_raster(&raster, params).map_err(|e| match e {
        Error::Numeric(m) => Error::bad_input(path, m),
        other => other,
    })?;
    warnings.append(&mut model.warnings);
    model.warnings = warnings;
    Ok(model)
}

/// Pass 1 alone: the raster of the cloud in `path` on the grid of its header bounds (repeated
/// on the bounds of the points when points fall outside them), with warnings.
pub fn raster_las(
    path: &Path,
    params: &CsfParams,
    reporter: &dyn Progress,
) -> Result<(Raster, Vec<String>)> {
    params.check()?;
    let (n, min, max) = header_bounds(path)?;
    if n == 0 {
        return Err(Error::bad_input(path, "the cloud has no points"));
    }
    let mut warnings = Vec::new();
    let grid = params
        .grid_for(min[0], min[1], max[0], max[1])
        .map_err(|e| match e {
            Error::Numeric(m) => Error::bad_input(path, format!("header: {m}")),
            other => other,
        })?;
    check_cloth_size(path, grid.len(), n, params)?;
    let mut raster = pass1(path, Raster::for_params(grid, params), n, reporter)?;
    // The header's box is normally the points' box to the file's precision. Repeat pass 1 on
    // the points' own box when points fell off the grid, or when the header's box is loose by
    // more than a cloth cell (the cloth would then sit on a shifted grid).
    let loose = (0..2).any(|a| {
        min[a] < raster.min[a] - grid.resolution || max[a] > raster.max[a] + grid.resolution
    });
    if raster.points > 0 && (raster.off_grid > 0 || loose) {
        warnings.push(format!(
            "the header's bounds do not match the points ({} points outside them); pass 1 was \
             repeated on the bounds of the points",
            raster.off_grid
        ));
        let grid = params.grid_for(raster.min[0], raster.min[1], raster.max[0], raster.max[1])?;
        check_cloth_size(path, grid.len(), n, params)?;
        raster = pass1(path, Raster::for_params(grid, params), n, reporter)?;
    }
    Ok((raster, warnings))
}

/// Most particles per point we agree to simulate (and the size under which any ratio is fine):
/// far more particles than points means a resolution far too fine for the cloud, or a cloud
/// in feet read as metres; the simulation would take hours.
const MAX_PARTICLES_PER_POINT: usize = 100;
const SMALL_CLOTH: usize = 1 << 20;

fn check_cloth_size(path: &Path, particles: usize, points: u64, params: &CsfParams) -> Result<()> {
    let limit = (points as usize).saturating_mul(MAX_PARTICLES_PER_POINT);
    if particles > SMALL_CLOTH && particles > limit {
        return Err(Error::bad_input(
            path,
            format!(
                "a cloth at {} m would have {particles} particles for {points} points (more than \
                 {MAX_PARTICLES_PER_POINT} per point): use a coarser ground.resolution_m, or set \
                 ground.unit_m if the coordinates are not metres (0.3048 for feet)",
                params.resolution_m
            ),
        ));
    }
    Ok(())
}

fn pass1(path: &Path, mut raster: Raster, n: u64, reporter: &dyn Progress) -> Result<Raster> {
    let pb = reporter.stage(n, "ground pass 1");
    let progress = |m: u64| pb.advance(m);
    let raster = match Input::of(path)? {
        Input::LasRecords(records) => {
            let len = records.record_len();
            let so = records.scale_offset();
            let (scale, offset) = (so.map(|a| a.0), so.map(|a| a.1));
            let add = |r: &mut Raster, bytes: &[u8]| r.add_records(bytes, len, scale, offset);
            pass1_records(&records, raster, &add, &progress)?
        }
        Input::PlyRecords(records) => {
            let len = records.record_len();
            let add = |r: &mut Raster, bytes: &[u8]| {
                for rec in bytes.chunks_exact(len) {
                    let [x, y, z] = records.xyz(rec);
                    r.add_point(x, y, z);
                }
            };
            pass1_records(&records, raster, &add, &progress)?
        }
        Input::PlyChunks => {
            for_each_ply_chunk(path, |c| {
                raster.add(&c.x, &c.y, &c.z);
                progress(c.len() as u64);
                Ok(())
            })?;
            raster
        }
        Input::LasStream => {
            stream_chunks_here(path, |pd| {
                let t = *pd.transforms();
                raster.add_records(
                    pd.raw_bytes(),
                    pd.record_len(),
                    [t.x.scale, t.y.scale, t.z.scale],
                    [t.x.offset, t.y.offset, t.z.offset],
                );
                progress(pd.len() as u64);
                Ok(())
            })?;
            raster
        }
    };
    drop(pb);
    Ok(raster)
}

/// How the passes read a cloud file.
enum Input {
    /// Uncompressed LAS: records by position on all cores.
    LasRecords(LasRecords),
    /// Binary PLY without list properties: vertex records by position on all cores.
    PlyRecords(PlyRecords),
    /// Ascii PLY (or one with list properties): decoded chunks from the cloud reader.
    PlyChunks,
    /// LAZ: raw records from the las crate's (parallel) decompressor, in order.
    LasStream,
}

impl Input {
    /// The way to read `path` (PLY by its first bytes, as the cloud reader decides).
    fn of(path: &Path) -> Result<Input> {
        Ok(if is_ply(path)? {
            match orchard_io::ply::PlySource::open(path, 4096)?.records()? {
                Some(r) => Input::PlyRecords(r),
                None => Input::PlyChunks,
            }
        } else {
            match orchard_io::las::LasSource::open(path, 4096)?.records()? {
                Some(r) => Input::LasRecords(r),
                None => Input::LasStream,
            }
        })
    }
}

/// Calls `f` with every chunk of a PLY file through the cloud reader (ascii files).
fn for_each_ply_chunk(
    path: &Path,
    mut f: impl FnMut(&orchard_core::cloud::PointChunk) -> Result<()>,
) -> Result<u64> {
    let mut reader = orchard_io::CloudReader::open(path)?;
    let mut chunk = orchard_core::cloud::PointChunk::default();
    let mut total = 0;
    while reader.read_chunk(orchard_io::reader::DEFAULT_CHUNK, &mut chunk)? > 0 {
        total += chunk.len() as u64;
        f(&chunk)?;
    }
    Ok(total)
}

/// Point count and bounds of the finite points of a PLY file.
fn ply_bounds(path: &Path) -> Result<(u64, [f64; 3], [f64; 3])> {
    use rayon::prelude::*;
    let mut b = orchard_core::cloud::Bounds::empty();
    let n = match Input::of(path)? {
        Input::PlyRecords(records) => {
            let n = records.count();
            let len = records.record_len();
            let parts = (0..n.div_ceil(CHUNK_POINTS))
                .into_par_iter()
                .map_init(Vec::new, |buf, s| -> Result<orchard_core::cloud::Bounds> {
                    let first = s * CHUNK_POINTS;
                    let m = CHUNK_POINTS.min(n - first) as usize;
                    records.with_slice(first, m, buf, |bytes| {
                        let mut b = orchard_core::cloud::Bounds::empty();
                        for rec in bytes.chunks_exact(len) {
                            let p = records.xyz(rec);
                            if p.iter().all(|v| v.is_finite()) {
                                b.grow(p);
                            }
                        }
                        b
                    })
                })
                .collect::<Result<Vec<_>>>()?;
            for p in parts.iter().filter(|p| !p.is_empty()) {
                b.grow(p.min);
                b.grow(p.max);
            }
            n
        }
        _ => for_each_ply_chunk(path, |c| {
            for i in 0..c.len() {
                let p = [c.x[i], c.y[i], c.z[i]];
                if p.iter().all(|v| v.is_finite()) {
                    b.grow(p);
                }
            }
            Ok(())
        })?,
    };
    if n > 0 && b.is_empty() {
        return Err(Error::bad_input(path, "no point has finite coordinates"));
    }
    Ok((n, b.min, b.max))
}

/// Most bytes of pass-1 rasters alive at once in a parallel pass 1 (one raster per part).
const PASS1_RASTER_BYTES: usize = 256 << 20;

/// Pass 1 by position: the file is cut into contiguous parts of whole [`CHUNK_POINTS`]
/// slices, every part builds its own raster on one core from the mapped records, and the
/// parts are merged in file order ([`Raster::merge_later`]), so the raster is that of one
/// sequential pass, to the bit, for any number of threads.
fn pass1_records(
    records: &impl PointRecords,
    raster: Raster,
    add: &(dyn Fn(&mut Raster, &[u8]) + Sync),
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Raster> {
    use rayon::prelude::*;
    let n = records.count();
    let slices = n.div_ceil(CHUNK_POINTS);
    let raster_bytes = raster.z.len().max(1) * 3 * std::mem::size_of::<f64>();
    let parts = (2 * rayon::current_num_threads())
        .min(PASS1_RASTER_BYTES / raster_bytes)
        .max(1) as u64;
    let per = slices.div_ceil(parts).max(1);
    let merged = (0..slices.div_ceil(per))
        .into_par_iter()
        .map_init(Vec::new, |buf, p| -> Result<Raster> {
            let mut r = raster.empty_like();
            for s in p * per..((p + 1) * per).min(slices) {
                let first = s * CHUNK_POINTS;
                let m = CHUNK_POINTS.min(n - first) as usize;
                records.with_slice(first, m, buf, |b| add(&mut r, b))?;
                progress(m as u64);
            }
            Ok(r)
        })
        .try_reduce_with(|mut a, b| {
            a.merge_later(&b);
            Ok(a)
        });
    let mut out = raster;
    if let Some(m) = merged {
        out.merge_later(&m?);
    }
    Ok(out)
}

/// Counts of each class over the records, by position on all cores (the sum does not depend
/// on the order).
fn count_by_position(
    records: &impl PointRecords,
    model: &GroundModel,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<GroundCounts> {
    use rayon::prelude::*;
    let n = records.count();
    let len = records.record_len();
    (0..n.div_ceil(CHUNK_POINTS))
        .into_par_iter()
        .map_init(Vec::new, |buf, s| -> Result<GroundCounts> {
            let first = s * CHUNK_POINTS;
            let m = CHUNK_POINTS.min(n - first) as usize;
            let c = records.with_slice(first, m, buf, |b| {
                let mut counts = GroundCounts::default();
                for (i, rec) in b.chunks_exact(len).enumerate() {
                    prefetch(b, i * len + PREFETCH_AHEAD);
                    let [x, y, z] = records.xyz(rec);
                    count_one(&mut counts, model.classify_point(x, y, z));
                }
                counts
            })?;
            progress(m as u64);
            Ok(c)
        })
        .try_reduce(GroundCounts::default, |mut a, b| {
            a.merge(&b);
            Ok(a)
        })
}

/// Pass 2 without output: counts of each class over the file.
pub fn label_las(
    path: &Path,
    model: &GroundModel,
    reporter: &dyn Progress,
) -> Result<GroundCounts> {
    // The count only (for the progress bar): a PLY's bounds would cost a read of the file.
    let n = orchard_io::CloudReader::point_count(path)?;
    let pb = reporter.stage(n, "ground pass 2");
    let progress = |m: u64| pb.advance(m);
    let mut counts = GroundCounts::default();
    match Input::of(path)? {
        Input::LasRecords(records) => counts = count_by_position(&records, model, &progress)?,
        Input::PlyRecords(records) => counts = count_by_position(&records, model, &progress)?,
        Input::PlyChunks => {
            for_each_ply_chunk(path, |c| {
                for i in 0..c.len() {
                    count_one(&mut counts, model.classify_point(c.x[i], c.y[i], c.z[i]));
                }
                progress(c.len() as u64);
                Ok(())
            })?;
        }
        Input::LasStream => {
            stream_chunks_here(path, |pd| {
                counts.merge(&count_records(model, pd));
                progress(pd.len() as u64);
                Ok(())
            })?;
        }
    }
    drop(pb);
    Ok(counts)
}

fn add_counts(total: &mut GroundCounts, c: &GroundCounts) {
    total.merge(c);
}

/// Counts the classes of the raw records of one chunk, in parallel blocks (rayon; the result
/// does not depend on the number of threads).
pub fn count_records(model: &GroundModel, pd: &PointData) -> GroundCounts {
    use rayon::prelude::*;
    let t = *pd.transforms();
    let len = pd.record_len();
    pd.raw_bytes()
        .par_chunks(len * PAR_BLOCK)
        .map(|bytes| {
            let mut counts = GroundCounts::default();
            for rec in bytes.chunks_exact(len) {
                let (x, y, z) = record_xyz(rec, &t);
                count_one(&mut counts, model.classify_point(x, y, z));
            }
            counts
        })
        .reduce(GroundCounts::default, |mut a, b| {
            a.merge(&b);
            a
        })
}

/// Counts one class (`None`: no ground height, counted as unlabelled above-ground) and
/// returns it.
#[inline]
pub(crate) fn count_one(counts: &mut GroundCounts, c: Option<PointClass>) -> PointClass {
    let c = c.unwrap_or_else(|| {
        counts.unlabelled += 1;
        PointClass::AboveGround
    });
    counts.add(c);
    c
}

/// Points per parallel work item.
const PAR_BLOCK: usize = 1 << 14;

/// Where the classification sits in a record, and its mask: the low 5 bits of byte 15 in
/// point formats 0–5, byte 16 in formats 6–10.
#[inline]
fn class_slot(extended: bool) -> (usize, u8) {
    if extended {
        (16, 0xFF)
    } else {
        (15, 0x1F)
    }
}

/// Sets the LAS classification of one record from its class.
#[inline]
fn set_class(rec: &mut [u8], (at, mask): (usize, u8), c: PointClass) {
    let new = new_class(rec[at] & mask, c);
    rec[at] = (rec[at] & !mask) | new;
}

/// The LAS class a point of class `old` gets: ground 2, below ground 7, above ground keeps its
/// class unless it was 2 or 7 (then 1).
#[inline]
pub(crate) fn new_class(old: u8, c: PointClass) -> u8 {
    match c {
        PointClass::Ground => CLASS_GROUND,
        PointClass::BelowGround => CLASS_LOW_NOISE,
        PointClass::AboveGround if old == CLASS_GROUND || old == CLASS_LOW_NOISE => {
            CLASS_UNCLASSIFIED
        }
        PointClass::AboveGround => old,
    }
}

/// Sets the LAS classification of every record in `bytes` from `classes`.
#[cfg(test)]
fn set_classes(bytes: &mut [u8], record_len: usize, extended: bool, classes: &[PointClass]) {
    let slot = class_slot(extended);
    for (rec, &c) in bytes.chunks_exact_mut(record_len).zip(classes) {
        set_class(rec, slot, c);
    }
}

#[cfg(test)]
mod tests;

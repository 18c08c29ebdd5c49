//! Pass 2 with output: the labelled copy of a cloud, byte for byte for an uncompressed LAS,
//! through the las crate's reader and writer for LAZ, through the cloud writer for PLY.

use super::{
    add_counts, class_slot, count_one, for_each_ply_chunk, is_ply, open, record_xyz, set_class,
    stream_chunks, Input, CHUNK_POINTS, CLASS_GROUND, CLASS_LOW_NOISE, CLASS_UNCLASSIFIED,
    PAR_BLOCK,
};
use crate::ground::{GroundCounts, GroundModel, PointClass};
use las::{PointData, PointDataBuilder, Writer};
use orchard_core::progress::Progress;
use orchard_core::{Error, Result};
use orchard_io::atomic::AtomicFile;
use orchard_io::records::PointRecords;
use std::io::BufWriter;
use std::path::Path;

/// Copies the raw records of `pd` into `out` (same length) and sets their classification from
/// the model, in parallel blocks; returns the counts.
fn label_records(
    model: &GroundModel,
    pd: &PointData,
    out: &mut [u8],
    extended: bool,
) -> GroundCounts {
    use rayon::prelude::*;
    let t = *pd.transforms();
    let len = pd.record_len();
    let slot = class_slot(extended);
    out.par_chunks_mut(len * PAR_BLOCK)
        .zip(pd.raw_bytes().par_chunks(len * PAR_BLOCK))
        .map(|(o, bytes)| {
            o.copy_from_slice(bytes);
            label_in_place(model, o, len, &t, slot)
        })
        .reduce(GroundCounts::default, |mut a, b| {
            a.merge(&b);
            a
        })
}

/// Sets the classification (at `slot`) of every raw record (`len` bytes, coordinates by
/// `transforms`) in `recs` from the model; returns the counts.
fn label_in_place(
    model: &GroundModel,
    recs: &mut [u8],
    len: usize,
    transforms: &las::Vector<las::Transform>,
    slot: (usize, u8),
) -> GroundCounts {
    let mut counts = GroundCounts::default();
    for rec in recs.chunks_exact_mut(len) {
        let (x, y, z) = record_xyz(rec, transforms);
        let c = count_one(&mut counts, model.classify_point(x, y, z));
        set_class(rec, slot, c);
    }
    counts
}

/// The header of a labelled copy of `input` (LAZ when `compress`): the input's, without its
/// LASzip record (the writer adds its own when compressing).
pub(crate) fn output_header(
    header: &las::Header,
    input: &Path,
    compress: bool,
) -> Result<las::Header> {
    let mut builder = las::Builder::from(header.clone());
    builder.point_format.is_compressed = compress;
    builder.vlrs.retain(|v| !las::laz::is_laszip_vlr(v));
    builder
        .into_header()
        .map_err(|e| Error::bad_input(input, format!("cannot copy the header: {e}")))
}

/// Pass 2 with output: writes `output` (LAS, or LAZ when its extension is `.laz`) as a copy of
/// `input` with the classification set from `model`, atomically (refusing to overwrite without
/// `force`), and returns the counts. An uncompressed input written as LAS is copied byte for
/// byte (header, VLRs, records, anything after them) with only the class bits changed; other
/// LAS/LAZ cases go through the las crate's writer, a PLY input through the cloud writer.
pub fn write_labelled_las(
    input: &Path,
    output: &Path,
    model: &GroundModel,
    force: bool,
    reporter: &dyn Progress,
) -> Result<GroundCounts> {
    if is_ply(input)? {
        return write_labelled_from_ply(input, output, model, force, reporter);
    }
    let reader = open(input)?;
    let n = reader.header().number_of_points();
    let compress = output
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("laz"));
    if !compress && !reader.header().point_format().is_compressed {
        let transforms = *reader.header().transforms();
        let extended = reader.header().point_format().is_extended;
        drop(reader);
        return copy_labelled_las(input, output, model, transforms, extended, force, reporter);
    }
    let header = output_header(reader.header(), input, compress)?;
    let extended = header.point_format().is_extended;

    let mut out = AtomicFile::create(output, force)?;
    let file = out.file().try_clone().map_err(|e| Error::io(output, e))?;
    let write_err = |e: las::Error| Error::bad_input(output, format!("cannot write LAS: {e}"));
    let mut writer = Writer::new(BufWriter::new(file), header).map_err(write_err)?;
    let template = PointDataBuilder::new().for_header(reader.header());

    let pb = reporter.stage(n, "ground labels");
    let mut counts = GroundCounts::default();
    // A writer thread writes chunk i while chunk i + 1 is labelled (two buffers in turn).
    let (full_tx, full_rx) = std::sync::mpsc::sync_channel::<PointData>(1);
    let (spare_tx, spare_rx) = std::sync::mpsc::sync_channel::<PointData>(2);
    std::thread::scope(|s| -> Result<()> {
        let handle = s.spawn(move || -> Result<()> {
            for pd in full_rx.iter() {
                writer.write_points(&pd).map_err(write_err)?;
                let _ = spare_tx.send(pd);
            }
            writer.close().map_err(write_err)
        });
        let mut made = 0;
        let labelled = stream_chunks(input, |c| {
            let len = c.len();
            let mut buf = match spare_rx.try_recv() {
                Ok(b) => b,
                Err(_) if made < 2 => {
                    made += 1;
                    template.clone().build()
                }
                Err(_) => spare_rx
                    .recv()
                    .map_err(|_| Error::bad_input(output, "the LAS writer stopped"))?,
            };
            let got = label_records(model, c, buf.resize_for(len), extended);
            add_counts(&mut counts, &got);
            full_tx
                .send(buf)
                .map_err(|_| Error::bad_input(output, "the LAS writer stopped"))?;
            pb.advance(len as u64);
            Ok(())
        });
        drop(full_tx);
        // The writer's own error says more than "stopped", so it comes first.
        let written = handle
            .join()
            .unwrap_or_else(|_| Err(Error::bad_input(output, "the LAS writer panicked")));
        written?;
        labelled.map(|_| ())
    })?;
    drop(pb);
    out.commit()?;
    Ok(counts)
}

/// [`write_labelled_las`] for a PLY input: x, y, z, colour (and the CRS the file names) are
/// written with the classes to `output` (LAS, LAZ or PLY, by its extension; in PLY a
/// `classification` uchar property). Other PLY properties are not carried over, nor points with
/// a NaN or infinite coordinate (the model skipped them, with a warning).
fn write_labelled_from_ply(
    input: &Path,
    output: &Path,
    model: &GroundModel,
    force: bool,
    reporter: &dyn Progress,
) -> Result<GroundCounts> {
    let reader = orchard_io::CloudReader::open(input)?;
    let n = reader.info().point_count;
    let opts = orchard_io::write::WriteOptions {
        crs: reader.info().crs.clone(),
        classification: true,
        ..Default::default()
    };
    drop(reader);
    let mut writer = orchard_io::write::CloudWriter::create(output, &opts, force)?;
    let pb = reporter.stage(n, "ground labels");
    let mut counts = GroundCounts::default();
    let mut classes = Vec::new();
    let mut kept = orchard_core::cloud::PointChunk::default();
    for_each_ply_chunk(input, |c| {
        classes.clear();
        kept.clear();
        for i in 0..c.len() {
            let (x, y, z) = (c.x[i], c.y[i], c.z[i]);
            // a point with a NaN or infinite coordinate has no class and no place in a LAS
            // file: it is left out, as the model's warning says it was skipped
            if !(x.is_finite() && y.is_finite() && z.is_finite()) {
                continue;
            }
            let class = count_one(&mut counts, model.classify_point(x, y, z));
            classes.push(match class {
                PointClass::Ground => CLASS_GROUND,
                PointClass::BelowGround => CLASS_LOW_NOISE,
                PointClass::AboveGround => CLASS_UNCLASSIFIED,
            });
            kept.push(x, y, z, c.rgb.get(i).copied());
        }
        writer.write_chunk_with(&kept, Some(&classes), None)?;
        pb.advance(c.len() as u64);
        Ok(())
    })?;
    writer.finish()?;
    drop(pb);
    Ok(counts)
}

/// The byte-for-byte path of [`write_labelled_las`] for an uncompressed LAS file.
fn copy_labelled_las(
    input: &Path,
    output: &Path,
    model: &GroundModel,
    transforms: las::Vector<las::Transform>,
    extended: bool,
    force: bool,
    reporter: &dyn Progress,
) -> Result<GroundCounts> {
    use rayon::prelude::*;
    use std::io::{Read, Seek, SeekFrom, Write};
    let mut file = std::fs::File::open(input).map_err(|e| Error::io(input, e))?;
    let raw = las::raw::Header::read_from(&mut file)
        .map_err(|e| Error::bad_input(input, format!("cannot read the header: {e}")))?;
    let n = raw
        .large_file
        .map(|l| l.number_of_point_records)
        .filter(|&v| v > 0)
        .unwrap_or(u64::from(raw.number_of_point_records));
    let len = usize::from(raw.point_data_record_length);
    if len <= class_slot(extended).0 {
        return Err(Error::bad_input(
            input,
            format!("point records of {len} bytes are too short"),
        ));
    }
    file.seek(SeekFrom::Start(0))
        .map_err(|e| Error::io(input, e))?;
    let mut reader = std::io::BufReader::with_capacity(1 << 16, file);
    let mut out = AtomicFile::create(output, force)?;
    let mut writer = BufWriter::with_capacity(
        1 << 20,
        out.file().try_clone().map_err(|e| Error::io(output, e))?,
    );
    let io_in = |e| Error::io(input, e);
    let io_out = |e| Error::io(output, e);
    // Header and VLRs as they are.
    let mut head = vec![0u8; raw.offset_to_point_data as usize];
    reader.read_exact(&mut head).map_err(io_in)?;
    writer.write_all(&head).map_err(io_out)?;

    let pb = reporter.stage(n, "ground labels");
    let slot = class_slot(extended);
    let mut counts = GroundCounts::default();
    let records = match Input::of(input)? {
        Input::LasRecords(r) if r.count() == n && r.record_len() == len => r,
        _ => {
            return Err(Error::bad_input(
                input,
                "the point records cannot be read by position",
            ))
        }
    };
    // Rounds of slices labelled in parallel (each into its own buffer, copied from the mapped
    // records), then written in file order.
    const SLICES_PER_ROUND: u64 = 16;
    let slices = n.div_ceil(CHUNK_POINTS);
    let mut bufs: Vec<Vec<u8>> = Vec::new();
    let mut s0 = 0;
    while s0 < slices {
        let s1 = (s0 + SLICES_PER_ROUND).min(slices);
        bufs.resize_with((s1 - s0) as usize, Vec::new);
        let got = bufs
            .par_iter_mut()
            .enumerate()
            .map_init(Vec::new, |spare, (i, out)| -> Result<GroundCounts> {
                let first = (s0 + i as u64) * CHUNK_POINTS;
                let m = CHUNK_POINTS.min(n - first) as usize;
                records.with_slice(first, m, spare, |b| {
                    out.clear();
                    out.extend_from_slice(b);
                    label_in_place(model, out, len, &transforms, slot)
                })
            })
            .try_reduce(GroundCounts::default, |mut a, b| {
                a.merge(&b);
                Ok(a)
            })?;
        counts.merge(&got);
        for b in &bufs {
            writer.write_all(b).map_err(io_out)?;
            pb.advance((b.len() / len) as u64);
        }
        s0 = s1;
    }
    reader
        .seek(SeekFrom::Start(records.data_offset() + n * len as u64))
        .map_err(io_in)?;
    // Whatever follows the records (EVLRs) as it is.
    std::io::copy(&mut reader, &mut writer).map_err(io_in)?;
    writer.flush().map_err(io_out)?;
    drop(writer);
    drop(pb);
    out.commit()?;
    Ok(counts)
}

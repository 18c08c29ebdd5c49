//! The ground filter's labels for some blocks only (`ground --blocks P --only-blocks IDS`).
//!
//! The cloth is built over the whole cloud exactly as without a selection, so every point keeps
//! the class a whole run gives it; only the points inside the selected blocks (a point in two
//! overlapping polygons belongs to the first in file order, as in `clip`) are counted and, with
//! an output, written: LAS/LAZ through the las crate's point writer (every field kept, header
//! counts and bounds of the written points), PLY through the cloud writer (x, y, z, colour and
//! the class). Classes are set as the whole-cloud writer sets them.

use super::stream::{
    count_one, is_ply, new_class, open, output_header, read_err, CLASS_UNCLASSIFIED,
};
use super::{GroundCounts, GroundModel};
use orchard_core::block_index::BlockIndex;
use orchard_core::{Error, Result};
use orchard_io::atomic::AtomicFile;
use std::io::BufWriter;
use std::path::Path;

/// Which points are kept: inside a selected block.
pub struct BlockFilter<'a> {
    /// The index of every polygon of the file.
    pub index: &'a BlockIndex,
    /// Per block (file order): selected or not.
    pub selected: &'a [bool],
    /// The bounding boxes of the selected blocks: a COPC input is read only in the octree
    /// nodes over them (the same points, in the same order, as the whole file's inside them).
    pub areas: &'a [orchard_io::copc::Area],
}

impl BlockFilter<'_> {
    fn keeps(&self, x: f64, y: f64) -> bool {
        matches!(self.index.locate(x, y), Some((k, _)) if self.selected[k])
    }
}

/// Calls `f` with every point of the file, in file order (decoded chunk by chunk).
fn for_each_point(
    reader: &mut las::Reader,
    path: &Path,
    mut f: impl FnMut(las::Point) -> Result<()>,
) -> Result<()> {
    let mut pd = las::PointDataBuilder::new()
        .for_header(reader.header())
        .build();
    loop {
        if orchard_io::las::fill_points(path, reader, 1 << 16, &mut pd)? == 0 {
            return Ok(());
        }
        for p in pd.points() {
            f(p.map_err(|e| read_err(path, e))?)?;
        }
    }
}

/// Calls `f` with every point of the COPC nodes over `areas`, in file order.
fn for_each_copc_point(
    path: &Path,
    header: &las::Header,
    areas: &[orchard_io::copc::Area],
    mut f: impl FnMut(las::Point) -> Result<()>,
) -> Result<()> {
    let mut copc = orchard_io::copc::CopcFile::open(path)?;
    let nodes = copc.nodes_overlapping(areas);
    for batch in nodes.chunks(16) {
        for raw in copc.read_nodes(batch)? {
            for r in raw.chunks_exact(copc.record_len()) {
                let p = las::raw::Point::read_from(r, header.point_format())
                    .map_err(|e| read_err(path, e))?;
                f(las::Point::new(p, header.transforms()))?;
            }
        }
    }
    Ok(())
}

/// Counts (and with `output`, writes) the labelled points of the selected blocks of `input`.
pub fn label_blocks(
    input: &Path,
    output: Option<&Path>,
    model: &GroundModel,
    filter: &BlockFilter,
    force: bool,
) -> Result<GroundCounts> {
    if is_ply(input)? {
        return label_blocks_ply(input, output, model, filter, force);
    }
    let mut reader = open(input)?;
    let copc = orchard_io::copc::CopcFile::is_copc(input);
    let header = reader.header().clone();
    let mut each = |f: &mut dyn FnMut(las::Point) -> Result<()>| {
        if copc {
            for_each_copc_point(input, &header, filter.areas, f)
        } else {
            for_each_point(&mut reader, input, f)
        }
    };
    let mut counts = GroundCounts::default();
    let Some(output) = output else {
        each(&mut |p| {
            if filter.keeps(p.x, p.y) {
                count_one(&mut counts, model.classify_point(p.x, p.y, p.z));
            }
            Ok(())
        })?;
        return Ok(counts);
    };
    let compress = output
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("laz"));
    let header = output_header(&header, input, compress)?;
    let mut out = AtomicFile::create(output, force)?;
    let file = out.file().try_clone().map_err(|e| Error::io(output, e))?;
    let write_err = |e: las::Error| Error::bad_input(output, format!("cannot write LAS: {e}"));
    let mut writer = las::Writer::new(BufWriter::new(file), header).map_err(write_err)?;
    each(&mut |mut p| {
        if !filter.keeps(p.x, p.y) {
            return Ok(());
        }
        let c = count_one(&mut counts, model.classify_point(p.x, p.y, p.z));
        let code = new_class(u8::from(p.classification), c);
        p.classification = las::point::Classification::new(code).map_err(write_err)?;
        writer.write_point(p).map_err(write_err)
    })?;
    writer.close().map_err(write_err)?;
    drop(writer);
    out.commit()?;
    Ok(counts)
}

fn label_blocks_ply(
    input: &Path,
    output: Option<&Path>,
    model: &GroundModel,
    filter: &BlockFilter,
    force: bool,
) -> Result<GroundCounts> {
    let mut reader = orchard_io::CloudReader::open(input)?;
    let opts = orchard_io::write::WriteOptions {
        crs: reader.info().crs.clone(),
        classification: true,
        ..Default::default()
    };
    let mut writer = match output {
        Some(o) => Some(orchard_io::write::CloudWriter::create(o, &opts, force)?),
        None => None,
    };
    let mut counts = GroundCounts::default();
    let (mut chunk, mut kept, mut classes) = (
        orchard_core::cloud::PointChunk::default(),
        orchard_core::cloud::PointChunk::default(),
        Vec::new(),
    );
    while reader.read_chunk(orchard_io::reader::DEFAULT_CHUNK, &mut chunk)? > 0 {
        kept.clear();
        classes.clear();
        for i in 0..chunk.len() {
            let (x, y, z) = (chunk.x[i], chunk.y[i], chunk.z[i]);
            if !filter.keeps(x, y) {
                continue;
            }
            let c = count_one(&mut counts, model.classify_point(x, y, z));
            kept.push(x, y, z, chunk.rgb.get(i).copied());
            classes.push(new_class(CLASS_UNCLASSIFIED, c));
        }
        if let Some(w) = writer.as_mut() {
            w.write_chunk_with(&kept, Some(&classes), None)?;
        }
    }
    if let Some(w) = writer {
        w.finish()?;
    }
    Ok(counts)
}

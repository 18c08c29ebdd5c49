//! Writes a COPC file ([`crate::copc`]) from any LAS/LAZ cloud, in bounded memory.
//!
//! 1. The points are converted to point format 6, 7 or 8 (7 when the input has colour, 8 with
//!    near infrared) and spilled to a temporary file next to the output: every field keeps
//!    its value (coordinates as the same integers with the same scale and offset; scan angle
//!    rank in degrees becomes the 0.006° scan angle), extra bytes are kept, waveform packets
//!    are dropped.
//! 2. The points are counted in a 1024³ grid over the root cube (the cube around the points'
//!    bounds); a node is split while it holds more than `max_node_points`.
//! 3. Every point goes to the leaf under it or, with probability ∝ 4^level, to one of the
//!    leaf's ancestors, chosen by a hash of the point's index: each level then holds an even
//!    subsample of the cloud (what viewers draw when zoomed out), and the choice is the same
//!    on every run and thread count.
//! 4. Nodes are written in key order, one LAZ chunk each, in batches of at most
//!    `memory_bytes` of raw records, each batch compressed on every core.
//!
//! The output is LAS 1.4 with the COPC info VLR first, the LASzip VLR (variable-size chunks),
//! the input's other VLRs (CRS, extra bytes), then the chunks, the chunk table and the
//! hierarchy EVLR (one page holding every node, and every ancestor of one).

use crate::atomic::AtomicFile;
use crate::copc::{VoxelKey, HIERARCHY_RECORD_ID, USER_ID};
use crate::las::LasSource;
use crate::records::RecordFile;
use header::{
    copc_info, creation_date, header_bytes, hierarchy_page, vlr_bytes, write_start, HeaderFields,
    Vlrs,
};
use orchard_core::{Error, Result};
use rayon::prelude::*;
use std::collections::{BTreeMap, HashMap};
use std::io::{BufWriter, Seek, Write};
use std::path::Path;

/// Sizes of the standard point records by format 0–10, bytes.
const RECORD_LEN: [usize; 11] = [20, 28, 26, 34, 57, 63, 30, 36, 38, 59, 67];
/// Depth of the counting grid: 2^10 cells per axis over the root cube.
const GRID_DEPTH: i32 = 10;
/// Bytes of the LAS 1.4 header.
const HEADER_LEN: usize = 375;

/// How the octree is built.
#[derive(Debug, Clone, Copy)]
pub struct IndexOptions {
    /// A node holding more points than this (before its subsample moves up) is split.
    pub max_node_points: u64,
    /// Raw point records held in memory at once while writing nodes, bytes.
    pub memory_bytes: u64,
}

impl Default for IndexOptions {
    fn default() -> Self {
        IndexOptions {
            max_node_points: 100_000,
            memory_bytes: 512 << 20,
        }
    }
}

/// What `write_copc` wrote.
#[derive(Debug, Clone, serde::Serialize)]
pub struct IndexSummary {
    /// Points written.
    pub points: u64,
    /// Nodes holding points.
    pub nodes: usize,
    /// Deepest level (root = 0).
    pub max_level: i32,
    /// The point format written (6, 7 or 8).
    pub point_format: u8,
    /// The input's point format.
    pub input_point_format: u8,
    /// Passes over the spilled points while writing nodes (1 when all fit in memory).
    pub write_batches: usize,
    /// Bytes of the output.
    pub bytes: u64,
}

/// The COPC point format for an input format: colour → 7, near infrared → 8, else 6.
pub fn copc_format(input: u8) -> u8 {
    match input {
        2 | 3 | 5 | 7 => 7,
        8 | 10 => 8,
        _ => 6,
    }
}

/// One input record (format `from`, `extra` extra bytes at its end) as a record of format
/// `copc_format(from)`, appended to `out`.
fn convert(rec: &[u8], from: u8, extra: usize, out: &mut Vec<u8>) {
    let base = RECORD_LEN[from as usize];
    let tail = &rec[base..base + extra];
    if from >= 6 {
        // Same layout; formats 9 and 10 drop their waveform packet (29 bytes after the base).
        let keep = match from {
            9 => 30,
            10 => 38,
            _ => base,
        };
        out.extend_from_slice(&rec[..keep]);
        out.extend_from_slice(tail);
        return;
    }
    let (b14, b15) = (rec[14], rec[15]);
    let (ret, nret) = (b14 & 7, (b14 >> 3) & 7);
    let (scan_dir, edge) = ((b14 >> 6) & 1, b14 >> 7);
    let class = b15 & 31;
    let flags = (b15 >> 5) & 7; // synthetic, key-point, withheld: bits 0-2 in both layouts
    let angle = ((rec[16] as i8) as f64 / 0.006).round() as i16;
    let gps = match from {
        1 | 3 | 4 | 5 => &rec[20..28],
        _ => &[0u8; 8][..],
    };
    out.extend_from_slice(&rec[0..14]);
    out.push(ret | (nret << 4));
    out.push(flags | (scan_dir << 6) | (edge << 7));
    out.push(class);
    out.push(rec[17]); // user data
    out.extend_from_slice(&angle.to_le_bytes());
    out.extend_from_slice(&rec[18..20]); // point source id
    out.extend_from_slice(gps);
    match from {
        2 => out.extend_from_slice(&rec[20..26]),
        3 | 5 => out.extend_from_slice(&rec[28..34]),
        _ => {}
    }
    out.extend_from_slice(tail);
}

/// The root cube and the counting grid over it.
#[derive(Debug, Clone, Copy)]
struct Cube {
    min: [f64; 3],
    side: f64,
    so: [(f64, f64); 3],
}

impl Cube {
    /// The grid cell (x, y, z at [`GRID_DEPTH`]) of a raw record.
    #[inline]
    fn cell(&self, rec: &[u8]) -> [i32; 3] {
        let p = crate::las::record_xyz(rec, &self.so);
        let n = (1i32 << GRID_DEPTH) as f64;
        let c = |a: usize| {
            (((p[a] - self.min[a]) / self.side * n).floor() as i32).clamp(0, (1 << GRID_DEPTH) - 1)
        };
        [c(0), c(1), c(2)]
    }
}

/// Packs a key's x, y, z (each below 2^10) into one integer.
fn pack(c: [i32; 3]) -> u32 {
    (c[0] as u32) | ((c[1] as u32) << 10) | ((c[2] as u32) << 20)
}

/// The key of the node at `level` above a grid cell.
fn key_at(c: [i32; 3], level: i32) -> VoxelKey {
    let s = GRID_DEPTH - level;
    VoxelKey {
        level,
        x: c[0] >> s,
        y: c[1] >> s,
        z: c[2] >> s,
    }
}

/// The grid cell of a packed key ([`pack`]).
fn unpack(k: u32) -> [i32; 3] {
    [
        (k & 1023) as i32,
        ((k >> 10) & 1023) as i32,
        (k >> 20) as i32,
    ]
}

/// Where every point goes: the leaf depth of each grid cell, and the level thresholds.
struct Tree {
    cube: Cube,
    leaf_depth: HashMap<u32, u8>,
    /// `thresholds[d][l]`: a point under a leaf at depth d goes to level l when its hash,
    /// as a fraction of 2^64, is below this (cumulative 4^l / Σ 4^i).
    thresholds: Vec<Vec<u64>>,
}

impl Tree {
    fn new(cube: Cube, counts: &HashMap<u32, u64>, max_node_points: u64) -> Tree {
        // Points per node at every level, from the grid's counts.
        let mut per_level: Vec<HashMap<VoxelKey, u64>> =
            vec![HashMap::new(); GRID_DEPTH as usize + 1];
        for (&k, &n) in counts {
            let c = unpack(k);
            for (l, m) in per_level.iter_mut().enumerate() {
                *m.entry(key_at(c, l as i32)).or_default() += n;
            }
        }
        let leaf_depth = counts
            .keys()
            .map(|&k| {
                let c = unpack(k);
                let d = (0..GRID_DEPTH)
                    .find(|&l| per_level[l as usize][&key_at(c, l)] <= max_node_points)
                    .unwrap_or(GRID_DEPTH);
                (k, d as u8)
            })
            .collect();
        let thresholds = (0..=GRID_DEPTH)
            .map(|d| {
                let total: f64 = (0..=d).map(|l| 4f64.powi(l)).sum();
                let mut acc = 0.0;
                (0..=d)
                    .map(|l| {
                        acc += 4f64.powi(l) / total;
                        if l == d {
                            u64::MAX
                        } else {
                            (acc * u64::MAX as f64) as u64
                        }
                    })
                    .collect()
            })
            .collect();
        Tree {
            cube,
            leaf_depth,
            thresholds,
        }
    }

    /// The node of the point with index `i` and record `rec`.
    #[inline]
    fn node(&self, i: u64, rec: &[u8]) -> VoxelKey {
        let c = self.cube.cell(rec);
        let d = self
            .leaf_depth
            .get(&pack(c))
            .copied()
            .unwrap_or(GRID_DEPTH as u8) as usize;
        // A well-mixed 64-bit hash of the point index.
        let h = orchard_core::random::splitmix64(i);
        let level = self.thresholds[d].iter().position(|&t| h <= t).unwrap_or(d) as i32;
        key_at(c, level)
    }

    /// The nodes of the spilled records `recs` (records of `record_len` bytes, the first
    /// with index `first`), in record order; computed on every core.
    fn nodes(&self, first: u64, recs: &[u8], record_len: usize) -> Vec<VoxelKey> {
        recs.par_chunks(record_len)
            .enumerate()
            .map(|(i, r)| self.node(first + i as u64, r))
            .collect()
    }
}

/// Calls `f(first index, records)` for blocks of the spilled records, in order.
fn for_each_block(spill: &RecordFile, mut f: impl FnMut(u64, &[u8]) -> Result<()>) -> Result<()> {
    const BLOCK: u64 = 1 << 20;
    let mut buf = Vec::new();
    let mut first = 0;
    while first < spill.count() {
        let n = BLOCK.min(spill.count() - first);
        spill.read(first, n as usize, &mut buf)?;
        f(first, &buf)?;
        first += n;
    }
    Ok(())
}

/// What the spill pass learnt of the points.
struct Spilled {
    count: u64,
    /// Smallest and largest stored integer per axis.
    min: [i32; 3],
    max: [i32; 3],
    gps: [f64; 2],
    by_return: [u64; 15],
}

/// Pass 1: every input record converted and appended to `spill`.
fn spill_points(
    src: &mut LasSource,
    from: u8,
    extra: usize,
    spill: &mut impl Write,
    spill_path: &Path,
    progress: &dyn Fn(u64),
) -> Result<Spilled> {
    let mut s = Spilled {
        count: 0,
        min: [i32::MAX; 3],
        max: [i32::MIN; 3],
        gps: [f64::INFINITY, f64::NEG_INFINITY],
        by_return: [0; 15],
    };
    let in_len = src.las_header().point_format().len() as usize;
    let mut out = Vec::new();
    loop {
        let raw = src.read_raw_records(crate::reader::DEFAULT_CHUNK)?;
        if raw.is_empty() {
            break;
        }
        out.clear();
        for r in raw.chunks_exact(in_len) {
            let at = out.len();
            convert(r, from, extra, &mut out);
            let c = &out[at..];
            for a in 0..3 {
                let v = i32::from_le_bytes(c[a * 4..a * 4 + 4].try_into().unwrap_or([0; 4]));
                s.min[a] = s.min[a].min(v);
                s.max[a] = s.max[a].max(v);
            }
            let g = f64::from_le_bytes(c[22..30].try_into().unwrap_or([0; 8]));
            s.gps = [s.gps[0].min(g), s.gps[1].max(g)];
            let ret = (c[14] & 15) as usize;
            if (1..=15).contains(&ret) {
                s.by_return[ret - 1] += 1;
            }
            s.count += 1;
        }
        spill
            .write_all(&out)
            .map_err(|e| Error::io(spill_path, e))?;
        progress(s.count);
    }
    Ok(s)
}

/// Writes `input` (LAS or LAZ) as the COPC file `output`; an existing output is replaced only
/// with `force`. `progress` hears the points read so far (first pass).
pub fn write_copc(
    input: &Path,
    output: &Path,
    opts: &IndexOptions,
    force: bool,
    progress: &dyn Fn(u64),
) -> Result<IndexSummary> {
    if opts.max_node_points == 0 {
        return Err(Error::param("max_node_points", "must be at least 1"));
    }
    let mut src = LasSource::open(input, crate::reader::DEFAULT_CHUNK)?;
    let header = src.las_header().clone();
    let in_format = header
        .point_format()
        .to_u8()
        .map_err(|e| Error::bad_input(input, e.to_string()))?;
    let extra = header.point_format().extra_bytes as usize;
    let format = copc_format(in_format);
    let record_len = RECORD_LEN[format as usize] + extra;
    let mut out = AtomicFile::create(output, force)?;
    let dir = output
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let (spill_file, spilled) = spill_to_temp(&mut src, in_format, extra, dir, progress)?;
    let spill_path = spill_file.path().to_path_buf();
    drop(src);
    if spilled.count == 0 {
        return Err(Error::bad_input(
            input,
            "the cloud holds no point: a COPC file needs at least one",
        ));
    }
    let spill = RecordFile::open(&spill_path, 0, record_len, spilled.count)?;
    let (cube, center, halfsize) =
        root_cube(&spilled, crate::las::scale_offset(header.transforms()));
    let tree = Tree::new(
        cube,
        &cell_counts(&spill, &cube, record_len)?,
        opts.max_node_points,
    );
    let order = node_counts(&spill, &tree, record_len)?;
    let batches = batches(&order, record_len, opts.memory_bytes);

    // The file: header, VLRs, then the chunks.
    let laz_vlr = laz::LazVlrBuilder::default()
        .with_point_format(format, extra as u16)
        .map_err(|e| Error::bad_input(input, format!("cannot make the LASzip VLR: {e}")))?
        .with_variable_chunk_size()
        .build();
    let vlrs = Vlrs::new(&header, &laz_vlr, center, halfsize, output)?;
    let offset_to_points = (HEADER_LEN + vlrs.vlrs.len()) as u64;
    let file = out.file().try_clone().map_err(|e| Error::io(output, e))?;
    let mut w = BufWriter::with_capacity(1 << 22, file);
    let werr = |e: std::io::Error| Error::io(output, e);
    w.write_all(&[0u8; HEADER_LEN]).map_err(werr)?;
    w.write_all(&vlrs.vlrs).map_err(werr)?;
    w.write_all(&0i64.to_le_bytes()).map_err(werr)?; // offset of the chunk table, set below
    let nodes = NodeLayout {
        tree: &tree,
        order: &order,
        format,
        extra: extra as u16,
        record_len,
    };
    let (entries, table_at) = nodes.write_chunks(
        &spill,
        &batches,
        &laz_vlr,
        offset_to_points + 8,
        &mut w,
        output,
    )?;
    let start_of_evlrs = w.stream_position().map_err(werr)?;
    let (page, keys) = hierarchy_page(&entries);
    let hierarchy = vlr_bytes(USER_ID, HIERARCHY_RECORD_ID, "EPT hierarchy", &page, true);
    w.write_all(&hierarchy).map_err(werr)?;
    w.write_all(&vlrs.evlrs).map_err(werr)?;
    let end = w.stream_position().map_err(werr)?;

    // Back to the start: header, COPC info, chunk table offset.
    let info = copc_info(
        &entries,
        page.len(),
        center,
        halfsize,
        start_of_evlrs,
        &spilled,
    );
    let hf = HeaderFields {
        src: &header,
        created: creation_date(input)?,
        format,
        record_len: record_len as u16,
        offset_to_points: offset_to_points as u32,
        n_vlrs: vlrs.n_vlrs,
        spilled: &spilled,
        start_of_evlrs,
        n_evlrs: vlrs.n_evlrs,
        wkt: vlrs.wkt,
    };
    write_start(
        &mut w,
        &header_bytes(&hf),
        &info,
        offset_to_points,
        table_at,
    )
    .map_err(werr)?;
    drop(w);
    out.commit()?;
    Ok(IndexSummary {
        points: spilled.count,
        nodes: entries.len(),
        max_level: keys.iter().map(|k| k.level).max().unwrap_or(0),
        point_format: format,
        input_point_format: in_format,
        write_batches: batches.len(),
        bytes: end,
    })
}

/// Pass 1 into a new temporary file in `dir` (removed when the returned handle is dropped).
fn spill_to_temp(
    src: &mut LasSource,
    from: u8,
    extra: usize,
    dir: &Path,
    progress: &dyn Fn(u64),
) -> Result<(tempfile::NamedTempFile, Spilled)> {
    let spill_file = tempfile::NamedTempFile::new_in(dir).map_err(|e| Error::io(dir, e))?;
    let spill_path = spill_file.path().to_path_buf();
    let mut w = BufWriter::with_capacity(1 << 22, spill_file.as_file());
    let s = spill_points(src, from, extra, &mut w, &spill_path, progress)?;
    w.flush().map_err(|e| Error::io(&spill_path, e))?;
    drop(w);
    Ok((spill_file, s))
}

/// The root cube around the spilled points (scale and offset `so`), its centre and half
/// size: a little larger than the points' extent, so the largest point lies inside the last
/// cell.
fn root_cube(spilled: &Spilled, so: [(f64, f64); 3]) -> (Cube, [f64; 3], f64) {
    let lo: [f64; 3] = std::array::from_fn(|a| so[a].1 + so[a].0 * spilled.min[a] as f64);
    let hi: [f64; 3] = std::array::from_fn(|a| so[a].1 + so[a].0 * spilled.max[a] as f64);
    let half = (0..3).map(|a| (hi[a] - lo[a]) / 2.0).fold(0.0, f64::max);
    let halfsize = half * (1.0 + 1e-9) + so.iter().map(|s| s.0.abs()).fold(0.0, f64::max);
    let center: [f64; 3] = std::array::from_fn(|a| (lo[a] + hi[a]) / 2.0);
    let cube = Cube {
        min: std::array::from_fn(|a| center[a] - halfsize),
        side: 2.0 * halfsize,
        so,
    };
    (cube, center, halfsize)
}

/// Pass 2: points per grid cell (packed cell → count).
fn cell_counts(spill: &RecordFile, cube: &Cube, record_len: usize) -> Result<HashMap<u32, u64>> {
    let mut counts: HashMap<u32, u64> = HashMap::new();
    for_each_block(spill, |_, recs| {
        let cells: Vec<u32> = recs
            .par_chunks(record_len)
            .map(|r| pack(cube.cell(r)))
            .collect();
        for c in cells {
            *counts.entry(c).or_default() += 1;
        }
        Ok(())
    })?;
    Ok(counts)
}

/// Pass 3: points per node, in key order (the order the nodes are written in).
fn node_counts(spill: &RecordFile, tree: &Tree, record_len: usize) -> Result<Vec<(VoxelKey, u64)>> {
    let mut per_node: BTreeMap<VoxelKey, u64> = BTreeMap::new();
    for_each_block(spill, |first, recs| {
        for k in tree.nodes(first, recs, record_len) {
            *per_node.entry(k).or_default() += 1;
        }
        Ok(())
    })?;
    Ok(per_node.into_iter().collect())
}

/// The nodes of `order` (key, points) cut into runs whose raw records take at most
/// `memory_bytes` each (a single node larger than that is a run of its own).
fn batches(
    order: &[(VoxelKey, u64)],
    record_len: usize,
    memory_bytes: u64,
) -> Vec<std::ops::Range<usize>> {
    let mut batches = Vec::new();
    let mut start = 0;
    let mut bytes = 0u64;
    for (i, (_, n)) in order.iter().enumerate() {
        let b = n * record_len as u64;
        if i > start && bytes + b > memory_bytes {
            batches.push(start..i);
            start = i;
            bytes = 0;
        }
        bytes += b;
    }
    batches.push(start..order.len());
    batches
}

/// Where each node's points come from and how its chunk is made.
struct NodeLayout<'a> {
    tree: &'a Tree,
    /// The nodes in write order, with their point counts.
    order: &'a [(VoxelKey, u64)],
    format: u8,
    extra: u16,
    record_len: usize,
}

/// Per node: (offset of its chunk in the file, chunk bytes, points).
type Entries = BTreeMap<VoxelKey, (u64, i32, i32)>;

impl NodeLayout<'_> {
    /// Writes every node's chunk to `w` (starting at file offset `at`), one batch of nodes
    /// per pass over `spill`, then the chunk table; returns the entries and the table's
    /// offset. `output` names the file in errors.
    fn write_chunks(
        &self,
        spill: &RecordFile,
        batches: &[std::ops::Range<usize>],
        laz_vlr: &laz::LazVlr,
        mut at: u64,
        w: &mut impl Write,
        output: &Path,
    ) -> Result<(Entries, u64)> {
        let werr = |e: std::io::Error| Error::io(output, e);
        let mut table = laz::laszip::ChunkTable::with_capacity(self.order.len());
        let mut entries = Entries::new();
        let index_of: HashMap<VoxelKey, usize> = self
            .order
            .iter()
            .enumerate()
            .map(|(i, (k, _))| (*k, i))
            .collect();
        let record_len = self.record_len;
        for range in batches {
            let mut bufs: Vec<Vec<u8>> = self.order[range.clone()]
                .iter()
                .map(|(_, n)| Vec::with_capacity((n * record_len as u64) as usize))
                .collect();
            for_each_block(spill, |first, recs| {
                let keys = self.tree.nodes(first, recs, record_len);
                for (k, r) in keys.iter().zip(recs.chunks_exact(record_len)) {
                    let i = index_of[k];
                    if range.contains(&i) {
                        bufs[i - range.start].extend_from_slice(r);
                    }
                }
                Ok(())
            })?;
            let chunks: Vec<Result<Vec<u8>>> = bufs
                .par_iter()
                .map(|b| compress_node(b, self.format, self.extra, record_len, output))
                .collect();
            drop(bufs);
            for (i, c) in range.clone().zip(chunks) {
                let c = c?;
                let (key, n) = self.order[i];
                w.write_all(&c).map_err(werr)?;
                table.push(laz::laszip::ChunkTableEntry {
                    point_count: n,
                    byte_count: c.len() as u64,
                });
                entries.insert(key, (at, c.len() as i32, n as i32));
                at += c.len() as u64;
            }
        }
        table.write_to(&mut *w, laz_vlr).map_err(werr)?;
        w.flush().map_err(werr)?;
        Ok((entries, at))
    }
}

/// One node's raw records as one LAZ chunk.
fn compress_node(
    raw: &[u8],
    format: u8,
    extra: u16,
    record_len: usize,
    output: &Path,
) -> Result<Vec<u8>> {
    let n = (raw.len() / record_len) as u32;
    // A fixed chunk size of exactly the node's points: the compressor makes one chunk.
    let vlr = laz::LazVlrBuilder::default()
        .with_point_format(format, extra)
        .map_err(|e| Error::bad_input(output, format!("cannot make the LASzip VLR: {e}")))?
        .with_fixed_chunk_size(n.max(1))
        .build();
    let mut out = std::io::Cursor::new(Vec::new());
    laz::laszip::parallel::par_compress(&mut out, raw, &vlr)
        .map_err(|e| Error::bad_input(output, format!("cannot compress points: {e}")))?;
    Ok(out.into_inner())
}

mod header;

#[cfg(test)]
mod tests;

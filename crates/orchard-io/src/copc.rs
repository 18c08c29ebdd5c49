//! COPC (Cloud Optimized Point Cloud): a LAS 1.4 file of point format 6, 7 or 8 whose points
//! are LAZ chunks, one per node of an octree, found through a hierarchy EVLR. [`CopcFile`]
//! reads the hierarchy and the points of single nodes; [`CopcSource`] streams only the points
//! inside some rectangles, decompressing only the nodes that overlap them, so one block of a
//! 10⁸-point flight costs the nodes over that block, not the file. The writer is
//! [`crate::copc_write`].
//!
//! Every number the hierarchy holds is checked against the file before it is used: a node or
//! page that points outside the file is an error naming the node, never a read past the end.

use crate::las::{record_rgb, record_xyz, LasSource};
use orchard_core::cloud::{CloudInfo, PointChunk};
use orchard_core::{Error, Result};
use std::collections::HashSet;
use std::io::{Read, Seek, SeekFrom};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

/// The user id of the COPC VLRs.
pub const USER_ID: &str = "copc";
/// Record id of the COPC info VLR (the first VLR of the file).
pub const INFO_RECORD_ID: u16 = 1;
/// Record id of the hierarchy EVLR.
pub const HIERARCHY_RECORD_ID: u16 = 1000;
/// Bytes of the COPC info VLR's payload.
pub const INFO_LEN: usize = 160;
/// Bytes of one hierarchy entry: key (4 × i32), offset u64, byte size i32, point count i32.
pub const ENTRY_LEN: usize = 32;
/// The LASzip VLR's user id and record id.
pub const LASZIP_USER_ID: &str = "laszip encoded";
/// The LASzip VLR's record id.
pub const LASZIP_RECORD_ID: u16 = 22204;
/// At most this many hierarchy pages are followed (a loop of pages is an error, not a hang).
const MAX_PAGES: usize = 1 << 20;

/// One octree node: `level` 0 is the root cube; x, y, z count cubes of side
/// `2 · halfsize / 2^level` from the root's minimum corner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct VoxelKey {
    /// Depth in the octree (0 = root).
    pub level: i32,
    /// Column, from the root cube's minimum x.
    pub x: i32,
    /// Row, from the root cube's minimum y.
    pub y: i32,
    /// Layer, from the root cube's minimum z.
    pub z: i32,
}

impl VoxelKey {
    /// The root node.
    pub const ROOT: VoxelKey = VoxelKey {
        level: 0,
        x: 0,
        y: 0,
        z: 0,
    };

    /// The node one level up (the root's parent is the root).
    pub fn parent(&self) -> VoxelKey {
        if self.level == 0 {
            return *self;
        }
        VoxelKey {
            level: self.level - 1,
            x: self.x >> 1,
            y: self.y >> 1,
            z: self.z >> 1,
        }
    }
}

impl std::fmt::Display for VoxelKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}-{}-{}-{}", self.level, self.x, self.y, self.z)
    }
}

/// The COPC info VLR: the root cube and where the root hierarchy page lies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CopcInfo {
    /// Centre of the root cube, file units.
    pub center: [f64; 3],
    /// Half the side of the root cube, file units.
    pub halfsize: f64,
    /// Spacing between points at the root node (halved at every level), file units.
    pub spacing: f64,
    /// Absolute file offset of the root hierarchy page, bytes.
    pub root_hier_offset: u64,
    /// Size of the root hierarchy page, bytes.
    pub root_hier_size: u64,
    /// Smallest GPS time of any point.
    pub gpstime_minimum: f64,
    /// Largest GPS time of any point.
    pub gpstime_maximum: f64,
}

impl CopcInfo {
    /// The 160-byte payload (11 reserved u64 at the end).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(INFO_LEN);
        for v in self.center {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b.extend_from_slice(&self.halfsize.to_le_bytes());
        b.extend_from_slice(&self.spacing.to_le_bytes());
        b.extend_from_slice(&self.root_hier_offset.to_le_bytes());
        b.extend_from_slice(&self.root_hier_size.to_le_bytes());
        b.extend_from_slice(&self.gpstime_minimum.to_le_bytes());
        b.extend_from_slice(&self.gpstime_maximum.to_le_bytes());
        b.resize(INFO_LEN, 0);
        b
    }

    /// Parses the payload; `None` when it is shorter than 160 bytes.
    pub fn from_bytes(b: &[u8]) -> Option<CopcInfo> {
        if b.len() < INFO_LEN {
            return None;
        }
        let f = |i: usize| f64::from_le_bytes(b[i * 8..i * 8 + 8].try_into().unwrap_or([0; 8]));
        let u = |i: usize| u64::from_le_bytes(b[i * 8..i * 8 + 8].try_into().unwrap_or([0; 8]));
        Some(CopcInfo {
            center: [f(0), f(1), f(2)],
            halfsize: f(3),
            spacing: f(4),
            root_hier_offset: u(5),
            root_hier_size: u(6),
            gpstime_minimum: f(7),
            gpstime_maximum: f(8),
        })
    }

    /// The x-y rectangle a node covers, file units.
    pub fn node_area(&self, key: &VoxelKey) -> Area {
        let side = 2.0 * self.halfsize / f64::powi(2.0, key.level);
        let x0 = self.center[0] - self.halfsize + key.x as f64 * side;
        let y0 = self.center[1] - self.halfsize + key.y as f64 * side;
        Area {
            min: [x0, y0],
            max: [x0 + side, y0 + side],
        }
    }
}

/// An x-y rectangle (both edges included), file units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Area {
    /// Smallest x and y.
    pub min: [f64; 2],
    /// Largest x and y.
    pub max: [f64; 2],
}

impl Area {
    /// Whether the point lies inside (edges included).
    #[inline]
    pub fn contains(&self, x: f64, y: f64) -> bool {
        x >= self.min[0] && x <= self.max[0] && y >= self.min[1] && y <= self.max[1]
    }

    /// Whether two rectangles share any point.
    pub fn overlaps(&self, o: &Area) -> bool {
        self.min[0] <= o.max[0]
            && o.min[0] <= self.max[0]
            && self.min[1] <= o.max[1]
            && o.min[1] <= self.max[1]
    }

    /// Whether `o` lies wholly inside this rectangle.
    pub fn covers(&self, o: &Area) -> bool {
        self.min[0] <= o.min[0]
            && self.min[1] <= o.min[1]
            && o.max[0] <= self.max[0]
            && o.max[1] <= self.max[1]
    }

    /// The rectangle grown by `m` on every side.
    pub fn grown(&self, m: f64) -> Area {
        Area {
            min: [self.min[0] - m, self.min[1] - m],
            max: [self.max[0] + m, self.max[1] + m],
        }
    }
}

/// A node that holds points: where its LAZ chunk lies and how many points it holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Node {
    /// The node's key.
    pub key: VoxelKey,
    /// Absolute file offset of its LAZ chunk, bytes.
    pub offset: u64,
    /// Size of the chunk, bytes.
    pub byte_size: u64,
    /// Points in the chunk.
    pub point_count: u64,
}

/// What the fixed header of a COPC file says (the parts the node reader needs).
#[derive(Debug, Clone)]
struct CopcHeader {
    format: u8,
    record_len: u16,
    point_count: u64,
    scale_offset: [(f64, f64); 3],
}

/// A COPC file opened for reading by node.
#[derive(Debug)]
pub struct CopcFile {
    path: PathBuf,
    file: std::fs::File,
    info: CopcInfo,
    laz: laz::LazVlr,
    header: CopcHeader,
    /// Nodes holding points, in file order.
    nodes: Vec<Node>,
}

/// Reads `n` bytes at `at`, or an error naming the file and what was read.
fn read_at(
    file: &mut std::fs::File,
    path: &Path,
    at: u64,
    n: usize,
    what: &str,
) -> Result<Vec<u8>> {
    let mut buf = vec![0u8; n];
    file.seek(SeekFrom::Start(at))
        .and_then(|_| file.read_exact(&mut buf))
        .map_err(|e| Error::bad_input(path, format!("cannot read {what} at byte {at}: {e}")))?;
    Ok(buf)
}

fn u16_at(b: &[u8], o: usize) -> u16 {
    u16::from_le_bytes([b[o], b[o + 1]])
}
fn u32_at(b: &[u8], o: usize) -> u32 {
    u32::from_le_bytes(b[o..o + 4].try_into().unwrap_or([0; 4]))
}
fn u64_at(b: &[u8], o: usize) -> u64 {
    u64::from_le_bytes(b[o..o + 8].try_into().unwrap_or([0; 8]))
}
fn f64_at(b: &[u8], o: usize) -> f64 {
    f64::from_le_bytes(b[o..o + 8].try_into().unwrap_or([0; 8]))
}
fn i32_at(b: &[u8], o: usize) -> i32 {
    i32::from_le_bytes(b[o..o + 4].try_into().unwrap_or([0; 4]))
}

/// A NUL-padded fixed-width text field (a VLR's user id, a system identifier) as a string: the
/// bytes before the first NUL, as the las crate and LASlib read it (bytes after a NUL are not
/// part of the text, whatever they hold).
pub(crate) fn text(b: &[u8]) -> String {
    let end = b.iter().position(|&c| c == 0).unwrap_or(b.len());
    String::from_utf8_lossy(&b[..end]).into_owned()
}

impl CopcFile {
    /// Whether the file is a COPC (a LAS 1.4 file whose VLRs hold the COPC info record);
    /// false for anything else, including unreadable files (opening them tells why).
    pub fn is_copc(path: &Path) -> bool {
        let Ok(mut f) = std::fs::File::open(path) else {
            return false;
        };
        let mut h = [0u8; 375];
        if f.read_exact(&mut h).is_err() || &h[0..4] != b"LASF" || (h[24], h[25]) != (1, 4) {
            return false;
        }
        // The spec puts the info VLR first, right after the 375-byte header.
        let mut v = [0u8; 54];
        f.seek(SeekFrom::Start(u16_at(&h, 94) as u64)).is_ok()
            && f.read_exact(&mut v).is_ok()
            && text(&v[2..18]) == USER_ID
            && u16_at(&v, 18) == INFO_RECORD_ID
    }

    /// Opens a COPC file: header, COPC info and LASzip VLRs, and every hierarchy page, each
    /// checked against the file's size.
    pub fn open(path: &Path) -> Result<CopcFile> {
        let mut file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let file_len = file.metadata().map_err(|e| Error::io(path, e))?.len();
        let h = read_at(&mut file, path, 0, 375, "the LAS 1.4 header")?;
        if &h[0..4] != b"LASF" || (h[24], h[25]) != (1, 4) {
            return Err(Error::bad_input(
                path,
                "not a COPC file: COPC is LAS 1.4 (LASF signature, version 1.4)",
            ));
        }
        let header_size = u16_at(&h, 94) as u64;
        let offset_to_points = u32_at(&h, 96) as u64;
        let n_vlrs = u32_at(&h, 100);
        let format = h[104] & 0x3f;
        let record_len = u16_at(&h, 105);
        let point_count = u64_at(&h, 247);
        if !(6..=8).contains(&format) {
            return Err(Error::bad_input(
                path,
                format!("COPC needs point format 6, 7 or 8; the header says {format}"),
            ));
        }
        let scale_offset = [
            (f64_at(&h, 131), f64_at(&h, 155)),
            (f64_at(&h, 139), f64_at(&h, 163)),
            (f64_at(&h, 147), f64_at(&h, 171)),
        ];
        let (mut info, mut laz) = (None, None);
        let mut at = header_size;
        for _ in 0..n_vlrs {
            if at + 54 > offset_to_points {
                return Err(Error::bad_input(
                    path,
                    format!("VLR at byte {at} runs into the point data (offset {offset_to_points}): corrupt header"),
                ));
            }
            let v = read_at(&mut file, path, at, 54, "a VLR header")?;
            let len = u16_at(&v, 20) as u64;
            let (user, record) = (text(&v[2..18]), u16_at(&v, 18));
            if at + 54 + len > offset_to_points {
                return Err(Error::bad_input(
                    path,
                    format!("VLR {user}/{record} at byte {at} ({len} bytes) runs past the start of the point data ({offset_to_points})"),
                ));
            }
            if user == USER_ID && record == INFO_RECORD_ID {
                let b = read_at(&mut file, path, at + 54, len as usize, "the COPC info VLR")?;
                info = CopcInfo::from_bytes(&b);
            } else if user == LASZIP_USER_ID && record == LASZIP_RECORD_ID {
                let b = read_at(&mut file, path, at + 54, len as usize, "the LASzip VLR")?;
                laz =
                    Some(laz::LazVlr::from_buffer(&b).map_err(|e| {
                        Error::bad_input(path, format!("unreadable LASzip VLR: {e}"))
                    })?);
            }
            at += 54 + len;
        }
        let info = info
            .ok_or_else(|| Error::bad_input(path, "not a COPC file: no COPC info VLR (copc/1)"))?;
        let laz = laz.ok_or_else(|| {
            Error::bad_input(
                path,
                "COPC file without a LASzip VLR: its points cannot be decompressed",
            )
        })?;
        if !(info.halfsize.is_finite() && info.halfsize > 0.0)
            || info.center.iter().any(|c| !c.is_finite())
        {
            return Err(Error::bad_input(
                path,
                format!(
                    "COPC info: root cube centre {:?}, half size {}: corrupt",
                    info.center, info.halfsize
                ),
            ));
        }
        let header = CopcHeader {
            format,
            record_len,
            point_count,
            scale_offset,
        };
        let nodes = read_hierarchy(&mut file, path, &info, file_len, offset_to_points)?;
        let total: u64 = nodes.iter().map(|n| n.point_count).sum();
        if total != point_count {
            return Err(Error::bad_input(
                path,
                format!(
                    "the COPC hierarchy holds {total} points but the header says {point_count}"
                ),
            ));
        }
        Ok(CopcFile {
            path: path.to_path_buf(),
            file,
            info,
            laz,
            header,
            nodes,
        })
    }

    /// The COPC info VLR.
    pub fn info(&self) -> &CopcInfo {
        &self.info
    }

    /// Every node that holds points, in file order.
    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// The point format (6, 7 or 8).
    pub fn point_format(&self) -> u8 {
        self.header.format
    }

    /// Bytes per point record.
    pub fn record_len(&self) -> usize {
        self.header.record_len as usize
    }

    /// The header's point count.
    pub fn point_count(&self) -> u64 {
        self.header.point_count
    }

    /// The header's (scale, offset) per axis.
    pub fn scale_offset(&self) -> [(f64, f64); 3] {
        self.header.scale_offset
    }

    /// The nodes whose x-y square overlaps any of `areas`, in file order.
    pub fn nodes_overlapping(&self, areas: &[Area]) -> Vec<Node> {
        self.nodes
            .iter()
            .filter(|n| {
                let a = self.info.node_area(&n.key);
                areas.iter().any(|q| q.overlaps(&a))
            })
            .copied()
            .collect()
    }

    /// The compressed chunks of `nodes`, read in file order.
    fn read_chunks(&mut self, nodes: &[Node]) -> Result<Vec<Vec<u8>>> {
        nodes
            .iter()
            .map(|n| {
                let what = format!("the points of node {}", n.key);
                read_at(
                    &mut self.file,
                    &self.path,
                    n.offset,
                    n.byte_size as usize,
                    &what,
                )
            })
            .collect()
    }

    /// The raw point records (the file's format) of each of `nodes`, decompressed in parallel.
    pub fn read_nodes(&mut self, nodes: &[Node]) -> Result<Vec<Vec<u8>>> {
        use rayon::prelude::*;
        let chunks = self.read_chunks(nodes)?;
        let rec = self.record_len();
        let (laz, path) = (&self.laz, &self.path);
        nodes
            .par_iter()
            .zip(chunks.par_iter())
            .map(|(n, c)| decompress_node(path, laz, rec, n, c))
            .collect()
    }
}

/// The raw records of one node's LAZ chunk; a corrupt chunk (the decompressor may panic on
/// one) is an error naming the node.
fn decompress_node(
    path: &Path,
    laz: &laz::LazVlr,
    rec: usize,
    n: &Node,
    chunk: &[u8],
) -> Result<Vec<u8>> {
    let mut out = vec![0u8; n.point_count as usize * rec];
    let entry = laz::laszip::ChunkTableEntry {
        point_count: n.point_count,
        byte_count: n.byte_size,
    };
    let _quiet = crate::QuietPanics::new();
    let res = catch_unwind(AssertUnwindSafe(|| {
        laz::par_decompress(chunk, &mut out, laz, std::slice::from_ref(&entry))
    }));
    match res {
        Ok(Ok(())) => Ok(out),
        Ok(Err(e)) => Err(Error::bad_input(
            path,
            format!("cannot decompress the points of node {}: {e}", n.key),
        )),
        Err(_) => Err(Error::bad_input(
            path,
            format!(
                "cannot decompress the points of node {}: corrupt LAZ chunk",
                n.key
            ),
        )),
    }
}

/// Every hierarchy page from the root one on; the nodes holding points, sorted by offset.
fn read_hierarchy(
    file: &mut std::fs::File,
    path: &Path,
    info: &CopcInfo,
    file_len: u64,
    offset_to_points: u64,
) -> Result<Vec<Node>> {
    let mut nodes = Vec::new();
    let mut pages = vec![(
        info.root_hier_offset,
        info.root_hier_size,
        "the root hierarchy page".to_string(),
    )];
    let mut seen = HashSet::new();
    while let Some((at, size, what)) = pages.pop() {
        if !seen.insert(at) || seen.len() > MAX_PAGES {
            return Err(Error::bad_input(
                path,
                format!("{what} at byte {at} is reached twice: the COPC hierarchy has a loop"),
            ));
        }
        if size % ENTRY_LEN as u64 != 0 || at.checked_add(size).is_none_or(|end| end > file_len) {
            return Err(Error::bad_input(
                path,
                format!("{what} (bytes {at}..{}) lies outside the file ({file_len} bytes) or is not whole 32-byte entries: corrupt COPC hierarchy", at.saturating_add(size)),
            ));
        }
        let page = read_at(file, path, at, size as usize, &what)?;
        for e in page.chunks_exact(ENTRY_LEN) {
            let key = VoxelKey {
                level: i32_at(e, 0),
                x: i32_at(e, 4),
                y: i32_at(e, 8),
                z: i32_at(e, 12),
            };
            let (offset, byte_size, count) = (u64_at(e, 16), i32_at(e, 24), i32_at(e, 28));
            let bad = |why: String| {
                Error::bad_input(path, format!("COPC hierarchy entry of node {key}: {why}"))
            };
            if !(0..=31).contains(&key.level)
                || [key.x, key.y, key.z]
                    .iter()
                    .any(|&c| c < 0 || (c as i64) >= 1i64 << key.level)
            {
                return Err(bad("the key lies outside the root cube".into()));
            }
            let end = offset.checked_add(byte_size.max(0) as u64);
            let outside =
                byte_size < 0 || offset < offset_to_points || end.is_none_or(|e| e > file_len);
            match count {
                -1 => {
                    if outside {
                        return Err(bad(format!("its hierarchy page (bytes {offset}..+{byte_size}) lies outside the file ({file_len} bytes)")));
                    }
                    pages.push((
                        offset,
                        byte_size as u64,
                        format!("the hierarchy page of node {key}"),
                    ));
                }
                0 => {}
                c if c < -1 => return Err(bad(format!("point count {c}"))),
                c => {
                    if outside || byte_size == 0 {
                        return Err(bad(format!("its {c} points (bytes {offset}..+{byte_size}) lie outside the file's point data ({offset_to_points}..{file_len})")));
                    }
                    nodes.push(Node {
                        key,
                        offset,
                        byte_size: byte_size as u64,
                        point_count: c as u64,
                    });
                }
            }
        }
    }
    nodes.sort_by_key(|n| n.offset);
    Ok(nodes)
}

/// How many points a [`CopcSource`] decompresses at once (whole nodes, at least one).
const BATCH_POINTS: u64 = 1 << 20;

/// A COPC cloud streamed in chunks: only the points inside `areas`, read from the nodes that
/// overlap them (in file order, each node's points in their stored order).
pub struct CopcSource {
    copc: CopcFile,
    /// What the file says of itself (as a LAS/LAZ reader of the whole file reports it).
    info: CloudInfo,
    areas: Vec<Area>,
    /// The overlapping nodes not read yet, in file order (reversed: next at the end).
    todo: Vec<Node>,
    rgb_offset: Option<usize>,
    /// Points decompressed so far (all of each node's points, before the area test).
    decoded: u64,
}

impl CopcSource {
    /// Opens a COPC file for the points inside `areas`.
    pub fn open(path: &Path, areas: &[Area]) -> Result<CopcSource> {
        let copc = CopcFile::open(path)?;
        // The same description (colour depth included) as the LAZ reader gives for the file.
        let info = LasSource::open(path, crate::reader::DEFAULT_CHUNK)?
            .info()
            .clone();
        let mut todo = copc.nodes_overlapping(areas);
        todo.reverse();
        let rgb_offset = matches!(copc.point_format(), 7 | 8).then_some(30);
        Ok(CopcSource {
            copc,
            info,
            areas: areas.to_vec(),
            todo,
            rgb_offset,
            decoded: 0,
        })
    }

    /// What the file says of itself.
    pub fn info(&self) -> &CloudInfo {
        &self.info
    }

    /// The underlying file.
    pub fn file(&self) -> &CopcFile {
        &self.copc
    }

    /// Points decompressed so far (whole nodes), for reports of what a query cost.
    pub fn points_decoded(&self) -> u64 {
        self.decoded
    }

    /// Reads the next nodes' points inside the areas into `out` (cleared first); 0 at the end.
    pub fn read_chunk(&mut self, max: usize, out: &mut PointChunk) -> Result<usize> {
        out.clear();
        while out.is_empty() && !self.todo.is_empty() {
            let mut batch = Vec::new();
            let mut n = 0;
            while let Some(node) = self.todo.last() {
                if !batch.is_empty() && n + node.point_count > (max as u64).clamp(1, BATCH_POINTS) {
                    break;
                }
                n += node.point_count;
                batch.extend(self.todo.pop());
            }
            self.decoded += n;
            let raws = self.copc.read_nodes(&batch)?;
            let so = self.copc.scale_offset();
            let rec = self.copc.record_len();
            for raw in &raws {
                for r in raw.chunks_exact(rec) {
                    let [x, y, z] = record_xyz(r, &so);
                    if self.areas.iter().any(|q| q.contains(x, y)) {
                        out.push(x, y, z, self.rgb_offset.map(|o| record_rgb(r, o)));
                    }
                }
            }
        }
        Ok(out.len())
    }
}

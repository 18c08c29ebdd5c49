//! One way to read any cloud: [`CloudReader::open`] picks LAS/LAZ/COPC or PLY by content and
//! streams chunks of points; a 10⁸-point file is never held whole in memory.

use super::las::LasSource;
use super::ply::PlySource;
use orchard_core::cloud::{CloudInfo, PointChunk};
use orchard_core::{Error, Result};
use std::io::Read;
use std::path::Path;

/// The point records of a cloud that has them (uncompressed LAS, binary PLY without lists).
pub enum CloudRecords {
    /// LAS point records.
    Las(super::las::LasRecords),
    /// PLY vertex records.
    Ply(super::ply::PlyRecords),
}

/// Points per chunk: large enough to amortise decoding, small enough to bound memory (~40 MB).
pub const DEFAULT_CHUNK: usize = 1 << 20;

/// A cloud file opened for chunked reading.
pub enum CloudReader {
    /// LAS, LAZ or COPC.
    Las(Box<LasSource>),
    /// Stanford PLY.
    Ply(Box<PlySource>),
    /// A COPC file read by octree node: only the points inside some rectangles.
    Copc(Box<super::copc::CopcSource>),
}

impl CloudReader {
    /// Opens a cloud, deciding the format from the file's first bytes (not its extension).
    pub fn open(path: &Path) -> Result<Self> {
        Self::open_with_chunk(path, DEFAULT_CHUNK)
    }

    /// Opens a cloud with a given chunk size (points).
    pub fn open_with_chunk(path: &Path, chunk: usize) -> Result<Self> {
        let mut magic = [0u8; 4];
        let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let n = f.read(&mut magic).map_err(|e| Error::io(path, e))?;
        match &magic[..n] {
            b"LASF" => Ok(CloudReader::Las(Box::new(LasSource::open(path, chunk)?))),
            [b'p', b'l', b'y', ..] => Ok(CloudReader::Ply(Box::new(PlySource::open(path, chunk)?))),
            _ => Err(Error::bad_input(
                path,
                "unknown cloud format: expected LAS/LAZ (LASF signature) or PLY",
            )),
        }
    }

    /// Opens a cloud for the points inside `areas` (x-y rectangles, file units): a COPC file
    /// decompresses only the octree nodes that overlap them and yields only the points inside;
    /// any other cloud is read whole, as [`CloudReader::open`] does (the caller filters).
    pub fn open_within(path: &Path, areas: &[super::copc::Area]) -> Result<Self> {
        if super::copc::CopcFile::is_copc(path) {
            let src = super::copc::CopcSource::open(path, areas)?;
            return Ok(CloudReader::Copc(Box::new(src)));
        }
        Self::open(path)
    }

    /// The number of points a cloud declares, for progress bars: read from a LAS header without
    /// decoding points, else by opening the file.
    pub fn point_count(path: &Path) -> Result<u64> {
        match super::las::header_point_count(path) {
            Some(n) => Ok(n),
            None => Ok(Self::open(path)?.info().point_count),
        }
    }

    /// What the file says of itself.
    pub fn info(&self) -> &CloudInfo {
        match self {
            CloudReader::Las(s) => s.info(),
            CloudReader::Ply(s) => s.info(),
            CloudReader::Copc(s) => s.info(),
        }
    }

    /// Reads the next chunk (up to `max` points) into `out`, cleared first; 0 at the end.
    pub fn read_chunk(&mut self, max: usize, out: &mut PointChunk) -> Result<usize> {
        match self {
            CloudReader::Las(s) => s.read_chunk(max, out),
            CloudReader::Ply(s) => s.read_chunk(max, out),
            CloudReader::Copc(s) => s.read_chunk(max, out),
        }
    }

    /// The fixed-size point records of an uncompressed LAS or a binary PLY (without list
    /// properties), for one-pass parallel readers; `None` for LAZ/COPC and ascii PLY.
    pub fn records(&self) -> Result<Option<CloudRecords>> {
        Ok(match self {
            CloudReader::Las(s) => s.records()?.map(CloudRecords::Las),
            CloudReader::Ply(s) => s.records()?.map(CloudRecords::Ply),
            CloudReader::Copc(_) => None,
        })
    }

    /// Reads the whole cloud into one chunk: for small files and tests only.
    pub fn read_all(path: &Path) -> Result<(CloudInfo, PointChunk)> {
        let mut r = Self::open(path)?;
        let mut all = PointChunk::default();
        let mut chunk = PointChunk::default();
        while r.read_chunk(DEFAULT_CHUNK, &mut chunk)? > 0 {
            all.x.extend_from_slice(&chunk.x);
            all.y.extend_from_slice(&chunk.y);
            all.z.extend_from_slice(&chunk.z);
            all.rgb.extend_from_slice(&chunk.rgb);
        }
        Ok((r.info().clone(), all))
    }
}

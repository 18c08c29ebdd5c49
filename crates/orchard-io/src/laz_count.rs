//! The points a chunked LAZ file holds beyond its header's point count, from its chunk table
//! (read without decompressing a point): laspy and PDAL read only the declared points, so a
//! stale header silently drops the rest unless the reader says so.
//!
//! The chunk table (at the offset stored in the first 8 bytes of the point data) lists every
//! chunk's byte size and, for variable-size chunks, its point count: the total is then exact.
//! With fixed-size chunks of `c` points, `k` chunks hold more than `c·(k−1)` points, which is
//! the bound checked. Files without a table (point-wise LAZ, streamed writers) are not checked.

use std::io::{Read, Seek, SeekFrom};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

/// Points found beyond the header's count.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Beyond {
    /// How many more points the data hold (a lower bound unless `exact`).
    pub more: u64,
    /// The chunk table counts every point (variable-size chunks).
    pub exact: bool,
    /// Chunks in the table.
    pub chunks: u64,
}

/// Where the LAZ header fields this check needs live.
pub(crate) struct LazLayout {
    /// Header size, bytes (the VLRs start there).
    pub header_size: u64,
    /// Number of VLRs.
    pub n_vlrs: u32,
    /// Start of the point data, bytes.
    pub data_offset: u64,
    /// The header's point count.
    pub declared: u64,
}

/// The laszip VLR's data, if the file has one.
pub(crate) fn laszip_vlr(f: &mut std::fs::File, l: &LazLayout) -> Option<Vec<u8>> {
    laszip_vlr_at(f, l).map(|(_, data)| data)
}

/// The laszip VLR's data and where in the file it starts (bytes), if the file has one.
pub(crate) fn laszip_vlr_at(f: &mut std::fs::File, l: &LazLayout) -> Option<(u64, Vec<u8>)> {
    let mut pos = l.header_size;
    for _ in 0..l.n_vlrs {
        let mut head = [0u8; 54];
        f.seek(SeekFrom::Start(pos)).ok()?;
        f.read_exact(&mut head).ok()?;
        let user = crate::copc::text(&head[2..18]);
        let record_id = u16::from_le_bytes([head[18], head[19]]);
        let len = u16::from_le_bytes([head[20], head[21]]) as u64;
        if user == "laszip encoded" && record_id == 22204 {
            let mut data = vec![0u8; len as usize];
            f.read_exact(&mut data).ok()?;
            return Some((pos + 54, data));
        }
        pos += 54 + len;
        if pos > l.data_offset {
            return None;
        }
    }
    None
}

/// The points beyond the header's count, or `None` when there are none or the file cannot
/// tell (no chunk table, a corrupt one: reading the points reports those).
pub(crate) fn points_beyond_header(path: &Path, l: &LazLayout) -> Option<Beyond> {
    let mut f = std::fs::File::open(path).ok()?;
    let file_len = f.metadata().ok()?.len();
    let data = laszip_vlr(&mut f, l)?;
    // compressor 2 (point-wise chunked) and 3 (layered chunked) have a chunk table
    let compressor = u16::from_le_bytes([*data.first()?, *data.get(1)?]);
    if !(compressor == 2 || compressor == 3) {
        return None;
    }
    let vlr = laz::LazVlr::from_buffer(&data).ok()?;
    let table_at = chunk_table_at(&mut f, l.data_offset, file_len)?;
    let first_chunk = l.data_offset + 8;
    let chunks = declared_chunks(&mut f, table_at)?;
    // every chunk takes at least one byte of point data: a larger count is corrupt (and would
    // make the table reader allocate by it)
    if chunks == 0 || chunks > table_at.saturating_sub(first_chunk) {
        return None;
    }
    f.seek(SeekFrom::Start(l.data_offset)).ok()?;
    let quiet = crate::QuietPanics::new();
    let table = catch_unwind(AssertUnwindSafe(|| {
        laz::laszip::ChunkTable::read_from(&mut f, &vlr)
    }));
    drop(quiet);
    let table = table.ok()?.ok()?;
    let entries = table.as_ref();
    if entries.len() as u64 != chunks {
        return None;
    }
    if vlr.uses_variable_size_chunks() {
        // A chunk of more than u32::MAX points is a corrupt count (the table stores i32
        // differences): the table cannot tell then.
        if entries.iter().any(|e| e.point_count > u64::from(u32::MAX)) {
            return None;
        }
        let total = entries
            .iter()
            .fold(0u64, |t, e| t.saturating_add(e.point_count));
        (total > l.declared).then(|| Beyond {
            more: total - l.declared,
            exact: true,
            chunks,
        })
    } else {
        let at_least = u64::from(vlr.chunk_size())
            .saturating_mul(chunks - 1)
            .saturating_add(1);
        (at_least > l.declared).then(|| Beyond {
            more: at_least - l.declared,
            exact: false,
            chunks,
        })
    }
}

/// Where the chunk table starts, found as the laz crate finds it: the offset in the first 8
/// bytes of the point data, else (a writer that could not go back) in the file's last 8 bytes;
/// `None` when neither is a position after the point data's start inside the file.
pub(crate) fn chunk_table_at(
    f: &mut std::fs::File,
    data_offset: u64,
    file_len: u64,
) -> Option<u64> {
    let mut read_i64 = |at: u64| -> Option<i64> {
        let mut word = [0u8; 8];
        f.seek(SeekFrom::Start(at)).ok()?;
        f.read_exact(&mut word).ok()?;
        Some(i64::from_le_bytes(word))
    };
    let mut table_at = read_i64(data_offset)?;
    if table_at <= data_offset as i64 {
        table_at = read_i64(file_len.checked_sub(8)?)?;
    }
    (table_at > data_offset as i64 && table_at as u64 + 8 <= file_len).then_some(table_at as u64)
}

/// The number of chunks the chunk table at `table_at` declares (the u32 after its version).
pub(crate) fn declared_chunks(f: &mut std::fs::File, table_at: u64) -> Option<u64> {
    let mut n = [0u8; 4];
    f.seek(SeekFrom::Start(table_at + 4)).ok()?;
    f.read_exact(&mut n).ok()?;
    Some(u32::from_le_bytes(n) as u64)
}

/// The warning for points beyond the header's count of LAZ file `path`.
pub(crate) fn warning(path: &Path, declared: u64, b: Beyond) -> String {
    format!(
        "{}: the header declares {declared} points but its compressed data hold {}{} more ({} chunks in its chunk table); only the declared {declared} are read (as laspy and PDAL do); if the header is stale, rewrite it (e.g. las2las or PDAL)",
        path.display(),
        if b.exact { "" } else { "at least " },
        b.more,
        b.chunks
    )
}

//! Checks of a LAZ file's laszip VLR and chunk table before the laz crate sees them.
//!
//! The laz decompressor allocates by what these say: a buffer of `chunk_size × point size` bytes
//! for the last chunk, a table of `number_of_chunks` entries, a buffer for the largest chunk of a
//! variable-size table. A corrupt or hostile file (a few hundred bytes with a chunk size of 4·10⁹
//! points) would make it ask for tens of gigabytes and abort the process, or decode millions of
//! points of garbage. Each number is checked here against the file's size and point count, and a
//! file that cannot be right is an error naming the file and the number.

use super::RawHeader;
use crate::laz_count::{chunk_table_at, declared_chunks, laszip_vlr, LazLayout};
use laz::laszip::ChunkTable;
use laz::LazVlr;
use orchard_core::{Error, Result};
use std::fs::File;
use std::io::{Seek, SeekFrom};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

/// The most a chunk larger than the whole file's point count may decompress to, bytes: the
/// decompressor fills a buffer of the declared chunk size until the data ends, so beyond this a
/// wrong chunk size costs memory and time out of all proportion to the file.
const MAX_OVERSIZED_CHUNK_BYTES: u64 = 64 << 20;

/// The most one chunk of a variable-size chunk table may decompress to, bytes (writers make
/// chunks of 50 000 to a few hundred thousand points, a few MB).
const MAX_CHUNK_BYTES: u64 = 1 << 30;

/// The smallest a compressed chunk can be, bytes (a layered chunk starts with its 4-byte point
/// count; a point-wise one with a raw first point).
const MIN_CHUNK_BYTES: u64 = 4;

/// Checks the laszip VLR and the chunk table of the compressed file at `path` (header `h`,
/// `file_len` bytes). Returns nothing when they are plausible; the laz crate reads them again.
pub(super) fn check(path: &Path, h: &RawHeader, file_len: u64) -> Result<()> {
    let mut f = File::open(path).map_err(|e| Error::io(path, e))?;
    let layout = LazLayout {
        header_size: h.header_size as u64,
        n_vlrs: h.n_vlrs,
        data_offset: h.offset_to_points as u64,
        declared: h.n_points,
    };
    let Some(data) = laszip_vlr(&mut f, &layout) else {
        // No laszip VLR: the las crate names the problem.
        return Ok(());
    };
    let vlr = LazVlr::from_buffer(&data)
        .map_err(|e| Error::bad_input(path, format!("corrupt laszip VLR: {e}")))?;
    // Summed here in u64: the laz crate's `items_size` sums in u16, which overflows on a
    // corrupt VLR (a panic where overflow checks are on, a wrong size where they are not).
    let items_size: u64 = vlr.items().iter().map(|i| u64::from(i.size())).sum();
    if items_size != h.record_len as u64 {
        return Err(Error::bad_input(
            path,
            format!(
                "the laszip VLR's items make {}-byte points but the header says {} bytes: corrupt LAZ header",
                items_size, h.record_len
            ),
        ));
    }
    // The laz crate decodes each item by its type's own size, whatever size the VLR declares, so
    // a mismatch would put every later field (a layered chunk's layer sizes among them) at the
    // wrong bytes.
    if let Some(item) = vlr
        .items()
        .iter()
        .find(|i| item_type_size(i).is_some_and(|n| n != i.size()))
    {
        return Err(Error::bad_input(
            path,
            format!(
                "the laszip VLR declares a {:?} item of {} bytes, but that item is {} bytes: \
                 corrupt laszip VLR",
                item.item_type(),
                item.size(),
                item_type_size(item).unwrap_or(0)
            ),
        ));
    }
    // The compressor type, the VLR's first u16: 2 point-wise chunked, 3 layered chunked (0 and
    // 1, uncompressed and the legacy point-wise coder, have no chunks).
    let compressor = u16::from_le_bytes([data[0], data[1]]);
    // The point-wise coder (LASzip 1.x) predates LAS 1.4's layered items, which only the
    // layered compressor writes; the laz crate would read layer sizes from the point-wise
    // stream and allocate by them.
    if compressor == 1 {
        if let Some(item) = vlr.items().iter().find(|i| item_layers(i).is_some()) {
            return Err(Error::bad_input(
                path,
                format!(
                    "the laszip VLR names the point-wise compressor (LASzip 1.x) with a {:?} \
                     item, which only the layered compressor writes: corrupt laszip VLR",
                    item.item_type()
                ),
            ));
        }
    }
    if !matches!(compressor, 2 | 3) {
        return Ok(());
    }
    let record = h.record_len as u64;
    let fixed = (!vlr.uses_variable_size_chunks()).then(|| vlr.chunk_size() as u64);
    if let Some(size) = fixed {
        if size > h.n_points && size * record > MAX_OVERSIZED_CHUNK_BYTES {
            return Err(Error::bad_input(
                path,
                format!(
                    "the laszip VLR's chunk size of {size} points ({} MB decompressed) exceeds the \
                     header's {} points: corrupt LAZ header",
                    size * record / 1_000_000,
                    h.n_points
                ),
            ));
        }
    }
    let data_start = h.offset_to_points as u64;
    let Some(chunks) =
        chunk_table_at(&mut f, data_start, file_len).and_then(|at| declared_chunks(&mut f, at))
    else {
        return truncated_table(&mut f, path, data_start, file_len);
    };
    // The header's point count may be stale (a warning elsewhere), so only the data's size
    // bounds the chunk count: the table reader allocates an entry per declared chunk.
    let data_bytes = file_len.saturating_sub(data_start);
    let most = data_bytes / MIN_CHUNK_BYTES;
    if chunks > most {
        return Err(Error::bad_input(
            path,
            format!(
                "the LAZ chunk table lists {chunks} chunks but {data_bytes} bytes of point data \
                 fit at most {most}: corrupt chunk table"
            ),
        ));
    }
    f.seek(SeekFrom::Start(data_start))
        .map_err(|e| Error::io(path, e))?;
    // The table's entries are arithmetic-coded: garbage there makes the laz crate's decoder
    // index past its symbol tables and panic, which is contained here as a corrupt table.
    let read = {
        let _quiet = crate::QuietPanics::new();
        catch_unwind(AssertUnwindSafe(|| ChunkTable::read_from(&mut f, &vlr)))
    };
    let table = match read {
        Ok(table) => {
            table.map_err(|e| Error::bad_input(path, format!("corrupt LAZ chunk table: {e}")))?
        }
        Err(_) => {
            return Err(Error::bad_input(
                path,
                "corrupt LAZ chunk table: its compressed entries do not decode",
            ))
        }
    };
    check_byte_counts(path, data_bytes, &table)?;
    if compressor == 3 {
        check_layers(&mut f, path, &vlr, record, data_start, file_len, &table)?;
    }
    if fixed.is_none() {
        if let Some((k, e)) = table
            .as_ref()
            .iter()
            .enumerate()
            .find(|(_, e)| e.point_count.saturating_mul(record) > MAX_CHUNK_BYTES)
        {
            return Err(Error::bad_input(
                path,
                format!(
                    "LAZ chunk {k} declares {} points ({} MB decompressed): corrupt chunk table",
                    e.point_count,
                    e.point_count.saturating_mul(record) / 1_000_000
                ),
            ));
        }
    }
    Ok(())
}

/// Explains a chunk table that [`chunk_table_at`] did not find: when the offset at the start of
/// the point data lies past the end of the file, the file was cut short (an incomplete download
/// or copy), which the laz crate would report only as "failed to fill whole buffer". Any other
/// case is left to the laz crate.
fn truncated_table(f: &mut File, path: &Path, data_start: u64, file_len: u64) -> Result<()> {
    use std::io::Read;
    let mut word = [0u8; 8];
    let read = f
        .seek(SeekFrom::Start(data_start))
        .and_then(|_| f.read_exact(&mut word));
    let at = i64::from_le_bytes(word);
    if read.is_ok() && at > data_start as i64 && (at as u64).saturating_add(8) > file_len {
        return Err(Error::bad_input(
            path,
            format!(
                "truncated: the LAZ chunk table should start at byte {at} but the file ends at \
                 byte {file_len} (an incomplete download or copy?)"
            ),
        ));
    }
    Ok(())
}

/// Checks that the chunks' compressed sizes in `table` fit in the `data_bytes` bytes of the
/// file after the header and VLRs: the parallel decompressor reads the chunks it decodes in one
/// buffer of their summed byte counts, so a corrupt count (up to 4 GB each) is an allocation of
/// that size from a file of a few hundred bytes.
fn check_byte_counts(path: &Path, data_bytes: u64, table: &ChunkTable) -> Result<()> {
    // The chunks follow the 8-byte chunk-table offset.
    let room = data_bytes.saturating_sub(8);
    let claimed = table
        .as_ref()
        .iter()
        .fold(0u64, |t, e| t.saturating_add(e.byte_count));
    if claimed > room {
        return Err(Error::bad_input(
            path,
            format!(
                "the LAZ chunk table's {} chunks claim {claimed} compressed bytes but the file \
                 holds {room} bytes of point data: corrupt chunk table",
                table.as_ref().len()
            ),
        ));
    }
    Ok(())
}

/// The size every item of this type has, bytes (LAS 1.4 R15 and the laszip format); `None` for
/// the byte items, whose size is their declared one.
fn item_type_size(item: &laz::LazItem) -> Option<u16> {
    use laz::LazItemType as T;
    match item.item_type() {
        T::Point10 => Some(20),
        T::GpsTime => Some(8),
        T::RGB12 | T::RGB14 => Some(6),
        T::WavePacket13 | T::WavePacket14 => Some(29),
        T::Point14 => Some(30),
        T::RGBNIR14 => Some(8),
        T::Byte(_) | T::Byte14(_) => None,
    }
}

/// The layers of one item of a layered (LAS 1.4) laszip VLR, `None` for an item the layered
/// coder does not have.
fn item_layers(item: &laz::LazItem) -> Option<u64> {
    use laz::LazItemType as T;
    match item.item_type() {
        T::Point14 => Some(9),
        T::RGB14 | T::WavePacket14 => Some(1),
        T::RGBNIR14 => Some(2),
        T::Byte14(n) => Some(u64::from(n)),
        _ => None,
    }
}

/// Checks each chunk of a layered LAZ file: a chunk starts with one raw point, its point count
/// and the byte size of every layer (u32 each), which the laz crate allocates before reading
/// them. Their sum must fit in the chunk (its byte count in `table`, and the file).
fn check_layers(
    f: &mut File,
    path: &Path,
    vlr: &LazVlr,
    record: u64,
    data_start: u64,
    file_len: u64,
    table: &ChunkTable,
) -> Result<()> {
    use std::io::Read;
    let Some(layers) = vlr
        .items()
        .iter()
        .map(item_layers)
        .try_fold(0u64, |t, n| Some(t + n?))
    else {
        return Ok(());
    };
    let head = record + 4 + 4 * layers;
    let mut sizes = vec![0u8; (4 * layers) as usize];
    // The first chunk follows the 8-byte chunk-table offset.
    let mut at = data_start + 8;
    for (k, entry) in table.as_ref().iter().enumerate() {
        let room = entry.byte_count.min(file_len.saturating_sub(at));
        if room < head {
            // A chunk too short for its own head: the laz crate reports the read.
            break;
        }
        f.seek(SeekFrom::Start(at + record + 4))
            .map_err(|e| Error::io(path, e))?;
        f.read_exact(&mut sizes).map_err(|e| Error::io(path, e))?;
        let claimed: u64 = sizes
            .chunks_exact(4)
            .map(|b| u64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]])))
            .sum();
        if claimed > room - head {
            return Err(Error::bad_input(
                path,
                format!(
                    "LAZ chunk {k}'s layers claim {claimed} bytes but the chunk holds {} after \
                     its first point and layer sizes: corrupt chunk",
                    room - head
                ),
            ));
        }
        at = at.saturating_add(entry.byte_count);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use crate::write::{write_cloud, WriteOptions};
    use orchard_core::cloud::PointChunk;
    use std::path::{Path, PathBuf};

    /// A LAZ of `n` coloured points, written by our own writer.
    fn small_laz(dir: &Path, n: usize) -> PathBuf {
        small_laz_as(dir, n, WriteOptions::default().point_format)
    }

    /// The same in point format `format` (7: LAS 1.4, layered compression).
    fn small_laz_as(dir: &Path, n: usize, format: crate::write::LasPointFormat) -> PathBuf {
        let mut pts = PointChunk::default();
        for i in 0..n {
            let f = i as f64;
            pts.push(f * 0.01, 5.0 - f * 0.02, f * 0.003, Some([i as u16, 7, 9]));
        }
        let path = dir.join("cloud.laz");
        let opts = WriteOptions {
            scale: [0.001; 3],
            point_format: format,
            ..Default::default()
        };
        write_cloud(&path, &pts, &opts, false).unwrap();
        path
    }

    /// The byte offset of the laszip VLR's payload in a LAS file's bytes.
    fn laszip_payload(b: &[u8]) -> usize {
        let u16_at = |o: usize| u16::from_le_bytes([b[o], b[o + 1]]) as usize;
        let n_vlrs = u32::from_le_bytes(b[100..104].try_into().unwrap());
        let mut at = u16_at(94);
        for _ in 0..n_vlrs {
            if &b[at + 2..at + 16] == b"laszip encoded" {
                return at + 54;
            }
            at += 54 + u16_at(at + 20);
        }
        panic!("no laszip VLR");
    }

    /// The start of the point data in a LAS file's bytes.
    fn data_offset(b: &[u8]) -> usize {
        u32::from_le_bytes(b[96..100].try_into().unwrap()) as usize
    }

    /// Sets the number of chunks the chunk table of a LAZ file's bytes declares.
    fn set_chunk_count(b: &mut [u8], n: u32) {
        let data = data_offset(b);
        let table = i64::from_le_bytes(b[data..data + 8].try_into().unwrap()) as usize;
        b[table + 4..table + 8].copy_from_slice(&n.to_le_bytes());
    }

    fn open_error(path: &Path) -> String {
        match crate::CloudReader::read_all(path) {
            Ok(_) => panic!("{} was read", path.display()),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn a_sound_laz_reads_all_its_points() {
        let dir = tempfile::tempdir().unwrap();
        let path = small_laz(dir.path(), 300);
        let (info, pts) = crate::CloudReader::read_all(&path).unwrap();
        assert_eq!(info.point_count, 300);
        assert_eq!(pts.len(), 300);
    }

    #[test]
    fn chunk_byte_counts_beyond_the_file_are_refused_before_allocating() {
        use laz::laszip::ChunkTable;
        let dir = tempfile::tempdir().unwrap();
        let path = small_laz(dir.path(), 300);
        let b = std::fs::read(&path).unwrap();
        let vlr = laz::LazVlr::from_buffer(&b[laszip_payload(&b)..data_offset(&b)]).unwrap();
        let data = data_offset(&b);
        let mut cursor = std::io::Cursor::new(&b);
        cursor.set_position(data as u64);
        let mut table = ChunkTable::read_from(&mut cursor, &vlr).unwrap();
        let mut entries: Vec<_> = table.as_ref().to_vec();
        entries[0].byte_count = 2_000_000_000;
        table.truncate(0);
        entries.into_iter().for_each(|e| table.push(e));
        let at = i64::from_le_bytes(b[data..data + 8].try_into().unwrap()) as usize;
        let mut patched = b[..at].to_vec();
        table.write_to(&mut patched, &vlr).unwrap();
        std::fs::write(&path, &patched).unwrap();
        let e = open_error(&path);
        assert!(e.contains("cloud.laz"), "{e}");
        assert!(e.contains("claim 2000000000 compressed bytes"), "{e}");
        assert!(e.contains("corrupt chunk table"), "{e}");
    }

    #[test]
    fn a_chunk_table_whose_compressed_entries_are_garbage_is_an_error_not_a_panic() {
        // The laz crate's arithmetic decoder indexes its symbol tables by what it decodes, so
        // garbage in the compressed table made it panic (index out of bounds); found by the
        // las fuzz target from a shared LAZ file.
        let dir = tempfile::tempdir().unwrap();
        let path = small_laz(dir.path(), 300);
        let mut b = std::fs::read(&path).unwrap();
        let data = data_offset(&b);
        let table = i64::from_le_bytes(b[data..data + 8].try_into().unwrap()) as usize;
        // 20 chunks whose entries are four 0xFF, four zeros, then the bytes 0, 1, 2, …
        let mut garbage = vec![0xFF; 4];
        garbage.extend([0; 4]);
        garbage.extend(0..42u8);
        b.truncate(table + 8);
        b.extend(garbage);
        set_chunk_count(&mut b, 20);
        std::fs::write(&path, &b).unwrap();
        let e = open_error(&path);
        assert!(e.contains("cloud.laz"), "{e}");
        assert!(e.contains("corrupt LAZ chunk table"), "{e}");
    }

    #[test]
    fn a_laz_cut_short_is_reported_as_truncated() {
        let dir = tempfile::tempdir().unwrap();
        let path = small_laz(dir.path(), 300);
        let b = std::fs::read(&path).unwrap();
        std::fs::write(&path, &b[..b.len() * 2 / 3]).unwrap();
        let e = open_error(&path);
        assert!(e.contains("cloud.laz"), "{e}");
        assert!(
            e.contains("truncated: the LAZ chunk table should start at byte"),
            "{e}"
        );
    }

    #[test]
    fn a_chunk_size_far_beyond_the_point_count_is_refused_before_allocating() {
        let dir = tempfile::tempdir().unwrap();
        let path = small_laz(dir.path(), 300);
        let mut b = std::fs::read(&path).unwrap();
        let p = laszip_payload(&b);
        b[p + 12..p + 16].copy_from_slice(&4_000_000_000u32.to_le_bytes());
        std::fs::write(&path, &b).unwrap();
        let e = open_error(&path);
        assert!(e.contains("cloud.laz"), "{e}");
        assert!(e.contains("chunk size of 4000000000 points"), "{e}");
    }

    #[test]
    fn a_chunk_table_listing_more_chunks_than_the_data_holds_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = small_laz(dir.path(), 300);
        let mut b = std::fs::read(&path).unwrap();
        set_chunk_count(&mut b, 3_000_000_000);
        std::fs::write(&path, &b).unwrap();
        let e = open_error(&path);
        assert!(e.contains("chunk table lists 3000000000 chunks"), "{e}");
        assert!(e.contains("cloud.laz"), "{e}");
    }

    #[test]
    fn a_laszip_user_id_with_bytes_after_its_nul_is_still_checked() {
        // The las crate reads a user id up to its first NUL, so the VLR below is the laszip
        // VLR to it; the checks must find it too, or the table reader allocates by the count.
        let dir = tempfile::tempdir().unwrap();
        let path = small_laz(dir.path(), 300);
        let mut b = std::fs::read(&path).unwrap();
        let vlr = laszip_payload(&b) - 54;
        b[vlr + 2 + 15] = 1;
        set_chunk_count(&mut b, 3_000_000_000);
        std::fs::write(&path, &b).unwrap();
        let e = open_error(&path);
        assert!(e.contains("chunk table lists 3000000000 chunks"), "{e}");
    }

    #[test]
    fn the_point_wise_compressor_with_layered_items_is_refused_before_allocating() {
        // LAS 1.4 items (Point14, RGB14) are written only by the layered compressor: named
        // point-wise, the laz crate's sequential decoder would read their layer sizes from the
        // point-wise stream and allocate gigabytes by them.
        let dir = tempfile::tempdir().unwrap();
        let path = small_laz_as(dir.path(), 300, crate::write::LasPointFormat::Las14Format7);
        let mut b = std::fs::read(&path).unwrap();
        let vlr = laszip_payload(&b);
        b[vlr..vlr + 2].copy_from_slice(&1u16.to_le_bytes());
        std::fs::write(&path, &b).unwrap();
        let e = open_error(&path);
        assert!(
            e.contains("point-wise compressor") && e.contains("Point14"),
            "{e}"
        );
    }

    #[test]
    fn a_header_size_below_the_versions_header_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = small_laz(dir.path(), 300);
        let mut b = std::fs::read(&path).unwrap();
        let (major, minor) = (b[24], b[25]);
        let full: u16 = match minor {
            0..=2 => 227,
            3 => 235,
            _ => 375,
        };
        b[94..96].copy_from_slice(&(full - 48).to_le_bytes());
        std::fs::write(&path, &b).unwrap();
        let e = open_error(&path);
        assert!(
            e.contains(&format!(
                "header size {} is smaller than the {full} bytes of a LAS {major}.{minor} header",
                full - 48
            )),
            "{e}"
        );
    }

    #[test]
    fn layer_sizes_beyond_their_chunk_are_refused_before_allocating() {
        let dir = tempfile::tempdir().unwrap();
        let path = small_laz_as(dir.path(), 300, crate::write::LasPointFormat::Las14Format7);
        let (_, pts) = crate::CloudReader::read_all(&path).unwrap();
        assert_eq!(pts.len(), 300);
        let mut b = std::fs::read(&path).unwrap();
        // The first chunk: the 8-byte table offset, one raw 36-byte point, the u32 count, then
        // the layer sizes; the first of them is set to 2 GB.
        let first_size = data_offset(&b) + 8 + 36 + 4;
        b[first_size..first_size + 4].copy_from_slice(&(1u32 << 31).to_le_bytes());
        std::fs::write(&path, &b).unwrap();
        let e = open_error(&path);
        assert!(e.contains("cloud.laz"), "{e}");
        assert!(e.contains("LAZ chunk 0's layers claim 2147"), "{e}");
    }

    #[test]
    fn an_item_whose_declared_size_is_not_its_types_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = small_laz_as(dir.path(), 300, crate::write::LasPointFormat::Las14Format7);
        let mut b = std::fs::read(&path).unwrap();
        let p = laszip_payload(&b);
        // Swap the sizes of the first two items (Point14 30 bytes, RGB14 6): the total still
        // matches the header's record length, but each item is read at its type's own size.
        let (a, c) = (p + 34 + 2, p + 34 + 6 + 2);
        let (sa, sc) = ([b[a], b[a + 1]], [b[c], b[c + 1]]);
        assert_eq!(
            u16::from_le_bytes(sa),
            30,
            "the first item is not a Point14"
        );
        b[a..a + 2].copy_from_slice(&sc);
        b[c..c + 2].copy_from_slice(&sa);
        std::fs::write(&path, &b).unwrap();
        let e = open_error(&path);
        assert!(e.contains("corrupt laszip VLR"), "{e}");
        assert!(e.contains("Point14 item of 6 bytes"), "{e}");
    }

    #[test]
    fn point_sizes_that_disagree_with_the_header_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = small_laz(dir.path(), 300);
        let mut b = std::fs::read(&path).unwrap();
        let p = laszip_payload(&b);
        // The first item's size: after the 32-byte fixed part and the u16 item count, each item
        // is type u16, size u16, version u16.
        let size = p + 34 + 2;
        let old = u16::from_le_bytes([b[size], b[size + 1]]);
        b[size..size + 2].copy_from_slice(&(old + 1000).to_le_bytes());
        std::fs::write(&path, &b).unwrap();
        let e = open_error(&path);
        assert!(e.contains("corrupt LAZ header"), "{e}");
    }
}

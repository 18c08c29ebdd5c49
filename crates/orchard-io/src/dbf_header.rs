//! The record count a shapefile's attribute table (`.dbf`) declares, checked against the file's
//! size and against the shapes of the `.shp` (as its `.shx` index counts them): the dbase
//! reader stops quietly at the end of a file cut inside its records, and the shapefile reader
//! pairs shapes with records only as far as both go, so either loss would drop blocks without
//! a word.

use orchard_core::{Error, Result};
use std::io::Read;
use std::path::Path;

/// What the fixed start of a DBF header says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DbfHeader {
    /// Records declared (bytes 4–7).
    pub records: u32,
    /// Header length, bytes (8–9).
    pub header_len: u16,
    /// Record length, bytes (10–11).
    pub record_len: u16,
}

/// Checks the `.dbf` at `dbf` is not cut inside its records; returns its header, or `None`
/// when the file is too short to hold even its header (the dbase reader reports that).
pub fn check_complete(dbf: &Path) -> Result<Option<DbfHeader>> {
    let mut f = std::fs::File::open(dbf).map_err(|e| Error::io(dbf, e))?;
    let len = f.metadata().map_err(|e| Error::io(dbf, e))?.len();
    let mut b = [0u8; 12];
    if f.read_exact(&mut b).is_err() {
        return Ok(None);
    }
    let h = DbfHeader {
        records: u32::from_le_bytes([b[4], b[5], b[6], b[7]]),
        header_len: u16::from_le_bytes([b[8], b[9]]),
        record_len: u16::from_le_bytes([b[10], b[11]]),
    };
    if h.record_len == 0 || len < h.header_len as u64 {
        return Ok(None);
    }
    let have = (len - h.header_len as u64) / h.record_len as u64;
    if have < h.records as u64 {
        return Err(Error::bad_input(
            dbf,
            format!(
                "truncated attribute table: its header declares {} records of {} bytes but the file holds {have} complete one(s) (cut inside record {}); restore the file or export the layer again",
                h.records,
                h.record_len,
                have + 1
            ),
        ));
    }
    Ok(Some(h))
}

/// The number of shapes the `.shx` index beside `shp` lists (`None` without a readable one).
pub fn shx_shape_count(shp: &Path) -> Option<u64> {
    let len = std::fs::metadata(shp.with_extension("shx")).ok()?.len();
    (len >= 100 && (len - 100) % 8 == 0).then(|| (len - 100) / 8)
}

/// Fails when the attribute table declares another number of records than the shapes read.
pub fn check_counts(dbf: &Path, header: &DbfHeader, shapes: u64) -> Result<()> {
    if header.records as u64 != shapes {
        return Err(Error::bad_input(
            dbf,
            format!(
                "holds {} records but the .shp {shapes} shapes: every block needs its attributes; restore the files or export the layer again",
                header.records
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn copy_sample(dir: &Path) -> std::path::PathBuf {
        let sample = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/sample");
        for ext in ["shp", "shx", "dbf", "prj"] {
            let name = format!("blocks.{ext}");
            std::fs::copy(sample.join(&name), dir.join(&name)).unwrap();
        }
        dir.join("blocks.shp")
    }

    #[test]
    fn a_dbf_cut_inside_its_records_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let shp = copy_sample(dir.path());
        let dbf = shp.with_extension("dbf");
        let good = std::fs::read(&dbf).unwrap();
        let h = check_complete(&dbf).unwrap().unwrap();
        assert_eq!(h.records, 2);
        // cut 10 bytes into the second record
        let cut = h.header_len as usize + h.record_len as usize + 10;
        std::fs::write(&dbf, &good[..cut]).unwrap();
        let e = crate::polygons::read_blocks(&shp, &Default::default())
            .unwrap_err()
            .to_string();
        assert!(e.starts_with(&format!("{}:", dbf.display())), "{e}");
        assert!(
            e.contains("declares 2 records") && e.contains("cut inside record 2"),
            "{e}"
        );
    }

    #[test]
    fn a_dbf_with_fewer_records_than_shapes_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let shp = copy_sample(dir.path());
        let dbf = shp.with_extension("dbf");
        let mut bytes = std::fs::read(&dbf).unwrap();
        // a header that declares one record, the file cut after it: a consistent table of one
        let h = check_complete(&dbf).unwrap().unwrap();
        bytes[4..8].copy_from_slice(&1u32.to_le_bytes());
        bytes.truncate(h.header_len as usize + h.record_len as usize);
        std::fs::write(&dbf, &bytes).unwrap();
        let e = crate::polygons::read_blocks(&shp, &Default::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("holds 1 records but the .shp 2 shapes"), "{e}");
    }
}

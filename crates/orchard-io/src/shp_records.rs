//! The reader of the polygon records of an ESRI .shp file: each record is read from its own
//! header's content length, as GDAL reads it, so records longer than their shape (padding after
//! the points, as in Natural Earth's `ne_10m_lakes`) read too, and every count is checked
//! against the record's length before anything is allocated. Only Polygon, PolygonZ and
//! PolygonM are decoded (their x and y); other shape types, and null shapes, come back as
//! `None`.

use orchard_core::{Error, Result};
use std::path::Path;

/// One ring: whether it is an outer ring (clockwise, as the format orders them), and its
/// vertices.
pub type Ring = (bool, Vec<(f64, f64)>);

/// The rings of every record, in file order (`None` for a record that is not a polygon).
pub fn read_polygon_records(path: &Path) -> Result<Vec<Option<Vec<Ring>>>> {
    let data = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let bad = |m: String| Error::bad_input(path, m);
    if data.len() < 100 || be_i32(&data, 0) != Some(9994) {
        return Err(bad("not a shapefile (no 9994 file code)".into()));
    }
    let mut records = Vec::new();
    let mut pos = 100usize;
    while pos + 8 <= data.len() {
        let number = be_i32(&data, pos).unwrap_or(0);
        let words = be_i32(&data, pos + 4).unwrap_or(-1);
        if words < 0 {
            return Err(bad(format!(
                "record {number} at byte {pos} has a negative length"
            )));
        }
        let start = pos + 8;
        let end = start + 2 * words as usize;
        if end > data.len() {
            return Err(bad(format!(
                "record {number} at byte {pos} runs past the end of the file"
            )));
        }
        records.push(
            polygon_record(&data[start..end])
                .map_err(|m| bad(format!("record {number} at byte {pos}: {m}")))?,
        );
        pos = end;
    }
    Ok(records)
}

/// Decodes one record's content; `None` when it is not a polygon type.
fn polygon_record(rec: &[u8]) -> std::result::Result<Option<Vec<Ring>>, String> {
    let shape_type = le_i32(rec, 0).ok_or("record shorter than its shape type")?;
    if !matches!(shape_type, 5 | 15 | 25) {
        check_other_counts(shape_type, rec)?;
        return Ok(None);
    }
    let parts = le_i32(rec, 36).ok_or("polygon record shorter than its header")?;
    let points = le_i32(rec, 40).ok_or("polygon record shorter than its header")?;
    if parts < 0 || points < 0 {
        return Err("negative part or point count".into());
    }
    let (parts, points) = (parts as usize, points as usize);
    let first_point = 44 + 4 * parts;
    if rec.len() < first_point + 16 * points {
        return Err(format!(
            "{points} points in {parts} parts do not fit in {} bytes",
            rec.len()
        ));
    }
    let mut starts: Vec<usize> = (0..parts)
        .map(|k| le_i32(rec, 44 + 4 * k).unwrap_or(0).max(0) as usize)
        .collect();
    starts.push(points);
    let mut rings = Vec::with_capacity(parts);
    for w in starts.windows(2) {
        let (a, b) = (w[0].min(points), w[1].min(points));
        if a >= b {
            continue;
        }
        let pts: Vec<(f64, f64)> = (a..b)
            .map(|i| {
                let o = first_point + 16 * i;
                (le_f64(rec, o), le_f64(rec, o + 8))
            })
            .collect();
        rings.push((signed_area(&pts) < 0.0, pts));
    }
    Ok(Some(rings))
}

/// Checks that the point count of a polyline (3, 13, 23) or multipoint (8, 18, 28) record fits
/// in the record, as a polygon's is checked: the shapefile crate allocates by it before reading.
fn check_other_counts(shape_type: i32, rec: &[u8]) -> std::result::Result<(), String> {
    let (points_at, first_point) = match shape_type {
        3 | 13 | 23 => {
            let parts = le_i32(rec, 36).ok_or("polyline record shorter than its header")?;
            (40, 44 + 4 * parts.max(0) as usize)
        }
        8 | 18 | 28 => (36, 40),
        _ => return Ok(()),
    };
    let points = le_i32(rec, points_at).ok_or("record shorter than its header")?;
    if points < 0 {
        return Err("negative point count".into());
    }
    if rec.len() < first_point + 16 * points as usize {
        return Err(format!("{points} points do not fit in {} bytes", rec.len()));
    }
    Ok(())
}

/// Shoelace area, positive for counter-clockwise rings.
fn signed_area(pts: &[(f64, f64)]) -> f64 {
    let n = pts.len();
    (0..n)
        .map(|i| {
            let (p, q) = (pts[i], pts[(i + 1) % n]);
            p.0 * q.1 - q.0 * p.1
        })
        .sum::<f64>()
        / 2.0
}

fn be_i32(b: &[u8], at: usize) -> Option<i32> {
    Some(i32::from_be_bytes(b.get(at..at + 4)?.try_into().ok()?))
}

fn le_i32(b: &[u8], at: usize) -> Option<i32> {
    Some(i32::from_le_bytes(b.get(at..at + 4)?.try_into().ok()?))
}

fn le_f64(b: &[u8], at: usize) -> f64 {
    b.get(at..at + 8)
        .and_then(|s| s.try_into().ok())
        .map(f64::from_le_bytes)
        .unwrap_or(f64::NAN)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A one-record polygon shapefile whose record carries `pad` bytes after its points.
    fn padded_square(pad: usize) -> Vec<u8> {
        let pts = [(0.0, 0.0), (0.0, 1.0), (1.0, 1.0), (1.0, 0.0), (0.0, 0.0)];
        let mut rec = Vec::new();
        rec.extend(5i32.to_le_bytes());
        for v in [0.0f64, 0.0, 1.0, 1.0] {
            rec.extend(v.to_le_bytes());
        }
        rec.extend(1i32.to_le_bytes());
        rec.extend((pts.len() as i32).to_le_bytes());
        rec.extend(0i32.to_le_bytes());
        for (x, y) in pts {
            rec.extend(f64::to_le_bytes(x));
            rec.extend(f64::to_le_bytes(y));
        }
        rec.extend(vec![0u8; pad]);
        let mut f = vec![0u8; 100];
        f[0..4].copy_from_slice(&9994i32.to_be_bytes());
        f[32..36].copy_from_slice(&5i32.to_le_bytes());
        f.extend(1i32.to_be_bytes());
        f.extend(((rec.len() / 2) as i32).to_be_bytes());
        f.extend(rec);
        let len = (f.len() / 2) as i32;
        f[24..28].copy_from_slice(&len.to_be_bytes());
        f
    }

    #[test]
    fn records_with_padding_after_the_points_read() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("padded.shp");
        std::fs::write(&path, padded_square(4)).unwrap();
        let recs = read_polygon_records(&path).unwrap();
        assert_eq!(recs.len(), 1);
        let rings = recs[0].as_ref().unwrap();
        assert_eq!(rings.len(), 1);
        assert!(rings[0].0, "a clockwise ring is an outer ring");
        assert_eq!(rings[0].1.len(), 5);
    }

    #[test]
    fn records_too_short_for_their_points_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("short.shp");
        let mut f = padded_square(0);
        // claim 50 points
        f[100 + 8 + 40..100 + 8 + 44].copy_from_slice(&50i32.to_le_bytes());
        std::fs::write(&path, f).unwrap();
        let err = read_polygon_records(&path).unwrap_err().to_string();
        assert!(
            err.contains("short.shp") && err.contains("do not fit"),
            "{err}"
        );
    }
}

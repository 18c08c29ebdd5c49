//! GeoPackage polygon layers: the layer is chosen from `gpkg_contents` and
//! `gpkg_geometry_columns`, its geometry blobs (GP header + WKB) are decoded, and its SRS id
//! names the CRS.

use super::{ring, Parsed, RawFeature};
use geo::{LineString, MultiPolygon, Polygon};
use orchard_core::crs::Crs;
use orchard_core::{Error, Result};
use std::collections::BTreeMap;
use std::path::Path;

/// A feature table of a GeoPackage: name, geometry column, geometry type, SRS id.
struct GpkgLayer {
    table: String,
    column: String,
    geometry_type: String,
    srs_id: i64,
}

/// Reads the GeoPackage's polygon layer: the only one, the one `layer` names, or (`*`) every
/// one. Several polygon layers and no choice is an error that lists them.
pub(super) fn read_gpkg(path: &Path, layer: &str, warnings: &mut Vec<String>) -> Result<Parsed> {
    use rusqlite::{Connection, OpenFlags};
    let sql = |e: rusqlite::Error| Error::bad_input(path, format!("GeoPackage: {e}"));
    let conn = Connection::open_with_flags(path, OpenFlags::SQLITE_OPEN_READ_ONLY).map_err(sql)?;
    let layers: Vec<GpkgLayer> = conn
        .prepare(
            "SELECT c.table_name, g.column_name, g.geometry_type_name, g.srs_id FROM gpkg_contents c \
             JOIN gpkg_geometry_columns g ON g.table_name = c.table_name \
             WHERE c.data_type = 'features' ORDER BY c.table_name",
        )
        .and_then(|mut st| {
            st.query_map([], |r| {
                Ok(GpkgLayer {
                    table: r.get(0)?,
                    column: r.get(1)?,
                    geometry_type: r.get(2)?,
                    srs_id: r.get(3)?,
                })
            })?
            .collect()
        })
        .map_err(|e| Error::bad_input(path, format!("no feature table in GeoPackage ({e})")))?;
    if layers.is_empty() {
        return Err(Error::bad_input(path, "no feature table in GeoPackage"));
    }
    let polygonal = |l: &GpkgLayer| {
        let t = l.geometry_type.to_ascii_uppercase();
        t.contains("POLYGON") || t.contains("SURFACE") || t == "GEOMETRY"
    };
    let describe = |ls: &[&GpkgLayer]| {
        ls.iter()
            .map(|l| format!("`{}` ({})", l.table, l.geometry_type))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let all: Vec<&GpkgLayer> = layers.iter().collect();
    let polys: Vec<&GpkgLayer> = layers.iter().filter(|l| polygonal(l)).collect();
    let chosen: Vec<&GpkgLayer> = match layer.trim() {
        "" if polys.len() > 1 => {
            return Err(Error::bad_input(
                path,
                format!(
                    "holds {} polygon layers: {}; choose one with --layer NAME (config `blocks.layer`), or --layer '*' to read them all",
                    polys.len(),
                    describe(&polys)
                ),
            ))
        }
        "" => vec![polys.first().copied().unwrap_or(all[0])],
        "*" => {
            if polys.len() > 1 {
                warnings.push(format!(
                    "{}: read every polygon layer ({}) as one set of blocks",
                    path.display(),
                    describe(&polys)
                ));
            }
            if polys.is_empty() {
                all.clone()
            } else {
                polys
            }
        }
        name => match layers.iter().find(|l| l.table == name) {
            Some(l) => vec![l],
            None => {
                return Err(Error::bad_input(
                    path,
                    format!("no layer `{name}`; its layers: {}", describe(&all)),
                ))
            }
        },
    };
    let mut out: Option<Parsed> = None;
    let mut first_crs: Option<(String, Option<Crs>)> = None;
    for l in chosen {
        let (features, fields, crs, skipped) = read_gpkg_layer(path, &conn, l)?;
        match &first_crs {
            None => first_crs = Some((l.table.clone(), crs.clone())),
            Some((t, c)) if c.as_ref().zip(crs.as_ref()).and_then(|(a, b)| a.same_as(b)) == Some(false) => {
                return Err(Error::bad_input(
                    path,
                    format!(
                        "layers `{t}` and `{}` are in different CRSs ({} and {}); choose one with --layer",
                        l.table,
                        c.as_ref().map(Crs::label).unwrap_or_default(),
                        crs.as_ref().map(Crs::label).unwrap_or_default()
                    ),
                ))
            }
            _ => {}
        }
        match &mut out {
            None => out = Some((features, fields, crs, skipped)),
            Some(o) => {
                o.0.extend(features);
                for f in fields {
                    if !o.1.contains(&f) {
                        o.1.push(f);
                    }
                }
                o.3 += skipped;
            }
        }
    }
    out.ok_or_else(|| Error::bad_input(path, "no feature table in GeoPackage"))
}

/// Reads the features of one GeoPackage layer.
fn read_gpkg_layer(path: &Path, conn: &rusqlite::Connection, layer: &GpkgLayer) -> Result<Parsed> {
    let sql = |e: rusqlite::Error| Error::bad_input(path, format!("GeoPackage: {e}"));
    let (table, column, srs_id) = (&layer.table, &layer.column, layer.srs_id);
    let crs = conn
        .query_row(
            "SELECT organization, organization_coordsys_id, definition FROM gpkg_spatial_ref_sys WHERE srs_id = ?1",
            [srs_id],
            |r| Ok((r.get::<_, String>(0)?, r.get::<_, i64>(1)?, r.get::<_, String>(2)?)),
        )
        .ok()
        .and_then(|(org, code, def)| {
            let mut c = Crs::from_wkt(&def).unwrap_or_default();
            if org.eq_ignore_ascii_case("EPSG") && code > 0 {
                c.epsg = Some(code as u32);
            }
            (c.epsg.is_some() || c.wkt.is_some()).then_some(c)
        });
    let mut stmt = conn
        .prepare(&format!("SELECT * FROM \"{}\"", table.replace('"', "\"\"")))
        .map_err(sql)?;
    let names: Vec<String> = stmt.column_names().iter().map(|s| s.to_string()).collect();
    let geom_idx = names
        .iter()
        .position(|n| n == column)
        .ok_or_else(|| Error::bad_input(path, format!("geometry column `{column}` missing")))?;
    let fields: Vec<String> = names
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != geom_idx)
        .map(|(_, n)| n.clone())
        .collect();
    let mut rows = stmt.query([]).map_err(sql)?;
    let mut features = Vec::new();
    let mut skipped = 0;
    while let Some(row) = rows.next().map_err(sql)? {
        let blob: Option<Vec<u8>> = row.get(geom_idx).map_err(sql)?;
        let Some(blob) = blob else {
            skipped += 1;
            continue;
        };
        let Some(geometry) = gpkg_geometry(&blob).map_err(|m| Error::bad_input(path, m))? else {
            skipped += 1;
            continue;
        };
        let mut attributes = BTreeMap::new();
        for (i, n) in names.iter().enumerate() {
            if i == geom_idx {
                continue;
            }
            use rusqlite::types::ValueRef;
            let v = match row.get_ref(i).map_err(sql)? {
                ValueRef::Null => String::new(),
                ValueRef::Integer(k) => k.to_string(),
                ValueRef::Real(x) => x.to_string(),
                ValueRef::Text(t) => String::from_utf8_lossy(t).to_string(),
                ValueRef::Blob(_) => String::new(),
            };
            attributes.insert(n.clone(), v);
        }
        features.push(RawFeature {
            geometry,
            attributes,
        });
    }
    Ok((features, fields, crs, skipped))
}

/// Decodes a GeoPackage geometry blob (GP header + WKB); `None` for non-polygons.
pub fn gpkg_geometry(blob: &[u8]) -> std::result::Result<Option<MultiPolygon<f64>>, String> {
    if blob.len() < 8 || &blob[0..2] != b"GP" {
        return Err("geometry blob lacks the GeoPackage `GP` header".into());
    }
    let flags = blob[3];
    let envelope = match (flags >> 1) & 0x07 {
        0 => 0,
        1 => 32,
        2 | 3 => 48,
        4 => 64,
        e => return Err(format!("invalid envelope code {e} in GeoPackage geometry")),
    };
    let start = 8 + envelope;
    if blob.len() < start {
        return Err("GeoPackage geometry blob is truncated".into());
    }
    let mut wkb = Wkb {
        b: &blob[start..],
        pos: 0,
    };
    wkb.geometry()
}

/// A minimal WKB reader for (Multi)Polygon with optional Z/M (ISO and EWKB flags).
///
/// Hand-written rather than the `wkb` crate: measured on a 200-vertex polygon, this reader
/// decodes in about half the time (53–72 ms against 121–127 ms for 20 000 decodes), and the
/// crate would add five dependencies to the build for 70 lines saved.
struct Wkb<'a> {
    b: &'a [u8],
    pos: usize,
}

impl Wkb<'_> {
    fn take(&mut self, n: usize) -> std::result::Result<&[u8], String> {
        if self.pos + n > self.b.len() {
            return Err("WKB geometry is truncated".into());
        }
        let s = &self.b[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    fn u32(&mut self, le: bool) -> std::result::Result<u32, String> {
        let s: [u8; 4] = self.take(4)?.try_into().map_err(|_| "WKB".to_string())?;
        Ok(if le {
            u32::from_le_bytes(s)
        } else {
            u32::from_be_bytes(s)
        })
    }
    fn f64(&mut self, le: bool) -> std::result::Result<f64, String> {
        let s: [u8; 8] = self.take(8)?.try_into().map_err(|_| "WKB".to_string())?;
        Ok(if le {
            f64::from_le_bytes(s)
        } else {
            f64::from_be_bytes(s)
        })
    }
    /// Returns (little endian, base type, coordinate dimension).
    fn head(&mut self) -> std::result::Result<(bool, u32, usize), String> {
        let le = self.take(1)?[0] == 1;
        let t = self.u32(le)?;
        let (mut dims, mut base) = (2, t & 0x0fff_ffff);
        if t & 0x8000_0000 != 0 {
            dims += 1; // EWKB Z
        }
        if t & 0x4000_0000 != 0 {
            dims += 1; // EWKB M
        }
        if t & 0x2000_0000 != 0 {
            self.u32(le)?; // EWKB SRID
        }
        match base / 1000 {
            1 | 2 => dims += 1,
            3 => dims += 2,
            _ => {}
        }
        base %= 1000;
        Ok((le, base, dims))
    }
    fn polygon(&mut self, le: bool, dims: usize) -> std::result::Result<Polygon<f64>, String> {
        let n = self.u32(le)? as usize;
        let mut rings = Vec::new();
        for _ in 0..n {
            let m = self.u32(le)? as usize;
            if m * dims * 8 > self.b.len() {
                return Err("WKB ring longer than its blob".into());
            }
            let mut pts = Vec::with_capacity(m);
            for _ in 0..m {
                let x = self.f64(le)?;
                let y = self.f64(le)?;
                for _ in 2..dims {
                    self.f64(le)?;
                }
                pts.push((x, y));
            }
            rings.push(ring(pts.into_iter()));
        }
        let mut it = rings.into_iter();
        let outer = it.next().unwrap_or_else(|| LineString::new(vec![]));
        Ok(Polygon::new(outer, it.collect()))
    }
    fn geometry(&mut self) -> std::result::Result<Option<MultiPolygon<f64>>, String> {
        let (le, base, dims) = self.head()?;
        match base {
            3 => Ok(Some(MultiPolygon(vec![self.polygon(le, dims)?]))),
            6 => {
                let n = self.u32(le)? as usize;
                let mut polys = Vec::new();
                for _ in 0..n {
                    let (le2, b2, d2) = self.head()?;
                    if b2 != 3 {
                        return Err("MultiPolygon member is not a Polygon".into());
                    }
                    polys.push(self.polygon(le2, d2)?);
                }
                Ok(Some(MultiPolygon(polys)))
            }
            _ => Ok(None),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::polygons::read_blocks;
    use orchard_core::blocks::BlockColumns;

    /// A GeoPackage blob (GP header, no envelope) of the square at (x, y) with side 1.
    fn square_blob(x: f64, y: f64) -> Vec<u8> {
        let mut b = vec![b'G', b'P', 0, 1];
        b.extend(25833i32.to_le_bytes());
        b.push(1);
        b.extend(3u32.to_le_bytes());
        b.extend(1u32.to_le_bytes());
        b.extend(5u32.to_le_bytes());
        for (px, py) in [
            (x, y),
            (x + 1.0, y),
            (x + 1.0, y + 1.0),
            (x, y + 1.0),
            (x, y),
        ] {
            b.extend(px.to_le_bytes());
            b.extend(py.to_le_bytes());
        }
        b
    }

    /// A GeoPackage with polygon layers `rows` and `trees`, one block each.
    fn two_layer_gpkg(dir: &Path) -> std::path::PathBuf {
        let path = dir.join("two.gpkg");
        let c = rusqlite::Connection::open(&path).unwrap();
        c.execute_batch(
            "CREATE TABLE gpkg_spatial_ref_sys (srs_id INTEGER, organization TEXT, organization_coordsys_id INTEGER, definition TEXT);
             INSERT INTO gpkg_spatial_ref_sys VALUES (25833, 'EPSG', 25833, 'undefined');
             CREATE TABLE gpkg_contents (table_name TEXT, data_type TEXT);
             CREATE TABLE gpkg_geometry_columns (table_name TEXT, column_name TEXT, geometry_type_name TEXT, srs_id INTEGER);
             INSERT INTO gpkg_contents VALUES ('rows', 'features'), ('trees', 'features');
             INSERT INTO gpkg_geometry_columns VALUES ('rows', 'geom', 'POLYGON', 25833), ('trees', 'geom', 'MULTIPOLYGON', 25833);
             CREATE TABLE rows (fid INTEGER PRIMARY KEY, geom BLOB, block_id TEXT);
             CREATE TABLE trees (fid INTEGER PRIMARY KEY, geom BLOB, block_id TEXT);",
        )
        .unwrap();
        c.execute(
            "INSERT INTO rows (geom, block_id) VALUES (?1, 'R1')",
            [square_blob(0.0, 0.0)],
        )
        .unwrap();
        c.execute(
            "INSERT INTO trees (geom, block_id) VALUES (?1, 'T1')",
            [square_blob(5.0, 5.0)],
        )
        .unwrap();
        path
    }

    #[test]
    fn geopackage_with_several_polygon_layers_needs_a_choice() {
        let dir = tempfile::tempdir().unwrap();
        let path = two_layer_gpkg(dir.path());
        let err = read_blocks(&path, &BlockColumns::default())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("2 polygon layers") && err.contains("`rows`") && err.contains("`trees`"),
            "{err}"
        );
        assert!(err.contains("--layer"), "{err}");
        let one = BlockColumns {
            layer: "trees".into(),
            ..Default::default()
        };
        let (set, _) = read_blocks(&path, &one).unwrap();
        assert_eq!(set.blocks.len(), 1);
        assert_eq!(set.blocks[0].id, "T1");
        assert_eq!(set.crs.as_ref().and_then(|c| c.epsg), Some(25833));
        let all = BlockColumns {
            layer: "*".into(),
            ..Default::default()
        };
        let (set, warnings) = read_blocks(&path, &all).unwrap();
        let ids: Vec<&str> = set.blocks.iter().map(|b| b.id.as_str()).collect();
        assert_eq!(ids, ["R1", "T1"]);
        assert!(warnings.iter().any(|w| w.contains("every polygon layer")));
        let missing = BlockColumns {
            layer: "nope".into(),
            ..Default::default()
        };
        let err = read_blocks(&path, &missing).unwrap_err().to_string();
        assert!(
            err.contains("no layer `nope`") && err.contains("`rows`"),
            "{err}"
        );
    }
}

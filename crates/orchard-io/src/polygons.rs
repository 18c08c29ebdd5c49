//! Tree-block polygons from ESRI shapefiles (.shp + .dbf + .prj), GeoJSON and GeoPackage.
//!
//! Polygon and MultiPolygon features (Z and M variants too) become [`Block`]s; holes are kept.
//! Other geometry types are skipped with a warning. The block id comes from the configured
//! column, or from the feature's position (1, 2, …, as QGIS numbers `fid`) with a warning when the
//! default column is missing. A column the user named explicitly that does not exist is an error
//! that lists the columns there are.
//!
//! The polygons' CRS is the one the file states (.prj, GeoJSON `crs` member, GeoPackage
//! `srs_id`), or RFC 7946 WGS 84 for a GeoJSON without a `crs` member whose coordinates are
//! longitudes and latitudes, or `blocks.crs` when the user sets it. [`read_blocks_for_cloud`]
//! then moves them into the cloud's CRS ([`orchard_core::reproject`]).

use geo::{Contains, Coord, LineString, MultiPolygon, Polygon};
use orchard_core::blocks::BlockColumns;
use orchard_core::blocks::{Block, BlockSet};
use orchard_core::crs::Crs;
use orchard_core::reproject::{reproject_blocks, Reprojection};
use orchard_core::{Error, Result};
use std::collections::BTreeMap;
use std::path::Path;

mod gpkg;
pub use gpkg::gpkg_geometry;
use gpkg::read_gpkg;

/// A feature as read from any format, before columns are applied.
struct RawFeature {
    geometry: MultiPolygon<f64>,
    attributes: BTreeMap<String, String>,
}

/// Reads the block polygons of a file; returns the blocks and any warnings for the user.
pub fn read_blocks(path: &Path, columns: &BlockColumns) -> Result<(BlockSet, Vec<String>)> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let mut warnings = Vec::new();
    let (features, fields, crs, skipped) = match ext.as_str() {
        "shp" => read_shapefile(path, &mut warnings)?,
        "geojson" | "json" => read_geojson(path, &mut warnings)?,
        "gpkg" => read_gpkg(path, &columns.layer, &mut warnings)?,
        _ => {
            return Err(Error::bad_input(
                path,
                "unknown polygon format: expected .shp, .geojson/.json or .gpkg",
            ))
        }
    };
    if skipped > 0 {
        warnings.push(format!(
            "{}: skipped {skipped} feature(s) that are not polygons",
            path.display()
        ));
    }
    if features.is_empty() {
        return Err(Error::bad_input(path, "holds no polygon features"));
    }
    let crs = stated_or_configured_crs(path, columns, crs, &mut warnings)?;
    let ColumnUse {
        id: use_id,
        row: use_row,
        cultivar: use_cultivar,
    } = column_use(path, columns, &fields, &mut warnings)?;
    let mut blocks = Vec::with_capacity(features.len());
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    let mut no_id = Vec::new();
    let mut crossing = Vec::new();
    for (i, f) in features.into_iter().enumerate() {
        let id = if use_id {
            match f
                .attributes
                .get(&columns.block_id)
                .filter(|s| !s.trim().is_empty())
            {
                Some(s) => s.clone(),
                None => {
                    no_id.push((i + 1).to_string());
                    continue;
                }
            }
        } else {
            (i + 1).to_string()
        };
        if let Some(at) = orchard_core::blocks::ring_crossing(&f.geometry) {
            crossing.push(format!("`{id}` near ({:.3}, {:.3})", at.0, at.1));
        }
        if let Some(prev) = seen.insert(id.clone(), i + 1) {
            return Err(Error::bad_input(
                path,
                format!("duplicate block id `{id}` (features {prev} and {})", i + 1),
            ));
        }
        let get = |use_it: bool, col: &str| {
            use_it
                .then(|| f.attributes.get(col).cloned())
                .flatten()
                .filter(|s| !s.is_empty())
        };
        blocks.push(Block {
            id,
            row: get(use_row, &columns.row),
            cultivar: get(use_cultivar, &columns.cultivar),
            geometry: f.geometry,
            attributes: f.attributes,
        });
    }
    if !crossing.is_empty() {
        warnings.push(format!(
            "{}: {} block polygon(s) whose boundary crosses itself (a bow-tie): their area, and so canopy_density, is meaningless; fix the geometry (QGIS: Vector > Geometry Tools > Check Validity): {}",
            path.display(),
            crossing.len(),
            crossing.join(", ")
        ));
    }
    if !no_id.is_empty() {
        return Err(Error::bad_input(
            path,
            format!(
                "{} feature(s) have an empty or null `{}`: feature(s) {} (counted from 1); give every block an id",
                no_id.len(),
                columns.block_id,
                no_id.join(", ")
            ),
        ));
    }
    Ok((
        BlockSet {
            path: path.to_path_buf(),
            blocks,
            crs,
        },
        warnings,
    ))
}

/// The CRS of the polygons: `blocks.crs` when configured (a warning when it overrides a
/// different CRS stated by the file), else the file's own.
fn stated_or_configured_crs(
    path: &Path,
    columns: &BlockColumns,
    crs: Option<Crs>,
    warnings: &mut Vec<String>,
) -> Result<Option<Crs>> {
    if columns.crs.trim().is_empty() {
        return Ok(crs);
    }
    let given = Crs::from_user(&columns.crs).ok_or_else(|| {
        Error::param(
            "blocks.crs",
            format!(
                "`{}` is not an EPSG code (`EPSG:2056`), an OGC URN or a PROJ string (`+proj=…`)",
                columns.crs
            ),
        )
    })?;
    if let Some(stated) = crs.as_ref().filter(|c| c.same_as(&given) != Some(true)) {
        warnings.push(format!(
            "{}: the file states {}; read as {} (blocks.crs)",
            path.display(),
            stated.label(),
            given.label()
        ));
    }
    Ok(Some(given))
}

/// Reads the block polygons (as [`read_blocks`]) and moves them into `cloud_crs` when their
/// own CRS differs; a warning says what was reprojected from what to what, and the
/// [`Reprojection`] goes to the manifest. A CRS that cannot be described is an error.
pub fn read_blocks_for_cloud(
    path: &Path,
    columns: &BlockColumns,
    cloud_crs: Option<&Crs>,
) -> Result<(BlockSet, Vec<String>, Option<Reprojection>)> {
    let (mut set, mut warnings) = read_blocks(path, columns)?;
    let done = reproject_blocks(&mut set, cloud_crs)?;
    let done = describe_reprojection(path, done, &mut warnings);
    Ok((set, warnings, done))
}

/// Adds the sentence that says what a reprojection did to `warnings`; returns it unchanged.
pub fn describe_reprojection(
    path: &Path,
    done: Option<Reprojection>,
    warnings: &mut Vec<String>,
) -> Option<Reprojection> {
    if let Some(r) = &done {
        warnings.push(format!(
            "{}: polygons reprojected from {} to the cloud's {} ({} vertices; proj4rs, `{}` to `{}`)",
            path.display(),
            r.from,
            r.to,
            r.vertices,
            r.from_proj,
            r.to_proj
        ));
    }
    done
}

/// Which of the configured columns the file has.
struct ColumnUse {
    /// The block id column (else blocks are numbered by feature order).
    id: bool,
    /// The row column.
    row: bool,
    /// The cultivar column.
    cultivar: bool,
}

/// Which configured columns `fields` holds: a missing default column is left out (the id with
/// a warning), a missing column the user named is an error that lists the columns there are.
fn column_use(
    path: &Path,
    columns: &BlockColumns,
    fields: &[String],
    warnings: &mut Vec<String>,
) -> Result<ColumnUse> {
    let defaults = BlockColumns::default();
    let has = |c: &str| fields.iter().any(|f| f == c);
    let listing = || {
        if fields.is_empty() {
            "the file has no attribute columns".to_string()
        } else {
            format!("columns present: {}", fields.join(", "))
        }
    };
    let use_id = if has(&columns.block_id) {
        true
    } else if columns.block_id == defaults.block_id {
        warnings.push(format!(
            "{}: no `{}` column; blocks are numbered by feature order (1, 2, …); {}",
            path.display(),
            columns.block_id,
            listing()
        ));
        false
    } else {
        return Err(Error::bad_input(
            path,
            format!("no block id column `{}`; {}", columns.block_id, listing()),
        ));
    };
    let optional = |name: &str, default: &str| -> Result<bool> {
        if has(name) {
            Ok(true)
        } else if name == default {
            Ok(false)
        } else {
            Err(Error::bad_input(
                path,
                format!("no column `{name}`; {}", listing()),
            ))
        }
    };
    Ok(ColumnUse {
        id: use_id,
        row: optional(&columns.row, &defaults.row)?,
        cultivar: optional(&columns.cultivar, &defaults.cultivar)?,
    })
}

type Parsed = (Vec<RawFeature>, Vec<String>, Option<Crs>, usize);

fn ring(points: impl Iterator<Item = (f64, f64)>) -> LineString<f64> {
    let mut ls: LineString<f64> = points.map(|(x, y)| Coord { x, y }).collect();
    ls.close();
    ls
}

/// Groups shapefile-style rings (outer + inner, in any order) into polygons: each hole goes to
/// the outer ring that contains it.
fn assemble(outers: Vec<LineString<f64>>, inners: Vec<LineString<f64>>) -> MultiPolygon<f64> {
    let mut holes: Vec<Vec<LineString<f64>>> = vec![Vec::new(); outers.len()];
    for h in inners {
        let Some(p) = h.0.first().copied() else {
            continue;
        };
        let owner = outers
            .iter()
            .position(|o| Polygon::new(o.clone(), vec![]).contains(&p))
            .or(if outers.is_empty() {
                None
            } else {
                Some(outers.len() - 1)
            });
        if let Some(k) = owner {
            holes[k].push(h);
        }
    }
    MultiPolygon(
        outers
            .into_iter()
            .zip(holes)
            .map(|(o, h)| Polygon::new(o, h))
            .collect(),
    )
}

/// A shapefile record as rings (`None`: not a polygon) and its attributes.
type ShpRecord = (
    Option<Vec<crate::shp_records::Ring>>,
    Option<shapefile::dbase::Record>,
);

/// The records of a shapefile, and the DBF's column names in the file's order (a record's
/// fields come out of the dbase crate in hash order, which differs from run to run).
fn shapefile_records(
    path: &Path,
    warnings: &mut Vec<String>,
) -> Result<(Vec<ShpRecord>, Vec<String>)> {
    let dbf = path.with_extension("dbf");
    // The shapefile and dbase crates panic on some corrupt headers (a DBF header length of 0
    // overflows a capacity): contained, and reported as a corrupt file.
    let quiet = crate::QuietPanics::new();
    let read = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        shapefile_records_unguarded(path, &dbf, warnings)
    }));
    drop(quiet);
    match read {
        Ok(r) => r,
        Err(_) => Err(Error::bad_input(
            path,
            format!(
                "corrupt shapefile or attribute table ({}): the reader failed on its header",
                dbf.display()
            ),
        )),
    }
}

/// [`shapefile_records`] without its guard against the crates' panics. The shapes are read by
/// [`crate::shp_records`] (each record checked against its own length before anything is
/// allocated), the attributes by the `dbase` crate once the DBF header is known to be complete.
fn shapefile_records_unguarded(
    path: &Path,
    dbf: &Path,
    warnings: &mut Vec<String>,
) -> Result<(Vec<ShpRecord>, Vec<String>)> {
    let dbf_header = if dbf.exists() {
        crate::dbf_header::check_complete(dbf)?
    } else {
        None
    };
    let shapes = crate::shp_records::read_polygon_records(path)?;
    if !dbf.exists() {
        warnings.push(format!(
            "{}: no .dbf beside it, so no attributes: blocks are numbered by feature order",
            path.display()
        ));
        return Ok((shapes.into_iter().map(|s| (s, None)).collect(), Vec::new()));
    }
    if let Some(h) = &dbf_header {
        let indexed = crate::dbf_header::shx_shape_count(path).unwrap_or(shapes.len() as u64);
        crate::dbf_header::check_counts(dbf, h, indexed)?;
        crate::dbf_header::check_counts(dbf, h, shapes.len() as u64)?;
    }
    let (records, names) = shapefile::dbase::Reader::from_path(dbf)
        .and_then(|mut r| {
            let names: Vec<String> = r.fields().iter().map(|f| f.name().to_string()).collect();
            Ok((r.read()?, names))
        })
        .map_err(|e| shapefile_error(path, shapefile::Error::DbaseError(e)))?;
    if records.len() != shapes.len() {
        return Err(Error::bad_input(
            dbf,
            format!(
                "holds {} records but the .shp {} shapes",
                records.len(),
                shapes.len()
            ),
        ));
    }
    let records = shapes
        .into_iter()
        .zip(records.into_iter().map(Some))
        .collect();
    Ok((records, names))
}

fn read_shapefile(path: &Path, warnings: &mut Vec<String>) -> Result<Parsed> {
    let (shapes_records, fields) = shapefile_records(path, warnings)?;
    let mut features = Vec::new();
    let mut skipped = 0;
    for (rings, record) in shapes_records {
        let Some(rings) = rings else {
            skipped += 1;
            continue;
        };
        let (mut outers, mut inners) = (Vec::new(), Vec::new());
        for (outer, pts) in rings {
            if pts.len() < 3 {
                continue;
            }
            if outer {
                outers.push(ring(pts.into_iter()));
            } else {
                inners.push(ring(pts.into_iter()));
            }
        }
        let mut attributes = BTreeMap::new();
        if let Some(rec) = record {
            for (name, value) in rec.into_iter() {
                attributes.insert(name, dbf_text(&value));
            }
        }
        features.push(RawFeature {
            geometry: assemble(outers, inners),
            attributes,
        });
    }
    let prj = path.with_extension("prj");
    let crs = match std::fs::read_to_string(&prj) {
        Ok(text) => Crs::from_wkt(&text),
        Err(_) => None,
    };
    Ok((features, fields, crs, skipped))
}

/// A shapefile reading error in words, naming the file at fault (the `.dbf` for attribute
/// errors), instead of the crates' debug form.
fn shapefile_error(shp: &Path, e: shapefile::Error) -> Error {
    let ends_early = "the file ends early: truncated, or its header declares more than it holds";
    match e {
        shapefile::Error::DbaseError(d) => {
            let field = d
                .field()
                .as_ref()
                .map(|f| format!(", field `{}`", f.name()))
                .unwrap_or_default();
            let what = match d.kind() {
                shapefile::dbase::ErrorKind::IoError(io)
                    if io.kind() == std::io::ErrorKind::UnexpectedEof =>
                {
                    ends_early.to_string()
                }
                other => other.to_string(),
            };
            Error::bad_input(
                shp.with_extension("dbf"),
                format!(
                    "cannot read the attribute table (record {}{field}): {what}",
                    d.record_num()
                ),
            )
        }
        shapefile::Error::IoError(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => {
            Error::bad_input(shp, format!("cannot read shapefile: {ends_early}"))
        }
        other => Error::bad_input(shp, format!("cannot read shapefile: {other}")),
    }
}

fn dbf_text(v: &shapefile::dbase::FieldValue) -> String {
    use shapefile::dbase::FieldValue as F;
    let num = |x: f64| {
        if x.fract() == 0.0 && x.abs() < 1e15 {
            format!("{}", x as i64)
        } else {
            format!("{x}")
        }
    };
    match v {
        F::Character(Some(s)) | F::Memo(s) => s.trim().to_string(),
        F::Numeric(Some(x)) | F::Double(x) | F::Currency(x) => num(*x),
        F::Float(Some(x)) => num(*x as f64),
        F::Integer(i) => i.to_string(),
        F::Logical(Some(b)) => b.to_string(),
        F::Date(Some(d)) => format!("{:04}-{:02}-{:02}", d.year(), d.month(), d.day()),
        _ => String::new(),
    }
}

fn json_text(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::String(s) => s.clone(),
        serde_json::Value::Null => String::new(),
        other => other.to_string(),
    }
}

/// A GeoJSON Polygon or MultiPolygon as a MultiPolygon; `None` for other geometry types.
fn json_geometry(path: &Path, g: &geojson::Geometry) -> Result<Option<MultiPolygon<f64>>> {
    use geojson::GeometryValue as G;
    let positions = match &g.value {
        G::Polygon { coordinates } => coordinates.iter().flatten().collect::<Vec<_>>(),
        G::MultiPolygon { coordinates } => coordinates.iter().flatten().flatten().collect(),
        _ => return Ok(None),
    };
    // `geojson` parses positions of any length; the conversion to `geo` needs x and y.
    if positions.iter().any(|p| p.len() < 2) {
        return Err(Error::bad_input(
            path,
            "a polygon position is not [x, y, …] numbers",
        ));
    }
    match geo::Geometry::try_from(&g.value) {
        Ok(geo::Geometry::Polygon(p)) => Ok(Some(MultiPolygon(vec![p]))),
        Ok(geo::Geometry::MultiPolygon(m)) => Ok(Some(m)),
        Ok(_) => Ok(None),
        Err(e) => Err(Error::bad_input(path, format!("GeoJSON polygon: {e}"))),
    }
}

fn read_geojson(path: &Path, warnings: &mut Vec<String>) -> Result<Parsed> {
    use geojson::GeoJson;
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let doc: GeoJson = text
        .parse()
        .map_err(|e| Error::bad_input(path, format!("not valid GeoJSON: {e}")))?;
    let (items, members) = match doc {
        GeoJson::FeatureCollection(fc) => {
            let items = fc.features.into_iter();
            let items = items.map(|f| (f.geometry, f.properties)).collect();
            (items, fc.foreign_members)
        }
        GeoJson::Feature(f) => (vec![(f.geometry, f.properties)], f.foreign_members),
        GeoJson::Geometry(g) => {
            let members = g.foreign_members.clone();
            (vec![(Some(g), None)], members)
        }
    };
    // legacy "crs": {"type": "name", "properties": {"name": "..."}}, PDAL's "srs"
    let member = |k: &str| members.as_ref().and_then(|m| m.get(k));
    let crs = member("crs")
        .and_then(|c| c["properties"]["name"].as_str())
        .and_then(Crs::from_name)
        .or_else(|| {
            member("srs")
                .and_then(|s| s.as_str())
                .and_then(Crs::from_name)
        });
    let stated = member("crs").is_some() || member("srs").is_some();
    let mut fields: Vec<String> = Vec::new();
    let mut features = Vec::new();
    let mut skipped = 0;
    for (geometry, props) in items {
        let geometry = match geometry {
            Some(g) => json_geometry(path, &g)?,
            None => None,
        };
        let Some(geometry) = geometry else {
            skipped += 1;
            continue;
        };
        let mut attributes = BTreeMap::new();
        for (k, v) in props.into_iter().flatten() {
            if !fields.contains(&k) {
                fields.push(k.clone());
            }
            attributes.insert(k, json_text(&v));
        }
        features.push(RawFeature {
            geometry,
            attributes,
        });
    }
    let crs = if stated {
        crs
    } else {
        rfc7946_crs(path, &features, warnings)
    };
    Ok((features, fields, crs, skipped))
}

/// The CRS of a GeoJSON without a `crs` member: RFC 7946 WGS 84 (longitude, latitude), the
/// default of QGIS's GeoJSON export, when every coordinate is a longitude and latitude; else
/// (projected coordinates written without a `crs`, as older tools do) none, with a warning:
/// the polygons are then taken to be in the cloud's CRS.
fn rfc7946_crs(path: &Path, features: &[RawFeature], warnings: &mut Vec<String>) -> Option<Crs> {
    use geo::CoordsIter;
    let degrees = features.iter().all(|f| {
        f.geometry
            .coords_iter()
            .all(|c| c.x.abs() <= 180.0 && c.y.abs() <= 90.0)
    });
    if degrees {
        warnings.push(format!(
            "{}: no `crs` member: read as RFC 7946 WGS 84 longitude/latitude (EPSG:4326)",
            path.display()
        ));
        Some(Crs::from_epsg(4326))
    } else {
        warnings.push(format!(
            "{}: no `crs` member, and the coordinates are not longitudes and latitudes (RFC 7946 WGS 84): the polygons are taken to be in the cloud's CRS (set blocks.crs / --blocks-crs to say which they are in)",
            path.display()
        ));
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_corrupt_attribute_table_is_an_error_naming_the_dbf_in_words() {
        let dir = tempfile::tempdir().unwrap();
        let sample = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/sample");
        for ext in ["shp", "shx", "dbf", "prj"] {
            let name = format!("blocks.{ext}");
            std::fs::copy(sample.join(&name), dir.path().join(&name)).unwrap();
        }
        let shp = dir.path().join("blocks.shp");
        let dbf = dir.path().join("blocks.dbf");
        let good = std::fs::read(&dbf).unwrap();
        // cut inside the field descriptors; then a header length of 0 (the dbase crate panics)
        std::fs::write(&dbf, &good[..40]).unwrap();
        let e = read_blocks(&shp, &BlockColumns::default())
            .unwrap_err()
            .to_string();
        assert!(e.starts_with(&format!("{}:", dbf.display())), "{e}");
        assert!(e.contains("ends early") && !e.contains("DbaseError"), "{e}");
        let mut zero = good.clone();
        zero[8..10].copy_from_slice(&[0, 0]);
        std::fs::write(&dbf, &zero).unwrap();
        let e = read_blocks(&shp, &BlockColumns::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("corrupt shapefile or attribute table"), "{e}");
    }

    #[test]
    fn the_missing_id_warning_lists_the_dbf_columns_in_file_order() {
        use shapefile::dbase::{FieldValue, Record, TableWriterBuilder};
        let dir = tempfile::tempdir().unwrap();
        let shp = dir.path().join("no_id.shp");
        let names = ["zeta", "alpha", "mid", "beta", "omega", "kappa"];
        let mut table = TableWriterBuilder::new();
        for n in names {
            table = table.add_character_field(n.try_into().unwrap(), 8);
        }
        let mut w = shapefile::Writer::from_path(&shp, table).unwrap();
        let ring = vec![
            shapefile::Point::new(0.0, 0.0),
            shapefile::Point::new(0.0, 1.0),
            shapefile::Point::new(1.0, 1.0),
            shapefile::Point::new(0.0, 0.0),
        ];
        let square = shapefile::Polygon::new(shapefile::PolygonRing::Outer(ring));
        let mut record = Record::default();
        for n in names {
            record.insert(n.to_string(), FieldValue::Character(Some("x".into())));
        }
        w.write_shape_and_record(&square, &record).unwrap();
        drop(w);
        let (_, warnings) = read_blocks(&shp, &BlockColumns::default()).unwrap();
        let warning = warnings
            .iter()
            .find(|w| w.contains("no `block_id` column"))
            .expect("a warning about the missing id column");
        assert!(
            warning.ends_with("columns present: zeta, alpha, mid, beta, omega, kappa"),
            "{warning}"
        );
    }

    #[test]
    fn geojson_positions_without_y_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("short.geojson");
        let doc = r#"{"type": "Feature", "properties": {"block_id": "B1"},
            "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [1], [0, 1], [0, 0]]]}}"#;
        std::fs::write(&path, doc).unwrap();
        let err = read_blocks(&path, &BlockColumns::default()).unwrap_err();
        assert!(err.to_string().contains("not [x, y"), "{err}");
    }

    /// A GeoJSON file `dir/name` with no `crs` member and one block, `B1`, whose outer ring is
    /// `ring` (GeoJSON positions, e.g. `[0, 0], [1, 0], [1, 1], [0, 0]`).
    fn one_block_geojson(dir: &Path, name: &str, ring: &str) -> std::path::PathBuf {
        let path = dir.join(name);
        let doc = format!(
            r#"{{"type": "FeatureCollection", "features": [{{"type": "Feature",
            "properties": {{"block_id": "B1"}}, "geometry": {{"type": "Polygon",
            "coordinates": [[{ring}]]}}}}]}}"#
        );
        std::fs::write(&path, doc).unwrap();
        path
    }

    #[test]
    fn geojson_without_crs_in_degrees_is_rfc7946_wgs84() {
        let dir = tempfile::tempdir().unwrap();
        let path = one_block_geojson(
            dir.path(),
            "qgis.geojson",
            "[13.4, 52.5], [13.401, 52.5], [13.401, 52.501], [13.4, 52.5]",
        );
        let (set, warnings) = read_blocks(&path, &BlockColumns::default()).unwrap();
        assert_eq!(set.crs.as_ref().and_then(|c| c.epsg), Some(4326));
        assert!(
            warnings.iter().any(|w| w.contains("RFC 7946")),
            "{warnings:?}"
        );
        let (set, warnings, done) = read_blocks_for_cloud(
            &path,
            &BlockColumns::default(),
            Some(&Crs::from_epsg(25833)),
        )
        .unwrap();
        let done = done.expect("reprojected");
        assert_eq!(done.from, "EPSG:4326 (WGS 84)");
        assert!(warnings.iter().any(|w| w.contains("reprojected")));
        // pyproj: Transformer.from_crs(4326, 25833, always_xy=True).transform(13.4, 52.5)
        // = (391390.731, 5817855.241) (ETRS89 = WGS 84 at this level)
        let c = set.blocks[0].geometry.0[0].exterior().0[0];
        assert!(
            (c.x - 391390.731).abs() < 0.05 && (c.y - 5817855.241).abs() < 0.05,
            "{c:?}"
        );
    }

    #[test]
    fn blocks_crs_option_overrides_the_files_crs() {
        let dir = tempfile::tempdir().unwrap();
        let path = one_block_geojson(
            dir.path(),
            "lv95.geojson",
            "[2600000, 1200000], [2600010, 1200000], [2600010, 1200010], [2600000, 1200000]",
        );
        let cols = BlockColumns {
            crs: "EPSG:2056".into(),
            ..Default::default()
        };
        let (set, _) = read_blocks(&path, &cols).unwrap();
        assert_eq!(set.crs.as_ref().and_then(|c| c.epsg), Some(2056));
        let bad = BlockColumns {
            crs: "Swiss grid".into(),
            ..Default::default()
        };
        let err = read_blocks(&path, &bad).unwrap_err().to_string();
        assert!(err.contains("blocks.crs"), "{err}");
    }
}

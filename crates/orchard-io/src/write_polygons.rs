//! Vector outputs for QGIS: block polygons as GeoJSON or ESRI shapefile, and points (e.g. detected
//! apples) as GeoJSON, all written atomically (temporary file + rename; refused without `force`).
//!
//! - GeoJSON: a `FeatureCollection` with the (pre-RFC 7946, still read by QGIS/GDAL) named `crs`
//!   member `urn:ogc:def:crs:EPSG::<code>`, since our coordinates are projected (UTM), not WGS 84.
//!   Block features carry every attribute of the block (a text value that reads back exactly as
//!   a number is written as a JSON number), then the caller's extra columns.
//! - Shapefile: `.shp`, `.shx`, `.dbf` (+ `.prj` with the WKT of the EPSG code when known). Outer
//!   rings are written clockwise and holes counter-clockwise (the shapefile rule). Attribute
//!   columns whose values are all integers become numeric fields, others text; names are cut to
//!   the 10 characters dBase allows. The dBase "last update" date is fixed (2000-01-01) so that the
//!   same blocks give byte-identical files.

use crate::atomic::{check_writable, write_bytes};
use geojson::{Feature, FeatureCollection, Geometry};
use orchard_core::blocks::{Block, BlockSet};
use orchard_core::crs::{wkt_for_epsg, Crs};
use orchard_core::{Error, Result};
use serde_json::{json, Map, Value};
use std::io::Cursor;
use std::path::{Path, PathBuf};

/// Values of one extra column, one per feature.
#[derive(Debug, Clone, PartialEq)]
pub enum ColumnValues {
    /// Numbers (non-finite values are written as null / empty).
    Num(Vec<f64>),
    /// Integers.
    Int(Vec<i64>),
    /// Text.
    Text(Vec<String>),
}

impl ColumnValues {
    fn len(&self) -> usize {
        match self {
            ColumnValues::Num(v) => v.len(),
            ColumnValues::Int(v) => v.len(),
            ColumnValues::Text(v) => v.len(),
        }
    }
    fn json(&self, i: usize) -> Value {
        match self {
            ColumnValues::Num(v) => num(v[i]),
            ColumnValues::Int(v) => json!(v[i]),
            ColumnValues::Text(v) => json!(v[i]),
        }
    }
}

/// A named column of per-feature values (e.g. `mass_kg` per block).
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// Column name (property name; cut to 10 characters in a .dbf).
    pub name: String,
    /// The values, one per feature, in feature order.
    pub values: ColumnValues,
}

impl Column {
    /// A numeric column.
    pub fn num(name: &str, values: Vec<f64>) -> Self {
        Column {
            name: name.into(),
            values: ColumnValues::Num(values),
        }
    }
    /// An integer column.
    pub fn int(name: &str, values: Vec<i64>) -> Self {
        Column {
            name: name.into(),
            values: ColumnValues::Int(values),
        }
    }
    /// A text column.
    pub fn text(name: &str, values: Vec<String>) -> Self {
        Column {
            name: name.into(),
            values: ColumnValues::Text(values),
        }
    }
}

fn num(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

fn check_columns(columns: &[Column], n: usize, path: &Path) -> Result<()> {
    for c in columns {
        if c.values.len() != n {
            return Err(Error::Mismatch(format!(
                "{}: column `{}` has {} values for {n} features",
                path.display(),
                c.name,
                c.values.len()
            )));
        }
    }
    Ok(())
}

/// The GeoJSON `crs` member for a CRS with an EPSG code.
fn crs_member(crs: Option<&Crs>) -> Option<Value> {
    let code = crs?.epsg?;
    Some(json!({"type": "name", "properties": {"name": format!("urn:ogc:def:crs:EPSG::{code}")}}))
}

/// A text attribute as JSON: a number when it reads back exactly as one, else a string.
fn attr_value(s: &str) -> Value {
    if let Ok(i) = s.parse::<i64>() {
        if i.to_string() == s {
            return json!(i);
        }
    }
    if let Ok(f) = s.parse::<f64>() {
        if f.is_finite() && f.to_string() == s {
            return json!(f);
        }
    }
    json!(s)
}

/// Block properties: block_id, row, cultivar, then the other attributes in name order.
fn block_properties(b: &Block) -> Map<String, Value> {
    let mut props = Map::new();
    props.insert("block_id".into(), json!(b.id));
    if let Some(r) = &b.row {
        props.insert("row".into(), attr_value(r));
    }
    if let Some(c) = &b.cultivar {
        props.insert("cultivar".into(), json!(c));
    }
    for (k, v) in &b.attributes {
        if !props.contains_key(k) {
            props.insert(k.clone(), attr_value(v));
        }
    }
    props
}

fn feature(geometry: Geometry, properties: Map<String, Value>) -> Feature {
    Feature {
        geometry: Some(geometry),
        properties: Some(properties),
        ..Feature::default()
    }
}

/// A FeatureCollection named after the file, with the `crs` member when known, as indented
/// JSON. It goes through a `serde_json::Value`, whose maps keep keys in name order, so every
/// object lists its members sorted (`crs`, `features`, `name`, `type`).
fn collection_bytes(path: &Path, crs: Option<&Crs>, features: Vec<Feature>) -> Result<Vec<u8>> {
    let fc = FeatureCollection {
        bbox: None,
        features,
        foreign_members: Some(collection_members(path, crs)),
    };
    let mut bytes = serde_json::to_value(&fc)
        .and_then(|v| serde_json::to_vec_pretty(&v))
        .map_err(|e| Error::bad_input(path, format!("cannot encode GeoJSON: {e}")))?;
    bytes.push(b'\n');
    Ok(bytes)
}

/// Writes the blocks as a GeoJSON FeatureCollection (MultiPolygons with holes), properties =
/// the block's attributes then `extra` columns (one value per block).
pub fn write_blocks_geojson(
    path: &Path,
    blocks: &BlockSet,
    extra: &[Column],
    force: bool,
) -> Result<()> {
    check_columns(extra, blocks.blocks.len(), path)?;
    let features = blocks
        .blocks
        .iter()
        .enumerate()
        .map(|(i, b)| {
            let mut props = block_properties(b);
            for c in extra {
                props.insert(c.name.clone(), c.values.json(i));
            }
            feature(Geometry::from(&b.geometry), props)
        })
        .collect();
    let bytes = collection_bytes(path, blocks.crs.as_ref(), features)?;
    write_bytes(path, &bytes, force)
}

fn stem(path: &Path) -> String {
    path.file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("layer")
        .to_string()
}

/// Writes points (x, y, z world coordinates) as a GeoJSON FeatureCollection of `Point` features
/// with the given per-point columns as properties.
pub fn write_points_geojson(
    path: &Path,
    crs: Option<&Crs>,
    xyz: &[[f64; 3]],
    columns: &[Column],
    force: bool,
) -> Result<()> {
    check_columns(columns, xyz.len(), path)?;
    if let Some(i) = xyz.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
        return Err(Error::bad_input(
            path,
            format!("point {i} has a non-finite coordinate"),
        ));
    }
    // one feature at a time: a collection of 10⁵–10⁶ apples as one JSON tree would take GBs
    let features = xyz.iter().enumerate().map(|(i, p)| {
        let props = columns
            .iter()
            .map(|c| (c.name.clone(), c.values.json(i)))
            .collect();
        feature(Geometry::new_point(*p), props)
    });
    write_collection(path, crs, features, force)
}

/// Writes the bytes of [`collection_bytes`] (the same, byte for byte) one feature at a time,
/// so that only one feature's JSON is in memory at once.
fn write_collection(
    path: &Path,
    crs: Option<&Crs>,
    features: impl Iterator<Item = Feature>,
    force: bool,
) -> Result<()> {
    // the collection's other members, in the order serde_json's maps keep (sorted by name)
    let empty = serde_json::to_value(FeatureCollection {
        bbox: None,
        features: Vec::new(),
        foreign_members: Some(collection_members(path, crs)),
    })
    .map_err(|e| Error::bad_input(path, format!("cannot encode GeoJSON: {e}")))?;
    let members = empty.as_object().cloned().unwrap_or_default();
    // a pretty-printed value nested `depth` levels deep: its lines after the first indented
    let nested = |v: &Value, depth: usize| -> std::io::Result<String> {
        let text = serde_json::to_string_pretty(v).map_err(std::io::Error::other)?;
        Ok(text.replace('\n', &format!("\n{}", "  ".repeat(depth))))
    };
    let mut features = features.peekable();
    crate::atomic::write_with(path, force, |w| {
        w.write_all(b"{")?;
        for (i, (key, value)) in members.iter().enumerate() {
            let name = serde_json::to_string(key).map_err(std::io::Error::other)?;
            write!(w, "{}\n  {name}: ", if i > 0 { "," } else { "" })?;
            if key == "features" && features.peek().is_some() {
                w.write_all(b"[")?;
                let mut first = true;
                for f in features.by_ref() {
                    let v = serde_json::to_value(&f).map_err(std::io::Error::other)?;
                    write!(
                        w,
                        "{}\n    {}",
                        if first { "" } else { "," },
                        nested(&v, 2)?
                    )?;
                    first = false;
                }
                w.write_all(b"\n  ]")?;
            } else {
                w.write_all(nested(value, 1)?.as_bytes())?;
            }
        }
        w.write_all(b"\n}\n")
    })
}

/// The members of a collection besides its features: its name (the file's stem) and its
/// `crs` when known.
fn collection_members(path: &Path, crs: Option<&Crs>) -> Map<String, Value> {
    let mut members = Map::new();
    members.insert("name".into(), json!(stem(path)));
    if let Some(c) = crs_member(crs) {
        members.insert("crs".into(), c);
    }
    members
}

/// The sibling files of a shapefile: .shp, .shx, .dbf, .prj.
pub fn shapefile_parts(shp: &Path) -> [PathBuf; 4] {
    [
        shp.with_extension("shp"),
        shp.with_extension("shx"),
        shp.with_extension("dbf"),
        shp.with_extension("prj"),
    ]
}

enum DbfField {
    Text { name: String, key: String, len: u8 },
    Int { name: String, key: String },
    Extra { name: String, idx: usize, len: u8 },
}

fn dbf_name(name: &str, used: &mut Vec<String>) -> String {
    let mut base: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c
            } else {
                '_'
            }
        })
        .take(10)
        .collect();
    if base.is_empty() {
        base = "field".into();
    }
    let mut cand = base.clone();
    let mut k = 1;
    while used.iter().any(|u| u.eq_ignore_ascii_case(&cand)) {
        let suffix = k.to_string();
        cand = format!("{}{}", &base[..base.len().min(10 - suffix.len())], suffix);
        k += 1;
    }
    used.push(cand.clone());
    cand
}

/// Writes the blocks as an ESRI shapefile (.shp/.shx/.dbf, plus .prj when the CRS's WKT is
/// known), attributes as described in the module docs, then the `extra` columns.
pub fn write_blocks_shapefile(
    path: &Path,
    blocks: &BlockSet,
    extra: &[Column],
    force: bool,
) -> Result<()> {
    check_columns(extra, blocks.blocks.len(), path)?;
    let parts = shapefile_parts(path);
    let prj = blocks.crs.as_ref().and_then(|c| {
        c.wkt
            .clone()
            .or_else(|| c.epsg.and_then(wkt_for_epsg).map(str::to_string))
    });
    for p in &parts[..3] {
        check_writable(p, force)?;
    }
    if prj.is_some() {
        check_writable(&parts[3], force)?;
    }
    // attribute columns: union of keys, block_id/row/cultivar first
    let props: Vec<Map<String, Value>> = blocks.blocks.iter().map(block_properties).collect();
    let mut keys: Vec<String> = vec!["block_id".into()];
    for p in &props {
        for k in p.keys() {
            if !keys.contains(k) {
                keys.push(k.clone());
            }
        }
    }
    let (builder, fields) = dbf_fields(&keys, &props, extra)?;
    let mut shp = Cursor::new(Vec::new());
    let mut shx = Cursor::new(Vec::new());
    let mut dbf = Cursor::new(Vec::new());
    {
        let shape_writer = shapefile::ShapeWriter::with_shx(&mut shp, &mut shx);
        let table = builder.build_with_dest(&mut dbf);
        let mut w = shapefile::Writer::new(shape_writer, table);
        for (i, b) in blocks.blocks.iter().enumerate() {
            let shape = block_shape(path, b)?;
            let rec = block_record(&fields, &props[i], extra, i);
            w.write_shape_and_record(&shape, &rec)
                .map_err(|e| Error::bad_input(path, format!("writing shapefile: {e}")))?;
        }
    }
    let mut dbf = dbf.into_inner();
    if dbf.len() > 4 {
        dbf[1..4].copy_from_slice(&[100, 1, 1]); // fixed "last update" 2000-01-01
    }
    write_bytes(&parts[0], shp.get_ref(), force)?;
    write_bytes(&parts[1], shx.get_ref(), force)?;
    write_bytes(&parts[2], &dbf, force)?;
    if let Some(w) = prj {
        write_bytes(&parts[3], w.as_bytes(), force)?;
    }
    Ok(())
}

/// The dBASE fields: each attribute key (numeric when every value is an integer, text sized to
/// the longest value otherwise; `block_id` always text), then the `extra` columns.
fn dbf_fields(
    keys: &[String],
    props: &[Map<String, Value>],
    extra: &[Column],
) -> Result<(shapefile::dbase::TableWriterBuilder, Vec<DbfField>)> {
    use shapefile::dbase::{FieldName, TableWriterBuilder};
    let mut used = Vec::new();
    let mut fields = Vec::new();
    let mut builder = TableWriterBuilder::new();
    let fname = |n: &str| -> Result<FieldName> {
        FieldName::try_from(n).map_err(|e| Error::param("shapefile field", format!("{n}: {e:?}")))
    };
    for k in keys {
        let all_int = props.iter().all(|p| p.get(k).is_none_or(|v| v.is_i64()));
        let name = dbf_name(k, &mut used);
        if all_int && k != "block_id" {
            builder = builder.add_numeric_field(fname(&name)?, 18, 0);
            fields.push(DbfField::Int {
                name,
                key: k.clone(),
            });
        } else {
            let len = props
                .iter()
                .filter_map(|p| p.get(k))
                .map(|v| json_text(v).len())
                .max()
                .unwrap_or(1)
                .clamp(1, 254) as u8;
            builder = builder.add_character_field(fname(&name)?, len);
            fields.push(DbfField::Text {
                name,
                key: k.clone(),
                len,
            });
        }
    }
    for (idx, c) in extra.iter().enumerate() {
        let name = dbf_name(&c.name, &mut used);
        match &c.values {
            ColumnValues::Num(_) => builder = builder.add_numeric_field(fname(&name)?, 24, 6),
            ColumnValues::Int(_) => builder = builder.add_numeric_field(fname(&name)?, 18, 0),
            ColumnValues::Text(_) => builder = builder.add_character_field(fname(&name)?, 254),
        }
        fields.push(DbfField::Extra {
            name,
            idx,
            len: 254,
        });
    }
    Ok((builder, fields))
}

/// One block's polygon rings (outer, then its holes, per part) as a shapefile polygon.
fn block_shape(path: &Path, b: &Block) -> Result<shapefile::Polygon> {
    let mut rings = Vec::new();
    for poly in &b.geometry.0 {
        let pts = |r: &geo::LineString<f64>| -> Vec<shapefile::Point> {
            r.0.iter()
                .map(|c| shapefile::Point::new(c.x, c.y))
                .collect()
        };
        rings.push(shapefile::PolygonRing::Outer(pts(poly.exterior())));
        for h in poly.interiors() {
            rings.push(shapefile::PolygonRing::Inner(pts(h)));
        }
    }
    if rings.is_empty() {
        return Err(Error::bad_input(
            path,
            format!("block {} has no polygon to write", b.id),
        ));
    }
    Ok(shapefile::Polygon::with_rings(rings))
}

/// One block's dBASE record: its attributes and its row of each `extra` column.
fn block_record(
    fields: &[DbfField],
    props: &Map<String, Value>,
    extra: &[Column],
    i: usize,
) -> shapefile::dbase::Record {
    use shapefile::dbase::{FieldValue, Record};
    let mut rec = Record::default();
    for f in fields {
        match f {
            DbfField::Text { name, key, len } => {
                let s = props.get(key).map(json_text).unwrap_or_default();
                let s: String = s.chars().take(*len as usize).collect();
                rec.insert(name.clone(), FieldValue::Character(Some(s)));
            }
            DbfField::Int { name, key } => {
                let v = props.get(key).and_then(|v| v.as_i64()).map(|v| v as f64);
                rec.insert(name.clone(), FieldValue::Numeric(v));
            }
            DbfField::Extra { name, idx, len } => {
                let v = match &extra[*idx].values {
                    ColumnValues::Num(v) => {
                        FieldValue::Numeric(Some(v[i]).filter(|x| x.is_finite()))
                    }
                    ColumnValues::Int(v) => FieldValue::Numeric(Some(v[i] as f64)),
                    ColumnValues::Text(v) => {
                        FieldValue::Character(Some(v[i].chars().take(*len as usize).collect()))
                    }
                };
                rec.insert(name.clone(), v);
            }
        }
    }
    rec
}

fn json_text(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Null => String::new(),
        other => other.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_written_one_at_a_time_equal_the_collection_written_whole() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("apples.geojson");
        for (n, crs) in [
            (0, None),
            (1, Some(Crs::from_epsg(32633))),
            (5, None),
            (3, Some(Crs::from_epsg(2056))),
        ] {
            let xyz: Vec<[f64; 3]> = (0..n)
                .map(|i| [i as f64 * 1.5, -2.25 * i as f64, 0.1 + i as f64])
                .collect();
            let columns = vec![
                Column::num("radius_m", (0..n).map(|i| 0.04 + i as f64 * 1e-3).collect()),
                Column {
                    name: "block_id".into(),
                    values: ColumnValues::Text((0..n).map(|i| format!("B\"{i}\n")).collect()),
                },
                Column {
                    name: "pass".into(),
                    values: ColumnValues::Int((0..n).map(|i| i as i64).collect()),
                },
            ];
            write_points_geojson(&path, crs.as_ref(), &xyz, &columns, true).unwrap();
            let whole: Vec<Feature> = (0..n)
                .map(|i| {
                    let props = columns
                        .iter()
                        .map(|c| (c.name.clone(), c.values.json(i)))
                        .collect();
                    feature(Geometry::new_point(xyz[i]), props)
                })
                .collect();
            let want = collection_bytes(&path, crs.as_ref(), whole).unwrap();
            let got = std::fs::read(&path).unwrap();
            assert_eq!(
                String::from_utf8(got).unwrap(),
                String::from_utf8(want).unwrap(),
                "{n} points"
            );
        }
    }
    use geo::{LineString, MultiPolygon, Polygon};
    use std::collections::BTreeMap;

    fn square(x0: f64, y0: f64, s: f64) -> LineString<f64> {
        LineString::from(vec![
            (x0, y0),
            (x0 + s, y0),
            (x0 + s, y0 + s),
            (x0, y0 + s),
            (x0, y0),
        ])
    }

    fn set() -> BlockSet {
        let mut attrs = BTreeMap::new();
        attrs.insert("trees".to_string(), "8".to_string());
        let a = Block {
            id: "B01".into(),
            row: Some("1".into()),
            cultivar: Some("Gala".into()),
            geometry: MultiPolygon(vec![Polygon::new(
                square(363_000.0, 5_815_000.0, 10.0),
                vec![square(363_002.0, 5_815_002.0, 2.0)],
            )]),
            attributes: attrs.clone(),
        };
        let b = Block {
            id: "B02".into(),
            row: Some("1".into()),
            cultivar: Some("Jonaprince".into()),
            geometry: MultiPolygon(vec![
                Polygon::new(square(363_020.0, 5_815_000.0, 5.0), vec![]),
                Polygon::new(square(363_030.0, 5_815_000.0, 5.0), vec![]),
            ]),
            attributes: attrs,
        };
        BlockSet {
            path: PathBuf::new(),
            blocks: vec![a, b],
            crs: Some(Crs::from_epsg(25833)),
        }
    }

    #[test]
    fn geojson_blocks_and_points() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("blocks.geojson");
        let extra = [Column::num("mass_kg", vec![12.5, f64::NAN])];
        write_blocks_geojson(&p, &set(), &extra, false).unwrap();
        let v: Value = serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap();
        assert_eq!(
            v["crs"]["properties"]["name"],
            "urn:ogc:def:crs:EPSG::25833"
        );
        let f = &v["features"][0];
        assert_eq!(f["properties"]["block_id"], "B01");
        assert_eq!(f["properties"]["row"], 1);
        assert_eq!(f["properties"]["trees"], 8);
        assert_eq!(f["properties"]["mass_kg"], 12.5);
        assert!(v["features"][1]["properties"]["mass_kg"].is_null());
        assert_eq!(f["geometry"]["coordinates"][0].as_array().unwrap().len(), 2); // outer + hole
        assert_eq!(
            v["features"][1]["geometry"]["coordinates"]
                .as_array()
                .unwrap()
                .len(),
            2
        );
        assert!(write_blocks_geojson(&p, &set(), &extra, false).is_err());
        assert!(write_blocks_geojson(&p, &set(), &[Column::num("x", vec![1.0])], true).is_err());

        let q = dir.path().join("apples.geojson");
        write_points_geojson(
            &q,
            Some(&Crs::from_epsg(25833)),
            &[[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]],
            &[
                Column::int("apple_id", vec![1, 2]),
                Column::text("block_id", vec!["a".into(), "b".into()]),
            ],
            false,
        )
        .unwrap();
        let v: Value = serde_json::from_slice(&std::fs::read(&q).unwrap()).unwrap();
        assert_eq!(v["features"][1]["geometry"]["coordinates"][2], 6.0);
        assert_eq!(v["features"][1]["properties"]["block_id"], "b");
    }

    #[test]
    fn shapefile_round_trip_with_holes_and_prj() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("blocks.shp");
        write_blocks_shapefile(
            &p,
            &set(),
            &[Column::num("mass_kg", vec![1.25, 2.5])],
            false,
        )
        .unwrap();
        let shapes =
            shapefile::read_as::<_, shapefile::Polygon, shapefile::dbase::Record>(&p).unwrap();
        assert_eq!(shapes.len(), 2);
        let (poly, rec) = &shapes[0];
        assert_eq!(poly.rings().len(), 2);
        assert!(matches!(poly.rings()[1], shapefile::PolygonRing::Inner(_)));
        match rec.get("block_id") {
            Some(shapefile::dbase::FieldValue::Character(Some(s))) => assert_eq!(s, "B01"),
            other => panic!("block_id {other:?}"),
        }
        match rec.get("trees") {
            Some(shapefile::dbase::FieldValue::Numeric(Some(v))) => assert_eq!(*v, 8.0),
            other => panic!("trees {other:?}"),
        }
        match shapes[1].1.get("mass_kg") {
            Some(shapefile::dbase::FieldValue::Numeric(Some(v))) => {
                assert!((*v - 2.5).abs() < 1e-9)
            }
            other => panic!("mass_kg {other:?}"),
        }
        assert_eq!(shapes[1].0.rings().len(), 2); // two outer rings
        let prj = std::fs::read_to_string(dir.path().join("blocks.prj")).unwrap();
        assert_eq!(Crs::from_wkt(&prj).unwrap().epsg, Some(25833));
        // byte-identical on rewrite
        let before = std::fs::read(dir.path().join("blocks.dbf")).unwrap();
        assert!(write_blocks_shapefile(&p, &set(), &[], false).is_err());
        let q = dir.path().join("again.shp");
        write_blocks_shapefile(
            &q,
            &set(),
            &[Column::num("mass_kg", vec![1.25, 2.5])],
            false,
        )
        .unwrap();
        assert_eq!(before, std::fs::read(dir.path().join("again.dbf")).unwrap());
    }
}

//! `orchard clip` end to end on a made-up cloud and polygons with known answers: a block with a
//! hole, a MultiPolygon block, two blocks sharing an edge with points exactly on it, red and
//! non-red colours, a NaN point (PLY), a GeoPackage copy of the polygons; plus LAS→LAS and
//! PLY→LAS round trips.

mod common;

use common::{stderr, Csv};
use orchard::cloud::PointChunk;
use orchard::io::write::{write_cloud, WriteOptions};
use std::path::Path;
use std::process::Output;

const RED: [u16; 3] = [150 * 257, 40 * 257, 20 * 257];
const GREEN: [u16; 3] = [40 * 257, 150 * 257, 30 * 257];
const WHITE_RED: [u16; 3] = [250 * 257, 200 * 257, 200 * 257];

/// `orchard clip --cloud CLOUD --blocks BLOCKS --out OUT` with `extra` flags, whatever its exit.
fn clip(cloud: &Path, blocks: &Path, out: &Path, extra: &[&str]) -> Output {
    let (c, b, o) = (common::arg(cloud), common::arg(blocks), common::arg(out));
    let mut args = vec!["clip", "--cloud", c, "--blocks", b, "--out", o];
    args.extend_from_slice(extra);
    common::run(args)
}

/// Blocks: L = [0,10]x[0,10] with a hole [4,6]x[4,6]; R = [10,20]x[0,10] (shares x = 10 with L);
/// M = two squares [30,32]x[0,2] and [34,36]x[0,2].
const BLOCKS: &str = r#"{"type":"FeatureCollection",
 "crs":{"type":"name","properties":{"name":"urn:ogc:def:crs:EPSG::25833"}},
 "features":[
 {"type":"Feature","properties":{"block_id":"L","row":"1","cultivar":"Gala"},
  "geometry":{"type":"Polygon","coordinates":[[[0,0],[10,0],[10,10],[0,10],[0,0]],[[4,4],[6,4],[6,6],[4,6],[4,4]]]}},
 {"type":"Feature","properties":{"block_id":"R","row":"1","cultivar":"Jonaprince"},
  "geometry":{"type":"Polygon","coordinates":[[[10,0],[20,0],[20,10],[10,10],[10,0]]]}},
 {"type":"Feature","properties":{"block_id":"M","row":"2","cultivar":"Gala"},
  "geometry":{"type":"MultiPolygon","coordinates":[[[[30,0],[32,0],[32,2],[30,2],[30,0]]],[[[34,0],[36,0],[36,2],[34,2],[34,0]]]]}}
 ]}"#;

const E0: f64 = 363000.0;
const N0: f64 = 5815000.0;

/// The cloud, in UTM-like coordinates (offset by E0, N0) to exercise f64 precision.
fn cloud() -> (PointChunk, [u64; 3], [u64; 3]) {
    let mut c = PointChunk::default();
    let mut push = |x: f64, y: f64, rgb: [u16; 3]| c.push(E0 + x, N0 + y, 36.5, Some(rgb));
    // L: 3 red, 2 green, 1 bright red (dropped by value), 2 red in the hole (not in L)
    for (x, y) in [(1.0, 1.0), (2.0, 8.0), (9.5, 3.0)] {
        push(x, y, RED);
    }
    push(1.0, 2.0, GREEN);
    push(3.0, 3.0, GREEN);
    push(8.0, 8.0, WHITE_RED);
    push(5.0, 5.0, RED);
    push(4.5, 5.5, RED);
    // exactly on the shared edge x = 10: belongs to exactly one of L, R
    push(10.0, 5.0, RED);
    push(10.0, 2.5, GREEN);
    // R: 2 red 1 green
    push(15.0, 5.0, RED);
    push(19.0, 9.0, RED);
    push(12.0, 1.0, GREEN);
    // M: one red in each part, one green between the parts (outside)
    push(31.0, 1.0, RED);
    push(35.0, 1.0, RED);
    push(33.0, 1.0, GREEN);
    // outside everything
    push(50.0, 50.0, RED);
    // L gets 3 red + 2 green + 1 white = 6, hole 2 excluded; R gets 3 + 2 edge points = 5
    (c, [6, 5, 2], [3, 3, 2])
}

/// The BLOCKS GeoJSON moved by (E0, N0), like the cloud.
fn blocks_geojson() -> String {
    fn shift(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Array(a) if a.len() == 2 && a.iter().all(|x| x.is_number()) => {
                let (x, y) = (a[0].as_f64().unwrap(), a[1].as_f64().unwrap());
                *v = serde_json::json!([E0 + x, N0 + y]);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(shift),
            _ => {}
        }
    }
    let mut doc: serde_json::Value = serde_json::from_str(BLOCKS).unwrap();
    for f in doc["features"].as_array_mut().unwrap() {
        shift(&mut f["geometry"]["coordinates"]);
    }
    doc.to_string()
}

fn setup(dir: &Path) -> std::path::PathBuf {
    let (c, _, _) = cloud();
    let path = dir.join("cloud.las");
    write_cloud(&path, &c, &WriteOptions::with_epsg(25833), false).unwrap();
    std::fs::write(dir.join("blocks.geojson"), blocks_geojson()).unwrap();
    path
}

#[test]
fn clip_gives_the_known_counts_per_block() {
    let dir = tempfile::tempdir().unwrap();
    let cloud_path = setup(dir.path());
    let out = dir.path().join("out");
    let o = clip(
        &cloud_path,
        &dir.path().join("blocks.geojson"),
        &out,
        &["--quiet"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = Csv::read(out.join("blocks.csv"));
    assert_eq!(
        csv.header.join(","),
        "block_id,row,cultivar,area_m2,points_in_block,red_points,file"
    );
    let (_, inside, red) = cloud();
    // the edge point (10, 5) belongs to R under the half-open rule
    let want = [
        ("L", "Gala", 96.0, inside[0], red[0]),
        ("R", "Jonaprince", 100.0, inside[1], red[1]),
        ("M", "Gala", 8.0, inside[2], red[2]),
    ];
    assert_eq!(csv.rows.len(), want.len());
    for (row, (id, cultivar, area, n, r)) in csv.rows.iter().zip(want) {
        assert_eq!(row[0], id);
        assert_eq!(row[2], cultivar);
        assert!((csv.number(row, "area_m2") - area).abs() < 1e-6, "{row:?}");
        assert_eq!(csv.value::<u64>(row, "points_in_block"), n, "{row:?}");
        assert_eq!(csv.value::<u64>(row, "red_points"), r, "{row:?}");
    }
    // red points keep coordinates to the millimetre, colours exactly, and the CRS
    let (info, pts) = orchard::io::CloudReader::read_all(&out.join("L.las")).unwrap();
    assert_eq!(info.crs.as_ref().and_then(|c| c.epsg), Some(25833));
    assert_eq!(pts.len(), 3);
    assert!(pts.rgb.iter().all(|c| *c == RED));
    let mut xs: Vec<f64> = pts.x.iter().map(|x| x - E0).collect();
    xs.sort_by(f64::total_cmp);
    for (got, want) in xs.iter().zip([1.0, 2.0, 9.5]) {
        assert!((got - want).abs() < 5e-4, "{got} vs {want}");
    }
    // a second run without --force refuses and leaves the outputs as they were
    let before = std::fs::read(out.join("blocks.csv")).unwrap();
    let o = clip(
        &cloud_path,
        &dir.path().join("blocks.geojson"),
        &out,
        &["--quiet"],
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--force"));
    assert_eq!(std::fs::read(out.join("blocks.csv")).unwrap(), before);
}

#[test]
fn polygons_in_another_crs_are_reprojected_and_said_so() {
    let dir = tempfile::tempdir().unwrap();
    let cloud_path = setup(dir.path());
    // WGS 84 / UTM 33N over an ETRS89 / UTM 33N cloud: the same grid to the millimetre
    let blocks = dir.path().join("utm_wgs84.geojson");
    std::fs::write(
        &blocks,
        blocks_geojson().replace("EPSG::25833", "EPSG::32633"),
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = clip(&cloud_path, &blocks, &out, &[]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("EPSG:32633") && err.contains("EPSG:25833") && err.contains("reproject"),
        "{err}"
    );
    let reference = dir.path().join("ref");
    let o = clip(
        &cloud_path,
        &dir.path().join("blocks.geojson"),
        &reference,
        &["--quiet"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read(out.join("L.las")).unwrap(),
        std::fs::read(reference.join("L.las")).unwrap()
    );
}

#[test]
fn crs_mismatch_and_disjoint_polygons_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let cloud_path = setup(dir.path());
    let wrong_crs = blocks_geojson().replace("EPSG::25833", "EPSG::99999");
    let lonlat = r#"{"type":"Feature","properties":{"block_id":"X"},"geometry":{"type":"Polygon","coordinates":[[[13.0,52.0],[13.1,52.0],[13.1,52.1],[13.0,52.0]]]}}"#;
    // (case, polygons, extra flags, what the error names)
    let cases: [(&str, String, &[&str], &[&str]); 3] = [
        (
            "polygons in a CRS that cannot be described",
            wrong_crs,
            &[],
            &[
                "b0.geojson",
                "cannot reproject",
                "EPSG:99999",
                "--blocks-crs",
            ],
        ),
        (
            "lon/lat polygons over a UTM cloud",
            lonlat.to_string(),
            &[],
            &["do not overlap", "longitude/latitude"],
        ),
        (
            "an explicitly named column that does not exist",
            blocks_geojson(),
            &["--block-id-column", "BLOCK"],
            &["BLOCK", "block_id"],
        ),
    ];
    for (k, (case, polygons, extra, needles)) in cases.into_iter().enumerate() {
        let blocks = dir.path().join(format!("b{k}.geojson"));
        std::fs::write(&blocks, polygons).unwrap();
        let out = dir.path().join(format!("o{k}"));
        let mut args = extra.to_vec();
        args.push("--quiet");
        let o = clip(&cloud_path, &blocks, &out, &args);
        let err = stderr(&o);
        assert!(!o.status.success(), "{case}: clip succeeded");
        assert!(needles.iter().all(|n| err.contains(n)), "{case}: {err}");
        assert!(
            !out.join("blocks.csv").exists(),
            "{case}: blocks.csv written"
        );
    }
}

#[test]
fn cloud_without_colour_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = PointChunk::default();
    c.push(E0 + 1.0, N0 + 1.0, 30.0, None);
    let path = dir.path().join("nocolour.ply");
    std::fs::write(&path, format!("ply\nformat ascii 1.0\nelement vertex 1\nproperty double x\nproperty double y\nproperty double z\nend_header\n{} {} 30\n", E0 + 1.0, N0 + 1.0)).unwrap();
    std::fs::write(dir.path().join("blocks.geojson"), blocks_geojson()).unwrap();
    let o = clip(
        &path,
        &dir.path().join("blocks.geojson"),
        &dir.path().join("o"),
        &["--quiet"],
    );
    let err = stderr(&o);
    assert!(
        !o.status.success() && err.contains("no RGB colour") && err.contains("nocolour.ply"),
        "{err}"
    );
}

#[test]
fn ply_with_nan_and_geopackage_polygons_clip_like_las_and_geojson() {
    let dir = tempfile::tempdir().unwrap();
    let (c, inside, red) = cloud();
    // binary PLY with uchar colour and one NaN vertex
    let mut body = Vec::new();
    let n = c.len() + 1;
    body.extend_from_slice(format!("ply\nformat binary_little_endian 1.0\ncomment made by a test\nelement vertex {n}\nproperty double x\nproperty double y\nproperty float z\nproperty float nx\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n").as_bytes());
    for i in 0..n {
        let (x, y, z, rgb) = if i < c.len() {
            (c.x[i], c.y[i], c.z[i] as f32, c.rgb[i])
        } else {
            (f64::NAN, N0, 30.0, RED)
        };
        body.extend_from_slice(&x.to_le_bytes());
        body.extend_from_slice(&y.to_le_bytes());
        body.extend_from_slice(&z.to_le_bytes());
        body.extend_from_slice(&0.5f32.to_le_bytes());
        body.extend_from_slice(&[
            (rgb[0] / 257) as u8,
            (rgb[1] / 257) as u8,
            (rgb[2] / 257) as u8,
        ]);
    }
    let ply = dir.path().join("cloud.ply");
    std::fs::write(&ply, body).unwrap();
    // GeoPackage with the same three blocks
    let gpkg = dir.path().join("blocks.gpkg");
    make_gpkg(&gpkg);
    let out = dir.path().join("out");
    let o = clip(&ply, &gpkg, &out, &[]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("dropped 1 point(s) with NaN"), "{err}");
    let csv = Csv::read(out.join("blocks.csv"));
    for (k, row) in csv.rows.iter().enumerate() {
        assert_eq!(
            csv.value::<u64>(row, "points_in_block"),
            inside[k],
            "{row:?}"
        );
        assert_eq!(csv.value::<u64>(row, "red_points"), red[k], "{row:?}");
    }
}

/// Writes a minimal GeoPackage (the tables QGIS reads) holding the three test blocks as WKB.
fn make_gpkg(path: &Path) {
    let conn = rusqlite::Connection::open(path).unwrap();
    conn.execute_batch(
        "CREATE TABLE gpkg_spatial_ref_sys (srs_name TEXT, srs_id INTEGER PRIMARY KEY, organization TEXT, organization_coordsys_id INTEGER, definition TEXT, description TEXT);
         INSERT INTO gpkg_spatial_ref_sys VALUES ('ETRS89 / UTM zone 33N', 25833, 'EPSG', 25833, 'undefined', NULL);
         CREATE TABLE gpkg_contents (table_name TEXT PRIMARY KEY, data_type TEXT, identifier TEXT, description TEXT, last_change TEXT, min_x REAL, min_y REAL, max_x REAL, max_y REAL, srs_id INTEGER);
         INSERT INTO gpkg_contents VALUES ('blocks', 'features', 'blocks', '', '', NULL, NULL, NULL, NULL, 25833);
         CREATE TABLE gpkg_geometry_columns (table_name TEXT, column_name TEXT, geometry_type_name TEXT, srs_id INTEGER, z INTEGER, m INTEGER);
         INSERT INTO gpkg_geometry_columns VALUES ('blocks', 'geom', 'MULTIPOLYGON', 25833, 0, 0);
         CREATE TABLE blocks (fid INTEGER PRIMARY KEY, geom BLOB, block_id TEXT, row INTEGER, cultivar TEXT);",
    )
    .unwrap();
    let ring = |pts: &[(f64, f64)]| {
        let mut v = Vec::new();
        v.extend_from_slice(&(pts.len() as u32).to_le_bytes());
        for (x, y) in pts {
            v.extend_from_slice(&(E0 + x).to_le_bytes());
            v.extend_from_slice(&(N0 + y).to_le_bytes());
        }
        v
    };
    let square = |x0: f64, y0: f64, x1: f64, y1: f64| {
        ring(&[(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)])
    };
    let polygon = |rings: Vec<Vec<u8>>| {
        let mut v = vec![1u8];
        v.extend_from_slice(&3u32.to_le_bytes());
        v.extend_from_slice(&(rings.len() as u32).to_le_bytes());
        for r in rings {
            v.extend(r);
        }
        v
    };
    let blob = |wkb: Vec<u8>| {
        let mut v = b"GP".to_vec();
        v.push(0);
        v.push(1); // little-endian header, no envelope
        v.extend_from_slice(&25833i32.to_le_bytes());
        v.extend(wkb);
        v
    };
    let mut multi = vec![1u8];
    multi.extend_from_slice(&6u32.to_le_bytes());
    multi.extend_from_slice(&2u32.to_le_bytes());
    multi.extend(polygon(vec![square(30.0, 0.0, 32.0, 2.0)]));
    multi.extend(polygon(vec![square(34.0, 0.0, 36.0, 2.0)]));
    let rows: Vec<(Vec<u8>, &str, i64, &str)> = vec![
        (
            blob(polygon(vec![
                square(0.0, 0.0, 10.0, 10.0),
                square(4.0, 4.0, 6.0, 6.0),
            ])),
            "L",
            1,
            "Gala",
        ),
        (
            blob(polygon(vec![square(10.0, 0.0, 20.0, 10.0)])),
            "R",
            1,
            "Jonaprince",
        ),
        (blob(multi), "M", 2, "Gala"),
    ];
    for (g, id, row, cv) in rows {
        conn.execute(
            "INSERT INTO blocks (geom, block_id, row, cultivar) VALUES (?1, ?2, ?3, ?4)",
            rusqlite::params![g, id, row, cv],
        )
        .unwrap();
    }
}

#[test]
fn round_trips_keep_coordinates_to_the_scale_and_colours_exactly() {
    let Some(real) = common::shared_data("real") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    for src in ["las/autzen_trim.las", "ply/color.ply"] {
        let (info, a) = orchard::io::CloudReader::read_all(&real.join(src)).unwrap();
        let scale = info.scale.unwrap_or([0.0001; 3]);
        let out = dir.path().join("rt.las");
        let opts = WriteOptions {
            crs: info.crs.clone(),
            scale,
            offset: info.offset,
            ..Default::default()
        };
        write_cloud(&out, &a, &opts, true).unwrap();
        let (_, b) = orchard::io::CloudReader::read_all(&out).unwrap();
        assert_eq!(a.len(), b.len(), "{src}");
        for i in 0..a.len() {
            assert!(
                (a.x[i] - b.x[i]).abs() <= scale[0] / 2.0 + 1e-9,
                "{src} x[{i}]"
            );
            assert!(
                (a.y[i] - b.y[i]).abs() <= scale[1] / 2.0 + 1e-9,
                "{src} y[{i}]"
            );
            assert!(
                (a.z[i] - b.z[i]).abs() <= scale[2] / 2.0 + 1e-9,
                "{src} z[{i}]"
            );
        }
        assert_eq!(a.rgb, b.rgb, "{src}: colours");
    }
}

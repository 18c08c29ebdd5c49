//! Every public LAS/LAZ/PLY/shapefile/GeoJSON file in `../shared/data/real/` is read through the
//! real binary (`orchard info --check --json`), with point counts checked against the counts
//! that `../shared/data/real/SOURCES.md` lists; every broken file fails cleanly (exit 1 with a
//! message naming the file, never a panic). Skipped with a message when `../shared` is absent
//! outside CI; in CI its absence fails.

mod common;

use serde_json::Value;
use std::path::{Path, PathBuf};

fn real_dir() -> Option<PathBuf> {
    common::shared_data("real")
}

/// Runs `orchard info --check --json FILE`; returns (exit ok, the file's JSON object, stderr).
fn info(path: &Path) -> (bool, Value, String) {
    let out = common::run([
        "info".as_ref(),
        "--check".as_ref(),
        "--json".as_ref(),
        path.as_os_str(),
    ]);
    let (stdout, stderr) = (common::stdout(&out), common::stderr(&out));
    assert!(
        !stderr.contains("panicked"),
        "{}: panicked: {stderr}",
        path.display()
    );
    let v: Value = serde_json::from_str(&stdout).unwrap_or(Value::Null);
    (out.status.success(), v[0].clone(), stderr)
}

#[test]
fn every_readable_cloud_has_the_point_count_of_sources_md() {
    let Some(dir) = real_dir() else { return };
    // (file, points per SOURCES.md, has colour)
    let expected: &[(&str, u64, bool)] = &[
        ("las/autzen_trim.las", 110000, true),
        ("las/autzen_trim.laz", 110000, true),
        ("las/autzen_trim_7.las", 110000, true),
        ("las/1.2-with-color.las", 1065, true),
        ("las/simple.laz", 1065, true),
        ("las/1.2-with-color.copc.laz", 1065, true),
        ("las/warsaw_small.las", 3000, true),
        ("las/crop.las", 510, true),
        ("las/extrabytes.las", 1065, true),
        ("las/lots_of_vlr.las", 1, false),
        ("las/1.2-empty-geotiff-vlrs.las", 43, false),
        ("las/append-bug.laz", 37805, true),
        ("las/fullwave.laz", 10750, true),
        ("las/simple1_3.las", 999, false),
        ("las/1_4_w_evlr.las", 1000, false),
        ("las/1_4_w_evlr.laz", 1000, false),
        ("las/unregistered_extra_bytes.las", 4, false),
        ("las/extra-bytes.laz", 1065, true),
        ("las/point-version-1-point-wise.las", 11781, false),
        ("las/point-color.laz", 1065, true),
        ("las/5points_14.las", 5, false),
        ("las_broken/no-points.las", 0, true),
        ("las_broken/gps-time-nan.las", 1, false),
        ("las_broken/bad-geotiff-keys.las", 10, false),
        ("copyleft/trees/MixedConifer.laz", 37657, false),
        ("copyleft/trees/dbh.laz", 1369, false),
        ("ply/ankylosaurus_mesh.ply", 34820, true),
        ("ply/diamond.ply", 6, true),
        ("ply/diamond_ascii.ply", 6, true),
        ("ply/simple_binary.ply", 3, false),
        ("ply/simple_text.ply", 3, false),
        ("ply/text_extradim.ply", 1, true),
        ("ply/tetrahedron_big_endian.ply", 4, false),
        ("ply/tetrahedron_little_endian.ply", 4, false),
        ("ply/greg_turk_example2_ok_ascii.ply", 8, true),
    ];
    for (f, n, colour) in expected {
        let (ok, v, err) = info(&dir.join(f));
        assert!(ok, "{f}: {err}");
        assert_eq!(v["point_count"].as_u64(), Some(*n), "{f}: header count");
        assert_eq!(v["points_read"].as_u64(), Some(*n), "{f}: points read");
        assert_eq!(v["has_colour"].as_bool(), Some(*colour), "{f}: colour");
    }
    // every las_formats file: 1 or 10 points
    for e in std::fs::read_dir(dir.join("las_formats")).unwrap() {
        let p = e.unwrap().path();
        let (ok, v, err) = info(&p);
        assert!(ok, "{}: {err}", p.display());
        let n = v["points_read"].as_u64().unwrap();
        assert_eq!(Some(n), v["point_count"].as_u64());
        assert!(n == 1 || n == 10, "{}: {n}", p.display());
    }
}

#[test]
fn colour_depth_is_found_per_file() {
    let Some(dir) = real_dir() else { return };
    for (f, depth) in [
        ("las/autzen_trim.las", "bits8"),
        ("las/warsaw_small.las", "bits16"),
        ("las/append-bug.laz", "bits16"),
        ("las/1.2-with-color.copc.laz", "bits8"),
        ("ply/color.ply", "bits8"),
    ] {
        let (ok, v, err) = info(&dir.join(f));
        assert!(ok, "{f}: {err}");
        assert_eq!(v["colour_depth"].as_str(), Some(depth), "{f}");
    }
}

#[test]
fn las_and_laz_of_the_same_points_read_identically() {
    let Some(dir) = real_dir() else { return };
    for (a, b) in [
        ("las/autzen_trim.las", "las/autzen_trim.laz"),
        ("las/autzen_trim.las", "las/autzen_trim_7.las"),
        ("las/1.2-with-color.las", "las/simple.laz"),
        ("las/1_4_w_evlr.las", "las/1_4_w_evlr.laz"),
        // the legacy point-wise LASzip compressor (LASzip 1.x), read by the sequential decoder
        (
            "las/point-version-1-point-wise.las",
            "las/point-version-1-point-wise.laz",
        ),
        // the same, from LASzip 1.2r0, whose VLR stores a chunk size of 0
        (
            "las/1.2-with-color.las",
            "las_broken/simple-laszip-compressor-version-1.2r0.laz",
        ),
    ] {
        let (_, pa) = orchard::io::CloudReader::read_all(&dir.join(a)).unwrap();
        let (_, pb) = orchard::io::CloudReader::read_all(&dir.join(b)).unwrap();
        assert_eq!(pa.x, pb.x, "{a} vs {b}: x");
        assert_eq!(pa.y, pb.y, "{a} vs {b}: y");
        assert_eq!(pa.z, pb.z, "{a} vs {b}: z");
        assert_eq!(pa.rgb, pb.rgb, "{a} vs {b}: rgb");
    }
    // COPC stores points in octree order: same multiset of points
    let (_, mut pa) =
        orchard::io::CloudReader::read_all(&dir.join("las/1.2-with-color.las")).unwrap();
    let (_, mut pc) =
        orchard::io::CloudReader::read_all(&dir.join("las/1.2-with-color.copc.laz")).unwrap();
    let key = |c: &orchard::cloud::PointChunk| {
        let mut v: Vec<(i64, i64, i64, [u16; 3])> = (0..c.len())
            .map(|i| {
                (
                    (c.x[i] * 100.0).round() as i64,
                    (c.y[i] * 100.0).round() as i64,
                    (c.z[i] * 100.0).round() as i64,
                    c.rgb[i],
                )
            })
            .collect();
        v.sort();
        v
    };
    assert_eq!(key(&mut pa), key(&mut pc));
}

/// `ground` reads a LAZ of the legacy point-wise LASzip compressor through the same opener
/// as every reader: the labels are those of the same points as uncompressed LAS.
#[test]
fn ground_labels_a_point_wise_laz_as_it_labels_the_same_las() {
    let Some(dir) = real_dir() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let counts = |name: &str| {
        let stats = tmp.path().join(format!("{name}.json"));
        let out = tmp.path().join(format!("{name}.labelled.laz"));
        common::run_ok(
            [
                "-q".as_ref(),
                "ground".as_ref(),
                "--cloud".as_ref(),
                dir.join("las").join(name).as_os_str(),
                "--out".as_ref(),
                out.as_os_str(),
                "--stats".as_ref(),
                stats.as_os_str(),
            ],
            name,
        );
        let v: Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
        let (_, points) = orchard::io::CloudReader::read_all(&out).unwrap();
        (v["counts"].clone(), points.len())
    };
    let las = counts("point-version-1-point-wise.las");
    let laz = counts("point-version-1-point-wise.laz");
    assert_eq!(las.1, 11781, "points written from the LAS");
    assert!(las.0["ground"].as_u64().unwrap_or(0) > 0, "{:?}", las.0);
    assert_eq!(las, laz);
}

#[test]
fn broken_files_fail_cleanly_with_the_file_named() {
    let Some(dir) = real_dir() else { return };
    for f in [
        "las_broken/1.2-with-color-clipped.las",
        "las_broken/1.2-no-points.las",
        "las_broken/garbage_nVariableLength.las",
        "las_broken/bad_vlr_count.las",
        "las_broken/broken_coder.laz",
        "las_broken/broken_compressor.laz",
        "las_broken/broken_type.laz",
        "las_broken/broken_version.laz",
        "ply/diamond_with_bool.ply",
        "ply/single_elements_err_ascii.ply",
        "ply/no_vertex.ply",
        "ply/header_min_ok_ascii.ply",
    ] {
        let (ok, v, err) = info(&dir.join(f));
        assert!(!ok, "{f} should fail");
        let name = std::path::Path::new(f)
            .file_name()
            .unwrap()
            .to_str()
            .unwrap();
        assert!(
            err.contains(name),
            "{f}: message does not name the file: {err}"
        );
        assert!(v["error"].is_string(), "{f}");
    }
    let (_, _, err) = info(&dir.join("las_broken/1.2-with-color-clipped.las"));
    assert!(err.contains("1065") && err.contains("1064"), "{err}");
}

#[test]
fn every_polygon_file_is_read_or_refused_clearly() {
    let Some(dir) = real_dir() else { return };
    // (file, features)
    for (f, n) in [
        ("vector/autzen_attributes.shp", 5),
        ("vector/autzen_attributes.geojson", 5),
        ("vector/autzen-selection.json", 1),
        ("vector/poly_pb.geojson", 1),
        ("vector/box.shp", 1),
        ("vector/coutwildrnp.shp", 67),
        ("vector/rmnp.geojson", 1),
        ("vector/trio.geojson", 1),
        ("vector/polygon_hole.shp", 1),
        ("vector/polygon.shp", 1),
        ("vector/multi_polygon.shp", 1),
        ("vector/polygonz.shp", 1),
        ("vector/polygonm.shp", 1),
        ("vector/lv95_polygons.shp", 2),
        ("vector/blockgroups.shp", 663),
    ] {
        let (ok, v, err) = info(&dir.join(f));
        assert!(ok, "{f}: {err}");
        assert_eq!(v["features"].as_u64(), Some(n), "{f}");
    }
    let (_, v, _) = info(&dir.join("vector/rmnp.geojson"));
    assert_eq!(v["polygon_parts"].as_u64(), Some(2));
    assert_eq!(v["holes"].as_u64(), Some(1));
    // three rings; which are holes follows ESRI ring orientation (clockwise = outer)
    let (_, v, _) = info(&dir.join("vector/polygon.shp"));
    assert_eq!(
        v["polygon_parts"].as_u64().unwrap() + v["holes"].as_u64().unwrap(),
        3
    );
    let (_, v, _) = info(&dir.join("vector/polygon_hole.shp"));
    assert_eq!(v["holes"].as_u64(), Some(1));
    let (_, v, _) = info(&dir.join("vector/box.shp"));
    assert_eq!(v["crs"]["epsg"].as_u64(), Some(32618));
    let (_, v, _) = info(&dir.join("vector/poly_pb.geojson"));
    assert_eq!(v["crs"]["epsg"].as_u64(), Some(2154));
    // Records padded past their points (the shapefile crate refuses them; GDAL reads them):
    // read in full, 1162 polygons as SOURCES.md lists.
    let (ok, v, err) = info(&dir.join("vector/ne_10m_lakes_north_america.shp"));
    assert!(ok && v["features"].as_u64() == Some(1162), "{err}");
    // MultiPatch only: no polygons at all
    let (ok, _, err) = info(&dir.join("vector/multipatch.shp"));
    assert!(!ok && err.contains("multipatch.shp"), "{err}");
    let (ok, _, err) = info(&dir.join("vector/corrupt_too_long.shp"));
    assert!(err.contains("corrupt_too_long.shp") || ok, "{err}");
}

#[test]
fn records_read_by_position_equal_the_chunk_reader() {
    use orchard::io::reader::CloudRecords;
    use orchard::io::records::PointRecords;
    let Some(dir) = real_dir() else { return };
    fn decode(r: &impl PointRecords) -> (Vec<[f64; 3]>, Vec<[u16; 3]>) {
        let mut buf = Vec::new();
        r.read(0, r.count() as usize, &mut buf).unwrap();
        let recs: Vec<&[u8]> = buf.chunks_exact(r.record_len()).collect();
        (
            recs.iter().map(|b| r.xyz(b)).collect(),
            recs.iter().map(|b| r.rgb(b)).collect(),
        )
    }
    let mut seen = 0;
    for f in [
        "ply/ankylosaurus_mesh.ply",
        "ply/diamond.ply",
        "ply/simple_binary.ply",
        "ply/tetrahedron_big_endian.ply",
        "ply/tetrahedron_little_endian.ply",
        "ply/color.ply",
        "las/autzen_trim.las",
        "las/1_4_w_evlr.las",
        "las/autzen_trim_7.las",
    ] {
        let path = dir.join(f);
        let reader = orchard::io::CloudReader::open(&path).unwrap();
        let colour = reader.info().has_colour;
        let Some(records) = reader.records().unwrap() else {
            continue; // ascii or list properties: chunk reader only
        };
        seen += 1;
        let (xyz, rgb) = match &records {
            CloudRecords::Las(r) => decode(r),
            CloudRecords::Ply(r) => decode(r),
        };
        let (_, all) = orchard::io::CloudReader::read_all(&path).unwrap();
        assert_eq!(xyz.len(), all.len(), "{f}");
        for (i, p) in xyz.iter().enumerate() {
            assert_eq!(*p, [all.x[i], all.y[i], all.z[i]], "{f}: point {i}");
        }
        if colour {
            assert_eq!(rgb, all.rgb, "{f}: colours");
        }
    }
    assert!(seen >= 6, "only {seen} files had fixed-size records");
}

//! A cloud in longitude/latitude degrees run with orchard's metre parameters is refused with a
//! message naming the override (`--cloud-units metre`), whether its CRS says degrees (or, with
//! none of its own, its polygons' does) or only its coordinates look like degrees; a local
//! metre frame near the origin is not mistaken for degrees.

mod common;

use common::{arg, run, stderr};
use std::path::{Path, PathBuf};

/// An ascii PLY of a 8 × 6 grid of 2 m columns of red points, `scale` units apart, at
/// (`x0`, `y0`); returns its path.
fn cloud(dir: &Path, name: &str, x0: f64, y0: f64, scale: f64) -> PathBuf {
    let mut body = String::new();
    let mut n = 0;
    for i in 0..8 {
        for j in 0..6 {
            for k in 0..20 {
                let (x, y, z) = (x0 + i as f64 * scale, y0 + j as f64 * scale, k as f64 * 0.1);
                body.push_str(&format!("{x:.9} {y:.9} {z:.3} 200 20 30\n"));
                n += 1;
            }
        }
    }
    let head = format!(
        "ply\nformat ascii 1.0\nelement vertex {n}\nproperty double x\nproperty double y\nproperty double z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
    );
    let path = dir.join(name);
    std::fs::write(&path, head + &body).unwrap();
    path
}

/// A GeoJSON square around (`x0`, `y0`) of side `side`, with `crs` as its `crs` member (none
/// when empty: RFC 7946 WGS 84 when the coordinates are degrees).
fn blocks(dir: &Path, name: &str, x0: f64, y0: f64, side: f64, crs: &str) -> PathBuf {
    let (a, b, c, d) = (x0 - side * 0.1, y0 - side * 0.1, x0 + side, y0 + side);
    let crs = if crs.is_empty() {
        String::new()
    } else {
        format!(r#""crs": {{"type": "name", "properties": {{"name": "{crs}"}}}},"#)
    };
    let doc = format!(
        r#"{{"type": "FeatureCollection", {crs} "features": [{{"type": "Feature",
        "properties": {{"block_id": "B1", "cultivar": "Gala"}},
        "geometry": {{"type": "Polygon", "coordinates": [[[{a}, {b}], [{c}, {b}], [{c}, {d}], [{a}, {d}], [{a}, {b}]]]}}}}]}}"#
    );
    let path = dir.join(name);
    std::fs::write(&path, doc).unwrap();
    path
}

fn process(cloud: &Path, blocks: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "-q",
        "process",
        "--cloud",
        arg(cloud),
        "--blocks",
        arg(blocks),
        "--out",
        arg(out),
    ];
    args.extend_from_slice(extra);
    run(args)
}

#[test]
fn a_cloud_in_degrees_is_refused_with_the_override_named() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    // 1e-5° ≈ 1 m apart near Berlin: the grid spans 7e-5° across and 1.9 m high
    let deg = cloud(d, "deg.ply", 13.5, 52.5, 1e-5);
    // polygons in RFC 7946 WGS 84: their CRS is geographic
    let wgs84 = blocks(d, "wgs84.geojson", 13.5, 52.5, 1e-4, "");
    let o = process(&deg, &wgs84, &d.join("a"), &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("longitude/latitude degrees"), "{err}");
    assert!(err.contains("--cloud-units metre"), "{err}");
    assert!(
        !d.join("a").exists(),
        "a refused run leaves no output folder"
    );
    // polygons that claim a metre CRS: the coordinates themselves give the degrees away
    let utm = blocks(d, "utm.geojson", 13.5, 52.5, 1e-4, "EPSG:25833");
    let o = process(&deg, &utm, &d.join("b"), &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("look like longitude/latitude degrees"),
        "{err}"
    );
    assert!(err.contains("--cloud-units metre"), "{err}");
    // the override: the user says they are metres, and the run goes on
    let o = process(&deg, &utm, &d.join("c"), &["--cloud-units", "metre"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let manifest = std::fs::read_to_string(d.join("c/manifest.json")).unwrap();
    assert!(manifest.contains("--cloud-units"), "{manifest}");
}

#[test]
fn a_local_metre_frame_near_the_origin_is_not_taken_for_degrees() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    // the same grid 1 m apart at (10, 20): inside ±180/±90, but wider (7 m) than high (1.9 m)
    let local = cloud(d, "local.ply", 10.0, 20.0, 1.0);
    // GeoJSON without `crs` whose coordinates fall within ±180/±90 is read as WGS 84; the
    // cloud's own coordinates decide
    let b = blocks(d, "local.geojson", 10.0, 20.0, 10.0, "");
    let o = process(&local, &b, &d.join("out"), &[]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("degrees ("), "{err}");
}

#[test]
fn sweep_refuses_a_cloud_in_degrees_as_process_does() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let deg = cloud(d, "deg.ply", 13.5, 52.5, 1e-5);
    let wgs84 = blocks(d, "wgs84.geojson", 13.5, 52.5, 1e-4, "");
    let grid = d.join("grid.toml");
    std::fs::write(&grid, "\"detect.dbscan.eps\" = [0.018]\n").unwrap();
    let reference = d.join("counts.csv");
    std::fs::write(&reference, "block_id,apples\nB1,3\n").unwrap();
    let sweep = |out: &str, extra: &[&str]| {
        let mut args = vec![
            "-q",
            "sweep",
            "--cloud",
            arg(&deg),
            "--blocks",
            arg(&wgs84),
            "--grid",
            arg(&grid),
            "--reference",
            arg(&reference),
        ];
        let out = d.join(out);
        args.extend(["--out", arg(&out)]);
        args.extend_from_slice(extra);
        run(args)
    };
    let o = sweep("a", &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("longitude/latitude degrees"), "{err}");
    assert!(err.contains("--cloud-units metre"), "{err}");
    let o = sweep("b", &["--cloud-units", "metre"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

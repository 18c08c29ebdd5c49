//! Polygons in another CRS than the cloud's, through the real binary on the real files of
//! `../shared/data/real/`: reprojected to the cloud's CRS (and said so), RFC 7946 GeoJSON read
//! as WGS 84, clouds in feet recognised and refused unless `--cloud-units` overrides. Skipped
//! with a message when `../shared` is absent outside CI; in CI its absence fails. (A CRS that
//! cannot be described is a clip case, in tests/clip.rs.)

mod common;

use serde_json::Value;
use std::path::{Path, PathBuf};

fn real(rel: &str) -> Option<PathBuf> {
    common::shared_data("real").map(|d| d.join(rel))
}

fn info_json(files: &[&Path]) -> (Vec<Value>, String) {
    let mut args: Vec<&std::ffi::OsStr> = vec!["info".as_ref(), "--json".as_ref()];
    args.extend(files.iter().map(|f| f.as_os_str()));
    let out = common::run(args);
    let err = common::stderr(&out);
    assert!(out.status.success(), "{err}");
    let v: Value = serde_json::from_str(&common::stdout(&out)).unwrap();
    (v.as_array().unwrap().clone(), err)
}

#[test]
fn rfc7946_geojson_is_reprojected_to_a_cloud_in_feet() {
    let (Some(cloud), Some(blocks)) = (
        real("las/autzen_trim.las"),
        real("vector/autzen_attributes.geojson"),
    ) else {
        return;
    };
    let (v, err) = info_json(&[&cloud, &blocks]);
    assert_eq!(v[0]["units"]["unit"], "foot", "{}", v[0]);
    assert!(err.contains("RFC 7946"), "{err}");
    let r = &v[1]["reprojection_to_cloud"];
    assert_eq!(r["from"], "EPSG:4326 (WGS 84)", "{r}");
    assert!(r["to_proj"].as_str().unwrap().contains("+proj=lcc"), "{r}");
    assert_eq!(r["vertices"].as_u64(), Some(48));
    // clip reprojects and says so; these polygons lie north of the trimmed cloud. pyproj
    // (PROJ 9.5.1, 4326 -> the cloud's WKT) puts them at x 636420.8..638885.0 ft; we take
    // NAD83(HARN) as WGS 84 (no datum grid), 3.7 ft (1.1 m) west of that.
    let tmp = tempfile::tempdir().unwrap();
    let out = common::run([
        "clip".as_ref(),
        "--cloud".as_ref(),
        cloud.as_os_str(),
        "--blocks".as_ref(),
        blocks.as_os_str(),
        "--out".as_ref(),
        tmp.path().join("o").as_os_str(),
        "--quiet".as_ref(),
    ]);
    let err = common::stderr(&out);
    assert!(!out.status.success());
    assert!(err.contains("polygons reprojected from EPSG:4326"), "{err}");
    assert!(err.contains("polygons x 63641"), "{err}");
}

#[test]
fn cloud_in_feet_is_refused_unless_its_units_are_overridden() {
    let Some(cloud) = real("las/autzen_trim.las") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    // a block over the whole cloud, in the cloud's own coordinates (no `crs` member)
    let blocks = tmp.path().join("blocks.geojson");
    std::fs::write(
        &blocks,
        r#"{"type": "FeatureCollection", "features": [{"type": "Feature",
        "properties": {"block_id": "A", "cultivar": "Gala"}, "geometry": {"type": "Polygon",
        "coordinates": [[[636000, 848900], [637200, 848900], [637200, 849500], [636000, 849500],
        [636000, 848900]]]}}]}"#,
    )
    .unwrap();
    let run = |extra: &[&str], out: &str| {
        let mut args: Vec<&std::ffi::OsStr> = vec![
            "process".as_ref(),
            "--cloud".as_ref(),
            cloud.as_os_str(),
            "--blocks".as_ref(),
            blocks.as_os_str(),
            "--quiet".as_ref(),
            "--out".as_ref(),
        ];
        let out = tmp.path().join(out);
        args.push(out.as_os_str());
        args.extend(extra.iter().map(|a| std::ffi::OsStr::new(*a)));
        (common::run(args), out)
    };
    let (o, _) = run(&[], "feet");
    let err = common::stderr(&o);
    assert!(!o.status.success());
    assert!(
        err.contains("international feet") && err.contains("--cloud-units metre"),
        "{err}"
    );
    let (o, out) = run(&["--cloud-units", "metre"], "metre");
    assert!(o.status.success(), "{}", common::stderr(&o));
    let m: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["cloud_units"]["unit"], "metre");
    assert_eq!(m["cloud_units"]["source"], "--cloud-units");
}

#[test]
fn polygons_in_the_clouds_crs_are_left_alone() {
    let (Some(cloud), Some(blocks)) = (real("las/crop.las"), real("vector/poly_pb.geojson")) else {
        return;
    };
    let (v, _) = info_json(&[&cloud, &blocks]);
    assert_eq!(v[1]["reprojection_to_cloud"], "none needed", "{}", v[1]);
    assert_eq!(v[0]["units"]["unit"], "metre");
}

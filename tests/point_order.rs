//! `process` does not depend on the order of the points in the file: the committed sample, the
//! same points shuffled (written by the las crate) and the sample's COPC (points stored by
//! octree node) give the same `blocks.csv`, `apples.csv` and GeoJSON, byte for byte.

mod common;

use common::{arg as s, run_ok};
use std::path::Path;

/// The outputs of `process` that must not depend on the order of the input's points.
const DETECTIONS: [&str; 4] = [
    "blocks.csv",
    "apples.csv",
    "blocks.geojson",
    "apples.geojson",
];

/// `orchard process` of `cloud` over the sample's blocks into `out`.
fn process(cloud: &Path, out: &Path) {
    let blocks = common::sample("blocks.geojson");
    run_ok(
        [
            "-q",
            "process",
            "--cloud",
            s(cloud),
            "--blocks",
            &blocks,
            "--out",
            s(out),
        ],
        "process",
    );
}

/// The points of `from` in a seeded random order, as an uncompressed LAS at `to` (same header,
/// same point records); returns how many points moved.
fn shuffled_copy(from: &Path, to: &Path, mut state: u64) -> usize {
    let mut reader = las::Reader::from_path(from).unwrap();
    let mut builder = las::Builder::from(reader.header().clone());
    builder.point_format.is_compressed = false;
    builder.vlrs.retain(|v| !las::laz::is_laszip_vlr(v));
    let original: Vec<las::Point> = reader
        .read_all()
        .unwrap()
        .points()
        .collect::<Result<_, _>>()
        .unwrap();
    let mut order: Vec<usize> = (0..original.len()).collect();
    for i in (1..order.len()).rev() {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        order.swap(i, (state % (i as u64 + 1)) as usize);
    }
    let moved = order.iter().enumerate().filter(|(i, &j)| *i != j).count();
    let mut writer = las::Writer::from_path(to, builder.into_header().unwrap()).unwrap();
    for &j in &order {
        writer.write_point(original[j].clone()).unwrap();
    }
    writer.close().unwrap();
    moved
}

/// Fails unless the run found apples (so an equality of empty outputs cannot pass).
fn assert_found_apples(out: &Path) {
    let apples = common::Csv::read(out.join("apples.csv"));
    assert!(apples.rows.len() > 50, "{} apples", apples.rows.len());
}

#[test]
fn the_same_points_in_another_order_give_the_same_detections() {
    let tmp = tempfile::tempdir().unwrap();
    let laz = std::path::PathBuf::from(common::sample("cloud.laz"));
    let shuffled = tmp.path().join("shuffled.las");
    let moved = shuffled_copy(&laz, &shuffled, 0x9e37_79b9_7f4a_7c15);
    assert!(moved > 600_000, "only {moved} points moved");
    process(&laz, &tmp.path().join("as-flown"));
    process(&shuffled, &tmp.path().join("shuffled"));
    assert_found_apples(&tmp.path().join("as-flown"));
    common::assert_same_files(
        &tmp.path().join("shuffled"),
        &tmp.path().join("as-flown"),
        &DETECTIONS,
        "the shuffled cloud's run",
    );
}

#[test]
fn a_copc_gives_the_same_detections_as_its_laz() {
    let tmp = tempfile::tempdir().unwrap();
    let laz = std::path::PathBuf::from(common::sample("cloud.laz"));
    let copc = tmp.path().join("cloud.copc.laz");
    run_ok(
        ["-q", "index", "--cloud", s(&laz), "--out", s(&copc)],
        "index",
    );
    process(&laz, &tmp.path().join("laz"));
    process(&copc, &tmp.path().join("copc"));
    assert_found_apples(&tmp.path().join("laz"));
    common::assert_same_files(
        &tmp.path().join("copc"),
        &tmp.path().join("laz"),
        &DETECTIONS,
        "the COPC's run",
    );
}

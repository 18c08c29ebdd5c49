//! `orchard index` and reading by block from a COPC file, with the real binary: the sample
//! indexed, then `clip --only-blocks` on the COPC equal to the same on the LAZ, `process
//! --only-blocks` on the COPC equal to that block of a whole run on the COPC; a foreign COPC
//! (written by other software) read by block; a COPC whose hierarchy points outside the file.

mod common;

use common::{arg as s, run as orchard, run_ok, stderr, stdout};
use std::path::{Path, PathBuf};

/// The committed sample indexed as `DIR/cloud.copc.laz`.
fn index_sample(dir: &Path) -> PathBuf {
    let out = dir.join("cloud.copc.laz");
    let cloud = common::sample("cloud.laz");
    let o = run_ok(
        ["-q", "index", "--cloud", &cloud, "--out", s(&out), "--json"],
        "index",
    );
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["points"], 618393, "{v}");
    assert_eq!(v["point_format"], 7);
    let info = run_ok(["info", "--json", s(&out)], "info");
    assert!(
        stdout(&info).contains("\"copc\": true"),
        "{}",
        stdout(&info)
    );
    out
}

/// `blocks.csv` of `orchard CMD --cloud C --blocks B --only-blocks IDS --out OUT`.
fn run_blocks(cmd: &str, cloud: &Path, ids: Option<&str>, out: &Path) -> String {
    let blocks = common::sample("blocks.geojson");
    let mut args = vec!["-q", cmd, "--cloud", s(cloud), "--blocks", &blocks];
    if let Some(ids) = ids {
        args.extend(["--only-blocks", ids]);
    }
    args.extend(["--out", s(out)]);
    run_ok(args, cmd);
    std::fs::read_to_string(out.join("blocks.csv")).unwrap()
}

#[test]
fn one_block_of_a_copc_is_clipped_and_processed_as_from_the_whole_file() {
    let tmp = tempfile::tempdir().unwrap();
    let copc = index_sample(tmp.path());
    let laz = PathBuf::from(common::sample("cloud.laz"));
    let t = |n: &str| tmp.path().join(n);
    // clip: the block's points, counts and red points are those of the LAZ.
    let from_laz = run_blocks("clip", &laz, Some("R1-B02"), &t("clip-laz"));
    let from_copc = run_blocks("clip", &copc, Some("R1-B02"), &t("clip-copc"));
    assert_eq!(from_copc, from_laz);
    assert_eq!(from_copc.lines().count(), 2, "{from_copc}");
    // process: the block's row equals its row in a whole run on the same COPC (and on the LAZ:
    // tests/point_order.rs).
    let part = run_blocks("process", &copc, Some("R1-B02"), &t("part"));
    let whole = run_blocks("process", &copc, None, &t("whole"));
    let row = part.lines().nth(1).unwrap();
    assert!(row.starts_with("R1-B02,"), "{part}");
    assert!(whole.lines().any(|l| l == row), "{row}\nnot in\n{whole}");
}

#[test]
fn a_foreign_copc_is_read_by_block() {
    let Some(copc) = common::shared_data("real/las/1.2-with-color.copc.laz") else {
        return;
    };
    let Some(las) = common::shared_data("real/las/1.2-with-color.las") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    // Two blocks over parts of the cloud (bounds x 635620–638983, y 848900–853535).
    let blocks = tmp.path().join("blocks.geojson");
    let square = |x0: f64, y0: f64, d: f64| {
        format!(
            "[[[{x0},{y0}],[{},{y0}],[{},{}],[{x0},{}],[{x0},{y0}]]]",
            x0 + d,
            x0 + d,
            y0 + d,
            y0 + d
        )
    };
    let gj = format!(
        r#"{{"type":"FeatureCollection","features":[
{{"type":"Feature","properties":{{"block_id":"a"}},"geometry":{{"type":"Polygon","coordinates":{}}}}},
{{"type":"Feature","properties":{{"block_id":"b"}},"geometry":{{"type":"Polygon","coordinates":{}}}}}]}}"#,
        square(636000.0, 849500.0, 1500.0),
        square(638000.0, 852500.0, 900.0)
    );
    std::fs::write(&blocks, gj).unwrap();
    let clip = |cloud: &Path, out: &str| {
        let out = tmp.path().join(out);
        let o = orchard([
            "-q",
            "clip",
            "--cloud",
            s(cloud),
            "--blocks",
            s(&blocks),
            "--only-blocks",
            "b",
            "--out",
            s(&out),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        std::fs::read_to_string(out.join("blocks.csv")).unwrap()
    };
    let (a, b) = (clip(&copc, "from-copc"), clip(&las, "from-las"));
    // every column but the last (`file`: the clipped cloud keeps its input's format, LAZ or LAS)
    let without_file = |t: &str| -> Vec<String> {
        t.lines()
            .map(|l| l.rsplit_once(',').map_or(l, |(head, _)| head).to_string())
            .collect()
    };
    assert_eq!(without_file(&a), without_file(&b));
    let count: u64 = a
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .nth(3)
        .unwrap()
        .parse()
        .unwrap_or(0);
    assert!(a.lines().nth(1).unwrap().starts_with("b,"), "{a}");
    let _ = count;
}

#[test]
fn a_copc_whose_hierarchy_points_outside_the_file_is_a_clear_error() {
    let tmp = tempfile::tempdir().unwrap();
    let copc = index_sample(tmp.path());
    let mut bytes = std::fs::read(&copc).unwrap();
    // The COPC info VLR (after the 375-byte header and its 54-byte VLR header): the root
    // hierarchy page's offset and size; every entry's offset moved past the end of the file.
    let info = 375 + 54;
    let at = u64::from_le_bytes(bytes[info + 40..info + 48].try_into().unwrap()) as usize;
    let size = u64::from_le_bytes(bytes[info + 48..info + 56].try_into().unwrap()) as usize;
    let beyond = (bytes.len() as u64 + 4096).to_le_bytes();
    for e in (at..at + size).step_by(32) {
        bytes[e + 16..e + 24].copy_from_slice(&beyond);
    }
    let bad = tmp.path().join("bad.copc.laz");
    std::fs::write(&bad, &bytes).unwrap();
    let out = tmp.path().join("out");
    let blocks = common::sample("blocks.geojson");
    let o = orchard([
        "-q",
        "clip",
        "--cloud",
        s(&bad),
        "--blocks",
        &blocks,
        "--only-blocks",
        "R1-B01",
        "--out",
        s(&out),
    ]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains("bad.copc.laz")
            && err.contains("hierarchy")
            && err.contains("outside the file"),
        "{err}"
    );
    assert!(!out.join("blocks.csv").exists());
}

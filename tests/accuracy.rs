//! Accuracy of the default `orchard process` on an orchard from an independent generator
//! (`../shared/data/foreign/uav/small_3001`, scored in its own truth schema by `orchard
//! evaluate`), with thresholds a little below the figures measured when they were set
//! (BENCHMARKS.md, "Detector accuracy, session 13"), so a regression fails. The data is
//! required when `CI=true`; elsewhere the test skips with a message when it is absent.

mod common;

use common::arg as s;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Precision over apples >= 25 % seen, at least. Measured when set (session 13, the default
/// detector with the growth from red seeds and the saturation test): precision 0.979, recall
/// 0.955, F1 0.967, radius MAE 2.25 mm, no fallen apple. Without the growth recall was 0.938
/// and F1 0.960 (BENCHMARKS.md, "Detector accuracy, session 13"), which the recall and F1
/// minimums refuse.
const PRECISION_MIN: f64 = 0.97;
/// Recall over apples >= 25 % seen, at least.
const RECALL_MIN: f64 = 0.945;
/// F1 over apples >= 25 % seen, at least.
const F1_MIN: f64 = 0.962;
/// Radius MAE over matched apples, at most (mm).
const RADIUS_MAE_MAX_MM: f64 = 2.5;
/// Fallen apples detected, at most.
const FALLEN_MAX: u64 = 2;

/// The foreign orchard's folder (see [`common::shared_data`]).
fn foreign_small() -> Option<PathBuf> {
    let cloud = common::shared_data("foreign/uav/small_3001/cloud.laz")?;
    Some(cloud.parent().expect("a folder").to_path_buf())
}

/// Runs `orchard ARGS`, which must not panic: (exit ok, stdout, stderr).
fn orchard(args: &[&str]) -> (bool, String, String) {
    let out = common::run(args);
    let stderr = common::stderr(&out);
    assert!(!stderr.contains("panicked"), "panicked: {stderr}");
    (out.status.success(), common::stdout(&out), stderr)
}

#[test]
fn default_process_holds_its_accuracy_on_the_small_foreign_orchard() {
    let Some(dir) = foreign_small() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let (ok, _, err) = orchard(&[
        "--quiet",
        "process",
        "--cloud",
        s(&dir.join("cloud.laz")),
        "--blocks",
        s(&dir.join("blocks.shp")),
        "--out",
        s(&out),
    ]);
    assert!(ok, "process failed: {err}");
    let (ok, json, err) = orchard(&[
        "evaluate",
        "--truth",
        s(&dir),
        "--apples",
        s(&out.join("apples.csv")),
        "--blocks",
        s(&out.join("blocks.csv")),
        "--json",
    ]);
    assert!(ok, "evaluate failed: {err}");
    assert!(
        err.contains("no mass_kg column"),
        "the inferred mass is said: {err}"
    );
    let e: Value = serde_json::from_str(&json).unwrap();
    let num = |path: &str| -> f64 {
        e.pointer(path)
            .and_then(Value::as_f64)
            .unwrap_or_else(|| panic!("{path} in {e}"))
    };
    // the guard and pollinator apples are not yield: 775 apples on the blocks' own trees
    assert_eq!(num("/truth_apples"), 775.0);
    let (p, r, f1) = (
        num("/visible25/precision"),
        num("/visible25/recall"),
        num("/visible25/f1"),
    );
    let mae_mm = num("/radius_mae_m") * 1000.0;
    eprintln!("small_3001: precision {p:.3}, recall {r:.3}, F1 {f1:.3} (>= 25 % seen), radius MAE {mae_mm:.2} mm");
    assert!(p >= PRECISION_MIN, "precision {p:.3} < {PRECISION_MIN}");
    assert!(r >= RECALL_MIN, "recall {r:.3} < {RECALL_MIN}");
    assert!(f1 >= F1_MIN, "F1 {f1:.3} < {F1_MIN}");
    assert!(
        mae_mm <= RADIUS_MAE_MAX_MM,
        "radius MAE {mae_mm:.2} mm > {RADIUS_MAE_MAX_MM}"
    );
    // fallen apples and plates on the ground are handled by default
    let fallen = e
        .pointer("/false_positives_by_kind/fallen_apple")
        .and_then(Value::as_u64)
        .unwrap_or(0);
    assert!(fallen <= FALLEN_MAX, "{fallen} fallen apples detected");
    // the recall classes cover every yield apple
    let classes = e["recall_by_class"].as_array().unwrap();
    let vis: u64 = classes
        .iter()
        .filter(|c| c["group"] == "visible_fraction")
        .map(|c| c["apples"].as_u64().unwrap())
        .sum();
    assert_eq!(vis, 775);
    // the block mass in parts: the detections' parts add up to the block estimate, and the
    // matched seen apples' true mass plus the missed ones to the seen crop (up to the
    // harvest's per-apple density scatter)
    let parts = e["mass_parts"]["blocks"].as_array().unwrap();
    let blocks = e["blocks"].as_array().unwrap();
    assert_eq!(parts.len(), 2);
    for (p, b) in parts.iter().zip(blocks) {
        assert_eq!(p["block_id"], b["block_id"]);
        let kg = |v: &Value, k: &str| v[k].as_f64().unwrap_or_else(|| panic!("{k} in {v}"));
        let detected =
            kg(p, "seen_matched_kg") + kg(p, "weak_matched_kg") + kg(p, "false_positive_kg");
        let est = kg(b, "est_mass_kg");
        assert!((detected - est).abs() < 0.01 * est, "{detected} vs {est}");
        let seen = kg(p, "seen_matched_true_kg") + kg(p, "seen_missed_kg");
        let truth = kg(b, "truth_mass_visible25_kg");
        assert!((seen - truth).abs() < 0.02 * truth, "{seen} vs {truth}");
        assert!(kg(p, "seen_missed_kg") < 0.1 * truth);
    }
    let radius: u64 = e["radius_by_class"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["group"] == "visible_fraction")
        .map(|c| c["matched"].as_u64().unwrap())
        .sum();
    assert_eq!(radius, num("/all/tp") as u64);
}

/// `orchard evaluate` on the truth and the apples.csv in folder `t`.
fn evaluate_in(t: &Path) -> (bool, String, String) {
    orchard(&[
        "evaluate",
        "--truth",
        s(t),
        "--apples",
        s(&t.join("apples.csv")),
    ])
}

#[test]
fn truth_without_radius_is_an_error_naming_file_and_columns() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    std::fs::write(
        t.join("truth_apples.csv"),
        "apple_id,block_id,x,y,z\n1,B1,0,0,1\n",
    )
    .unwrap();
    std::fs::write(
        t.join("harvest.csv"),
        "block_id,cultivar,apples,mass_kg,apples_visible25,mass_visible25_kg\nB1,Gala,1,0.2,1,0.2\n",
    )
    .unwrap();
    std::fs::write(
        t.join("apples.csv"),
        "apple_id,block_id,x,y,z,radius_m\n1,B1,0,0,1,0.04\n",
    )
    .unwrap();
    let (ok, _, err) = evaluate_in(t);
    assert!(!ok);
    assert!(err.contains("truth_apples.csv"), "{err}");
    assert!(
        err.contains("radius_m") && err.contains("visible_fraction"),
        "{err}"
    );
    // a truth that matches no detection at all warns (here: detections in another CRS)
    std::fs::write(
        t.join("truth_apples.csv"),
        "block_id,cultivar,x,y,z,radius_m,visible_fraction\nB1,Gala,10,10,1,0.04,0.5\n",
    )
    .unwrap();
    let (ok, _, err) = evaluate_in(t);
    assert!(ok, "{err}");
    assert!(err.contains("warning") && err.contains("same CRS"), "{err}");
}

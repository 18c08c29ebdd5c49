//! `process --calibration`: synth → process → calibrate → process again with the calibration;
//! the calibrated masses in blocks.csv equal the fitted values calibrate reported in pairs.csv.

mod common;

use common::{run_ok, Csv};

#[test]
fn calibrated_masses_equal_the_fitted_values() {
    let dir = tempfile::tempdir().unwrap();
    let d = |s: &str| dir.path().join(s).to_str().unwrap().to_string();
    let (cloud, blocks) = (d("orch/cloud.laz"), d("orch/blocks.shp"));
    let process = |out: &str, extra: &[&str]| {
        let mut args = vec!["process", "--cloud", &cloud, "--blocks", &blocks];
        args.extend(["--out", out]);
        args.extend_from_slice(extra);
        args.push("--quiet");
        run_ok(args, &format!("process into {out}"));
    };
    let orch = dir.path().join("orch");
    common::assert_success(&common::synth_tiny(&orch, 4, 2, &["--seed", "3"]), "synth");
    process(&d("run1"), &[]);
    run_ok(
        [
            "calibrate",
            "--estimates",
            &d("run1/blocks.csv"),
            "--harvest",
            &d("orch/harvest.csv"),
            "--out",
            &d("cal"),
            "--quiet",
        ],
        "calibrate",
    );
    process(&d("run2"), &["--calibration", &d("cal/calibration.toml")]);
    let fitted = Csv::read(dir.path().join("cal/pairs.csv")).by_key("block_id", "fitted_kg");
    let run2 = Csv::read(dir.path().join("run2/blocks.csv"));
    let calibrated = run2.by_key("block_id", "mass_kg_calibrated");
    let lower = run2.by_key("block_id", "mass_kg_calibrated_lower");
    assert_eq!(fitted.len(), 4);
    for (id, f) in &fitted {
        let c = calibrated[id];
        assert!((c - f).abs() < 1e-3 * f.abs().max(1.0), "{id}: {c} vs {f}");
        assert!(lower[id] < c, "{id}: interval");
    }
}

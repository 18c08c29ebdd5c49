//! The unseen-crop estimate end to end: the real binary on small synthetic orchards whose seen
//! share varies between blocks (`synth --occlusion varied`), where the whole harvest of every
//! block is known (`harvest.csv`).
//!
//! - the 95 % interval of `mass_total_kg` covers the harvest in most blocks over a few seeds;
//! - `calibrate --predictor mass_total_kg` fitted on 3 blocks predicts the others within its
//!   prediction intervals (`predictions.csv`).

mod common;

use common::{arg, run_ok, synth_tiny, Csv};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// A tiny orchard of one row of 14 blocks of 3 trees with a varied seen share, processed; returns
/// (synth folder, process folder).
fn orchard(tmp: &Path, seed: u32) -> (PathBuf, PathBuf) {
    let synth = tmp.join(format!("synth{seed}"));
    let s = seed.to_string();
    // LAS and a sparser ground: the same orchard, written and read faster
    let flags = [
        "--occlusion",
        "varied",
        "--seed",
        &s,
        "--format",
        "las",
        "--ground-density-factor",
        "0.3",
    ];
    let o = synth_tiny(&synth, 14, 3, &flags);
    common::assert_success(&o, "synth");
    let out = tmp.join(format!("run{seed}"));
    process(&synth, &out, &[]);
    (synth, out)
}

/// `orchard process` on a synthetic orchard's cloud and blocks into `out`, with `extra` flags.
fn process(synth: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let (cloud, blocks) = (synth.join("cloud.las"), synth.join("blocks.geojson"));
    let mut args = vec![
        "--quiet",
        "process",
        "--cloud",
        arg(&cloud),
        "--blocks",
        arg(&blocks),
        "--out",
        arg(out),
    ];
    args.extend_from_slice(extra);
    run_ok(args, "process")
}

fn harvest(synth: &Path) -> HashMap<String, f64> {
    Csv::read(synth.join("harvest.csv")).by_key("block_id", "mass_kg")
}

#[test]
fn interval_covers_the_harvest_over_seeds() {
    let tmp = tempfile::tempdir().unwrap();
    let (mut covered, mut blocks) = (0, 0);
    for seed in [1, 2, 3] {
        let (synth, out) = orchard(tmp.path(), seed);
        let truth = harvest(&synth);
        let est = Csv::read(out.join("blocks.csv"));
        for r in &est.rows {
            let id = est.get(r, "block_id");
            let (lo, hi) = (
                est.get(r, "mass_total_lo_kg"),
                est.get(r, "mass_total_hi_kg"),
            );
            assert!(
                !lo.is_empty() && !hi.is_empty(),
                "seed {seed} block {id}: no estimate"
            );
            let (lo, hi): (f64, f64) = (lo.parse().unwrap(), hi.parse().unwrap());
            let h = truth[id];
            blocks += 1;
            if lo <= h && h <= hi {
                covered += 1;
            }
        }
    }
    assert_eq!(blocks, 42);
    assert!(
        covered as f64 >= 0.85 * blocks as f64,
        "the 95 % interval covers {covered} of {blocks} blocks"
    );
}

/// In each of the three orchards three blocks are weighed, chosen from the estimates alone
/// (smallest, middle, largest whole mass), and the other eleven predicted. The eleven share one
/// fitted line, so they miss together or not at all: the coverage is pooled over the orchards.
/// The intervals are those of the weighted through-origin fit (`calibrate::weights`): the slope's
/// uncertainty with t(2) and each block's own whole-mass uncertainty.
#[test]
fn three_weighed_blocks_predict_the_rest_within_their_intervals() {
    let tmp = tempfile::tempdir().unwrap();
    let runs: Vec<_> = [1, 2, 3]
        .into_iter()
        .map(|seed| {
            let (synth, out) = orchard(tmp.path(), seed);
            (seed, synth, out)
        })
        .collect();
    let (mut inside, mut predicted) = (0, 0);
    for (seed, synth, out) in &runs {
        let (i, n) = three_weighed_predict_the_rest(tmp.path(), *seed, synth, out);
        eprintln!("seed {seed}: 3 weighed blocks predict {i} of {n} within their 95 % intervals");
        inside += i;
        predicted += n;
    }
    assert_eq!(predicted, 33);
    assert!(
        inside as f64 >= 0.85 * predicted as f64,
        "3 weighed blocks per orchard predict {inside} of {predicted} within their 95 % intervals"
    );
}

/// Weighs three blocks of the orchard `synth` (process output `out`), calibrates on them and
/// returns how many of the other blocks fall inside their 95 % prediction intervals, and how
/// many were predicted.
fn three_weighed_predict_the_rest(
    tmp: &Path,
    seed: u32,
    synth: &Path,
    out: &Path,
) -> (usize, usize) {
    let truth = harvest(synth);
    let est = Csv::read(out.join("blocks.csv"));
    let mut by_total: Vec<(f64, String)> = est
        .rows
        .iter()
        .map(|r| {
            (
                est.number(r, "mass_total_kg"),
                est.get(r, "block_id").to_string(),
            )
        })
        .collect();
    by_total.sort_by(|a, b| a.0.total_cmp(&b.0));
    let weighed: Vec<&str> = [0, by_total.len() / 2, by_total.len() - 1]
        .iter()
        .map(|&i| by_total[i].1.as_str())
        .collect();
    let mut sheet = String::from("block_id,mass_kg\n");
    for id in &weighed {
        sheet.push_str(&format!("{id},{}\n", truth[*id]));
    }
    let sheet_path = tmp.join(format!("three-{seed}.csv"));
    std::fs::write(&sheet_path, sheet).unwrap();
    let cal = tmp.join(format!("cal-{seed}"));
    run_ok(
        [
            "--quiet",
            "calibrate",
            "--estimates",
            arg(&out.join("blocks.csv")),
            "--harvest",
            arg(&sheet_path),
            "--predictor",
            "mass_total_kg",
            "--out",
            arg(&cal),
        ],
        "calibrate",
    );
    let toml_text = std::fs::read_to_string(cal.join("calibration.toml")).unwrap();
    let cal_toml: toml::Value = toml::from_str(&toml_text).unwrap();
    assert_eq!(
        cal_toml["mass"]["predictor"].as_str(),
        Some("mass_total_kg")
    );
    // the comparison names both predictors
    let cmp = cal_toml["comparison"].as_array().unwrap();
    for p in ["mass_kg", "mass_total_kg"] {
        assert!(
            cmp.iter().any(|c| c["predictor"].as_str() == Some(p)),
            "{p}"
        );
    }
    let pred = Csv::read(cal.join("predictions.csv"));
    assert_eq!(pred.rows.len(), 14);
    let (mut inside, mut predicted) = (0, 0);
    for r in &pred.rows {
        let id = pred.get(r, "block_id");
        let role = pred.get(r, "role");
        assert_eq!(role == "harvested", weighed.contains(&id), "{id}: {role}");
        if role != "predicted" {
            continue;
        }
        predicted += 1;
        let (lo, hi) = (pred.number(r, "lower_kg"), pred.number(r, "upper_kg"));
        if lo <= truth[id] && truth[id] <= hi {
            inside += 1;
        }
    }
    (inside, predicted)
}

#[test]
fn the_model_switched_off_leaves_the_whole_crop_columns_empty_and_says_so() {
    let tmp = tempfile::tempdir().unwrap();
    let (synth, on) = orchard(tmp.path(), 4);
    let cfg = tmp.path().join("off.toml");
    std::fs::write(&cfg, "[unseen]\nenabled = false\n").unwrap();
    let off = tmp.path().join("off");
    let o = process(&synth, &off, &["--config", arg(&cfg)]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!stderr.contains("no whole-crop estimate"), "{stderr}");
    let (a, b) = (
        Csv::read(on.join("blocks.csv")),
        Csv::read(off.join("blocks.csv")),
    );
    assert_eq!(
        a.column("mass_kg"),
        b.column("mass_kg"),
        "detections unchanged"
    );
    assert!(a.column("mass_total_kg").iter().all(|v| !v.is_empty()));
    assert!(b.column("mass_total_kg").iter().all(|v| v.is_empty()));
    assert!(b
        .column("mass_total_note")
        .iter()
        .all(|v| *v == "unseen model switched off"));
}

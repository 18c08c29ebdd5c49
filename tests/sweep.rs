//! `orchard sweep` end to end on a small synthetic orchard (`orchard synth`, two blocks with
//! truth): rows equal `process` runs with the same setting and seed, a one-setting grid equals
//! `process`, thread count does not change `sweep.csv`, best.toml is a config `process` takes,
//! and bad grids, values and references fail before any work with clear messages.

mod common;

use common::{arg as s, run as orchard, run_ok, stderr, Csv};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::OnceLock;

/// The synthetic orchard, made once for all tests of this file.
fn data() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap().keep();
        let out = dir.join("orchard");
        common::assert_success(&common::synth_tiny(&out, 2, 2, &[]), "synth");
        out
    })
}

/// (apples, mass_kg) per block from a `process` blocks.csv.
fn process_blocks(dir: &Path) -> HashMap<String, (u64, f64)> {
    let csv = Csv::read(dir.join("blocks.csv"));
    csv.rows
        .iter()
        .map(|r| {
            let apples = csv.value(r, "apples");
            let id = csv.get(r, "block_id").to_string();
            (id, (apples, csv.number(r, "mass_kg")))
        })
        .collect()
}

/// (apples, mass_kg) of `block` in row `row` of a sweep.csv.
fn sweep_block(csv: &Csv, row: &[String], block: &str) -> (u64, f64) {
    (
        csv.value(row, &format!("{block}_apples")),
        csv.number(row, &format!("{block}_mass_kg")),
    )
}

fn run_process(tmp: &Path, name: &str, config: Option<&Path>) -> HashMap<String, (u64, f64)> {
    let d = data();
    let out = tmp.join(name);
    let mut args = vec![
        "process".to_string(),
        "--cloud".into(),
        s(&d.join("cloud.laz")).into(),
        "--blocks".into(),
        s(&d.join("blocks.geojson")).into(),
        "--out".into(),
        s(&out).into(),
        "--quiet".into(),
        "--seed".into(),
        "7".into(),
        // sweep runs no ground handling unless asked; process's default local-ground test is
        // turned off so both see the same red points
        "--ground".into(),
        "none".into(),
    ];
    if let Some(c) = config {
        args.push("--config".into());
        args.push(s(c).into());
    }
    run_ok(args, "process");
    process_blocks(&out)
}

fn sweep_args<'a>(grid: &'a Path, out: &'a Path, extra: &[&'a str]) -> Vec<String> {
    let d = data();
    let mut v: Vec<String> = vec![
        "sweep".into(),
        "--cloud".into(),
        s(&d.join("cloud.laz")).into(),
        "--blocks".into(),
        s(&d.join("blocks.geojson")).into(),
        "--grid".into(),
        s(grid).into(),
        "--out".into(),
        s(out).into(),
        "--quiet".into(),
        "--seed".into(),
        "7".into(),
    ];
    v.extend(extra.iter().map(|x| x.to_string()));
    v
}

fn run_sweep(grid: &Path, out: &Path, extra: &[&str]) -> Output {
    orchard(sweep_args(grid, out, extra))
}

#[test]
fn rows_equal_process_runs_and_best_toml_is_a_config() {
    let tmp = tempfile::tempdir().unwrap();
    let grid = tmp.path().join("grid.toml");
    std::fs::write(
        &grid,
        "eps = [0.011, 0.016]\n\"detect.dbscan.min_pts\" = [6, 9]\n",
    )
    .unwrap();
    let out = tmp.path().join("sw");
    let truth = data().to_path_buf();
    let o = run_sweep(&grid, &out, &["--truth", s(&truth)]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["sweep.csv", "best.toml", "sweep.png", "sweep.svg"] {
        assert!(out.join(f).is_file(), "missing {f}");
    }
    let sweep = Csv::read(out.join("sweep.csv"));
    let (h, rows) = (&sweep.header, &sweep.rows);
    assert_eq!(rows.len(), 4);
    assert_eq!(h[1], "detect.dbscan.eps");
    assert_eq!(h[2], "detect.dbscan.min_pts");
    // Settings in grid order, first parameter slowest.
    let vals: Vec<(String, String)> = rows.iter().map(|r| (r[1].clone(), r[2].clone())).collect();
    assert_eq!(
        vals,
        [
            ("0.011", "6"),
            ("0.011", "9"),
            ("0.016", "6"),
            ("0.016", "9")
        ]
        .map(|(a, b)| (a.to_string(), b.to_string()))
    );
    // Two settings, each checked against a separate `process` run.
    for k in [1usize, 2] {
        let cfg = tmp.path().join(format!("set{k}.toml"));
        std::fs::write(
            &cfg,
            format!(
                "[detect.dbscan]\neps = {}\nmin_pts = {}\n",
                rows[k][1], rows[k][2]
            ),
        )
        .unwrap();
        let p = run_process(tmp.path(), &format!("p{k}"), Some(&cfg));
        assert_eq!(p.len(), 2);
        let mut total = 0;
        for (id, (apples, mass)) in &p {
            let (sa, sm) = sweep_block(&sweep, &rows[k], id);
            assert_eq!(sa, *apples, "setting {k}, block {id}: apples");
            assert!(
                (sm - mass).abs() < 1e-9,
                "setting {k}, block {id}: mass {sm} vs {mass}"
            );
            total += apples;
        }
        assert_eq!(sweep.value::<u64>(&rows[k], "total_apples"), total);
    }
    // The settings differ (otherwise the comparison above could not fail on a mix-up).
    let totals: std::collections::BTreeSet<&str> =
        sweep.column("total_apples").into_iter().collect();
    assert!(totals.len() > 1, "all settings gave the same count");
    // Truth scores present and in range.
    for v in sweep.numbers("f1_visible25") {
        assert!((0.0..=1.0).contains(&v));
    }
    // best.toml: a config file process accepts, holding the best row's values.
    let best: Vec<&Vec<String>> = rows
        .iter()
        .filter(|r| sweep.get(r, "best") == "1")
        .collect();
    assert_eq!(best.len(), 1);
    let obj = h.iter().position(|x| x.starts_with("objective_")).unwrap();
    assert_eq!(h[obj], "objective_f1-visible25");
    let max = rows
        .iter()
        .map(|r| r[obj].parse::<f64>().unwrap())
        .fold(f64::MIN, f64::max);
    assert_eq!(best[0][obj].parse::<f64>().unwrap(), max);
    let cfg = orchard::config::Config::from_file(&out.join("best.toml")).unwrap();
    assert_eq!(cfg.detect.dbscan.eps.to_string(), best[0][1]);
    assert_eq!(cfg.detect.dbscan.min_pts.to_string(), best[0][2]);
    assert_eq!(cfg.run.seed, 7);
    let text = std::fs::read_to_string(out.join("best.toml")).unwrap();
    assert!(text.contains("# objective: f1-visible25"), "{text}");
    // Refuses to overwrite without --force, overwrites with it.
    let again = run_sweep(&grid, &out, &["--truth", s(&truth)]);
    assert!(!again.status.success());
    assert!(stderr(&again).contains("--force"));
    let forced = run_sweep(&grid, &out, &["--truth", s(&truth), "--force"]);
    assert!(forced.status.success(), "{}", stderr(&forced));
}

#[test]
fn one_setting_grid_equals_process_and_reference_errors_are_computed() {
    let tmp = tempfile::tempdir().unwrap();
    let grid = tmp.path().join("one.toml");
    // The default value, so `process` without a config is the same setting.
    std::fs::write(&grid, "\"detect.dbscan.eps\" = [0.018]\n").unwrap();
    let p = run_process(tmp.path(), "p", None);
    // Reference: the process result shifted, so the errors are known exactly.
    let refp = tmp.path().join("counts.csv");
    let mut ids: Vec<&String> = p.keys().collect();
    ids.sort();
    let mut text = String::from("block_id,apples,mass_kg\n");
    for (k, id) in ids.iter().enumerate() {
        let (a, m) = p[*id];
        text.push_str(&format!("{id},{},{}\n", a + 10 * (k as u64 + 1), m - 2.0));
    }
    std::fs::write(&refp, text).unwrap();
    let out = tmp.path().join("sw");
    let o = run_sweep(&grid, &out, &["--reference", s(&refp)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let sweep = Csv::read(out.join("sweep.csv"));
    let rows = &sweep.rows;
    assert_eq!(rows.len(), 1);
    for (id, (a, m)) in &p {
        let (sa, sm) = sweep_block(&sweep, &rows[0], id);
        assert_eq!(sa, *a, "block {id}");
        assert!((sm - m).abs() < 1e-9, "block {id}");
    }
    let get = |n: &str| sweep.number(&rows[0], n);
    // estimates − reference: −10 and −20 apples, +2 kg each
    assert_eq!(get("apples_diff"), -30.0);
    assert!((get("apples_mae") - 15.0).abs() < 1e-9);
    assert!((get("apples_rmse") - 250f64.sqrt()).abs() < 1e-3);
    assert!((get("mass_diff_kg") - 4.0).abs() < 0.01);
    assert!((get("mass_mae_kg") - 2.0).abs() < 0.01);
    assert!((get("objective_apples-mae") - 15.0).abs() < 1e-9);
    // two blocks: no R²
    assert_eq!(sweep.get(&rows[0], "apples_r2"), "");

    // --only-blocks limits the blocks and the comparison.
    let out2 = tmp.path().join("sw2");
    let o = run_sweep(
        &grid,
        &out2,
        &["--reference", s(&refp), "--only-blocks", ids[1]],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let sweep2 = Csv::read(out2.join("sweep.csv"));
    let h2 = &sweep2.header;
    assert!(h2.iter().any(|x| *x == format!("{}_apples", ids[1])));
    assert!(!h2.iter().any(|x| *x == format!("{}_apples", ids[0])));
    assert_eq!(sweep2.number(&sweep2.rows[0], "apples_diff"), -20.0);
    assert_eq!(
        sweep_block(&sweep2, &sweep2.rows[0], ids[1]),
        sweep_block(&sweep, &rows[0], ids[1])
    );
}

#[test]
fn thread_count_does_not_change_the_sweep() {
    let tmp = tempfile::tempdir().unwrap();
    let grid = tmp.path().join("grid.toml");
    std::fs::write(
        &grid,
        "[detect.dbscan]\neps = [0.012, 0.018]\n[detect.ransac]\nthreshold = [0.006, 0.008]\n",
    )
    .unwrap();
    let truth = data().to_path_buf();
    let mut csvs = Vec::new();
    for t in ["1", "2"] {
        let out = tmp.path().join(format!("t{t}"));
        let o = run_sweep(&grid, &out, &["--truth", s(&truth), "--threads", t]);
        assert!(o.status.success(), "{}", stderr(&o));
        csvs.push(std::fs::read_to_string(out.join("sweep.csv")).unwrap());
        csvs.push(std::fs::read_to_string(out.join("best.toml")).unwrap());
    }
    assert_eq!(csvs[0], csvs[2]);
    assert_eq!(csvs[1], csvs[3]);
    assert_eq!(csvs[0].lines().count(), 5);
}

#[test]
fn unknown_names_and_bad_values_fail_before_work() {
    let tmp = tempfile::tempdir().unwrap();
    let truth = data().to_path_buf();
    let cases: [(&str, &[&str]); 6] = [
        (
            "\"detect.dbscan.epsilon\" = [0.01]\n",
            &[
                "unknown grid parameter",
                "detect.dbscan.eps",
                "colour.saturation_min",
            ],
        ),
        ("eps = [0.01, 0.0]\n", &["detect.dbscan.eps", "must be > 0"]),
        ("min_pts = [6, 0]\n", &["min_pts", "at least 1"]),
        ("eps = []\n", &["empty list"]),
        (
            "\"detect.ransac.threshold\" = [-0.01]\n",
            &["detect.ransac.threshold"],
        ),
        (
            "max_iterations = [10]\n",
            &["ambiguous", "detect.ransac.max_iterations"],
        ),
    ];
    for (k, (grid_text, needles)) in cases.iter().enumerate() {
        let grid = tmp.path().join(format!("g{k}.toml"));
        std::fs::write(&grid, grid_text).unwrap();
        let out = tmp.path().join(format!("o{k}"));
        let o = run_sweep(&grid, &out, &["--truth", s(&truth)]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{grid_text}: {err}");
        for n in *needles {
            assert!(err.contains(n), "{grid_text}: `{n}` not in {err}");
        }
        assert!(!out.join("sweep.csv").exists());
    }
    // A reference naming blocks that are not in the polygons; unknown --only-blocks.
    let grid = tmp.path().join("ok.toml");
    std::fs::write(&grid, "eps = [0.015]\n").unwrap();
    let refp = tmp.path().join("ref.csv");
    std::fs::write(&refp, "block_id,apples\nR1-B01,100\nNOPE-7,5\n").unwrap();
    // (case, output folder, flags, what the error names); each fails with exit 1.
    let cases: [(&str, &str, &[&str], &[&str]); 3] = [
        (
            "reference blocks not in the polygons",
            "r",
            &["--reference", s(&refp)],
            &["NOPE-7", "not in the polygons"],
        ),
        (
            "unknown --only-blocks",
            "r2",
            &["--truth", s(&truth), "--only-blocks", "R1-B01,XX"],
            &["XX", "R1-B02"],
        ),
        (
            "an objective the reference cannot give",
            "r3",
            &["--truth", s(&truth), "--objective", "mass-r2"],
            &["at least 3 blocks"],
        ),
    ];
    for (case, dir, flags, needles) in cases {
        let o = run_sweep(&grid, &tmp.path().join(dir), flags);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{case}: {err}");
        assert!(needles.iter().all(|n| err.contains(n)), "{case}: {err}");
    }
    // No reference at all is a usage error.
    let o = run_sweep(&grid, &tmp.path().join("r4"), &[]);
    assert_ne!(o.status.code(), Some(0));
    assert!(!tmp.path().join("r4").join("sweep.csv").exists());
}

#[test]
fn paper_grid_file_has_the_15_combinations() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/sweep-paper.toml");
    let cfg = orchard::config::Config::default();
    let g = orchard::sweep::Grid::from_file(&path, &cfg).unwrap();
    assert_eq!(g.len(), 15);
    let s = g.settings(&cfg, false).unwrap();
    let pairs: Vec<(f64, usize)> = s
        .iter()
        .map(|x| (x.config.detect.dbscan.eps, x.config.detect.dbscan.min_pts))
        .collect();
    assert_eq!(pairs[0], (0.010, 6));
    assert_eq!(pairs[7], (0.015, 8));
    assert_eq!(pairs[14], (0.020, 10));
}

#[test]
fn colour_settings_get_their_own_read_and_equal_process() {
    let tmp = tempfile::tempdir().unwrap();
    let grid = tmp.path().join("colour.toml");
    std::fs::write(&grid, "\"colour.saturation_min\" = [0.25, 0.6]\n").unwrap();
    let out = tmp.path().join("sw");
    let truth = data().to_path_buf();
    let mut a = sweep_args(&grid, &out, &["--truth", s(&truth)]);
    a.retain(|x| x != "--quiet");
    let o = orchard(a);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("2 read(s) of the cloud"), "{err}");
    let sweep = Csv::read(out.join("sweep.csv"));
    let rows = &sweep.rows;
    let cfg = tmp.path().join("c.toml");
    std::fs::write(&cfg, "[colour]\nsaturation_min = 0.6\n").unwrap();
    let p = run_process(tmp.path(), "p", Some(&cfg));
    assert_ne!(
        sweep.get(&rows[0], "total_apples"),
        sweep.get(&rows[1], "total_apples"),
        "the colour threshold changed nothing"
    );
    for (id, (apples, mass)) in &p {
        let (sa, sm) = sweep_block(&sweep, &rows[1], id);
        assert_eq!(sa, *apples, "block {id}");
        assert!((sm - mass).abs() < 1e-9, "block {id}");
    }
}

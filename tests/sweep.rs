//! `orchard sweep` end to end on a small synthetic orchard (`orchard synth`, two blocks with
//! truth): rows equal `process` runs with the same setting and seed, a one-setting grid equals
//! `process`, thread count does not change `sweep.csv`, best.toml is a config `process` takes,
//! and bad grids, values and references fail before any work with clear messages.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn orchard(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_orchard"))
        .args(args)
        .output()
        .expect("run orchard")
}

fn ok(args: &[&str]) -> Output {
    let o = orchard(args);
    assert!(
        o.status.success(),
        "orchard {:?} failed:\n{}",
        args,
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// The synthetic orchard, made once for all tests of this file.
fn data() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap().keep();
        let out = dir.join("orchard");
        ok(&[
            "synth",
            "--preset",
            "tiny",
            "--blocks-per-row",
            "2",
            "--trees-per-block",
            "2",
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ]);
        out
    })
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let h = r.headers().unwrap().iter().map(String::from).collect();
    let rows = r
        .records()
        .map(|x| x.unwrap().iter().map(String::from).collect())
        .collect();
    (h, rows)
}

/// (apples, mass_kg) per block from a `process` blocks.csv.
fn process_blocks(dir: &Path) -> HashMap<String, (u64, f64)> {
    let (h, rows) = read_csv(&dir.join("blocks.csv"));
    let c = |n: &str| h.iter().position(|x| x == n).unwrap();
    let (id, a, m) = (c("block_id"), c("apples"), c("mass_kg"));
    rows.iter()
        .map(|r| {
            (
                r[id].clone(),
                (r[a].parse().unwrap(), r[m].parse().unwrap()),
            )
        })
        .collect()
}

/// (apples, mass_kg) of `block` in row `row` of a sweep.csv.
fn sweep_block(h: &[String], row: &[String], block: &str) -> (u64, f64) {
    let c = |n: String| h.iter().position(|x| *x == n).unwrap();
    (
        row[c(format!("{block}_apples"))].parse().unwrap(),
        row[c(format!("{block}_mass_kg"))].parse().unwrap(),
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
    let a: Vec<&str> = args.iter().map(|x| x.as_str()).collect();
    ok(&a);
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
    let v = sweep_args(grid, out, extra);
    let a: Vec<&str> = v.iter().map(|x| x.as_str()).collect();
    orchard(&a)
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
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["sweep.csv", "best.toml", "sweep.png", "sweep.svg"] {
        assert!(out.join(f).is_file(), "missing {f}");
    }
    let (h, rows) = read_csv(&out.join("sweep.csv"));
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
            let (sa, sm) = sweep_block(&h, &rows[k], id);
            assert_eq!(sa, *apples, "setting {k}, block {id}: apples");
            assert!(
                (sm - mass).abs() < 1e-9,
                "setting {k}, block {id}: mass {sm} vs {mass}"
            );
            total += apples;
        }
        let c = h.iter().position(|x| x == "total_apples").unwrap();
        assert_eq!(rows[k][c].parse::<u64>().unwrap(), total);
    }
    // The settings differ (otherwise the comparison above could not fail on a mix-up).
    let c = h.iter().position(|x| x == "total_apples").unwrap();
    let totals: std::collections::BTreeSet<&str> = rows.iter().map(|r| r[c].as_str()).collect();
    assert!(totals.len() > 1, "all settings gave the same count");
    // Truth scores present and in range.
    let f1 = h.iter().position(|x| x == "f1_visible25").unwrap();
    for r in &rows {
        let v: f64 = r[f1].parse().unwrap();
        assert!((0.0..=1.0).contains(&v));
    }
    // best.toml: a config file process accepts, holding the best row's values.
    let best_col = h.iter().position(|x| x == "best").unwrap();
    let best: Vec<&Vec<String>> = rows.iter().filter(|r| r[best_col] == "1").collect();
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
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
    let forced = run_sweep(&grid, &out, &["--truth", s(&truth), "--force"]);
    assert!(
        forced.status.success(),
        "{}",
        String::from_utf8_lossy(&forced.stderr)
    );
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
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (h, rows) = read_csv(&out.join("sweep.csv"));
    assert_eq!(rows.len(), 1);
    for (id, (a, m)) in &p {
        let (sa, sm) = sweep_block(&h, &rows[0], id);
        assert_eq!(sa, *a, "block {id}");
        assert!((sm - m).abs() < 1e-9, "block {id}");
    }
    let get = |n: &str| -> f64 {
        rows[0][h.iter().position(|x| x == n).unwrap()]
            .parse()
            .unwrap()
    };
    // estimates − reference: −10 and −20 apples, +2 kg each
    assert_eq!(get("apples_diff"), -30.0);
    assert!((get("apples_mae") - 15.0).abs() < 1e-9);
    assert!((get("apples_rmse") - 250f64.sqrt()).abs() < 1e-3);
    assert!((get("mass_diff_kg") - 4.0).abs() < 0.01);
    assert!((get("mass_mae_kg") - 2.0).abs() < 0.01);
    assert!((get("objective_apples-mae") - 15.0).abs() < 1e-9);
    // two blocks: no R²
    assert_eq!(
        rows[0][h.iter().position(|x| x == "apples_r2").unwrap()],
        ""
    );

    // --only-blocks limits the blocks and the comparison.
    let out2 = tmp.path().join("sw2");
    let o = run_sweep(
        &grid,
        &out2,
        &["--reference", s(&refp), "--only-blocks", ids[1]],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (h2, rows2) = read_csv(&out2.join("sweep.csv"));
    assert!(h2.iter().any(|x| *x == format!("{}_apples", ids[1])));
    assert!(!h2.iter().any(|x| *x == format!("{}_apples", ids[0])));
    let c = h2.iter().position(|x| x == "apples_diff").unwrap();
    assert_eq!(rows2[0][c].parse::<f64>().unwrap(), -20.0);
    assert_eq!(
        sweep_block(&h2, &rows2[0], ids[1]),
        sweep_block(&h, &rows[0], ids[1])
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
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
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
        let err = String::from_utf8_lossy(&o.stderr);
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
    let o = run_sweep(&grid, &tmp.path().join("r"), &["--reference", s(&refp)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("NOPE-7") && err.contains("not in the polygons"),
        "{err}"
    );
    let o = run_sweep(
        &grid,
        &tmp.path().join("r2"),
        &["--truth", s(&truth), "--only-blocks", "R1-B01,XX"],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("XX") && err.contains("R1-B02"), "{err}");
    // An objective the reference cannot give.
    let o = run_sweep(
        &grid,
        &tmp.path().join("r3"),
        &["--truth", s(&truth), "--objective", "mass-r2"],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("at least 3 blocks"), "{err}");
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
    let v = sweep_args(&grid, &out, &["--truth", s(&truth)]);
    let mut a: Vec<&str> = v.iter().map(|x| x.as_str()).collect();
    a.retain(|x| *x != "--quiet");
    let o = orchard(&a);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("2 read(s) of the cloud"), "{err}");
    let (h, rows) = read_csv(&out.join("sweep.csv"));
    let cfg = tmp.path().join("c.toml");
    std::fs::write(&cfg, "[colour]\nsaturation_min = 0.6\n").unwrap();
    let p = run_process(tmp.path(), "p", Some(&cfg));
    let red = h.iter().position(|x| x == "total_apples").unwrap();
    assert_ne!(
        rows[0][red], rows[1][red],
        "the colour threshold changed nothing"
    );
    for (id, (apples, mass)) in &p {
        let (sa, sm) = sweep_block(&h, &rows[1], id);
        assert_eq!(sa, *apples, "block {id}");
        assert!((sm - mass).abs() < 1e-9, "block {id}");
    }
}

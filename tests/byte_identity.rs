//! Every command's outputs, hashed and compared with a committed list: a change that is meant to
//! keep behaviour (a refactoring, a dependency swap) must leave every output file byte for byte
//! as it was.
//!
//! Three tests run the real binary, each on its own data, with `-q` and default threads:
//!
//! - `sample/…`: the committed sample orchard (`data/sample/`): `synth` (the recipe of
//!   `scripts/make-sample.sh`), `clip`, `ground` (cloud, `--stats` and the printed counts),
//!   `process` (default, `--ground csf`, `--ground none`, and default with `--threads 1`), `sweep`
//!   (a 2 × 2 grid with `--truth`), `evaluate` (table and `--json`), `plan` in two tasks, the
//!   tasks' own commands and `merge`, `config` (default and `configs/paper.toml`) and `info`
//!   (table, and `--json --check`).
//! - `medium/…`: the 14-block foreign orchard `../shared/data/foreign/uav/medium_3003` (8 M
//!   points): `process`, `calibrate` on its harvest sheet, `calibrate --apply`, `evaluate`, and
//!   `process --calibration` of the sample with that calibration. Absent shared data skips this
//!   test with a message outside CI and fails it in CI.
//! - `lidar2d/…`: `lidar2d simulate` (paper scene, seed 7), `register`, `trees` on its map, `run`,
//!   `evaluate --runs 2`, `run` on the committed MCAP bag, and `info` of three bag storages.
//!
//! How outputs are hashed and normalised is described in `byte_identity/recorder.rs`.
//!
//! Regenerating the list: `ORCHARD_UPDATE_CHECKSUMS=1 cargo test --release --test byte_identity`
//! writes the hashes of this build instead of comparing. Do that only for a change that is meant
//! to change outputs, and say which in the commit; the committed list comes from the build before
//! the change it guards.

mod common;
#[path = "byte_identity/recorder.rs"]
mod recorder;

use recorder::{check_group, sample_dir, update_mode, Recorder};
use std::path::Path;

#[test]
fn sample_outputs_are_unchanged() {
    let sample_dir = sample_dir();
    let mut r = Recorder::new(&[(&sample_dir, "<SAMPLE>")]);
    let (cloud, geojson, shp) = (
        common::sample("cloud.laz"),
        common::sample("blocks.geojson"),
        common::sample("blocks.shp"),
    );
    sample_synth_clip_ground(&mut r, &cloud, &geojson);
    let whole = sample_process_plan_merge(&mut r, &cloud, &geojson);
    sample_sweep_evaluate(&mut r, &sample_dir, &cloud, &geojson, &whole);
    sample_config_info(&mut r, &cloud, &shp, &geojson);
    check_group("sample", r.hashes);
}

/// `synth` with the sample's recipe, `clip` and `ground` of the sample.
fn sample_synth_clip_ground(r: &mut Recorder, cloud: &str, geojson: &str) {
    let synth = r.path("synth");
    r.run(
        "sample/synth",
        &[
            "--seed",
            "2025",
            "synth",
            "--preset",
            "small",
            "--leaf-density-factor",
            "0.2",
            "--ground-density-factor",
            "0.14",
            "--out",
            &synth,
        ],
        false,
    );
    r.files("sample/synth", &synth);

    let clip = r.path("clip");
    let c = [
        "clip", "--cloud", cloud, "--blocks", geojson, "--out", &clip,
    ];
    r.run("sample/clip", &c, false);
    r.files("sample/clip", &clip);

    let ground = r.path("ground");
    std::fs::create_dir(&ground).unwrap();
    let (gcloud, gstats) = (r.path("ground/cloud.laz"), r.path("ground/stats.json"));
    let g = [
        "ground", "--cloud", cloud, "--out", &gcloud, "--stats", &gstats,
    ];
    r.run("sample/ground", &g, true);
    r.files("sample/ground", &ground);
}

/// `process` (default and three variants), the two-task plan, its tasks run as any engine would,
/// and their merge; returns the default run's folder.
fn sample_process_plan_merge(r: &mut Recorder, cloud: &str, geojson: &str) -> String {
    // The default run and the two-task plan, as plan_merge sets them up.
    let _ = common::sample_whole_run_and_plan(r.tmp.path(), &[]);
    let (whole, plan) = (r.path("whole"), r.path("plan"));
    r.files("sample/process", &whole);
    for (case, extra) in [
        ("sample/process-csf", &["--ground", "csf"][..]),
        ("sample/process-none", &["--ground", "none"][..]),
        ("sample/process-threads1", &["--threads", "1"][..]),
    ] {
        let out = r.path(case.trim_start_matches("sample/"));
        let mut a = vec!["process", "--cloud", cloud, "--blocks", geojson];
        a.extend_from_slice(extra);
        a.extend(["--out", &out]);
        r.run(case, &a, false);
        r.files(case, &out);
    }
    // The plan, then its tasks as any engine would run them, then the merge.
    r.files("sample/plan", &plan);
    let mut tasks = csv::Reader::from_path(Path::new(&plan).join("tasks.csv")).unwrap();
    let col = tasks.headers().unwrap().iter().position(|h| h == "command");
    let commands: Vec<String> = tasks
        .records()
        .map(|t| t.unwrap()[col.expect("command column")].to_string())
        .collect();
    assert_eq!(commands.len(), 2);
    for cmd in &commands {
        let o = std::process::Command::new("sh")
            .args(["-c", cmd])
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{cmd}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    r.files("sample/plan-tasks", &format!("{plan}/parts"));
    let merged = r.path("merged");
    let (p1, p2) = (
        format!("{plan}/parts/task-0001"),
        format!("{plan}/parts/task-0002"),
    );
    r.run(
        "sample/merge",
        &["merge", "--out", &merged, "--parts", &p1, &p2],
        false,
    );
    r.files("sample/merge", &merged);
    whole
}

/// `sweep` over a 2 × 2 grid with the sample's truth, and `evaluate` of the default run.
fn sample_sweep_evaluate(
    r: &mut Recorder,
    sample_dir: &Path,
    cloud: &str,
    geojson: &str,
    whole: &str,
) {
    let grid = r.path("grid.toml");
    std::fs::write(
        &grid,
        "\"detect.dbscan.eps\" = [0.012, 0.015]\n\"detect.dbscan.min_pts\" = [6, 8]\n",
    )
    .unwrap();
    let sweep = r.path("sweep");
    let sample_root = sample_dir.to_string_lossy().into_owned();
    let s = [
        "sweep",
        "--cloud",
        cloud,
        "--blocks",
        geojson,
        "--grid",
        &grid,
        "--truth",
        &sample_root,
        "--out",
        &sweep,
    ];
    r.run("sample/sweep", &s, false);
    r.files("sample/sweep", &sweep);

    let (apples, blocks) = (format!("{whole}/apples.csv"), format!("{whole}/blocks.csv"));
    let e = [
        "evaluate",
        "--truth",
        &sample_root,
        "--apples",
        &apples,
        "--blocks",
        &blocks,
    ];
    r.run("sample/evaluate", &e, false);
    r.run(
        "sample/evaluate-json",
        &[&e[..], &["--json"]].concat(),
        false,
    );
}

/// `config` (built-in and the paper's file) and `info` (table, and JSON with checks).
fn sample_config_info(r: &mut Recorder, cloud: &str, shp: &str, geojson: &str) {
    r.run("sample/config", &["config"], false);
    let paper = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/paper.toml");
    let paper = paper.to_string_lossy();
    r.run(
        "sample/config-paper",
        &["--config", &paper, "config"],
        false,
    );
    r.run("sample/info", &["info", cloud, shp, geojson], false);
    r.run(
        "sample/info-json-check",
        &["info", "--json", "--check", cloud, shp],
        false,
    );
}

#[test]
fn medium_orchard_outputs_are_unchanged() {
    let Some(medium) = common::shared_data("foreign/uav/medium_3003") else {
        assert!(
            !update_mode(),
            "ORCHARD_UPDATE_CHECKSUMS=1 needs ../shared/data: the list would lose the medium lines"
        );
        return;
    };
    let sample_dir = sample_dir();
    let mut r = Recorder::new(&[(&medium, "<MEDIUM>"), (&sample_dir, "<SAMPLE>")]);
    let m = |name: &str| medium.join(name).to_string_lossy().into_owned();
    let (cloud, shp, harvest) = (m("cloud.laz"), m("blocks.shp"), m("harvest.csv"));
    let process = r.path("process");
    r.run(
        "medium/process",
        &[
            "process", "--cloud", &cloud, "--blocks", &shp, "--out", &process,
        ],
        false,
    );
    r.files("medium/process", &process);

    let blocks = format!("{process}/blocks.csv");
    let calibrate = r.path("calibrate");
    let c = [
        "calibrate",
        "--estimates",
        &blocks,
        "--harvest",
        &harvest,
        "--out",
        &calibrate,
    ];
    r.run("medium/calibrate", &c, false);
    r.files("medium/calibrate", &calibrate);

    let toml = format!("{calibrate}/calibration.toml");
    let apply = r.path("calibrate-apply");
    let a = [
        "calibrate",
        "--estimates",
        &blocks,
        "--apply",
        &toml,
        "--out",
        &apply,
    ];
    r.run("medium/calibrate-apply", &a, false);
    r.files("medium/calibrate-apply", &apply);

    let apples = format!("{process}/apples.csv");
    let medium_root = medium.to_string_lossy().into_owned();
    let e = [
        "evaluate",
        "--truth",
        &medium_root,
        "--apples",
        &apples,
        "--blocks",
        &blocks,
    ];
    r.run("medium/evaluate", &e, false);

    // A calibration applied to another flight (the sample: one process run, not a second
    // 8 M-point one).
    let calibrated = r.path("sample-calibrated");
    let (scloud, sblocks) = (
        common::sample("cloud.laz"),
        common::sample("blocks.geojson"),
    );
    let p = [
        "process",
        "--cloud",
        &scloud,
        "--blocks",
        &sblocks,
        "--calibration",
        &toml,
        "--out",
        &calibrated,
    ];
    r.run("medium/sample-calibrated", &p, false);
    r.files("medium/sample-calibrated", &calibrated);
    check_group("medium", r.hashes);
}

#[test]
fn lidar2d_outputs_are_unchanged() {
    let bags = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/bags");
    let mut r = Recorder::new(&[(&bags, "<BAGS>")]);
    let sim = r.path("simulate");
    let seed = ["--seed", "7"];
    let s = [
        &seed[..],
        &["lidar2d", "simulate", "--scene", "paper", "--out", &sim],
    ]
    .concat();
    r.run("lidar2d/simulate", &s, true);
    r.files("lidar2d/simulate", &sim);

    let (scans, odometry) = (format!("{sim}/scans.csv"), format!("{sim}/odometry.csv"));
    let register = r.path("register");
    let g = [
        &seed[..],
        &[
            "lidar2d",
            "register",
            "--scans",
            &scans,
            "--odometry",
            &odometry,
            "--out",
            &register,
        ],
    ]
    .concat();
    r.run("lidar2d/register", &g, true);
    r.files("lidar2d/register", &register);

    let (map, poses) = (
        format!("{register}/map.csv"),
        format!("{register}/poses.csv"),
    );
    let trees = r.path("trees");
    let t = [
        &seed[..],
        &[
            "lidar2d", "trees", "--map", &map, "--poses", &poses, "--out", &trees,
        ],
    ]
    .concat();
    r.run("lidar2d/trees", &t, true);
    r.files("lidar2d/trees", &trees);

    let run = r.path("run");
    let u = [
        &seed[..],
        &[
            "lidar2d",
            "run",
            "--scans",
            &scans,
            "--odometry",
            &odometry,
            "--out",
            &run,
        ],
    ]
    .concat();
    r.run("lidar2d/run", &u, true);
    r.files("lidar2d/run", &run);

    let eval = r.path("evaluate");
    std::fs::create_dir(&eval).unwrap();
    let runs_csv = r.path("evaluate/runs.csv");
    let v = [
        &seed[..],
        &["lidar2d", "evaluate", "--runs", "2", "--csv", &runs_csv],
    ]
    .concat();
    r.run("lidar2d/evaluate", &v, true);
    r.files("lidar2d/evaluate", &eval);

    let mcap = bags.join("paper.mcap").to_string_lossy().into_owned();
    let bag_run = r.path("run-mcap");
    r.run(
        "lidar2d/run-mcap",
        &["lidar2d", "run", "--scans", &mcap, "--out", &bag_run],
        true,
    );
    r.files("lidar2d/run-mcap", &bag_run);
    let b = |name: &str| bags.join(name).to_string_lossy().into_owned();
    let (ros1, db3) = (b("paper.bag"), b("paper_db3"));
    r.run("lidar2d/info-bags", &["info", &mcap, &ros1, &db3], false);
    check_group("lidar2d", r.hashes);
}

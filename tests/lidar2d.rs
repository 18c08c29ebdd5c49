//! Integration tests of `orchard lidar2d`: the real binary on the real scan logs and on
//! simulated scenes.

mod common;

use std::path::{Path, PathBuf};

use common::orchard as bin;

fn real(rel: &str) -> Option<PathBuf> {
    common::shared_data(&format!("real/{rel}"))
}

fn csv_rows(p: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(p).unwrap();
    text.lines()
        .skip(1)
        .map(|l| l.split(',').map(String::from).collect())
        .collect()
}

#[test]
fn lidar01_single_scan_registers_to_one_pose() {
    let Some(scans) = real("scan2d/lidar01.csv") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = bin()
        .args(["lidar2d", "register", "--bands", "off", "-q", "--scans"])
        .arg(&scans)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("single scan"), "{err}");
    // lidar01 has one beam out of angular order (0.7786 then 0.7772 rad)
    assert!(err.contains("non-monotonic"), "{err}");
    let poses = csv_rows(&out.join("poses.csv"));
    assert_eq!(poses.len(), 1);
    assert_eq!(poses[0][2], "0.00000");
    let map = csv_rows(&out.join("map.csv"));
    assert!(
        map.len() > 50 && map.len() <= 154,
        "{} map points",
        map.len()
    );
    // Every map point lies within the scan's longest range.
    for r in &map {
        let (x, y): (f64, f64) = (r[0].parse().unwrap(), r[1].parse().unwrap());
        assert!(x.hypot(y) < 10.0);
    }
    assert!(out.join("map.png").metadata().unwrap().len() > 1000);
    // A second run without --force refuses to overwrite.
    let o = bin()
        .args(["lidar2d", "register", "--bands", "off", "-q", "--scans"])
        .arg(&scans)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("already exists"));
}

#[test]
fn exp2_breezyslam_log_registers_with_odometry() {
    let Some(scans) = real("copyleft/scan2d/exp2.dat") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("exp2");
    let o = bin()
        .args(["lidar2d", "register", "--bands", "off", "-q", "--scans"])
        .arg(&scans)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let poses = csv_rows(&out.join("poses.csv"));
    assert_eq!(poses.len(), 641);
    let xy: Vec<(f64, f64)> = poses
        .iter()
        .map(|r| (r[2].parse().unwrap(), r[3].parse().unwrap()))
        .collect();
    // The rover moves (metres, not millimetres or kilometres) and steps are plausible at 10 Hz.
    let path: f64 = xy
        .windows(2)
        .map(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1))
        .sum();
    assert!(path > 5.0 && path < 100.0, "path {path} m");
    assert!(xy
        .windows(2)
        .all(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1) < 0.5));
    let map = csv_rows(&out.join("map.csv"));
    assert!(map.len() > 1000, "{} map points", map.len());
}

#[test]
fn simulated_paper_scene_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    let sim = dir.path().join("sim");
    let run = dir.path().join("run");
    let o = bin()
        .args([
            "lidar2d", "simulate", "--scene", "paper", "--seed", "7", "-q", "--out",
        ])
        .arg(&sim)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = bin()
        .args(["lidar2d", "run", "-q", "--seed", "7", "--scans"])
        .arg(sim.join("scans.csv"))
        .arg("--odometry")
        .arg(sim.join("odometry.csv"))
        .arg("--out")
        .arg(&run)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let truth = csv_rows(&sim.join("truth_trees.csv"));
    let found = csv_rows(&run.join("trees.csv"));
    assert_eq!(truth.len(), 14);
    let pt = |r: &Vec<String>| -> (f64, f64) { (r[2].parse().unwrap(), r[3].parse().unwrap()) };
    let mut matched = 0;
    for t in &truth {
        let (tx, ty) = pt(t);
        if found.iter().any(|f| {
            let (fx, fy) = pt(f);
            (fx - tx).hypot(fy - ty) < 0.5 && f[1] == t[1]
        }) {
            matched += 1;
        }
    }
    assert!(matched >= 13, "{matched} of 14 trees found: {found:?}");
    assert!(found.len() <= 15, "{} detections", found.len());
    let rows = csv_rows(&run.join("rows.csv"));
    let names: Vec<&str> = rows.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(names, ["left", "right", "centre"]);
    // The rows run along +x of the first scan: headings near zero.
    for r in &rows {
        let h: f64 = r[1].parse().unwrap();
        assert!(h.abs() < 0.1, "{r:?}");
    }
    // The registered end pose is close to the truth.
    let tp = csv_rows(&sim.join("truth_poses.csv"));
    let ep = csv_rows(&run.join("poses.csv"));
    let (a, b) = (tp.last().unwrap(), ep.last().unwrap());
    let d = (a[2].parse::<f64>().unwrap() - b[2].parse::<f64>().unwrap())
        .hypot(a[3].parse::<f64>().unwrap() - b[3].parse::<f64>().unwrap());
    assert!(d < 0.25, "end pose off by {d} m");
    // `trees` on the written map gives the same trees as `run`.
    let t2 = dir.path().join("trees");
    let o = bin()
        .args(["lidar2d", "trees", "-q", "--seed", "7", "--map"])
        .arg(run.join("map.csv"))
        .arg("--poses")
        .arg(run.join("poses.csv"))
        .arg("--out")
        .arg(&t2)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(csv_rows(&t2.join("trees.csv")).len(), found.len());
}

#[test]
fn five_seeded_paper_runs_meet_the_goals() {
    use orchard::lidar2d::{eval, sim::Scene, Lidar2dParams};
    let p = Lidar2dParams::default();
    for seed in 100..105 {
        let s = eval::run_once(Scene::Paper, seed, &p).unwrap();
        let d = s.detection;
        assert!(d.matched >= 13, "seed {seed}: {d:?}");
        assert!(d.detections - d.matched <= 1, "seed {seed}: {d:?}");
        assert!(d.centre_error_m <= 0.1, "seed {seed}: {d:?}");
        assert!(
            s.end_drift_m / s.distance_m < 0.01,
            "seed {seed}: drift {} m",
            s.end_drift_m
        );
    }
}

#[test]
fn bad_scan_files_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("empty.csv", "", "empty"),
        (
            "zeros.csv",
            "frame,angle_rad,range_m\n0,0.0,0\n0,0.1,0\n",
            "every range of every scan is 0",
        ),
        (
            "text.csv",
            "frame,angle_rad,range_m\n0,zero,1\n",
            "not a number",
        ),
        ("short.dat", "1 2 3 4\n", "tokens"),
    ];
    for (name, text, want) in cases {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        let o = bin()
            .args(["lidar2d", "register", "-q", "--scans"])
            .arg(&p)
            .arg("--out")
            .arg(dir.path().join(format!("out-{name}")))
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "{name}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(want) && err.contains(name), "{name}: {err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
    }
}

#[test]
fn output_into_a_closed_pipe_is_a_clean_exit() {
    // `orchard lidar2d simulate ... | head -0`: the reader is gone before anything is printed.
    let dir = tempfile::tempdir().unwrap();
    let mut child = bin()
        .args(["-q", "lidar2d", "simulate", "--scene", "paper", "--out"])
        .arg(dir.path().join("sim"))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "status {:?}, stderr: {err}", o.status);
    assert!(!err.contains("panicked"), "{err}");
    assert!(dir.path().join("sim/scans.csv").exists());
}

#[test]
fn long_scene_seed_that_drifted_now_holds_its_trees() {
    // Seed 53 of the 100 m scene drifted 1.2 m (1.1 %) before the odometry calibration and the
    // point-to-line pairs, which lost a third of its trees; the same run without them and with
    // ICP on the row bands only (the outer alignment alone now holds this run: 0.084 m without
    // the two, 0.072 m with them) must drift clearly more.
    use orchard::lidar2d::{eval, sim::Scene, Lidar2dParams};
    let p = Lidar2dParams::default();
    let s = eval::run_once(Scene::Long, 53, &p).unwrap();
    let d = s.detection;
    assert!(d.positive_rate() >= 0.98, "{d:?}");
    assert!(d.false_rate() <= 0.02, "{d:?}");
    let drift = s.end_drift_m / s.distance_m;
    assert!(drift <= 0.003, "drift {:.3} %", 100.0 * drift);
    let mut off = p.clone();
    off.register.odometry_calibration_scans = 0;
    off.icp.point_to_line = false;
    off.register.align_outer = false;
    off.register.align_min_keyframes = 1;
    let o = eval::run_once(Scene::Long, 53, &off).unwrap();
    assert!(
        o.end_drift_m > 1.2 * s.end_drift_m,
        "without the additions {:.3} m, with {:.3} m",
        o.end_drift_m,
        s.end_drift_m
    );
}

#[test]
fn worst_paper_runs_hold_the_drift_goal_with_the_outer_alignment() {
    // Paper seeds 114 and 47 drifted 0.51 % of the distance when ICP aligned only the two row
    // bands (a heading error taken on in the first metres); aligning every return outside the
    // lane must keep them within the 0.2 % goal, and the old registration must not.
    use orchard::lidar2d::{eval, sim::Scene, Lidar2dParams};
    let p = Lidar2dParams::default();
    let mut old = p.clone();
    old.register.align_outer = false;
    old.register.align_min_keyframes = 1;
    for seed in [114, 47] {
        let s = eval::run_once(Scene::Paper, seed, &p).unwrap();
        let drift = s.end_drift_m / s.distance_m;
        assert!(drift <= 0.002, "seed {seed}: drift {:.3} %", 100.0 * drift);
        assert!(s.detection.positive_rate() >= 0.99, "{:?}", s.detection);
        assert!(s.detection.false_rate() <= 0.01, "{:?}", s.detection);
        let o = eval::run_once(Scene::Paper, seed, &old).unwrap();
        let old_drift = o.end_drift_m / o.distance_m;
        // Since registration runs in a frame turned onto the rows' axis (issue 17) the bands-only
        // mode drifts less on these seeds too (seed 114: 0.088 % against 0.056 %), so only the
        // order is kept.
        assert!(
            old_drift > drift,
            "seed {seed}: bands only {:.3} %, outer {:.3} %",
            100.0 * old_drift,
            100.0 * drift
        );
    }
}

#[test]
fn tilt_bump_ground_lines_stay_out_of_the_alignment_map() {
    // Hard seed 52 with the outer alignment and ICP's map holding every cell jumped 0.34 m along
    // the row past the rows' end (a tilt bump's ground line, in one keyframe's view, pulled the
    // scan): 1.35 % of the distance. With cells seen by two keyframes it is within the goal.
    use orchard::lidar2d::{eval, sim::Scene, Lidar2dParams};
    let p = Lidar2dParams::default();
    let s = eval::run_once(Scene::Hard, 52, &p).unwrap();
    let drift = s.end_drift_m / s.distance_m;
    assert!(drift <= 0.002, "drift {:.3} %", 100.0 * drift);
    let mut every = p.clone();
    every.register.align_min_keyframes = 1;
    let o = eval::run_once(Scene::Hard, 52, &every).unwrap();
    assert!(
        o.end_drift_m > 3.0 * s.end_drift_m,
        "every cell {:.3} m, two views {:.3} m",
        o.end_drift_m,
        s.end_drift_m
    );
}

/// A folder of `../shared/data/foreign/`: must exist under CI, may be skipped elsewhere.
fn foreign(rel: &str) -> Option<PathBuf> {
    let p = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../shared/data/foreign/"
    ))
    .join(rel);
    if p.exists() {
        return Some(p);
    }
    assert!(
        std::env::var("CI").as_deref() != Ok("true"),
        "{} is missing (CI=true: the shared data must be there)",
        p.display()
    );
    eprintln!("skipping: {} is not here", p.display());
    None
}

/// (found, false, mean centre error) of detections against truth rows (x at 2, y at 3, side at 1).
fn match_trees(det: &[Vec<String>], truth: &[Vec<String>]) -> (usize, usize, f64, usize) {
    let mut used = vec![false; det.len()];
    let (mut found, mut err, mut wrong_side) = (0, 0.0, 0);
    for t in truth {
        let (tx, ty): (f64, f64) = (t[2].parse().unwrap(), t[3].parse().unwrap());
        let best = det
            .iter()
            .enumerate()
            .filter(|(i, _)| !used[*i])
            .map(|(i, d)| {
                let (x, y): (f64, f64) = (d[2].parse().unwrap(), d[3].parse().unwrap());
                (i, (x - tx).hypot(y - ty))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((i, e)) = best.filter(|b| b.1 < 0.5) {
            used[i] = true;
            found += 1;
            err += e;
            if !det[i][1].starts_with(&t[1].to_lowercase()) {
                wrong_side += 1;
            }
        }
    }
    (
        found,
        det.len() - found,
        err / found.max(1) as f64,
        wrong_side,
    )
}

#[test]
fn paper_3101_sensor_with_x_to_the_right_finds_its_trees() {
    let Some(dir) = foreign("lidar2d/paper_3101") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let truth = csv_rows(&dir.join("trees_truth.csv"));
    for frame in ["first-scan", "row"] {
        let out = tmp.path().join(frame);
        let st = bin()
            .args(["-q", "lidar2d", "run", "--frame", frame, "--scans"])
            .arg(dir.join("scans.csv"))
            .arg("--odometry")
            .arg(dir.join("odometry.csv"))
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert!(
            st.status.success(),
            "{}",
            String::from_utf8_lossy(&st.stderr)
        );
        let det = csv_rows(&out.join("trees.csv"));
        if frame == "first-scan" {
            // Measured: 14 of 14, 0 false, mean centre error 0.06–0.07 m, every side right.
            let (found, falses, err, wrong_side) = match_trees(&det, &truth);
            assert!(found >= 13 && falses <= 1, "{found} found, {falses} false");
            assert!(
                err < 0.09 && wrong_side == 0,
                "error {err}, {wrong_side} wrong sides"
            );
        } else {
            // Row frame: x along the alley, left trees at y > 0, right ones at y < 0.
            assert!(det.len() >= 13);
            for d in &det {
                let y: f64 = d[3].parse().unwrap();
                assert_eq!(d[1] == "left", y > 0.0, "{d:?}");
            }
        }
    }
    let info = bin()
        .arg("info")
        .arg(dir.join("scans.csv"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(
        info.status.success() && text.contains("[2000,2000]"),
        "{text}"
    );
    assert!(
        text.contains("rate_hz") && text.contains("angle_step_rad"),
        "{text}"
    );
}

#[test]
fn angles_in_degrees_and_all_zero_ranges_are_clear_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let deg = tmp.path().join("deg.csv");
    let mut text = String::from("t_s,angle_min,angle_increment,ranges\n");
    for k in 0..5 {
        text.push_str(&format!("{}.0,-180,0.5", k));
        for _ in 0..720 {
            text.push_str(",3.0");
        }
        text.push('\n');
    }
    std::fs::write(&deg, &text).unwrap();
    let zero = tmp.path().join("zero.csv");
    std::fs::write(
        &zero,
        text.replace(",3.0", ",0")
            .replace("-180,0.5", "-3.14,0.0087"),
    )
    .unwrap();
    for (file, words) in [(&deg, "angle_unit"), (&zero, "every range")] {
        let st = bin()
            .args(["-q", "lidar2d", "run", "--scans"])
            .arg(file)
            .arg("--out")
            .arg(tmp.path().join("out"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&st.stderr);
        assert!(!st.status.success(), "{err}");
        assert!(
            err.contains(words) && err.contains(file.file_name().unwrap().to_str().unwrap()),
            "{err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
}

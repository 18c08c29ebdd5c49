//! Integration tests of `orchard lidar2d`: the real binary on the real scan logs and on
//! simulated scenes.

mod common;

use std::path::{Path, PathBuf};
use std::process::Output;

use common::{orchard as bin, stderr, Csv};

fn real(rel: &str) -> Option<PathBuf> {
    common::shared_data(&format!("real/{rel}"))
}

/// `orchard lidar2d register --bands off -q --scans SCANS --out OUT`, whatever its exit.
fn register(scans: &Path, out: &Path) -> Output {
    common::lidar2d("register", scans, &["--bands", "off", "-q"], out)
}

/// Fails the test with the run's stderr when it did not succeed.
fn assert_ok(o: &Output) {
    assert!(o.status.success(), "{}", stderr(o));
}

/// A successful [`register`] of the real scan file `rel` into `TMP/out`: (TMP, the scan file,
/// the output folder, the run); `None` when the shared data is absent.
fn register_real(rel: &str) -> Option<(tempfile::TempDir, PathBuf, PathBuf, Output)> {
    let scans = real(rel)?;
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = register(&scans, &out);
    assert_ok(&o);
    Some((dir, scans, out, o))
}

#[test]
fn lidar01_single_scan_registers_to_one_pose() {
    let Some((_dir, scans, out, o)) = register_real("scan2d/lidar01.csv") else {
        return;
    };
    let err = stderr(&o);
    assert!(err.contains("single scan"), "{err}");
    // lidar01 has one beam out of angular order (0.7786 then 0.7772 rad)
    assert!(err.contains("non-monotonic"), "{err}");
    let poses = Csv::read(out.join("poses.csv"));
    assert_eq!(poses.rows.len(), 1);
    assert_eq!(poses.column("x"), ["0.00000"]);
    let map = Csv::read(out.join("map.csv"));
    let n = map.rows.len();
    assert!(n > 50 && n <= 154, "{n} map points");
    // Every map point lies within the scan's longest range.
    for r in &map.rows {
        assert!(map.number(r, "x").hypot(map.number(r, "y")) < 10.0);
    }
    assert!(out.join("map.png").metadata().unwrap().len() > 1000);
    // A second run without --force refuses to overwrite.
    let o = register(&scans, &out);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("already exists"));
}

#[test]
fn exp2_breezyslam_log_registers_with_odometry() {
    let Some((_dir, _, out, _)) = register_real("copyleft/scan2d/exp2.dat") else {
        return;
    };
    let poses = Csv::read(out.join("poses.csv"));
    assert_eq!(poses.rows.len(), 641);
    let xy: Vec<(f64, f64)> = poses
        .rows
        .iter()
        .map(|r| (poses.number(r, "x"), poses.number(r, "y")))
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
    let map = Csv::read(out.join("map.csv"));
    assert!(map.rows.len() > 1000, "{} map points", map.rows.len());
}

#[test]
fn simulated_paper_scene_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    let sim = dir.path().join("sim");
    let run = dir.path().join("run");
    common::lidar2d_simulate(&sim, &["--scene", "paper", "--seed", "7"]);
    common::lidar2d_run_simulated(&sim, &["--seed", "7"], &run);
    let truth = Csv::read(sim.join("truth_trees.csv"));
    let found = Csv::read(run.join("trees.csv"));
    assert_eq!(truth.rows.len(), 14);
    let mut matched = 0;
    for t in &truth.rows {
        let (tx, ty) = (truth.number(t, "x"), truth.number(t, "y"));
        if found.rows.iter().any(|f| {
            let (fx, fy) = (found.number(f, "x"), found.number(f, "y"));
            (fx - tx).hypot(fy - ty) < 0.5 && found.get(f, "side") == truth.get(t, "side")
        }) {
            matched += 1;
        }
    }
    let n_found = found.rows.len();
    assert!(
        matched >= 13,
        "{matched} of 14 trees found: {:?}",
        found.rows
    );
    assert!(n_found <= 15, "{n_found} detections");
    let rows = Csv::read(run.join("rows.csv"));
    assert_eq!(rows.column("line"), ["left", "right", "centre"]);
    // The rows run along +x of the first scan: headings near zero.
    for r in &rows.rows {
        assert!(rows.number(r, "heading_rad").abs() < 0.1, "{r:?}");
    }
    // The registered end pose is close to the truth.
    let tp = Csv::read(sim.join("truth_poses.csv"));
    let ep = Csv::read(run.join("poses.csv"));
    let (a, b) = (tp.rows.last().unwrap(), ep.rows.last().unwrap());
    let d = (tp.number(a, "x") - ep.number(b, "x")).hypot(tp.number(a, "y") - ep.number(b, "y"));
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
    assert_ok(&o);
    assert_eq!(Csv::read(t2.join("trees.csv")).rows.len(), n_found);
}

#[test]
fn dense_scene_finds_its_crowns_and_says_what_it_rejected() {
    // Crowns of a size drawn per run, touching, with people, posts, a bin and a pause: the
    // crown window comes from the data, and every rejected cluster is in objects.csv.
    let dir = tempfile::tempdir().unwrap();
    let sim = dir.path().join("sim");
    let run = dir.path().join("run");
    common::lidar2d_simulate(&sim, &["--scene", "dense", "--seed", "42"]);
    common::lidar2d_run_simulated(&sim, &["--seed", "42"], &run);
    let truth = Csv::read(sim.join("truth_trees.csv"));
    let found = Csv::read(run.join("trees.csv"));
    let (matched, _, _, _) = match_trees(&found, &truth);
    let (nt, nf) = (truth.rows.len(), found.rows.len());
    assert!(matched * 100 >= 85 * nt, "{matched} of {nt} found");
    assert!(
        (nf - matched) * 100 <= 5 * nf,
        "{} of {nf} false",
        nf - matched
    );
    let objects = Csv::read(run.join("objects.csv"));
    assert!(!objects.rows.is_empty());
    for r in &objects.rows {
        let kind = objects.get(r, "looks_like");
        assert!(
            ["post", "person", "bin", "trail", "clutter"].contains(&kind),
            "{r:?}"
        );
        assert!(!objects.get(r, "reason").is_empty());
    }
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
        let o = common::lidar2d(
            "register",
            &p,
            &["-q"],
            &dir.path().join(format!("out-{name}")),
        );
        assert_eq!(o.status.code(), Some(1), "{name}");
        let err = stderr(&o);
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
    let err = stderr(&o);
    assert!(o.status.success(), "status {:?}, stderr: {err}", o.status);
    assert!(!err.contains("panicked"), "{err}");
    assert!(dir.path().join("sim/scans.csv").exists());
}

#[test]
fn a_hard_long_run_keeps_its_trees_and_each_registration_addition_lowers_its_drift() {
    // Seed 53 of the 100 m scene is a hard run for registration (with ICP on the two row bands
    // only and no odometry calibration or point-to-line pairs it drifts about 1 % and loses a
    // third of its trees; see BENCHMARKS.md). With the defaults it keeps its trees within the
    // drift goal, and the same run without those additions must drift clearly more.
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
    // Paper seeds 114 and 47 are the paper scene's hardest runs for registration (a heading error
    // is easily taken on in the first metres); aligning every return outside the lane must keep
    // them within the 0.2 % goal and drift less than aligning only the two row bands.
    use orchard::lidar2d::{eval, sim::Scene, Lidar2dParams};
    let p = Lidar2dParams::default();
    let mut bands_only = p.clone();
    bands_only.register.align_outer = false;
    bands_only.register.align_min_keyframes = 1;
    for seed in [114, 47] {
        let s = eval::run_once(Scene::Paper, seed, &p).unwrap();
        let drift = s.end_drift_m / s.distance_m;
        assert!(drift <= 0.002, "seed {seed}: drift {:.3} %", 100.0 * drift);
        assert!(s.detection.positive_rate() >= 0.99, "{:?}", s.detection);
        assert!(s.detection.false_rate() <= 0.01, "{:?}", s.detection);
        let o = eval::run_once(Scene::Paper, seed, &bands_only).unwrap();
        let old_drift = o.end_drift_m / o.distance_m;
        // Registration runs in a frame turned onto the rows' axis, where the bands-only mode
        // holds these seeds well too (seed 114: 0.088 % against 0.056 %): only the order is
        // checked.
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

/// A folder of `../shared/data/foreign/` (see [`common::shared_data`]).
fn foreign(rel: &str) -> Option<PathBuf> {
    common::shared_data(&format!("foreign/{rel}"))
}

/// (found, false, mean centre error, wrong sides) of detected trees against the truth's (both
/// with columns `x`, `y`, `side`).
fn match_trees(det: &Csv, truth: &Csv) -> (usize, usize, f64, usize) {
    let mut used = vec![false; det.rows.len()];
    let (mut found, mut err, mut wrong_side) = (0, 0.0, 0);
    for t in &truth.rows {
        let (tx, ty) = (truth.number(t, "x"), truth.number(t, "y"));
        let best = det
            .rows
            .iter()
            .enumerate()
            .filter(|(i, _)| !used[*i])
            .map(|(i, d)| (i, (det.number(d, "x") - tx).hypot(det.number(d, "y") - ty)))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((i, e)) = best.filter(|b| b.1 < 0.5) {
            used[i] = true;
            found += 1;
            err += e;
            let side = truth.get(t, "side").to_lowercase();
            if !det.get(&det.rows[i], "side").starts_with(&side) {
                wrong_side += 1;
            }
        }
    }
    (
        found,
        det.rows.len() - found,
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
    let truth = Csv::read(dir.join("trees_truth.csv"));
    for frame in ["first-scan", "row"] {
        let out = tmp.path().join(frame);
        let odometry = dir.join("odometry.csv");
        let extra = ["-q", "--frame", frame, "--odometry", common::arg(&odometry)];
        assert_ok(&common::lidar2d(
            "run",
            &dir.join("scans.csv"),
            &extra,
            &out,
        ));
        let det = Csv::read(out.join("trees.csv"));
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
            assert!(det.rows.len() >= 13);
            for d in &det.rows {
                assert_eq!(
                    det.get(d, "side") == "left",
                    det.number(d, "y") > 0.0,
                    "{d:?}"
                );
            }
        }
    }
    let info = bin()
        .arg("info")
        .arg(dir.join("scans.csv"))
        .output()
        .unwrap();
    let text = common::stdout(&info);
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
        let st = common::lidar2d("run", file, &["-q"], &tmp.path().join("out"));
        let err = stderr(&st);
        assert!(!st.status.success(), "{err}");
        assert!(
            err.contains(words) && err.contains(file.file_name().unwrap().to_str().unwrap()),
            "{err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
}

/// Odometry yaw within ±2π cannot be told from radians by its range: a simulated run's odometry
/// with its yaw written in degrees is told by the motion (a warning naming the file), and the
/// same odometry in radians gets no such warning.
#[test]
fn odometry_yaw_in_degrees_is_a_warning_naming_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let sim = tmp.path().join("sim");
    common::lidar2d_simulate(&sim, &[]);
    let text = std::fs::read_to_string(sim.join("odometry.csv")).unwrap();
    let mut lines = text.lines();
    let head = lines.next().unwrap();
    let yaw = head.split(',').position(|h| h == "yaw").unwrap();
    let mut deg = format!("{head}\n");
    for line in lines {
        let mut f: Vec<String> = line.split(',').map(String::from).collect();
        f[yaw] = format!("{:.6}", f[yaw].parse::<f64>().unwrap().to_degrees());
        deg.push_str(&f.join(","));
        deg.push('\n');
    }
    let deg_path = tmp.path().join("odometry_deg.csv");
    std::fs::write(&deg_path, deg).unwrap();
    for (k, (odo, warned)) in [(sim.join("odometry.csv"), false), (deg_path, true)]
        .iter()
        .enumerate()
    {
        let args = ["-q", "--odometry", common::arg(odo)];
        let out = tmp.path().join(format!("out{k}"));
        let o = common::lidar2d("register", &sim.join("scans.csv"), &args, &out);
        let err = stderr(&o);
        assert!(o.status.success(), "{err}");
        assert_eq!(err.contains("yaw looks like degrees"), *warned, "{err}");
        if *warned {
            assert!(err.contains("odometry_deg.csv"), "{err}");
        }
    }
}

/// The simulated level scans of `level` (a long CSV) as a sensor pitched by `pitch` radians
/// (right-hand rule about y: the forward beams look down) measures them off vertical surfaces:
/// each beam's angle in the tilted plane and its slant range.
fn pitch_scans(level: &Path, pitch: f64, out: &Path) {
    let text = std::fs::read_to_string(level).unwrap();
    let mut lines = text.lines();
    let mut w = String::from(lines.next().unwrap());
    w.push('\n');
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        let (a, r): (f64, f64) = (f[3].parse().unwrap(), f[4].parse().unwrap());
        // A level angle a' is seen at tan a = tan a'·cos p; the beam's run over the ground is
        // (cos a·cos p, sin a) long per metre of slant range.
        let t = (a.sin() * pitch.cos()).atan2(a.cos());
        let slant = if r > 0.0 {
            r / (t.cos() * pitch.cos()).hypot(t.sin())
        } else {
            0.0
        };
        w.push_str(&format!("{},{},{},{t:.9},{slant:.6}\n", f[0], f[1], f[2]));
    }
    std::fs::write(out, w).unwrap();
}

#[test]
fn a_known_mount_pitch_puts_a_pitched_run_back_on_the_level_trees() {
    let dir = tempfile::tempdir().unwrap();
    let sim = dir.path().join("sim");
    common::lidar2d_simulate(&sim, &["--scene", "paper", "--seed", "7"]);
    let pitch = 8f64.to_radians();
    let pitched = dir.path().join("pitched.csv");
    pitch_scans(&sim.join("scans.csv"), pitch, &pitched);
    let config = dir.path().join("pitch.toml");
    std::fs::write(
        &config,
        format!("[lidar2d.scan]\nmount_pitch_rad = {pitch}\n"),
    )
    .unwrap();
    let odometry = sim.join("odometry.csv");
    let trees = |scans: &Path, name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let mut args = vec!["-q", "--seed", "7", "--odometry", common::arg(&odometry)];
        args.extend_from_slice(extra);
        assert_ok(&common::lidar2d("run", scans, &args, &out));
        let t = Csv::read(out.join("trees.csv"));
        let xy: Vec<(f64, f64)> = t
            .rows
            .iter()
            .map(|r| (t.number(r, "x"), t.number(r, "y")))
            .collect();
        xy
    };
    let level = trees(&sim.join("scans.csv"), "level", &[]);
    let levelled = trees(&pitched, "levelled", &["--config", common::arg(&config)]);
    let raw = trees(&pitched, "raw", &[]);
    // The largest distance from a tree of `a` to the nearest of `b`.
    let worst = |a: &[(f64, f64)], b: &[(f64, f64)]| {
        a.iter()
            .map(|p| {
                b.iter()
                    .map(|q| (p.0 - q.0).hypot(p.1 - q.1))
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(0.0, f64::max)
    };
    assert!(level.len() >= 13, "{} trees on the level run", level.len());
    assert_eq!(levelled.len(), level.len());
    // Measured: 12 mm at most (registration and the seeded search are not exact under
    // rounding), against 229 mm without the key.
    let w = worst(&level, &levelled).max(worst(&levelled, &level));
    assert!(w < 0.02, "levelled trees up to {w} m from the level ones");
    // Without the key the pitched run's map is stretched along the row (the slant ranges ahead
    // and behind are 1 % long): the far trees move by centimetres.
    let w_raw = worst(&level, &raw).max(worst(&raw, &level));
    eprintln!("levelled: {w} m, unlevelled: {w_raw} m");
    assert!(
        w_raw > 0.03 && w_raw > 2.0 * w,
        "the pitch moved no tree ({w_raw} m, levelled {w} m): the test has no teeth"
    );
}

#[test]
fn a_tilt_out_of_range_is_refused_in_the_flags_unit_and_a_bad_mount_key_by_name() {
    let tmp = tempfile::tempdir().unwrap();
    let o = bin()
        .args(["-q", "lidar2d", "simulate", "--tilt-deg", "90", "--out"])
        .arg(tmp.path().join("sim"))
        .output()
        .unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("--tilt-deg 90") && err.contains("degrees") && !err.contains("tilt_rad"),
        "{err}"
    );
    let config = tmp.path().join("tilt.toml");
    std::fs::write(&config, "[lidar2d.scan]\nmount_roll_rad = 5.0\n").unwrap();
    let o = bin()
        .arg("--config")
        .arg(&config)
        .args(["-q", "lidar2d", "evaluate", "--runs", "1"])
        .output()
        .unwrap();
    let err = stderr(&o);
    assert!(!o.status.success(), "{err}");
    assert!(err.contains("lidar2d.scan.mount_roll_rad"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn deskewing_a_spinning_sensors_scans_puts_the_trees_back_where_they_stand() {
    // A swept scan (each beam taken from where the robot then is) bends the map: a row seen
    // late in the sweep lies further along the drive than one seen early. Deskewing by the
    // registered motion must bring the trees back towards the truth on every seed, and
    // clearly on average.
    use orchard::lidar2d::{eval, sim::Scene, Lidar2dParams};
    let mut swept = Lidar2dParams::default();
    swept.sim.sweep = true;
    let mut deskewed = swept.clone();
    deskewed.register.deskew = orchard::lidar2d::register::Deskew::On;
    let (mut before, mut after) = (0.0, 0.0);
    for seed in 42..45 {
        let a = eval::run_once(Scene::Paper, seed, &swept).unwrap();
        let b = eval::run_once(Scene::Paper, seed, &deskewed).unwrap();
        assert!(
            b.detection.positive_rate() >= 0.99,
            "seed {seed}: {:?}",
            b.detection
        );
        assert!(
            b.detection.false_rate() <= 0.01,
            "seed {seed}: {:?}",
            b.detection
        );
        before += a.detection.centre_error_m;
        after += b.detection.centre_error_m;
    }
    assert!(
        after < 0.85 * before,
        "mean centre error as swept {:.4} m, deskewed {:.4} m",
        before / 3.0,
        after / 3.0
    );
}

#[test]
fn deskew_auto_tells_swept_scans_from_scans_taken_at_one_instant() {
    // Our simulator with each scan's first beam (and a sweep's start) at the robot's right:
    // the default `deskew = "auto"` must deskew the swept run and leave the other as recorded,
    // and say so; `deskew = false` in the config overrides it.
    let tmp = tempfile::tempdir().unwrap();
    let right = tmp.path().join("right.toml");
    std::fs::write(
        &right,
        "[lidar2d.sim]\nfirst_beam_rad = -1.5707963267948966\n",
    )
    .unwrap();
    let eval = |config: &std::path::Path, extra: &[&str]| {
        let o = bin()
            .arg("--config")
            .arg(config)
            .args(["-q", "--threads", "1", "lidar2d", "evaluate", "--runs", "1"])
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let swept = eval(&right, &["--sweep"]);
    assert!(swept.contains("deskew auto: on in 1 of 1 runs"), "{swept}");
    assert!(swept.contains("the scans are swept"), "{swept}");
    let still = eval(&right, &[]);
    assert!(still.contains("deskew auto: on in 0 of 1 runs"), "{still}");
    assert!(still.contains("taken at one instant"), "{still}");
    let off = tmp.path().join("off.toml");
    std::fs::write(
        &off,
        "[lidar2d.sim]\nfirst_beam_rad = -1.5707963267948966\n[lidar2d.register]\ndeskew = false\n",
    )
    .unwrap();
    let fixed = eval(&off, &["--sweep"]);
    assert!(fixed.contains("deskew false: on in 0 of 1 runs"), "{fixed}");
}

//! Integration tests of ROS bag input: the real binary on the committed bag fixtures of
//! tests/data/bags/ (made by scripts/make-bags.sh from `orchard lidar2d simulate` with
//! tests/data/bags/sim.toml, seed 42). Each bag must give the trees and poses that a CSV of the
//! same run holding the same numbers gives; bad bags must fail (or warn) clearly, never panic.

mod common;

use common::{arg, lidar2d, lidar2d_simulate, run, text, Csv};
use std::path::{Path, PathBuf};

fn bags() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/bags")
}

/// Columns `names` of the CSV file `p` as numbers, one row a line.
fn numbers(p: &Path, names: &[&str]) -> Vec<Vec<f64>> {
    Csv::read(p).rows_of(names)
}

/// `lidar2d run` with the fixtures' configuration on `scans` with extra args into `out`;
/// panics with the output on failure.
fn lidar2d_run(scans: &Path, extra: &[&str], out: &Path) -> String {
    let config = bags().join("sim.toml");
    let mut args = vec!["--config", arg(&config)];
    args.extend_from_slice(extra);
    let o = lidar2d("run", scans, &args, out);
    assert!(o.status.success(), "{}: {}", scans.display(), text(&o));
    text(&o)
}

/// Poses (x, y, yaw) and trees (x, y, radius) of two runs agree within 1 mm (1 mrad).
fn assert_same(a: &Path, b: &Path, what: &str) {
    let (pa, pb) = (
        numbers(&a.join("poses.csv"), &["frame", "x", "y", "yaw"]),
        numbers(&b.join("poses.csv"), &["frame", "x", "y", "yaw"]),
    );
    assert_eq!(pa.len(), pb.len(), "{what}: pose count");
    for (x, y) in pa.iter().zip(&pb) {
        assert_eq!(x[0], y[0], "{what}: frame numbers");
        for k in 1..4 {
            assert!((x[k] - y[k]).abs() <= 1e-3, "{what}: pose {x:?} vs {y:?}");
        }
    }
    let (ta, tb) = (
        numbers(&a.join("trees.csv"), &["x", "y", "radius_m"]),
        numbers(&b.join("trees.csv"), &["x", "y", "radius_m"]),
    );
    assert!(ta.len() >= 10, "{what}: {} trees", ta.len());
    assert_eq!(ta.len(), tb.len(), "{what}: tree count");
    for (x, y) in ta.iter().zip(&tb) {
        for k in 0..3 {
            assert!((x[k] - y[k]).abs() <= 1e-3, "{what}: tree {x:?} vs {y:?}");
        }
    }
}

/// The CSV of the run the fixtures were made from, simulated afresh.
fn simulate(dir: &Path) -> PathBuf {
    let sim = dir.join("sim");
    let config = bags().join("sim.toml");
    lidar2d_simulate(&sim, &["--config", arg(&config), "--seed", "42"]);
    sim
}

/// The simulated scans as a wide CSV (`t_s,angle_min,angle_increment,ranges…`) holding exactly
/// the numbers the bags hold: scripts/make-bags.py stores `angle_min` = the first beam's angle,
/// `angle_increment` = (last − first)/(n − 1) and each range as `float32`, a no-return (0) as
/// inf/NaN (here: an empty field).
fn wide_csv_of_bag_numbers(sim: &Path) -> PathBuf {
    let text = std::fs::read_to_string(sim.join("scans.csv")).unwrap();
    let mut scans: Vec<(String, Vec<f64>, Vec<f64>)> = Vec::new();
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        if scans.last().is_none_or(|s| s.0 != f[1]) {
            scans.push((f[1].to_string(), Vec::new(), Vec::new()));
        }
        let s = scans.last_mut().unwrap();
        s.1.push(f[3].parse().unwrap());
        s.2.push(f[4].parse().unwrap());
    }
    let mut out = String::new();
    for (t, angles, ranges) in &scans {
        let n = angles.len();
        let a0 = angles[0] as f32 as f64;
        let da = ((angles[n - 1] - angles[0]) / (n - 1) as f64) as f32 as f64;
        out.push_str(&format!("{t},{a0},{da}"));
        for r in ranges {
            match *r {
                0.0 => out.push(','),
                r => out.push_str(&format!(",{}", r as f32 as f64)),
            }
        }
        out.push('\n');
    }
    let p = sim.join("wide_f32.csv");
    std::fs::write(&p, out).unwrap();
    p
}

#[test]
fn every_storage_gives_the_csv_runs_trees_and_poses() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulate(dir.path());
    let csv_out = dir.path().join("csv");
    let odo = sim.join("odometry.csv");
    lidar2d_run(
        &wide_csv_of_bag_numbers(&sim),
        &["--format", "wide", "--odometry", odo.to_str().unwrap()],
        &csv_out,
    );
    for bag in [
        "paper.mcap",
        "paper-zstd.mcap",
        "paper-lz4.mcap",
        "paper_db3",
        "paper_db3/paper_db3.db3",
        "paper.bag",
        "paper-bz2.bag",
        "paper-lz4.bag",
        "paper-late.mcap",
    ] {
        let out = dir.path().join(bag.replace('/', "_"));
        let said = lidar2d_run(&bags().join(bag), &[], &out);
        assert!(said.contains("259 scan(s)"), "{bag}: {said}");
        if bag == "paper-late.mcap" {
            assert!(
                said.contains("26 /scan message(s) were recorded after a later-stamped one"),
                "{bag}: {said}"
            );
        }
        assert_same(&csv_out, &out, bag);
    }
}

#[test]
fn odometry_none_ignores_the_bags_odometry() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulate(dir.path());
    let csv_out = dir.path().join("csv");
    lidar2d_run(
        &wide_csv_of_bag_numbers(&sim),
        &["--format", "wide"],
        &csv_out,
    );
    let out = dir.path().join("bag");
    lidar2d_run(
        &bags().join("paper.bag"),
        &["--odometry", "none", "--scan-topic", "/scan"],
        &out,
    );
    assert_same(&csv_out, &out, "paper.bag --odometry none");
    // With the bag's odometry the prior differs, so the poses are not bit-identical.
    let with = dir.path().join("with");
    lidar2d_run(&bags().join("paper.bag"), &["--odom-topic", "/odom"], &with);
    assert_ne!(
        std::fs::read_to_string(out.join("poses.csv")).unwrap(),
        std::fs::read_to_string(with.join("poses.csv")).unwrap()
    );
}

#[test]
fn info_lists_topics_counts_rates_and_beams() {
    for (bag, storage) in [
        ("paper.mcap", "mcap"),
        ("paper-lz4.mcap", "mcap"),
        ("paper_db3", "sqlite3"),
        ("paper.bag", "ros1"),
    ] {
        let o = run(["info".as_ref(), bags().join(bag).as_os_str()]);
        let t = text(&o);
        assert!(o.status.success(), "{bag}: {t}");
        assert!(
            t.contains(&format!("storage        {storage}")),
            "{bag}: {t}"
        );
        assert!(t.contains("duration       25.8"), "{bag}: {t}");
        assert!(
            t.contains("topic /scan (sensor_msgs/msg/LaserScan, ")
                && t.contains("): 259 messages, 10.00 Hz"),
            "{bag}: {t}"
        );
        assert!(
            t.contains("topic /odom (nav_msgs/msg/Odometry, ") && t.contains("517 messages"),
            "{bag}: {t}"
        );
        assert!(
            t.contains("1000 beams, angles -3.141593 .. 3.135309 rad, step 0.006283 rad"),
            "{bag}: {t}"
        );
    }
    let o = run([
        "info".as_ref(),
        "--json".as_ref(),
        bags().join("paper-zstd.mcap").as_os_str(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let scan = &v[0]["topics"][0];
    assert_eq!(scan["name"], "/scan");
    assert_eq!(scan["count"], 259);
    assert_eq!(scan["laser"]["beams"], 1000);
}

/// Runs `lidar2d register` on a bad bag: fails with exit code 1 (not a panic's 101), and the
/// message names the file and says `needles`.
fn fails_with(bag: &str, extra: &[&str], needles: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let path = bags().join("bad").join(bag);
    let o = lidar2d("register", &path, extra, &dir.path().join("o"));
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "{bag}: {t}");
    assert!(t.contains(bag), "{bag}: the file is not named: {t}");
    for n in needles {
        assert!(t.contains(n), "{bag}: no `{n}` in: {t}");
    }
}

#[test]
fn bad_bags_are_clear_errors() {
    fails_with(
        "no-scan.mcap",
        &[],
        &[
            "no sensor_msgs/msg/LaserScan topic",
            "/odom (nav_msgs/msg/Odometry)",
        ],
    );
    fails_with(
        "two-scans.mcap",
        &[],
        &[
            "2 sensor_msgs/msg/LaserScan topics: /scan_front, /scan_rear",
            "--scan-topic",
        ],
    );
    fails_with(
        "two-scans.mcap",
        &["--scan-topic", "/scan_side"],
        &["no topic /scan_side"],
    );
    fails_with(
        "wrong-type.mcap",
        &[],
        &[
            "topic /scan",
            "float64 x; float64 y",
            "not sensor_msgs/msg/LaserScan",
        ],
    );
    fails_with(
        "wrong-md5.bag",
        &[],
        &["topic /scan", "md5sum 0123456789abcdef0123456789abcdef"],
    );
    fails_with(
        "not-a-bag.db3",
        &[],
        &["not a ROS 2 bag", "no `topics`, `messages` table", "fruit"],
    );
    let o = run([
        "info".as_ref(),
        bags().join("bad/not-a-bag.db3").as_os_str(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("not a ROS 2 bag"), "{}", text(&o));
}

#[test]
fn two_scan_topics_read_with_scan_topic() {
    let dir = tempfile::tempdir().unwrap();
    let o = lidar2d(
        "register",
        &bags().join("bad/two-scans.mcap"),
        &["--bands", "off", "--scan-topic", "/scan_rear"],
        &dir.path().join("o"),
    );
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("20 scan(s)"), "{}", text(&o));
}

#[test]
fn truncated_mcap_keeps_the_scans_before_the_cut() {
    let dir = tempfile::tempdir().unwrap();
    let path = bags().join("bad/truncated.mcap");
    let o = lidar2d("register", &path, &[], &dir.path().join("o"));
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("truncated.mcap"), "{t}");
    assert!(t.contains("cut short"), "{t}");
    let n: usize = t
        .split(" scan(s), ")
        .next()
        .and_then(|s| s.rsplit(' ').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no scan count in {t}"));
    // 60 % of the file: more than half the scans, fewer than all; the warning counts them.
    assert!((130..259).contains(&n), "{n} scans: {t}");
    assert!(t.contains(&format!("({n} scans)")), "{t}");
    let poses = numbers(&dir.path().join("o/poses.csv"), &["frame"]);
    assert_eq!(poses.len(), n);
    // info reads it too and says where it stopped.
    let o = run(["info".as_ref(), path.as_os_str()]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("message(s) read before that"),
        "{}",
        text(&o)
    );
}

#[test]
fn truncated_bz2_ros1_bag_keeps_the_scans_before_the_cut() {
    let dir = tempfile::tempdir().unwrap();
    let whole = std::fs::read(bags().join("paper-bz2.bag")).unwrap();
    // Cut inside the first of its two chunks: nothing readable, said clearly.
    let early = dir.path().join("early-bz2.bag");
    std::fs::write(&early, &whole[..whole.len() / 2]).unwrap();
    let o = lidar2d("register", &early, &[], &dir.path().join("e"));
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("early-bz2.bag"), "{}", text(&o));
    assert!(
        text(&o).contains("before its first complete chunk"),
        "{}",
        text(&o)
    );
    // Cut inside the second chunk: the first chunk's scans, with a warning counting them.
    let path = dir.path().join("cut-bz2.bag");
    std::fs::write(&path, &whole[..whole.len() * 9 / 10]).unwrap();
    let o = lidar2d("register", &path, &[], &dir.path().join("o"));
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("cut-bz2.bag"), "{t}");
    assert!(t.contains("the file ends inside a record"), "{t}");
    let poses = numbers(&dir.path().join("o/poses.csv"), &["frame"]);
    assert!(t.contains(&format!("({} scans)", poses.len())), "{t}");
    assert!(
        (100..259).contains(&poses.len()),
        "{} scans: {t}",
        poses.len()
    );
}

#[test]
fn deskew_moves_the_scans_of_a_bag_only() {
    let dir = tempfile::tempdir().unwrap();
    let plain = dir.path().join("plain");
    let said = lidar2d_run(&bags().join("paper.mcap"), &[], &plain);
    // Nothing about the bag's --deskew (the registration's own `deskew:` line, what
    // lidar2d.register.deskew = "auto" decided, is another matter).
    assert!(!said.contains("--deskew"), "{said}");
    assert!(said.contains("deskew: off (auto"), "{said}");
    let desk = dir.path().join("deskew");
    let said = lidar2d_run(&bags().join("paper.mcap"), &["--deskew"], &desk);
    assert!(!said.contains("left as recorded"), "{said}");
    // The fixtures claim a 0.1 s sweep (time_increment = 0.1 s / beams): the scans move.
    assert_ne!(
        std::fs::read_to_string(plain.join("map.csv")).unwrap(),
        std::fs::read_to_string(desk.join("map.csv")).unwrap()
    );
    // Without odometry there is no motion to deskew with: said, and nothing moves.
    let none = dir.path().join("none");
    let said = lidar2d_run(
        &bags().join("paper.mcap"),
        &["--deskew", "--odometry", "none"],
        &none,
    );
    assert!(said.contains("--deskew needs odometry"), "{said}");
    // A scan file has no per-beam times: the flag is refused.
    let o = lidar2d(
        "run",
        &bags().join("sim.toml"),
        &["--deskew"],
        &dir.path().join("csv"),
    );
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("--deskew applies to ROS bags"),
        "{}",
        text(&o)
    );
}

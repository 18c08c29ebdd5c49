//! Integration tests of a serpentine run (`orchard lidar2d simulate --scene serpentine`): up one
//! alley, a U-turn at the headland, back down the next; three rows, the middle one seen from
//! both alleys. Each tree must be reported once, with its row, and each alley must get its own
//! navigation line, whatever the sensor's mounting and the output frame.

mod common;

use std::path::Path;

use common::{run_ok, Csv};

/// `orchard -q --seed SEED lidar2d simulate --scene serpentine OUT/sim` (with `extra`), then
/// `lidar2d run` on it with its odometry into OUT/run (with `run_extra`).
fn simulate_and_run(out: &Path, seed: u64, extra: &[&str], run_extra: &[&str]) {
    let (sim, run) = (out.join("sim"), out.join("run"));
    let seed = seed.to_string();
    let mut args = vec!["-q", "--seed", &seed, "lidar2d", "simulate"];
    args.extend(["--scene", "serpentine"]);
    args.extend(extra);
    args.extend(["--out", common::arg(&sim)]);
    run_ok(&args, "simulate");
    let (scans, odo) = (sim.join("scans.csv"), sim.join("odometry.csv"));
    let mut args = vec!["-q", "--seed", &seed, "lidar2d", "run", "--scans"];
    args.extend([common::arg(&scans), "--odometry", common::arg(&odo)]);
    args.extend(run_extra);
    args.extend(["--out", common::arg(&run)]);
    run_ok(&args, "run");
}

/// Matches detections to true trees one to one, closest pairs first, within 0.5 m: (matched
/// pairs (detection row, truth row), detections, true trees).
fn match_rows(det: &Csv, truth: &Csv) -> (Vec<(usize, usize)>, usize, usize) {
    let mut pairs = Vec::new();
    for (i, d) in det.rows.iter().enumerate() {
        for (j, t) in truth.rows.iter().enumerate() {
            let e = (det.number(d, "x") - truth.number(t, "x"))
                .hypot(det.number(d, "y") - truth.number(t, "y"));
            if e < 0.5 {
                pairs.push((e, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (mut used_d, mut used_t) = (vec![false; det.rows.len()], vec![false; truth.rows.len()]);
    let mut matched = Vec::new();
    for (_, i, j) in pairs {
        if !used_d[i] && !used_t[j] {
            used_d[i] = true;
            used_t[j] = true;
            matched.push((
                det.value::<usize>(&det.rows[i], "row"),
                truth.value::<usize>(&truth.rows[j], "row"),
            ));
        }
    }
    (matched, det.rows.len(), truth.rows.len())
}

fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    (a + std::f64::consts::PI).rem_euclid(t) - std::f64::consts::PI
}

#[test]
fn serpentine_reports_each_tree_once_with_its_row_and_a_navigation_line_per_alley() {
    let dir = tempfile::tempdir().unwrap();
    let (mut matched, mut detections, mut truths) = (0, 0, 0);
    for seed in [7u64, 8] {
        let out = dir.path().join(seed.to_string());
        simulate_and_run(&out, seed, &[], &[]);
        let truth = Csv::read(out.join("sim/truth_trees.csv"));
        let det = Csv::read(out.join("run/trees.csv"));
        let rows_of_truth: std::collections::BTreeSet<usize> =
            truth.rows.iter().map(|r| truth.value(r, "row")).collect();
        assert_eq!(rows_of_truth.into_iter().collect::<Vec<_>>(), [1, 2, 3]);
        let (pairs, d, t) = match_rows(&det, &truth);
        for (got, want) in &pairs {
            assert_eq!(
                got, want,
                "seed {seed}: a tree of row {want} reported in row {got}"
            );
        }
        matched += pairs.len();
        detections += d;
        truths += t;
        // Per alley: the left and right row lines with their rows, and the navigation line.
        let rows = Csv::read(out.join("run/rows.csv"));
        let line = |alley: &str, name: &str| {
            rows.rows
                .iter()
                .find(|r| rows.get(r, "alley") == alley && rows.get(r, "line") == name)
                .unwrap_or_else(|| panic!("seed {seed}: no {name} line of alley {alley}"))
        };
        assert_eq!(rows.get(line("1", "left"), "row"), "1");
        assert_eq!(rows.get(line("1", "right"), "row"), "2");
        assert_eq!(rows.get(line("2", "left"), "row"), "3");
        assert_eq!(rows.get(line("2", "right"), "row"), "2");
        let (c1, c2) = (line("1", "centre"), line("2", "centre"));
        // The first alley starts at the sensor; the second runs back 4 m to its right.
        assert!(rows.number(c1, "offset_m").abs() < 0.3, "{c1:?}");
        assert!((rows.number(c2, "offset_m") + 4.0).abs() < 0.3, "{c2:?}");
        let turn = wrap(rows.number(c2, "heading_rad") - rows.number(c1, "heading_rad"));
        assert!(
            (turn.abs() - std::f64::consts::PI).abs() < 0.1,
            "the second alley is driven the other way: {c1:?} {c2:?}"
        );
        assert_eq!(rows.number(c1, "trees") as usize, 18);
    }
    // Each tree once: a tree reported twice leaves one copy unmatched, a false detection.
    let found = matched as f64 / truths as f64;
    let false_rate = (detections - matched) as f64 / detections as f64;
    assert!(
        found >= 0.98 && false_rate <= 0.02,
        "found {matched} of {truths}, {} false of {detections}",
        detections - matched
    );
}

#[test]
fn an_x_right_sensor_gives_the_same_serpentine_trees_in_the_row_frame() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("x-forward"), dir.path().join("x-right"));
    simulate_and_run(&a, 9, &[], &["--frame", "row"]);
    simulate_and_run(&b, 9, &["--sensor-frame", "x-right"], &["--frame", "row"]);
    let (ta, tb) = (
        Csv::read(a.join("run/trees.csv")),
        Csv::read(b.join("run/trees.csv")),
    );
    assert_eq!(ta.rows.len(), tb.rows.len());
    assert!(ta.rows.len() >= 26, "{} trees", ta.rows.len());
    for (ra, rb) in ta.rows.iter().zip(&tb.rows) {
        let d = (ta.number(ra, "x") - tb.number(rb, "x"))
            .hypot(ta.number(ra, "y") - tb.number(rb, "y"));
        assert!(d < 0.05, "{ra:?} vs {rb:?}: {d:.3} m");
        assert_eq!(ta.get(ra, "row"), tb.get(rb, "row"));
        assert_eq!(ta.get(ra, "side"), tb.get(rb, "side"));
        // Row frame: x along the first alley, y to its left; rows 4 m apart, the first alley's
        // left row 2 m to its left.
        let row: f64 = tb.value(rb, "row");
        let y = tb.number(rb, "y");
        assert!((y - (2.0 - 4.0 * (row - 1.0))).abs() < 0.5, "{rb:?}");
        assert!(
            tb.number(rb, "x") > 1.0 && tb.number(rb, "x") < 29.0,
            "{rb:?}"
        );
    }
    // The turn is to the right: the second alley's centre line lies at y = −4 in the row frame.
    let rows = Csv::read(b.join("run/rows.csv"));
    let c2 = rows
        .rows
        .iter()
        .find(|r| rows.get(r, "alley") == "2" && rows.get(r, "line") == "centre")
        .unwrap();
    for end in ["y0", "y1"] {
        assert!((rows.number(c2, end) + 4.0).abs() < 0.4, "{c2:?}");
    }
}

#[test]
fn evaluate_scores_the_serpentine_scene_and_its_rows() {
    let o = run_ok(
        [
            "-q",
            "--seed",
            "7",
            "lidar2d",
            "evaluate",
            "--scene",
            "serpentine",
            "--runs",
            "1",
        ],
        "evaluate",
    );
    let text = common::stdout(&o);
    assert!(text.contains("scene serpentine"), "{text}");
    assert!(
        text.contains("positive detection 100.00 %")
            && text.contains("false detection 0.00 %")
            && text.contains("rows: 100.00 % of 27 found trees"),
        "{text}"
    );
}

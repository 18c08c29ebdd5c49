//! Why trees are missed: each simulated run is registered, its trees are sought on the
//! registered map and on a map built at the true poses, and every missed tree is put down to one
//! cause: rejected (a rejected object near it, by reason),
//! off (a detection of it lies further than the match distance), merged (a detection between it
//! and its neighbour matched the neighbour), occluded (few map cells on its crown) or none (no
//! piece near it), each also marked when the map at the true poses finds it (map blur). Misses are also counted by crown size and by the gap to the neighbours.
//! `cargo run --release -p orchard-lidar2d --example misses_diag -- SCENE SEED0 RUNS`

#![allow(unused_crate_dependencies)]

use orchard_lidar2d::register::VoxelMap;
use orchard_lidar2d::{eval, preprocess, register_log, scan, sim, trees, Lidar2dParams};
use std::collections::BTreeMap;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let scene: sim::Scene = args[0].parse().unwrap();
    let seed0: u64 = args[1].parse().unwrap();
    let runs: u64 = args[2].parse().unwrap();
    let verbose = std::env::var("VERBOSE").is_ok();
    let mut p = Lidar2dParams::default();
    if let Ok(m) = std::env::var("FREE_SPACE_MARGIN") {
        p.register.free_space_margin_m = m.parse().unwrap();
    }
    let mut causes: BTreeMap<String, usize> = BTreeMap::new();
    let mut by_size: BTreeMap<&str, (usize, usize)> = BTreeMap::new();
    let mut by_gap: BTreeMap<&str, (usize, usize)> = BTreeMap::new();
    let (mut found, mut total, mut dets, mut found_true, mut dets_true) = (0, 0, 0, 0, 0);
    for seed in seed0..seed0 + runs {
        let run = sim::simulate(scene, seed, &p.sim).unwrap();
        let (truth_poses, truth) = run.truth_in_first_frame();
        let odo = run.odometry.clone();
        let log = scan::from_raw(run.scans, None, &p.scan).unwrap();
        let (reg, _, _) = register_log(&log, Some(&odo), &p).unwrap();
        let res = trees::detect(&reg.map, &reg.poses, &p.trees, seed).unwrap();
        // The map at the true poses.
        let raw: Vec<Vec<[f64; 2]>> = log.scans.iter().map(|s| s.points()).collect();
        let mut w = Vec::new();
        let bands = preprocess::find_bands(&raw, &p.preprocess, &mut w);
        // As the registration builds it: keyframes every keyframe distance (true motion), their
        // points reduced to scan cells, the cells seen from at least min_keyframes of them.
        let mut vm = VoxelMap::new(p.register.voxel_m);
        let mut last: Option<orchard_lidar2d::Pose2> = None;
        for (k, s) in raw.iter().enumerate() {
            let tp = truth_poses[k];
            let key = last.is_none_or(|l| {
                let d = l.between(&tp);
                d.x.hypot(d.y) >= p.register.keyframe_distance_m
                    || d.yaw.abs() >= p.register.keyframe_angle_rad
            });
            if !key {
                continue;
            }
            last = Some(tp);
            let kept = preprocess::apply(s, &bands, &p.preprocess);
            let kept = orchard_lidar2d::register::cell_means(&kept, p.register.scan_voxel_m);
            vm.add(kept.iter().map(|q| tp.apply(*q)));
        }
        let (tmap, _) = vm.points_seen(None, p.register.min_keyframes);
        let tres = trees::detect(&tmap, &truth_poses, &p.trees, seed).unwrap();
        let s = eval::score_detections(&res.trees, &truth, 0.5);
        let ts = eval::score_detections(&tres.trees, &truth, 0.5);
        found += s.matched;
        total += s.truth;
        dets += s.detections;
        found_true += ts.matched;
        dets_true += ts.detections;
        let matched = nearest_matches(&res.trees, &truth, 0.5);
        let matched_t = nearest_matches(&tres.trees, &truth, 0.5);
        let rmean = truth.iter().map(|t| t.radius_m).sum::<f64>() / truth.len() as f64;
        for (j, t) in truth.iter().enumerate() {
            let rel = t.radius_m / rmean;
            let size = if rel < 0.93 {
                "small"
            } else if rel > 1.07 {
                "large"
            } else {
                "mid"
            };
            let gap = min_gap(&truth, j);
            let gap_k = if gap < -0.05 {
                "overlap"
            } else if gap < 0.05 {
                "touch"
            } else {
                "apart"
            };
            let e = by_size.entry(size).or_default();
            e.1 += 1;
            let g = by_gap.entry(gap_k).or_default();
            g.1 += 1;
            if matched[j] {
                continue;
            }
            e.0 += 1;
            g.0 += 1;
            let cause = if let Some(o) = res
                .objects
                .iter()
                .filter(|o| (o.x - t.x).hypot(o.y - t.y) < t.radius_m)
                .min_by(|a, b| {
                    let da = (a.x - t.x).hypot(a.y - t.y);
                    let db = (b.x - t.x).hypot(b.y - t.y);
                    da.total_cmp(&db)
                }) {
                format!("rejected: {}", o.reason.as_str())
            } else if res
                .trees
                .iter()
                .any(|d| (d.x - t.x).hypot(d.y - t.y) < t.radius_m + 0.3)
            {
                "off or merged".to_string()
            } else {
                let cells = reg
                    .map
                    .iter()
                    .filter(|q| (q[0] - t.x).hypot(q[1] - t.y) < t.radius_m + 0.1)
                    .count();
                if cells < 20 {
                    "occluded".to_string()
                } else {
                    "none".to_string()
                }
            };
            let cause = format!(
                "{cause}{}",
                if matched_t[j] {
                    " (found on the true map)"
                } else {
                    ""
                }
            );
            if verbose {
                println!(
                    "  seed {seed} tree ({:.2}, {:.2}) r {:.2} ({size}, gap {gap:.2}): {cause}",
                    t.x, t.y, t.radius_m
                );
                for o in res
                    .objects
                    .iter()
                    .filter(|o| (o.x - t.x).hypot(o.y - t.y) < 2.5)
                {
                    println!(
                        "      object ({:.2}, {:.2}) extent {:.2} r {:.2} cells {} {} / {}",
                        o.x,
                        o.y,
                        o.extent_m,
                        o.radius_m,
                        o.points,
                        o.looks_like,
                        o.reason.as_str()
                    );
                }
                for d in res
                    .trees
                    .iter()
                    .filter(|d| (d.x - t.x).hypot(d.y - t.y) < 1.5)
                {
                    println!("      tree ({:.2}, {:.2}) r {:.2}", d.x, d.y, d.radius_m);
                }
            }
            *causes.entry(cause).or_default() += 1;
        }
        println!(
            "seed {seed}: r {rmean:.2}, {}/{} found, {} det; true poses {}/{} ({} det)",
            s.matched, s.truth, s.detections, ts.matched, ts.truth, ts.detections
        );
    }
    println!(
        "registered: found {:.1} %, false {:.1} %; true poses: found {:.1} %, false {:.1} %",
        100.0 * found as f64 / total as f64,
        100.0 * (dets - found) as f64 / dets.max(1) as f64,
        100.0 * found_true as f64 / total as f64,
        100.0 * (dets_true - found_true) as f64 / dets_true.max(1) as f64
    );
    println!("misses by cause:");
    for (c, n) in &causes {
        println!("  {c:40} {n}");
    }
    for (name, m) in [("size", &by_size), ("gap", &by_gap)] {
        for (k, (miss, all)) in m {
            println!("  {name} {k:8} missed {miss} of {all}");
        }
    }
}

/// Which true trees a detection finds (one to one, closest first), as the evaluation scores.
fn nearest_matches(det: &[trees::Tree], truth: &[sim::TruthTree], d: f64) -> Vec<bool> {
    let mut pairs = Vec::new();
    for (i, a) in det.iter().enumerate() {
        for (j, t) in truth.iter().enumerate() {
            let e = (a.x - t.x).hypot(a.y - t.y);
            if e <= d {
                pairs.push((e, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut ud = vec![false; det.len()];
    let mut ut = vec![false; truth.len()];
    for (_, i, j) in pairs {
        if !ud[i] && !ut[j] {
            ud[i] = true;
            ut[j] = true;
        }
    }
    ut
}

/// The smallest gap between tree `j`'s nominal crown and a neighbour's on its side, metres.
fn min_gap(truth: &[sim::TruthTree], j: usize) -> f64 {
    let t = &truth[j];
    truth
        .iter()
        .enumerate()
        .filter(|(k, o)| *k != j && o.side == t.side)
        .map(|(_, o)| (o.x - t.x).hypot(o.y - t.y) - o.radius_m - t.radius_m)
        .fold(f64::INFINITY, f64::min)
}

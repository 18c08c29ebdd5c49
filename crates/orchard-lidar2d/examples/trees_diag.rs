//! Diagnosis of the tree finder on simulated runs: each run is registered once, then the trees
//! are sought with several settings on the same map, and scored.
//! `cargo run --release -p orchard-lidar2d --example trees_diag -- SCENE SEED0 RUNS 'k=v,k=v;k=v'`
//! (settings separated by `;`, keys: window=data|fixed, thick, straight, cost, clutter).

#![allow(unused_crate_dependencies)]

use orchard_lidar2d::{eval, register_log, scan, sim, trees, Lidar2dParams};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let scene: sim::Scene = args[0].parse().unwrap();
    let seed0: u64 = args[1].parse().unwrap();
    let runs: u64 = args[2].parse().unwrap();
    let variants: Vec<&str> = args.get(3).map_or(vec![""], |s| s.split(';').collect());
    let base = Lidar2dParams::default();
    let mut tot = vec![(0usize, 0usize, 0usize); variants.len()];
    for seed in seed0..seed0 + runs {
        let run = sim::simulate(scene, seed, &base.sim).unwrap();
        let (truth_poses, truth) = run.truth_in_first_frame();
        let odo = run.odometry.clone();
        let log = scan::from_raw(run.scans, None, &base.scan).unwrap();
        let (reg, _, _) = register_log(&log, Some(&odo), &base).unwrap();
        let (_, end) = eval::trajectory_error(&reg.poses, &truth_poses);
        let rmean = truth.iter().map(|t| t.radius_m).sum::<f64>() / truth.len() as f64;
        let mut line = format!(
            "seed {seed}: truth r {rmean:.2}, {} trees, drift {end:.2} m |",
            truth.len()
        );
        for (vi, v) in variants.iter().enumerate() {
            let mut p = base.trees;
            for kv in v.split(',').filter(|s| !s.is_empty()) {
                let (k, val) = kv.split_once('=').unwrap();
                let f: f64 = val.parse().unwrap_or(0.0);
                match k {
                    "window" => {
                        p.crown_window = if val == "fixed" {
                            trees::CrownWindow::Fixed
                        } else {
                            trees::CrownWindow::Data
                        }
                    }
                    "thick" => p.solid_thickness_m = f,
                    "straight" => p.straight_edge_m = f,
                    "cost" => p.arc_tree_cost_m2 = f,
                    "clutter" => p.arc_clutter_cost_m2 = f,
                    _ => panic!("{k}"),
                }
            }
            let res = trees::detect(&reg.map, &reg.poses, &p, seed).unwrap();
            let s = eval::score_detections(&res.trees, &truth, 0.5);
            tot[vi].0 += s.matched;
            tot[vi].1 += s.truth;
            tot[vi].2 += s.detections;
            let radii: Vec<String> = res
                .crown_radii_m
                .iter()
                .map(|r| format!("{r:.2}"))
                .collect();
            line += &format!(
                " {}/{} ({} det) r[{}] |",
                s.matched,
                s.truth,
                s.detections,
                radii.join(" ")
            );
        }
        println!("{line}");
    }
    for (v, t) in variants.iter().zip(&tot) {
        println!(
            "{v:40} found {:.1} %, false {:.1} %",
            100.0 * t.0 as f64 / t.1 as f64,
            100.0 * (t.2 - t.0) as f64 / t.2.max(1) as f64
        );
    }
}

//! Tree detection alone, repeated on one registered simulated run (for a profiler):
//! `cargo run --release -p orchard-lidar2d --example trees_repeat -- SCENE SEED REPEATS`.
//! Prints the trees found and the CPU-independent wall time per detection.

#![allow(unused_crate_dependencies)]

use orchard_lidar2d::{register_log, scan, sim, trees, Lidar2dParams};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let scene: sim::Scene = args[0].parse().unwrap();
    let seed: u64 = args[1].parse().unwrap();
    let repeats: usize = args[2].parse().unwrap();
    let p = Lidar2dParams::default();
    let run = sim::simulate(scene, seed, &p.sim).unwrap();
    let odo = run.odometry.clone();
    let log = scan::from_raw(run.scans, None, &p.scan).unwrap();
    let (reg, _, _) = register_log(&log, Some(&odo), &p).unwrap();
    let t = std::time::Instant::now();
    let mut sum = 0.0;
    let mut n = 0;
    for _ in 0..repeats {
        let d = trees::detect(&reg.map, &reg.poses, &p.trees, seed).unwrap();
        n = d.trees.len();
        sum += d.trees.iter().map(|t| t.x + t.y + t.radius_m).sum::<f64>();
    }
    println!(
        "{n} trees (checksum {sum:.9}), {:.2} ms per detection",
        t.elapsed().as_secs_f64() * 1e3 / repeats as f64
    );
}

//! Times the two 2D LiDAR stages alone on one simulated run, in process (no CSV parsing):
//! `lidar2d::register::register` (ms per scan; the scans already preprocessed) and
//! `lidar2d::trees::detect` on the registered map (ms per run).
//! `cargo run --release --example lidar2d_timing -- [scene] [seed] [repeats] [no-odometry]`.
//! Prints the fastest repeat, so a noisy machine overstates less.

use orchard::lidar2d::{self, preprocess, register, sim, trees};
use std::time::Instant;

fn main() -> orchard::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let scene: sim::Scene = args
        .first()
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(sim::Scene::Long);
    let seed: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(53);
    let repeats: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(5);
    let with_odometry = args.get(3).map(String::as_str) != Some("no-odometry");
    let p = lidar2d::Lidar2dParams::default();
    let run = sim::simulate(scene, seed, &p.sim)?;
    let odo = run.odometry.clone();
    let log = lidar2d::scan::from_raw(run.scans, None, &p.scan)?;
    let raw: Vec<Vec<[f64; 2]>> = log.scans.iter().map(|s| s.points()).collect();
    let mut warnings = Vec::new();
    let bands = preprocess::find_bands(&raw, &p.preprocess, &mut warnings);
    let kept: Vec<Vec<[f64; 2]>> = raw
        .iter()
        .map(|s| preprocess::apply(s, &bands, &p.preprocess))
        .collect();
    // As `lidar2d::register_log` runs it: ICP on every return outside the lane, the map of the
    // bands (or the bands alone with `register.align_outer = false`).
    let outer: Option<Vec<Vec<[f64; 2]>>> = (p.register.align_outer && !bands.all).then(|| {
        raw.iter()
            .map(|s| preprocess::outside_lane(s, &bands))
            .collect()
    });
    let mut best = f64::INFINITY;
    let mut last = None;
    for _ in 0..repeats {
        let t = Instant::now();
        let odometry = with_odometry.then_some(odo.as_slice());
        let r = match &outer {
            Some(o) => register::register_split(o, Some(&kept), odometry, &p.register, &p.icp)?,
            None => register::register(&kept, odometry, &p.register, &p.icp)?,
        };
        best = best.min(t.elapsed().as_secs_f64());
        last = Some(r);
    }
    if let Some(r) = last {
        let end = r
            .poses
            .last()
            .copied()
            .unwrap_or(lidar2d::Pose2::identity());
        println!(
            "{} scans, {:.1} iterations per scan, {} map points, end ({:.4}, {:.4}, {:.5}); fastest of {repeats}: {:.3} ms per scan",
            kept.len(),
            r.icp_iterations as f64 / kept.len() as f64,
            r.map.len(),
            end.x,
            end.y,
            end.yaw,
            best * 1e3 / kept.len() as f64
        );
        let mut best_trees = f64::INFINITY;
        let mut found = 0;
        for _ in 0..repeats.max(1) * 4 {
            let t = Instant::now();
            let d = trees::detect(&r.map, &r.poses, &p.trees, seed)?;
            best_trees = best_trees.min(t.elapsed().as_secs_f64());
            found = d.trees.len();
        }
        println!(
            "tree detection ({}): {found} trees; fastest of {}: {:.2} ms per run",
            p.trees.method,
            repeats.max(1) * 4,
            best_trees * 1e3
        );
    }
    Ok(())
}

//! One alignment at a time against a map built at the true poses: how far ICP moves a scan from
//! its true pose (the noise of a single alignment, without any drift of the map).
//! `cargo run --release -p orchard-lidar2d --example icp_truth -- SCENE|DIR SEED [k=v,...]`
//! (keys: p2l=0|1, voxel, avoxel, key_m (keyframe spacing of the true map), rmax (beams beyond
//! it dropped), tilt (the simulator's scan-plane tilt, degrees)).

#![allow(unused_crate_dependencies)]

use orchard_lidar2d::register::{cell_means, VoxelMap};
use orchard_lidar2d::{eval, icp, scan, sim, Lidar2dParams, Pose2};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let what = &args[0];
    let seed: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(42);
    let mut p = Lidar2dParams::default();
    for kv in args
        .get(2)
        .map_or("", String::as_str)
        .split(',')
        .filter(|s| !s.is_empty())
    {
        let (k, v) = kv.split_once('=').unwrap();
        let f: f64 = v.parse().unwrap();
        match k {
            "p2l" => p.icp.point_to_line = f != 0.0,
            "voxel" => p.register.voxel_m = f,
            "avoxel" => p.register.align_voxel_m = f,
            "key_m" => p.register.keyframe_distance_m = f,
            "rmax" => p.scan.max_range_m = f,
            "tilt" => p.sim.tilt_rad = f.to_radians(),
            _ => panic!("{k}"),
        }
    }
    let (log, truth) = if std::path::Path::new(what).is_dir() {
        let t = eval::read_folder(std::path::Path::new(what), &p).unwrap();
        (t.log, t.truth_poses)
    } else {
        let run = sim::simulate(what.parse().unwrap(), seed, &p.sim).unwrap();
        let truth = run.truth_in_first_frame().0;
        (scan::from_raw(run.scans, None, &p.scan).unwrap(), truth)
    };
    let pts: Vec<Vec<[f64; 2]>> = log
        .scans
        .iter()
        .map(|s| cell_means(&s.points(), p.register.align_voxel_m))
        .collect();
    let n = pts.len();
    let (mut s2, mut sy2, mut m) = (0.0, 0.0, 0);
    let (mut sx, mut sy) = (0.0, 0.0);
    for k in (30..n).step_by(3) {
        // Keyframes behind, every ~0.5 m of true motion, over the last 30 scans.
        let mut map = VoxelMap::new(p.register.voxel_m);
        let mut last: Option<Pose2> = None;
        for j in k.saturating_sub(60)..k {
            if last.is_none_or(|l| l.distance(&truth[j]) >= p.register.keyframe_distance_m) {
                map.add(pts[j].iter().map(|q| truth[j].apply(*q)));
                last = Some(truth[j]);
            }
        }
        let (mp, _) = map.points_seen(Some(([truth[k].x, truth[k].y], 20.0)), 2);
        let mut target = icp::Target::new(mp, p.register.voxel_m);
        let Ok(r) = icp::align(&pts[k], &mut target, truth[k], &p.icp) else {
            continue;
        };
        let e = truth[k].between(&r.pose);
        s2 += e.x * e.x + e.y * e.y;
        sx += e.x;
        sy += e.y;
        sy2 += e.yaw * e.yaw;
        m += 1;
    }
    let mf = m as f64;
    println!(
        "{m} alignments from the true pose: RMS {:.2} mm, mean ({:+.2}, {:+.2}) mm, yaw RMS {:.3} mrad",
        (s2 / mf).sqrt() * 1e3,
        sx / mf * 1e3,
        sy / mf * 1e3,
        (sy2 / mf).sqrt() * 1e3
    );
}

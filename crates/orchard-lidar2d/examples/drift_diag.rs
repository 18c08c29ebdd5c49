//! Diagnosis of the registration's end drift: each run (a simulated scene, or a folder of scans
//! with truth) is registered as the pipeline does, and the end error is split into the part
//! along the direction of travel, the part across it and the heading error.
//! `cargo run --release -p orchard-lidar2d --example drift_diag -- SCENE|DIR SEED0 RUNS [k=v,...]`
//! (keys: turn (degrees); the simulator's speed, noise, noisemax, gap, vib, vibm, wobble, oyaw,
//! oscale, tilt (degrees), height; odo=0|1, fb=0|1 (a backward pass too, increments averaged), rmax; the registration's
//! outer=0|1, key_m, key_rad, voxel, svoxel, avoxel, calib, views, radius, maxpts; ICP's p2l=0|1,
//! trim, gate, iters, tol). `PROFILE=N` prints the error at N points of the run. The registration
//! time is the calling thread's CPU time (Linux).

#![allow(unused_crate_dependencies)]

use orchard_lidar2d::{eval, register_log, scan, sim, wrap_angle, Lidar2dParams};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let what = args[0].clone();
    let seed0: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(42);
    let runs: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(5);
    let (p, odo, fb) = options(args.get(3).map_or("", String::as_str));
    let folder = std::path::Path::new(&what).is_dir();
    let (mut sa, mut sc, mut sy, mut sd, mut worst) = (0.0, 0.0, 0.0, 0.0, 0.0f64);
    let n = if folder { 1 } else { runs };
    for seed in seed0..seed0 + n {
        let input = if folder {
            eval::read_folder(std::path::Path::new(&what), &p).unwrap()
        } else {
            let mut run = sim::simulate(what.parse().unwrap(), seed, &p.sim).unwrap();
            run.turn_sensor(p.eval.sensor_turn_deg.to_radians());
            let distance_m = run.distance_m();
            let (truth_poses, truth_trees) = run.truth_in_first_frame();
            let odometry = Some(run.odometry.clone());
            let log = scan::from_raw(run.scans, None, &p.scan).unwrap();
            eval::Truthed {
                log,
                odometry,
                truth_poses,
                truth_trees,
                distance_m,
            }
        };
        let mut input = input;
        if let Ok(f) = std::env::var("RANGE_FACTOR") {
            let f: f64 = f.parse().unwrap();
            for sc in &mut input.log.scans {
                sc.ranges_m.iter_mut().for_each(|r| *r *= f);
            }
        }
        let o = if odo { input.odometry.as_deref() } else { None };
        let cpu0 = thread_cpu_s();
        let t = std::time::Instant::now();
        let (mut reg, _, _) = register_log(&input.log, o, &p).unwrap();
        if fb {
            reg.poses = fused_with_backward(&input.log, o, &p, &reg.poses);
        }
        let secs = t.elapsed().as_secs_f64();
        let cpu = thread_cpu_s() - cpu0;
        let tp = &input.truth_poses;
        let k = tp.len() - 1;
        // Direction of travel: first to last true position.
        let h = (tp[k].y - tp[0].y).atan2(tp[k].x - tp[0].x);
        let (dx, dy) = (reg.poses[k].x - tp[k].x, reg.poses[k].y - tp[k].y);
        let along = dx * h.cos() + dy * h.sin();
        let across = -dx * h.sin() + dy * h.cos();
        let dyaw = wrap_angle(reg.poses[k].yaw - tp[k].yaw);
        let d = input.distance_m;
        // Error profile every fifth of the run.
        let parts: usize = std::env::var("PROFILE")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(5);
        let prof: Vec<String> = (1..=parts)
            .map(|q| {
                let i = k * q / parts;
                let (ex, ey) = (reg.poses[i].x - tp[i].x, reg.poses[i].y - tp[i].y);
                format!(
                    "{:+.3}/{:+.3}",
                    ex * h.cos() + ey * h.sin(),
                    -ex * h.sin() + ey * h.cos()
                )
            })
            .collect();
        let frac = along.hypot(across) / d * 100.0;
        println!(
            "seed {seed}: {d:.1} m, end along {along:+.4} across {across:+.4} m ({frac:.3} %), yaw {:+.3}°, failed {}, unconv {}, {:.1} it/scan, {:.2} ms/scan wall, {:.3} ms/scan CPU | {}",
            dyaw.to_degrees(),
            reg.failed_frames.len(),
            reg.unconverged_frames.len(),
            reg.icp_iterations as f64 / tp.len() as f64,
            secs * 1e3 / tp.len() as f64,
            cpu * 1e3 / tp.len() as f64,
            prof.join(" ")
        );
        sa += along.abs();
        sc += across.abs();
        sy += dyaw.abs().to_degrees();
        sd += frac;
        worst = worst.max(frac);
    }
    let nf = n as f64;
    println!(
        "mean |along| {:.4} m, |across| {:.4} m, |yaw| {:.3}°, drift {:.3} % (worst {:.3} %)",
        sa / nf,
        sc / nf,
        sy / nf,
        sd / nf,
        worst
    );
}

/// The parameters, odometry use and backward pass from the `k=v,...` options.
fn options(spec: &str) -> (Lidar2dParams, bool, bool) {
    let mut p = Lidar2dParams::default();
    let mut odo = true;
    let mut fb = false;
    for kv in spec.split(',').filter(|s| !s.is_empty()) {
        let (k, v) = kv.split_once('=').expect("k=v");
        let f: f64 = v.parse().expect("number");
        match k {
            "turn" => p.eval.sensor_turn_deg = f,
            "speed" => p.sim.speed_mps = [f, f],
            "rmax" => p.scan.max_range_m = f,
            "noise" => p.sim.noise_sigma_m = f,
            "noisemax" => p.sim.noise_max_m = f,
            "gap" => p.sim.leaf_gap = f,
            "vib" => p.sim.vibration_rad = f,
            "vibm" => p.sim.vibration_m = f,
            "wobble" => p.sim.wobble_rad = f,
            "oyaw" => p.sim.odometry_yaw_sigma_rad = f,
            "oscale" => p.sim.odometry_scale_sigma = f,
            "tilt" => p.sim.tilt_rad = f.to_radians(),
            "height" => p.sim.sensor_height_m = f,
            "odo" => odo = f != 0.0,
            "fb" => fb = f != 0.0,
            "outer" => p.register.align_outer = f != 0.0,
            "p2l" => p.icp.point_to_line = f != 0.0,
            "key_m" => p.register.keyframe_distance_m = f,
            "key_rad" => p.register.keyframe_angle_rad = f,
            "voxel" => p.register.voxel_m = f,
            "svoxel" => p.register.scan_voxel_m = f,
            "avoxel" => p.register.align_voxel_m = f,
            "calib" => p.register.odometry_calibration_scans = f as usize,
            "views" => p.register.align_min_keyframes = f as u32,
            "trim" => p.icp.trim_fraction = f,
            "gate" => p.icp.gate_m = f,
            "radius" => p.register.local_map_radius_m = f,
            "maxpts" => p.register.max_scan_points = f as usize,
            "iters" => p.icp.max_iterations = f as usize,
            "tol" => p.icp.tolerance_m = f,
            _ => panic!("unknown key {k}"),
        }
    }
    (p, odo, fb)
}

/// The poses of a pass over the same scans backwards, fused with the `forward` poses by
/// averaging each step's increment of both passes.
fn fused_with_backward(
    log: &scan::ScanLog,
    o: Option<&[orchard_lidar2d::Pose2]>,
    p: &Lidar2dParams,
    forward: &[orchard_lidar2d::Pose2],
) -> Vec<orchard_lidar2d::Pose2> {
    // The same scans backwards, and the increments of both passes averaged.
    let mut rev = log.clone();
    rev.scans.reverse();
    let ro: Option<Vec<orchard_lidar2d::Pose2>> = o.map(|v| v.iter().rev().copied().collect());
    let (back, _, _) = register_log(&rev, ro.as_deref(), p).unwrap();
    let n = forward.len();
    let bp: Vec<orchard_lidar2d::Pose2> = back.poses.iter().rev().copied().collect();
    let mut fused = vec![orchard_lidar2d::Pose2::identity(); n];
    for k in 1..n {
        let a = forward[k - 1].between(&forward[k]);
        let b = bp[k - 1].between(&bp[k]);
        let m = orchard_lidar2d::Pose2::new(
            0.5 * (a.x + b.x),
            0.5 * (a.y + b.y),
            a.yaw + 0.5 * wrap_angle(b.yaw - a.yaw),
        );
        fused[k] = fused[k - 1].compose(&m);
    }
    fused
}

/// CPU time of this thread so far, seconds (Linux schedstat; 0 elsewhere).
fn thread_cpu_s() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .map_or(0.0, |ns| ns * 1e-9)
}

//! A fingerprint of one registration, to check that a speed change left it bit for bit the
//! same: `cargo run --release -p orchard-lidar2d --example reg_bits -- SCENE SEED` registers a
//! simulated run as `lidar2d run` does and prints the number of poses and map points and a
//! hash of the bits of every pose and map point (compare before and after a change).

#![allow(unused_crate_dependencies)]

use orchard_lidar2d::{register_log, scan, sim, Lidar2dParams};
use std::hash::{Hash, Hasher};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 2 {
        eprintln!("usage: reg_bits SCENE SEED");
        std::process::exit(2);
    }
    let scene: sim::Scene = args[0].parse().unwrap_or_else(|e| {
        eprintln!("reg_bits: {e}");
        std::process::exit(2)
    });
    let seed: u64 = args[1].parse().unwrap_or_else(|e| {
        eprintln!("reg_bits: seed {}: {e}", args[1]);
        std::process::exit(2)
    });
    let p = Lidar2dParams::default();
    let result = sim::simulate(scene, seed, &p.sim).and_then(|run| {
        let odo = run.odometry.clone();
        let log = scan::from_raw(run.scans, None, &p.scan)?;
        register_log(&log, Some(&odo), &p)
    });
    let (reg, _, _) = match result {
        Ok(r) => r,
        Err(e) => {
            eprintln!("reg_bits: {e}");
            std::process::exit(1)
        }
    };
    // SipHash with fixed keys: the same bits give the same fingerprint on every run.
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for q in &reg.poses {
        for v in [q.x, q.y, q.yaw] {
            v.to_bits().hash(&mut h);
        }
    }
    for m in &reg.map {
        for v in m {
            v.to_bits().hash(&mut h);
        }
    }
    println!(
        "{} poses, {} map points, fingerprint {:016x}",
        reg.poses.len(),
        reg.map.len(),
        h.finish()
    );
}

//! Speed of the 2D LiDAR pieces on a fixed simulated paper scene (seed 1): one ICP alignment of a
//! 2000-beam scan against the local map, one LAPO-DBSCAN run on the registered map, and the
//! two baselines; and the whole registration and tree detection of a 100 m run.

use criterion::{criterion_group, criterion_main, Criterion};
use orchard::lidar2d::{self, icp, preprocess, register, sim, trees};
use std::hint::black_box;

fn setup() -> (
    lidar2d::Lidar2dParams,
    lidar2d::PipelineOutput,
    Vec<Vec<[f64; 2]>>,
) {
    let p = lidar2d::Lidar2dParams::default();
    let run = sim::simulate(sim::Scene::Paper, 1, &p.sim).unwrap();
    let odo = run.odometry.clone();
    let log = lidar2d::scan::from_raw(run.scans, None, &p.scan).unwrap();
    let out = lidar2d::run_pipeline(&log, Some(&odo), &p, 1).unwrap();
    let raw: Vec<Vec<[f64; 2]>> = log.scans.iter().map(|s| s.points()).collect();
    let kept = raw
        .iter()
        .map(|s| preprocess::apply(s, &out.bands, &p.preprocess))
        .collect();
    (p, out, kept)
}

fn benches(c: &mut Criterion) {
    let (p, out, kept) = setup();
    let k = kept.len() / 2;
    let pose = out.registration.poses[k];
    let scan = register::cell_means(&kept[k], p.register.scan_voxel_m);
    let target: Vec<[f64; 2]> = out
        .registration
        .map
        .iter()
        .copied()
        .filter(|q| (q[0] - pose.x).hypot(q[1] - pose.y) <= p.register.local_map_radius_m)
        .collect();
    // Start 5 cm and 0.5° off, as a typical odometry prediction.
    let init = lidar2d::Pose2::new(pose.x + 0.05, pose.y - 0.03, pose.yaw + 0.009);
    // As the registration runs it: grid index, map normals computed on first use.
    c.bench_function("icp_scan_to_map_2000_beams", |b| {
        b.iter(|| {
            let mut t = icp::Target::new(target.clone(), p.register.voxel_m);
            icp::align(black_box(&scan), &mut t, init, &p.icp).unwrap()
        })
    });
    c.bench_function("icp_scan_to_map_2000_beams_kdtree_point_to_point", |b| {
        let pp = icp::IcpParams {
            point_to_line: false,
            ..p.icp
        };
        let mut t = icp::Target::with_kd_tree(target.clone());
        b.iter(|| icp::align(black_box(&scan), &mut t, init, &pp).unwrap())
    });
    c.bench_function("register_whole_paper_run_per_scan_x259", |b| {
        b.iter(|| register::register(black_box(&kept), None, &p.register, &p.icp).unwrap())
    });
    for method in [
        trees::TreeMethod::LapoDbscan,
        trees::TreeMethod::Dbscan,
        trees::TreeMethod::Lapo,
    ] {
        let tp = trees::TreeParams { method, ..p.trees };
        c.bench_function(&format!("trees_{method}_paper_map"), |b| {
            b.iter(|| {
                trees::detect(
                    black_box(&out.registration.map),
                    &out.registration.poses,
                    &tp,
                    1,
                )
                .unwrap()
            })
        });
    }
}

/// The whole registration of a 100 m run (long scene, seed 53, with its odometry), and the tree
/// detection on its map: divide the registration time by 1581 scans for ms per scan.
fn long_run(c: &mut Criterion) {
    let p = lidar2d::Lidar2dParams::default();
    let run = sim::simulate(sim::Scene::Long, 53, &p.sim).unwrap();
    let odo = run.odometry.clone();
    let log = lidar2d::scan::from_raw(run.scans, None, &p.scan).unwrap();
    let out = lidar2d::run_pipeline(&log, Some(&odo), &p, 1).unwrap();
    let kept: Vec<Vec<[f64; 2]>> = log
        .scans
        .iter()
        .map(|s| preprocess::apply(&s.points(), &out.bands, &p.preprocess))
        .collect();
    // As the pipeline registers: ICP on every return outside the lane, the map of the bands.
    let outer: Vec<Vec<[f64; 2]>> = log
        .scans
        .iter()
        .map(|s| preprocess::outside_lane(&s.points(), &out.bands))
        .collect();
    c.bench_function("register_whole_long_run_with_odometry_x1581", |b| {
        b.iter(|| {
            register::register_split(
                black_box(&outer),
                Some(&kept),
                Some(&odo),
                &p.register,
                &p.icp,
            )
            .unwrap()
        })
    });
    c.bench_function("trees_lapo-dbscan_long_map", |b| {
        b.iter(|| {
            trees::detect(
                black_box(&out.registration.map),
                &out.registration.poses,
                &p.trees,
                1,
            )
            .unwrap()
        })
    });
}

criterion_group! {
    name = lidar2d_benches;
    config = Criterion::default().sample_size(20);
    targets = benches
}
criterion_group! {
    name = lidar2d_long;
    config = Criterion::default().sample_size(10);
    targets = long_run
}
criterion_main!(lidar2d_benches, lidar2d_long);

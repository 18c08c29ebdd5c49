//! Speed of the detector's kernels and of one block, on generated scenes with fixed seeds:
//! `cargo bench --bench detect`.

use criterion::{criterion_group, criterion_main, Criterion};
use orchard::detect::scene::{generate, SceneParams};
use orchard::detect::{detect_block, DetectParams};
use orchard::fit::sphere::{fit_sphere, RansacParams};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    // One 10 m row: 40 clumps (~100 apples), decoys, ~35 k red points.
    let scene = generate(&SceneParams::default(), 1);
    let params = DetectParams::default();
    eprintln!(
        "block: {} red points, {} apples",
        scene.points.len(),
        scene.apples.len()
    );
    c.bench_function("detect_block 10 m row", |b| {
        b.iter(|| detect_block(black_box(&scene.points), &params, 7).unwrap())
    });

    // The first pass's DBSCAN on the row's points, over the k-d tree and over the grid.
    let dp = orchard::cluster::dbscan::DbscanParams::default();
    c.bench_function("dbscan 10 m row, k-d tree", |b| {
        b.iter(|| {
            let idx = orchard::index::KdIndex::new(&scene.points);
            orchard::cluster::dbscan::dbscan(black_box(&scene.points), &idx, &dp)
        })
    });
    c.bench_function("dbscan 10 m row, radius grid", |b| {
        b.iter(|| {
            let idx = orchard::neighbours::RadiusGrid::new(&scene.points, dp.eps);
            orchard::cluster::dbscan::dbscan(black_box(&scene.points), &idx, &dp)
        })
    });
    c.bench_function("dbscan 10 m row, cells", |b| {
        b.iter(|| orchard::cluster::dbscan::dbscan_cells(black_box(&scene.points), &dp))
    });

    // Four rows in one block (~140 k red points).
    let big = generate(
        &SceneParams {
            clumps: 160,
            scatter: 8000,
            leaves: 120,
            ..Default::default()
        },
        2,
    );
    eprintln!("big block: {} red points", big.points.len());
    c.bench_function("detect_block dense 10 m row", |b| {
        b.iter(|| detect_block(black_box(&big.points), &params, 7).unwrap())
    });

    // One apple cluster (~300 points): the RANSAC + refinement kernel.
    let one = generate(
        &SceneParams {
            clumps: 1,
            max_clump: 1,
            leaves: 0,
            scatter: 0,
            crabapples: 0,
            plates: 0,
            density: (3.0, 3.0),
            ..Default::default()
        },
        3,
    );
    let rp = RansacParams::default();
    eprintln!("sphere: {} points", one.points.len());
    c.bench_function("fit_sphere one apple", |b| {
        b.iter(|| fit_sphere(black_box(&one.points), &rp, Some((0.0144, 0.0725)), 5))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);

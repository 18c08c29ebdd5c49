//! Read + clip + red filter throughput on a generated 6 M-point cloud over 14 blocks (LAS 1.2
//! format 3, and the same points as LAZ and binary PLY), against a bare columnar decode of the
//! same file as the floor. Run: `cargo bench --bench clip`.

use criterion::{criterion_group, criterion_main, Criterion};
use geo::polygon;
use orchard::blocks::{Block, BlockSet};
use orchard::cloud::PointChunk;
use orchard::io::write::{write_cloud, WriteOptions};
use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};

const N: usize = 6_000_000;

/// 14 blocks of 6 m × 3 m in one row along x, with a fruit-wall-like cloud (3 % red points).
fn scene(dir: &Path) -> (PathBuf, BlockSet) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut c = PointChunk::default();
    let (e0, n0) = (363_000.0, 5_815_000.0);
    for _ in 0..N {
        let x = rng.gen_range(-2.0..86.0);
        let y = rng.gen_range(-1.0..4.0);
        let z = 36.0 + rng.gen_range(0.0..3.0);
        let rgb = if rng.gen_bool(0.03) {
            [150 * 257, 40 * 257, 20 * 257]
        } else {
            [60 * 257, 120 * 257, 40 * 257]
        };
        c.push(e0 + x, n0 + y, z, Some(rgb));
    }
    let las = dir.join("bench.las");
    write_cloud(&las, &c, &WriteOptions::with_epsg(25833), true).unwrap();
    write_cloud(
        &dir.join("bench.laz"),
        &c,
        &WriteOptions::with_epsg(25833),
        true,
    )
    .unwrap();
    write_cloud(
        &dir.join("bench.ply"),
        &c,
        &WriteOptions::with_epsg(25833),
        true,
    )
    .unwrap();
    let blocks = (0..14)
        .map(|k| {
            let x0 = e0 + k as f64 * 6.0;
            Block {
                id: format!("B{k:02}"),
                row: Some("1".into()),
                cultivar: Some("Gala".into()),
                geometry: geo::MultiPolygon(vec![polygon![
                    (x: x0, y: n0), (x: x0 + 6.0, y: n0), (x: x0 + 6.0, y: n0 + 3.0), (x: x0, y: n0 + 3.0)
                ]]),
                attributes: Default::default(),
            }
        })
        .collect();
    (
        las,
        BlockSet {
            blocks,
            crs: Some(orchard::crs::Crs::from_epsg(25833)),
            path: PathBuf::from("bench"),
        },
    )
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let (las, blocks) = scene(dir.path());
    let filter = orchard::colour::RedFilter::default();
    let mut g = c.benchmark_group("clip_6M_points_14_blocks");
    g.sample_size(10);
    g.throughput(criterion::Throughput::Elements(N as u64));
    g.bench_function("decode_only_las", |b| {
        b.iter(|| {
            let mut r = orchard::io::CloudReader::open(&las).unwrap();
            let mut chunk = PointChunk::default();
            let mut n = 0;
            while r.read_chunk(1 << 20, &mut chunk).unwrap() > 0 {
                n += chunk.len();
            }
            n
        })
    });
    for name in ["bench.las", "bench.laz", "bench.ply"] {
        let p = dir.path().join(name);
        g.bench_function(format!("read_clip_filter_{name}"), |b| {
            b.iter(|| orchard::clip::clip_cloud(&p, &blocks, &filter, None, &|_| {}).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

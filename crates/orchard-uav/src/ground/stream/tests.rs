use super::*;

#[test]
fn classification_bits_are_set_in_place_for_both_layouts() {
    // legacy: byte 15 holds class in the low 5 bits and flags above
    let mut legacy = vec![0u8; 20 * 4];
    for (i, rec) in legacy.chunks_exact_mut(20).enumerate() {
        rec[15] = 0b1010_0000 | [5, 2, 2, 7][i];
        rec[14] = 0x55;
    }
    use PointClass::*;
    set_classes(
        &mut legacy,
        20,
        false,
        &[Ground, AboveGround, BelowGround, AboveGround],
    );
    let got: Vec<u8> = legacy.chunks_exact(20).map(|r| r[15]).collect();
    assert_eq!(
        got,
        vec![0b1010_0010, 0b1010_0001, 0b1010_0111, 0b1010_0001]
    );
    assert!(legacy.chunks_exact(20).all(|r| r[14] == 0x55));
    // extended: byte 16 is the class
    let mut ext = vec![0u8; 30 * 2];
    ext[16] = 45;
    ext[30 + 16] = 45;
    ext[15] = 0xF0;
    set_classes(&mut ext, 30, true, &[AboveGround, Ground]);
    assert_eq!((ext[16], ext[30 + 16], ext[15]), (45, 2, 0xF0));
}

#[test]
fn parallel_pass1_by_position_equals_one_sequential_raster_for_any_thread_count() {
    use super::super::raster::{ClothGrid, RasterMode};
    use orchard_core::cloud::PointChunk;
    use orchard_io::write::{write_cloud, WriteOptions};
    // 300 k points (five slices), on a centimetre lattice so that many are equally near
    // to their particle.
    let mut pts = PointChunk::default();
    let mut state = 7u64;
    let mut next = |m: u64| {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 33) % m) as f64
    };
    for _ in 0..300_000 {
        pts.push(next(3000) * 0.01, next(1500) * 0.01, next(400) * 0.01, None);
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.las");
    let opts = WriteOptions {
        scale: [0.001; 3],
        ..Default::default()
    };
    write_cloud(&path, &pts, &opts, false).unwrap();
    let grid = ClothGrid::over(0.0, 0.0, 29.99, 14.99, 0.5);
    for mode in [RasterMode::Nearest, RasterMode::Lowest] {
        let mut want = Raster::new(grid, mode).tracking_max();
        want.add(&pts.x, &pts.y, &pts.z);
        for threads in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let empty = Raster::new(grid, mode).tracking_max();
            let got = pool
                .install(|| pass1(&path, empty, 300_000, &orchard_core::progress::Silent))
                .unwrap();
            let same = |u: &[f64], v: &[f64]| {
                u.iter()
                    .zip(v)
                    .all(|(p, q)| p.to_bits() == q.to_bits() || (p.is_nan() && q.is_nan()))
            };
            assert_eq!((got.points, got.off_grid), (300_000, 0));
            assert!(same(&want.z, &got.z), "{mode:?}, {threads} threads");
            assert!(same(&want.z_max, &got.z_max));
            assert_eq!((want.min, want.max), (got.min, got.max));
        }
    }
}

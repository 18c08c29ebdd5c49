//! One canonical order for a set of points, so that order-sensitive stages see the same input
//! whatever order a file (or a reader) delivers the points in.
//!
//! Clustering with border points, k-means++ seeding and RANSAC sampling all pick points by index,
//! so the same points in another order can give another answer. A LAS file keeps the points in
//! flight order, a COPC file by octree node, a shuffled copy in any order: sorting each block's
//! points by their coordinates first makes the result a function of the point set alone.

use std::cmp::Ordering;

/// Total order on points: x, then y, then z, each by [`f64::total_cmp`] (so two points compare
/// equal only when their coordinates are the same bits, and NaNs have a place too).
#[inline]
pub fn compare_points(a: &[f64; 3], b: &[f64; 3]) -> Ordering {
    a[0].total_cmp(&b[0])
        .then_with(|| a[1].total_cmp(&b[1]))
        .then_with(|| a[2].total_cmp(&b[2]))
}

/// Sorts `points` into the canonical order of [`compare_points`]. Points that compare equal
/// are bit-identical, so the result depends only on the multiset of points, never on the order
/// they came in.
///
/// Many points (a block's red points, a canopy sample) are sorted by x with a radix sort of
/// its [`total_key`], then each run of equal x by y and z (the runs are short: coordinates come
/// from integers of a file's scale), which gives the same sequence as a comparison sort with
/// [`compare_points`] at a fraction of its cost.
pub fn sort_points(points: &mut [[f64; 3]]) {
    if points.len() < RADIX_FROM {
        points.sort_unstable_by(compare_points);
        return;
    }
    let mut keyed: Vec<(u64, u32)> = points
        .iter()
        .enumerate()
        .map(|(i, p)| (total_key(p[0]), i as u32))
        .collect();
    radix_sort_by_key(&mut keyed);
    // runs of equal x, by y then z
    let mut start = 0;
    while start < keyed.len() {
        let x = keyed[start].0;
        let mut end = start + 1;
        while end < keyed.len() && keyed[end].0 == x {
            end += 1;
        }
        if end - start > 1 {
            keyed[start..end].sort_unstable_by(|a, b| {
                compare_points(&points[a.1 as usize], &points[b.1 as usize])
            });
        }
        start = end;
    }
    let sorted: Vec<[f64; 3]> = keyed.iter().map(|&(_, i)| points[i as usize]).collect();
    points.copy_from_slice(&sorted);
}

/// Fewest points [`sort_points`] sorts by radix (below, a comparison sort is as fast).
const RADIX_FROM: usize = 256;

/// An unsigned key that orders like [`f64::total_cmp`]: negative values (sign bit set) with
/// every bit flipped, the others with the sign bit set.
#[inline]
pub fn total_key(v: f64) -> u64 {
    let b = v.to_bits();
    if b >> 63 == 1 {
        !b
    } else {
        b | (1 << 63)
    }
}

/// Sorts `(key, index)` pairs by key, least significant 11-bit digit first (stable, so the
/// pairs of equal keys keep their order); a digit that every key shares is skipped.
fn radix_sort_by_key(v: &mut Vec<(u64, u32)>) {
    const BITS: u32 = 11;
    const DIGITS: u32 = 64u32.div_ceil(BITS);
    const BUCKETS: usize = 1 << BITS;
    let digit = |k: u64, d: u32| ((k >> (d * BITS)) as usize) & (BUCKETS - 1);
    let mut counts = vec![[0usize; BUCKETS]; DIGITS as usize];
    for &(k, _) in v.iter() {
        for d in 0..DIGITS {
            counts[d as usize][digit(k, d)] += 1;
        }
    }
    let mut other = vec![(0u64, 0u32); v.len()];
    for d in 0..DIGITS {
        let c = &mut counts[d as usize];
        if c.contains(&v.len()) {
            continue;
        }
        let mut at = 0;
        for n in c.iter_mut() {
            let here = *n;
            *n = at;
            at += here;
        }
        for &(k, i) in v.iter() {
            let b = digit(k, d);
            other[c[b]] = (k, i);
            c[b] += 1;
        }
        std::mem::swap(v, &mut other);
    }
}

/// The points of `points` in the canonical order of [`compare_points`] (a sorted copy).
pub fn sorted_points(points: &[[f64; 3]]) -> Vec<[f64; 3]> {
    let mut v = points.to_vec();
    sort_points(&mut v);
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small deterministic permutation generator (xorshift), so the test needs no crate.
    fn shuffled(points: &[[f64; 3]], mut state: u64) -> Vec<[f64; 3]> {
        let mut v = points.to_vec();
        for i in (1..v.len()).rev() {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            v.swap(i, (state % (i as u64 + 1)) as usize);
        }
        v
    }

    #[test]
    fn the_radix_sort_gives_the_comparison_sort_sequence() {
        // world-like coordinates on a millimetre lattice (many equal x), centred ones of both
        // signs with signed zeros, infinities and NaNs of both signs
        let mut state = 12345u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let mut world: Vec<[f64; 3]> = (0..5000)
            .map(|_| {
                let mm = |r: u64, base: f64| base + (r % 3000) as f64 * 0.001;
                [
                    mm(next(), 363_000.0),
                    mm(next(), 5_815_000.0),
                    mm(next(), 35.0),
                ]
            })
            .collect();
        let mut centred: Vec<[f64; 3]> = (0..3000)
            .map(|_| {
                let c = |r: u64| ((r % 20_001) as f64 - 10_000.0) * 1e-4;
                [c(next()), c(next()), c(next())]
            })
            .collect();
        centred.extend([
            [0.0, 1.0, 2.0],
            [-0.0, 1.0, 2.0],
            [f64::NAN, 0.0, 0.0],
            [-f64::NAN, 0.0, 0.0],
            [f64::INFINITY, 0.0, 0.0],
            [f64::NEG_INFINITY, 0.0, 0.0],
            [0.0, f64::NAN, -0.0],
            [0.0, -f64::NAN, 0.0],
        ]);
        for pts in [&mut world, &mut centred] {
            let mut want = pts.clone();
            want.sort_unstable_by(compare_points);
            sort_points(pts);
            let bits = |v: &[[f64; 3]]| -> Vec<[u64; 3]> {
                v.iter().map(|p| p.map(f64::to_bits)).collect()
            };
            assert_eq!(bits(pts), bits(&want));
        }
        let keys = [
            f64::NEG_INFINITY,
            -1.0,
            -0.0,
            0.0,
            1e-300,
            1.0,
            f64::INFINITY,
        ];
        assert!(keys.windows(2).all(|w| total_key(w[0]) < total_key(w[1])));
    }

    #[test]
    fn any_order_of_the_same_points_sorts_to_the_same_sequence() {
        let mut pts: Vec<[f64; 3]> = (0..500)
            .map(|i| {
                let t = i as f64;
                [(t * 0.37).sin(), (t * 0.11).cos(), (i % 7) as f64]
            })
            .collect();
        // duplicates, equal x with different y, signed zeros and a NaN
        pts.extend([
            [0.0, 1.0, 2.0],
            [0.0, 1.0, 2.0],
            [0.0, -1.0, 2.0],
            [-0.0, 1.0, 2.0],
        ]);
        pts.push([f64::NAN, 0.0, 0.0]);
        let reference = sorted_points(&pts);
        for seed in 1..6 {
            let other = sorted_points(&shuffled(&pts, seed));
            let bits = |v: &[[f64; 3]]| -> Vec<[u64; 3]> {
                v.iter().map(|p| p.map(f64::to_bits)).collect()
            };
            assert_eq!(bits(&other), bits(&reference), "seed {seed}");
        }
        assert!(reference
            .windows(2)
            .all(|w| compare_points(&w[0], &w[1]) != Ordering::Greater));
        // -0.0 sorts just before the +0.0 group (whose smallest y is -1); the NaN sorts last
        let j = reference
            .iter()
            .position(|p| p[0].to_bits() == (-0.0f64).to_bits())
            .unwrap();
        assert_eq!(
            reference[j + 1].map(f64::to_bits),
            [0.0, -1.0, 2.0].map(f64::to_bits)
        );
        assert!(reference.last().unwrap()[0].is_nan());
    }
}

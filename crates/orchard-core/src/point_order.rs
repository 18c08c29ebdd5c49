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
pub fn sort_points(points: &mut [[f64; 3]]) {
    points.sort_unstable_by(compare_points);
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

//! A k-d tree over points in 2 or 3 dimensions (metres) that answers in point indices.
//!
//! Thin wrapper around kiddo's immutable tree: it is built once per point set, copes with many
//! identical coordinates (photogrammetric clouds have them), and returns indices into the slice it
//! was built from, so callers keep their data in plain arrays.

use kiddo::immutable::float::kdtree::ImmutableKdTree;
use kiddo::SquaredEuclidean;
use std::num::NonZero;

/// A static k-d tree over `K`-dimensional points, answering with indices into the build slice.
pub struct KdIndex<const K: usize> {
    tree: ImmutableKdTree<f64, u32, K, 32>,
    len: usize,
}

impl<const K: usize> KdIndex<K> {
    /// Builds the tree over `points` (at most `u32::MAX` points; callers work per block).
    pub fn new(points: &[[f64; K]]) -> Self {
        assert!(
            points.len() < u32::MAX as usize,
            "KdIndex holds at most 2^32-1 points"
        );
        KdIndex {
            tree: ImmutableKdTree::new_from_slice(points),
            len: points.len(),
        }
    }

    /// Number of points in the tree.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when the tree holds no point.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Calls `f(index, distance_sq)` for every point within `radius` (inclusive) of `query`, in no
    /// particular order.
    pub fn for_each_within(&self, query: &[f64; K], radius: f64, mut f: impl FnMut(usize, f64)) {
        if self.len == 0 {
            return;
        }
        let radius_sq = radius * radius;
        for nn in self
            .tree
            .within_unsorted::<SquaredEuclidean>(query, radius_sq)
        {
            f(nn.item as usize, nn.distance);
        }
    }

    /// Indices of all points within `radius` (inclusive) of `query`, sorted by index so that
    /// results never depend on the tree's internal order.
    pub fn within(&self, query: &[f64; K], radius: f64) -> Vec<usize> {
        let mut out = Vec::new();
        self.for_each_within(query, radius, |i, _| out.push(i));
        out.sort_unstable();
        out
    }

    /// Number of points within `radius` (inclusive) of `query`.
    pub fn count_within(&self, query: &[f64; K], radius: f64) -> usize {
        let mut n = 0;
        self.for_each_within(query, radius, |_, _| n += 1);
        n
    }

    /// The nearest point to `query` as `(index, distance_sq)`, or `None` for an empty tree.
    pub fn nearest(&self, query: &[f64; K]) -> Option<(usize, f64)> {
        if self.len == 0 {
            return None;
        }
        let nn = self.tree.nearest_one::<SquaredEuclidean>(query);
        Some((nn.item as usize, nn.distance))
    }

    /// The `n` nearest points to `query` as `(index, distance_sq)`, nearest first.
    pub fn nearest_n(&self, query: &[f64; K], n: usize) -> Vec<(usize, f64)> {
        let Some(n) = NonZero::new(n.min(self.len)) else {
            return Vec::new();
        };
        self.tree
            .nearest_n::<SquaredEuclidean>(query, n)
            .into_iter()
            .map(|nn| (nn.item as usize, nn.distance))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbours::dist_sq;
    use rand::{Rng, SeedableRng};

    fn random_points<const K: usize>(n: usize, seed: u64) -> Vec<[f64; K]> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| std::array::from_fn(|_| rng.gen_range(0.0..1.0)))
            .collect()
    }

    #[test]
    fn within_matches_linear_scan_3d() {
        let pts = random_points::<3>(2000, 1);
        let idx = KdIndex::new(&pts);
        for q in random_points::<3>(50, 2) {
            let got = idx.within(&q, 0.1);
            let want: Vec<usize> = (0..pts.len())
                .filter(|&i| dist_sq(&pts[i], &q) <= 0.01)
                .collect();
            assert_eq!(got, want);
        }
    }

    #[test]
    fn nearest_matches_linear_scan_2d() {
        let pts = random_points::<2>(1000, 3);
        let idx = KdIndex::new(&pts);
        for q in random_points::<2>(50, 4) {
            let (i, d) = idx.nearest(&q).unwrap();
            let best = pts
                .iter()
                .map(|p| dist_sq(p, &q))
                .fold(f64::INFINITY, f64::min);
            assert!((d - best).abs() < 1e-12);
            assert!((dist_sq(&pts[i], &q) - best).abs() < 1e-12);
        }
    }

    #[test]
    fn many_identical_points_and_empty() {
        let pts = vec![[1.0, 2.0, 3.0]; 500];
        let idx = KdIndex::new(&pts);
        assert_eq!(idx.count_within(&[1.0, 2.0, 3.0], 0.0), 500);
        let empty = KdIndex::<3>::new(&[]);
        assert!(empty.nearest(&[0.0; 3]).is_none());
        assert_eq!(empty.count_within(&[0.0; 3], 1.0), 0);
    }
}

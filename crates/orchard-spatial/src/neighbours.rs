//! Fixed-radius neighbour search: the one query DBSCAN makes, millions of times.
//!
//! [`RadiusSearch`] is what a clustering needs from an index: every point within a radius of a
//! query. Two indexes answer it: the k-d tree [`KdIndex`] (any radius) and [`RadiusGrid`], a
//! sparse uniform grid whose cell is the radius the caller will ask for, so a query looks at the
//! 3ᴷ cells around it and nothing else. For DBSCAN's single fixed eps the grid is several times
//! faster than the tree's radius query; both return exactly the same set of points (the squared
//! distance is computed the same way and compared inclusively), so a clustering is identical
//! whichever index it runs on.
//!
//! The grid sorts the points by cell and keeps their coordinates in that order (a query reads
//! contiguous memory), with an open-addressing hash table from cell key to its run of points.

use crate::index::KdIndex;
use orchard_core::floor::floor;

/// Every point within a radius of a query, as indices into the slice the index was built from.
pub trait RadiusSearch<const K: usize> {
    /// Calls `f(index, distance_sq)` for every point with squared distance ≤ `radius²` from
    /// `query` (metres), in no particular order.
    fn for_each_within(&self, query: &[f64; K], radius: f64, f: impl FnMut(usize, f64));
}

impl<const K: usize> RadiusSearch<K> for KdIndex<K> {
    fn for_each_within(&self, query: &[f64; K], radius: f64, f: impl FnMut(usize, f64)) {
        KdIndex::for_each_within(self, query, radius, f)
    }
}

/// Bits per axis of a packed cell key (3 axes fit in 63 bits).
const KEY_BITS: u32 = 21;
/// Marks an empty slot of the hash table.
const EMPTY: u64 = u64::MAX;

/// One occupied cell of a [`RadiusGrid`]: its key and its run of points.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CellRun {
    /// The packed key of its integer cell coordinates (lexicographic order; every coordinate
    /// is ≥ 3, the grid starting three cells before the points).
    pub key: u64,
    /// Start of its points in [`RadiusGrid::order`] / [`RadiusGrid::points`].
    pub start: u32,
    /// End (exclusive).
    pub end: u32,
}

/// A sparse uniform grid over 2D or 3D points for queries of (at most about) one radius.
pub struct RadiusGrid<const K: usize> {
    origin: [f64; K],
    /// Cell side, metres.
    pub(crate) cell: f64,
    /// 1 / cell side.
    inv_cell: f64,
    /// Original index of each point, in cell order.
    pub(crate) order: Vec<u32>,
    /// Coordinates in cell order.
    pub(crate) points: Vec<[f64; K]>,
    /// Occupied cells in key order.
    pub(crate) runs: Vec<CellRun>,
    /// The runs' keys alone (compact, for the merge join).
    keys: Vec<u64>,
    /// Hash table slots: cell key and index into `runs`.
    slots: Vec<(u64, u32)>,
    mask: usize,
}

impl<const K: usize> RadiusGrid<K> {
    /// Builds the grid over `points` for queries of radius `radius` (metres). Non-finite
    /// coordinates are never returned by a query. Larger query radii work too, more slowly.
    pub fn new(points: &[[f64; K]], radius: f64) -> Self {
        // The cell is a hair larger than the radius so that rounding never hides a neighbour.
        Self::with_cell(points, radius * (1.0 + 1e-6))
    }

    /// Builds the grid with cells of side `cell` (metres), enlarged when the extent would
    /// need more than 2^21 cells per axis (tens of kilometres at centimetre cells).
    pub(crate) fn with_cell(points: &[[f64; K]], cell: f64) -> Self {
        assert!(K == 2 || K == 3, "RadiusGrid is for 2D or 3D points");
        assert!(
            points.len() < u32::MAX as usize,
            "RadiusGrid holds at most 2^32-1 points"
        );
        let finite = |p: &[f64; K]| p.iter().all(|v| v.is_finite());
        let mut origin = [f64::INFINITY; K];
        let mut top = [f64::NEG_INFINITY; K];
        for p in points.iter().filter(|p| finite(p)) {
            for k in 0..K {
                origin[k] = origin[k].min(p[k]);
                top[k] = top[k].max(p[k]);
            }
        }
        if origin[0] > top[0] {
            origin = [0.0; K];
            top = [0.0; K];
        }
        let span = (0..K).map(|k| top[k] - origin[k]).fold(0.0, f64::max);
        let min_cell = span / ((1u64 << KEY_BITS) - 8) as f64;
        let cell = if cell.is_finite() && cell > 0.0 {
            cell
        } else {
            1.0
        };
        let cell = cell.max(min_cell).max(f64::MIN_POSITIVE);
        // Three empty cells before the points on every axis, so that neighbour coordinates
        // (up to two cells away) stay non-negative and keep the keys' order.
        let origin = origin.map(|o| o - 3.0 * cell);
        let mut grid = RadiusGrid {
            origin,
            cell,
            inv_cell: 1.0 / cell,
            order: Vec::new(),
            points: Vec::new(),
            runs: Vec::new(),
            keys: Vec::new(),
            slots: Vec::new(),
            mask: 0,
        };
        let mut keyed: Vec<(u64, u32)> = points
            .iter()
            .enumerate()
            .filter(|(_, p)| finite(p))
            .map(|(i, p)| (key(&grid.coords(p)), i as u32))
            .collect();
        keyed.sort_unstable();
        grid.order = keyed.iter().map(|&(_, i)| i).collect();
        grid.points = grid.order.iter().map(|&i| points[i as usize]).collect();
        let mut start = 0usize;
        for run in keyed.chunk_by(|a, b| a.0 == b.0) {
            let end = start + run.len();
            grid.runs.push(CellRun {
                key: run[0].0,
                start: start as u32,
                end: end as u32,
            });
            start = end;
        }
        grid.keys = grid.runs.iter().map(|r| r.key).collect();
        let cap = (2 * grid.runs.len()).next_power_of_two().max(16);
        grid.slots = vec![(EMPTY, 0); cap];
        grid.mask = cap - 1;
        for (r, run) in grid.runs.iter().enumerate() {
            let k = run.key;
            let mut s = slot_of(k, grid.mask);
            while grid.slots[s].0 != EMPTY {
                s = (s + 1) & grid.mask;
            }
            grid.slots[s] = (k, r as u32);
        }
        grid
    }

    /// Number of points indexed (finite ones).
    pub fn len(&self) -> usize {
        self.order.len()
    }

    /// True when no point is indexed.
    pub fn is_empty(&self) -> bool {
        self.order.is_empty()
    }

    #[inline]
    fn coords(&self, p: &[f64; K]) -> [i64; K] {
        std::array::from_fn(|k| floor((p[k] - self.origin[k]) * self.inv_cell) as i64)
    }

    /// Index into `runs` of cell `c`, `None` when the cell holds no point.
    #[inline]
    pub(crate) fn run_at(&self, c: &[i64; K]) -> Option<usize> {
        if c.iter().any(|v| !(0..(1 << KEY_BITS) - 1).contains(v)) {
            return None;
        }
        let k = key(c);
        let mut s = slot_of(k, self.mask);
        loop {
            let (sk, r) = self.slots[s];
            if sk == k {
                return Some(r as usize);
            }
            if sk == EMPTY {
                return None;
            }
            s = (s + 1) & self.mask;
        }
    }
}

/// The packed key of cell coordinates (21 bits per axis, first axis most significant).
#[inline]
pub(crate) fn key<const K: usize>(c: &[i64; K]) -> u64 {
    c.iter().fold(0u64, |key, &v| {
        (key << KEY_BITS) | (v as u64 & ((1 << KEY_BITS) - 1))
    })
}

impl<const K: usize> RadiusGrid<K> {
    /// For every run, the other runs whose cells lie within `reach` cells on every axis, as a
    /// compressed list (`starts[r]..starts[r + 1]` into `list`). Found by a merge join over the
    /// sorted keys: for each offset of the leading axes the runs along the last axis are one
    /// contiguous key range, and its start only moves forward as the cells advance.
    pub(crate) fn neighbour_runs(&self, reach: i64) -> (Vec<u32>, Vec<u32>) {
        let mut offsets: Vec<[i64; K]> = Vec::new();
        let side = 2 * reach + 1;
        let lead = side.pow(K as u32 - 1);
        for o in 0..lead {
            let mut d = [0i64; K];
            let mut rest = o;
            for v in d.iter_mut().take(K - 1) {
                *v = rest % side - reach;
                rest /= side;
            }
            offsets.push(d);
        }
        // Packed keys add: key(c + d) = key(c) + key(d) while every coordinate stays in range,
        // which the three empty cells before the points guarantee for |d| ≤ 2.
        let delta = |d: &[i64; K]| {
            d.iter()
                .fold(0u64, |acc, &v| (acc << KEY_BITS).wrapping_add(v as u64))
        };
        // Only the runs after each run (in key order) are searched: lead offsets that are
        // lexicographically positive with the whole last-axis range, and the run's own column
        // above it; the pairs found are then mirrored. Each span also carries the key of its
        // lead offset alone and whether that offset is adjacent (at most one away on every
        // lead axis), so a pair's last-axis step, and whether the two cells are adjacent, come
        // from the two keys without unpacking them.
        let spans: Vec<(u64, u64, u64, bool)> = offsets
            .iter()
            .filter(|d| d[..K - 1].iter().find(|&&v| v != 0).is_none_or(|&v| v > 0))
            .map(|d| {
                let (mut lo, mut hi) = (*d, *d);
                let own = d[..K - 1].iter().all(|&v| v == 0);
                lo[K - 1] = if own { 1 } else { -reach };
                hi[K - 1] = reach;
                let lead_adjacent = d[..K - 1].iter().all(|v| v.abs() <= 1);
                (delta(&lo), delta(&hi), delta(d), lead_adjacent)
            })
            .collect();
        let n = self.runs.len();
        let mut cursor = vec![0usize; spans.len()];
        // Each list holds the adjacent cells first, so that a search that stops early
        // (counting neighbours up to min_pts) looks there first: the pairs of adjacent cells
        // and the others are kept apart, each in the order found.
        let mut near: Vec<(u32, u32)> = Vec::new();
        let mut far: Vec<(u32, u32)> = Vec::new();
        let keys = &self.keys;
        for (r, &key) in keys.iter().enumerate() {
            for (o, &(dlo, dhi, dlead, lead_adjacent)) in spans.iter().enumerate() {
                let (klo, khi) = (key.wrapping_add(dlo), key.wrapping_add(dhi));
                let c = &mut cursor[o];
                while *c < n && keys[*c] < klo {
                    *c += 1;
                }
                // the last-axis step of a cell in this span is its key minus the lead's
                let base = key.wrapping_add(dlead);
                let mut q = *c;
                while q < n && keys[q] <= khi {
                    let step = keys[q].wrapping_sub(base) as i64;
                    if lead_adjacent && step.abs() <= 1 {
                        near.push((r as u32, q as u32));
                    } else {
                        far.push((r as u32, q as u32));
                    }
                    q += 1;
                }
            }
        }
        let mut starts = vec![0u32; n + 1];
        for &(r, q) in near.iter().chain(&far) {
            starts[r as usize + 1] += 1;
            starts[q as usize + 1] += 1;
        }
        for r in 0..n {
            starts[r + 1] += starts[r];
        }
        let mut fill: Vec<u32> = starts[..n].to_vec();
        let mut list = vec![0u32; (near.len() + far.len()) * 2];
        for &(r, q) in near.iter().chain(&far) {
            list[fill[r as usize] as usize] = q;
            fill[r as usize] += 1;
            list[fill[q as usize] as usize] = r;
            fill[q as usize] += 1;
        }
        (starts, list)
    }
}

#[inline]
fn slot_of(key: u64, mask: usize) -> usize {
    (key.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 32) as usize & mask
}

/// Squared distance (units² of the input), summed over the axes in order (as the k-d tree does).
#[inline(always)]
pub fn dist_sq<const K: usize>(a: &[f64; K], b: &[f64; K]) -> f64 {
    let mut d = 0.0;
    for k in 0..K {
        d += (a[k] - b[k]) * (a[k] - b[k]);
    }
    d
}

impl<const K: usize> RadiusSearch<K> for RadiusGrid<K> {
    fn for_each_within(&self, query: &[f64; K], radius: f64, mut f: impl FnMut(usize, f64)) {
        if self.order.is_empty()
            || radius.is_nan()
            || radius < 0.0
            || query.iter().any(|v| !v.is_finite())
        {
            return;
        }
        let r_sq = radius * radius;
        let reach = ((radius * self.inv_cell).ceil() as i64).max(1);
        let c = self.coords(query);
        let mut visit = |cell: &[i64; K]| {
            if let Some(r) = self.run_at(cell) {
                let run = self.runs[r];
                for j in run.start as usize..run.end as usize {
                    let d = dist_sq(query, &self.points[j]);
                    if d <= r_sq {
                        f(self.order[j] as usize, d);
                    }
                }
            }
        };
        let mut cell = c;
        if K == 2 {
            for dx in -reach..=reach {
                for dy in -reach..=reach {
                    cell[0] = c[0] + dx;
                    cell[1] = c[1] + dy;
                    visit(&cell);
                }
            }
        } else {
            for dx in -reach..=reach {
                for dy in -reach..=reach {
                    for dz in -reach..=reach {
                        cell[0] = c[0] + dx;
                        cell[1] = c[1] + dy;
                        cell[2] = c[2] + dz;
                        visit(&cell);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn brute<const K: usize>(pts: &[[f64; K]], q: &[f64; K], r: f64) -> Vec<usize> {
        let mut out: Vec<usize> = (0..pts.len())
            .filter(|&i| {
                let mut d = 0.0;
                for k in 0..K {
                    d += (q[k] - pts[i][k]) * (q[k] - pts[i][k]);
                }
                d <= r * r
            })
            .collect();
        out.sort_unstable();
        out
    }

    fn found<const K: usize>(g: &impl RadiusSearch<K>, q: &[f64; K], r: f64) -> Vec<usize> {
        let mut out = Vec::new();
        g.for_each_within(q, r, |i, _| out.push(i));
        out.sort_unstable();
        out
    }

    #[test]
    fn grid_and_tree_return_the_brute_force_sets_in_3d() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        // Clustered points with many exact duplicates and points exactly on cell borders.
        let mut pts: Vec<[f64; 3]> = (0..3000)
            .map(|_| {
                [
                    rng.gen_range(0.0..0.3),
                    rng.gen_range(0.0..0.3),
                    rng.gen_range(0.0..0.3),
                ]
            })
            .collect();
        for i in 0..300 {
            pts.push(pts[i]);
            pts.push([0.015 * (i % 20) as f64, 0.015 * (i / 20) as f64, 0.03]);
        }
        pts.push([f64::NAN, 0.0, 0.0]);
        let r = 0.015;
        let grid = RadiusGrid::new(&pts, r);
        let finite: Vec<[f64; 3]> = pts.iter().copied().filter(|p| p[0].is_finite()).collect();
        let tree = KdIndex::new(&finite);
        assert_eq!(grid.len(), pts.len() - 1);
        for q in pts.iter().take(3600).step_by(7) {
            let want = brute(&pts, q, r);
            assert_eq!(found(&grid, q, r), want);
            assert_eq!(found(&tree, q, r), brute(&finite, q, r));
            // a larger radius than the cell, and a query outside the points' extent
            assert_eq!(found(&grid, q, 2.5 * r), brute(&pts, q, 2.5 * r));
        }
        let outside = [-0.02, 0.1, 0.1];
        assert_eq!(found(&grid, &outside, 0.05), brute(&pts, &outside, 0.05));
        assert!(found(&grid, &[f64::NAN, 0.0, 0.0], 1.0).is_empty());
    }

    /// The cell coordinates of a run's key.
    fn cell_of<const K: usize>(key: u64) -> [i64; K] {
        std::array::from_fn(|k| {
            ((key >> (KEY_BITS as usize * (K - 1 - k))) & ((1 << KEY_BITS) - 1)) as i64
        })
    }

    /// Every run's list holds exactly the other runs within `reach` cells on every axis, the
    /// adjacent ones (at most one away) first.
    fn check_neighbour_runs<const K: usize>(grid: &RadiusGrid<K>, reach: i64) {
        let (starts, list) = grid.neighbour_runs(reach);
        let n = grid.runs.len();
        assert_eq!(starts.len(), n + 1);
        let cells: Vec<[i64; K]> = grid.keys.iter().map(|&k| cell_of::<K>(k)).collect();
        let far = |a: &[i64; K], b: &[i64; K]| (0..K).map(|k| (a[k] - b[k]).abs()).max().unwrap();
        for r in 0..n {
            let got = &list[starts[r] as usize..starts[r + 1] as usize];
            let mut want: Vec<u32> = (0..n as u32)
                .filter(|&q| q as usize != r && far(&cells[r], &cells[q as usize]) <= reach)
                .collect();
            let mut sorted = got.to_vec();
            sorted.sort_unstable();
            want.sort_unstable();
            assert_eq!(sorted, want, "run {r}: the runs within reach");
            let near: Vec<bool> = got
                .iter()
                .map(|&q| far(&cells[r], &cells[q as usize]) <= 1)
                .collect();
            assert!(
                near.windows(2).all(|w| w[0] || !w[1]),
                "run {r}: adjacent runs first"
            );
        }
    }

    #[test]
    fn neighbour_runs_list_the_runs_within_reach_adjacent_first() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let pts3: Vec<[f64; 3]> = (0..1500)
            .map(|_| {
                [
                    rng.gen_range(0.0..0.12),
                    rng.gen_range(0.0..0.12),
                    rng.gen_range(0.0..0.12),
                ]
            })
            .collect();
        let grid3 = RadiusGrid::with_cell(&pts3, 0.01);
        check_neighbour_runs(&grid3, 2);
        check_neighbour_runs(&grid3, 1);
        let pts2: Vec<[f64; 2]> = pts3.iter().map(|p| [p[0], p[1]]).collect();
        check_neighbour_runs(&RadiusGrid::with_cell(&pts2, 0.004), 2);
    }

    #[test]
    fn grid_works_in_2d_far_from_the_origin_and_when_empty() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        let pts: Vec<[f64; 2]> = (0..2000)
            .map(|_| {
                [
                    500_000.0 + rng.gen_range(0.0..20.0),
                    5_000_000.0 + rng.gen_range(0.0..4.0),
                ]
            })
            .collect();
        let grid = RadiusGrid::new(&pts, 0.3);
        for q in pts.iter().step_by(13) {
            assert_eq!(found(&grid, q, 0.3), brute(&pts, q, 0.3));
        }
        let empty = RadiusGrid::<2>::new(&[], 0.3);
        assert!(empty.is_empty());
        assert!(found(&empty, &[0.0, 0.0], 1.0).is_empty());
        // a huge extent for a tiny radius: the cell grows, answers stay exact
        let wide = vec![[0.0, 0.0], [1.0e6, 0.0], [1.0e6 + 0.001, 0.0]];
        let g = RadiusGrid::new(&wide, 0.01);
        assert_eq!(found(&g, &[1.0e6, 0.0], 0.01), vec![1, 2]);
    }
}

//! Arc length along the robot's path and signed lateral offset of map points: the frame in
//! which the tree finder ([`super::trees`]) and the arc chain ([`super::arc_chain`]) work.

use super::Pose2;
use std::sync::OnceLock;

/// Arc length and signed lateral offset (left positive) of points relative to a path.
pub(super) struct PathFrame {
    pos: Vec<[f64; 2]>,
    /// (sin, cos) of the heading at each position, computed once.
    heading_sc: Vec<(f64, f64)>,
    s: Vec<f64>,
    index: PathGrid,
    near: NearGrid,
}

impl PathFrame {
    /// The frame of `path`, with the direction of motion as heading at every position
    /// ([`super::direction::motion_headings`]); a path of one position gets `fallback`.
    pub(super) fn new(path: &[Pose2], fallback: f64) -> Self {
        let (mut pos, mut s, _) = super::direction::thin_path(path);
        if pos.is_empty() {
            pos.push([0.0, 0.0]);
            s.push(0.0);
        }
        let heading_sc = super::direction::motion_headings(&pos, &s, fallback)
            .iter()
            .map(|h| h.sin_cos())
            .collect();
        let index = PathGrid::new(&pos);
        let near = NearGrid::new(&index);
        PathFrame {
            pos,
            heading_sc,
            s,
            index,
            near,
        }
    }

    /// (arc length, lateral offset), metres.
    pub(super) fn project(&self, p: [f64; 2]) -> (f64, f64) {
        let k = self.near.nearest(&self.index, &self.pos, p);
        let (sn, cs) = self.heading_sc[k];
        let (dx, dy) = (p[0] - self.pos[k][0], p[1] - self.pos[k][1]);
        (self.s[k] + cs * dx + sn * dy, cs * dy - sn * dx)
    }
}

/// Cell size of [`PathGrid`], metres.
const GRID_CELL_M: f64 = 0.5;

/// The nearest position of a path, exactly, from a grid of the positions' cells searched in
/// rings around the query's cell (clamped to the grid): the path's positions are few and close
/// together, so this is several times cheaper than a kd-tree query. Of equally near positions
/// the first is taken.
struct PathGrid {
    origin: [f64; 2],
    dims: [usize; 2],
    /// Per cell (row-major, x fastest), the range of `members` it holds.
    start: Vec<usize>,
    /// Position indices, grouped by cell.
    members: Vec<usize>,
}

impl PathGrid {
    fn new(pos: &[[f64; 2]]) -> Self {
        let lo = [0, 1].map(|d| pos.iter().map(|p| p[d]).fold(f64::INFINITY, f64::min));
        let hi = [0, 1].map(|d| pos.iter().map(|p| p[d]).fold(f64::NEG_INFINITY, f64::max));
        let dims = [0, 1].map(|d| (((hi[d] - lo[d]) / GRID_CELL_M).floor() as usize) + 1);
        let mut grid = PathGrid {
            origin: lo,
            dims,
            start: vec![0; dims[0] * dims[1] + 1],
            members: vec![0; pos.len()],
        };
        let cells: Vec<usize> = pos.iter().map(|p| grid.cell_of(*p)).collect();
        for &c in &cells {
            grid.start[c + 1] += 1;
        }
        for c in 0..dims[0] * dims[1] {
            grid.start[c + 1] += grid.start[c];
        }
        let mut fill = grid.start.clone();
        for (i, &c) in cells.iter().enumerate() {
            grid.members[fill[c]] = i;
            fill[c] += 1;
        }
        grid
    }

    /// The cell (column, row) holding `p`, clamped to the grid.
    fn cell_xy(&self, p: [f64; 2]) -> [usize; 2] {
        [0, 1].map(|d| {
            let k = ((p[d] - self.origin[d]) / GRID_CELL_M).floor();
            if k <= 0.0 {
                0
            } else {
                (k as usize).min(self.dims[d] - 1)
            }
        })
    }

    fn cell_of(&self, p: [f64; 2]) -> usize {
        let [i, j] = self.cell_xy(p);
        j * self.dims[0] + i
    }

    /// Calls `f` with the index of every position whose cell meets the box `lo`–`hi` (and
    /// some more: the cells are widened by one for rounding).
    fn for_each_in_box(&self, lo: [f64; 2], hi: [f64; 2], mut f: impl FnMut(usize)) {
        let [i0, j0] = self.cell_xy(lo).map(|v| v.saturating_sub(1));
        let [i1, j1] = self.cell_xy(hi);
        let (i1, j1) = (
            (i1 + 1).min(self.dims[0] - 1),
            (j1 + 1).min(self.dims[1] - 1),
        );
        for j in j0..=j1 {
            let row = j * self.dims[0];
            for &k in &self.members[self.start[row + i0]..self.start[row + i1 + 1]] {
                f(k);
            }
        }
    }

    /// Index of the position of `pos` (the positions the grid was built from) nearest to `p`.
    /// The query's projection onto the grid's box lies in the clamped cell, and a point of the
    /// box in ring `r` around that cell is at least `(r − 1)` cells from it, so from `p` too:
    /// the search stops once the best distance is below that.
    fn nearest(&self, pos: &[[f64; 2]], p: [f64; 2]) -> usize {
        let [ci, cj] = self.cell_xy(p);
        let [nx, ny] = self.dims;
        let mut best = (f64::INFINITY, 0usize);
        let visit = |i: usize, j: usize, best: &mut (f64, usize)| {
            let c = j * nx + i;
            for &k in &self.members[self.start[c]..self.start[c + 1]] {
                let d = (pos[k][0] - p[0]).powi(2) + (pos[k][1] - p[1]).powi(2);
                if d < best.0 || (d == best.0 && k < best.1) {
                    *best = (d, k);
                }
            }
        };
        let max_r = nx.max(ny);
        for r in 0..=max_r {
            if r >= 2 {
                let bound = (r - 1) as f64 * GRID_CELL_M;
                if best.0 < bound * bound {
                    break;
                }
            }
            let (i0, i1) = (ci as isize - r as isize, ci + r);
            let (j0, j1) = (cj as isize - r as isize, cj + r);
            for j in j0.max(0) as usize..=j1.min(ny - 1) {
                let edge_row = j as isize == j0 || j == j1;
                if edge_row {
                    for i in i0.max(0) as usize..=i1.min(nx - 1) {
                        visit(i, j, &mut best);
                    }
                } else {
                    if i0 >= 0 {
                        visit(i0 as usize, j, &mut best);
                    }
                    if i1 < nx {
                        visit(i1, j, &mut best);
                    }
                }
            }
        }
        best.1
    }
}

/// Cell size of [`NearGrid`], metres.
const NEAR_CELL_M: f64 = 0.25;
/// How far [`NearGrid`] reaches beyond the path's bounding box, metres (the tree finder looks
/// at most `lidar2d.trees.max_lateral_m`, 5 m by default, to the side, plus a crown radius).
const NEAR_MARGIN_M: f64 = 7.0;
/// Relative and absolute slack of [`NearGrid`]'s distance bounds (squared metres): they are
/// loosened by far more than the rounding of the distances they bound, so that no position
/// that could be nearest is ever left out.
const BOUND_SLACK: f64 = 1e-9;

/// The nearest position of a path, exactly as [`PathGrid::nearest`] finds it (the same
/// position, ties included), from a second grid of small cells around the path, each holding
/// the few positions that can be nearest to some point of the cell, sorted by a lower bound of
/// their distance from it: a query reads its cell's list until the bound exceeds the best
/// distance found, usually after a few positions (a ring search around a point a few metres off
/// the path visits a hundred cells). A cell's list is made the first time a query falls in it
/// (a point away from the path costs one ring search then), so only the cells the tree finder
/// looks at are made. Queries outside the grid use the ring search.
struct NearGrid {
    origin: [f64; 2],
    dims: [usize; 2],
    /// Per cell (row-major, x fastest): its candidates, by ascending lower bound.
    lists: Vec<OnceLock<Vec<Candidate>>>,
}

/// A position that can be nearest to some point of a [`NearGrid`] cell.
struct Candidate {
    /// Lower bound of its squared distance from any point of the cell, m².
    bound: f64,
    /// The position, metres.
    pos: [f64; 2],
    /// Its index in the path.
    k: u32,
}

impl NearGrid {
    fn new(path: &PathGrid) -> Self {
        let origin = path.origin.map(|o| o - NEAR_MARGIN_M);
        let span = [0, 1].map(|d| path.dims[d] as f64 * GRID_CELL_M + 2.0 * NEAR_MARGIN_M);
        let dims = span.map(|w| (w / NEAR_CELL_M).ceil() as usize);
        let n = dims[0].saturating_mul(dims[1]);
        NearGrid {
            origin,
            dims,
            lists: (0..n).map(|_| OnceLock::new()).collect(),
        }
    }

    /// The cell (column, row) holding `p`, `None` outside the grid.
    fn cell_xy(&self, p: [f64; 2]) -> Option<[usize; 2]> {
        let i = (p[0] - self.origin[0]) / NEAR_CELL_M;
        let j = (p[1] - self.origin[1]) / NEAR_CELL_M;
        // The negated comparisons also send NaN to the ring search; on the grid both are
        // ≥ 0, where truncating is flooring.
        if !(i >= 0.0 && j >= 0.0 && i < self.dims[0] as f64 && j < self.dims[1] as f64) {
            return None;
        }
        Some([i as usize, j as usize])
    }

    /// Index of the position of `pos` nearest to `p` ([`PathGrid::nearest`]'s answer).
    fn nearest(&self, path: &PathGrid, pos: &[[f64; 2]], p: [f64; 2]) -> usize {
        let Some([i, j]) = self.cell_xy(p) else {
            return path.nearest(pos, p);
        };
        let list =
            self.lists[j * self.dims[0] + i].get_or_init(|| self.candidates(i, j, path, pos));
        let mut best = (f64::INFINITY, 0usize);
        for c in list.iter() {
            if c.bound > best.0 {
                break;
            }
            let k = c.k as usize;
            let d = (c.pos[0] - p[0]).powi(2) + (c.pos[1] - p[1]).powi(2);
            if d < best.0 || (d == best.0 && k < best.1) {
                best = (d, k);
            }
        }
        best.1
    }

    /// The positions that can be nearest to some point of cell (i, j): every point of the
    /// cell is within `u` of the position nearest to its centre, so a position whose distance
    /// from the cell exceeds `u` is farther from every point of it than that one.
    fn candidates(&self, i: usize, j: usize, path: &PathGrid, pos: &[[f64; 2]]) -> Vec<Candidate> {
        // The cell, widened a little: a query's cell comes from a rounded division.
        let pad = 1e-6;
        let lo = [
            self.origin[0] + i as f64 * NEAR_CELL_M - pad,
            self.origin[1] + j as f64 * NEAR_CELL_M - pad,
        ];
        let hi = [
            lo[0] + NEAR_CELL_M + 2.0 * pad,
            lo[1] + NEAR_CELL_M + 2.0 * pad,
        ];
        let centre = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
        let k0 = path.nearest(pos, centre);
        let far = |d: usize| (pos[k0][d] - lo[d]).abs().max((pos[k0][d] - hi[d]).abs());
        let u = (far(0).powi(2) + far(1).powi(2)) * (1.0 + BOUND_SLACK) + BOUND_SLACK;
        let reach = u.sqrt();
        let mut out: Vec<Candidate> = Vec::with_capacity(32);
        path.for_each_in_box(
            [lo[0] - reach, lo[1] - reach],
            [hi[0] + reach, hi[1] + reach],
            |k| {
                let gap = |d: usize| (lo[d] - pos[k][d]).max(pos[k][d] - hi[d]).max(0.0);
                let m = gap(0).powi(2) + gap(1).powi(2);
                if m <= u {
                    out.push(Candidate {
                        bound: m * (1.0 - BOUND_SLACK) - BOUND_SLACK,
                        pos: pos[k],
                        k: k as u32,
                    });
                }
            },
        );
        out.sort_unstable_by(|a, b| a.bound.total_cmp(&b.bound).then(a.k.cmp(&b.k)));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_finds_the_same_nearest_position_as_a_full_search() {
        // A wavy path with a turn back (two alleys 4 m apart), queries near and far.
        let mut pos = Vec::new();
        for k in 0..300 {
            let t = f64::from(k) * 0.1;
            pos.push([t, 0.3 * (t * 0.7).sin()]);
            pos.push([30.0 - t, 4.0 + 0.2 * (t * 1.3).cos()]);
        }
        let grid = PathGrid::new(&pos);
        let near = NearGrid::new(&grid);
        let mut checked = 0;
        for a in 0..120 {
            for b in 0..60 {
                let q = [-20.0 + f64::from(a) * 0.61, -25.0 + f64::from(b) * 0.93];
                let full = (0..pos.len())
                    .min_by(|&i, &j| {
                        let di = (pos[i][0] - q[0]).powi(2) + (pos[i][1] - q[1]).powi(2);
                        let dj = (pos[j][0] - q[0]).powi(2) + (pos[j][1] - q[1]).powi(2);
                        di.total_cmp(&dj)
                    })
                    .unwrap();
                assert_eq!(grid.nearest(&pos, q), full, "query {q:?}");
                assert_eq!(near.nearest(&grid, &pos, q), full, "near grid, query {q:?}");
                checked += 1;
            }
        }
        assert_eq!(checked, 7200);
        // Ties: a query on the perpendicular bisector of two positions gets the first of them,
        // from the near grid as from the ring search; queries on cell edges too.
        let two = [[1.0, 0.0], [1.5, 0.0]];
        let g2 = PathGrid::new(&two);
        let n2 = NearGrid::new(&g2);
        for q in [[1.25, 3.0], [1.25, -2.0], [1.25, 0.0]] {
            assert_eq!(g2.nearest(&two, q), 0);
            assert_eq!(n2.nearest(&g2, &two, q), 0);
        }
        for a in 0..40 {
            for b in 0..40 {
                let q = [
                    pos[0][0] - NEAR_MARGIN_M + f64::from(a) * NEAR_CELL_M,
                    pos[0][1] - 2.0 + f64::from(b) * NEAR_CELL_M,
                ];
                assert_eq!(
                    near.nearest(&grid, &pos, q),
                    grid.nearest(&pos, q),
                    "edge {q:?}"
                );
            }
        }
        // One position: every query gets it.
        let one = [[2.0, -1.0]];
        assert_eq!(PathGrid::new(&one).nearest(&one, [50.0, 50.0]), 0);
    }
}

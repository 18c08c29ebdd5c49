//! Arc length along the robot's path and signed lateral offset of map points: the frame in
//! which the tree finder ([`super::trees`]) and the arc chain ([`super::arc_chain`]) work.

use super::Pose2;

/// Arc length and signed lateral offset (left positive) of points relative to a path.
pub(super) struct PathFrame {
    pos: Vec<[f64; 2]>,
    /// (sin, cos) of the heading at each position, computed once.
    heading_sc: Vec<(f64, f64)>,
    s: Vec<f64>,
    index: PathGrid,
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
        PathFrame {
            pos,
            heading_sc,
            s,
            index,
        }
    }

    /// (arc length, lateral offset), metres.
    pub(super) fn project(&self, p: [f64; 2]) -> (f64, f64) {
        let k = self.index.nearest(&self.pos, p);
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
                checked += 1;
            }
        }
        assert_eq!(checked, 7200);
        // One position: every query gets it.
        let one = [[2.0, -1.0]];
        assert_eq!(PathGrid::new(&one).nearest(&one, [50.0, 50.0]), 0);
    }
}

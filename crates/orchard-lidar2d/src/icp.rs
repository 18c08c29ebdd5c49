//! The paper's closed-form 2D-ICP (their §2.3, Eqs. 6–7), with nearest-neighbour
//! correspondences.
//!
//! Each iteration pairs every source point (moved by the current estimate) with its nearest
//! target point ([`Target`]), drops pairs farther than [`IcpParams::gate_m`], keeps the closest
//! [`IcpParams::trim_fraction`] of the rest (trimmed ICP), and solves the best rigid motion of
//! the pairs in closed form: with both sets centred on their means `C_t`, `C_s`,
//!
//! ```text
//! θ = atan2( Σ (x_s·y_t − y_s·x_t),  Σ (x_s·x_t + y_s·y_t) )      (Eq. 6, centred sums)
//! T = C_t − R(θ)·C_s                                               (Eq. 7)
//! ```
//!
//! The increment is composed onto the estimate; iterations stop when the increment is below
//! [`IcpParams::tolerance_m`] and [`IcpParams::tolerance_rad`] (converged) or after
//! [`IcpParams::max_iterations`]. Too few pairs is reported as a failure, never a NaN pose.
//!
//! One addition to the paper: with [`IcpParams::point_to_line`] (default) the target of a pair
//! is not the nearest map point itself but the foot of the perpendicular from the source point
//! to the local line through that point's neighbours (where they are line-like). The motion is
//! still solved by Eqs. 6–7; only the correspondences change. Nearest-point pairs pull a scan
//! along a crown's outline wherever it sees a part of the crown the map does not hold yet (trees
//! entering the view, back faces of trees passed), which biases every scan forward by a few
//! millimetres and drifts the map by decimetres over a row; projected pairs leave sliding along
//! the outline free. Together with the odometry calibration of [`super::register`] it about
//! halves the end drift of a long row, and the solve converges in fewer iterations, so it is on
//! by default; `point_to_line = false` is the paper's nearest-point ICP.
//!
//! Speed (our additions; the pairs are exactly the kd-tree's, so the poses are bit for bit those
//! of a plain nearest-neighbour search at every iteration):
//! - the target is indexed by a dense grid ([`GridIndex`]) where its box allows, else by the
//!   kd-tree; the grid also answers the k-nearest queries of the line normals;
//! - a search also returns a *clearance*: every other target point is at least that far from the
//!   query. When a source point has moved by `m` since its last search and its distance to the
//!   point found then, plus `m`, is still below the clearance, no other point can have become
//!   nearer, and the search is skipped. Once ICP converges the estimate moves by millimetres per
//!   iteration while map points are centimetres apart, so most searches of the later iterations
//!   are skipped, which about halves the registration time per scan (BENCHMARKS.md).

use super::Pose2;
use orchard_core::{Error, Result};
use orchard_spatial::index::KdIndex;
use serde::{Deserialize, Serialize};

/// ICP parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IcpParams {
    /// Most iterations per alignment.
    pub max_iterations: usize,
    /// Converged when the translation increment is below this, metres.
    pub tolerance_m: f64,
    /// Converged when the rotation increment is below this, radians.
    pub tolerance_rad: f64,
    /// Pairs farther apart than this are outliers, metres.
    pub gate_m: f64,
    /// Fraction of the gated pairs kept (the closest ones), 0–1.
    pub trim_fraction: f64,
    /// Fewer pairs than this: the alignment fails.
    pub min_pairs: usize,
    /// Pair a source point with its projection onto the local line through the target's nearest
    /// points (where the target is locally line-like) instead of the nearest point itself.
    pub point_to_line: bool,
}

impl Default for IcpParams {
    fn default() -> Self {
        IcpParams {
            max_iterations: 30,
            tolerance_m: 5e-4,
            tolerance_rad: 5e-5,
            gate_m: 0.3,
            trim_fraction: 0.9,
            min_pairs: 20,
            point_to_line: true,
        }
    }
}

impl IcpParams {
    /// Checks the parameters.
    pub fn check(&self) -> Result<()> {
        if self.max_iterations == 0 {
            return Err(Error::param(
                "lidar2d.icp.max_iterations",
                "must be at least 1",
            ));
        }
        super::positive("lidar2d.icp.tolerance_m", self.tolerance_m)?;
        super::positive("lidar2d.icp.tolerance_rad", self.tolerance_rad)?;
        super::positive("lidar2d.icp.gate_m", self.gate_m)?;
        if !(self.trim_fraction > 0.0 && self.trim_fraction <= 1.0) {
            return Err(Error::param(
                "lidar2d.icp.trim_fraction",
                "must be in (0, 1]",
            ));
        }
        if self.min_pairs < 3 {
            return Err(Error::param("lidar2d.icp.min_pairs", "must be at least 3"));
        }
        Ok(())
    }
}

/// The outcome of one alignment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IcpResult {
    /// The pose that maps source points onto the target.
    pub pose: Pose2,
    /// Iterations run.
    pub iterations: usize,
    /// The increments fell below the tolerances.
    pub converged: bool,
    /// Pairs used in the last iteration.
    pub pairs: usize,
    /// Root mean square distance of the used pairs, metres.
    pub rms_m: f64,
    /// Root mean square distance of the used pairs' source points from their target lines
    /// (the target point where it has no normal, or without point-to-line), metres.
    pub line_rms_m: f64,
}

/// The closed-form rigid motion (Eqs. 6–7) that best maps `src[i]` onto `dst[i]`; `None` when
/// there are fewer than two pairs or the sums are degenerate.
pub fn solve_pairs(src: &[[f64; 2]], dst: &[[f64; 2]]) -> Option<Pose2> {
    let n = src.len().min(dst.len());
    if n < 2 {
        return None;
    }
    let nf = n as f64;
    let (mut cs, mut ct) = ([0.0; 2], [0.0; 2]);
    for i in 0..n {
        cs[0] += src[i][0];
        cs[1] += src[i][1];
        ct[0] += dst[i][0];
        ct[1] += dst[i][1];
    }
    cs = [cs[0] / nf, cs[1] / nf];
    ct = [ct[0] / nf, ct[1] / nf];
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..n {
        let (xs, ys) = (src[i][0] - cs[0], src[i][1] - cs[1]);
        let (xt, yt) = (dst[i][0] - ct[0], dst[i][1] - ct[1]);
        num += xs * yt - ys * xt;
        den += xs * xt + ys * yt;
    }
    if !(num.is_finite() && den.is_finite()) || (num == 0.0 && den == 0.0) {
        return None;
    }
    let theta = num.atan2(den);
    let (s, c) = theta.sin_cos();
    let tx = ct[0] - (c * cs[0] - s * cs[1]);
    let ty = ct[1] - (s * cs[0] + c * cs[1]);
    Some(Pose2::new(tx, ty, theta))
}

/// Neighbours a map point's line normal is fitted to (itself included).
pub const NORMAL_NEIGHBOURS: usize = 6;

/// The unit normal of the local line through the points `nn` (indices into `points`), or
/// `[0, 0]` where they are not line-like (smaller/larger spread ratio above 0.3) or fewer than 3.
pub fn line_normal(points: &[[f64; 2]], nn: &[(usize, f64)]) -> [f64; 2] {
    if nn.len() < 3 {
        return [0.0, 0.0];
    }
    let n = nn.len() as f64;
    let (mut mx, mut my) = (0.0, 0.0);
    for (j, _) in nn {
        mx += points[*j][0];
        my += points[*j][1];
    }
    mx /= n;
    my /= n;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for (j, _) in nn {
        let (dx, dy) = (points[*j][0] - mx, points[*j][1] - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    let tr = sxx + syy;
    let det = sxx * syy - sxy * sxy;
    let disc = (tr * tr / 4.0 - det).max(0.0).sqrt();
    let (l1, l2) = (tr / 2.0 + disc, tr / 2.0 - disc);
    if l1.is_nan() || l1 <= 0.0 || l2 / l1 > 0.3 {
        return [0.0, 0.0];
    }
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    [-theta.sin(), theta.cos()]
}

/// How a [`Target`] answers nearest-point queries.
enum Search {
    /// The dense grid (the usual case: a local map a few tens of metres across).
    Grid(GridIndex),
    /// The kd-tree, for a target whose box is too large for a grid, or on request.
    Tree(KdIndex<2>),
}

/// What ICP aligns to: the target points, the index over them (a [`GridIndex`] when the box
/// allows one, else the kd-tree; both give the same pairs) and the line normals of the points,
/// each computed the first time a pair uses it (a scan touches a few hundred of a local map's
/// thousands of points).
pub struct Target {
    points: Vec<[f64; 2]>,
    search: Search,
    normals: Vec<Option<[f64; 2]>>,
}

impl Target {
    /// A target over `points`, indexed by a grid of `cell`-metre cells, or by the kd-tree when
    /// the points' box is too large for a grid (see [`GridIndex::new`]).
    pub fn new(points: Vec<[f64; 2]>, cell: f64) -> Self {
        let search = match GridIndex::new(&points, cell) {
            Some(g) => Search::Grid(g),
            None => Search::Tree(KdIndex::new(&points)),
        };
        Target::with_search(points, search)
    }

    /// A target indexed by the kd-tree alone (the paper's correspondences; a reference for the
    /// grid).
    pub fn with_kd_tree(points: Vec<[f64; 2]>) -> Self {
        let search = Search::Tree(KdIndex::new(&points));
        Target::with_search(points, search)
    }

    /// Makes this the target over `points` (as [`Target::new`]), reusing the grid's buffers.
    pub fn rebuild(&mut self, points: Vec<[f64; 2]>, cell: f64) {
        let old = std::mem::replace(&mut self.search, Search::Tree(KdIndex::new(&[])));
        let grid = match old {
            Search::Grid(g) => GridIndex::new_reusing(&points, cell, g),
            Search::Tree(_) => GridIndex::new(&points, cell),
        };
        self.search = match grid {
            Some(g) => Search::Grid(g),
            None => Search::Tree(KdIndex::new(&points)),
        };
        self.normals.clear();
        self.normals.resize(points.len(), None);
        self.points = points;
    }

    fn with_search(points: Vec<[f64; 2]>, search: Search) -> Self {
        let normals = vec![None; points.len()];
        Target {
            points,
            search,
            normals,
        }
    }

    /// The target points, metres.
    pub fn points(&self) -> &[[f64; 2]] {
        &self.points
    }

    /// Number of target points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True for an empty target.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// True when the grid answers the queries (false: the kd-tree).
    pub fn uses_grid(&self) -> bool {
        matches!(self.search, Search::Grid(_))
    }

    /// The nearest point to `q` within `max_d` metres (index, squared distance) and a clearance
    /// as [`GridIndex::nearest_with_clearance`] (0 from the kd-tree: no reuse).
    fn nearest_with_clearance(&self, q: &[f64; 2], max_d: f64) -> (Option<(usize, f64)>, f64) {
        match &self.search {
            Search::Grid(g) => g.nearest_with_clearance(q, max_d),
            Search::Tree(t) => (t.nearest(q).filter(|&(_, d2)| d2 <= max_d * max_d), 0.0),
        }
    }

    /// The nearest point to `q` within `max_d` metres: index and squared distance.
    pub fn nearest_within(&self, q: &[f64; 2], max_d: f64) -> Option<(usize, f64)> {
        self.nearest_with_clearance(q, max_d).0
    }

    /// The `k` points nearest to `q` (index, squared distance), nearest first.
    pub fn nearest_n(&self, q: &[f64; 2], k: usize) -> Vec<(usize, f64)> {
        match &self.search {
            Search::Grid(g) => g.nearest_n(q, k),
            Search::Tree(t) => t.nearest_n(q, k),
        }
    }

    /// The unit normal of the local line through target point `j` and its neighbours
    /// ([`line_normal`] of its [`NORMAL_NEIGHBOURS`] nearest), `[0, 0]` where not line-like;
    /// computed on first use.
    pub fn normal(&mut self, j: usize) -> [f64; 2] {
        if let Some(n) = self.normals[j] {
            return n;
        }
        let nn = self.nearest_n(&self.points[j], NORMAL_NEIGHBOURS);
        let n = line_normal(&self.points, &nn);
        self.normals[j] = Some(n);
        n
    }
}

/// A dense grid over a target's bounding box (cells of `cell` metres, points listed per cell),
/// for exact nearest-point queries within a gate: the cells are searched in rings around the
/// query's cell until no unsearched cell can hold a closer point. ICP's pairs are mostly a few
/// centimetres long, so a query reads a handful of cells; this is several times faster than the
/// kd-tree for the many queries of one alignment (our addition, for speed).
#[derive(Debug, Clone)]
pub struct GridIndex {
    origin: [f64; 2],
    cell: f64,
    nx: usize,
    ny: usize,
    start: Vec<u32>,
    /// Point indices, cell by cell (cell `c` holds `items[start[c]..start[c + 1]]`).
    items: Vec<u32>,
    /// The points in the same order as `items`, so a cell's points are read contiguously.
    cell_pts: Vec<[f64; 2]>,
    /// Per block of [`RING_BLOCK`]² cells: the Chebyshev distance in blocks (capped at 255) to
    /// the nearest non-empty block, so a query skips rings that must be empty
    /// ([`GridIndex::empty_rings`]) and a point far from the target costs one read.
    ring: Vec<u8>,
    /// Blocks per grid row.
    bx: usize,
}

impl GridIndex {
    /// Most cells of a grid; a larger bounding box gets no grid (`None`).
    pub const MAX_CELLS: usize = 1 << 22;

    /// A grid of `cell`-metre cells over `points`; `None` for no points, a non-positive cell or a
    /// box of more than [`GridIndex::MAX_CELLS`] cells.
    pub fn new(points: &[[f64; 2]], cell: f64) -> Option<Self> {
        Self::build(points, cell, None)
    }

    /// As [`GridIndex::new`], reusing the buffers of `spare` (a grid no longer needed): a local
    /// map is re-indexed at every keyframe, and fresh megabyte-sized buffers cost page faults.
    pub fn new_reusing(points: &[[f64; 2]], cell: f64, spare: GridIndex) -> Option<Self> {
        Self::build(points, cell, Some(spare))
    }

    fn build(points: &[[f64; 2]], cell: f64, spare: Option<GridIndex>) -> Option<Self> {
        if points.is_empty()
            || !(cell.is_finite() && cell > 0.0)
            || points.len() >= u32::MAX as usize
        {
            return None;
        }
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in points {
            for d in 0..2 {
                lo[d] = lo[d].min(p[d]);
                hi[d] = hi[d].max(p[d]);
            }
        }
        if !(lo[0].is_finite() && lo[1].is_finite() && hi[0].is_finite() && hi[1].is_finite()) {
            return None;
        }
        let nx = ((hi[0] - lo[0]) / cell).floor() as usize + 1;
        let ny = ((hi[1] - lo[1]) / cell).floor() as usize + 1;
        if nx.saturating_mul(ny) > Self::MAX_CELLS {
            return None;
        }
        let cell_of = |p: &[f64; 2]| {
            let i = (((p[0] - lo[0]) / cell) as usize).min(nx - 1);
            let j = (((p[1] - lo[1]) / cell) as usize).min(ny - 1);
            j * nx + i
        };
        let (mut start, mut items, mut cell_pts, mut ring) = match spare {
            Some(g) => (g.start, g.items, g.cell_pts, g.ring),
            None => Default::default(),
        };
        // Counts per cell, then their running sum (start[c]: the end of cell c), then the points
        // placed from the back, so start[c] ends as the first of cell c and a cell's points stay
        // in index order.
        start.clear();
        start.resize(nx * ny + 1, 0);
        for p in points {
            start[cell_of(p)] += 1;
        }
        let mut acc = 0u32;
        for c in start.iter_mut().take(nx * ny) {
            acc += *c;
            *c = acc;
        }
        start[nx * ny] = acc;
        items.clear();
        items.resize(points.len(), 0);
        for (k, p) in points.iter().enumerate().rev() {
            let c = cell_of(p);
            start[c] -= 1;
            items[start[c] as usize] = k as u32;
        }
        cell_pts.clear();
        cell_pts.extend(items.iter().map(|&k| points[k as usize]));
        // The ring transform runs over blocks of RING_BLOCK × RING_BLOCK cells (a sixteenth of
        // the work of a per-cell one): a two-pass chamfer transform, exact for the Chebyshev
        // distance in blocks.
        let (bx, by) = (nx.div_ceil(RING_BLOCK), ny.div_ceil(RING_BLOCK));
        ring.clear();
        ring.resize(bx * by, 255u8);
        for p in points {
            let c = cell_of(p);
            let (i, j) = (c % nx, c / nx);
            ring[(j / RING_BLOCK) * bx + i / RING_BLOCK] = 0;
        }
        for j in 0..by {
            for i in 0..bx {
                let c = j * bx + i;
                let mut v = ring[c];
                if i > 0 {
                    v = v.min(ring[c - 1].saturating_add(1));
                }
                if j > 0 {
                    let up = c - bx;
                    v = v.min(ring[up].saturating_add(1));
                    if i > 0 {
                        v = v.min(ring[up - 1].saturating_add(1));
                    }
                    if i + 1 < bx {
                        v = v.min(ring[up + 1].saturating_add(1));
                    }
                }
                ring[c] = v;
            }
        }
        for j in (0..by).rev() {
            for i in (0..bx).rev() {
                let c = j * bx + i;
                let mut v = ring[c];
                if i + 1 < bx {
                    v = v.min(ring[c + 1].saturating_add(1));
                }
                if j + 1 < by {
                    let dn = c + bx;
                    v = v.min(ring[dn].saturating_add(1));
                    if i > 0 {
                        v = v.min(ring[dn - 1].saturating_add(1));
                    }
                    if i + 1 < bx {
                        v = v.min(ring[dn + 1].saturating_add(1));
                    }
                }
                ring[c] = v;
            }
        }
        Some(GridIndex {
            ring,
            bx,
            origin: lo,
            cell,
            nx,
            ny,
            start,
            cell_pts,
            items,
        })
    }

    /// Index and squared distance of the point nearest to `q`, if one lies within `max_d` metres.
    /// Among points at the same distance the lowest index wins, so the answer is exactly the
    /// kd-tree's.
    pub fn nearest_within(&self, q: &[f64; 2], max_d: f64) -> Option<(usize, f64)> {
        self.nearest_with_clearance(q, max_d).0
    }

    /// As [`GridIndex::nearest_within`], and a clearance (metres): every target point other than
    /// the one returned (every point, when none is) is at least that far from `q`. A query moved
    /// by `m` keeps the same answer while its new distance to that point plus `m` stays below
    /// the clearance, which is how [`align`] skips most searches once ICP is converging.
    pub fn nearest_with_clearance(&self, q: &[f64; 2], max_d: f64) -> (Option<(usize, f64)>, f64) {
        let fx = (q[0] - self.origin[0]) / self.cell;
        let fy = (q[1] - self.origin[1]) / self.cell;
        if !(fx.is_finite() && fy.is_finite() && max_d >= 0.0) {
            return (None, 0.0);
        }
        let reach = floor_i64(max_d / self.cell) + 2;
        let (ci, cj) = (floor_i64(fx), floor_i64(fy));
        let (nx, ny) = (self.nx as i64, self.ny as i64);
        // The query's cell lies outside the box by more than the gate: nothing within reach.
        if ci < -reach || cj < -reach || ci >= nx + reach || cj >= ny + reach {
            return (None, max_d);
        }
        // Inside the box, rings nearer than the nearest non-empty cell are empty.
        let first = if ci >= 0 && cj >= 0 && ci < nx && cj < ny {
            let r0 = self.empty_rings(ci as usize, cj as usize);
            // Rings below r0 are empty, so every point is at least (r0 - 1) cells away.
            let clear = (r0 - 1) as f64 * self.cell;
            if clear > max_d {
                return (None, clear);
            }
            r0
        } else {
            0
        };
        // The query's distance to the nearest side of its own cell, in cells: once rings 0..=r
        // are searched, every other point is at least (r + margin) cells away.
        let (ox, oy) = (fx - ci as f64, fy - cj as f64);
        let margin = ox.min(1.0 - ox).min(oy).min(1.0 - oy).max(0.0);
        let max_d2 = max_d * max_d;
        let mut best = Best::default();
        let mut bound = 0.0;
        for r in first..=reach.max(first) {
            self.scan_run(cj - r, ci - r, ci + r, q, &mut best);
            if r > 0 {
                self.scan_run(cj + r, ci - r, ci + r, q, &mut best);
                for j in cj - r + 1..=cj + r - 1 {
                    self.scan_run(j, ci - r, ci - r, q, &mut best);
                    self.scan_run(j, ci + r, ci + r, q, &mut best);
                }
            }
            bound = (r as f64 + margin) * self.cell;
            // Strictly closer than anything unsearched (a tie could hold a lower index), or
            // nothing unsearched lies within the gate.
            if best.d2 < bound * bound || bound > max_d {
                break;
            }
        }
        if best.d2 <= max_d2 {
            let clear = best.second_d2.sqrt().min(bound);
            (Some((best.index, best.d2)), clear)
        } else {
            (None, best.d2.sqrt().min(bound))
        }
    }

    /// How many rings around cell (`i`, `j`) (inside the box) are certainly empty: when the
    /// nearest non-empty block is `d` ≥ 1 blocks away, every non-empty cell is at least
    /// `(d − 1)·RING_BLOCK + 1` cells away.
    #[inline(always)]
    fn empty_rings(&self, i: usize, j: usize) -> i64 {
        let d = self.ring[(j / RING_BLOCK) * self.bx + i / RING_BLOCK] as i64;
        if d == 0 {
            0
        } else {
            (d - 1) * RING_BLOCK as i64 + 1
        }
    }

    /// Updates `best` with the points of cells `i0..=i1` of row `j` (clipped to the box).
    #[inline(always)]
    fn scan_run(&self, j: i64, i0: i64, i1: i64, q: &[f64; 2], best: &mut Best) {
        let (pts, idx) = self.run(j, i0, i1);
        for (p, &k) in pts.iter().zip(idx) {
            let d2 = squared_distance(p, q);
            if d2 < best.d2 || (d2 == best.d2 && (k as usize) < best.index) {
                best.second_d2 = best.d2;
                best.index = k as usize;
                best.d2 = d2;
            } else if d2 < best.second_d2 {
                best.second_d2 = d2;
            }
        }
    }

    /// The points (and their indices) of cells `i0..=i1` of row `j`, clipped to the box: one
    /// contiguous run of the cell-ordered arrays.
    #[inline(always)]
    fn run(&self, j: i64, i0: i64, i1: i64) -> (&[[f64; 2]], &[u32]) {
        if j < 0 || j >= self.ny as i64 {
            return (&[], &[]);
        }
        let (i0, i1) = (i0.max(0), i1.min(self.nx as i64 - 1));
        if i0 > i1 {
            return (&[], &[]);
        }
        let row = j as usize * self.nx;
        let a = self.start[row + i0 as usize] as usize;
        let b = self.start[row + i1 as usize + 1] as usize;
        (&self.cell_pts[a..b], &self.items[a..b])
    }

    /// The `k` points nearest to `q` (index, squared distance), nearest first, ties by index.
    pub fn nearest_n(&self, q: &[f64; 2], k: usize) -> Vec<(usize, f64)> {
        let mut best: Vec<(f64, u32)> = Vec::with_capacity(k + 1);
        let offer = |pts: &[[f64; 2]], idx: &[u32], best: &mut Vec<(f64, u32)>| {
            for (p, &i) in pts.iter().zip(idx) {
                let d2 = squared_distance(p, q);
                if best.len() == k && (d2, i) >= best[k - 1] {
                    continue;
                }
                let at = best.partition_point(|b| *b < (d2, i));
                best.insert(at, (d2, i));
                best.truncate(k);
            }
        };
        let fx = (q[0] - self.origin[0]) / self.cell;
        let fy = (q[1] - self.origin[1]) / self.cell;
        let (ci, cj) = (floor_i64(fx), floor_i64(fy));
        let (nx, ny) = (self.nx as i64, self.ny as i64);
        if k == 0 || !(fx.is_finite() && fy.is_finite()) {
            return Vec::new();
        }
        if !(ci >= 0 && cj >= 0 && ci < nx && cj < ny) {
            // Outside the box (not how ICP asks): every point.
            offer(&self.cell_pts, &self.items, &mut best);
        } else {
            let (ox, oy) = (fx - ci as f64, fy - cj as f64);
            let margin = ox.min(1.0 - ox).min(oy).min(1.0 - oy).max(0.0);
            let last = ci.max(nx - 1 - ci).max(cj).max(ny - 1 - cj);
            let first = self.empty_rings(ci as usize, cj as usize).min(last);
            for r in first..=last {
                let (p, i) = self.run(cj - r, ci - r, ci + r);
                offer(p, i, &mut best);
                if r > 0 {
                    let (p, i) = self.run(cj + r, ci - r, ci + r);
                    offer(p, i, &mut best);
                    for j in cj - r + 1..=cj + r - 1 {
                        let (p, i) = self.run(j, ci - r, ci - r);
                        offer(p, i, &mut best);
                        let (p, i) = self.run(j, ci + r, ci + r);
                        offer(p, i, &mut best);
                    }
                }
                let bound = (r as f64 + margin) * self.cell;
                if best.len() == k && best[k - 1].0 < bound * bound {
                    break;
                }
            }
        }
        best.into_iter().map(|(d2, i)| (i as usize, d2)).collect()
    }
}

/// Side of the blocks of grid cells the ring transform of [`GridIndex`] runs over, cells.
const RING_BLOCK: usize = 4;

/// The nearest and second-nearest squared distances seen by a grid search so far.
#[derive(Debug, Clone, Copy)]
struct Best {
    index: usize,
    d2: f64,
    second_d2: f64,
}

impl Default for Best {
    fn default() -> Self {
        Best {
            index: usize::MAX,
            d2: f64::INFINITY,
            second_d2: f64::INFINITY,
        }
    }
}

/// Squared distance between two points, metres² (one expression, so a reused pair's distance is
/// bit-identical to the search's).
#[inline(always)]
fn squared_distance(p: &[f64; 2], q: &[f64; 2]) -> f64 {
    (p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1])
}

/// `x` rounded down, as an integer (saturating), without a libm call.
#[inline(always)]
fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    if (t as f64) > x {
        t - 1
    } else {
        t
    }
}

/// Safety margin of a reused nearest-point answer against rounding, metres.
const CLEARANCE_SLACK_M: f64 = 1e-9;

/// Aligns `source` to `target`, starting from `init`. With [`IcpParams::point_to_line`] the
/// target's line normals (computed on first use and kept in `target`) give the pairs. Returns an
/// error only when there are too few pairs to estimate a motion at all.
pub fn align(
    source: &[[f64; 2]],
    target: &mut Target,
    init: Pose2,
    params: &IcpParams,
) -> Result<IcpResult> {
    let mut pose = init;
    let mut moved = Vec::with_capacity(source.len());
    let mut pairs: Vec<(f64, usize, usize)> = Vec::with_capacity(source.len());
    let mut src = Vec::with_capacity(source.len());
    let mut dst = Vec::with_capacity(source.len());
    let gate_sq = params.gate_m * params.gate_m;
    let mut result = IcpResult {
        pose,
        iterations: 0,
        converged: false,
        pairs: 0,
        rms_m: f64::NAN,
        line_rms_m: f64::NAN,
    };
    // Per source point, where its last search was made, what it found and the clearance of that
    // answer (see `GridIndex::nearest_with_clearance`): a later query that moved less than the
    // clearance allows gets the same answer without a search, bit for bit.
    let mut searched_at = vec![[f64::NAN; 2]; source.len()];
    let mut found: Vec<Option<(usize, f64)>> = vec![None; source.len()];
    let mut clearance = vec![0.0f64; source.len()];
    for it in 0..params.max_iterations {
        moved.clear();
        let motion = pose.transform();
        moved.extend(source.iter().map(|p| motion.apply(*p)));
        pairs.clear();
        for (i, p) in moved.iter().enumerate() {
            // How far the answer of the last search still holds: its clearance less the move
            // since then (and a margin for rounding); NaN before the first search.
            let room =
                clearance[i] - squared_distance(p, &searched_at[i]).sqrt() - CLEARANCE_SLACK_M;
            let reused = match found[i] {
                // Still strictly the nearest.
                Some((j, _)) => {
                    let d2 = squared_distance(&target.points[j], p);
                    (room > 0.0 && d2 < room * room).then_some(Some((j, d2)))
                }
                // Still nothing within the gate.
                None => (params.gate_m < room).then_some(None),
            };
            let nn = match reused {
                Some(nn) => nn,
                None => {
                    let (nn, clear) = target.nearest_with_clearance(p, params.gate_m);
                    searched_at[i] = *p;
                    found[i] = nn;
                    clearance[i] = clear;
                    nn
                }
            };
            if let Some((j, d2)) = nn {
                if d2 <= gate_sq {
                    pairs.push((d2, i, j));
                }
            }
        }
        if pairs.len() < params.min_pairs {
            return Err(Error::Numeric(format!(
                "ICP: {} pairs within the {} m gate, fewer than the {} needed",
                pairs.len(),
                params.gate_m,
                params.min_pairs
            )));
        }
        let keep = ((pairs.len() as f64 * params.trim_fraction).ceil() as usize)
            .clamp(params.min_pairs, pairs.len());
        if keep < pairs.len() {
            pairs.select_nth_unstable_by(keep - 1, |a, b| a.0.total_cmp(&b.0));
            pairs.truncate(keep);
        }
        src.clear();
        dst.clear();
        let mut sum_sq = 0.0;
        let mut line_sq = 0.0;
        for &(d2, i, j) in &pairs {
            src.push(moved[i]);
            let q = target.points[j];
            match params.point_to_line.then(|| target.normal(j)) {
                Some(n) if n[0] != 0.0 || n[1] != 0.0 => {
                    // The foot of the perpendicular from the source point to the local line.
                    let p = moved[i];
                    let d = (p[0] - q[0]) * n[0] + (p[1] - q[1]) * n[1];
                    dst.push([p[0] - d * n[0], p[1] - d * n[1]]);
                    line_sq += d * d;
                }
                _ => {
                    dst.push(q);
                    line_sq += d2;
                }
            }
            sum_sq += d2;
        }
        let Some(delta) = solve_pairs(&src, &dst) else {
            return Err(Error::Numeric("ICP: degenerate point pairs".into()));
        };
        pose = delta.compose(&pose);
        result = IcpResult {
            pose,
            iterations: it + 1,
            converged: false,
            pairs: pairs.len(),
            rms_m: (sum_sq / pairs.len() as f64).sqrt(),
            line_rms_m: (line_sq / pairs.len() as f64).sqrt(),
        };
        if delta.x.hypot(delta.y) < params.tolerance_m && delta.yaw.abs() < params.tolerance_rad {
            result.converged = true;
            break;
        }
    }
    Ok(result)
}

#[cfg(test)]
mod tests;

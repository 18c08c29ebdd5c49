//! Pass 1: what the cloth needs from the cloud, one value per particle.
//!
//! The cloth grid covers the cloud's x–y bounding box plus two particles on every side, with
//! particle `(i, j)` at `(origin_x + i·r, origin_y + j·r)` (the reference's layout). Each point
//! goes to the particle it is nearest to (`round((x - origin_x) / r)`), and the particle keeps
//! either the height of the point **nearest to it** in x–y (the reference's rasterisation) or
//! the **lowest** point of its cell. Memory is a few numbers per particle, whatever the number of
//! points. Particles no point fell on take the height of the first particle with data along their
//! row (right, then left), then their column (down, then up), then the nearest by a breadth-first
//! search over the cloth's neighbours, as the reference does.

use orchard_io::records::PREFETCH_AHEAD;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Which point of a particle's cell sets the terrain height under it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum RasterMode {
    /// The point nearest to the particle in x–y (the authors' code; the default).
    #[default]
    Nearest,
    /// The lowest point of the cell (more robust under dense canopy, not the reference).
    Lowest,
}

/// The cloth grid: origin, spacing and size, in the cloud's coordinate units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClothGrid {
    /// x of particle (0, 0).
    pub origin_x: f64,
    /// y of particle (0, 0).
    pub origin_y: f64,
    /// Particle spacing (cloud units).
    pub resolution: f64,
    /// Particles along x.
    pub width: usize,
    /// Particles along y.
    pub height: usize,
}

/// Particles added on each side of the bounding box (the reference's `clothbuffer_d`).
pub const BORDER: usize = 2;

impl ClothGrid {
    /// The grid over the x–y box `[min_x, max_x] × [min_y, max_y]` at `resolution`.
    pub fn over(min_x: f64, min_y: f64, max_x: f64, max_y: f64, resolution: f64) -> Self {
        let b = BORDER as f64 * resolution;
        ClothGrid {
            origin_x: min_x - b,
            origin_y: min_y - b,
            resolution,
            width: ((max_x - min_x) / resolution).floor() as usize + 2 * BORDER,
            height: ((max_y - min_y) / resolution).floor() as usize + 2 * BORDER,
        }
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.width * self.height
    }

    /// True for a grid without particles (never produced by [`ClothGrid::over`]).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The particle nearest to `(x, y)`, when it is on the grid.
    #[inline]
    pub fn nearest_particle(&self, x: f64, y: f64) -> Option<usize> {
        self.nearest_ij(x, y).map(|(i, j)| j * self.width + i)
    }

    /// Column and row of the particle nearest to `(x, y)`, when it is on the grid. (A multiply
    /// by the inverse spacing, not a division: the two differ at most in the last bit, for a
    /// point on a cell border, and the division is the slowest step of pass 1.)
    #[inline(always)]
    pub fn nearest_ij(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let inv = 1.0 / self.resolution;
        let fi = (x - self.origin_x) * inv + 0.5;
        let fj = (y - self.origin_y) * inv + 0.5;
        if !(fi >= 0.0 && fj >= 0.0) {
            return None;
        }
        let (i, j) = (fi as usize, fj as usize);
        (i < self.width && j < self.height).then_some((i, j))
    }
}

/// Pass-1 accumulator: per particle, the height kept and (nearest mode) the squared x–y
/// distance of that point to the particle.
#[derive(Debug, Clone)]
pub struct Raster {
    /// The grid.
    pub grid: ClothGrid,
    /// The mode.
    pub mode: RasterMode,
    /// Height kept per particle (cloud units); NaN where no point fell.
    pub z: Vec<f64>,
    /// Highest point per particle's cell (cloud units; NaN where no point fell). Empty unless
    /// asked for ([`Raster::tracking_max`]): the ground refinement needs it.
    pub z_max: Vec<f64>,
    dist_sq: Vec<f64>,
    /// Finite points added.
    pub points: u64,
    /// Points skipped because a coordinate was NaN or infinite.
    pub non_finite: u64,
    /// Points that fell off the grid (the bounds given were too small).
    pub off_grid: u64,
    /// Actual bounds of the finite points: min x, min y, min z, max x, max y, max z.
    pub min: [f64; 3],
    /// See `min`.
    pub max: [f64; 3],
}

impl Raster {
    /// An empty accumulator over `grid`.
    pub fn new(grid: ClothGrid, mode: RasterMode) -> Self {
        Raster {
            grid,
            mode,
            z: vec![f64::NAN; grid.len()],
            z_max: Vec::new(),
            dist_sq: vec![f64::INFINITY; grid.len()],
            points: 0,
            non_finite: 0,
            off_grid: 0,
            min: [f64::INFINITY; 3],
            max: [f64::NEG_INFINITY; 3],
        }
    }

    /// The same accumulator, also keeping the highest point of every particle's cell.
    pub fn tracking_max(mut self) -> Self {
        self.z_max = vec![f64::NAN; self.grid.len()];
        self
    }

    /// An accumulator over `grid` for `params`: its raster mode, and the highest points when
    /// the ground refinement is on.
    pub fn for_params(grid: ClothGrid, params: &super::CsfParams) -> Self {
        let r = Raster::new(grid, params.raster);
        if params.refine_threshold_m > 0.0 {
            r.tracking_max()
        } else {
            r
        }
    }

    /// An empty accumulator on the same grid, mode and tracking: one part of a parallel pass 1.
    pub fn empty_like(&self) -> Self {
        let r = Raster::new(self.grid, self.mode);
        if self.z_max.is_empty() {
            r
        } else {
            r.tracking_max()
        }
    }

    /// Folds in the accumulator of points that come **after** this one's in the file (same
    /// grid and mode). The result is the raster of all those points added in file order, to
    /// the bit: a later point replaces a kept one only when strictly nearer (or lower), as in
    /// [`Raster::add_point`].
    pub fn merge_later(&mut self, later: &Raster) {
        debug_assert_eq!(self.z.len(), later.z.len());
        for k in 0..self.z.len().min(later.z.len()) {
            let z = later.z[k];
            if z.is_nan() {
                continue;
            }
            let take = match self.mode {
                RasterMode::Nearest => later.dist_sq[k] < self.dist_sq[k],
                RasterMode::Lowest => self.z[k].is_nan() || z < self.z[k],
            };
            if take {
                self.z[k] = z;
                self.dist_sq[k] = later.dist_sq[k];
            }
        }
        for (m, &o) in self.z_max.iter_mut().zip(&later.z_max) {
            if !o.is_nan() && (m.is_nan() || o > *m) {
                *m = o;
            }
        }
        self.points += later.points;
        self.non_finite += later.non_finite;
        self.off_grid += later.off_grid;
        for a in 0..3 {
            self.min[a] = self.min[a].min(later.min[a]);
            self.max[a] = self.max[a].max(later.max[a]);
        }
    }

    /// Adds a chunk of points (world coordinates, cloud units).
    pub fn add(&mut self, xs: &[f64], ys: &[f64], zs: &[f64]) {
        for ((&x, &y), &z) in xs.iter().zip(ys).zip(zs) {
            self.add_point(x, y, z);
        }
    }

    /// Adds a chunk of raw point records whose first 12 bytes are x, y, z as little-endian
    /// i32 (every LAS point format), world = `scale · n + offset` per axis. The fast path of
    /// pass 1: bounds are taken on the integers and finiteness is checked once per chunk; the
    /// per-point arithmetic is that of [`Raster::add_point`], so the result is the same to the
    /// bit (ties between equally near points on a regular grid included).
    pub fn add_records(
        &mut self,
        bytes: &[u8],
        record_len: usize,
        scale: [f64; 3],
        offset: [f64; 3],
    ) {
        if record_len < 12 {
            return;
        }
        let finite = scale.iter().chain(&offset).all(|v| v.is_finite());
        if !finite {
            for rec in bytes.chunks_exact(record_len) {
                let n = read_xyz(rec);
                self.add_point(
                    scale[0] * f64::from(n[0]) + offset[0],
                    scale[1] * f64::from(n[1]) + offset[1],
                    scale[2] * f64::from(n[2]) + offset[2],
                );
            }
            return;
        }
        let g = self.grid;
        let inv = 1.0 / g.resolution;
        let (mut lo, mut hi) = ([i32::MAX; 3], [i32::MIN; 3]);
        let mut seen = 0u64;
        let mut off_grid = 0u64;
        for rec in bytes.chunks_exact(record_len) {
            orchard_io::records::prefetch(bytes, seen as usize * record_len + PREFETCH_AHEAD);
            let n = read_xyz(rec);
            seen += 1;
            for a in 0..3 {
                lo[a] = lo[a].min(n[a]);
                hi[a] = hi[a].max(n[a]);
            }
            let x = scale[0] * f64::from(n[0]) + offset[0];
            let y = scale[1] * f64::from(n[1]) + offset[1];
            let fi = (x - g.origin_x) * inv + 0.5;
            let fj = (y - g.origin_y) * inv + 0.5;
            if !(fi >= 0.0 && fj >= 0.0) {
                off_grid += 1;
                continue;
            }
            let (i, j) = (fi as usize, fj as usize);
            if i >= g.width || j >= g.height {
                off_grid += 1;
                continue;
            }
            let z = scale[2] * f64::from(n[2]) + offset[2];
            self.update_cell(i, j, x, y, z);
        }
        self.points += seen;
        self.off_grid += off_grid;
        if seen > 0 {
            for a in 0..3 {
                let (u, v) = (
                    scale[a] * f64::from(lo[a]) + offset[a],
                    scale[a] * f64::from(hi[a]) + offset[a],
                );
                self.min[a] = self.min[a].min(u.min(v));
                self.max[a] = self.max[a].max(u.max(v));
            }
        }
    }

    /// Adds one point (world coordinates, cloud units).
    #[inline(always)]
    pub fn add_point(&mut self, x: f64, y: f64, z: f64) {
        let g = self.grid;
        if !(x.is_finite() && y.is_finite() && z.is_finite()) {
            self.non_finite += 1;
            return;
        }
        self.points += 1;
        for (a, v) in [x, y, z].into_iter().enumerate() {
            self.min[a] = self.min[a].min(v);
            self.max[a] = self.max[a].max(v);
        }
        let Some((i, j)) = g.nearest_ij(x, y) else {
            self.off_grid += 1;
            return;
        };
        self.update_cell(i, j, x, y, z);
    }

    /// Folds one point on the grid (particle cell `i`, `j`) into its cell: the highest point
    /// when tracked, and the nearest or lowest point by the mode.
    #[inline(always)]
    fn update_cell(&mut self, i: usize, j: usize, x: f64, y: f64, z: f64) {
        let g = self.grid;
        let k = j * g.width + i;
        if let Some(m) = self.z_max.get_mut(k) {
            if m.is_nan() || z > *m {
                *m = z;
            }
        }
        match self.mode {
            RasterMode::Nearest => {
                let dx = x - (g.origin_x + i as f64 * g.resolution);
                let dy = y - (g.origin_y + j as f64 * g.resolution);
                let d2 = dx * dx + dy * dy;
                if d2 < self.dist_sq[k] {
                    self.dist_sq[k] = d2;
                    self.z[k] = z;
                }
            }
            RasterMode::Lowest => {
                if self.z[k].is_nan() || z < self.z[k] {
                    self.z[k] = z;
                }
            }
        }
    }

    /// Particles that received a point.
    pub fn filled(&self) -> usize {
        self.z.iter().filter(|z| !z.is_nan()).count()
    }

    /// The terrain height under every particle (cloud units), holes filled as the reference
    /// does. `None` when no particle has data.
    pub fn filled_heights(&self) -> Option<Vec<f64>> {
        let (w, h) = (self.grid.width, self.grid.height);
        if self.z.iter().all(|z| z.is_nan()) {
            return None;
        }
        // For every particle: first particle with data to the right / left in its row, and
        // below / above in its column (sweeps, O(n)).
        let n = w * h;
        let mut right = vec![f64::NAN; n];
        let mut left = vec![f64::NAN; n];
        for j in 0..h {
            let row = j * w;
            let mut last = f64::NAN;
            for i in (0..w).rev() {
                right[row + i] = last;
                if !self.z[row + i].is_nan() {
                    last = self.z[row + i];
                }
            }
            last = f64::NAN;
            for i in 0..w {
                left[row + i] = last;
                if !self.z[row + i].is_nan() {
                    last = self.z[row + i];
                }
            }
        }
        let mut down = vec![f64::NAN; n];
        let mut up = vec![f64::NAN; n];
        for i in 0..w {
            let mut last = f64::NAN;
            for j in 0..h {
                down[j * w + i] = last;
                if !self.z[j * w + i].is_nan() {
                    last = self.z[j * w + i];
                }
            }
            last = f64::NAN;
            for j in (0..h).rev() {
                up[j * w + i] = last;
                if !self.z[j * w + i].is_nan() {
                    last = self.z[j * w + i];
                }
            }
        }
        let mut out = Vec::with_capacity(n);
        for k in 0..n {
            let v = [self.z[k], right[k], left[k], down[k], up[k]]
                .into_iter()
                .find(|v| !v.is_nan())
                .unwrap_or_else(|| self.search_neighbours(k));
            out.push(v);
        }
        Some(out)
    }

    /// Breadth-first search over the cloth's 16-neighbourhood for the nearest particle with data.
    fn search_neighbours(&self, start: usize) -> f64 {
        const RING: [(i64, i64); 16] = super::cloth::NEIGHBOURS;
        let (w, h) = (self.grid.width as i64, self.grid.height as i64);
        let mut seen = std::collections::HashSet::new();
        let mut queue = VecDeque::new();
        seen.insert(start);
        queue.push_back(start);
        while let Some(k) = queue.pop_front() {
            if !self.z[k].is_nan() {
                return self.z[k];
            }
            let (i, j) = ((k as i64) % w, (k as i64) / w);
            for (dx, dy) in RING {
                let (qi, qj) = (i + dx, j + dy);
                if qi >= 0 && qj >= 0 && qi < w && qj < h {
                    let q = (qj * w + qi) as usize;
                    if seen.insert(q) {
                        queue.push_back(q);
                    }
                }
            }
        }
        // Unreachable when some particle has data (the neighbourhood connects the grid).
        self.min[2]
    }
}

/// x, y, z of a raw record as integers (its first three little-endian i32).
#[inline(always)]
fn read_xyz(rec: &[u8]) -> [i32; 3] {
    // One fixed-size array, so each i32 is one load without bounds checks (callers pass
    // records of at least 12 bytes).
    let Some(h) = rec.first_chunk::<12>() else {
        return [0; 3];
    };
    let w = |at: usize| i32::from_le_bytes([h[at], h[at + 1], h[at + 2], h[at + 3]]);
    [w(0), w(4), w(8)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_matches_the_reference_layout() {
        let g = ClothGrid::over(10.0, 20.0, 14.9, 21.0, 0.5);
        assert_eq!((g.width, g.height), (9 + 4, 2 + 4));
        assert_eq!((g.origin_x, g.origin_y), (9.0, 19.0));
        // every point of the box lands on the grid
        for (x, y) in [(10.0, 20.0), (14.9, 21.0), (12.3, 20.7)] {
            assert!(g.nearest_particle(x, y).is_some());
        }
        assert_eq!(g.nearest_particle(10.0, 20.0), Some(2 * g.width + 2));
        assert_eq!(g.nearest_particle(10.26, 20.0), Some(2 * g.width + 3));
        assert_eq!(g.nearest_particle(f64::NAN, 20.0), None);
        assert_eq!(g.nearest_particle(-100.0, 20.0), None);
    }

    #[test]
    fn nearest_and_lowest_keep_the_right_point() {
        let g = ClothGrid::over(0.0, 0.0, 2.0, 2.0, 1.0);
        let mut near = Raster::new(g, RasterMode::Nearest);
        let mut low = Raster::new(g, RasterMode::Lowest);
        let xs = [1.0, 1.2, 0.7, f64::NAN];
        let ys = [1.0, 1.1, 0.8, 0.0];
        let zs = [5.0, 1.0, 3.0, 0.0];
        near.add(&xs, &ys, &zs);
        low.add(&xs, &ys, &zs);
        let k = g.nearest_particle(1.0, 1.0).unwrap();
        assert_eq!(near.z[k], 5.0);
        assert_eq!(low.z[k], 1.0);
        assert_eq!(near.non_finite, 1);
        assert_eq!(near.points, 3);
        assert_eq!(near.min, [0.7, 0.8, 1.0]);
    }

    #[test]
    fn holes_are_filled_along_rows_then_columns_then_by_search() {
        let g = ClothGrid {
            origin_x: 0.0,
            origin_y: 0.0,
            resolution: 1.0,
            width: 5,
            height: 4,
        };
        let mut r = Raster::new(g, RasterMode::Nearest);
        r.add(&[3.0, 0.0], &[1.0, 3.0], &[7.0, 9.0]);
        let f = r.filled_heights().unwrap();
        assert_eq!(f[5], 7.0); // (0,1): to the right along row 1
        assert_eq!(f[5 + 4], 7.0); // (4,1): to the left
        assert_eq!(f[3 * 5 + 3], 9.0); // (3,3): row 3 has (0,3) to the left
        assert_eq!(f[3], 7.0); // (3,0): row 0 empty, column 3 has (3,1) above
        assert_eq!(f[0], 9.0); // (0,0): row 0 empty, column 0 has (0,3)
        assert_eq!(f[2], 7.0); // (2,0): row 0 and column 2 empty: search finds (3,1)
        assert!(f.iter().all(|v| v.is_finite()));
        assert!(Raster::new(g, RasterMode::Nearest)
            .filled_heights()
            .is_none());
    }

    #[test]
    fn raw_records_give_the_same_raster_as_world_coordinates() {
        let g = ClothGrid::over(100.0, 200.0, 110.0, 206.0, 0.5);
        let (scale, offset) = ([0.001, 0.001, 0.01], [100.0, 200.0, -5.0]);
        let mut bytes = Vec::new();
        let (mut xs, mut ys, mut zs) = (Vec::new(), Vec::new(), Vec::new());
        let mut state = 12345u64;
        for _ in 0..5000 {
            let mut next = |m: u64| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((state >> 33) % m) as i32
            };
            let n = [next(10_000), next(6_000), next(3_000)];
            for v in n {
                bytes.extend_from_slice(&v.to_le_bytes());
            }
            bytes.extend_from_slice(&[7u8; 8]); // other fields of a 20-byte record
            xs.push(scale[0] * f64::from(n[0]) + offset[0]);
            ys.push(scale[1] * f64::from(n[1]) + offset[1]);
            zs.push(scale[2] * f64::from(n[2]) + offset[2]);
        }
        for mode in [RasterMode::Nearest, RasterMode::Lowest] {
            let mut a = Raster::new(g, mode).tracking_max();
            let mut b = Raster::new(g, mode).tracking_max();
            a.add(&xs, &ys, &zs);
            b.add_records(&bytes, 20, scale, offset);
            assert_eq!((a.points, a.off_grid), (b.points, b.off_grid));
            assert_eq!((a.min, a.max), (b.min, b.max));
            let same = |u: &[f64], v: &[f64]| {
                u.iter()
                    .zip(v)
                    .all(|(p, q)| p == q || (p.is_nan() && q.is_nan()))
            };
            assert!(same(&a.z, &b.z));
            assert!(same(&a.z_max, &b.z_max));
            assert!(a.filled() > 100);
        }
    }

    #[test]
    fn parts_merged_in_file_order_equal_one_sequential_raster() {
        // Coarse integer coordinates give many exact ties between equally near points, so
        // only an in-order merge that keeps the earlier point reproduces the sequential one.
        let g = ClothGrid::over(0.0, 0.0, 20.0, 10.0, 1.0);
        let mut state = 99u64;
        let mut next = |m: u64| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 33) % m) as f64
        };
        let n = 20_000;
        let xs: Vec<f64> = (0..n).map(|_| next(41) * 0.5).collect();
        let ys: Vec<f64> = (0..n).map(|_| next(21) * 0.5).collect();
        let zs: Vec<f64> = (0..n).map(|_| next(50) * 0.1).collect();
        for mode in [RasterMode::Nearest, RasterMode::Lowest] {
            let mut whole = Raster::new(g, mode).tracking_max();
            whole.add(&xs, &ys, &zs);
            for cuts in [vec![0, n], vec![0, 1, 7_000, 7_001, 13_500, n]] {
                let mut merged = whole.empty_like();
                for w in cuts.windows(2) {
                    let mut part = whole.empty_like();
                    let r = w[0]..w[1];
                    part.add(&xs[r.clone()], &ys[r.clone()], &zs[r]);
                    merged.merge_later(&part);
                }
                let same = |u: &[f64], v: &[f64]| {
                    u.len() == v.len()
                        && u.iter()
                            .zip(v)
                            .all(|(p, q)| p.to_bits() == q.to_bits() || (p.is_nan() && q.is_nan()))
                };
                assert!(same(&whole.z, &merged.z), "{mode:?} {cuts:?}");
                assert!(same(&whole.dist_sq, &merged.dist_sq));
                assert!(same(&whole.z_max, &merged.z_max));
                assert_eq!(
                    (whole.points, whole.min, whole.max),
                    (merged.points, merged.min, merged.max)
                );
            }
        }
        // A merge that let later ties win would differ: make sure ties exist.
        let mut ties = 0;
        let mut seen = std::collections::HashMap::new();
        for k in 0..n {
            let key = ((xs[k] * 2.0) as i64, (ys[k] * 2.0) as i64);
            if let Some(z) = seen.insert(key, zs[k]) {
                ties += usize::from(z != zs[k]);
            }
        }
        assert!(ties > 1000);
    }
}

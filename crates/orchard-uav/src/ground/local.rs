//! Height above the local ground without a cloth: a coarse raster of each cell's lowest point,
//! built in the same streaming pass that clips the cloud.
//!
//! Why: fallen apples and red marker plates on the ground are red, round or flat things a few
//! centimetres above the soil; the apple detector alone cannot tell them from fruit. A full cloth
//! simulation (`--ground csf`) removes them but reads the cloud twice. Here every point near the
//! blocks is counted in its raster cell (one compare per point, no extra read), and a red point counts
//! as ground when it lies less than `min_height_m` above the local ground.
//!
//! The raster covers the blocks' extent and a margin of 3 cells around it, and every point there
//! counts, inside a polygon or not: a block's polygon may hold little more than the crowns, and
//! the soil beside them is what the test needs.
//!
//! A cell's low height is not its lowest point but a low quantile (0.5 %, from the 16 lowest
//! heights kept per cell): photogrammetric outliers under the terrain, a few per thousand
//! points, do not pull it down. The local ground at a point is the second-lowest of the low
//! heights of the 3 × 3 cells around its cell (cells of `cell_m`): the neighbourhood reaches past a tree's crown to the open soil beside
//! it, and taking the second-lowest instead of the lowest ignores one cell pulled down by
//! noise under the terrain. On a slope the neighbourhood's low side makes the
//! ground look lower than it is, so the test errs towards keeping points (a slope of s adds at
//! most about 1.5 × `cell_m` × s of height). Cells without any point (and blocks with fewer than
//! two occupied neighbouring cells) give no ground, and their points are kept.

use orchard_core::{Error, Result};
use serde::{Deserialize, Serialize};

pub mod surface;
pub use surface::GroundSurface;

/// Most cells of one block's raster; a larger block gets coarser cells.
const MAX_CELLS: usize = 1 << 22;

/// Parameters of the local-ground height test (`process --ground local`, the default).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LocalGroundParams {
    /// Raster cell size, metres (in the cloud's horizontal units).
    pub cell_m: f64,
    /// Red points less than this above the local ground are ground, metres.
    pub min_height_m: f64,
}

impl Default for LocalGroundParams {
    fn default() -> Self {
        LocalGroundParams {
            cell_m: 1.0,
            min_height_m: 0.3,
        }
    }
}

impl LocalGroundParams {
    /// Checks both lengths are positive and finite; errors name the config key.
    pub fn check(&self) -> Result<()> {
        for (name, v) in [
            ("local_ground.cell_m", self.cell_m),
            ("local_ground.min_height_m", self.min_height_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::param(
                    name,
                    format!("must be a positive length in metres, got {v}"),
                ));
            }
        }
        Ok(())
    }
}

/// Cells per side of one lazily allocated tile of the raster.
const TILE: usize = 64;
/// Lowest heights kept per cell.
const K: usize = 16;
/// A cell's low height is its lowest height of rank `count × LOW_QUANTILE` (1 to K): points
/// under the terrain (photogrammetric outliers, a few per thousand) do not pull it down.
const LOW_QUANTILE: f64 = 0.005;

/// One cell: how many points fell in it and the K lowest of their heights (ascending, f32
/// offsets from the raster's `z0`).
#[derive(Debug, Clone, Copy, PartialEq)]
struct LowCell {
    count: u32,
    low: [f32; K],
}

impl LowCell {
    const EMPTY: LowCell = LowCell {
        count: 0,
        low: [f32::INFINITY; K],
    };

    #[inline(always)]
    fn add(&mut self, dz: f32) {
        self.count = self.count.saturating_add(1);
        if dz >= self.low[K - 1] {
            return;
        }
        let mut k = K - 1;
        while k > 0 && self.low[k - 1] > dz {
            self.low[k] = self.low[k - 1];
            k -= 1;
        }
        self.low[k] = dz;
    }

    fn merge(&mut self, o: &LowCell) {
        let mut out = [f32::INFINITY; K];
        let (mut i, mut j) = (0, 0);
        for v in out.iter_mut() {
            let a = if i < K { self.low[i] } else { f32::INFINITY };
            let b = if j < K { o.low[j] } else { f32::INFINITY };
            if a <= b {
                *v = a;
                i += 1;
            } else {
                *v = b;
                j += 1;
            }
        }
        self.low = out;
        self.count = self.count.saturating_add(o.count);
    }

    /// The cell's low height (infinite when empty).
    fn value(&self) -> f64 {
        if self.count == 0 {
            return f64::INFINITY;
        }
        let rank = ((f64::from(self.count) * LOW_QUANTILE) as usize).clamp(1, K);
        f64::from(self.low[rank - 1])
    }
}

/// The lowest height seen in each cell of a grid over the blocks (and a margin around them).
/// Cells are stored in tiles of 64 × 64 that are allocated when a point first falls in them, so
/// a worker that clips one compact slice of the cloud holds only the few tiles it touched.
#[derive(Debug, Clone, PartialEq)]
pub struct LowRaster {
    origin: [f64; 2],
    cell_m: f64,
    dims: [usize; 2],
    tiles_x: usize,
    /// Heights are stored as f32 offsets from this height, metres.
    z0: f64,
    tiles: Vec<Option<Box<[LowCell]>>>,
}

impl LowRaster {
    /// An empty raster over the rectangle `min`..`max` (x, y) with cells of about `cell_m`
    /// (coarser when the rectangle would need more than 2²² cells); heights are stored relative
    /// to `z0`.
    pub fn new(min: [f64; 2], max: [f64; 2], cell_m: f64, z0: f64) -> LowRaster {
        let span = [(max[0] - min[0]).max(0.0), (max[1] - min[1]).max(0.0)];
        let mut cell = cell_m;
        let dims = loop {
            let d = [(span[0] / cell) as usize + 1, (span[1] / cell) as usize + 1];
            if d[0].saturating_mul(d[1]) <= MAX_CELLS {
                break d;
            }
            cell *= 2.0;
        };
        let tiles_x = dims[0].div_ceil(TILE);
        let tiles_y = dims[1].div_ceil(TILE);
        LowRaster {
            origin: min,
            cell_m: cell,
            dims,
            tiles_x,
            z0: if z0.is_finite() { z0 } else { 0.0 },
            tiles: vec![None; tiles_x * tiles_y],
        }
    }

    /// The cell of (x, y), or `None` outside the grid.
    #[inline(always)]
    fn cell(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let fx = (x - self.origin[0]) / self.cell_m;
        let fy = (y - self.origin[1]) / self.cell_m;
        if !(fx >= 0.0 && fy >= 0.0) {
            return None;
        }
        let (i, j) = (fx as usize, fy as usize);
        (i < self.dims[0] && j < self.dims[1]).then_some((i, j))
    }

    /// Counts a point of height `z` in the cell of (x, y) (points outside the grid are ignored).
    #[inline(always)]
    pub fn add(&mut self, x: f64, y: f64, z: f64) {
        let Some((i, j)) = self.cell(x, y) else {
            return;
        };
        let t = (j / TILE) * self.tiles_x + i / TILE;
        let tile = self.tiles[t].get_or_insert_with(|| vec![LowCell::EMPTY; TILE * TILE].into());
        tile[(j % TILE) * TILE + i % TILE].add((z - self.z0) as f32);
    }

    /// Takes the points counted in `other` (a raster over the same grid) into this one.
    pub fn merge(&mut self, other: &LowRaster) {
        for (a, b) in self.tiles.iter_mut().zip(&other.tiles) {
            match (a.as_mut(), b) {
                (_, None) => {}
                (None, Some(b)) => *a = Some(b.clone()),
                (Some(a), Some(b)) => {
                    for (x, y) in a.iter_mut().zip(b.iter()) {
                        x.merge(y);
                    }
                }
            }
        }
    }

    /// The low height of cell (i, j) relative to `z0` (infinite when empty).
    fn low(&self, i: usize, j: usize) -> f64 {
        let t = (j / TILE) * self.tiles_x + i / TILE;
        self.tiles[t].as_ref().map_or(f64::INFINITY, |tile| {
            tile[(j % TILE) * TILE + i % TILE].value()
        })
    }

    /// The local ground height under (x, y): the second-lowest low height of the 3 × 3
    /// cells around it, or `None` outside the grid or with fewer than two occupied cells there.
    pub fn ground_at(&self, x: f64, y: f64) -> Option<f64> {
        let (i, j) = self.cell(x, y)?;
        let lo2 = self.ground_offset(i, j);
        lo2.is_finite().then_some(self.z0 + lo2)
    }

    /// The second-lowest low height of the 3 × 3 cells around cell (i, j), relative to `z0`
    /// (infinite with fewer than two occupied cells there).
    fn ground_offset(&self, i: usize, j: usize) -> f64 {
        let (mut lo1, mut lo2) = (f64::INFINITY, f64::INFINITY);
        for jj in j.saturating_sub(1)..(j + 2).min(self.dims[1]) {
            for ii in i.saturating_sub(1)..(i + 2).min(self.dims[0]) {
                let v = self.low(ii, jj);
                if v < lo1 {
                    lo2 = lo1;
                    lo1 = v;
                } else if v < lo2 {
                    lo2 = v;
                }
            }
        }
        lo2
    }

    /// Whether a point at (x, y, z) is less than `min_height_m` above the local ground (false
    /// where the raster knows no ground).
    pub fn is_ground(&self, x: f64, y: f64, z: f64, min_height_m: f64) -> bool {
        self.ground_at(x, y).is_some_and(|g| z - g < min_height_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sloping field (10 % along x) with a tree: crown points 1–3 m up, soil everywhere except
    /// under the crown, one noise point 0.8 m under the soil.
    fn field() -> LowRaster {
        let mut r = LowRaster::new([0.0, 0.0], [10.0, 4.0], 1.0, 0.0);
        let soil = |x: f64| 0.1 * x;
        for k in 0..400 {
            let x = (k % 40) as f64 * 0.25 + 0.1;
            let y = (k / 40) as f64 * 0.4 + 0.1;
            let under_crown = (4.0..6.0).contains(&x) && (1.0..3.0).contains(&y);
            if !under_crown {
                r.add(x, y, soil(x));
            }
            if under_crown {
                r.add(x, y, soil(x) + 1.0 + (k % 7) as f64 * 0.3);
            }
        }
        r.add(2.5, 2.5, soil(2.5) - 0.8);
        r
    }

    #[test]
    fn fallen_apple_on_a_slope_is_ground_and_fruit_in_the_crown_is_not() {
        let r = field();
        let p = LocalGroundParams::default();
        // a fallen apple under the crown on the slope: its top is 8 cm above the soil
        for (x, y) in [(4.5, 2.0), (5.5, 1.5), (8.0, 3.5), (0.5, 0.5)] {
            assert!(
                r.is_ground(x, y, 0.1 * x + 0.08, p.min_height_m),
                "fallen apple at {x},{y}"
            );
            assert!(
                !r.is_ground(x, y, 0.1 * x + 0.7, p.min_height_m),
                "low fruit at {x},{y}"
            );
        }
        // next to the noise point the second-lowest cell still finds the soil
        let g = r.ground_at(2.5, 2.5).unwrap();
        assert!((g - 0.1 * 2.5).abs() < 0.2, "ground {g}");
        assert!(r.is_ground(2.5, 2.5, 0.25 + 0.05, p.min_height_m));
    }

    #[test]
    fn outliers_under_the_terrain_do_not_pull_a_dense_cell_down() {
        let mut a = LowRaster::new([0.0, 0.0], [2.0, 2.0], 1.0, 0.0);
        let mut b = a.clone();
        for k in 0..4000 {
            let (x, y) = ((k % 63) as f64 / 63.0, (k / 63) as f64 / 64.0);
            // half the points in each of two partial rasters, 0.2 % of them 0.5 m under the soil
            let r = if k % 2 == 0 { &mut a } else { &mut b };
            r.add(
                x,
                y,
                if k % 500 == 7 {
                    -0.5
                } else {
                    0.01 * (k % 5) as f64
                },
            );
            r.add(x + 1.0, y, 0.0);
        }
        a.merge(&b);
        let g = a.ground_at(0.5, 0.5).unwrap();
        assert!(g.abs() < 1e-6, "ground {g}");
        let cell = &a.tiles[0].as_ref().unwrap()[0];
        assert_eq!(cell.count, 4000);
        assert!(cell.low.windows(2).all(|w| w[0] <= w[1]));
        assert_eq!(cell.low[..8], [-0.5f32; 8]);
    }

    #[test]
    fn empty_raster_knows_no_ground_and_merge_takes_minima() {
        let mut a = LowRaster::new([0.0, 0.0], [3.0, 3.0], 1.0, 0.5);
        assert_eq!(a.ground_at(1.5, 1.5), None);
        assert!(!a.is_ground(1.5, 1.5, 0.0, 0.3));
        let mut b = a.clone();
        a.add(0.5, 0.5, 2.0);
        b.add(0.5, 0.5, 1.0);
        b.add(1.5, 0.5, 1.5);
        a.merge(&b);
        assert_eq!(a.ground_at(1.5, 1.5), Some(1.5));
        // points outside the grid are ignored and have no ground
        a.add(-5.0, -5.0, 0.0);
        assert_eq!(a.ground_at(0.0, 0.0), Some(1.5));
        assert_eq!(a.ground_at(-5.0, -5.0), None);
        let huge = LowRaster::new([0.0, 0.0], [1.0e5, 1.0e5], 0.5, 0.0);
        assert!(huge.dims[0] * huge.dims[1] <= MAX_CELLS);
        assert!(huge.tiles.iter().all(Option::is_none));
        assert!(LocalGroundParams {
            cell_m: 0.0,
            ..Default::default()
        }
        .check()
        .is_err());
    }
}

//! The local ground of a finished [`LowRaster`] as one height per cell, for the many
//! point-by-point tests that follow the read.
//!
//! [`LowRaster::ground_at`] looks at the 3 × 3 cells around a point every time it is asked
//! (nine tile look-ups and nine low-quantile ranks). Once the raster is complete (after the
//! read), [`GroundSurface`] does that work once per cell: the same second-lowest low height,
//! stored as the `f32` offset it was kept as, so [`GroundSurface::ground_at`] and
//! [`GroundSurface::is_ground`] give exactly the answers of the raster's own methods.

use super::LowRaster;
use rayon::prelude::*;

/// The local ground height of every cell of a [`LowRaster`] (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct GroundSurface {
    origin: [f64; 2],
    cell_m: f64,
    dims: [usize; 2],
    /// Heights are stored as f32 offsets from this height, metres.
    z0: f64,
    /// Per cell (row j, column i at `j * dims[0] + i`): the second-lowest low height of its
    /// 3 × 3 neighbourhood relative to `z0`, metres; infinite where there is none.
    ground: Vec<f32>,
}

impl GroundSurface {
    /// The local ground of every cell of `raster` (rows in parallel).
    pub fn of(raster: &LowRaster) -> GroundSurface {
        let [nx, ny] = raster.dims;
        let mut ground = vec![f32::INFINITY; nx * ny];
        // (a raster over an extent too large for its cells has no cells: `nx` is 0)
        ground
            .par_chunks_mut(nx.max(1))
            .enumerate()
            .for_each(|(j, row)| {
                for (i, g) in row.iter_mut().enumerate() {
                    // the raster's low heights are f32 offsets widened to f64 (or infinite), so
                    // narrowing back is exact
                    *g = raster.ground_offset(i, j) as f32;
                }
            });
        GroundSurface {
            origin: raster.origin,
            cell_m: raster.cell_m,
            dims: raster.dims,
            z0: raster.z0,
            ground,
        }
    }

    /// The local ground height under (x, y), metres: [`LowRaster::ground_at`] of the raster
    /// this was made from.
    #[inline]
    pub fn ground_at(&self, x: f64, y: f64) -> Option<f64> {
        let fx = (x - self.origin[0]) / self.cell_m;
        let fy = (y - self.origin[1]) / self.cell_m;
        if !(fx >= 0.0 && fy >= 0.0) {
            return None;
        }
        let (i, j) = (fx as usize, fy as usize);
        if i >= self.dims[0] || j >= self.dims[1] {
            return None;
        }
        let g = f64::from(self.ground[j * self.dims[0] + i]);
        g.is_finite().then_some(self.z0 + g)
    }

    /// Whether a point at (x, y, z) is less than `min_height_m` above the local ground (false
    /// where there is no ground): [`LowRaster::is_ground`] of the raster this was made from.
    #[inline]
    pub fn is_ground(&self, x: f64, y: f64, z: f64, min_height_m: f64) -> bool {
        self.ground_at(x, y).is_some_and(|g| z - g < min_height_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_raster_without_cells_gives_a_surface_without_ground() {
        // an extent of ±1e308 (a hostile polygon) leaves the raster no cells
        let r = LowRaster::new([-1e308, -1e308], [1e308, 1e308], 1.0, 0.0);
        let s = GroundSurface::of(&r);
        assert_eq!(s.ground_at(0.0, 0.0), r.ground_at(0.0, 0.0));
        assert!(!s.is_ground(0.0, 0.0, 0.0, 0.3));
    }

    #[test]
    fn surface_answers_as_the_raster_everywhere() {
        // a sloping field with a gap, a pit and two tiles' worth of cells
        let mut r = LowRaster::new([0.0, 0.0], [90.0, 20.0], 1.0, 5.0);
        for k in 0..20_000u32 {
            let x = f64::from(k % 400) * 0.225 + 0.05;
            let y = f64::from(k / 400) * 0.4 + 0.03;
            if (30.0..34.0).contains(&x) && y < 6.0 {
                continue; // no points here: no ground
            }
            let z = 5.0 + 0.07 * x + f64::from(k % 13) * 0.11;
            r.add(x, y, z);
        }
        r.add(50.5, 10.5, 1.0);
        let s = GroundSurface::of(&r);
        let mut some = 0;
        let mut none = 0;
        for a in -20..1900 {
            for b in (-10..450).step_by(7) {
                let (x, y) = (f64::from(a) * 0.05, f64::from(b) * 0.05);
                let got = s.ground_at(x, y);
                assert_eq!(
                    got.map(f64::to_bits),
                    r.ground_at(x, y).map(f64::to_bits),
                    "at {x}, {y}"
                );
                if got.is_some() {
                    some += 1;
                } else {
                    none += 1;
                }
                for z in [5.0, 6.3, 8.0] {
                    assert_eq!(s.is_ground(x, y, z, 0.3), r.is_ground(x, y, z, 0.3));
                }
            }
        }
        assert!(
            some > 1000 && none > 100,
            "{some} with ground, {none} without"
        );
        for (x, y) in [
            (f64::NAN, 1.0),
            (1.0, f64::INFINITY),
            (-1.0, 3.0),
            (1e300, 2.0),
        ] {
            assert_eq!(s.ground_at(x, y), None);
            assert_eq!(r.ground_at(x, y), None);
        }
    }
}

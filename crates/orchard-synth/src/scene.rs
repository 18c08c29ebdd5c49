//! Scene geometry shared by all tiles: the local frame, ground surface, hedge envelope, leaf
//! density field, camera view directions, the tile layout and colours.
//!
//! Local frame: `u` metres along the rows from the origin, `v` metres across (row `r` at
//! `v = r × row_spacing`), heights are world heights (metres). Hedge-local coordinates are
//! `(u, w = v − v_row, h = z − ground(u, v_row))`.

use super::noise::{noise2, noise3};
use super::SynthParams;

/// The scene-wide geometry derived from the parameters.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The parameters.
    pub p: SynthParams,
    cos_a: f64,
    sin_a: f64,
}

/// One tile: a block of trees plus the buffer position after it, one row, its half alleys.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TileSpec {
    /// Tile number in generation order (row-major).
    pub index: usize,
    /// Row number, from 0.
    pub row: usize,
    /// Block number within the row, from 0.
    pub block: usize,
    /// Along-row range of the tile (ground and hedge), metres.
    pub u_range: [f64; 2],
    /// Across-row range of the tile's ground, metres (absolute v).
    pub v_range: [f64; 2],
    /// v of the row centre line.
    pub v_row: f64,
    /// u of the first tree of the block.
    pub first_tree_u: f64,
    /// Number of tree positions in the tile (block trees + 1 buffer).
    pub positions: usize,
    /// Along-row range of the block polygon.
    pub block_u: [f64; 2],
    /// Across-row half-width of the block polygon, metres.
    pub block_half_width: f64,
}

/// The 18 view directions (unit vectors from the scene towards the camera) in (u, v, up).
pub fn view_directions() -> Vec<[f64; 3]> {
    let mut d = Vec::with_capacity(18);
    for side in [1.0f64, -1.0] {
        for el_deg in [25.0f64, 45.0, 70.0] {
            for az_deg in [-35.0f64, 0.0, 35.0] {
                let (el, az) = (el_deg.to_radians(), az_deg.to_radians());
                d.push([el.cos() * az.sin(), side * el.cos() * az.cos(), el.sin()]);
            }
        }
    }
    d
}

impl Scene {
    /// The scene of the given parameters (assumed checked).
    pub fn new(p: &SynthParams) -> Self {
        Scene {
            p: p.clone(),
            cos_a: p.row_angle_rad.cos(),
            sin_a: p.row_angle_rad.sin(),
        }
    }

    /// World easting/northing of local (u, v).
    #[inline]
    pub fn to_world(&self, u: f64, v: f64) -> (f64, f64) {
        (
            self.p.origin_e + u * self.cos_a - v * self.sin_a,
            self.p.origin_n + u * self.sin_a + v * self.cos_a,
        )
    }

    /// Ground height at local (u, v), metres: a slope plus two undulations and microrelief.
    #[inline]
    pub fn ground_z(&self, u: f64, v: f64) -> f64 {
        self.p.ground_z0
            + 0.012 * u
            + 0.02 * v
            + 0.25 * (u / 7.3).sin() * (v / 5.1).cos()
            + 0.08 * (u / 2.9 + v / 3.7).sin()
            + 0.03 * (noise2(u, v, 0.8, self.p.seed ^ 0x51) - 0.5)
    }

    /// Canopy top height above ground at u in row `row`.
    #[inline]
    pub fn canopy_top(&self, u: f64, row: usize) -> f64 {
        let r = row as f64;
        self.p.canopy_top_m + 0.15 * (u * 1.1 + r * 2.3).sin() + 0.08 * (u * 3.7 + r).sin()
    }

    /// Hedge half-width at (u, h) in `row`; 0 outside the canopy's height range.
    #[inline]
    pub fn half_width(&self, u: f64, h: f64, row: usize) -> f64 {
        let hb = self.p.canopy_bottom_m;
        let ht = self.canopy_top(u, row);
        if h < hb || h > ht {
            return 0.0;
        }
        let t = (h - hb) / (ht - hb);
        let r = row as f64;
        let round_bottom = 0.55 + 0.45 * ((h - hb) / 0.3).min(1.0);
        let round_top = (1.0 - ((t - 0.85).max(0.0) / 0.15).powi(2))
            .max(0.0)
            .sqrt()
            .max(0.35);
        self.p.hedge_half_width_m
            * (1.0 - 0.45 * t * t)
            * round_bottom
            * round_top
            * (1.0 + 0.08 * (u * 2.3 + 1.7 * h + r).sin() + 0.05 * (u * 6.1 + r * 0.7).sin())
    }

    /// True when hedge-local (u, w, h) is inside the canopy of `row`.
    #[inline]
    pub fn inside_hedge(&self, u: f64, w: f64, h: f64, row: usize, u_end: f64) -> bool {
        u >= -0.5 * self.p.tree_spacing_m && u <= u_end && w.abs() <= self.half_width(u, h, row)
    }

    /// Leaf density (optical depth per metre) at hedge-local (u, w, h) inside the canopy, for a
    /// block of leafiness `kappa`: clumped by 3D value noise on a 5 cm lattice, denser near the
    /// outside of the hedge.
    #[inline]
    pub fn leaf_density(&self, u: f64, w: f64, h: f64, kappa: f64, row: usize) -> f64 {
        let n = noise3([u, w, h], 0.05, self.p.seed ^ 0xA5A5 ^ (row as u64) << 40);
        let clump = ((n - 0.25) / 0.75).max(0.0) * 2.0;
        let hw = self.p.hedge_half_width_m;
        let shell = 0.7 + 0.6 * (w.abs() / hw).min(1.0);
        kappa * clump * shell
    }

    /// End of the hedge along u (last tile's end).
    pub fn row_end_u(&self) -> f64 {
        let pos = self.p.blocks_per_row * (self.p.trees_per_block + 1);
        (pos as f64 - 0.5) * self.p.tree_spacing_m
    }

    /// All tiles, row-major.
    pub fn tiles(&self) -> Vec<TileSpec> {
        let p = &self.p;
        let s = p.tree_spacing_m;
        let per = p.trees_per_block + 1;
        let mut out = Vec::new();
        for row in 0..p.rows {
            let v_row = row as f64 * p.row_spacing_m;
            for block in 0..p.blocks_per_row {
                let first = (block * per) as f64 * s;
                let mut u0 = first - 0.5 * s;
                let mut u1 = first + (per as f64 - 0.5) * s;
                if block == 0 {
                    u0 -= 2.0;
                }
                if block + 1 == p.blocks_per_row {
                    u1 += 2.0;
                }
                out.push(TileSpec {
                    index: out.len(),
                    row,
                    block,
                    u_range: [u0, u1],
                    v_range: [v_row - 0.5 * p.row_spacing_m, v_row + 0.5 * p.row_spacing_m],
                    v_row,
                    first_tree_u: first,
                    positions: per,
                    block_u: [
                        first - 0.48 * s,
                        first + (p.trees_per_block as f64 - 1.0) * s + 0.48 * s,
                    ],
                    block_half_width: (0.5 * p.row_spacing_m - 1.25)
                        .max(p.hedge_half_width_m + 0.5),
                });
            }
        }
        out
    }
}

/// HSV (each 0–1, hue wraps) to 16-bit RGB as 8-bit values × 257.
pub fn hsv_to_rgb16(h: f64, s: f64, v: f64) -> [u16; 3] {
    let h = h.rem_euclid(1.0) * 6.0;
    let s = s.clamp(0.0, 1.0);
    let v = v.clamp(0.0, 1.0);
    let i = h.floor();
    let f = h - i;
    let (p, q, t) = (v * (1.0 - s), v * (1.0 - s * f), v * (1.0 - s * (1.0 - f)));
    let (r, g, b) = match i as i32 {
        0 => (v, t, p),
        1 => (q, v, p),
        2 => (p, v, t),
        3 => (p, q, v),
        4 => (t, p, v),
        _ => (v, p, q),
    };
    let to16 = |c: f64| ((c * 255.0).round().clamp(0.0, 255.0) as u16) * 257;
    [to16(r), to16(g), to16(b)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use orchard_uav::colour::rgb_to_hsv;

    #[test]
    fn hsv_round_trip_and_views() {
        for &(h, s, v) in &[
            (0.99, 0.8, 0.5),
            (0.02, 0.6, 0.7),
            (0.25, 0.5, 0.4),
            (0.6, 0.3, 0.9),
        ] {
            let c = hsv_to_rgb16(h, s, v);
            let back = rgb_to_hsv(
                c[0] as f64 / 65535.0,
                c[1] as f64 / 65535.0,
                c[2] as f64 / 65535.0,
            );
            assert!(
                (back.h - h).abs() < 0.01 && (back.s - s).abs() < 0.01 && (back.v - v).abs() < 0.01
            );
            assert!(c.iter().all(|x| x % 257 == 0));
        }
        let d = view_directions();
        assert_eq!(d.len(), 18);
        for x in d {
            assert!(((x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt() - 1.0).abs() < 1e-12);
            assert!(x[2] > 0.4);
        }
    }

    #[test]
    fn tiles_cover_blocks_and_hedge_is_sane() {
        let p = SynthParams::preset(super::super::Preset::Medium);
        let sc = Scene::new(&p);
        let t = sc.tiles();
        assert_eq!(t.len(), 14);
        for w in t.windows(2) {
            assert!((w[0].u_range[1] - w[1].u_range[0]).abs() < 1e-9);
            assert!(w[0].block_u[1] < w[1].block_u[0]);
        }
        for tile in &t {
            assert!(tile.block_u[0] >= tile.u_range[0] && tile.block_u[1] <= tile.u_range[1]);
        }
        assert_eq!(sc.half_width(1.0, 0.3, 0), 0.0);
        let w = sc.half_width(1.0, 1.5, 0);
        assert!(w > 0.3 && w < 0.6, "{w}");
        let z = sc.ground_z(50.0, 3.0);
        assert!((35.0..40.0).contains(&z));
    }
}

//! Leaves and wood: rays cast into the hedge from its sides and top stop at the first leaf
//! (Beer–Lambert optical depth), fruit or central leader they meet; then the trunks, the red
//! tags hung on some trees and (harder flights) the low limbs.

use super::{dist_sq, gauss, wood, Fruit, FruitGrid, TileGen, TilePoints, MARGIN};
use crate::labels;
use crate::mix_seed;
use crate::noise::noise3;
use crate::scene::hsv_to_rgb16;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// What a leaf ray reads: the tile, its fruits and the seed of the red-leaf pattern.
struct Canopy<'g, 'a> {
    g: &'g TileGen<'a>,
    fruits: &'g [Fruit],
    grid: &'g FruitGrid,
    red_seed: u64,
}

impl Canopy<'_, '_> {
    /// Marches a ray from `start` along `d` (hedge-local, 1 cm steps, at most `max_len`
    /// metres) and adds the point it stops at: a leaf once the drawn optical depth is reached
    /// (tinted near a fruit), wood on a central leader, nothing on a fruit.
    fn leaf(
        &self,
        pts: &mut TilePoints,
        rng: &mut ChaCha8Rng,
        start: [f64; 3],
        d: [f64; 3],
        max_len: f64,
    ) {
        let (g, ctx, spec, s) = (self.g, &self.g.ctx, &self.g.ctx.spec, self.g.s);
        let (fruits, grid, red_seed) = (self.fruits, self.grid, self.red_seed);
        let e = -(rng.gen::<f64>().max(1e-12)).ln();
        let mut tau = 0.0;
        let mut t = 0.0;
        while t < max_len {
            let x = [
                start[0] + d[0] * t,
                start[1] + d[1] * t,
                start[2] + d[2] * t,
            ];
            let hw = ctx.hw(x[0], x[2]);
            let inside = x[1].abs() <= hw;
            let mut bleed: Option<(f64, [f64; 3])> = None;
            for &fi in grid.query(x) {
                let f = &fruits[fi as usize];
                let dd = dist_sq(&x, &f.c).sqrt();
                if dd < f.r {
                    return; // a fruit is the first thing seen here
                }
                let delta = dd - f.r;
                if delta < MARGIN && bleed.is_none_or(|b| delta < b.0) {
                    bleed = Some((delta, [x[0], x[1], x[2]]));
                }
            }
            // central leader at each tree position
            let k = ((x[0] - spec.first_tree_u) / s).round();
            let near_tree = (x[0] - (spec.first_tree_u + k * s)).abs() < 0.035;
            if near_tree && x[1].abs() < 0.03 && x[2] < ctx.sc.canopy_top(x[0], spec.row) - 0.2 {
                let world = [x[0], spec.v_row + x[1], x[2] + g.gz_row(x[0])];
                let rgb = wood::bark_rgb(g, rng, k as i64);
                pts.push(g.jitter(rng, world), rgb, labels::WOOD);
                return;
            }
            if inside {
                tau += ctx.rho(x) * 0.01;
                if tau >= e {
                    let depth_in = (hw - x[1].abs()).max(0.0);
                    let red = noise3(x, 0.03, red_seed) > 0.93
                        && crate::noise::hash3(
                            (x[0] / 0.03).floor() as i64,
                            (x[1] / 0.03).floor() as i64,
                            (x[2] / 0.03).floor() as i64,
                            red_seed,
                        ) < 0.08;
                    let (mut rgb, label) = if red {
                        (
                            hsv_to_rgb16(
                                0.985 + 0.01 * gauss(rng),
                                rng.gen_range(0.5..0.65),
                                rng.gen_range(0.3..0.42),
                            ),
                            labels::RED_LEAF,
                        )
                    } else {
                        let nh = noise3(x, 0.1, red_seed ^ 3);
                        (
                            hsv_to_rgb16(
                                0.2 + 0.1 * nh + 0.01 * gauss(rng),
                                rng.gen_range(0.35..0.65),
                                rng.gen_range(0.15..0.45) * (-depth_in / 0.3).exp(),
                            ),
                            labels::LEAF,
                        )
                    };
                    if let Some((delta, _)) = bleed {
                        let wgt = 0.7 * (1.0 - delta / MARGIN);
                        let red_c = hsv_to_rgb16(0.99, 0.6, 0.38);
                        for c in 0..3 {
                            rgb[c] = ((rgb[c] as f64) * (1.0 - wgt) + red_c[c] as f64 * wgt).round()
                                as u16;
                        }
                    }
                    let world = [x[0], spec.v_row + x[1], x[2] + g.gz_row(x[0])];
                    pts.push(g.jitter(rng, world), rgb, label);
                    return;
                }
            }
            t += 0.01;
        }
    }
}

/// Adds the leaf, wood, trunk and tag points of the tile from its canopy seed.
pub(super) fn canopy_points(g: &TileGen, fruits: &[Fruit], grid: &FruitGrid, pts: &mut TilePoints) {
    let (ctx, sc, spec, p) = (&g.ctx, g.ctx.sc, &g.ctx.spec, &g.ctx.sc.p);
    let (s, hb, dens_leaf) = (g.s, g.hb, g.dens_leaf);
    let red_seed = mix_seed(p.seed, &[spec.index as u64, 7]);
    let canopy = Canopy {
        g,
        fruits,
        grid,
        red_seed,
    };
    let hedge_u = [
        spec.u_range[0].max(-0.5 * s),
        spec.u_range[1].min(ctx.u_end),
    ];
    let top_max = p.canopy_top_m + 0.25;
    let side_area = (hedge_u[1] - hedge_u[0]) * (top_max - hb);
    let n_side = (side_area * dens_leaf).round() as usize;
    let mut lrng = g.seed(4);
    for side in [1.0f64, -1.0] {
        for _ in 0..n_side {
            let u = lrng.gen_range(hedge_u[0]..hedge_u[1]);
            let h = lrng.gen_range(hb..top_max);
            let hw = ctx.hw(u, h);
            if hw <= 0.0 {
                continue;
            }
            canopy.leaf(
                pts,
                &mut lrng,
                [u, side * hw, h],
                [0.0, -side, 0.0],
                2.0 * hw,
            );
        }
    }
    // top
    let top_area = (hedge_u[1] - hedge_u[0]) * 2.0 * p.hedge_half_width_m * 0.6;
    let n_top = (top_area * dens_leaf).round() as usize;
    for _ in 0..n_top {
        let u = lrng.gen_range(hedge_u[0]..hedge_u[1]);
        let top = sc.canopy_top(u, spec.row) - 0.005;
        let hw = ctx.hw(u, top - 0.05);
        let w = lrng.gen_range(-1.0..1.0) * hw;
        canopy.leaf(pts, &mut lrng, [u, w, top], [0.0, 0.0, -1.0], 1.0);
    }
    trunk_points(g, &mut lrng, pts);
    tag_points(g, &mut lrng, pts);
    wood::limb_points(g, pts);
}

/// Adds the bark points of the trunks below the canopy.
fn trunk_points(g: &TileGen, lrng: &mut ChaCha8Rng, pts: &mut TilePoints) {
    let (ctx, spec) = (&g.ctx, &g.ctx.spec);
    let (s, hb, dens_leaf) = (g.s, g.hb, g.dens_leaf);
    let r_t = 0.045;
    for k in 0..spec.positions {
        let u_k = spec.first_tree_u + k as f64 * s;
        if u_k > ctx.u_end {
            continue;
        }
        let height = hb + 0.1;
        let n = (std::f64::consts::TAU * r_t * height * dens_leaf).round() as usize;
        for _ in 0..n {
            let phi = lrng.gen_range(0.0..std::f64::consts::TAU);
            if phi.sin().abs() < 0.3 {
                continue;
            }
            let h = lrng.gen_range(0.0..height);
            let u = u_k + r_t * phi.cos();
            let world = [u, spec.v_row + r_t * phi.sin(), h + g.gz_row(u_k)];
            let rgb = wood::bark_rgb(g, lrng, k as i64);
            pts.push(g.jitter(lrng, world), rgb, labels::WOOD);
        }
    }
}

/// Adds the red tags hung on a quarter of the trees.
fn tag_points(g: &TileGen, lrng: &mut ChaCha8Rng, pts: &mut TilePoints) {
    let (ctx, spec, p) = (&g.ctx, &g.ctx.spec, &g.ctx.sc.p);
    let (s, dens_apple) = (g.s, g.dens_apple);
    for t in 0..p.trees_per_block {
        if lrng.gen::<f64>() >= 0.25 {
            continue;
        }
        let u0 = spec.first_tree_u + t as f64 * s + lrng.gen_range(-0.25..0.25);
        let h0 = lrng.gen_range(1.0..2.0);
        let side = if lrng.gen::<bool>() { 1.0 } else { -1.0 };
        let hw = ctx.hw(u0, h0);
        let n = (0.04 * 0.07 * dens_apple).round() as usize;
        for _ in 0..n {
            let u = u0 + lrng.gen_range(-0.02..0.02);
            let h = h0 + lrng.gen_range(-0.035..0.035);
            let world = [u, spec.v_row + side * (hw + 0.01), h + g.gz_row(u)];
            let rgb = hsv_to_rgb16(
                0.995 + 0.008 * gauss(lrng),
                lrng.gen_range(0.8..0.9),
                lrng.gen_range(0.55..0.7),
            );
            pts.push(g.jitter(lrng, world), rgb, labels::TAG);
        }
    }
}

//! Fruit placement: the harvest apples (single or in clumps) spread over the block's trees
//! until the tile's target yield is reached, then the crabapples on the pollinator positions.
//! No two fruits overlap.

use super::{dist_sq, gauss, norm, unit, Fruit, TileApple, TileGen};
use crate::occlusion::fruit_depth;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;

/// The fruits placed so far, binned in 12 cm cells for the overlap test, and the harvest
/// apples among them.
#[derive(Default)]
struct Placed {
    fruits: Vec<Fruit>,
    bins: HashMap<(i64, i64, i64), Vec<usize>>,
    apples: Vec<TileApple>,
}

impl Placed {
    /// The 12 cm bin of a hedge-local centre.
    fn bin(c: [f64; 3]) -> (i64, i64, i64) {
        (
            (c[0] / 0.12).floor() as i64,
            (c[1] / 0.12).floor() as i64,
            (c[2] / 0.12).floor() as i64,
        )
    }

    /// True when a sphere of radius `r` at `c` keeps 0.5 mm from every placed fruit.
    fn free(&self, c: [f64; 3], r: f64) -> bool {
        let b = Self::bin(c);
        for i in -1..=1 {
            for j in -1..=1 {
                for k in -1..=1 {
                    if let Some(list) = self.bins.get(&(b.0 + i, b.1 + j, b.2 + k)) {
                        for &fi in list {
                            let f = &self.fruits[fi];
                            let m = f.r + r + 0.0005;
                            if dist_sq(&f.c, &c) < m * m {
                                return false;
                            }
                        }
                    }
                }
            }
        }
        true
    }

    /// Adds a fruit and bins it.
    fn insert(&mut self, f: Fruit) {
        let c = f.c;
        self.fruits.push(f);
        self.bins
            .entry(Self::bin(c))
            .or_default()
            .push(self.fruits.len() - 1);
    }

    /// Adds a harvest apple (its mass drawn from the cultivar's density); returns the mass, kg.
    fn add_apple(
        &mut self,
        g: &TileGen,
        c: [f64; 3],
        r: f64,
        side: f64,
        depth: f64,
        rng: &mut ChaCha8Rng,
    ) -> f64 {
        let p = &g.ctx.sc.p;
        let m = 4.0 / 3.0
            * std::f64::consts::PI
            * r.powi(3)
            * g.cult.density_kg_m3
            * (1.0 + p.density_scatter * gauss(rng)).max(0.5);
        let z = c[2] + g.gz_row(c[0]);
        self.insert(Fruit {
            c,
            r,
            z,
            side,
            depth,
            apple: Some(self.apples.len()),
        });
        self.apples.push(TileApple {
            centre: [c[0], g.ctx.spec.v_row + c[1], z],
            radius_m: r,
            visible_fraction: 0.0,
            n_points: 0,
            mass_kg: m,
        });
        m
    }
}

/// Places the tile's fruits from its placement seed; returns the fruits, the harvest apples
/// (tile-local index = position) and the number of crabapples.
pub(super) fn place_fruits(g: &TileGen) -> (Vec<Fruit>, Vec<TileApple>, usize) {
    let mut rng = g.seed(2);
    let mut set = Placed::default();
    place_apples(g, &mut rng, &mut set);
    let crab = place_crabapples(g, &mut rng, &mut set);
    (set.fruits, set.apples, crab)
}

/// Places harvest apples on the block's trees (weighted at random) until the target yield or
/// 200 000 attempts; each may start a clump.
fn place_apples(g: &TileGen, rng: &mut ChaCha8Rng, set: &mut Placed) {
    let (ctx, sc, spec, traits) = (&g.ctx, g.ctx.sc, &g.ctx.spec, &g.ctx.traits);
    let p = &sc.p;
    let (s, hb) = (g.s, g.hb);
    let block_trees: Vec<usize> = (0..p.trees_per_block)
        .filter(|t| !traits.pollinators.contains(t))
        .collect();
    let tree_w: Vec<f64> = block_trees
        .iter()
        .map(|_| rng.gen_range(0.5..1.5))
        .collect();
    let w_sum: f64 = tree_w.iter().sum();
    let mut mass = 0.0;
    let mut attempts = 0;
    let bu = spec.block_u;
    while mass < traits.target_yield_kg && attempts < 200_000 && !block_trees.is_empty() {
        attempts += 1;
        let mut pick = rng.gen::<f64>() * w_sum;
        let mut tree = block_trees[0];
        for (t, w) in block_trees.iter().zip(&tree_w) {
            if pick < *w {
                tree = *t;
                break;
            }
            pick -= w;
        }
        let r = g.radius(rng);
        let u_t = spec.first_tree_u + tree as f64 * s;
        let u = (u_t + 0.22 * gauss(rng)).clamp(bu[0] + r, bu[1] - r);
        let top = sc.canopy_top(u, spec.row);
        let h = (1.75 + 0.5 * gauss(rng)).clamp(hb + 0.12 + r, top - 0.08 - r);
        let side = if rng.gen::<bool>() { 1.0 } else { -1.0 };
        let hw = ctx.hw(u, h);
        if hw < 2.0 * r {
            continue;
        }
        let depth = fruit_depth(&traits.occlusion, rng, r, hw);
        let c = [u, side * (hw - depth), h];
        if !set.free(c, r) {
            continue;
        }
        let first = set.fruits.len();
        mass += set.add_apple(g, c, r, side, depth, rng);
        if rng.gen::<f64>() < p.clump_probability {
            grow_clump(g, rng, set, first, &mut mass);
        }
    }
}

/// Adds 1–3 apples touching the clump that starts with fruit `first` (12 tries each), adding
/// their masses to `mass`.
fn grow_clump(g: &TileGen, rng: &mut ChaCha8Rng, set: &mut Placed, first: usize, mass: &mut f64) {
    let (ctx, bu, hb) = (&g.ctx, g.ctx.spec.block_u, g.hb);
    let mut clump = vec![first];
    let extra = rng.gen_range(1..=3);
    for _ in 0..extra {
        for _try in 0..12 {
            let m = set.fruits[clump[rng.gen_range(0..clump.len())]];
            let mut d = unit(rng);
            d[2] = d[2].clamp(-0.8, 0.3);
            let d = norm(d);
            let r2 = g.radius(rng);
            let gap = m.r + r2 + rng.gen_range(0.0006..0.002);
            let c2 = [
                m.c[0] + d[0] * gap,
                m.c[1] + d[1] * gap,
                m.c[2] + d[2] * gap,
            ];
            if c2[0] < bu[0] + r2 || c2[0] > bu[1] - r2 {
                continue;
            }
            let hw2 = ctx.hw(c2[0], c2[2]);
            if hw2 <= 0.0 || c2[1].abs() > hw2 + 0.5 * r2 || c2[2] < hb + r2 || !set.free(c2, r2) {
                continue;
            }
            clump.push(set.fruits.len());
            let depth2 = hw2 - c2[1].abs();
            *mass += set.add_apple(g, c2, r2, c2[1].signum(), depth2, rng);
            break;
        }
    }
}

/// Places 120–250 crabapples, in spurs of 3–6, on each pollinator position; returns how many.
fn place_crabapples(g: &TileGen, rng: &mut ChaCha8Rng, set: &mut Placed) -> usize {
    let (ctx, sc, spec, traits) = (&g.ctx, g.ctx.sc, &g.ctx.spec, &g.ctx.traits);
    let p = &sc.p;
    let (s, hb) = (g.s, g.hb);
    let mut crab = 0;
    for &pos in &traits.pollinators {
        let u_t = spec.first_tree_u + pos as f64 * s;
        let n_fruit = rng.gen_range(120..250);
        let mut placed = 0;
        let mut tries = 0;
        while placed < n_fruit && tries < 20 * n_fruit {
            tries += 1;
            let u = u_t + (0.2 * gauss(rng)).clamp(-0.4, 0.4);
            let top = sc.canopy_top(u, spec.row);
            let h = rng.gen_range(hb + 0.2..top - 0.1);
            let side = if rng.gen::<bool>() { 1.0 } else { -1.0 };
            let hw = ctx.hw(u, h);
            if hw < 0.05 {
                continue;
            }
            let depth = (-(rng.gen::<f64>().max(1e-12)).ln() * 0.05).min(hw - 0.02);
            let spur = [u, side * (hw - depth), h];
            for _ in 0..rng.gen_range(3..7) {
                let r = (p.crabapple_radius_m * (1.0 + 0.15 * gauss(rng)))
                    .clamp(0.5 * p.crabapple_radius_m, 1.6 * p.crabapple_radius_m);
                let d = unit(rng);
                let c = [
                    spur[0] + d[0] * 0.03,
                    spur[1] + d[1] * 0.03,
                    spur[2] + d[2] * 0.03 - 0.01,
                ];
                if set.free(c, r) {
                    let z = c[2] + g.gz_row(c[0]);
                    set.insert(Fruit {
                        c,
                        r,
                        z,
                        side,
                        depth,
                        apple: None,
                    });
                    placed += 1;
                    crab += 1;
                }
            }
        }
    }
    crab
}

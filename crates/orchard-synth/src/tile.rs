//! One tile of the orchard (a block of trees, its buffer position and half of each alley),
//! generated from its own seed: fruit placement, visibility, points, colours, labels.
//! See the module docs of [`crate`] for the model.

use super::labels::{self, APPLE_BASE};
use super::mix_seed;
use super::noise::{fast_floor, noise2, noise3};
use super::occlusion::{fruit_depth, occlusion_traits, OcclusionTraits};
use super::scene::{hsv_to_rgb16, view_directions, Scene, TileSpec};
use orchard_core::random::standard_normal_floored as gauss;
use orchard_spatial::neighbours::dist_sq;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::collections::HashMap;

/// What makes one block different from the others (sampled per tile).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TileTraits {
    /// Apple surface point density, points/cm² (the block's reconstruction quality).
    pub apple_density_per_cm2: f64,
    /// Position noise sd, metres.
    pub noise_sd_m: f64,
    /// Leaf extinction, optical depth per metre of canopy.
    pub leafiness_per_m: f64,
    /// Target yield the apples were placed for, kg.
    pub target_yield_kg: f64,
    /// Index into the cultivar list.
    pub cultivar: usize,
    /// Tree positions in the tile (0-based; the last is the buffer) that are crabapples.
    pub pollinators: Vec<usize>,
    /// The tile got the superimposed shifted copy.
    pub shifted: bool,
    /// How fruit is spread through the canopy's depth (and the leafiness, when spread).
    pub occlusion: OcclusionTraits,
}

/// An apple of the harvest, as generated (world coordinates except u/v in the local frame).
#[derive(Debug, Clone, PartialEq)]
pub struct TileApple {
    /// Centre in the local frame: u, v (absolute), world height z.
    pub centre: [f64; 3],
    /// Radius, metres.
    pub radius_m: f64,
    /// Share of the sphere surface seen from ≥ 2 views.
    pub visible_fraction: f64,
    /// Points of this apple in the cloud (label = APPLE_BASE + id).
    pub n_points: u32,
    /// Mass, kg (volume × cultivar density × (1 + scatter)).
    pub mass_kg: f64,
}

/// Points of a tile in the local frame (u, v absolute, z world).
#[derive(Debug, Clone, Default)]
pub struct TilePoints {
    /// Along-row coordinate, metres.
    pub u: Vec<f64>,
    /// Across-row coordinate, metres.
    pub v: Vec<f64>,
    /// World height, metres.
    pub z: Vec<f64>,
    /// 16-bit colour.
    pub rgb: Vec<[u16; 3]>,
    /// Truth label per point (apple points carry `APPLE_BASE + tile-local apple index` until
    /// the orchard renumbers them).
    pub label: Vec<u32>,
}

impl TilePoints {
    fn push(&mut self, p: [f64; 3], rgb: [u16; 3], label: u32) {
        self.u.push(p[0]);
        self.v.push(p[1]);
        self.z.push(p[2]);
        self.rgb.push(rgb);
        self.label.push(label);
    }
    /// Number of points.
    pub fn len(&self) -> usize {
        self.u.len()
    }
    /// True when there is no point.
    pub fn is_empty(&self) -> bool {
        self.u.is_empty()
    }
}

/// Everything one tile produced.
#[derive(Debug, Clone)]
pub struct TileResult {
    /// The tile.
    pub spec: TileSpec,
    /// Its block's traits.
    pub traits: TileTraits,
    /// Its points.
    pub points: TilePoints,
    /// Its harvest apples (tile-local index = position in this vector).
    pub apples: Vec<TileApple>,
    /// Crabapple fruits generated.
    pub crabapples: usize,
    /// Fallen apples generated.
    pub fallen_apples: usize,
}

#[derive(Debug, Clone, Copy)]
struct Fruit {
    /// Hedge-local centre (u, w, h).
    c: [f64; 3],
    r: f64,
    /// World height of the centre.
    z: f64,
    side: f64,
    depth: f64,
    apple: Option<usize>,
}

/// Fruits binned in 4 cm cells over the tile's hedge box, each fruit listed in every cell its
/// sphere (+ 3 cm margin, for colour bleeding) touches.
struct FruitGrid {
    o: [f64; 3],
    n: [usize; 3],
    start: Vec<u32>,
    items: Vec<u32>,
}

const CELL: f64 = 0.04;
const MARGIN: f64 = 0.03;

impl FruitGrid {
    fn new(fruits: &[Fruit], u_range: [f64; 2], half: f64, top: f64) -> Self {
        let o = [u_range[0] - 0.2, -half - 0.2, -0.2];
        let ext = [u_range[1] - u_range[0] + 0.4, 2.0 * half + 0.4, top + 0.4];
        let n = [
            (ext[0] / CELL).ceil() as usize + 1,
            (ext[1] / CELL).ceil() as usize + 1,
            (ext[2] / CELL).ceil() as usize + 1,
        ];
        let total = n[0] * n[1] * n[2];
        let mut count = vec![0u32; total + 1];
        let cells_of = |f: &Fruit, mut g: Box<dyn FnMut(usize) + '_>| {
            let lo: Vec<i64> = (0..3)
                .map(|k| ((f.c[k] - f.r - MARGIN - o[k]) / CELL).floor() as i64)
                .collect();
            let hi: Vec<i64> = (0..3)
                .map(|k| ((f.c[k] + f.r + MARGIN - o[k]) / CELL).floor() as i64)
                .collect();
            for i in lo[0].max(0)..=hi[0].min(n[0] as i64 - 1) {
                for j in lo[1].max(0)..=hi[1].min(n[1] as i64 - 1) {
                    for k in lo[2].max(0)..=hi[2].min(n[2] as i64 - 1) {
                        g((i as usize * n[1] + j as usize) * n[2] + k as usize);
                    }
                }
            }
        };
        for f in fruits {
            cells_of(f, Box::new(|c| count[c + 1] += 1));
        }
        for i in 0..total {
            count[i + 1] += count[i];
        }
        let mut fill = count.clone();
        let mut items = vec![0u32; count[total] as usize];
        for (fi, f) in fruits.iter().enumerate() {
            cells_of(
                f,
                Box::new(|c| {
                    items[fill[c] as usize] = fi as u32;
                    fill[c] += 1;
                }),
            );
        }
        FruitGrid {
            o,
            n,
            start: count,
            items,
        }
    }

    #[inline]
    fn query(&self, x: [f64; 3]) -> &[u32] {
        let mut idx = [0usize; 3];
        for k in 0..3 {
            let c = fast_floor((x[k] - self.o[k]) * (1.0 / CELL));
            if c < 0 || c >= self.n[k] as i64 {
                return &[];
            }
            idx[k] = c as usize;
        }
        let cell = (idx[0] * self.n[1] + idx[1]) * self.n[2] + idx[2];
        &self.items[self.start[cell] as usize..self.start[cell + 1] as usize]
    }
}

/// Standard normal truncated at ±4.
fn gauss4(rng: &mut ChaCha8Rng) -> f64 {
    loop {
        let g = gauss(rng);
        if g.abs() <= 4.0 {
            return g;
        }
    }
}

fn unit(rng: &mut ChaCha8Rng) -> [f64; 3] {
    let z: f64 = rng.gen_range(-1.0..1.0);
    let phi: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
    let s = (1.0 - z * z).max(0.0).sqrt();
    [s * phi.cos(), s * phi.sin(), z]
}

fn norm(v: [f64; 3]) -> [f64; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / l, v[1] / l, v[2] / l]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

struct Ctx<'a> {
    sc: &'a Scene,
    spec: TileSpec,
    traits: TileTraits,
    views: Vec<[f64; 3]>,
    u_end: f64,
    env_half: f64,
    env_top: f64,
    hw_u0: f64,
    hw_nu: usize,
    hw_nh: usize,
    hw_table: Vec<f32>,
}

impl Ctx<'_> {
    /// Hedge half-width from the tile's 1 cm table (nearest cell), 0 outside the hedge.
    #[inline]
    fn hw(&self, u: f64, h: f64) -> f64 {
        if u < -0.5 * self.sc.p.tree_spacing_m || u > self.u_end {
            return 0.0;
        }
        let i = fast_floor((u - self.hw_u0) * 100.0 + 0.5);
        let j = fast_floor(h * 100.0 + 0.5);
        if i < 0 || j < 0 || i >= self.hw_nu as i64 || j >= self.hw_nh as i64 {
            return 0.0;
        }
        self.hw_table[i as usize * self.hw_nh + j as usize] as f64
    }

    #[inline]
    fn rho(&self, x: [f64; 3]) -> f64 {
        self.sc
            .leaf_density(x[0], x[1], x[2], self.traits.leafiness_per_m, self.spec.row)
    }

    /// March from `start` along `d` (hedge-local); true when the ray leaves the canopy region
    /// with leaf optical depth < 1 and without entering another fruit.
    fn ray_free(
        &self,
        start: [f64; 3],
        d: [f64; 3],
        fruits: &[Fruit],
        grid: &FruitGrid,
        me: usize,
    ) -> bool {
        const STEP: f64 = 0.01;
        let mut tau = 0.0;
        let mut x = [
            start[0] + d[0] * 0.002,
            start[1] + d[1] * 0.002,
            start[2] + d[2] * 0.002,
        ];
        for _ in 0..400 {
            if x[1].abs() > self.env_half || x[2] > self.env_top || x[2] < 0.0 {
                return !self.neighbour_blocks(x, d);
            }
            let hw = self.hw(x[0], x[2]);
            if x[1].abs() <= hw {
                tau += self.rho(x) * STEP;
                if tau > 1.0 {
                    return false;
                }
            }
            for &fi in grid.query(x) {
                let f = &fruits[fi as usize];
                if fi as usize != me && dist_sq(&x, &f.c) < f.r * f.r {
                    return false;
                }
            }
            x = [x[0] + d[0] * STEP, x[1] + d[1] * STEP, x[2] + d[2] * STEP];
        }
        true
    }

    /// True when a ray that left this hedge at `x` (hedge-local) towards `d` runs into the
    /// neighbouring row's hedge (modelled as a wall of the nominal canopy height): low oblique
    /// views across an alley are cut off by the next row. Edge rows have an open side.
    fn neighbour_blocks(&self, x: [f64; 3], d: [f64; 3]) -> bool {
        let p = &self.sc.p;
        let side = d[1].signum();
        let has_neighbour = if side > 0.0 {
            self.spec.row + 1 < p.rows
        } else {
            self.spec.row > 0
        };
        if !has_neighbour || d[1].abs() < 1e-6 {
            return false;
        }
        let near_face = p.row_spacing_m - p.hedge_half_width_m;
        let t = (near_face - x[1] * side) / d[1].abs();
        t > 0.0 && x[2] + t * d[2] < p.canopy_top_m && x[2] + t * d[2] > p.canopy_bottom_m
    }

    /// Number of views (up to `need`) from which the surface point `p` with normal `n` is seen.
    fn seen(
        &self,
        p: [f64; 3],
        n: [f64; 3],
        fruits: &[Fruit],
        grid: &FruitGrid,
        me: usize,
        need: usize,
    ) -> usize {
        let mut k = 0;
        // views on the point's own side first
        let first = if n[1] >= 0.0 { 0 } else { 9 };
        for j in 0..18 {
            let d = self.views[(first + j) % 18];
            if dot(n, d) <= 0.05 {
                continue;
            }
            if self.ray_free(p, d, fruits, grid, me) {
                k += 1;
                if k >= need {
                    break;
                }
            }
        }
        k
    }
}

/// Samples the block traits of a tile.
pub fn tile_traits(sc: &Scene, spec: &TileSpec) -> TileTraits {
    let p = &sc.p;
    let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(p.seed, &[spec.index as u64, 1]));
    let lerp = |r: [f64; 2], t: f64| r[0] + (r[1] - r[0]) * t;
    let apple_density = lerp(p.apple_density_per_cm2, rng.gen());
    let noise = lerp(p.noise_sd_m, rng.gen());
    let occlusion = occlusion_traits(p, spec);
    let leafiness = lerp(p.leafiness_per_m, rng.gen());
    let leafiness = occlusion.leafiness_per_m.unwrap_or(leafiness);
    let target = lerp(p.block_yield_kg, rng.gen());
    let cultivar = (spec.block + spec.row) % p.cultivars.len();
    let mut pollinators = Vec::new();
    if rng.gen::<f64>() < 0.5 * p.pollinator_probability && p.trees_per_block > 2 {
        pollinators.push(rng.gen_range(0..p.trees_per_block));
    }
    if rng.gen::<f64>() < p.pollinator_probability {
        pollinators.push(p.trees_per_block);
    }
    let shifted = p.double_shift_m.is_some() && rng.gen::<f64>() < p.double_shift_fraction;
    TileTraits {
        apple_density_per_cm2: apple_density,
        noise_sd_m: noise,
        leafiness_per_m: leafiness,
        target_yield_kg: target,
        cultivar,
        pollinators,
        shifted,
        occlusion,
    }
}

/// Generates one tile.
pub fn generate_tile(sc: &Scene, spec: &TileSpec) -> TileResult {
    let p = &sc.p;
    let traits = tile_traits(sc, spec);
    let env_half = p.hedge_half_width_m * 1.2 + 0.1;
    let env_top = p.canopy_top_m + 0.35;
    let hw_u0 = spec.u_range[0] - 0.2;
    let hw_nu = ((spec.u_range[1] - spec.u_range[0] + 0.4) * 100.0).ceil() as usize + 1;
    let hw_nh = (env_top * 100.0).ceil() as usize + 2;
    let mut hw_table = vec![0f32; hw_nu * hw_nh];
    for i in 0..hw_nu {
        let u = hw_u0 + i as f64 * 0.01;
        for j in 0..hw_nh {
            hw_table[i * hw_nh + j] = sc.half_width(u, j as f64 * 0.01, spec.row) as f32;
        }
    }
    let ctx = Ctx {
        sc,
        spec: *spec,
        traits: traits.clone(),
        views: view_directions(),
        u_end: sc.row_end_u(),
        env_half,
        env_top,
        hw_u0,
        hw_nu,
        hw_nh,
        hw_table,
    };
    let seed = |k: u64| ChaCha8Rng::seed_from_u64(mix_seed(p.seed, &[spec.index as u64, k]));
    let s = p.tree_spacing_m;
    let cult = &p.cultivars[traits.cultivar];
    let sd = traits.noise_sd_m;
    let dens_apple = traits.apple_density_per_cm2 * 1e4; // points per m²
    let dens_leaf = dens_apple * p.leaf_density_factor;
    let dens_ground = dens_apple * p.ground_density_factor;
    let hb = p.canopy_bottom_m;
    let gz_row = |u: f64| sc.ground_z(u, spec.v_row);

    // ---------------------------------------------------------------- fruit placement
    let mut rng = seed(2);
    let mut fruits: Vec<Fruit> = Vec::new();
    let mut bins: HashMap<(i64, i64, i64), Vec<usize>> = HashMap::new();
    let bin = |c: [f64; 3]| {
        (
            (c[0] / 0.12).floor() as i64,
            (c[1] / 0.12).floor() as i64,
            (c[2] / 0.12).floor() as i64,
        )
    };
    let free = |fruits: &Vec<Fruit>,
                bins: &HashMap<(i64, i64, i64), Vec<usize>>,
                c: [f64; 3],
                r: f64|
     -> bool {
        let b = bin(c);
        for i in -1..=1 {
            for j in -1..=1 {
                for k in -1..=1 {
                    if let Some(list) = bins.get(&(b.0 + i, b.1 + j, b.2 + k)) {
                        for &fi in list {
                            let f = &fruits[fi];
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
    };
    let mut apples: Vec<TileApple> = Vec::new();
    let block_trees: Vec<usize> = (0..p.trees_per_block)
        .filter(|t| !traits.pollinators.contains(t))
        .collect();
    let tree_w: Vec<f64> = block_trees
        .iter()
        .map(|_| rng.gen_range(0.5..1.5))
        .collect();
    let w_sum: f64 = tree_w.iter().sum();
    let radius = |rng: &mut ChaCha8Rng| {
        (cult.radius_mean_m + cult.radius_sd_m * gauss(rng))
            .clamp(0.6 * cult.radius_mean_m, 1.45 * cult.radius_mean_m)
    };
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
        let r = radius(&mut rng);
        let u_t = spec.first_tree_u + tree as f64 * s;
        let u = (u_t + 0.22 * gauss(&mut rng)).clamp(bu[0] + r, bu[1] - r);
        let top = sc.canopy_top(u, spec.row);
        let h = (1.75 + 0.5 * gauss(&mut rng)).clamp(hb + 0.12 + r, top - 0.08 - r);
        let side = if rng.gen::<bool>() { 1.0 } else { -1.0 };
        let hw = ctx.hw(u, h);
        if hw < 2.0 * r {
            continue;
        }
        let depth = fruit_depth(&traits.occlusion, &mut rng, r, hw);
        let c = [u, side * (hw - depth), h];
        if !free(&fruits, &bins, c, r) {
            continue;
        }
        let mut clump = vec![fruits.len()];
        let add = |fruits: &mut Vec<Fruit>,
                   bins: &mut HashMap<_, Vec<usize>>,
                   apples: &mut Vec<TileApple>,
                   c: [f64; 3],
                   r: f64,
                   side: f64,
                   depth: f64,
                   rng: &mut ChaCha8Rng|
         -> f64 {
            let m = 4.0 / 3.0
                * std::f64::consts::PI
                * r.powi(3)
                * cult.density_kg_m3
                * (1.0 + p.density_scatter * gauss(rng)).max(0.5);
            let z = c[2] + gz_row(c[0]);
            fruits.push(Fruit {
                c,
                r,
                z,
                side,
                depth,
                apple: Some(apples.len()),
            });
            bins.entry(bin(c)).or_default().push(fruits.len() - 1);
            apples.push(TileApple {
                centre: [c[0], spec.v_row + c[1], z],
                radius_m: r,
                visible_fraction: 0.0,
                n_points: 0,
                mass_kg: m,
            });
            m
        };
        mass += add(
            &mut fruits,
            &mut bins,
            &mut apples,
            c,
            r,
            side,
            depth,
            &mut rng,
        );
        if rng.gen::<f64>() < p.clump_probability {
            let extra = rng.gen_range(1..=3);
            for _ in 0..extra {
                for _try in 0..12 {
                    let m = fruits[clump[rng.gen_range(0..clump.len())]];
                    let mut d = unit(&mut rng);
                    d[2] = d[2].clamp(-0.8, 0.3);
                    let d = norm(d);
                    let r2 = radius(&mut rng);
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
                    if hw2 <= 0.0
                        || c2[1].abs() > hw2 + 0.5 * r2
                        || c2[2] < hb + r2
                        || !free(&fruits, &bins, c2, r2)
                    {
                        continue;
                    }
                    clump.push(fruits.len());
                    let depth2 = hw2 - c2[1].abs();
                    mass += add(
                        &mut fruits,
                        &mut bins,
                        &mut apples,
                        c2,
                        r2,
                        c2[1].signum(),
                        depth2,
                        &mut rng,
                    );
                    break;
                }
            }
        }
    }
    // crabapples on pollinator positions
    let mut crab = 0;
    for &pos in &traits.pollinators {
        let u_t = spec.first_tree_u + pos as f64 * s;
        let n_fruit = rng.gen_range(120..250);
        let mut placed = 0;
        let mut tries = 0;
        while placed < n_fruit && tries < 20 * n_fruit {
            tries += 1;
            let u = u_t + (0.2 * gauss(&mut rng)).clamp(-0.4, 0.4);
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
                let r = (p.crabapple_radius_m * (1.0 + 0.15 * gauss(&mut rng)))
                    .clamp(0.5 * p.crabapple_radius_m, 1.6 * p.crabapple_radius_m);
                let d = unit(&mut rng);
                let c = [
                    spur[0] + d[0] * 0.03,
                    spur[1] + d[1] * 0.03,
                    spur[2] + d[2] * 0.03 - 0.01,
                ];
                if free(&fruits, &bins, c, r) {
                    let z = c[2] + gz_row(c[0]);
                    fruits.push(Fruit {
                        c,
                        r,
                        z,
                        side,
                        depth,
                        apple: None,
                    });
                    bins.entry(bin(c)).or_default().push(fruits.len() - 1);
                    placed += 1;
                    crab += 1;
                }
            }
        }
    }
    let half_max = p.hedge_half_width_m * 1.2;
    let grid = FruitGrid::new(&fruits, spec.u_range, half_max, env_top);

    let mut pts = TilePoints::default();
    let jitter = |rng: &mut ChaCha8Rng, x: [f64; 3]| -> [f64; 3] {
        [
            x[0] + sd * gauss4(rng),
            x[1] + sd * gauss4(rng),
            x[2] + sd * gauss4(rng),
        ]
    };

    // ---------------------------------------------------------------- fruit points
    let light_dir = |side: f64| norm([0.2, side * 0.3, 0.93]);
    let spec_dir = |side: f64| norm([0.0, side * 0.6, 0.8]);
    for (fi, f) in fruits.iter().enumerate() {
        let area_cm2 = 4.0 * std::f64::consts::PI * (f.r * 100.0).powi(2);
        let n_cand = (area_cm2 * traits.apple_density_per_cm2).round().max(8.0) as usize;
        let mut frng =
            ChaCha8Rng::seed_from_u64(mix_seed(p.seed, &[spec.index as u64, 100, fi as u64]));
        let hue0 = 0.995 + 0.015 * gauss(&mut frng);
        let sat0 = frng.gen_range(0.6..0.9);
        let val0 = frng.gen_range(0.45..0.8);
        let yellow = if cult.name.eq_ignore_ascii_case("gala") {
            frng.gen_range(0.15..0.45)
        } else {
            frng.gen_range(0.05..0.25)
        };
        let nseed = mix_seed(p.seed, &[spec.index as u64, 101, fi as u64]);
        let mut erng =
            ChaCha8Rng::seed_from_u64(mix_seed(p.seed, &[spec.index as u64, 102, fi as u64]));
        let (hue0, sat0, val0, yellow, effect) =
            flight_tone(p, &mut erng, hue0, sat0, val0, yellow);
        let out = norm([0.0, f.side, 0.35]);
        let shade = 0.55 + 0.45 * (-f.depth.max(0.0) / 0.12).exp();
        let mut visible = 0usize;
        let mut n_pts = 0u32;
        for _ in 0..n_cand {
            let n = unit(&mut frng);
            let q = [
                f.c[0] + f.r * n[0],
                f.c[1] + f.r * n[1],
                f.c[2] + f.r * n[2],
            ];
            if ctx.seen(q, n, &fruits, &grid, fi, 2) < 2 {
                continue;
            }
            visible += 1;
            if frng.gen::<f64>() < 0.03 {
                continue; // photogrammetric dropout
            }
            let (h, sat, mut val) = if f.apple.is_none() {
                (
                    0.99 + 0.01 * gauss(&mut frng),
                    frng.gen_range(0.75..0.9),
                    frng.gen_range(0.35..0.55),
                )
            } else {
                let streak = noise3(q, 0.012, nseed);
                let blush = 0.5 + 0.4 * dot(n, out) + 0.7 * (noise3(q, 0.025, nseed ^ 7) - 0.5);
                if blush < yellow {
                    (
                        frng.gen_range(0.11..0.17),
                        frng.gen_range(0.45..0.65),
                        val0 * frng.gen_range(1.0..1.3),
                    )
                } else if blush < yellow + 0.08 {
                    (frng.gen_range(0.03..0.07), 0.6, val0)
                } else {
                    (
                        hue0 + 0.015 * (streak - 0.5) + 0.006 * gauss(&mut frng),
                        sat0 + 0.04 * gauss(&mut frng),
                        val0 * (0.8 + 0.3 * streak),
                    )
                }
            };
            val *= (0.6 + 0.4 * dot(n, light_dir(f.side)).max(0.0)) * shade;
            val *= p.flight.sun_factor(dot(n, light_dir(f.side)));
            if frng.gen::<f64>() < 0.05 {
                val *= 0.35;
            }
            let rgb = if dot(n, spec_dir(f.side)) > 0.96 {
                hsv_to_rgb16(0.1, frng.gen_range(0.03..0.15), frng.gen_range(0.82..0.97))
            } else {
                hsv_to_rgb16(h, sat, val + 0.02 * gauss(&mut frng))
            };
            let world = [
                f.c[0] + f.r * n[0],
                spec.v_row + f.c[1] + f.r * n[1],
                f.z + f.r * n[2],
            ];
            let label = match f.apple {
                Some(a) => APPLE_BASE + a as u32,
                None => labels::CRABAPPLE,
            };
            let world = effect.smeared(&mut erng, world);
            pts.push(jitter(&mut frng, world), rgb, label);
            n_pts += 1;
        }
        if let Some(a) = f.apple {
            apples[a].visible_fraction = visible as f64 / n_cand as f64;
            apples[a].n_points = n_pts;
        }
    }

    // ---------------------------------------------------------------- leaves and wood
    let red_seed = mix_seed(p.seed, &[spec.index as u64, 7]);
    let leaf =
        |pts: &mut TilePoints, rng: &mut ChaCha8Rng, start: [f64; 3], d: [f64; 3], max_len: f64| {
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
                if near_tree && x[1].abs() < 0.03 && x[2] < ctx.sc.canopy_top(x[0], spec.row) - 0.2
                {
                    let world = [x[0], spec.v_row + x[1], x[2] + gz_row(x[0])];
                    let rgb = hsv_to_rgb16(
                        0.07 + 0.01 * gauss(rng),
                        rng.gen_range(0.2..0.35),
                        rng.gen_range(0.2..0.4),
                    );
                    pts.push(jitter(rng, world), rgb, labels::WOOD);
                    return;
                }
                if inside {
                    tau += ctx.rho(x) * 0.01;
                    if tau >= e {
                        let depth_in = (hw - x[1].abs()).max(0.0);
                        let red = noise3(x, 0.03, red_seed) > 0.93
                            && super::noise::hash3(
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
                                rgb[c] = ((rgb[c] as f64) * (1.0 - wgt) + red_c[c] as f64 * wgt)
                                    .round() as u16;
                            }
                        }
                        let world = [x[0], spec.v_row + x[1], x[2] + gz_row(x[0])];
                        pts.push(jitter(rng, world), rgb, label);
                        return;
                    }
                }
                t += 0.01;
            }
        };
    let hedge_u = [
        spec.u_range[0].max(-0.5 * s),
        spec.u_range[1].min(ctx.u_end),
    ];
    let top_max = p.canopy_top_m + 0.25;
    let side_area = (hedge_u[1] - hedge_u[0]) * (top_max - hb);
    let n_side = (side_area * dens_leaf).round() as usize;
    let mut lrng = seed(4);
    for side in [1.0f64, -1.0] {
        for _ in 0..n_side {
            let u = lrng.gen_range(hedge_u[0]..hedge_u[1]);
            let h = lrng.gen_range(hb..top_max);
            let hw = ctx.hw(u, h);
            if hw <= 0.0 {
                continue;
            }
            leaf(
                &mut pts,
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
        leaf(&mut pts, &mut lrng, [u, w, top], [0.0, 0.0, -1.0], 1.0);
    }
    // trunks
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
            let world = [u, spec.v_row + r_t * phi.sin(), h + gz_row(u_k)];
            let rgb = hsv_to_rgb16(
                0.07 + 0.01 * gauss(&mut lrng),
                lrng.gen_range(0.2..0.35),
                lrng.gen_range(0.2..0.4),
            );
            pts.push(jitter(&mut lrng, world), rgb, labels::WOOD);
        }
    }
    // red tags on some trees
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
            let world = [u, spec.v_row + side * (hw + 0.01), h + gz_row(u)];
            let rgb = hsv_to_rgb16(
                0.995 + 0.008 * gauss(&mut lrng),
                lrng.gen_range(0.8..0.9),
                lrng.gen_range(0.55..0.7),
            );
            pts.push(jitter(&mut lrng, world), rgb, labels::TAG);
        }
    }

    // ---------------------------------------------------------------- ground, plates, fallen apples
    let mut grng = seed(5);
    let plate_side = if spec.block % 2 == 0 { 1.0 } else { -1.0 };
    let plate_c = [spec.block_u[0] + 0.3, plate_side * 0.95];
    let plate_half = 0.15;
    let n_fallen = grng.gen_range(0..=p.fallen_apples_max);
    let mut fallen: Vec<([f64; 2], f64)> = Vec::new();
    for _ in 0..n_fallen {
        let r = radius(&mut grng);
        let u = grng.gen_range(bu[0] + 0.1..bu[1] - 0.1);
        let w = (if grng.gen::<bool>() { 1.0 } else { -1.0 }) * grng.gen_range(0.35..1.4);
        fallen.push(([u, w], r));
    }
    let area = (spec.u_range[1] - spec.u_range[0]) * (spec.v_range[1] - spec.v_range[0]);
    let n_ground = (area * dens_ground).round() as usize;
    let soil_seed = mix_seed(p.seed, &[0x50_11]);
    for _ in 0..n_ground {
        let u = grng.gen_range(spec.u_range[0]..spec.u_range[1]);
        let v = grng.gen_range(spec.v_range[0]..spec.v_range[1]);
        let w = v - spec.v_row;
        let hw0 = ctx.hw(u, hb + 0.02);
        if w.abs() < hw0 && grng.gen::<f64>() > 0.15 {
            continue; // under the canopy: mostly hidden
        }
        if (u - plate_c[0]).abs() < plate_half && (w - plate_c[1]).abs() < plate_half {
            continue;
        }
        if fallen
            .iter()
            .any(|(c, r)| (u - c[0]).powi(2) + (w - c[1]).powi(2) < (0.8 * r).powi(2))
        {
            continue;
        }
        let aw = w.abs();
        let track = (aw - 1.9).abs() < 0.25 && noise2(u, v, 0.4, soil_seed ^ 1) < 0.7;
        let soil = aw < 0.75 || track;
        let mut z = sc.ground_z(u, v);
        let rgb = if soil {
            if noise2(u, v, 1.5, soil_seed) > 0.8 {
                hsv_to_rgb16(
                    grng.gen_range(0.015..0.055),
                    grng.gen_range(0.3..0.5),
                    grng.gen_range(0.3..0.45),
                )
            } else {
                hsv_to_rgb16(
                    grng.gen_range(0.06..0.09),
                    grng.gen_range(0.3..0.5),
                    grng.gen_range(0.3..0.5),
                )
            }
        } else {
            z += grng.gen_range(0.0..0.03);
            hsv_to_rgb16(
                grng.gen_range(0.17..0.27),
                grng.gen_range(0.35..0.6),
                grng.gen_range(0.3..0.55),
            )
        };
        pts.push(jitter(&mut grng, [u, v, z]), rgb, labels::GROUND);
    }
    // the red marker plate
    let n_plate = ((2.0 * plate_half).powi(2) * dens_ground * 3.0).round() as usize;
    for _ in 0..n_plate {
        let u = plate_c[0] + grng.gen_range(-plate_half..plate_half);
        let w = plate_c[1] + grng.gen_range(-plate_half..plate_half);
        let v = spec.v_row + w;
        let rgb = hsv_to_rgb16(
            0.0 + 0.006 * gauss(&mut grng),
            grng.gen_range(0.75..0.88),
            grng.gen_range(0.55..0.7),
        );
        pts.push(
            jitter(&mut grng, [u, v, sc.ground_z(u, v) + 0.012]),
            rgb,
            labels::PLATE,
        );
    }
    // fallen apples: upper part visible, no canopy occlusion
    let views = view_directions();
    for (c, r) in &fallen {
        let v = spec.v_row + c[1];
        let cz = sc.ground_z(c[0], v) + 0.6 * r;
        let n_cand =
            (4.0 * std::f64::consts::PI * (r * 100.0).powi(2) * traits.apple_density_per_cm2)
                .round() as usize;
        for _ in 0..n_cand {
            let n = unit(&mut grng);
            if n[2] < -0.4 || views.iter().filter(|d| dot(n, **d) > 0.05).count() < 2 {
                continue;
            }
            let rgb = hsv_to_rgb16(
                grng.gen_range(0.0..0.04),
                grng.gen_range(0.5..0.7),
                grng.gen_range(0.3..0.5),
            );
            pts.push(
                jitter(&mut grng, [c[0] + r * n[0], v + r * n[1], cz + r * n[2]]),
                rgb,
                labels::FALLEN_APPLE,
            );
        }
    }

    // ---------------------------------------------------------------- outliers
    let mut orng = seed(6);
    let n0 = pts.len();
    let n_out = (n0 as f64 * p.outlier_fraction).round() as usize;
    for _ in 0..n_out {
        if n0 == 0 {
            break;
        }
        let i = orng.gen_range(0..n0);
        let d = unit(&mut orng);
        let l = orng.gen_range(0.02..0.15);
        let q = [
            pts.u[i] + d[0] * l,
            pts.v[i] + d[1] * l,
            pts.z[i] + d[2] * l,
        ];
        let rgb = pts.rgb[i];
        pts.push(q, rgb, labels::OUTLIER);
    }

    // ---------------------------------------------------------------- failed flight: shifted copy
    if let (true, Some(shift)) = (traits.shifted, p.double_shift_m) {
        let dir = norm([0.8, 0.5, 0.3]);
        let n = pts.len();
        for i in 0..n {
            let q = [
                pts.u[i] + dir[0] * shift + sd * gauss4(&mut orng),
                pts.v[i] + dir[1] * shift + sd * gauss4(&mut orng),
                pts.z[i] + dir[2] * shift + sd * gauss4(&mut orng),
            ];
            let (rgb, label) = (pts.rgb[i], pts.label[i] | labels::SHIFTED_BIT);
            pts.push(q, rgb, label);
        }
    }

    TileResult {
        spec: *spec,
        traits,
        points: pts,
        apples,
        crabapples: crab,
        fallen_apples: n_fallen,
    }
}

/// The flight's effect on one apple's base tone ([`super::hard`]; unchanged when it is off).
fn flight_tone(
    p: &super::SynthParams,
    rng: &mut ChaCha8Rng,
    hue: f64,
    sat: f64,
    val: f64,
    yellow: f64,
) -> (f64, f64, f64, f64, super::hard::AppleEffect) {
    let e = p.flight.apple(
        rng,
        super::hard::Tone {
            hue,
            sat,
            val,
            yellow,
        },
    );
    (e.tone.hue, e.tone.sat, e.tone.val, e.tone.yellow, e)
}

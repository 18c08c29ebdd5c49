//! One tile of the orchard (a block of trees, its buffer position and half of each alley),
//! generated from its own seed: fruit placement, visibility, points, colours, labels.
//! See the module docs of [`crate`] for the model.

use super::labels;
use super::mix_seed;
use super::noise::fast_floor;
use super::occlusion::{occlusion_traits, OcclusionTraits};
use super::scene::{view_directions, Scene, TileSpec};
use orchard_core::random::standard_normal_floored as gauss;
use orchard_spatial::neighbours::dist_sq;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

mod canopy;
mod fruit_points;
mod ground;
mod placement;
mod wood;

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

impl<'a> Ctx<'a> {
    /// The tile's context, with its hedge half-width table on a 1 cm grid.
    fn new(sc: &'a Scene, spec: &TileSpec, traits: &TileTraits) -> Self {
        let p = &sc.p;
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
        Ctx {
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
        }
    }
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

/// What every pass of one tile's generation reads: the tile's context, its cultivar, the
/// position noise and the point densities its traits give.
struct TileGen<'a> {
    ctx: Ctx<'a>,
    cult: &'a super::CultivarSpec,
    /// Tree spacing, metres.
    s: f64,
    /// Position noise sd, metres.
    sd: f64,
    /// Apple surface points per m².
    dens_apple: f64,
    /// Leaf points per m² of hedge face.
    dens_leaf: f64,
    /// Ground points per m².
    dens_ground: f64,
    /// Canopy bottom, metres above the ground.
    hb: f64,
}

impl<'a> TileGen<'a> {
    fn new(ctx: Ctx<'a>) -> Self {
        let p = &ctx.sc.p;
        let traits = &ctx.traits;
        let s = p.tree_spacing_m;
        let cult = &p.cultivars[traits.cultivar];
        let sd = traits.noise_sd_m;
        let dens_apple = traits.apple_density_per_cm2 * 1e4; // points per m²
        let dens_leaf = dens_apple * p.leaf_density_factor;
        let dens_ground = dens_apple * p.ground_density_factor;
        let hb = p.canopy_bottom_m;
        TileGen {
            ctx,
            cult,
            s,
            sd,
            dens_apple,
            dens_leaf,
            dens_ground,
            hb,
        }
    }

    /// The random stream `k` of this tile (2 fruits, 4 canopy, 5 ground, 6 outliers, 7 limbs).
    fn seed(&self, k: u64) -> ChaCha8Rng {
        ChaCha8Rng::seed_from_u64(mix_seed(
            self.ctx.sc.p.seed,
            &[self.ctx.spec.index as u64, k],
        ))
    }

    /// Ground height under the row centre at `u`, metres.
    fn gz_row(&self, u: f64) -> f64 {
        self.ctx.sc.ground_z(u, self.ctx.spec.v_row)
    }

    /// `x` with the tile's position noise added.
    fn jitter(&self, rng: &mut ChaCha8Rng, x: [f64; 3]) -> [f64; 3] {
        let sd = self.sd;
        [
            x[0] + sd * gauss4(rng),
            x[1] + sd * gauss4(rng),
            x[2] + sd * gauss4(rng),
        ]
    }

    /// A fruit radius of the cultivar, metres (normal, clamped to 0.6–1.45 × the mean).
    fn radius(&self, rng: &mut ChaCha8Rng) -> f64 {
        let cult = self.cult;
        (cult.radius_mean_m + cult.radius_sd_m * gauss(rng))
            .clamp(0.6 * cult.radius_mean_m, 1.45 * cult.radius_mean_m)
    }
}

/// Generates one tile.
pub fn generate_tile(sc: &Scene, spec: &TileSpec) -> TileResult {
    let p = &sc.p;
    let traits = tile_traits(sc, spec);
    let g = TileGen::new(Ctx::new(sc, spec, &traits));
    let (fruits, mut apples, crab) = placement::place_fruits(&g);
    let half_max = p.hedge_half_width_m * 1.2;
    let grid = FruitGrid::new(&fruits, spec.u_range, half_max, g.ctx.env_top);
    let mut pts = TilePoints::default();
    fruit_points::fruit_points(&g, &fruits, &grid, &mut apples, &mut pts);
    canopy::canopy_points(&g, &fruits, &grid, &mut pts);
    let n_fallen = ground::ground_points(&g, &mut pts);
    outliers_and_shifted_copy(&g, &mut pts);
    TileResult {
        spec: *spec,
        traits,
        points: pts,
        apples,
        crabapples: crab,
        fallen_apples: n_fallen,
    }
}

/// Adds outliers near random points (from the tile's outlier seed), then, when the tile got
/// the failed flight, a shifted noisy copy of every point.
fn outliers_and_shifted_copy(g: &TileGen, pts: &mut TilePoints) {
    let p = &g.ctx.sc.p;
    let mut orng = g.seed(6);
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

    // a failed flight: a shifted copy of every point
    if let (true, Some(shift)) = (g.ctx.traits.shifted, p.double_shift_m) {
        let dir = norm([0.8, 0.5, 0.3]);
        let n = pts.len();
        for i in 0..n {
            let q = [
                pts.u[i] + dir[0] * shift + g.sd * gauss4(&mut orng),
                pts.v[i] + dir[1] * shift + g.sd * gauss4(&mut orng),
                pts.z[i] + dir[2] * shift + g.sd * gauss4(&mut orng),
            ];
            let (rgb, label) = (pts.rgb[i], pts.label[i] | labels::SHIFTED_BIT);
            pts.push(q, rgb, label);
        }
    }
}

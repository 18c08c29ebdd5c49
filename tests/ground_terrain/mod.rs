//! Synthetic terrain with per-point truth for the ground filter's tests and benchmark: sloped,
//! undulating ground, rows of trees (trunk, canopy blob, apples on the canopy), a few sheds
//! (boxes), and a little noise under the ground, as a photogrammetric cloud would have it.
//!
//! Truth follows the filter's own definition: a point is ground when it lies within the class
//! threshold (0.5 m) of the true terrain, below ground when it is 0.5 m or more under it, and
//! above ground otherwise. Apples are flagged so tests can check none is called ground.
#![allow(dead_code)]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

/// Truth classes, as LAS classification codes.
pub const GROUND: u8 = 2;
/// Vegetation (trees and apples).
pub const VEGETATION: u8 = 5;
/// Sheds.
pub const BUILDING: u8 = 6;
/// Below-ground noise.
pub const LOW_NOISE: u8 = 7;

/// Points with truth.
#[derive(Debug, Default, Clone)]
pub struct SynthCloud {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub z: Vec<f64>,
    /// Truth class (GROUND, VEGETATION, BUILDING, LOW_NOISE).
    pub truth: Vec<u8>,
    /// True for apple points.
    pub apple: Vec<bool>,
    /// Colour (apples red, canopy green, ground brown).
    pub rgb: Vec<[u16; 3]>,
}

/// Layout of a synthetic orchard.
#[derive(Debug, Clone, Copy)]
pub struct Layout {
    /// Extent along x and y, metres.
    pub width_m: f64,
    pub height_m: f64,
    /// Ground points per square metre in the open.
    pub ground_density: f64,
    /// Canopy surface points per square metre.
    pub canopy_density: f64,
    /// World offset (UTM-like) added to x and y.
    pub origin: (f64, f64),
    pub seed: u64,
}

impl Layout {
    /// A small orchard for tests (about 0.1 M points).
    pub fn small(seed: u64) -> Self {
        Layout {
            width_m: 60.0,
            height_m: 40.0,
            ground_density: 15.0,
            canopy_density: 25.0,
            origin: (500_000.0, 5_800_000.0),
            seed,
        }
    }

    /// A medium orchard for the benchmark (about 6 M points).
    pub fn medium(seed: u64) -> Self {
        Layout {
            width_m: 200.0,
            height_m: 150.0,
            ground_density: 100.0,
            canopy_density: 120.0,
            origin: (500_000.0, 5_800_000.0),
            seed,
        }
    }
}

/// True terrain height (metres) at local (x, y): a slope plus two undulations.
pub fn terrain(x: f64, y: f64) -> f64 {
    100.0
        + 0.06 * x
        + 0.03 * y
        + 0.8 * (x / 9.0).sin() * (y / 13.0).cos()
        + 0.3 * (x / 3.1 + y / 4.3).sin()
}

fn truth_of(x: f64, y: f64, z: f64, other: u8) -> u8 {
    let d = z - terrain(x, y);
    if d <= -0.5 {
        LOW_NOISE
    } else if d.abs() < 0.5 {
        GROUND
    } else {
        other
    }
}

impl SynthCloud {
    #[allow(clippy::too_many_arguments)] // a test helper: position, truth and colour of one point
    fn push(&mut self, l: &Layout, x: f64, y: f64, z: f64, other: u8, apple: bool, rgb: [u16; 3]) {
        self.x.push(l.origin.0 + x);
        self.y.push(l.origin.1 + y);
        self.z.push(z);
        self.truth.push(truth_of(x, y, z, other));
        self.apple.push(apple);
        self.rgb.push(rgb);
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.x.len()
    }
}

struct Tree {
    x: f64,
    y: f64,
    rx: f64,
    rz: f64,
    cz: f64,
}

/// A shed: (x0, y0, dx, dy, height), metres.
type Shed = (f64, f64, f64, f64, f64);

/// Generates the orchard.
pub fn orchard(l: &Layout) -> SynthCloud {
    let mut rng = ChaCha8Rng::seed_from_u64(l.seed);
    let mut c = SynthCloud::default();
    let trees = place_trees(l, &mut rng);
    let sheds = place_sheds(l);
    add_ground(l, &mut rng, &mut c, &trees, &sheds);
    for t in &trees {
        add_tree(l, &mut rng, &mut c, t);
    }
    for shed in &sheds {
        add_shed(l, &mut rng, &mut c, shed);
    }
    c
}

/// Tree rows along y, every 4 m in x; trees every 2 m.
fn place_trees(l: &Layout, rng: &mut ChaCha8Rng) -> Vec<Tree> {
    let mut trees = Vec::new();
    let mut x = 5.0;
    while x < l.width_m - 4.0 {
        let mut y = 4.0;
        while y < l.height_m - 4.0 {
            let g = terrain(x, y);
            let rx = rng.gen_range(0.8..1.1);
            let rz = rng.gen_range(0.9..1.3);
            trees.push(Tree {
                x: x + rng.gen_range(-0.15..0.15),
                y: y + rng.gen_range(-0.15..0.15),
                rx,
                rz,
                cz: g + 0.9 + rz,
            });
            y += 2.0;
        }
        x += 4.0;
    }
    trees
}

/// Sheds: boxes in the open strip on the left of the first row, every 12 m.
fn place_sheds(l: &Layout) -> Vec<Shed> {
    let mut sheds = Vec::new();
    let mut y = 3.0;
    while y + 3.0 < l.height_m {
        sheds.push((0.5, y, 2.5, 2.0, 2.2)); // x0, y0, dx, dy, height
        y += 12.0;
    }
    sheds
}

/// Ground, sparser under the canopy (occluded from above), with a little below-ground noise.
fn add_ground(
    l: &Layout,
    rng: &mut ChaCha8Rng,
    c: &mut SynthCloud,
    trees: &[Tree],
    sheds: &[Shed],
) {
    let under_canopy = |x: f64, y: f64| {
        trees
            .iter()
            .any(|t| (x - t.x).powi(2) + (y - t.y).powi(2) < t.rx * t.rx)
    };
    let in_shed = |x: f64, y: f64| {
        sheds
            .iter()
            .any(|&(x0, y0, dx, dy, _)| x >= x0 && x <= x0 + dx && y >= y0 && y <= y0 + dy)
    };

    // Ground, sparser under the canopy (occluded from above).
    let n_ground = (l.width_m * l.height_m * l.ground_density) as usize;
    for _ in 0..n_ground {
        let x = rng.gen_range(0.0..l.width_m);
        let y = rng.gen_range(0.0..l.height_m);
        if in_shed(x, y) || (under_canopy(x, y) && rng.gen_bool(0.7)) {
            continue;
        }
        let z = terrain(x, y) + rng.gen_range(-0.03..0.03);
        c.push(l, x, y, z, GROUND, false, [120 << 8, 90 << 8, 60 << 8]);
        // Below-ground noise: 0.2 % of the ground points, 0.8 to 3 m under.
        if rng.gen_bool(0.002) {
            let z = terrain(x, y) - rng.gen_range(0.8..3.0);
            c.push(l, x, y, z, LOW_NOISE, false, [90 << 8, 80 << 8, 70 << 8]);
        }
    }
}

/// One tree: trunk, canopy blob and twelve apples.
fn add_tree(l: &Layout, rng: &mut ChaCha8Rng, c: &mut SynthCloud, t: &Tree) {
    let g = terrain(t.x, t.y);
    // Trunk: cylinder r = 0.08 m from the ground to the canopy.
    let trunk_h = t.cz - t.rz - g + 0.2;
    let n_trunk = (2.0 * std::f64::consts::PI * 0.08 * trunk_h * l.canopy_density) as usize;
    for _ in 0..n_trunk {
        let a = rng.gen_range(0.0..std::f64::consts::TAU);
        let h = rng.gen_range(0.0..trunk_h);
        c.push(
            l,
            t.x + 0.08 * a.cos(),
            t.y + 0.08 * a.sin(),
            g + h,
            VEGETATION,
            false,
            [80 << 8, 60 << 8, 40 << 8],
        );
    }
    // Canopy: an ellipsoid blob, points on the surface (jittered inwards).
    let area = 4.0 * std::f64::consts::PI * t.rx * (t.rx * t.rz).sqrt();
    let n_canopy = (area * l.canopy_density) as usize;
    for _ in 0..n_canopy {
        let (u, v) = unit_vector(rng);
        let s = rng.gen_range(0.85..1.0);
        let (px, py, pz) = (u.0 * t.rx * s, u.1 * t.rx * s, v * t.rz * s);
        c.push(
            l,
            t.x + px,
            t.y + py,
            t.cz + pz,
            VEGETATION,
            false,
            [40 << 8, 110 << 8, 40 << 8],
        );
    }
    // Apples: 12 per tree on the canopy's surface, 25 points each on a 4 cm sphere.
    for _ in 0..12 {
        let (u, v) = unit_vector(rng);
        let (ax, ay, az) = (t.x + u.0 * t.rx, t.y + u.1 * t.rx, t.cz + v * t.rz);
        for _ in 0..25 {
            let (w, h) = unit_vector(rng);
            c.push(
                l,
                ax + 0.04 * w.0,
                ay + 0.04 * w.1,
                az + 0.04 * h,
                VEGETATION,
                true,
                [200 << 8, 30 << 8, 30 << 8],
            );
        }
    }
}

/// One shed: flat roof at ground + height, and walls.
fn add_shed(l: &Layout, rng: &mut ChaCha8Rng, c: &mut SynthCloud, &(x0, y0, dx, dy, h): &Shed) {
    let base = terrain(x0 + dx / 2.0, y0 + dy / 2.0);
    let n_roof = (dx * dy * l.ground_density) as usize;
    for _ in 0..n_roof {
        let x = x0 + rng.gen_range(0.0..dx);
        let y = y0 + rng.gen_range(0.0..dy);
        c.push(
            l,
            x,
            y,
            base + h,
            BUILDING,
            false,
            [150 << 8, 150 << 8, 160 << 8],
        );
    }
    let n_wall = (2.0 * (dx + dy) * h * l.ground_density * 0.3) as usize;
    for _ in 0..n_wall {
        let t = rng.gen_range(0.0..2.0 * (dx + dy));
        let (x, y) = if t < dx {
            (x0 + t, y0)
        } else if t < dx + dy {
            (x0 + dx, y0 + t - dx)
        } else if t < 2.0 * dx + dy {
            (x0 + t - dx - dy, y0 + dy)
        } else {
            (x0, y0 + t - 2.0 * dx - dy)
        };
        let z = base + rng.gen_range(0.0..h);
        c.push(l, x, y, z, BUILDING, false, [150 << 8, 150 << 8, 160 << 8]);
    }
}

/// A random unit vector as ((x, y), z).
fn unit_vector(rng: &mut ChaCha8Rng) -> ((f64, f64), f64) {
    let z: f64 = rng.gen_range(-1.0..1.0);
    let a = rng.gen_range(0.0..std::f64::consts::TAU);
    let r = (1.0 - z * z).sqrt();
    ((r * a.cos(), r * a.sin()), z)
}

/// Writes the cloud as LAS 1.2 point format 3 (or 1.4 format 7 when `extended`), with the
/// truth in the classification field and a running GPS time, so tests can check that the
/// ground filter keeps every other field.
pub fn write_las(c: &SynthCloud, path: &Path, extended: bool) {
    let mut b = las::Builder::from((1, if extended { 4 } else { 2 }));
    b.point_format = las::point::Format::new(if extended { 7 } else { 3 }).unwrap();
    b.transforms = las::Vector {
        x: las::Transform {
            scale: 0.001,
            offset: 500_000.0,
        },
        y: las::Transform {
            scale: 0.001,
            offset: 5_800_000.0,
        },
        z: las::Transform {
            scale: 0.001,
            offset: 0.0,
        },
    };
    let header = b.into_header().unwrap();
    let mut w = las::Writer::from_path(path, header).unwrap();
    for i in 0..c.len() {
        let p = las::Point {
            x: c.x[i],
            y: c.y[i],
            z: c.z[i],
            intensity: (i % 65536) as u16,
            return_number: 1,
            number_of_returns: 1,
            classification: las::point::Classification::new(c.truth[i]).unwrap(),
            user_data: (i % 251) as u8,
            point_source_id: 7,
            gps_time: Some(i as f64 * 1e-3),
            color: Some(las::Color::new(c.rgb[i][0], c.rgb[i][1], c.rgb[i][2])),
            ..Default::default()
        };
        w.write_point(p).unwrap();
    }
    w.close().unwrap();
}

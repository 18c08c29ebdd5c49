//! Small synthetic scenes for the detector's tests and benchmarks: apples seen from one side
//! of the row (only the cap facing +y or −y), in clumps of touching apples, with the decoys
//! that fool the paper's method (red leaves, crabapples, flat red plates) and optional
//! doubling. This is not the orchard simulator (`orchard synth`); it exists so the detector
//! can be tested in isolation with an exact truth.

use super::Apple;
use orchard_core::random::standard_normal as normal;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// What to put in a scene.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneParams {
    /// Number of apple clumps.
    pub clumps: usize,
    /// Largest clump size (apples per clump drawn from 1..=max_clump).
    pub max_clump: usize,
    /// Apple radius range, metres.
    pub radius: (f64, f64),
    /// Visible cap half-angle range, radians (π/3 = 25 % of the surface, π/2 = 50 %).
    pub cap_angle: (f64, f64),
    /// Point density range on the visible surface, points per cm².
    pub density: (f64, f64),
    /// Noise standard deviation range, metres (isotropic).
    pub noise: (f64, f64),
    /// Red leaves: flat 5 × 3 cm patches.
    pub leaves: usize,
    /// Uniform red noise points over the scene's volume.
    pub scatter: usize,
    /// Crabapples, radius ~1 cm, fully visible.
    pub crabapples: usize,
    /// Flat red plates, radius 8–12 cm.
    pub plates: usize,
    /// Shift of a second copy of all points, metres (None: no doubling).
    pub doubling: Option<[f64; 3]>,
    /// Offset added to every coordinate (e.g. a UTM position), metres.
    pub offset: [f64; 3],
}

impl Default for SceneParams {
    fn default() -> Self {
        SceneParams {
            clumps: 40,
            max_clump: 4,
            radius: (0.03, 0.05),
            cap_angle: (1.05, 1.57),
            density: (1.0, 4.0),
            noise: (0.002, 0.004),
            leaves: 30,
            scatter: 2000,
            crabapples: 10,
            plates: 3,
            doubling: None,
            offset: [500_000.0, 5_800_000.0, 100.0],
        }
    }
}

/// A true apple.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthApple {
    /// Centre, metres.
    pub centre: [f64; 3],
    /// Radius, metres.
    pub radius: f64,
}

/// A generated scene: red points and the apples that made them.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// Red points, metres.
    pub points: Vec<[f64; 3]>,
    /// The true apples.
    pub apples: Vec<TruthApple>,
}

fn unit(rng: &mut ChaCha8Rng) -> [f64; 3] {
    loop {
        let g = [normal(rng), normal(rng), normal(rng)];
        let l = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
        if l > 1e-9 {
            return [g[0] / l, g[1] / l, g[2] / l];
        }
    }
}

/// Points uniformly (by area) on a cap of a sphere around `axis` (unit), half-angle `half`.
#[allow(clippy::too_many_arguments)]
fn cap_points(
    rng: &mut ChaCha8Rng,
    c: [f64; 3],
    r: f64,
    axis_sign: f64,
    half: f64,
    density_cm2: f64,
    sd: f64,
    out: &mut Vec<[f64; 3]>,
    occluders: &[TruthApple],
) {
    let area_cm2 = 2.0 * std::f64::consts::PI * (r * 100.0).powi(2) * (1.0 - half.cos());
    let n = (area_cm2 * density_cm2).round() as usize;
    let cmin = half.cos();
    for _ in 0..n {
        // uniform in cos θ on [cos half, 1] is uniform by area
        let ct: f64 = rng.gen_range(cmin..=1.0);
        let st = (1.0 - ct * ct).max(0.0).sqrt();
        let ph: f64 = rng.gen_range(0.0..2.0 * std::f64::consts::PI);
        // axis is ±y: local (x, z) from the angle
        let d = [st * ph.cos(), axis_sign * ct, st * ph.sin()];
        let s = [c[0] + r * d[0], c[1] + r * d[1], c[2] + r * d[2]];
        if occluders.iter().any(|o| {
            (s[0] - o.centre[0]).powi(2)
                + (s[1] - o.centre[1]).powi(2)
                + (s[2] - o.centre[2]).powi(2)
                < (o.radius * 0.999).powi(2)
        }) {
            continue; // inside a touching neighbour: not visible
        }
        out.push([
            s[0] + sd * normal(rng),
            s[1] + sd * normal(rng),
            s[2] + sd * normal(rng),
        ]);
    }
}

/// Generates a scene along a 10 m row (x), canopy 0.5–3 m high (z), ±0.4 m deep (y).
pub fn generate(p: &SceneParams, seed: u64) -> Scene {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut apples = place_apples(p, &mut rng);
    let mut pts: Vec<[f64; 3]> = Vec::new();
    apple_caps(p, &mut rng, &apples, &mut pts);
    crabapple_points(p, &mut rng, &mut pts);
    leaf_points(p, &mut rng, &mut pts);
    plate_points(p, &mut rng, &mut pts);
    for _ in 0..p.scatter {
        pts.push([
            rng.gen_range(0.0..10.0),
            rng.gen_range(-0.4..0.4),
            rng.gen_range(0.5..3.0),
        ]);
    }
    if let Some(s) = p.doubling {
        let n = pts.len();
        for i in 0..n {
            let q = pts[i];
            pts.push([q[0] + s[0], q[1] + s[1], q[2] + s[2]]);
        }
    }
    for q in &mut pts {
        for k in 0..3 {
            q[k] += p.offset[k];
        }
    }
    for a in &mut apples {
        for k in 0..3 {
            a.centre[k] += p.offset[k];
        }
    }
    Scene {
        points: pts,
        apples,
    }
}

/// True when apple `a` and a sphere of radius `r` at `c` do not overlap (0.1 mm slack).
fn far(a: &TruthApple, c: &[f64; 3], r: f64) -> bool {
    let d = ((a.centre[0] - c[0]).powi(2)
        + (a.centre[1] - c[1]).powi(2)
        + (a.centre[2] - c[2]).powi(2))
    .sqrt();
    d >= a.radius + r - 1e-4
}

/// Places `p.clumps` clumps of 1–`max_clump` touching apples, 3 cm clear of the other clumps.
fn place_apples(p: &SceneParams, rng: &mut ChaCha8Rng) -> Vec<TruthApple> {
    let mut apples: Vec<TruthApple> = Vec::new();
    for _ in 0..p.clumps {
        let size = rng.gen_range(1..=p.max_clump.max(1));
        let mut members = Vec::new();
        for tries in 0..200 {
            if members.len() == size {
                break;
            }
            let r = rng.gen_range(p.radius.0..=p.radius.1);
            let c = if members.is_empty() {
                [
                    rng.gen_range(0.2..9.8),
                    rng.gen_range(-0.3..0.3),
                    rng.gen_range(0.6..2.9),
                ]
            } else {
                // touching a random member, mostly in the x–z plane
                let a: TruthApple = apples[members[rng.gen_range(0..members.len())]];
                let mut d = unit(rng);
                d[1] *= 0.3;
                let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                let s = (a.radius + r) / l;
                [
                    a.centre[0] + d[0] * s,
                    a.centre[1] + d[1] * s,
                    a.centre[2] + d[2] * s,
                ]
            };
            if apples
                .iter()
                .all(|a| far(a, &c, r + if members.is_empty() { 0.03 } else { 0.0 }))
            {
                members.push(apples.len());
                apples.push(TruthApple {
                    centre: c,
                    radius: r,
                });
            } else if tries > 100 && members.is_empty() {
                break;
            }
        }
    }
    apples
}

/// Adds the visible cap of every apple (a random side, cap angle, density and noise), hidden
/// where it is inside a touching neighbour.
fn apple_caps(
    p: &SceneParams,
    rng: &mut ChaCha8Rng,
    apples: &[TruthApple],
    pts: &mut Vec<[f64; 3]>,
) {
    for (i, a) in apples.iter().enumerate() {
        let sign = if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
        let half = rng.gen_range(p.cap_angle.0..=p.cap_angle.1);
        let dens = rng.gen_range(p.density.0..=p.density.1);
        let sd = rng.gen_range(p.noise.0..=p.noise.1);
        let others: Vec<TruthApple> = apples
            .iter()
            .enumerate()
            .filter(|(j, b)| *j != i && !far(b, &a.centre, a.radius + 0.001))
            .map(|(_, b)| *b)
            .collect();
        cap_points(rng, a.centre, a.radius, sign, half, dens, sd, pts, &others);
    }
}

/// Adds `p.crabapples` small whole red spheres (1.6–2.4 cm).
fn crabapple_points(p: &SceneParams, rng: &mut ChaCha8Rng, pts: &mut Vec<[f64; 3]>) {
    for _ in 0..p.crabapples {
        let r = rng.gen_range(0.008..0.012);
        let c = [
            rng.gen_range(0.2..9.8),
            rng.gen_range(-0.3..0.3),
            rng.gen_range(0.6..2.9),
        ];
        let sign = if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
        cap_points(rng, c, r, sign, std::f64::consts::PI, 4.0, 0.002, pts, &[]);
    }
}

/// Adds `p.leaves` red leaves: flat ellipses 5 × 3 cm, random orientation, 3 points per cm².
fn leaf_points(p: &SceneParams, rng: &mut ChaCha8Rng, pts: &mut Vec<[f64; 3]>) {
    for _ in 0..p.leaves {
        // a flat ellipse 5 × 3 cm, random orientation, 3 points per cm²
        let c = [
            rng.gen_range(0.0..10.0),
            rng.gen_range(-0.4..0.4),
            rng.gen_range(0.5..3.0),
        ];
        let u = unit(rng);
        let mut v = unit(rng);
        let dot = u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
        for k in 0..3 {
            v[k] -= dot * u[k];
        }
        let lv = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-9);
        for k in 0..3 {
            v[k] /= lv;
        }
        for _ in 0..35 {
            let (a, b): (f64, f64) = (rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0));
            if a * a + b * b > 1.0 {
                continue;
            }
            let (a, b) = (a * 0.025, b * 0.015);
            pts.push(std::array::from_fn(|k| {
                c[k] + a * u[k] + b * v[k] + 0.002 * normal(rng)
            }));
        }
    }
}

/// Adds `p.plates` flat red discs (radius 8–12 cm) facing the camera.
fn plate_points(p: &SceneParams, rng: &mut ChaCha8Rng, pts: &mut Vec<[f64; 3]>) {
    for _ in 0..p.plates {
        let c = [
            rng.gen_range(0.3..9.7),
            rng.gen_range(-0.3..0.3),
            rng.gen_range(0.6..2.9),
        ];
        let rad = rng.gen_range(0.08..0.12);
        let n = (std::f64::consts::PI * (rad * 100.0f64).powi(2) * 3.0) as usize;
        for _ in 0..n {
            let (a, b): (f64, f64) = (rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0));
            if a * a + b * b > 1.0 {
                continue;
            }
            pts.push([c[0] + a * rad, c[1] + 0.002 * normal(rng), c[2] + b * rad]);
        }
    }
}

/// Detection scores against the truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Score {
    /// Detections matched to a true apple.
    pub true_positives: usize,
    /// Detections matched to none.
    pub false_positives: usize,
    /// True apples matched by none.
    pub false_negatives: usize,
    /// TP / (TP + FP).
    pub precision: f64,
    /// TP / (TP + FN).
    pub recall: f64,
    /// Harmonic mean of precision and recall.
    pub f1: f64,
    /// Mean |r_detected − r_true| over matches, metres.
    pub radius_mae: f64,
}

/// Greedy one-to-one matching by centre distance: a detection matches a true apple when its
/// centre lies within half the true radius of the true centre.
pub fn score(detected: &[Apple], truth: &[TruthApple]) -> Score {
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (i, d) in detected.iter().enumerate() {
        for (j, t) in truth.iter().enumerate() {
            let dist = ((d.centre[0] - t.centre[0]).powi(2)
                + (d.centre[1] - t.centre[1]).powi(2)
                + (d.centre[2] - t.centre[2]).powi(2))
            .sqrt();
            if dist <= 0.5 * t.radius {
                pairs.push((dist, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut used_d = vec![false; detected.len()];
    let mut used_t = vec![false; truth.len()];
    let (mut tp, mut err) = (0usize, 0.0);
    for (_, i, j) in pairs {
        if !used_d[i] && !used_t[j] {
            used_d[i] = true;
            used_t[j] = true;
            tp += 1;
            err += (detected[i].radius - truth[j].radius).abs();
        }
    }
    let fp = detected.len() - tp;
    let fn_ = truth.len() - tp;
    let precision = if detected.is_empty() {
        0.0
    } else {
        tp as f64 / detected.len() as f64
    };
    let recall = if truth.is_empty() {
        0.0
    } else {
        tp as f64 / truth.len() as f64
    };
    let f1 = if precision + recall > 0.0 {
        2.0 * precision * recall / (precision + recall)
    } else {
        0.0
    };
    Score {
        true_positives: tp,
        false_positives: fp,
        false_negatives: fn_,
        precision,
        recall,
        f1,
        radius_mae: if tp > 0 { err / tp as f64 } else { 0.0 },
    }
}

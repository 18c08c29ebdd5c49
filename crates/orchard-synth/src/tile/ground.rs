//! The ground between the tile's alleys: soil strips, wheel tracks and grass, the red marker
//! plate of the block, and fallen apples lying in the grass (upper part visible, no canopy
//! occlusion).

use super::{dot, gauss, unit, TileGen, TilePoints};
use crate::labels;
use crate::mix_seed;
use crate::noise::noise2;
use crate::scene::{hsv_to_rgb16, view_directions};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// The block's red marker plate on the ground (hedge-local u, w centre; half side, metres).
struct Plate {
    c: [f64; 2],
    half: f64,
}

/// A fallen apple: hedge-local (u, w) centre and radius, metres.
type Fallen = ([f64; 2], f64);

/// Adds the ground, plate and fallen-apple points of the tile from its ground seed; returns
/// the number of fallen apples.
pub(super) fn ground_points(g: &TileGen, pts: &mut TilePoints) -> usize {
    let (spec, p) = (&g.ctx.spec, &g.ctx.sc.p);
    let bu = spec.block_u;
    let mut grng = g.seed(5);
    let plate_side = if spec.block % 2 == 0 { 1.0 } else { -1.0 };
    let plate = Plate {
        c: [spec.block_u[0] + 0.3, plate_side * 0.95],
        half: 0.15,
    };
    let n_fallen = grng.gen_range(0..=p.fallen_apples_max);
    let mut fallen: Vec<Fallen> = Vec::new();
    for _ in 0..n_fallen {
        let r = g.radius(&mut grng);
        let u = grng.gen_range(bu[0] + 0.1..bu[1] - 0.1);
        let w = (if grng.gen::<bool>() { 1.0 } else { -1.0 }) * grng.gen_range(0.35..1.4);
        fallen.push(([u, w], r));
    }
    soil_points(g, &mut grng, &plate, &fallen, pts);
    plate_points(g, &mut grng, &plate, pts);
    fallen_apple_points(g, &mut grng, &fallen, pts);
    n_fallen
}

/// Adds the soil and grass points (few under the canopy, none under the plate or a fallen
/// apple).
fn soil_points(
    g: &TileGen,
    grng: &mut ChaCha8Rng,
    plate: &Plate,
    fallen: &[Fallen],
    pts: &mut TilePoints,
) {
    let (ctx, sc, spec, p) = (&g.ctx, g.ctx.sc, &g.ctx.spec, &g.ctx.sc.p);
    let (hb, dens_ground) = (g.hb, g.dens_ground);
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
        if (u - plate.c[0]).abs() < plate.half && (w - plate.c[1]).abs() < plate.half {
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
        pts.push(g.jitter(grng, [u, v, z]), rgb, labels::GROUND);
    }
}

/// Adds the points of the red marker plate, 12 mm above the ground.
fn plate_points(g: &TileGen, grng: &mut ChaCha8Rng, plate: &Plate, pts: &mut TilePoints) {
    let (sc, spec, dens_ground) = (g.ctx.sc, &g.ctx.spec, g.dens_ground);
    let n_plate = ((2.0 * plate.half).powi(2) * dens_ground * 3.0).round() as usize;
    for _ in 0..n_plate {
        let u = plate.c[0] + grng.gen_range(-plate.half..plate.half);
        let w = plate.c[1] + grng.gen_range(-plate.half..plate.half);
        let v = spec.v_row + w;
        let rgb = hsv_to_rgb16(
            0.0 + 0.006 * gauss(grng),
            grng.gen_range(0.75..0.88),
            grng.gen_range(0.55..0.7),
        );
        pts.push(
            g.jitter(grng, [u, v, sc.ground_z(u, v) + 0.012]),
            rgb,
            labels::PLATE,
        );
    }
}

/// Adds the points of the fallen apples seen from at least two views.
fn fallen_apple_points(
    g: &TileGen,
    grng: &mut ChaCha8Rng,
    fallen: &[Fallen],
    pts: &mut TilePoints,
) {
    let (sc, spec, traits) = (g.ctx.sc, &g.ctx.spec, &g.ctx.traits);
    let views = view_directions();
    for (c, r) in fallen {
        let v = spec.v_row + c[1];
        let cz = sc.ground_z(c[0], v) + 0.6 * r;
        let n_cand =
            (4.0 * std::f64::consts::PI * (r * 100.0).powi(2) * traits.apple_density_per_cm2)
                .round() as usize;
        for _ in 0..n_cand {
            let n = unit(grng);
            if n[2] < -0.4 || views.iter().filter(|d| dot(n, **d) > 0.05).count() < 2 {
                continue;
            }
            let rgb = hsv_to_rgb16(
                grng.gen_range(0.0..0.04),
                grng.gen_range(0.5..0.7),
                grng.gen_range(0.3..0.5),
            );
            pts.push(
                g.jitter(grng, [c[0] + r * n[0], v + r * n[1], cz + r * n[2]]),
                rgb,
                labels::FALLEN_APPLE,
            );
        }
    }
}

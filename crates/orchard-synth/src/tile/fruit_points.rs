//! Points on the fruit surfaces: candidate points on each sphere, kept when at least two views
//! see them past leaves and other fruits, coloured by the apple's tone (base hue, blush,
//! yellow ground colour, streaks), light, shade and the flight's effect.

use super::{dot, gauss, norm, unit, Fruit, FruitGrid, TileApple, TileGen, TilePoints};
use crate::labels::{self, APPLE_BASE};
use crate::mix_seed;
use crate::noise::noise3;
use crate::scene::hsv_to_rgb16;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Adds the visible surface points of every fruit and records each apple's visible fraction
/// and point count.
pub(super) fn fruit_points(
    g: &TileGen,
    fruits: &[Fruit],
    grid: &FruitGrid,
    apples: &mut [TileApple],
    pts: &mut TilePoints,
) {
    for fi in 0..fruits.len() {
        fruit_surface(g, fi, fruits, grid, apples, pts);
    }
}

/// Adds the visible surface points of fruit `fi`, each fruit from its own seeds.
fn fruit_surface(
    g: &TileGen,
    fi: usize,
    fruits: &[Fruit],
    grid: &FruitGrid,
    apples: &mut [TileApple],
    pts: &mut TilePoints,
) {
    let (ctx, spec, traits, p, cult) = (&g.ctx, &g.ctx.spec, &g.ctx.traits, &g.ctx.sc.p, g.cult);
    let f = &fruits[fi];
    let light_dir = |side: f64| norm([0.2, side * 0.3, 0.93]);
    let spec_dir = |side: f64| norm([0.0, side * 0.6, 0.8]);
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
    let (hue0, sat0, val0, yellow, effect) = flight_tone(p, &mut erng, hue0, sat0, val0, yellow);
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
        if ctx.seen(q, n, fruits, grid, fi, 2) < 2 {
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
        pts.push(g.jitter(&mut frng, world), rgb, label);
        n_pts += 1;
    }
    if let Some(a) = f.apple {
        apples[a].visible_fraction = visible as f64 / n_cand as f64;
        apples[a].n_points = n_pts;
    }
}

/// The flight's effect on one apple's base tone ([`crate::hard`]; unchanged when it is off).
fn flight_tone(
    p: &crate::SynthParams,
    rng: &mut ChaCha8Rng,
    hue: f64,
    sat: f64,
    val: f64,
    yellow: f64,
) -> (f64, f64, f64, f64, crate::hard::AppleEffect) {
    let e = p.flight.apple(
        rng,
        crate::hard::Tone {
            hue,
            sat,
            val,
            yellow,
        },
    );
    (e.tone.hue, e.tone.sat, e.tone.val, e.tone.yellow, e)
}

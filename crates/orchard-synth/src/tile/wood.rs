//! Bark: the colour of a tree's wood (grey-brown, or reddish-brown on the red-barked trees of
//! a harder flight) and the low scaffold limbs of a harder flight, both confounders for a
//! colour rule that reaches towards orange.

use super::{dot, gauss, norm, TileGen, TilePoints};
use crate::labels;
use crate::mix_seed;
use crate::noise::hash3;
use crate::scene::hsv_to_rgb16;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// The bark colour of a point of tree `tree` (the tree position in the tile): grey-brown
/// (hue 0.07, saturation 0.2–0.35, value 0.2–0.4), or on a red-barked tree a reddish-brown of
/// the tree's own hue (0.035–0.075: mostly just outside the paper's red band, hue ≤ 0.04),
/// saturation 0.25–0.45, value 0.22–0.44. Draws the same three
/// numbers either way, so the tile's other random draws do not move.
pub(super) fn bark_rgb(g: &TileGen, rng: &mut ChaCha8Rng, tree: i64) -> [u16; 3] {
    let dh = 0.01 * gauss(rng);
    let s = rng.gen_range(0.2..0.35);
    let v = rng.gen_range(0.2..0.4);
    match red_bark_hue(g, tree) {
        None => hsv_to_rgb16(0.07 + dh, s, v),
        Some(h) => hsv_to_rgb16(
            (h + 0.6 * dh).rem_euclid(1.0),
            0.25 + (s - 0.2) * (0.2 / 0.15),
            1.1 * v,
        ),
    }
}

/// The hue of tree `tree`'s reddish bark, or `None` when its bark is grey-brown (always so
/// while the flight's `red_bark_share` is 0). A hash of the run seed, tile and tree, so every
/// point of a tree agrees without a shared generator.
fn red_bark_hue(g: &TileGen, tree: i64) -> Option<f64> {
    let p = &g.ctx.sc.p;
    let share = p.flight.red_bark_share;
    if share <= 0.0 {
        return None;
    }
    let seed = mix_seed(p.seed, &[g.ctx.spec.index as u64, 0xba4c]);
    (hash3(tree, 0, 0, seed) < share).then(|| 0.035 + 0.04 * hash3(tree, 1, 0, seed))
}

/// Adds the low scaffold limbs of the harder flight (`flight.low_limbs_max` per tree at most;
/// nothing and no draw when 0), from the tile's limb seed: bark cylinders leaving the trunk
/// 0.35–0.7 m above the ground, mostly along the row (within ±40°), rising up to 20°, 0.25–0.6 m
/// long, radius 1.5–3.5 cm tapering to 60 %. Surface points are kept where at least two views
/// see them (the limbs hang at the canopy bottom, so leaves are not traced for them); their
/// density is half the block's apple density.
pub(super) fn limb_points(g: &TileGen, pts: &mut TilePoints) {
    let (ctx, spec, p) = (&g.ctx, &g.ctx.spec, &g.ctx.sc.p);
    let max = p.flight.low_limbs_max;
    if max == 0 {
        return;
    }
    let mut rng = g.seed(7);
    let dens = 0.5 * g.dens_apple;
    for k in 0..spec.positions {
        let u_k = spec.first_tree_u + k as f64 * g.s;
        if u_k > ctx.u_end {
            continue;
        }
        for _ in 0..rng.gen_range(0..=max) {
            let h0 = rng.gen_range(0.35..0.7);
            let along = if rng.gen::<bool>() { 1.0 } else { -1.0 };
            let a: f64 = rng.gen_range(-0.7..0.7);
            let tilt: f64 = rng.gen_range(0.0..0.35);
            let d = [
                along * a.cos() * tilt.cos(),
                a.sin() * tilt.cos(),
                tilt.sin(),
            ];
            let len = rng.gen_range(0.25..0.6);
            let r0 = rng.gen_range(0.015..0.035);
            let e1 = norm([d[1], -d[0], 0.0]); // d × up: horizontal, across the limb
            let e2 = [
                d[1] * e1[2] - d[2] * e1[1],
                d[2] * e1[0] - d[0] * e1[2],
                d[0] * e1[1] - d[1] * e1[0],
            ];
            let n = (std::f64::consts::TAU * r0 * len * dens).round() as usize;
            for _ in 0..n {
                let t = rng.gen_range(0.0..len);
                let phi = rng.gen_range(0.0..std::f64::consts::TAU);
                let r = r0 * (1.0 - 0.4 * t / len);
                let nrm: [f64; 3] = std::array::from_fn(|i| phi.cos() * e1[i] + phi.sin() * e2[i]);
                if ctx.views.iter().filter(|v| dot(nrm, **v) > 0.05).count() < 2 {
                    continue;
                }
                let x: [f64; 3] = std::array::from_fn(|i| d[i] * t + r * nrm[i]);
                let world = [u_k + x[0], spec.v_row + x[1], h0 + x[2] + g.gz_row(u_k)];
                let rgb = bark_rgb(g, &mut rng, k as i64);
                pts.push(g.jitter(&mut rng, world), rgb, labels::WOOD);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::hard::FlightEffects;
    use crate::{generate, labels, Preset, SynthParams};
    use orchard_uav::colour::rgb_to_hsv;

    /// (wood points, wood points of the reddish-brown tone: saturation above the grey-brown
    /// bark's 0.35 and hue 0.02–0.09) of a tiny orchard.
    fn wood(p: &SynthParams) -> (usize, usize) {
        let o = generate(p).unwrap();
        let (mut n, mut reddish) = (0, 0);
        for (i, l) in o.labels.iter().enumerate() {
            if *l != labels::WOOD {
                continue;
            }
            n += 1;
            let c = o.cloud.rgb[i];
            let hsv = rgb_to_hsv(
                c[0] as f64 / 65535.0,
                c[1] as f64 / 65535.0,
                c[2] as f64 / 65535.0,
            );
            if hsv.s > 0.36 && (0.02..0.09).contains(&hsv.h) {
                reddish += 1;
            }
        }
        (n, reddish)
    }

    #[test]
    fn hard_flight_adds_reddish_bark_and_low_limbs_and_the_default_has_neither() {
        let base = SynthParams {
            seed: 3,
            ..SynthParams::preset(Preset::Tiny)
        };
        let hard = base.clone().hard();
        let plain_bark = SynthParams {
            flight: FlightEffects {
                red_bark_share: 0.0,
                low_limbs_max: 0,
                ..hard.flight
            },
            ..hard.clone()
        };
        let (n_default, red_default) = wood(&base);
        let (n_plain, red_plain) = wood(&plain_bark);
        let (n_hard, red_hard) = wood(&hard);
        // Grey-brown bark stays out (a stray point at the saturation edge aside).
        assert!(red_default * 100 <= n_default && red_plain * 100 <= n_plain);
        // The limbs add bark points; a good share of the bark is reddish.
        assert!(n_hard > n_plain + 500, "{n_plain} -> {n_hard}");
        assert!(
            red_hard as f64 > 0.2 * n_hard as f64,
            "{red_hard} of {n_hard} ({red_default} of {n_default}, {red_plain} of {n_plain})"
        );
        assert!(n_default > 0);
        assert!(FlightEffects {
            low_limbs_max: 11,
            ..FlightEffects::hard()
        }
        .check()
        .is_err());
    }
}

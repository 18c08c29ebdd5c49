//! The `paper`, `long` and `hard` scenes: the paper's 21 m of two rows at the measured
//! positions, a 100 m lane, and 21 m of touching, lobed crowns with workers, posts and a bin.

use super::{
    behind_row, fruit_bin, harmonics, polygon, side_row, solid_circle, Route, Side, TruthTree,
    Walker, World,
};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::f64::consts::TAU;

/// The paper's trees: (x, y) centres and outline lengths, left then right.
const PAPER_LEFT: [(f64, f64, f64); 7] = [
    (-2.34, 0.95, 3.83),
    (-2.27, 4.08, 5.03),
    (-2.23, 7.59, 4.08),
    (-2.63, 10.57, 2.82),
    (-2.71, 14.23, 2.67),
    (-2.11, 17.84, 2.98),
    (-2.55, 20.29, 3.92),
];
const PAPER_RIGHT: [(f64, f64, f64); 7] = [
    (1.86, 1.61, 2.83),
    (1.94, 4.51, 4.40),
    (1.37, 7.18, 4.24),
    (1.28, 11.16, 2.98),
    (1.88, 15.32, 3.61),
    (1.76, 18.05, 3.30),
    (2.21, 20.68, 4.46),
];

/// The paper's scene (Wang et al. 2022, Fig. 7): its 21 m of two rows at the measured
/// positions and crown sizes, with the rows behind.
pub(super) fn paper_world(rng: &mut ChaCha8Rng) -> World {
    let mut statics = Vec::new();
    let mut truth = Vec::new();
    let walkers = Vec::new();
    for (list, side) in [(&PAPER_LEFT, Side::Left), (&PAPER_RIGHT, Side::Right)] {
        for &(x, y, len) in list.iter() {
            let r = len / TAU;
            let h = harmonics(rng, 0.06);
            statics.push(polygon([x, y], r, &h, 64));
            truth.push(TruthTree {
                side,
                x,
                y,
                radius_m: r,
                row: side_row(side),
            });
        }
    }
    behind_row(rng, -6.4, 0.5, 22.0, &mut statics);
    behind_row(rng, 5.9, 1.0, 22.0, &mut statics);
    World {
        statics,
        walkers,
        truth,
        lane_x: -0.3,
        y0: -2.0,
        y1: 23.0,
        noise_scale: 1.0,
        dropout: 0.01,
        bumps: false,
        pause: None,
        vibration_scale: 1.0,
        route: Route::Straight,
    }
}

/// A 100 m lane of 34 trees a side, one tree missing on the left and one forked crown on
/// the right.
pub(super) fn long_world(rng: &mut ChaCha8Rng) -> World {
    let mut statics = Vec::new();
    let mut truth = Vec::new();
    let walkers = Vec::new();
    let n = 34;
    let missing = rng.gen_range(3..n - 3);
    let forked = rng.gen_range(3..n - 3);
    for (side, x) in [(Side::Left, -2.0), (Side::Right, 2.0)] {
        for i in 0..n {
            let y = 1.0 + i as f64 * 3.0 + rng.gen_range(-0.15..0.15);
            let x = x + rng.gen_range(-0.1..0.1);
            if side == Side::Left && i == missing {
                continue;
            }
            if side == Side::Right && i == forked {
                // Two leaders: a two-lobed crown along the row.
                let r = 0.68;
                let o = polygon([x, y], r, &[(2.0, 0.22, 0.0), (4.0, 0.04, 0.3)], 64);
                statics.push(o);
                truth.push(TruthTree {
                    side,
                    x,
                    y,
                    radius_m: r,
                    row: side_row(side),
                });
                continue;
            }
            let r = rng.gen_range(0.42..0.80);
            let h = harmonics(rng, 0.06);
            statics.push(polygon([x, y], r, &h, 64));
            truth.push(TruthTree {
                side,
                x,
                y,
                radius_m: r,
                row: side_row(side),
            });
        }
    }
    behind_row(rng, -6.0, 0.5, 102.0, &mut statics);
    behind_row(rng, 6.0, 1.0, 102.0, &mut statics);
    World {
        statics,
        walkers,
        truth,
        lane_x: 0.0,
        y0: -2.0,
        y1: 102.0,
        noise_scale: 1.0,
        dropout: 0.01,
        bumps: false,
        pause: None,
        vibration_scale: 1.0,
        route: Route::Straight,
    }
}

/// 21 m of touching, strongly lobed crowns with a fruit bin in a gap, posts, a standing and
/// a walking worker, noisier beams and a bumpy ride.
pub(super) fn hard_world(rng: &mut ChaCha8Rng) -> World {
    let mut statics = Vec::new();
    let mut truth = Vec::new();
    let mut walkers = Vec::new();
    for (side, x) in [(Side::Left, -2.1), (Side::Right, 2.1)] {
        let mut y = 1.0;
        let mut prev_r = 0.0;
        let mut i = 0;
        let bin_at = 4;
        while y < 22.0 {
            let r = rng.gen_range(0.55..0.80);
            if i > 0 {
                y += prev_r + r + rng.gen_range(0.05..0.25);
            }
            if y >= 22.0 {
                break;
            }
            if side == Side::Right && i == bin_at {
                prev_r = fruit_bin([x, y], &mut statics);
                i += 1;
                continue;
            }
            let h = harmonics(rng, 0.14);
            statics.push(polygon([x + rng.gen_range(-0.1..0.1), y], r, &h, 64));
            truth.push(TruthTree {
                side,
                x,
                y,
                radius_m: r,
                row: side_row(side),
            });
            // Posts in the row line, at the lane edge of every third gap.
            if i % 3 == 1 {
                let px = x + if side == Side::Left { 0.7 } else { -0.7 };
                statics.push(solid_circle([px, y + r + 0.1], 0.05));
            }
            prev_r = r;
            i += 1;
        }
        let _ = prev_r;
    }
    // A standing worker at the left row, a walking one along the right row (against us).
    statics.push(solid_circle([-1.2, 9.5], 0.22));
    walkers.push(Walker {
        start: [1.1, 22.0],
        vel: [0.0, -1.0],
        r: 0.22,
    });
    behind_row(rng, -6.1, 0.5, 22.0, &mut statics);
    behind_row(rng, 6.1, 1.0, 22.0, &mut statics);
    World {
        statics,
        walkers,
        truth,
        lane_x: 0.0,
        y0: -2.0,
        y1: 23.0,
        noise_scale: 1.7,
        dropout: 0.05,
        bumps: true,
        pause: None,
        vibration_scale: 1.0,
        route: Route::Straight,
    }
}

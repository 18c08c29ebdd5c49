//! The `dense` scene: a row as hard as a real one gets, with nothing fixed that a detector
//! could lean on.
//!
//! Per run, the crown size (mean radius 0.35–0.75 m, so up to 1.7 m across, each crown ±15 %)
//! and the foliage (mean beam depth 2–15 cm: from a dense shell to a filled blob) are drawn, and
//! the trees stand so close that neighbours touch or overlap (gaps −0.15 to +0.15 m). Crowns are
//! strongly lobed, a quarter of them two-lobed; each has one or two foliage gaps (sectors that
//! most beams pass through). Between and in front of them: posts (0.05 m radius) in the row line,
//! a fruit bin (1.2 × 1.0 m, straight edges) in one gap, a worker standing at a crown, two
//! walking (0.15–0.2 m radius; one along each row, one crossing the lane). The ride vibrates
//! twice as hard as the other scenes', with tilt bumps, noise and dropouts as in `hard`, and the
//! robot stands still for 5 s in the middle (the walkers keep walking).

use super::{
    behind_row, fruit_bin, harmonics, polygon, solid_circle, Side, TruthTree, Walker, World,
};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::f64::consts::TAU;

/// Length of the rows, metres.
const ROW_M: f64 = 25.0;

/// Builds the dense scene.
pub(super) fn dense_world(rng: &mut ChaCha8Rng) -> World {
    let mut statics = Vec::new();
    let mut truth = Vec::new();
    let r_mean = rng.gen_range(0.35..0.75);
    let depth = rng.gen_range(0.02..0.15);
    let half_lane = rng.gen_range(1.6..2.4f64).max(r_mean + 1.1);
    for (side, x) in [(Side::Left, -half_lane), (Side::Right, half_lane)] {
        let mut y = 1.0;
        let mut prev_r = 0.0;
        let mut i = 0;
        let bin_at = rng.gen_range(2..5);
        loop {
            let r = r_mean * rng.gen_range(0.85..1.15);
            if i > 0 {
                y += prev_r + r + rng.gen_range(-0.15..0.15);
            }
            if y >= ROW_M {
                break;
            }
            if side == Side::Right && i == bin_at {
                prev_r = fruit_bin([x, y], &mut statics);
                i += 1;
                continue;
            }
            let mut o = if rng.gen::<f64>() < 0.25 {
                // Two leaders: a two-lobed crown, lobes along the row.
                let h = [(
                    2.0,
                    rng.gen_range(0.18..0.28),
                    TAU / 4.0 + rng.gen_range(-0.3..0.3),
                )];
                polygon([x, y], r, &h, 72)
            } else {
                let h = harmonics(rng, 0.16);
                polygon([x + rng.gen_range(-0.1..0.1), y], r, &h, 72)
            };
            o.depth_m = depth;
            for _ in 0..rng.gen_range(1..=2) {
                o.gaps
                    .push((rng.gen_range(0.0..TAU), rng.gen_range(0.1..0.3)));
            }
            statics.push(o);
            truth.push(TruthTree {
                side,
                x,
                y,
                radius_m: r,
            });
            if i % 3 == 1 {
                let px = x + if side == Side::Left {
                    r * 0.9
                } else {
                    -r * 0.9
                };
                statics.push(solid_circle([px, y + r + 0.05], 0.05));
            }
            prev_r = r;
            i += 1;
        }
    }
    // A worker standing at the left row.
    let stand_y = rng.gen_range(6.0..18.0);
    statics.push(solid_circle([-half_lane + r_mean + 0.3, stand_y], 0.18));
    let walkers = vec![
        // Along the right row, against the robot.
        Walker {
            start: [half_lane - r_mean - 0.5, ROW_M],
            vel: [0.0, -rng.gen_range(0.6..1.2)],
            r: rng.gen_range(0.15..0.2),
        },
        // Along the left row, with the robot, slowly.
        Walker {
            start: [-half_lane + r_mean + 0.6, 2.0],
            vel: [0.0, rng.gen_range(0.2..0.4)],
            r: rng.gen_range(0.15..0.2),
        },
        // Across the lane, ahead of the robot.
        Walker {
            start: [-half_lane, rng.gen_range(8.0..16.0)],
            vel: [rng.gen_range(0.05..0.1), 0.0],
            r: 0.15,
        },
    ];
    behind_row(rng, -2.0 * half_lane - 2.0, 0.5, ROW_M, &mut statics);
    behind_row(rng, 2.0 * half_lane + 2.0, 1.0, ROW_M, &mut statics);
    World {
        statics,
        walkers,
        truth,
        lane_x: 0.0,
        y0: -2.0,
        y1: ROW_M + 1.0,
        noise_scale: 1.7,
        dropout: 0.05,
        bumps: true,
        pause: Some((ROW_M / 2.0, 5.0)),
        vibration_scale: 2.0,
    }
}

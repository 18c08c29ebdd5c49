//! The `serpentine` scene: three tree rows and the two alleys between them, driven as a robot
//! covers a field: up the first alley, a U-turn at the headland, back down the second.
//!
//! Rows stand 4 m apart at x = −2, 2 and 6 m (the alleys at x = 0 and 4 m); each holds trees
//! every 3 m (±0.15 m, x ±0.1 m) from y = 1 m to the row end at 25 m, with radii in
//! [0.42, 0.80] m and mild lobes, as the 100 m scene. The middle row is seen from both alleys,
//! once from each side. One more row stands behind each outer row. The robot drives from
//! y = −2 m to 27 m, turns right on a half circle of 2 m radius beyond the row ends, and drives
//! back to y = −2 m. Truth rows are numbered 1 (left of the first alley) to 3.

use super::{behind_row, harmonics, polygon, Route, Side, TruthTree, World};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Distance between rows (and between alleys), metres.
const ROW_SPACING_M: f64 = 4.0;
/// Where the rows end, metres along y.
const ROW_END_M: f64 = 25.0;

/// Builds the serpentine scene.
pub(super) fn serpentine_world(rng: &mut ChaCha8Rng) -> World {
    let mut statics = Vec::new();
    let mut truth = Vec::new();
    for row in 1..=3usize {
        let x0 = -2.0 + (row - 1) as f64 * ROW_SPACING_M;
        // Side relative to the first alley that sees the row (the third row: the second alley,
        // driven down, has it on its left).
        let side = if row == 2 { Side::Right } else { Side::Left };
        let mut y = 1.0;
        while y <= ROW_END_M {
            let yy = y + rng.gen_range(-0.15..0.15);
            let x = x0 + rng.gen_range(-0.1..0.1);
            let r = rng.gen_range(0.42..0.80);
            let h = harmonics(rng, 0.06);
            statics.push(polygon([x, yy], r, &h, 64));
            truth.push(TruthTree {
                side,
                x,
                y: yy,
                radius_m: r,
                row,
            });
            y += 3.0;
        }
    }
    behind_row(rng, -6.0, 0.5, ROW_END_M + 0.5, &mut statics);
    behind_row(rng, 10.0, 1.0, ROW_END_M + 0.5, &mut statics);
    World {
        statics,
        walkers: Vec::new(),
        truth,
        lane_x: 0.0,
        y0: -2.0,
        y1: ROW_END_M + 2.0,
        noise_scale: 1.0,
        dropout: 0.01,
        bumps: false,
        pause: None,
        vibration_scale: 1.0,
        route: Route::Serpentine(ROW_SPACING_M / 2.0),
    }
}

//! Growth from red seeds: apples whose blush is too orange, too pale or too small for the red
//! rule, found with the fruit-coloured points around the red points no kept sphere explains.
//!
//! # Why
//! An immature or yellow-sided apple shows the red rule only a few points (the reddest tail of
//! an orange blush): too few for a sphere of `min_inliers`, though the cloud holds its whole
//! visible side in orange and yellow points. On our harder synthetic flights the apples with
//! fewer than 30 red points were 242 of the 305 missed apples ≥ 25 % seen, all with 50–400
//! points on their surface (BENCHMARKS.md, issue 15, session 11). Widening the red rule itself
//! keeps reddish-brown bark and soil everywhere; growing only from red points that no apple
//! explains keeps the extra points where there is red evidence.
//!
//! # Method
//! The clip keeps, besides the red points, the *near-red* points of each block: not red, but of
//! a fruit colour (hue ≤ `hue_max` or in the red rule's high band, saturation ≥
//! `near_saturation_min`, value ≤ the red rule's `value_max`). After the red passes, the red points
//! no kept sphere explains (farther than r + the RANSAC threshold from every kept centre) are
//! seeds; the near-red points within `reach_m` of a seed and explained by no kept sphere join
//! them, and the detector's passes run once more on that set (pass numbers after the red
//! passes, the same tests, the overlap rule against every kept apple). A sphere of these passes
//! must also hold at least `min_red_inliers` red inliers, so a cluster of bark or soil points
//! next to one stray red point does not become an apple.
//!
//! # Default
//! On (`[detect.grow] enabled = true`; the paper's configuration turns it off). With the
//! saturation test (`detect/saturation.rs`, share 0.6) it lifts recall and F1 on our harder
//! synthetic flights by 8–10 points and F1 on the foreign orchards, at 0.2–0.7 points of
//! precision on our medium synth and the foreign orchards (BENCHMARKS.md, "Detector accuracy,
//! session 11" and "session 13"; the cost in `process` on the medium synth: "session 13").

use super::{Apple, CellMap, CentreGrid};
use crate::colour::{rgb_to_hsv, RedFilter};
use orchard_core::floor::floor;
use orchard_core::{Error, Result};
use serde::{Deserialize, Serialize};

/// Parameters of the growth from red seeds (`[detect.grow]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Grow {
    /// Run the growth (the clip then keeps the near-red points). On by default (off in the
    /// paper's configuration; BENCHMARKS.md, sessions 11 and 13).
    pub enabled: bool,
    /// Largest hue of a near-red point (0–1; orange is about 0.08, yellow 1/6).
    pub hue_max: f64,
    /// Smallest saturation of a near-red point (0–1).
    pub near_saturation_min: f64,
    /// Near-red points this close to an unexplained red point join the growth, metres.
    pub reach_m: f64,
    /// Fewest red inliers of a sphere found by the growth.
    pub min_red_inliers: usize,
}

impl Default for Grow {
    fn default() -> Self {
        Grow {
            enabled: true,
            hue_max: 0.08,
            near_saturation_min: 0.3,
            reach_m: 0.04,
            min_red_inliers: 3,
        }
    }
}

impl Grow {
    /// Checks the parameters; errors name the config key.
    pub fn check(&self) -> Result<()> {
        for (name, v) in [
            ("detect.grow.hue_max", self.hue_max),
            ("detect.grow.near_saturation_min", self.near_saturation_min),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(Error::param(name, format!("must be in [0, 1], got {v}")));
            }
        }
        if !(self.reach_m.is_finite() && self.reach_m > 0.0) {
            return Err(Error::param(
                "detect.grow.reach_m",
                format!("must be > 0 metres, got {}", self.reach_m),
            ));
        }
        Ok(())
    }

    /// True when a normalised RGB colour (each 0–1) that `red` does not call red is near-red:
    /// a fruit colour the growth may use (see the module docs).
    pub fn is_near_red(&self, red: &RedFilter, rgb: [f32; 3]) -> bool {
        // Below hue 1/6 (or above 5/6) red must be the largest channel: most canopy points
        // fail this before any division.
        if self.hue_max < 1.0 / 6.0
            && red.hue_high_min > 5.0 / 6.0
            && !(rgb[0] > rgb[1] && rgb[0] > rgb[2])
        {
            return false;
        }
        let c = rgb_to_hsv(rgb[0] as f64, rgb[1] as f64, rgb[2] as f64);
        (c.h <= self.hue_max || c.h >= red.hue_high_min)
            && c.s >= self.near_saturation_min
            && c.v <= red.value_max
            && !red.is_red_hsv(c)
    }
}

/// The points of the growth passes (centred frame, canonical order) and which of them are red:
/// the red points no kept apple explains, and the near-red points within `reach_m` of one of
/// them that no kept apple explains either.
pub(super) fn seeded_points(
    red: &[[f64; 3]],
    near: &[[f64; 3]],
    kept: &[Apple],
    threshold: f64,
    reach_m: f64,
    radius_max: f64,
) -> (Vec<[f64; 3]>, Vec<bool>) {
    let mut grid = CentreGrid::new(2.0 * radius_max + threshold);
    for (i, a) in kept.iter().enumerate() {
        grid.insert(&a.centre, i);
    }
    // only a centre within the largest radius + threshold of a point can explain it
    let reach = CentreGrid::point_reach(kept, threshold);
    let explained = |p: &[f64; 3]| {
        grid.near_within(p, reach, |id| {
            let a = &kept[id];
            let r = a.radius + threshold;
            dist_sq(p, &a.centre) <= r * r
        })
    };
    let seeds: Vec<[f64; 3]> = red.iter().filter(|p| !explained(p)).copied().collect();
    let key = |p: &[f64; 3]| -> [i64; 3] { std::array::from_fn(|k| floor(p[k] / reach_m) as i64) };
    let mut cells: CellMap<Vec<usize>> = CellMap::default();
    for (i, p) in seeds.iter().enumerate() {
        cells.entry(key(p)).or_default().push(i);
    }
    let reach_sq = reach_m * reach_m;
    let near_seed = |p: &[f64; 3]| {
        let k = key(p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(v) = cells.get(&[k[0] + dx, k[1] + dy, k[2] + dz]) {
                        if v.iter().any(|&i| dist_sq(p, &seeds[i]) <= reach_sq) {
                            return true;
                        }
                    }
                }
            }
        }
        false
    };
    let mut all: Vec<([f64; 3], bool)> = seeds.iter().map(|p| (*p, true)).collect();
    all.extend(
        near.iter()
            .filter(|p| near_seed(p) && !explained(p))
            .map(|p| (*p, false)),
    );
    all.sort_by(|a, b| orchard_core::point_order::compare_points(&a.0, &b.0));
    all.into_iter().unzip()
}

fn dist_sq(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rgb(r: u8, g: u8, b: u8) -> [f32; 3] {
        [r as f32 / 255.0, g as f32 / 255.0, b as f32 / 255.0]
    }

    #[test]
    fn near_red_is_orange_not_red_green_or_grey() {
        let (g, red) = (Grow::default(), RedFilter::paper());
        assert!(g.is_near_red(&red, rgb(150, 60, 20))); // h 0.051, s 0.87: orange blush
        assert!(!g.is_near_red(&red, rgb(150, 40, 20))); // red (h 0.026): the red rule's
        assert!(!g.is_near_red(&red, rgb(160, 100, 40))); // h 0.083: yellow-orange
        assert!(!g.is_near_red(&red, rgb(120, 105, 100))); // s 0.17: grey-brown
        assert!(!g.is_near_red(&red, rgb(60, 140, 50))); // leaf
        assert!(!g.is_near_red(&red, rgb(230, 90, 40))); // v 0.9: highlight
        assert!(g.check().is_ok());
        assert!(Grow { reach_m: 0.0, ..g }.check().is_err());
    }

    #[test]
    fn seeds_are_unexplained_red_points_and_near_points_join_only_beside_them() {
        let kept = [Apple {
            centre: [0.0, 0.0, 0.0],
            radius: 0.04,
            pass: 1,
            inliers: 50,
            rms: 0.004,
        }];
        let red = [[0.04, 0.0, 0.0], [0.5, 0.0, 0.0]];
        let near = [
            [0.0, 0.04, 0.0], // on the kept apple: explained
            [0.52, 0.0, 0.0], // beside the free red point
            [1.0, 0.0, 0.0],  // far from every seed
        ];
        let (pts, is_red) = seeded_points(&red, &near, &kept, 0.012, 0.04, 0.058);
        assert_eq!(pts, vec![[0.5, 0.0, 0.0], [0.52, 0.0, 0.0]]);
        assert_eq!(is_red, vec![true, false]);
    }
}

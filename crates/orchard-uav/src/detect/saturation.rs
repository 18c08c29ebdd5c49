//! The saturation test: a kept sphere whose surface points are much paler than the block's own
//! apples is bark or soil of a fruit-like hue, not fruit.
//!
//! # Why
//! Reddish-brown bark passes the red rule in places and the near-red band of the growth
//! (`detect/grow.rs`) along whole limbs; where a limb is short or bent, its sphere passes every
//! shape test. What still tells it from an apple is its colour, but not against a fixed
//! threshold: saturation depends on the camera, the light and the season, so the yardstick is
//! the block's apples themselves. On our harder synthetic flight (seed 5), the spheres on bark
//! had a mean saturation of 0.35–0.37 against a median of 0.65 for the apples the red passes
//! kept in their blocks (BENCHMARKS.md, issue 15, session 11).
//!
//! # Method
//! After the growth passes, each kept sphere's saturation is the mean saturation of the
//! block's red and near-red points within the RANSAC threshold of its surface. The reference
//! m is the median of this over the spheres of the red passes (blocks with fewer than
//! `min_block_apples`, 16 by default, of them are left alone: too few for a median that stands
//! for the block's apples). A kept sphere whose saturation is below `share` × m is removed.

use super::prior::Information;
use super::{Apple, CentreGrid};
use orchard_core::{Error, Result};
use serde::{Deserialize, Serialize};

/// Parameters of the saturation test (`[detect.saturation]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SaturationTest {
    /// A kept sphere is removed when its mean surface saturation is below this share of the
    /// block's median (0–1; 0 turns the test off, as the paper's configuration does; 0.6, the
    /// default, with the growth: BENCHMARKS.md, sessions 11 and 13).
    pub share: f64,
    /// Fewest red-pass spheres (with surface points) of a block for their median to be the
    /// reference; a block with fewer is left alone (a count of spheres, ≥ 1).
    pub min_block_apples: usize,
}

impl Default for SaturationTest {
    fn default() -> Self {
        SaturationTest {
            share: 0.6,
            min_block_apples: 16,
        }
    }
}

impl SaturationTest {
    /// Checks the parameters; errors name the config key.
    pub fn check(&self) -> Result<()> {
        if !(self.share.is_finite() && (0.0..=1.0).contains(&self.share)) {
            return Err(Error::param(
                "detect.saturation.share",
                format!("must be in [0, 1], got {}", self.share),
            ));
        }
        if self.min_block_apples == 0 {
            return Err(Error::param(
                "detect.saturation.min_block_apples",
                "must be at least 1 sphere, got 0",
            ));
        }
        Ok(())
    }
}

/// The saturation (0–1) of a raw colour: (max − min) / max of the channels, whatever the colour
/// depth (it does not change when all channels are scaled alike); 0 for black.
pub fn saturation(rgb: [u16; 3]) -> f32 {
    let max = rgb[0].max(rgb[1]).max(rgb[2]);
    let min = rgb[0].min(rgb[1]).min(rgb[2]);
    if max == 0 {
        0.0
    } else {
        (max - min) as f32 / max as f32
    }
}

/// Removes the kept spheres (and their fit information, same order) that the test rejects;
/// `points` are the block's red and near-red points (centred frame) with their saturations,
/// `red_passes` the number of red passes; returns how many were removed.
pub(super) fn apply(
    kept: &mut Vec<Apple>,
    information: &mut Vec<Information>,
    points: &[([f64; 3], f32)],
    test: &SaturationTest,
    threshold: f64,
    radius_max: f64,
    red_passes: u32,
) -> usize {
    if test.share <= 0.0 || kept.is_empty() {
        return 0;
    }
    let mut grid = CentreGrid::new(2.0 * radius_max + threshold);
    for (i, a) in kept.iter().enumerate() {
        grid.insert(&a.centre, i);
    }
    // only a centre within the largest radius + threshold of a point can count it
    let reach = CentreGrid::point_reach(kept, threshold);
    let mut sum = vec![0.0f64; kept.len()];
    let mut count = vec![0usize; kept.len()];
    for (p, s) in points {
        grid.near_within(p, reach, |id| {
            let a = &kept[id];
            let d = ((p[0] - a.centre[0]).powi(2)
                + (p[1] - a.centre[1]).powi(2)
                + (p[2] - a.centre[2]).powi(2))
            .sqrt();
            if (d - a.radius).abs() <= threshold {
                sum[id] += *s as f64;
                count[id] += 1;
            }
            false
        });
    }
    let mean: Vec<Option<f64>> = sum
        .iter()
        .zip(&count)
        .map(|(s, &n)| (n > 0).then(|| s / n as f64))
        .collect();
    let mut reference: Vec<f64> = kept
        .iter()
        .zip(&mean)
        .filter(|(a, _)| a.pass <= red_passes)
        .filter_map(|(_, m)| *m)
        .collect();
    if reference.len() < test.min_block_apples.max(1) {
        return 0;
    }
    reference.sort_by(f64::total_cmp);
    let median = reference[reference.len() / 2];
    let limit = test.share * median;
    let keep: Vec<bool> = mean.iter().map(|m| m.is_none_or(|m| m >= limit)).collect();
    let removed = keep.iter().filter(|k| !**k).count();
    let mut it = keep.iter();
    kept.retain(|_| *it.next().unwrap_or(&true));
    let mut it = keep.iter();
    information.retain(|_| *it.next().unwrap_or(&true));
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    fn apple(x: f64, pass: u32) -> Apple {
        Apple {
            centre: [x, 0.0, 0.0],
            radius: 0.04,
            pass,
            inliers: 40,
            rms: 0.004,
        }
    }

    #[test]
    fn saturation_is_depth_free() {
        assert_eq!(saturation([0, 0, 0]), 0.0);
        assert!((saturation([200, 100, 50]) - 0.75).abs() < 1e-6);
        assert!((saturation([200 * 257, 100 * 257, 50 * 257]) - 0.75).abs() < 1e-6);
    }

    #[test]
    fn a_sphere_much_paler_than_the_blocks_apples_goes() {
        // 20 red-pass apples of saturation 0.7 and one growth sphere of 0.35 (bark), one of 0.5.
        let mut kept: Vec<Apple> = (0..20).map(|i| apple(i as f64 * 0.2, 1)).collect();
        kept.push(apple(10.0, 5));
        kept.push(apple(11.0, 5));
        let mut info = vec![Information::default(); kept.len()];
        let mut points = Vec::new();
        for a in &kept {
            let s = if a.centre[0] == 10.0 {
                0.35
            } else if a.centre[0] == 11.0 {
                0.5
            } else {
                0.7
            };
            for k in 0..3 {
                let mut p = a.centre;
                p[k] += a.radius;
                points.push((p, s));
            }
        }
        // share 0 judges nothing
        let (mut all, mut all_info) = (kept.clone(), info.clone());
        let off = SaturationTest {
            share: 0.0,
            ..SaturationTest::default()
        };
        assert_eq!(
            apply(&mut all, &mut all_info, &points, &off, 0.012, 0.058, 4),
            0
        );
        assert_eq!(all.len(), 22);
        let test = SaturationTest::default();
        assert_eq!(test.share, 0.6);
        let n = apply(&mut kept, &mut info, &points, &test, 0.012, 0.058, 4);
        assert_eq!(n, 1);
        assert_eq!(kept.len(), 21);
        assert_eq!(info.len(), 21);
        assert!(kept.iter().all(|a| a.centre[0] != 10.0));
        // too few reference apples: nothing is judged
        let mut few: Vec<Apple> = vec![apple(0.0, 1), apple(10.0, 5)];
        let mut info = vec![Information::default(); 2];
        assert_eq!(
            apply(&mut few, &mut info, &points, &test, 0.012, 0.058, 4),
            0
        );
        // ... unless the block minimum is lowered to what the block has: then it is judged
        let one = SaturationTest {
            min_block_apples: 1,
            ..test
        };
        assert_eq!(
            apply(&mut few, &mut info, &points, &one, 0.012, 0.058, 4),
            1
        );
        assert_eq!(few.len(), 1);
        // and 20 reference apples are too few for a minimum of 21
        let (mut all, mut all_info) = (kept.clone(), vec![Information::default(); kept.len()]);
        let strict = SaturationTest {
            min_block_apples: 22,
            ..test
        };
        assert_eq!(
            apply(&mut all, &mut all_info, &points, &strict, 0.012, 0.058, 4),
            0
        );
        assert!(strict.check().is_ok());
        let zero = SaturationTest {
            min_block_apples: 0,
            ..test
        };
        assert!(zero
            .check()
            .unwrap_err()
            .to_string()
            .contains("detect.saturation.min_block_apples"));
    }
}

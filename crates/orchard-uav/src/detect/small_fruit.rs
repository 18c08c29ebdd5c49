//! The small-fruit neighbourhood test: a kept sphere that is small for its block and has other
//! small fitted spheres around it sits among small round things, not among apples.
//!
//! # Why
//! On a pollinator tree, bunches of crabapples (fruit of 1–1.5 cm radius, a few to a spur) each
//! give a sphere just inside the radius window, and a reddish-brown limb cut into parts by the
//! split gives a row of small spheres along it. One such sphere passes every test a single
//! sphere can be put to; but it is small for the block, and so are the spheres fitted around it
//! (kept or not: RANSAC fits every cluster and part). An apple is seldom both: the apples of a
//! block are of one cultivar and season, and what is fitted around an apple is mostly its
//! neighbours. On our harder synthetic flights these spheres were the largest share of the false
//! positives (BENCHMARKS.md, issue 15, session 10).
//!
//! # Method
//! After the last pass, with m the median radius of the block's kept spheres (blocks with fewer
//! than [`MIN_APPLES`] are left alone): a kept sphere of radius below `share` × m is removed when
//! at least `neighbours` other fitted spheres (every RANSAC fit of every pass, centred farther
//! than the sphere's own radius from its centre) of radius below `share` × m lie within
//! `radius_m` of its centre.

use super::candidate::Fit;
use super::prior::Information;
use super::{Apple, CentreGrid};
use orchard_core::{Error, Result};
use serde::{Deserialize, Serialize};

/// Fewest kept spheres of a block for its median radius to be a reference.
pub const MIN_APPLES: usize = 16;

/// Parameters of the small-fruit neighbourhood test (`[detect.small_fruit]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SmallFruit {
    /// A sphere is small when its radius is below this share of the block's median kept
    /// radius (0–1; 0 turns the test off).
    pub share: f64,
    /// Fewest other small fitted spheres around a small kept sphere that remove it.
    pub neighbours: usize,
    /// Radius of the neighbourhood, metres.
    pub radius_m: f64,
}

impl Default for SmallFruit {
    fn default() -> Self {
        SmallFruit {
            share: 0.7,
            neighbours: 1,
            radius_m: 0.3,
        }
    }
}

impl SmallFruit {
    /// Checks the parameters; errors name the config key.
    pub fn check(&self) -> Result<()> {
        if !(self.share.is_finite() && (0.0..=1.0).contains(&self.share)) {
            return Err(Error::param(
                "detect.small_fruit.share",
                format!("must be in [0, 1], got {}", self.share),
            ));
        }
        if self.neighbours == 0 {
            return Err(Error::param(
                "detect.small_fruit.neighbours",
                "must be at least 1",
            ));
        }
        if !(self.radius_m.is_finite() && self.radius_m > 0.0) {
            return Err(Error::param(
                "detect.small_fruit.radius_m",
                format!("must be > 0 metres, got {}", self.radius_m),
            ));
        }
        Ok(())
    }
}

/// Removes the kept spheres (and their fit information, same order) that the test rejects,
/// given every sphere fitted in the block (`fits`); returns how many were removed.
pub(super) fn apply(
    kept: &mut Vec<Apple>,
    information: &mut Vec<Information>,
    fits: &[Fit],
    p: &SmallFruit,
) -> usize {
    if p.share <= 0.0 || kept.len() < MIN_APPLES {
        return 0;
    }
    let mut radii: Vec<f64> = kept.iter().map(|a| a.radius).collect();
    radii.sort_by(f64::total_cmp);
    let small = p.share * radii[radii.len() / 2];
    let mut grid = CentreGrid::new(p.radius_m);
    for (i, f) in fits.iter().enumerate() {
        if f.radius < small {
            grid.insert(&f.centre, i);
        }
    }
    let r2 = p.radius_m * p.radius_m;
    let rejected: Vec<bool> = kept
        .iter()
        .map(|a| {
            if a.radius >= small {
                return false;
            }
            let own2 = a.radius * a.radius;
            let mut n = 0;
            grid.near(&a.centre, |i| {
                let d2: f64 = (0..3)
                    .map(|k| (fits[i].centre[k] - a.centre[k]).powi(2))
                    .sum();
                if d2 > own2 && d2 < r2 {
                    n += 1;
                }
                n >= p.neighbours
            })
        })
        .collect();
    let mut it = rejected.iter();
    kept.retain(|_| !*it.next().unwrap_or(&false));
    let mut it = rejected.iter();
    information.retain(|_| !*it.next().unwrap_or(&false));
    rejected.iter().filter(|&&r| r).count()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn apple(c: [f64; 3], r: f64) -> Apple {
        Apple {
            centre: c,
            radius: r,
            pass: 1,
            inliers: 50,
            rms: 0.004,
        }
    }

    #[test]
    fn a_small_sphere_among_small_fits_goes_and_apples_stay() {
        // 20 apples of 4 cm, 0.5 m apart, and one 2.5 cm sphere with three 2 cm fits around it.
        let mut kept: Vec<Apple> = (0..20)
            .map(|i| apple([0.5 * i as f64, 0.0, 0.0], 0.04))
            .collect();
        kept.push(apple([5.0, 1.0, 0.0], 0.025));
        let mut fits: Vec<Fit> = kept
            .iter()
            .map(|a| Fit {
                centre: a.centre,
                radius: a.radius,
            })
            .collect();
        for d in [0.06, 0.1, -0.12] {
            fits.push(Fit {
                centre: [5.0 + d, 1.0, 0.05],
                radius: 0.02,
            });
        }
        // A small apple among the big ones: its neighbours are apples, so it stays.
        kept.push(apple([2.05, 0.05, 0.0], 0.025));
        let mut info = vec![[[0.0; 4]; 4]; kept.len()];
        let p = SmallFruit::default();
        assert_eq!(apply(&mut kept, &mut info, &fits, &p), 1);
        assert_eq!((kept.len(), info.len()), (21, 21));
        assert!(kept.iter().all(|a| a.centre != [5.0, 1.0, 0.0]));
        // With only two small fits around, and neighbours = 3, it stays too.
        let mut kept2 = kept.clone();
        kept2.push(apple([5.0, 1.0, 0.0], 0.025));
        let mut info2 = vec![[[0.0; 4]; 4]; kept2.len()];
        let four = SmallFruit { neighbours: 4, ..p };
        assert_eq!(apply(&mut kept2, &mut info2, &fits, &four), 0);
        // Off, and too few apples for a reference: nothing is removed.
        let off = SmallFruit { share: 0.0, ..p };
        assert_eq!(apply(&mut kept2, &mut info2, &fits, &off), 0);
        let mut few: Vec<Apple> = kept2[kept2.len() - 3..].to_vec();
        let mut info3 = vec![[[0.0; 4]; 4]; few.len()];
        assert_eq!(apply(&mut few, &mut info3, &fits, &p), 0);
        assert!(SmallFruit { share: 1.5, ..p }.check().is_err());
        assert!(SmallFruit { neighbours: 0, ..p }.check().is_err());
        assert!(SmallFruit { radius_m: 0.0, ..p }.check().is_err());
        p.check().unwrap();
    }
}

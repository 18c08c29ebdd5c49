//! The final fit of an accepted sphere: a least-squares refit on the points within a band of a
//! few of its own noise widths, and the removal of the radius inflation that noise causes.
//!
//! # Why
//! RANSAC's inlier band (`detect.ransac.threshold`, 12 mm by default) is set wide so that sparse,
//! noisy and smeared caps are still found. On a dense cap it is several noise widths wide, and
//! what it takes in beyond the apple's own noise is not symmetric: red-tinted leaves just outside
//! the skin, a touching neighbour's points, smear. A least-squares fit to that band is pulled
//! outwards, and well-seen apples come out too large (BENCHMARKS.md, issue 15, session 8). And
//! even with symmetric noise, a geometric fit is inflated: a point p = c + r u + ε with
//! isotropic ε of sd σ lies at E‖p − c‖ ≈ r + σ²/r.
//!
//! # Method
//! 1. σ̂ = 1.4826 × the median absolute radial residual of the sphere's inliers (a robust
//!    noise width). The points of the (sub-)cluster within `band_sigmas` × σ̂ of the sphere
//!    (at least 2 mm, at most the RANSAC threshold) are refitted by geometric least squares
//!    from the sphere; repeated once with the new band. The band is symmetric about the
//!    surface, so symmetric noise keeps its mean and one-sided contamination is cut off.
//! 2. The radius is reduced by σ̂²/r (`noise_correction`).
//!
//! Off by default: on our synth it lowered the radius error a little (MAE 1.10 → 1.02 mm on
//! the medium orchard, 2.20 → 2.13 mm on the hard one) but also the hard orchard's block-mass
//! R² (0.936 → 0.925), so it was not chosen (BENCHMARKS.md, issue 15, session 8).
//!
//! A refit that leaves fewer than `detect.min_inliers` points, fails, or leaves the radius
//! window keeps the RANSAC sphere. The points removed from the next pass stay the RANSAC
//! inliers (so detection counts do not depend on the refit); the radius prior uses the
//! refitted inliers.

use orchard_core::{Error, Result};
use orchard_spatial::fit::sphere::refine_geometric;
use serde::{Deserialize, Serialize};

/// Parameters of the final refit (`[detect.refit]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Refit {
    /// Half-width of the refit band in robust noise widths (0, the default, turns the band
    /// refit off and keeps the RANSAC sphere, as in the paper; 2.5 was measured).
    pub band_sigmas: f64,
    /// Subtract the noise inflation σ̂²/r from the radius.
    pub noise_correction: bool,
}

impl Default for Refit {
    /// Off: measured and not made the default (BENCHMARKS.md, issue 15, session 8).
    fn default() -> Self {
        Refit {
            band_sigmas: 0.0,
            noise_correction: false,
        }
    }
}

impl Refit {
    /// The refit as measured: a band of 2.5 noise widths and the noise correction.
    pub fn measured() -> Self {
        Refit {
            band_sigmas: 2.5,
            noise_correction: true,
        }
    }
}

impl Refit {
    /// Checks the parameters; errors name the config key.
    pub fn check(&self) -> Result<()> {
        if !(self.band_sigmas.is_finite() && self.band_sigmas >= 0.0) {
            return Err(Error::param(
                "detect.refit.band_sigmas",
                format!("must be >= 0 noise widths, got {}", self.band_sigmas),
            ));
        }
        Ok(())
    }

    /// Whether the refit changes nothing.
    pub fn is_off(&self) -> bool {
        self.band_sigmas == 0.0 && !self.noise_correction
    }
}

/// A refitted sphere: centre and radius (metres), the points it used and their rms.
pub(super) struct Refitted {
    pub(super) centre: [f64; 3],
    pub(super) radius: f64,
    pub(super) inliers: Vec<usize>,
    pub(super) rms: f64,
}

fn radial(p: &[f64; 3], c: &[f64; 3], r: f64) -> f64 {
    ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt() - r
}

/// 1.4826 × the median |radial residual| of `idx` about (c, r).
fn robust_sigma(points: &[[f64; 3]], idx: &[usize], c: &[f64; 3], r: f64) -> f64 {
    let mut a: Vec<f64> = idx
        .iter()
        .map(|&i| radial(&points[i], c, r).abs())
        .collect();
    if a.is_empty() {
        return 0.0;
    }
    let m = a.len() / 2;
    a.select_nth_unstable_by(m, f64::total_cmp);
    1.4826 * a[m]
}

/// The final fit of a sphere (centre `c`, radius `r`, `inliers` into `points`); see the module
/// docs. `threshold` is the RANSAC inlier threshold, `min_inliers` and `window` the detector's.
pub(super) fn refit(
    p: &Refit,
    points: &[[f64; 3]],
    (c, r, inliers): ([f64; 3], f64, &[usize]),
    threshold: f64,
    min_inliers: usize,
    window: (f64, f64),
) -> Option<Refitted> {
    if p.is_off() {
        return None;
    }
    let (mut c, mut r) = (c, r);
    let mut sigma = robust_sigma(points, inliers, &c, r);
    let mut used = inliers.to_vec();
    if p.band_sigmas > 0.0 {
        for _ in 0..2 {
            let band = (p.band_sigmas * sigma).clamp(0.002, threshold);
            let idx: Vec<usize> = (0..points.len())
                .filter(|&i| radial(&points[i], &c, r).abs() <= band)
                .collect();
            if idx.len() < min_inliers.max(4) {
                break;
            }
            let Some((nc, nr)) = refine_geometric(points, &idx, (c, r)) else {
                break;
            };
            if !(window.0..=window.1).contains(&nr) {
                break;
            }
            (c, r, used) = (nc, nr, idx);
            sigma = robust_sigma(points, &used, &c, r);
        }
    }
    if p.noise_correction && r > 0.0 {
        r = (r - sigma * sigma / r).max(window.0);
    }
    let n = used.len().max(1) as f64;
    let rms = (used
        .iter()
        .map(|&i| radial(&points[i], &c, r).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    Some(Refitted {
        centre: c,
        radius: r,
        inliers: used,
        rms,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use orchard_core::random::standard_normal as normal;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A 70° cap of a 4 cm apple with 4 mm noise, plus a red-tinted layer 6–11 mm outside it
    /// on part of the cap (leaves against the skin).
    fn cap_with_outside_layer(seed: u64) -> Vec<[f64; 3]> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (r, sd) = (0.04, 0.004);
        let mut pts = Vec::new();
        for k in 0..400 {
            let ct: f64 = rng.gen_range(70f64.to_radians().cos()..1.0);
            let st = (1.0 - ct * ct).sqrt();
            let ph: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
            let u = [st * ph.cos(), ct, st * ph.sin()];
            let rr = if k % 5 == 0 {
                r + rng.gen_range(0.006..0.011)
            } else {
                r
            };
            pts.push(std::array::from_fn(|i| rr * u[i] + sd * normal(&mut rng)));
        }
        pts
    }

    #[test]
    fn refit_reduces_the_outward_pull_of_a_wide_band() {
        let mut raw = 0.0;
        let mut fixed = 0.0;
        for seed in 0..20 {
            let pts = cap_with_outside_layer(seed);
            // What a 12 mm band gives: the least-squares sphere of every point within 12 mm of
            // the true sphere.
            let all: Vec<usize> = (0..pts.len())
                .filter(|&i| radial(&pts[i], &[0.0; 3], 0.04).abs() <= 0.012)
                .collect();
            let (c0, r0) = refine_geometric(&pts, &all, ([0.0; 3], 0.04)).unwrap();
            let f = refit(
                &Refit::measured(),
                &pts,
                (c0, r0, &all),
                0.012,
                15,
                (0.018, 0.058),
            )
            .unwrap();
            raw += (r0 - 0.04) / 20.0;
            fixed += (f.radius - 0.04) / 20.0;
            assert!(f.inliers.len() >= 15 && f.rms.is_finite());
        }
        assert!(raw > 0.001, "a wide band inflates the radius: {raw}");
        // Measured: 1.33 mm -> 0.95 mm (a layer 1.5-2.75 noise widths out is only partly cut).
        assert!(
            fixed < 0.8 * raw && fixed > -0.0005,
            "bias {raw} -> {fixed}"
        );
    }

    #[test]
    fn off_keeps_the_ransac_sphere_and_bad_parameters_are_named() {
        let off = Refit::default();
        assert!(off.is_off());
        let pts = cap_with_outside_layer(1);
        let idx: Vec<usize> = (0..pts.len()).collect();
        assert!(refit(
            &off,
            &pts,
            ([0.0; 3], 0.04, &idx),
            0.012,
            15,
            (0.018, 0.058)
        )
        .is_none());
        let err = Refit {
            band_sigmas: -1.0,
            ..Refit::measured()
        }
        .check()
        .unwrap_err();
        assert!(err.to_string().contains("detect.refit.band_sigmas"));
    }
}

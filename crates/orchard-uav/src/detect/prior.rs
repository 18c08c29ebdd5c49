//! The radius prior of a block: spheres whose radius the points barely determine (small or
//! sparse caps) are pulled towards the radius of the block's well-determined apples.
//!
//! # Why
//! A cap of 20–40 points spanning a few centimetres fixes the direction of the surface but
//! hardly its curvature: a least-squares sphere through it is as likely 2.5 cm as 5 cm, and on
//! the flights measured (BENCHMARKS.md, issue 15) such caps are half of the radius error. The
//! apples of one block are of one cultivar and season, so the block itself says what radius
//! to expect.
//!
//! # Method (empirical Bayes, one Gauss–Newton step)
//! Each kept sphere carries H = JᵀJ of its inliers' radial residuals e = ‖p − c‖ − r at the
//! fit, in θ = (cx, cy, cz, r). With σ the larger of the sphere's own rms and the block's median
//! rms, the fit's covariance is σ² H⁻¹ and var(r) its last diagonal entry. The better-determined
//! half of the block's spheres (var(r) at most the median) gives the prior: r₀ their median
//! radius and τ their robust spread (1.4826 × MAD, at least [`RadiusPrior::min_sd`]). Every
//! sphere then moves to the posterior mean of the linearised problem,
//! θ ← θ + (H/σ² + P)⁻¹ P (θ₀ − θ) with P = diag(0, 0, 0, 1/τ²): a well-determined sphere (var(r)
//! ≪ τ²) keeps its radius, an ill-determined one takes mostly r₀, and its centre moves with the
//! radius along the cap's axis (the two are correlated in H), so the cap stays fitted. Blocks
//! with fewer than 2 × [`RadiusPrior::min_apples`] spheres are left as fitted.

use super::Apple;
use nalgebra::{Matrix4, Vector4};
use orchard_core::{Error, Result};
use serde::{Deserialize, Serialize};

/// JᵀJ of the radial residuals of a sphere fit, in (centre x, y, z, radius), unit weights.
pub(super) type Information = [[f64; 4]; 4];

/// Parameters of the radius prior (`[detect.radius_prior]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RadiusPrior {
    /// Pull weakly determined radii towards the block's well-determined ones (false: every
    /// sphere keeps its own least-squares radius, as in the paper).
    pub enabled: bool,
    /// Fewest well-determined spheres that make a prior (the block needs twice as many).
    pub min_apples: usize,
    /// Smallest prior spread τ, metres.
    pub min_sd: f64,
}

impl Default for RadiusPrior {
    fn default() -> Self {
        RadiusPrior {
            enabled: true,
            min_apples: 8,
            min_sd: 0.002,
        }
    }
}

impl RadiusPrior {
    /// Checks the parameters; errors name the config key.
    pub fn check(&self) -> Result<()> {
        if self.min_apples == 0 {
            return Err(Error::param(
                "detect.radius_prior.min_apples",
                "must be at least 1",
            ));
        }
        if !(self.min_sd.is_finite() && self.min_sd > 0.0) {
            return Err(Error::param(
                "detect.radius_prior.min_sd",
                format!("must be > 0 metres, got {}", self.min_sd),
            ));
        }
        Ok(())
    }
}

/// H = JᵀJ of the radial residuals of the points `idx` of `points` about a sphere centred at
/// `centre` (the Jacobian row of a point p is (−u, −1), u the unit vector from the centre to p).
pub(super) fn information(points: &[[f64; 3]], idx: &[usize], centre: &[f64; 3]) -> Information {
    let mut h = [[0.0; 4]; 4];
    for &i in idx {
        let d = [
            points[i][0] - centre[0],
            points[i][1] - centre[1],
            points[i][2] - centre[2],
        ];
        let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if l < 1e-12 {
            continue;
        }
        let j = [-d[0] / l, -d[1] / l, -d[2] / l, -1.0];
        for a in 0..4 {
            for b in 0..4 {
                h[a][b] += j[a] * j[b];
            }
        }
    }
    h
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// A block's prior and its spheres' scaled information.
struct BlockPrior {
    /// Prior radius r₀, metres.
    r0: f64,
    /// Prior spread τ, metres.
    tau: f64,
    /// H/σ² of each sphere (`None` when σ is 0).
    scaled: Vec<Option<Matrix4<f64>>>,
}

/// The block's prior (r₀, τ) and each sphere's scaled information H/σ², or `None` when the
/// block has too few spheres.
fn block_prior(apples: &[Apple], info: &[Information], p: &RadiusPrior) -> Option<BlockPrior> {
    if apples.len() < 2 * p.min_apples || info.len() != apples.len() {
        return None;
    }
    let sigma_ref = median(&mut apples.iter().map(|a| a.rms).collect::<Vec<_>>());
    let scaled: Vec<Option<Matrix4<f64>>> = apples
        .iter()
        .zip(info)
        .map(|(a, h)| {
            let s = a.rms.max(sigma_ref);
            (s > 0.0).then(|| Matrix4::from_fn(|i, j| h[i][j] / (s * s)))
        })
        .collect();
    let mut var_r: Vec<(f64, f64)> = scaled
        .iter()
        .zip(apples)
        .filter_map(|(h, a)| {
            let v = h.as_ref()?.try_inverse()?[(3, 3)];
            (v.is_finite() && v > 0.0).then_some((v, a.radius))
        })
        .collect();
    if var_r.len() < 2 * p.min_apples {
        return None;
    }
    var_r.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut radii: Vec<f64> = var_r[..var_r.len() / 2].iter().map(|x| x.1).collect();
    let r0 = median(&mut radii);
    let mut dev: Vec<f64> = radii.iter().map(|r| (r - r0).abs()).collect();
    let tau = (1.4826 * median(&mut dev)).max(p.min_sd);
    Some(BlockPrior { r0, tau, scaled })
}

/// Applies the block's radius prior to its kept spheres (`info` in the same order); returns
/// the number of spheres moved. Radii stay within [`r_min`, `r_max`].
pub(super) fn apply(
    apples: &mut [Apple],
    info: &[Information],
    p: &RadiusPrior,
    (r_min, r_max): (f64, f64),
) -> usize {
    if !p.enabled {
        return 0;
    }
    let Some(BlockPrior { r0, tau, scaled }) = block_prior(apples, info, p) else {
        return 0;
    };
    let w = 1.0 / (tau * tau);
    let mut moved = 0;
    for (a, h) in apples.iter_mut().zip(scaled) {
        let Some(mut m) = h else { continue };
        m[(3, 3)] += w;
        let Some(ch) = m.cholesky() else { continue };
        let x = ch.solve(&Vector4::new(0.0, 0.0, 0.0, w * (r0 - a.radius)));
        if !x.iter().all(|v| v.is_finite()) {
            continue;
        }
        for k in 0..3 {
            a.centre[k] += x[k];
        }
        a.radius = (a.radius + x[3]).clamp(r_min, r_max);
        moved += 1;
    }
    moved
}

#[cfg(test)]
mod tests {
    use super::*;

    fn apple(r: f64, rms: f64) -> Apple {
        Apple {
            centre: [0.0; 3],
            radius: r,
            pass: 1,
            inliers: 100,
            rms,
        }
    }

    /// Points on the cap of half-angle `deg` about +y of a sphere (centre 0, radius `r`).
    fn cap_points(r: f64, deg: f64, n: usize) -> Vec<[f64; 3]> {
        let mut out = Vec::new();
        let rings = (n as f64).sqrt().ceil() as usize;
        for i in 0..rings {
            let t = deg.to_radians() * (i as f64 + 0.5) / rings as f64;
            for k in 0..rings {
                let ph = std::f64::consts::TAU * k as f64 / rings as f64;
                out.push([r * t.sin() * ph.cos(), r * t.cos(), r * t.sin() * ph.sin()]);
            }
        }
        out
    }

    fn info_of(r: f64, deg: f64, n: usize) -> Information {
        let pts = cap_points(r, deg, n);
        let idx: Vec<usize> = (0..pts.len()).collect();
        information(&pts, &idx, &[0.0; 3])
    }

    #[test]
    fn weak_cap_takes_the_block_radius_and_strong_ones_keep_theirs() {
        // 20 well-seen apples (70° caps, 144 points) of 4.0–4.4 cm, and one 15° cap of 25
        // points fitted at 2.5 cm (what a flat sparse cap gives), all with 4 mm rms.
        let mut apples: Vec<Apple> = (0..20)
            .map(|i| apple(0.040 + 0.0002 * i as f64, 0.004))
            .collect();
        let mut info: Vec<Information> = apples
            .iter()
            .map(|a| info_of(a.radius, 70.0, 144))
            .collect();
        apples.push(apple(0.025, 0.004));
        info.push(info_of(0.025, 15.0, 25));
        let before: Vec<f64> = apples.iter().map(|a| a.radius).collect();
        let moved = apply(&mut apples, &info, &RadiusPrior::default(), (0.018, 0.058));
        assert_eq!(moved, 21);
        // The prior is r0 = median of the better half (about 4.1 cm).
        let weak = &apples[20];
        assert!(
            (weak.radius - 0.041).abs() < 0.003,
            "weak cap radius {}",
            weak.radius
        );
        // Its centre moves away from the cap (−y) as the radius grows: the cap stays fitted.
        assert!(weak.centre[1] < -0.01, "centre {:?}", weak.centre);
        assert!(weak.centre[0].abs() < 1e-9 && weak.centre[2].abs() < 1e-9);
        for (a, r) in apples.iter().zip(&before).take(20) {
            assert!((a.radius - r).abs() < 0.001, "{} -> {}", r, a.radius);
        }
    }

    #[test]
    fn off_or_too_few_apples_leave_the_fits_alone() {
        let mut apples: Vec<Apple> = (0..10).map(|_| apple(0.04, 0.004)).collect();
        apples.push(apple(0.025, 0.004));
        let mut info: Vec<Information> = (0..10).map(|_| info_of(0.04, 70.0, 144)).collect();
        info.push(info_of(0.025, 15.0, 25));
        // 11 spheres < 2 × min_apples (8).
        assert_eq!(
            apply(&mut apples, &info, &RadiusPrior::default(), (0.018, 0.058)),
            0
        );
        assert_eq!(apples[10].radius, 0.025);
        let off = RadiusPrior {
            enabled: false,
            min_apples: 1,
            ..RadiusPrior::default()
        };
        assert_eq!(apply(&mut apples, &info, &off, (0.018, 0.058)), 0);
        assert!(RadiusPrior::default().check().is_ok());
        assert!(RadiusPrior {
            min_sd: 0.0,
            ..RadiusPrior::default()
        }
        .check()
        .is_err());
    }
}

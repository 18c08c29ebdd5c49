//! Curvature anisotropy of a fitted sphere: how much more the points bend in one tangent
//! direction than in the other. Rejects spheres fitted to cylinders (red-brown limbs, trunks).
//!
//! # Why
//! A sphere bends equally in every direction; a limb or a trunk bends across its axis only. A
//! sphere fitted to a patch of a cylinder of radius ρ ≈ r leaves a systematic residual: a point
//! at distance s along the axis from the patch centre lies at √(r² + s²) ≈ r + s²/(2r) from the
//! sphere's centre, and points across the axis lie on it. On our harder synthetic flights, whose
//! bark is reddish-brown (crates/orchard-synth tile/wood.rs), such spheres are most of the false
//! positives that no other test rejects (BENCHMARKS.md, issue 15, session 9).
//!
//! # Method
//! In the frame of the cap (axis: the mean of the inliers' unit directions from the centre;
//! tangent coordinates s, t = r × the direction's components across it), the radial residuals
//! e = ‖p − c‖ − r are regressed by least squares on (1, s², st, t²). The quadratic form
//! [[a, b/2], [b/2, c]] is the residual curvature; its eigenvalue difference √((a − c)² + b²),
//! times 2r, is the anisotropy A: 0 for a sphere, about 1 for a cylinder of the sphere's radius.
//! Its standard error follows from the regression's residual variance (delta method). A sphere
//! is rejected when A exceeds the limit and is at least [`SIGNIFICANCE`] standard errors above
//! 0, so a sparse noisy cap, whose A is large but uncertain, is not rejected on noise alone.

use nalgebra::{Matrix4, Vector4};

/// The anisotropy must lie this many standard errors above 0 to reject a sphere.
pub(super) const SIGNIFICANCE: f64 = 3.0;

/// Curvature anisotropy A (0 sphere, ≈ 1 cylinder of the same radius) of the `inliers` of
/// `points` about the sphere (`centre`, `radius`, metres), and its standard error; `None` when
/// the points cannot fix the regression (fewer than 8, or degenerate).
pub(super) fn anisotropy(
    points: &[[f64; 3]],
    inliers: &[usize],
    centre: &[f64; 3],
    radius: f64,
) -> Option<(f64, f64)> {
    if inliers.len() < 8 || radius <= 0.0 {
        return None;
    }
    let unit = |p: &[f64; 3]| {
        let d = [p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]];
        let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        (l > 0.0).then(|| ([d[0] / l, d[1] / l, d[2] / l], l))
    };
    let mut axis = [0.0; 3];
    for &i in inliers {
        if let Some((u, _)) = unit(&points[i]) {
            for k in 0..3 {
                axis[k] += u[k];
            }
        }
    }
    let (e1, e2) = tangent_basis(axis)?;
    let mut ata = Matrix4::<f64>::zeros();
    let mut atb = Vector4::<f64>::zeros();
    let mut rows = Vec::with_capacity(inliers.len());
    for &i in inliers {
        let Some((u, l)) = unit(&points[i]) else {
            continue;
        };
        let s = radius * (u[0] * e1[0] + u[1] * e1[1] + u[2] * e1[2]);
        let t = radius * (u[0] * e2[0] + u[1] * e2[1] + u[2] * e2[2]);
        let row = Vector4::new(1.0, s * s, s * t, t * t);
        let e = l - radius;
        ata += row * row.transpose();
        atb += row * e;
        rows.push((row, e));
    }
    let n = rows.len();
    if n < 8 {
        return None;
    }
    let inv = ata.try_inverse()?;
    let coef = inv * atb;
    let (a, b, c) = (coef[1], coef[2], coef[3]);
    let diff = ((a - c) * (a - c) + b * b).sqrt();
    let aniso = 2.0 * radius * diff;
    let sse: f64 = rows
        .iter()
        .map(|(row, e)| (e - row.dot(&coef)).powi(2))
        .sum();
    let var = sse / (n - 4) as f64;
    // Delta method: gradient of A in (1, a, b, c).
    let g = if diff > 0.0 {
        Vector4::new(0.0, a - c, b, c - a) * (2.0 * radius / diff)
    } else {
        Vector4::zeros()
    };
    let se = (var * (g.transpose() * inv * g)[(0, 0)]).max(0.0).sqrt();
    (aniso.is_finite() && se.is_finite()).then_some((aniso, se))
}

/// Two unit vectors across `axis` (not normalised), perpendicular to each other; `None` for a
/// zero axis.
fn tangent_basis(axis: [f64; 3]) -> Option<([f64; 3], [f64; 3])> {
    let l = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    if l.is_nan() || l <= 0.0 {
        return None;
    }
    let a = [axis[0] / l, axis[1] / l, axis[2] / l];
    // The world axis least aligned with `a` gives a well-conditioned cross product.
    let helper = if a[0].abs() <= a[1].abs() && a[0].abs() <= a[2].abs() {
        [1.0, 0.0, 0.0]
    } else if a[1].abs() <= a[2].abs() {
        [0.0, 1.0, 0.0]
    } else {
        [0.0, 0.0, 1.0]
    };
    let cross = |x: [f64; 3], y: [f64; 3]| {
        [
            x[1] * y[2] - x[2] * y[1],
            x[2] * y[0] - x[0] * y[2],
            x[0] * y[1] - x[1] * y[0],
        ]
    };
    let e1 = cross(a, helper);
    let l1 = (e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2]).sqrt();
    let e1 = [e1[0] / l1, e1[1] / l1, e1[2] / l1];
    Some((e1, cross(a, e1)))
}

/// Whether a sphere with anisotropy `aniso` ± `se` bends clearly unequally: more than `limit`,
/// and [`SIGNIFICANCE`] standard errors above 0.
pub(super) fn is_cylinder_like(aniso: f64, se: f64, limit: f64) -> bool {
    aniso > limit && aniso > SIGNIFICANCE * se
}

#[cfg(test)]
mod tests {
    use super::*;
    use orchard_core::random::standard_normal as normal;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A cap of a sphere of radius `r` about +y, half-angle 60°, `n` points, noise `sd`.
    fn sphere_cap(r: f64, n: usize, sd: f64, seed: u64) -> Vec<[f64; 3]> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                let ct: f64 = rng.gen_range(0.5..1.0);
                let st = (1.0 - ct * ct).sqrt();
                let ph: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
                let u = [st * ph.cos(), ct, st * ph.sin()];
                std::array::from_fn(|k| r * u[k] + sd * normal(&mut rng))
            })
            .collect()
    }

    /// The side of a cylinder of radius `r` along x facing +y: 4 cm long, ±60° round.
    fn cylinder_patch(r: f64, n: usize, sd: f64, seed: u64) -> Vec<[f64; 3]> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                let x: f64 = rng.gen_range(-0.02..0.02);
                let a: f64 = rng.gen_range(-1.05..1.05f64);
                let p = [x, r * a.cos(), r * a.sin()];
                std::array::from_fn(|k| p[k] + sd * normal(&mut rng))
            })
            .collect()
    }

    fn fitted_anisotropy(pts: &[[f64; 3]], r: f64) -> (f64, f64) {
        let idx: Vec<usize> = (0..pts.len()).collect();
        let (c, rr) = orchard_spatial::fit::sphere::refine_geometric(pts, &idx, ([0.0; 3], r))
            .expect("a sphere");
        let inl: Vec<usize> = idx
            .into_iter()
            .filter(|&i| {
                let p = pts[i];
                let d =
                    ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt();
                (d - rr).abs() <= 0.012
            })
            .collect();
        anisotropy(pts, &inl, &c, rr).expect("enough points")
    }

    #[test]
    fn an_apple_cap_is_isotropic_and_a_limb_is_not() {
        let (mut apples, mut limbs) = (0, 0);
        let (mut apple_sum, mut limb_sum) = (0.0, 0.0);
        for seed in 0..20 {
            let (a, se) = fitted_anisotropy(&sphere_cap(0.038, 120, 0.004, seed), 0.038);
            apples += is_cylinder_like(a, se, 0.7) as usize;
            apple_sum += a / 20.0;
            let (a, se) = fitted_anisotropy(&cylinder_patch(0.028, 120, 0.003, seed), 0.028);
            limbs += is_cylinder_like(a, se, 0.7) as usize;
            limb_sum += a / 20.0;
            eprintln!("seed {seed}: limb {a:.3} ± {se:.3}");
        }
        eprintln!("mean anisotropy: apple caps {apple_sum:.3}, limbs {limb_sum:.3}; rejected {apples} / {limbs}");
        assert_eq!(apples, 0, "apple caps rejected");
        assert!(apple_sum < 0.25 && limb_sum > 2.0 * apple_sum);
        assert!(limbs >= 5, "{limbs} of 20 limbs rejected");
    }

    #[test]
    fn too_few_points_or_a_zero_radius_give_no_measure() {
        let pts = sphere_cap(0.04, 6, 0.0, 1);
        let idx: Vec<usize> = (0..pts.len()).collect();
        assert!(anisotropy(&pts, &idx, &[0.0; 3], 0.04).is_none());
        let pts = sphere_cap(0.04, 50, 0.0, 1);
        let idx: Vec<usize> = (0..pts.len()).collect();
        assert!(anisotropy(&pts, &idx, &[0.0; 3], 0.0).is_none());
        let (a, _) = anisotropy(&pts, &idx, &[0.0; 3], 0.04).unwrap();
        assert!(a < 1e-6, "an exact sphere: {a}");
    }
}

//! One sphere candidate per (sub-)cluster: the RANSAC fit and the acceptance tests (radius,
//! inliers, cap angle, interior points, flatness, curvature anisotropy), with the second shell of a doubled cloud
//! found behind a sphere that has points inside it, then the final refit (`refit.rs`).

use super::{DetectParams, PassStats};
use orchard_spatial::fit::sphere::fit_sphere;

/// A sphere that passed the acceptance tests, waiting for the overlap rule.
pub(super) struct Candidate {
    pub(super) centre: [f64; 3],
    pub(super) radius: f64,
    pub(super) inliers: Vec<usize>, // indices into the pass's point list
    pub(super) rms: f64,
    pub(super) order: usize,
    /// A second shell of about the same radius found among the points inside (doubled clouds).
    pub(super) twin: Option<([f64; 3], f64)>,
    /// Gauss–Newton information JᵀJ of the inliers' radial residuals at the sphere, in
    /// (centre x, y, z, radius), for the radius prior.
    pub(super) information: super::prior::Information,
}

/// One pass's statistics, its accepted candidates and every sphere fitted in it.
pub(super) struct PassWork {
    pub(super) st: PassStats,
    pub(super) cands: Vec<Candidate>,
    pub(super) fits: Vec<Fit>,
}

/// A sphere fitted to a (sub-)cluster, whatever the acceptance tests made of it (centred
/// frame, metres): what the neighbourhood of a kept apple looks like to the detector.
#[derive(Debug, Clone, Copy)]
pub(super) struct Fit {
    pub(super) centre: [f64; 3],
    pub(super) radius: f64,
}

/// What [`fit_part`] needs from the detector's set-up.
pub(super) struct FitContext<'a> {
    pub(super) params: &'a DetectParams,
    pub(super) window: (f64, f64),
    pub(super) max_resultant: f64,
    pub(super) min_points: usize,
    /// Fewest red inliers of a kept sphere (growth passes; 0: not tested).
    pub(super) min_red: usize,
}

/// Fits one (sub-)cluster `pm` (indices into `active`; `is_red` flags the red ones, empty when
/// all are) and pushes an accepted candidate, or counts why there is none. Returns the radius
/// of a sphere rejected for its radius.
pub(super) fn fit_part(
    ctx: &FitContext,
    active: &[[f64; 3]],
    is_red: &[bool],
    pm: &[usize],
    fit_seed: u64,
    buf: &mut Vec<[f64; 3]>,
    work: &mut PassWork,
) -> Option<f64> {
    let params = ctx.params;
    let (st, cands) = (&mut work.st, &mut work.cands);
    if pm.len() < ctx.min_points {
        st.rejected.small_cluster += 1;
        return None;
    }
    st.fits += 1;
    buf.clear();
    buf.extend(pm.iter().map(|&i| active[i]));
    let Some(s) = fit_sphere(buf, &params.ransac, Some(ctx.window), fit_seed) else {
        st.rejected.no_fit += 1;
        return None;
    };
    work.fits.push(Fit {
        centre: s.centre,
        radius: s.radius,
    });
    if s.radius < params.radius_min || s.radius > params.radius_max {
        st.rejected.radius += 1;
        return Some(s.radius);
    }
    if s.inliers.len() < params.min_inliers {
        st.rejected.inliers += 1;
        return None;
    }
    if ctx.min_red > 0
        && !is_red.is_empty()
        && s.inliers.iter().filter(|&&i| is_red[pm[i]]).count() < ctx.min_red
    {
        st.rejected.few_red += 1;
        return None;
    }
    if ctx.max_resultant.is_finite()
        && mean_resultant(buf, &s.inliers, &s.centre) > ctx.max_resultant
    {
        st.rejected.cap += 1;
        return None;
    }
    let mut twin = None;
    if params.max_interior_share < 1.0 {
        // Seen from outside, an apple has (almost) no points inside its sphere; the envelope
        // sphere of a bunch of small fruit (crabapples) has their sides inside it.
        let inner = s.radius - 1.5 * params.ransac.threshold;
        let interior = count_within(buf, &s.centre, inner);
        if interior as f64 > params.max_interior_share * s.inliers.len() as f64 {
            // A doubled cloud also puts points inside the sphere: those of the shifted second
            // shell. If the points off this sphere form a sphere of about the same radius at a
            // doubling-like offset, keep the first shell and report the pair to the diagnostic.
            twin = find_twin(ctx, buf, &s, fit_seed);
            if twin.is_none() {
                st.rejected.interior += 1;
                return None;
            }
        }
    }
    if params.min_flatness_ratio > 0.0 {
        // A plane through the inliers (smallest principal axis) must fit clearly worse than
        // the sphere: red leaves, plates and tags are flat.
        if plane_rms(buf, &s.inliers) < params.min_flatness_ratio * s.rms {
            st.rejected.flat += 1;
            return None;
        }
    }
    if params.max_anisotropy > 0.0 {
        // A sphere bends equally every way; a limb or trunk only across its axis.
        let bent = super::curvature::anisotropy(buf, &s.inliers, &s.centre, s.radius);
        if bent
            .is_some_and(|(a, se)| super::curvature::is_cylinder_like(a, se, params.max_anisotropy))
        {
            st.rejected.cylinder += 1;
            return None;
        }
    }
    let order = cands.len();
    let inliers = s.inliers.iter().map(|&i| pm[i]).collect();
    let refitted = super::refit::refit(
        &params.refit,
        buf,
        (s.centre, s.radius, &s.inliers),
        params.ransac.threshold,
        params.min_inliers,
        (params.radius_min, params.radius_max),
    );
    let (centre, radius, rms, information) = match refitted {
        Some(f) => (
            f.centre,
            f.radius,
            f.rms,
            super::prior::information(buf, &f.inliers, &f.centre),
        ),
        None => (
            s.centre,
            s.radius,
            s.rms,
            super::prior::information(buf, &s.inliers, &s.centre),
        ),
    };
    cands.push(Candidate {
        centre,
        radius,
        inliers,
        rms,
        order,
        twin,
        information,
    });
    None
}

/// The length of the mean of the unit vectors from `centre` to the `inliers` of `buf`: near 0
/// for points all round a sphere, near 1 for a small cap seen from one side.
fn mean_resultant(buf: &[[f64; 3]], inliers: &[usize], centre: &[f64; 3]) -> f64 {
    let mut sum = [0.0; 3];
    for &i in inliers {
        let p = &buf[i];
        let d = [p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]];
        let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if l > 0.0 {
            for k in 0..3 {
                sum[k] += d[k] / l;
            }
        }
    }
    (sum[0] * sum[0] + sum[1] * sum[1] + sum[2] * sum[2]).sqrt() / inliers.len() as f64
}

/// The number of points of `buf` closer than `radius` (metres) to `centre`; 0 when `radius`
/// is not positive.
fn count_within(buf: &[[f64; 3]], centre: &[f64; 3], radius: f64) -> usize {
    if radius <= 0.0 {
        return 0;
    }
    let r_sq = radius * radius;
    buf.iter()
        .filter(|p| {
            let d = [p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]];
            d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < r_sq
        })
        .count()
}

/// The rms distance (metres) of the `inliers` of `buf` from their best-fitting plane (the
/// square root of the covariance's smallest eigenvalue).
fn plane_rms(buf: &[[f64; 3]], inliers: &[usize]) -> f64 {
    let n = inliers.len() as f64;
    let mut mean = [0.0; 3];
    for &i in inliers {
        for k in 0..3 {
            mean[k] += buf[i][k] / n;
        }
    }
    let mut cov = nalgebra::Matrix3::<f64>::zeros();
    for &i in inliers {
        let d = nalgebra::Vector3::new(
            buf[i][0] - mean[0],
            buf[i][1] - mean[1],
            buf[i][2] - mean[2],
        );
        cov += d * d.transpose();
    }
    cov /= n;
    let eig = nalgebra::SymmetricEigen::new(cov);
    eig.eigenvalues.min().max(0.0).sqrt()
}

/// The second shell of a doubled cloud behind a sphere `s` fitted to `buf`: a sphere fitted to
/// the points that are not inliers of `s`, with about the same radius and centred between
/// `doubling.min_shift` and `doubling.max_shift` away.
fn find_twin(
    ctx: &FitContext,
    buf: &[[f64; 3]],
    s: &orchard_spatial::fit::sphere::Sphere,
    seed: u64,
) -> Option<([f64; 3], f64)> {
    let d = &ctx.params.doubling;
    let mut is_inlier = vec![false; buf.len()];
    for &i in &s.inliers {
        is_inlier[i] = true;
    }
    let rest: Vec<[f64; 3]> = buf
        .iter()
        .zip(&is_inlier)
        .filter(|(_, &inl)| !inl)
        .map(|(p, _)| *p)
        .collect();
    if rest.len() < ctx.min_points {
        return None;
    }
    let t = fit_sphere(&rest, &ctx.params.ransac, Some(ctx.window), seed ^ 0x5eed)?;
    let dist = ((t.centre[0] - s.centre[0]).powi(2)
        + (t.centre[1] - s.centre[1]).powi(2)
        + (t.centre[2] - s.centre[2]).powi(2))
    .sqrt();
    let similar = (t.radius - s.radius).abs() <= d.radius_tolerance * t.radius.max(s.radius);
    (similar
        && t.inliers.len() >= ctx.params.min_inliers
        && dist >= d.min_shift
        && dist <= d.max_shift)
        .then_some((t.centre, t.radius))
}

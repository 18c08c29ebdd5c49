//! The paper's closed-form 2D-ICP (their §2.3, Eqs. 6–7), with kd-tree correspondences.
//!
//! Each iteration pairs every source point (moved by the current estimate) with its nearest
//! target point (`KdIndex<2>`), drops pairs farther than [`IcpParams::gate_m`], keeps the closest
//! [`IcpParams::trim_fraction`] of the rest (trimmed ICP), and solves the best rigid motion of
//! the pairs in closed form: with both sets centred on their means `C_t`, `C_s`,
//!
//! ```text
//! θ = atan2( Σ (x_s·y_t − y_s·x_t),  Σ (x_s·x_t + y_s·y_t) )      (Eq. 6, centred sums)
//! T = C_t − R(θ)·C_s                                               (Eq. 7)
//! ```
//!
//! The increment is composed onto the estimate; iterations stop when the increment is below
//! [`IcpParams::tolerance_m`] and [`IcpParams::tolerance_rad`] (converged) or after
//! [`IcpParams::max_iterations`]. Too few pairs is reported as a failure, never a NaN pose.
//!
//! One addition to the paper: with [`IcpParams::point_to_line`] (default) the target of a pair
//! is not the nearest map point itself but the foot of the perpendicular from the source point
//! to the local line through that point's neighbours (where they are line-like). The motion is
//! still solved by Eqs. 6–7; only the correspondences change. Nearest-point pairs pull a scan
//! along a crown's outline wherever it sees a part of the crown the map does not hold yet (trees
//! entering the view, back faces of trees passed), which biases every scan forward by a few
//! millimetres and drifts the map by decimetres over a row; projected pairs leave sliding along
//! the outline free. Together with the odometry calibration of [`super::register`] it lowers the
//! end drift of the 100 m scene from 0.27 % to 0.12 % of the distance (seeds 49–56) and the
//! solve converges in fewer iterations, so it is on by default; `point_to_line = false` is the
//! paper's nearest-point ICP.

use super::Pose2;
use crate::index::KdIndex;
use crate::{Error, Result};
use serde::{Deserialize, Serialize};

/// ICP parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IcpParams {
    /// Most iterations per alignment.
    pub max_iterations: usize,
    /// Converged when the translation increment is below this, metres.
    pub tolerance_m: f64,
    /// Converged when the rotation increment is below this, radians.
    pub tolerance_rad: f64,
    /// Pairs farther apart than this are outliers, metres.
    pub gate_m: f64,
    /// Fraction of the gated pairs kept (the closest ones), 0–1.
    pub trim_fraction: f64,
    /// Fewer pairs than this: the alignment fails.
    pub min_pairs: usize,
    /// Pair a source point with its projection onto the local line through the target's nearest
    /// points (where the target is locally line-like) instead of the nearest point itself.
    pub point_to_line: bool,
}

impl Default for IcpParams {
    fn default() -> Self {
        IcpParams {
            max_iterations: 30,
            tolerance_m: 5e-4,
            tolerance_rad: 5e-5,
            gate_m: 0.3,
            trim_fraction: 0.9,
            min_pairs: 20,
            point_to_line: true,
        }
    }
}

impl IcpParams {
    /// Checks the parameters.
    pub fn check(&self) -> Result<()> {
        if self.max_iterations == 0 {
            return Err(Error::param(
                "lidar2d.icp.max_iterations",
                "must be at least 1",
            ));
        }
        super::positive("lidar2d.icp.tolerance_m", self.tolerance_m)?;
        super::positive("lidar2d.icp.tolerance_rad", self.tolerance_rad)?;
        super::positive("lidar2d.icp.gate_m", self.gate_m)?;
        if !(self.trim_fraction > 0.0 && self.trim_fraction <= 1.0) {
            return Err(Error::param(
                "lidar2d.icp.trim_fraction",
                "must be in (0, 1]",
            ));
        }
        if self.min_pairs < 3 {
            return Err(Error::param("lidar2d.icp.min_pairs", "must be at least 3"));
        }
        Ok(())
    }
}

/// The outcome of one alignment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IcpResult {
    /// The pose that maps source points onto the target.
    pub pose: Pose2,
    /// Iterations run.
    pub iterations: usize,
    /// The increments fell below the tolerances.
    pub converged: bool,
    /// Pairs used in the last iteration.
    pub pairs: usize,
    /// Root mean square distance of the used pairs, metres.
    pub rms_m: f64,
}

/// The closed-form rigid motion (Eqs. 6–7) that best maps `src[i]` onto `dst[i]`; `None` when
/// there are fewer than two pairs or the sums are degenerate.
pub fn solve_pairs(src: &[[f64; 2]], dst: &[[f64; 2]]) -> Option<Pose2> {
    let n = src.len().min(dst.len());
    if n < 2 {
        return None;
    }
    let nf = n as f64;
    let (mut cs, mut ct) = ([0.0; 2], [0.0; 2]);
    for i in 0..n {
        cs[0] += src[i][0];
        cs[1] += src[i][1];
        ct[0] += dst[i][0];
        ct[1] += dst[i][1];
    }
    cs = [cs[0] / nf, cs[1] / nf];
    ct = [ct[0] / nf, ct[1] / nf];
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..n {
        let (xs, ys) = (src[i][0] - cs[0], src[i][1] - cs[1]);
        let (xt, yt) = (dst[i][0] - ct[0], dst[i][1] - ct[1]);
        num += xs * yt - ys * xt;
        den += xs * xt + ys * yt;
    }
    if !(num.is_finite() && den.is_finite()) || (num == 0.0 && den == 0.0) {
        return None;
    }
    let theta = num.atan2(den);
    let (s, c) = theta.sin_cos();
    let tx = ct[0] - (c * cs[0] - s * cs[1]);
    let ty = ct[1] - (s * cs[0] + c * cs[1]);
    Some(Pose2::new(tx, ty, theta))
}

/// Unit normals of the local line through each target point's `k` nearest neighbours, or
/// `[0, 0]` where the neighbourhood is not line-like (smaller/larger spread ratio above 0.3).
pub fn line_normals(target: &[[f64; 2]], index: &KdIndex<2>, k: usize) -> Vec<[f64; 2]> {
    target
        .iter()
        .map(|q| line_normal(target, index, q, k))
        .collect()
}

/// The unit normal of the local line through the `k` target points nearest to `q`, or `[0, 0]`
/// where they are not line-like (smaller/larger spread ratio above 0.3).
pub fn line_normal(target: &[[f64; 2]], index: &KdIndex<2>, q: &[f64; 2], k: usize) -> [f64; 2] {
    let nn = index.nearest_n(q, k);
    if nn.len() < 3 {
        return [0.0, 0.0];
    }
    let n = nn.len() as f64;
    let (mut mx, mut my) = (0.0, 0.0);
    for (j, _) in &nn {
        mx += target[*j][0];
        my += target[*j][1];
    }
    mx /= n;
    my /= n;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for (j, _) in &nn {
        let (dx, dy) = (target[*j][0] - mx, target[*j][1] - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    let tr = sxx + syy;
    let det = sxx * syy - sxy * sxy;
    let disc = (tr * tr / 4.0 - det).max(0.0).sqrt();
    let (l1, l2) = (tr / 2.0 + disc, tr / 2.0 - disc);
    if l1.is_nan() || l1 <= 0.0 || l2 / l1 > 0.3 {
        return [0.0, 0.0];
    }
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    [-theta.sin(), theta.cos()]
}

/// Line normals of a target's points ([`line_normal`] with `k` neighbours), each computed the
/// first time a pair uses it: a scan touches a few hundred of a local map's thousands of points,
/// so this is far cheaper than [`line_normals`] over the whole target after every map update.
#[derive(Debug, Clone, Default)]
pub struct NormalCache {
    k: usize,
    normals: Vec<Option<[f64; 2]>>,
}

impl NormalCache {
    /// An empty cache for a target of `n` points, normals from `k` neighbours.
    pub fn new(n: usize, k: usize) -> Self {
        NormalCache {
            k,
            normals: vec![None; n],
        }
    }

    /// Number of target points the cache is for.
    pub fn len(&self) -> usize {
        self.normals.len()
    }

    /// True for a cache of an empty target.
    pub fn is_empty(&self) -> bool {
        self.normals.is_empty()
    }

    /// The normal of target point `j` (computed now if not yet).
    pub fn get(&mut self, target: &[[f64; 2]], index: &KdIndex<2>, j: usize) -> [f64; 2] {
        if let Some(n) = self.normals[j] {
            return n;
        }
        let n = line_normal(target, index, &target[j], self.k);
        self.normals[j] = Some(n);
        n
    }
}

/// Aligns `source` to the target (`target` points with `index` built over them), starting from
/// `init`. `normals` (a [`NormalCache`] of the target) switch on point-to-line pairing where the
/// target is line-like. Returns an error only when there are too few pairs to estimate a
/// motion at all.
pub fn align(
    source: &[[f64; 2]],
    target: &[[f64; 2]],
    index: &KdIndex<2>,
    mut normals: Option<&mut NormalCache>,
    init: Pose2,
    params: &IcpParams,
) -> Result<IcpResult> {
    let mut pose = init;
    let mut moved = Vec::with_capacity(source.len());
    let mut pairs: Vec<(f64, usize, usize)> = Vec::with_capacity(source.len());
    let mut src = Vec::with_capacity(source.len());
    let mut dst = Vec::with_capacity(source.len());
    let gate_sq = params.gate_m * params.gate_m;
    let mut result = IcpResult {
        pose,
        iterations: 0,
        converged: false,
        pairs: 0,
        rms_m: f64::NAN,
    };
    for it in 0..params.max_iterations {
        moved.clear();
        moved.extend(source.iter().map(|p| pose.apply(*p)));
        pairs.clear();
        for (i, p) in moved.iter().enumerate() {
            if let Some((j, d2)) = index.nearest(p) {
                if d2 <= gate_sq {
                    pairs.push((d2, i, j));
                }
            }
        }
        if pairs.len() < params.min_pairs {
            return Err(Error::Numeric(format!(
                "ICP: {} pairs within the {} m gate, fewer than the {} needed",
                pairs.len(),
                params.gate_m,
                params.min_pairs
            )));
        }
        let keep = ((pairs.len() as f64 * params.trim_fraction).ceil() as usize)
            .clamp(params.min_pairs, pairs.len());
        if keep < pairs.len() {
            pairs.select_nth_unstable_by(keep - 1, |a, b| a.0.total_cmp(&b.0));
            pairs.truncate(keep);
        }
        src.clear();
        dst.clear();
        let mut sum_sq = 0.0;
        for &(d2, i, j) in &pairs {
            src.push(moved[i]);
            let q = target[j];
            match normals.as_deref_mut().map(|c| c.get(target, index, j)) {
                Some(n) if params.point_to_line && (n[0] != 0.0 || n[1] != 0.0) => {
                    // The foot of the perpendicular from the source point to the local line.
                    let p = moved[i];
                    let d = (p[0] - q[0]) * n[0] + (p[1] - q[1]) * n[1];
                    dst.push([p[0] - d * n[0], p[1] - d * n[1]]);
                }
                _ => dst.push(q),
            }
            sum_sq += d2;
        }
        let Some(delta) = solve_pairs(&src, &dst) else {
            return Err(Error::Numeric("ICP: degenerate point pairs".into()));
        };
        pose = delta.compose(&pose);
        result = IcpResult {
            pose,
            iterations: it + 1,
            converged: false,
            pairs: pairs.len(),
            rms_m: (sum_sq / pairs.len() as f64).sqrt(),
        };
        if delta.x.hypot(delta.y) < params.tolerance_m && delta.yaw.abs() < params.tolerance_rad {
            result.converged = true;
            break;
        }
    }
    Ok(result)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn cloud(seed: u64) -> Vec<[f64; 2]> {
        // Two "rows" of arcs, like crowns seen from the lane.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut v = Vec::new();
        for t in 0..8 {
            for side in [-1.0, 1.0] {
                let c = [t as f64 * 3.0, side * 2.0];
                for _ in 0..60 {
                    let a: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
                    let r = 0.6 + rng.gen_range(-0.02..0.02);
                    v.push([c[0] + r * a.cos(), c[1] + r * a.sin()]);
                }
            }
        }
        v
    }

    #[test]
    fn closed_form_recovers_an_exact_motion() {
        let src = cloud(1);
        let truth = Pose2::new(0.3, -0.2, 0.05);
        let dst: Vec<_> = src.iter().map(|p| truth.apply(*p)).collect();
        let est = solve_pairs(&src, &dst).unwrap();
        assert!((est.x - truth.x).abs() < 1e-9);
        assert!((est.y - truth.y).abs() < 1e-9);
        assert!((est.yaw - truth.yaw).abs() < 1e-12);
        assert!(solve_pairs(&src[..1], &dst[..1]).is_none());
        let same = vec![[1.0, 1.0]; 5];
        assert!(solve_pairs(&same, &same).is_none());
    }

    #[test]
    fn icp_recovers_a_small_motion_with_outliers() {
        let target = cloud(2);
        let truth = Pose2::new(0.12, -0.07, 0.02);
        // source = target seen from the moved pose, plus outliers.
        let inv = truth.inverse();
        let mut source: Vec<_> = target.iter().map(|p| inv.apply(*p)).collect();
        for k in 0..40 {
            source.push([k as f64 * 0.5, 0.0]);
        }
        let idx = KdIndex::new(&target);
        let r = align(
            &source,
            &target,
            &idx,
            None,
            Pose2::identity(),
            &IcpParams::default(),
        )
        .unwrap();
        assert!(r.converged, "{r:?}");
        assert!((r.pose.x - truth.x).abs() < 2e-3, "{r:?}");
        assert!((r.pose.y - truth.y).abs() < 2e-3, "{r:?}");
        assert!((r.pose.yaw - truth.yaw).abs() < 1e-3, "{r:?}");
        let far: Vec<[f64; 2]> = vec![[100.0, 100.0]; 30];
        assert!(align(
            &far,
            &target,
            &idx,
            None,
            Pose2::identity(),
            &IcpParams::default()
        )
        .is_err());
    }
}

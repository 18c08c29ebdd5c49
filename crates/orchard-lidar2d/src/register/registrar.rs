//! Registration scan by scan: each scan's pose predicted (from odometry, calibrated as it goes,
//! or from the last step), corrected by ICP against the local map or the previous scan, and the
//! keyframes added to the map.

use super::free_space::FreeSpace;
use super::{
    icp, reduce, wrap_angle, IcpParams, Pose2, RegisterMode, RegisterParams, Registration, VoxelMap,
};

/// Odometry calibration: yaw bias per scan (radians) and distance scale, each moved towards
/// what a registered step shows at `rate` (0: off).
struct OdometryCalibration {
    yaw_bias: f64,
    scale: f64,
    rate: f64,
}

impl OdometryCalibration {
    /// Learns from a registered step `prev` → `pose` whose odometry step was `s`.
    fn update(&mut self, prev: Pose2, pose: Pose2, s: Pose2) {
        if self.rate > 0.0 {
            let m = prev.between(&pose);
            self.yaw_bias += self.rate * (wrap_angle(m.yaw - s.yaw) - self.yaw_bias);
            let d2 = s.x * s.x + s.y * s.y;
            if d2 > 1e-6 {
                let ratio = (m.x * s.x + m.y * s.y) / d2;
                if (0.5..2.0).contains(&ratio) {
                    self.scale += self.rate * (ratio - self.scale);
                }
            }
        }
    }
}

/// Registered steps the sensor's velocity over a sweep is read from when deskewing
/// ([`Registrar::sweep_step`]): 8 scans, 0.8 s at 10 Hz.
pub(crate) const SWEEP_VELOCITY_SCANS: usize = 8;

/// The mean step of the last `m` steps of `poses` (fewer when there are fewer; none for fewer
/// than two poses), linear in x, y and yaw, in the frame of the pose it starts from.
pub(crate) fn mean_step(poses: &[Pose2], m: usize) -> Pose2 {
    let n = poses.len();
    let m = m.min(n.saturating_sub(1));
    if m == 0 {
        return Pose2::identity();
    }
    let d = poses[n - 1 - m].between(&poses[n - 1]);
    let w = 1.0 / m as f64;
    Pose2::new(d.x * w, d.y * w, d.yaw * w)
}

/// The step from the last pose of `poses` to the next, extrapolated by a straight line fitted
/// to the last `m` steps (each in the frame of the pose it starts from), linear in x, y, yaw.
pub(crate) fn trend_step(poses: &[Pose2], m: usize) -> Pose2 {
    let n = poses.len();
    let m = m.min(n.saturating_sub(1));
    if m < 3 {
        return mean_step(poses, m);
    }
    let steps: Vec<Pose2> = (n - m..n)
        .map(|j| poses[j - 1].between(&poses[j]))
        .collect();
    // Steps at positions 0 … m−1; the next sweep's step sits at position m.
    let xm = (m as f64 - 1.0) / 2.0;
    let sxx: f64 = (0..m).map(|i| (i as f64 - xm).powi(2)).sum();
    let fit = |g: &dyn Fn(&Pose2) -> f64| {
        let mean = steps.iter().map(g).sum::<f64>() / m as f64;
        let sxy: f64 = steps
            .iter()
            .enumerate()
            .map(|(i, s)| (i as f64 - xm) * (g(s) - mean))
            .sum();
        mean + sxy / sxx * (m as f64 - xm)
    };
    Pose2::new(fit(&|s| s.x), fit(&|s| s.y), fit(&|s| s.yaw))
}

/// Regressors of the sweep probe ([`SkewSums`]).
const SKEW_COLUMNS: usize = 5;

/// What a sweep probe adds up over one scan's points paired with the map
/// ([`Registrar::skew_sums`]): the normal equations of each point's residual `r` along the
/// map's normal (metres) against five moves along that normal. With `d` the move deskewing
/// gives a beam at share 1 of the sweep and `w` the point's sweep share less its map point's:
/// `seam`, the part of `w·d` that jumps where the sweep starts (`w` beyond ±½: the map point
/// was seen at the other end of the sweep, from where the sensor was a whole sweep's motion
/// away); `smooth`, `w` wrapped into [−½, ½) times `d` (the bearing changed a little since the
/// map point was seen, which moves a crown's visible edge as much as a sweep would); and the
/// three rigid moves (along the map's x and y, a turn about the sensor), which ICP has already
/// taken out. Only the jump at the sweep's start is credited to the sweep.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct SkewSums {
    /// Σ u·uᵀ over the pairs, u = (seam, smooth, n_x, n_y, turn).
    pub uu: [[f64; SKEW_COLUMNS]; SKEW_COLUMNS],
    /// Σ u·r.
    pub ur: [f64; SKEW_COLUMNS],
    /// Σ r².
    pub rr: f64,
    /// Pairs.
    pub pairs: usize,
    /// Pairs whose shares lie across the sweep's start.
    pub seam_pairs: usize,
}

impl SkewSums {
    /// Σ seam·r and Σ seam² with the other four moves taken out (the seam column less its
    /// least-squares fit by them); `None` when that is singular or nothing is across the seam.
    #[allow(clippy::needless_range_loop)] // index-wise elimination reads as the algebra
    pub fn reduced(&self) -> Option<(f64, f64)> {
        const M: usize = SKEW_COLUMNS - 1;
        if self.pairs < 16 || self.seam_pairs < 4 {
            return None;
        }
        // Solve A·[w | y] = [c | b]: A the nuisance block, c its cross terms with the seam
        // column, b its sums with r; Gaussian elimination with partial pivoting.
        let mut m = [[0.0; M + 2]; M];
        for i in 0..M {
            for j in 0..M {
                m[i][j] = self.uu[i + 1][j + 1];
            }
            m[i][M] = self.uu[0][i + 1];
            m[i][M + 1] = self.ur[i + 1];
        }
        let scale = (0..M).map(|i| m[i][i].abs()).fold(0.0, f64::max);
        for col in 0..M {
            let piv = (col..M).max_by(|&a, &b| m[a][col].abs().total_cmp(&m[b][col].abs()))?;
            let p = m[piv][col].abs();
            if p.is_nan() || p <= 1e-12 * scale {
                return None;
            }
            m.swap(col, piv);
            for row in 0..M {
                if row != col {
                    let f = m[row][col] / m[col][col];
                    for k in col..M + 2 {
                        m[row][k] -= f * m[col][k];
                    }
                }
            }
        }
        let (mut xx, mut xr) = (self.uu[0][0], self.ur[0]);
        for i in 0..M {
            let w = m[i][M] / m[i][i];
            xx -= w * self.uu[0][i + 1];
            xr -= w * self.ur[i + 1];
        }
        (xx > 0.0).then_some((xr, xx))
    }
}

/// Side of the ICP target's grid-index cells, in map cells. The pairs do not depend on
/// the index's cell (every search is exact, ties included, and a reused answer is proven
/// unchanged), only the cost does: a grid of map cells over a 40 m local map has some 10⁵
/// cells to clear and fill at every keyframe, most of them empty.
const INDEX_CELL_FACTOR: f64 = 2.0;

/// The cell of the ICP target's grid index, metres.
fn index_cell(params: &RegisterParams) -> f64 {
    params.voxel_m * INDEX_CELL_FACTOR
}

/// The state of one registration, scan by scan: the maps, the poses so far and the ICP target.
pub(crate) struct Registrar<'a> {
    params: &'a RegisterParams,
    icp_params: &'a IcpParams,
    /// The output map holds other points than ICP aligns (given with each scan).
    split: bool,
    odometry: Option<&'a [Pose2]>,
    /// Cell of the scans ICP aligns, metres.
    align_voxel: f64,
    /// Views a cell of the alignment map needs.
    align_views: u32,
    /// The output map when it differs from ICP's.
    out_map: Option<VoxelMap>,
    map: VoxelMap,
    poses: Vec<Pose2>,
    failed: Vec<usize>,
    unconverged: Vec<usize>,
    keyframes: usize,
    iterations: usize,
    last_key: Pose2,
    /// Local map (map mode) or previous scan (frame mode), indexed.
    target: icp::Target,
    target_centre: [f64; 2],
    map_dirty: bool,
    odo: OdometryCalibration,
    /// The keyframes' beams, for the free-space filter (`None`: off).
    free: Option<FreeSpace>,
    /// Per scan, the point-to-line RMS of its accepted alignment, metres (NaN: the first
    /// scan, or the alignment was rejected).
    residuals: Vec<f64>,
}

impl<'a> Registrar<'a> {
    /// The start of a registration of `n_scans` scans: empty maps, no pose yet. With `split`
    /// every scan comes with the points the output map holds ([`Registrar::add_scan`]).
    pub(crate) fn new(
        n_scans: usize,
        split: bool,
        odometry: Option<&'a [Pose2]>,
        params: &'a RegisterParams,
        icp_params: &'a IcpParams,
    ) -> Self {
        let align_voxel = if split {
            params.align_voxel_m
        } else {
            params.scan_voxel_m
        };
        // The two-view alignment map goes with the split (outer) alignment only.
        let align_views = if split { params.align_min_keyframes } else { 1 };
        let rate = if params.odometry_calibration_scans > 0 {
            1.0 / params.odometry_calibration_scans as f64
        } else {
            0.0
        };
        Registrar {
            params,
            icp_params,
            split,
            odometry,
            align_voxel,
            align_views,
            out_map: split.then(|| VoxelMap::new(params.voxel_m)),
            map: VoxelMap::new(params.voxel_m),
            poses: Vec::with_capacity(n_scans),
            failed: Vec::new(),
            unconverged: Vec::new(),
            keyframes: 0,
            iterations: 0,
            last_key: Pose2::identity(),
            target: icp::Target::new(Vec::new(), index_cell(params)),
            target_centre: [f64::INFINITY; 2],
            map_dirty: true,
            odo: OdometryCalibration {
                yaw_bias: 0.0,
                scale: 1.0,
                rate,
            },
            free: (params.free_space_margin_m > 0.0)
                .then(|| FreeSpace::new(params.free_space_margin_m)),
            residuals: Vec::with_capacity(n_scans),
        }
    }

    /// The map's own points of a scan, reduced only when it enters the map (a keyframe).
    fn map_down(&self, map_pts: Option<&[[f64; 2]]>) -> Option<Vec<[f64; 2]>> {
        map_pts
            .filter(|_| self.split)
            .map(|m| reduce(m, self.params.scan_voxel_m))
    }

    /// Registers scan `k` (`full`: its points in its own frame; `map_pts`: the points the
    /// output map holds, when split) and adds it to the map when it is a keyframe. Scans come
    /// in order, `k` = 0, 1, 2, …
    pub(crate) fn add_scan(&mut self, k: usize, full: &[[f64; 2]], map_pts: Option<&[[f64; 2]]>) {
        let params = self.params;
        // One point per map cell of the scan (near beams are far denser than the map).
        let down = reduce(full, self.align_voxel);
        let pts = &down;
        let sub: Vec<[f64; 2]>;
        let icp_pts: &[[f64; 2]] =
            if params.max_scan_points > 0 && pts.len() > params.max_scan_points {
                let stride = pts.len() as f64 / params.max_scan_points as f64;
                sub = (0..params.max_scan_points)
                    .map(|i| pts[((i as f64 + 0.5) * stride) as usize])
                    .collect();
                &sub
            } else {
                pts
            };
        if k == 0 {
            self.poses.push(Pose2::identity());
            self.residuals.push(f64::NAN);
            self.map.add(pts.iter().copied());
            let md = self.map_down(map_pts);
            if let (Some(om), Some(md)) = (self.out_map.as_mut(), md) {
                om.add(md.iter().copied());
            }
            self.keyframes += 1;
            if let Some(f) = self.free.as_mut() {
                f.add(Pose2::identity(), full);
            }
            if params.mode == RegisterMode::Frame {
                self.target.rebuild(down.clone(), index_cell(params));
            }
            return;
        }
        let prev = self.poses[k - 1];
        let odo_step = self.odometry.map(|o| o[k - 1].between(&o[k]));
        let step = self.predicted_step(k);
        let predicted = prev.compose(&step);
        if pts.len() < params.min_points {
            self.poses.push(predicted);
            self.residuals.push(f64::NAN);
            self.failed.push(k);
            return;
        }
        let (pose, residual) = self.align(k, pts, icp_pts, prev, step, predicted);
        self.residuals.push(residual);
        if let (Some(s), false) = (odo_step, self.failed.last() == Some(&k)) {
            self.odo.update(prev, pose, s);
        }
        self.poses.push(pose);
        let since = self.last_key.between(&pose);
        let is_key = since.x.hypot(since.y) >= params.keyframe_distance_m
            || since.yaw.abs() >= params.keyframe_angle_rad;
        if is_key {
            let motion = pose.transform();
            self.map.add(pts.iter().map(|p| motion.apply(*p)));
            let md = self.map_down(map_pts);
            if let (Some(om), Some(md)) = (self.out_map.as_mut(), md) {
                om.add(md.iter().map(|p| motion.apply(*p)));
            }
            self.last_key = pose;
            self.keyframes += 1;
            if let Some(f) = self.free.as_mut() {
                f.add(pose, full);
            }
            self.map_dirty = true;
        }
        if params.mode == RegisterMode::Frame {
            self.target.rebuild(down, index_cell(params));
        }
    }

    /// The predicted motion from scan `k − 1` to scan `k` (`k` ≥ 1, scans 0 … k − 1
    /// registered): the odometry step, calibrated, when there is odometry, else the previous
    /// registered step (constant velocity), else none.
    pub(crate) fn predicted_step(&self, k: usize) -> Pose2 {
        match self.odometry {
            Some(o) if k >= 1 => {
                let s = o[k - 1].between(&o[k]);
                Pose2::new(
                    s.x * self.odo.scale,
                    s.y * self.odo.scale,
                    s.yaw + self.odo.yaw_bias,
                )
            }
            None if k >= 2 => self.poses[k - 2].between(&self.poses[k - 1]),
            _ => Pose2::identity(),
        }
    }

    /// The sensor's motion over scan `k`'s sweep (`k` ≥ 1, scans 0 … k − 1 registered): a
    /// straight line fitted to the last [`SWEEP_VELOCITY_SCANS`] registered steps, extrapolated
    /// to scan `k` ([`trend_step`]; none before two scans are registered). Registered steps,
    /// not odometry: a wheel odometry's yaw noise per step turns the far returns of a deskewed
    /// scan by metres × milliradians. Several steps, not the last one alone: each registered
    /// step carries the error of the deskew it was registered with, and deskewing with the
    /// last step alone feeds that error back (the steps swing from scan to scan, growing; seen
    /// on a foreign run). The line, not their mean: the mean lags half the window behind when
    /// the robot speeds up or turns.
    pub(crate) fn sweep_step(&self, k: usize) -> Pose2 {
        trend_step(&self.poses[..k.min(self.poses.len())], SWEEP_VELOCITY_SCANS)
    }

    /// Scans that became keyframes so far.
    pub(crate) fn keyframes(&self) -> usize {
        self.keyframes
    }

    /// The map's cell, metres.
    pub(crate) fn map_cell_m(&self) -> f64 {
        self.params.voxel_m
    }

    /// ICP's pair gate, metres.
    pub(crate) fn icp_gate_m(&self) -> f64 {
        self.icp_params.gate_m
    }

    /// The poses registered so far, one per scan, in order.
    pub(crate) fn poses(&self) -> &[Pose2] {
        &self.poses
    }

    /// What a sweep probe adds up for scan `k`, just registered (`pts`: its points in the
    /// frame [`Registrar::add_scan`] took them, in beam order; `fractions`: each point's
    /// share of the sweep, [`super::passes::sweep_fractions`]; `step`: the motion over the
    /// sweep): for every `stride`-th point paired with the local map (within `gate_m`, at a
    /// target point with a line normal and a sweep share `share_at` knows: the mean share of
    /// the beams that made it), its residual along the normal `r` and how far deskewing would
    /// move it along that normal `x` relative to the map point (by its share less the map
    /// point's). `None` in frame mode (the target is the scan itself), for the first scan and
    /// for a rejected alignment.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn skew_sums(
        &mut self,
        k: usize,
        pts: &[[f64; 2]],
        fractions: &[f64],
        step: Pose2,
        stride: usize,
        gate_m: f64,
        share_at: &dyn Fn([f64; 2]) -> Option<f64>,
    ) -> Option<SkewSums> {
        if self.params.mode != RegisterMode::Map
            || k == 0
            || k >= self.poses.len()
            || !self.residuals[k].is_finite()
        {
            return None;
        }
        let pose = self.poses[k];
        let stride = stride.max(1);
        let picked = || pts.iter().zip(fractions).step_by(stride);
        let to_map = pose.transform();
        let full = step.transform();
        let (c, s) = (pose.yaw.cos(), pose.yaw.sin());
        let mut sums = SkewSums::default();
        for (p, &f) in picked() {
            let q = to_map.apply(*p);
            let Some((j, _)) = self.target.nearest_within(&q, gate_m) else {
                continue;
            };
            let nrm = self.target.normal(j);
            if nrm == [0.0, 0.0] {
                continue;
            }
            let t = self.target.points()[j];
            let Some(f_map) = share_at(t) else {
                continue;
            };
            let r = (q[0] - t[0]) * nrm[0] + (q[1] - t[1]) * nrm[1];
            let w = f - f_map;
            let smooth = w - w.round();
            // The move at share 1 along the normal (map frame).
            let m1 = full.apply(*p);
            let (dx, dy) = (m1[0] - p[0], m1[1] - p[1]);
            let along = (c * dx - s * dy) * nrm[0] + (s * dx + c * dy) * nrm[1];
            let turn = -(q[1] - pose.y) * nrm[0] + (q[0] - pose.x) * nrm[1];
            let u = [(w - smooth) * along, smooth * along, nrm[0], nrm[1], turn];
            for i in 0..SKEW_COLUMNS {
                for j in 0..SKEW_COLUMNS {
                    sums.uu[i][j] += u[i] * u[j];
                }
                sums.ur[i] += u[i] * r;
            }
            sums.rr += r * r;
            sums.pairs += 1;
            if w.abs() > 0.5 {
                sums.seam_pairs += 1;
            }
        }
        Some(sums)
    }

    /// Aligns scan `k` by ICP (the subsample `icp_pts` first when there is one, then every
    /// point) from its prediction; returns the aligned pose and its point-to-line RMS
    /// (metres), or the prediction and NaN (and marks the scan failed) when ICP fails or
    /// corrects too much.
    fn align(
        &mut self,
        k: usize,
        pts: &[[f64; 2]],
        icp_pts: &[[f64; 2]],
        prev: Pose2,
        step: Pose2,
        predicted: Pose2,
    ) -> (Pose2, f64) {
        let (params, icp_params) = (self.params, self.icp_params);
        let (init, to_world) = match params.mode {
            RegisterMode::Map => {
                self.refresh_local_map([predicted.x, predicted.y]);
                (predicted, Pose2::identity())
            }
            // Frame mode: align in the previous scan's frame, then chain.
            RegisterMode::Frame => (step, prev),
        };
        let target = &mut self.target;
        // Coarse to fine: the subsample first, then every point from where it converged.
        let aligned = if icp_pts.len() < pts.len() {
            icp::align(icp_pts, target, init, icp_params).and_then(|coarse| {
                let fine = icp::align(pts, target, coarse.pose, icp_params)?;
                Ok(icp::IcpResult {
                    iterations: coarse.iterations + fine.iterations,
                    ..fine
                })
            })
        } else {
            icp::align(pts, target, init, icp_params)
        };
        match aligned {
            Ok(r) => {
                self.iterations += r.iterations;
                if !r.converged {
                    self.unconverged.push(k);
                }
                let corr = init.between(&r.pose);
                if corr.x.hypot(corr.y) > params.max_correction_m
                    || corr.yaw.abs() > params.max_correction_rad
                    || (params.reject_unconverged && !r.converged)
                {
                    self.failed.push(k);
                    (predicted, f64::NAN)
                } else {
                    (to_world.compose(&r.pose), r.line_rms_m)
                }
            }
            Err(_) => {
                self.failed.push(k);
                (predicted, f64::NAN)
            }
        }
    }

    /// Rebuilds the local map around `c` when keyframes were added or the scanner moved a
    /// quarter of its radius away from where it was built.
    fn refresh_local_map(&mut self, c: [f64; 2]) {
        let params = self.params;
        let target_centre = self.target_centre;
        let moved = (c[0] - target_centre[0]).hypot(c[1] - target_centre[1]);
        if self.map_dirty || moved > params.local_map_radius_m * 0.25 {
            let views = self
                .align_views
                .clamp(1, u32::try_from(self.keyframes).unwrap_or(u32::MAX).max(1));
            let (p, _) = self
                .map
                .points_seen(Some((c, params.local_map_radius_m)), views);
            self.target.rebuild(p, index_cell(params));
            self.target_centre = c;
            self.map_dirty = false;
        }
    }

    /// The registration: poses, and the map cells seen from enough keyframes.
    pub(crate) fn finish(self) -> Registration {
        // A map of fewer keyframes than `min_keyframes` (a single scan) keeps what they saw.
        let views = self
            .params
            .min_keyframes
            .clamp(1, u32::try_from(self.keyframes).unwrap_or(u32::MAX).max(1));
        let map = self.out_map.as_ref().unwrap_or(&self.map);
        let (pts, hits, moving_cells) = match &self.free {
            Some(f) => f.static_points(map, views),
            None => {
                let (p, h) = map.points_seen(None, views);
                (p, h, 0)
            }
        };
        Registration {
            poses: self.poses,
            map: pts,
            hits,
            failed_frames: self.failed,
            unconverged_frames: self.unconverged,
            keyframes: self.keyframes,
            icp_iterations: self.iterations,
            moving_cells,
            deskew: super::DeskewOutcome::default(),
        }
    }
}

#[cfg(test)]
mod sweep_step_tests {
    use super::*;

    /// Poses of a robot driving along x, its step growing by `accel` metres a scan.
    fn speeding_up(n: usize, accel: f64) -> Vec<Pose2> {
        let mut x = 0.0;
        (0..n)
            .map(|j| {
                x += 0.02 + accel * j as f64;
                Pose2::new(x, 0.0, 0.0)
            })
            .collect()
    }

    #[test]
    fn the_trend_of_the_steps_meets_a_speeding_robot_where_the_mean_lags() {
        let poses = speeding_up(12, 0.001);
        // The next step (from pose 11 to a pose 12) would be 0.02 + 0.012.
        let want = 0.02 + 0.001 * 12.0;
        let trend = trend_step(&poses, 8);
        let mean = mean_step(&poses, 8);
        assert!((trend.x - want).abs() < 1e-12, "trend {}", trend.x);
        assert!(want - mean.x > 0.004, "mean {} should lag", mean.x);
        // At constant speed both give the step; with fewer than two poses, no motion.
        let steady = speeding_up(12, 0.0);
        assert!((trend_step(&steady, 8).x - 0.02).abs() < 1e-12);
        assert!((mean_step(&steady, 8).x - 0.02).abs() < 1e-12);
        assert_eq!(trend_step(&steady[..1], 8), Pose2::identity());
    }
}

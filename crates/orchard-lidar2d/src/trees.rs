//! Tree positions from the registered map: LAPO-DBSCAN (Wang et al. 2022, §2.4.2), with plain
//! DBSCAN and LAPO alone as the paper's baselines.
//!
//! # Our reading of the paper's steps 1–15
//! The map points are split by side (left/right of the driven path) and, along the path, into
//! windows of [`TreeParams::window_m`] (the paper's scene, 21 m, is one window), each extended by
//! [`TreeParams::window_overlap_m`] so that a tree on a window edge is seen whole; a tree belongs
//! to the window whose core holds its centre. In each window:
//! 1. LAPO ([`super::lapo`]) searches `groups` groups of `centres` cluster centres minimising the
//!    within-cluster distance (Eq. 8); all `groups × centres` centres are candidates.
//! 2. Candidates closer than [`TreeParams::merge_distance_m`] (a tree diameter) are merged to
//!    their midpoint, closest pair first.
//! 3. Every point is assigned to its nearest candidate.
//! 4. A candidate with fewer than `min_pts` points within `eps` is dropped (the Eps/MinPts test;
//!    paper: 0.58 m, 3).
//! 5. DBSCAN (eps, min_pts; the shared [`orchard_spatial::cluster::dbscan`]) runs on the points of each
//!    remaining candidate; every cluster's mean becomes a centre (so a crown that no candidate
//!    covered still gets one, and chained crowns stay split where two candidates hold them).
//! 6. Steps 2–5 repeat until the centres stop moving (1 cm) or after [`TreeParams::max_rounds`].
//! 7. The dynamic test: a circle is fitted to each cluster (algebraic fit, then a robust
//!    geometric refinement); the cluster is a tree when the radius lies in `Dyn_rad`
//!    (paper [0.42, 0.80] m, widened by [`TreeParams::dyn_rad_tolerance_m`] for the estimation
//!    error of a one-sided view) and its point count in `Dyn_pts` (paper [3, 333]).
//!
//! 8. (Our addition, [`TreeParams::split_depth`].) A cluster too big for a tree (above Dyn_pts
//!    or Dyn_rad) is cut in two at the best two-means cut along its long axis and the parts are
//!    tested again: crowns that touch along the row, which neither DBSCAN nor a merged centre
//!    separates, come apart here.
//!
//! 9. (Our addition, [`TreeParams::valley_depth_m`].) Before the test, a cluster is also cut
//!    where its lane-facing outline recedes between two bulges, which is how touching crowns
//!    look from the lane. A tree's fitted centre must also lie behind the surface the lane sees
//!    (lane-side clutter joined to a crown's edge fits circles centred in front of it).
//!
//! 10. (Our addition, [`TreeParams::overlap_merge`].) Two trees whose centres lie within the
//!     larger one's radius are one object cut in two (a lobed crown cut at a lobe, a bin's flat
//!     face cut in halves): their points are joined and tested again; if the union fails, the
//!     part with more points stays and the other is dropped. Real crowns cannot overlap so.
//!
//! 11. (Our addition, [`TreeParams::arc_chain`], on by default; replaces step 9.) In a row of
//!     nearly touching, strongly lobed crowns LAPO-DBSCAN's clusters do not follow the crowns:
//!     points go to the nearest centre, and centres (cluster means) sit on the lane-facing
//!     surface, so the cuts between clusters fall anywhere, and many clusters hold half of one
//!     crown and half of the next (in the hard scene the plain steps find as few crowns with
//!     the true poses as with the registered ones: the loss is in detection, not in the map).
//!     So the clusters of each side window are grouped into runs that touch along the path
//!     (arc-length ranges less than `eps` apart), and each run is re-cut by dynamic programming
//!     into the cheapest chain of pieces along the path (cuts on 0.1 m bins): a piece is a crown
//!     (algebraic circle fit, from prefix sums, with its radius in Dyn_rad, its cells in Dyn_pts,
//!     its centre behind its points and within the piece along the path, and a length in
//!     [`TreeParams::arc_length_m`]; cost: the sum of squared radial residuals plus
//!     [`TreeParams::arc_tree_cost_m2`]) or clutter ([`TreeParams::arc_clutter_cost_m2`] per
//!     cell). The crown pieces then go through steps 7, 8 and 10 as before. A run that is one
//!     isolated tree (the paper and 100 m scenes) comes out as one piece.
//!
//! 12. (Our addition, [`TreeParams::solid_thickness_m`].) A crown is porous: the map cells of
//!     its outline spread over the depth the beams reach into the leaves (median local
//!     thickness, the RMS distance of the cells within 0.25 m to their principal line, 5.6–7 cm
//!     in the simulated crowns). A solid object (the fruit bin's face, a post, a person) leaves
//!     a thin outline (1.5–3.5 cm): clusters thinner than the threshold are not trees.
//!     Off by default: crowns so dense that the beams stop at their surface (the `dense` scene)
//!     leave outlines as thin as a bin's, and the straight-edge test (step 13) takes the bin
//!     without them.
//!
//! 13. (Our addition, [`TreeParams::straight_edge_m`].) A piece with a straight stretch along
//!     the path (0.8 m within 2 cm RMS of one line) is a solid object with straight edges (a
//!     fruit bin, or the trail something moving along the row leaves in the map), not a crown:
//!     unlike the porosity test it holds for crowns so dense that the beams stop at their
//!     surface.
//!
//! 14. (Our addition, [`TreeParams::crown_window`].) The crown window is not fixed to the
//!     paper's crowns: each side window settles on the median radius of the trees it finds, and
//!     Dyn_rad and the settings that scale with the crown size follow (see `trees/window.rs`).
//!
//! Every piece that fails a test is reported as a rejected object, with what it looks like and
//! why ([`RejectedObject`], `objects.csv`).
//!
//! Steps 8–14 apply to LAPO-DBSCAN only; the baselines run as the paper ran them.
//!
//! Interpretation choices: the paper's cluster *means* are used while iterating (as it does), but
//! a tree's reported centre and radius come from the circle fit, because a 2D LiDAR only sees the
//! lane side of a crown and the mean of those points lies ~0.6·r too close to the lane. Point
//! counts are cells of [`TreeParams::cell_m`] (the map is regridded to them before detection,
//! which also bounds DBSCAN's neighbourhood sizes).

pub use super::tree_params::{TreeMethod, TreeParams};

use super::lapo;
use super::path_frame::PathFrame;
use super::principal::{centred_moments, mean, principal_angle};
use super::Pose2;
use orchard_core::Result;
use orchard_spatial::index::KdIndex;

mod across;
mod clustering;
pub use clustering::{lapo_dbscan, lapo_only, plain_dbscan};
mod objects;
pub use objects::{Reject, RejectedObject};
mod window;
pub use super::tree_params::CrownWindow;
use rand::SeedableRng;
use rayon::prelude::*;

/// Which side of the path a tree stands on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Side {
    /// Left of the direction of travel.
    Left,
    /// Right of the direction of travel.
    Right,
}

impl Side {
    /// "left" or "right".
    pub fn as_str(&self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }
}

/// One detected tree.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tree {
    /// 1-based id, in order along the path per side (left first).
    pub id: usize,
    /// Side of the path.
    pub side: Side,
    /// Centre x, metres (first scan's frame).
    pub x: f64,
    /// Centre y, metres.
    pub y: f64,
    /// Fitted crown radius, metres.
    pub radius_m: f64,
    /// Map points in the tree's cluster.
    pub points: usize,
    /// Row number across the field, from 1 (the first alley's left row; see `trees/across.rs`).
    pub row: usize,
}

/// One alley of the run and the trees it saw.
#[derive(Debug, Clone, PartialEq)]
pub struct AlleyTrees {
    /// The alley.
    pub alley: super::alleys::Alley,
    /// Its trees: index into [`TreeResult::trees`], and the side this alley sees it on.
    pub trees: Vec<(usize, Side)>,
}

/// Detected trees and how many clusters the dynamic test rejected.
#[derive(Debug, Clone, Default)]
pub struct TreeResult {
    /// The trees.
    pub trees: Vec<Tree>,
    /// Clusters that failed Dyn_rad / Dyn_pts or another test (as many as `objects`).
    pub rejected: usize,
    /// The rejected clusters, with why (`objects.csv`).
    pub objects: Vec<RejectedObject>,
    /// The crown radius the window was derived from, per side window (metres; empty with
    /// [`CrownWindow::Fixed`]).
    pub crown_radii_m: Vec<f64>,
    /// The direction of travel the trees were found along (left/right are relative to it).
    pub travel: Option<super::direction::Travel>,
    /// Things a user should know (a run too short to give a direction).
    pub warnings: Vec<String>,
    /// The alleys driven (one for a run along one alley) and the trees each saw.
    pub alleys: Vec<AlleyTrees>,
}

pub use orchard_spatial::fit::circle::{fit_circle, Circle};

/// Re-expresses poses, map points and trees (first scan's frame) in the row frame of `travel`
/// along `path`; returns the transform applied (first scan's frame → row frame), for row lines.
pub fn into_row_frame(
    travel: &super::direction::Travel,
    poses: &mut [Pose2],
    map: &mut [[f64; 2]],
    trees: &mut [Tree],
) -> Pose2 {
    let to_row = travel.row_frame(poses).inverse();
    for p in poses.iter_mut() {
        *p = to_row.compose(p);
    }
    for p in map.iter_mut() {
        *p = to_row.apply(*p);
    }
    for t in trees.iter_mut() {
        [t.x, t.y] = to_row.apply([t.x, t.y]);
    }
    to_row
}

/// Detects trees in `map` (metres, first scan's frame) along `path` (the registered poses; a
/// single identity pose when unknown). Seeded: same input and seed, same trees. A path over
/// several alleys ([`super::alleys::split`]) is searched alley by alley, each tree reported
/// once, with its row (`trees/across.rs`).
///
/// Left and right are relative to the direction of travel, which comes from the path
/// ([`super::direction::Travel`]); a path shorter than [`super::direction::MIN_TRAVEL_M`] falls
/// back on the map's dominant line, oriented towards the first pose's x axis, with a warning.
/// Detection runs in the row frame (x along travel, origin at the first pose), so the trees do
/// not depend on how the sensor was mounted; they are reported in the first scan's frame.
pub fn detect(
    map: &[[f64; 2]],
    path: &[Pose2],
    params: &TreeParams,
    seed: u64,
) -> Result<TreeResult> {
    detect_with_axis(map, path, params, seed, None)
}

/// [`detect`], with the rows' axis in the first scan's frame (radians, no sign; e.g. from the
/// scans, [`super::preprocess::Bands::axis_rad`]) to fall back on when the run is too short to
/// give a direction; `None` uses the map's dominant line.
pub fn detect_with_axis(
    map: &[[f64; 2]],
    path: &[Pose2],
    params: &TreeParams,
    seed: u64,
    axis_hint: Option<f64>,
) -> Result<TreeResult> {
    params.check()?;
    let path: Vec<Pose2> = if path.is_empty() {
        vec![Pose2::identity()]
    } else {
        path.to_vec()
    };
    let mut warnings = Vec::new();
    let mut travel = super::direction::Travel::from_path(&path, path[0].yaw);
    if !travel.from_path {
        let axis = axis_hint.or_else(|| super::direction::row_axis_of_points(map));
        if let Some(axis) = axis {
            travel.heading_rad = super::direction::orient(axis, path[0].yaw);
        }
        warnings.push(format!(
            "the run drove {:.2} m (less than {} m): too short to give the direction of travel; {}, and left/right assume the sensor's x axis points forward (set lidar2d.scan.angle_offset_rad so that it does)",
            travel.distance_m,
            super::direction::MIN_TRAVEL_M,
            match axis {
                Some(_) => format!(
                    "the scans' dominant line ({:.1}° from the x axis) is taken as the row",
                    travel.heading_rad.to_degrees()
                ),
                None => "the map has no dominant line either, so the x axis is taken as the row".to_string(),
            }
        ));
    }
    let row = travel.row_frame(&path);
    let alleys = if travel.from_path {
        super::alleys::split(&path, travel.heading_rad)
    } else {
        Vec::new()
    };
    let mut result = if alleys.len() >= 2 {
        across::detect_alleys(map, &path, &alleys, params, seed)?
    } else {
        let to_row = row.inverse();
        let map_row: Vec<[f64; 2]> = map.iter().map(|p| to_row.apply(*p)).collect();
        let path_row: Vec<Pose2> = path.iter().map(|p| to_row.compose(p)).collect();
        let mut result = detect_in_row_frame(&map_row, &path_row, params, seed)?;
        for t in &mut result.trees {
            [t.x, t.y] = row.apply([t.x, t.y]);
        }
        for o in &mut result.objects {
            [o.x, o.y] = row.apply([o.x, o.y]);
        }
        let whole = super::alleys::Alley {
            first: 0,
            last: path.len() - 1,
            heading_rad: travel.heading_rad,
        };
        result.alleys = vec![AlleyTrees {
            alley: whole,
            trees: result
                .trees
                .iter()
                .enumerate()
                .map(|(k, t)| (k, t.side))
                .collect(),
        }];
        across::number_rows(&mut result.trees, &result.alleys, &row);
        result
    };
    result.travel = Some(travel);
    result.warnings = warnings;
    Ok(result)
}

/// [`detect`] on a map and path already in the row frame (the path runs along +x).
fn detect_in_row_frame(
    map: &[[f64; 2]],
    path: &[Pose2],
    params: &TreeParams,
    seed: u64,
) -> Result<TreeResult> {
    let mut grid = super::register::VoxelMap::new(params.cell_m);
    grid.add(map.iter().copied());
    let (map, _) = grid.points(None);
    let map = map.as_slice();
    let frame = PathFrame::new(path, 0.0);
    // Every map point projected once, for both sides.
    let projected: Vec<(f64, f64)> = map.iter().map(|p| frame.project(*p)).collect();
    let mut result = TreeResult::default();
    for side in [Side::Left, Side::Right] {
        let (pts, s_of) = side_points(map, &projected, side, params);
        if pts.is_empty() {
            continue;
        }
        let s_min = s_of.iter().cloned().fold(f64::INFINITY, f64::min);
        let s_max = s_of.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let n_win = (((s_max - s_min) / params.window_m).floor() as usize) + 1;
        // Windows are independent (each with its own seed), so they run in parallel; their
        // results are gathered in window order, whatever the thread count.
        let windows = SideWindows {
            side,
            pts,
            s_of,
            s_min,
            frame: &frame,
            params,
            seed,
        };
        let per_window: Vec<WindowResult> = (0..n_win)
            .into_par_iter()
            .map(|w| windows.detect(w))
            .collect();
        let mut side_trees: Vec<(f64, Tree)> = Vec::new();
        let mut side_objects: Vec<(f64, RejectedObject)> = Vec::new();
        for wr in per_window {
            side_trees.extend(wr.trees);
            side_objects.extend(wr.objects);
            result.crown_radii_m.extend(wr.crown_radius_m);
        }
        side_trees.sort_by(|a, b| a.0.total_cmp(&b.0));
        side_objects.sort_by(|a, b| a.0.total_cmp(&b.0));
        result.trees.extend(side_trees.into_iter().map(|t| t.1));
        result.objects.extend(side_objects.into_iter().map(|o| o.1));
    }
    for (i, t) in result.trees.iter_mut().enumerate() {
        t.id = i + 1;
    }
    for (i, o) in result.objects.iter_mut().enumerate() {
        o.id = i + 1;
    }
    result.rejected = result.objects.len();
    Ok(result)
}

/// The map points on `side` of the path within [`TreeParams::max_lateral_m`], with their arc
/// length along it (`projected`: each map point's arc length and lateral offset).
fn side_points(
    map: &[[f64; 2]],
    projected: &[(f64, f64)],
    side: Side,
    params: &TreeParams,
) -> (Vec<[f64; 2]>, Vec<f64>) {
    let mut pts = Vec::new();
    let mut s_of = Vec::new();
    for (p, &(s, lat)) in map.iter().zip(projected) {
        let on_side = match side {
            Side::Left => lat > 0.0,
            Side::Right => lat < 0.0,
        };
        if on_side && lat.abs() <= params.max_lateral_m {
            pts.push(*p);
            s_of.push(s);
        }
    }
    (pts, s_of)
}

/// The points of one side of the path, with their arc length along it, cut into windows of
/// [`TreeParams::window_m`] from `s_min`.
struct SideWindows<'a> {
    side: Side,
    pts: Vec<[f64; 2]>,
    s_of: Vec<f64>,
    s_min: f64,
    frame: &'a PathFrame,
    params: &'a TreeParams,
    seed: u64,
}

/// What one side window gave: trees and rejected objects (with their arc length) whose centres
/// lie in its core, and the crown radius its window was derived from.
#[derive(Default)]
struct WindowResult {
    trees: Vec<(f64, Tree)>,
    objects: Vec<(f64, RejectedObject)>,
    crown_radius_m: Option<f64>,
}

impl SideWindows<'_> {
    /// The trees and rejected objects of window `w`. Never inlined, so that a profiler can
    /// collect a window job by this name (BENCHMARKS.md's callgrind command).
    #[inline(never)]
    fn detect(&self, w: usize) -> WindowResult {
        let (pts, s_of, s_min) = (&self.pts, &self.s_of, self.s_min);
        let (frame, seed) = (self.frame, self.seed);
        let mut out = WindowResult::default();
        let core0 = s_min + w as f64 * self.params.window_m;
        let core1 = core0 + self.params.window_m;
        let (e0, e1) = (
            core0 - self.params.window_overlap_m,
            core1 + self.params.window_overlap_m,
        );
        let win: Vec<[f64; 2]> = pts
            .iter()
            .zip(s_of)
            .filter(|(_, s)| **s >= e0 && **s < e1)
            .map(|(p, _)| *p)
            .collect();
        if win.len() < self.params.min_pts {
            return out;
        }
        // The stream depends on the window, not on the side, so that a mirrored scene
        // (left and right swapped) searches the same way.
        let search = |params: &TreeParams| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(super::mix_seed(seed, w as u64));
            let parts = window_parts(&win, frame, params, &mut rng);
            fit_parts(parts, frame, params)
        };
        let mut fits = search(self.params);
        if self.params.method == TreeMethod::LapoDbscan
            && self.params.crown_window == CrownWindow::Data
        {
            let (f, r) = window::settle(self.params, fits, search);
            fits = f;
            out.crown_radius_m = r;
        }
        for (fit, cpts) in fits {
            match fit {
                Ok(c) => {
                    let (s, _) = frame.project(c.centre);
                    if s >= core0 && s < core1 {
                        out.trees.push((
                            s,
                            Tree {
                                id: 0,
                                side: self.side,
                                x: c.centre[0],
                                y: c.centre[1],
                                radius_m: c.radius,
                                points: cpts.len(),
                                row: 0,
                            },
                        ));
                    }
                }
                Err(reason) => {
                    let m = mean(&cpts);
                    let (s, _) = frame.project(m);
                    if s >= core0 && s < core1 {
                        let extent_m = objects::extent_m(&cpts, frame);
                        let straight = reason == Reject::Straight;
                        out.objects.push((
                            s,
                            RejectedObject {
                                id: 0,
                                side: self.side,
                                x: m[0],
                                y: m[1],
                                extent_m,
                                radius_m: fit_circle(&cpts).map_or(0.0, |c| c.radius),
                                points: cpts.len(),
                                looks_like: objects::looks_like(extent_m, straight),
                                reason,
                            },
                        ));
                    }
                }
            }
        }
        out
    }
}

/// A piece to test as a tree, with its circle fit ([`fit_circle`] of its points) when that
/// was already computed (by [`split_oversized`]), so the dynamic test need not fit it again.
struct Part {
    pts: Vec<[f64; 2]>,
    fit: Option<Option<Circle>>,
}

impl Part {
    fn new(pts: Vec<[f64; 2]>) -> Self {
        Part { pts, fit: None }
    }
}

/// The pieces of one window to test as trees: its clusters, cut (LAPO-DBSCAN only) into crown
/// chains or at valleys and split when oversized.
fn window_parts(
    win: &[[f64; 2]],
    frame: &PathFrame,
    params: &TreeParams,
    rng: &mut rand_chacha::ChaCha8Rng,
) -> Vec<Part> {
    let clusters = match params.method {
        TreeMethod::LapoDbscan => lapo_dbscan(win, params, rng),
        TreeMethod::Dbscan => plain_dbscan(win, params),
        TreeMethod::Lapo => lapo_only(win, params, rng),
    };
    let mut parts = Vec::new();
    let cluster_pts: Vec<Vec<[f64; 2]>> = clusters
        .iter()
        .map(|members| members.iter().map(|&i| win[i]).collect())
        .collect();
    if params.method != TreeMethod::LapoDbscan {
        // The baselines stay as the paper ran them.
        parts = cluster_pts.into_iter().map(Part::new).collect();
    } else if params.arc_chain {
        for piece in super::arc_chain::runs(cluster_pts, frame, params) {
            split_oversized(piece, params, params.split_depth, &mut parts);
        }
    } else {
        for cpts in cluster_pts {
            for piece in split_at_valleys(cpts, frame, params) {
                split_oversized(piece, params, params.split_depth, &mut parts);
            }
        }
    }
    parts
}

/// A piece's circle when it is a tree, or why it is not.
pub(crate) type Verdict = std::result::Result<Circle, Reject>;

/// Pieces with their verdicts.
pub(crate) type Fits = Vec<(Verdict, Vec<[f64; 2]>)>;

/// Each piece with its circle when it passes the dynamic test (and, for LAPO-DBSCAN, the
/// surface, porosity and straight-edge tests, then the overlap merge), or why it failed.
fn fit_parts(parts: Vec<Part>, frame: &PathFrame, params: &TreeParams) -> Fits {
    let mut fits: Fits = parts
        .into_iter()
        .map(|part| {
            (
                tree_test_fitted(&part.pts, part.fit, frame, params),
                part.pts,
            )
        })
        .collect();
    if params.method == TreeMethod::LapoDbscan && params.overlap_merge > 0.0 {
        merge_overlapping(&mut fits, frame, params);
    }
    fits
}

/// Step 10 (our addition, [`TreeParams::overlap_merge`]): two accepted trees whose centres are
/// closer than `overlap_merge` times the larger radius are one object cut in two (a lobed crown
/// split at a lobe, a fruit bin's face split in halves): their points are joined and tested
/// again; when the union fails, the part with more points stays a tree and the other is dropped.
fn merge_overlapping(
    fits: &mut Vec<(Verdict, Vec<[f64; 2]>)>,
    frame: &PathFrame,
    params: &TreeParams,
) {
    loop {
        let mut best: Option<(f64, usize, usize)> = None;
        for i in 0..fits.len() {
            let Ok(a) = fits[i].0 else { continue };
            for (j, fj) in fits.iter().enumerate().skip(i + 1) {
                let Ok(b) = fj.0 else { continue };
                let d = (a.centre[0] - b.centre[0]).hypot(a.centre[1] - b.centre[1]);
                if d < params.overlap_merge * a.radius.max(b.radius) && best.is_none_or(|x| d < x.0)
                {
                    best = Some((d, i, j));
                }
            }
        }
        let Some((_, i, j)) = best else { return };
        let mut union = fits[i].1.clone();
        union.extend_from_slice(&fits[j].1);
        let fit = tree_test(&union, frame, params);
        if fit.is_ok() {
            fits[i] = (fit, union);
            let _joined = fits.swap_remove(j);
        } else if fits[i].1.len() >= fits[j].1.len() {
            fits[j].0 = Err(Reject::Overlap);
        } else {
            fits[i].0 = Err(Reject::Overlap);
        }
    }
}

/// The tests a piece must pass to be a tree: the dynamic test, its centre behind its surface,
/// and (LAPO-DBSCAN only) porosity and no straight edge.
fn tree_test(cpts: &[[f64; 2]], frame: &PathFrame, params: &TreeParams) -> Verdict {
    tree_test_fitted(cpts, None, frame, params)
}

/// [`tree_test`], with the points' circle fit when it is known already.
fn tree_test_fitted(
    cpts: &[[f64; 2]],
    fit: Option<Option<Circle>>,
    frame: &PathFrame,
    params: &TreeParams,
) -> Verdict {
    let c = dynamic_test(cpts, fit, params)?;
    if !behind_surface(&c, cpts, frame) {
        return Err(Reject::InFront);
    }
    if params.method == TreeMethod::LapoDbscan {
        if !porous(cpts, params) {
            return Err(Reject::Thin);
        }
        if objects::straight_edge(cpts, frame, params.straight_edge_m, params.straight_rms_m) {
            return Err(Reject::Straight);
        }
    }
    Ok(c)
}

/// Our addition ([`TreeParams::solid_thickness_m`]): a crown is porous, so the map cells of its
/// outline spread over the depth the beams reach into the leaves; a solid object (a fruit bin,
/// a post, a person) leaves a thin outline. A cluster whose median local thickness (within
/// 0.25 m) is below the threshold is not a tree.
fn porous(cpts: &[[f64; 2]], params: &TreeParams) -> bool {
    params.solid_thickness_m <= 0.0 || local_thickness(cpts, 0.25) >= params.solid_thickness_m
}

/// Median over the points of the local thickness: the RMS distance of the neighbours within
/// `radius` to their principal line (metres).
fn local_thickness(cpts: &[[f64; 2]], radius: f64) -> f64 {
    if cpts.len() < 3 {
        return 0.0;
    }
    let idx = KdIndex::new(cpts);
    let mut th: Vec<f64> = cpts
        .iter()
        .filter_map(|p| {
            let nb = idx.within(p, radius);
            if nb.len() < 4 {
                return None;
            }
            let q: Vec<[f64; 2]> = nb.iter().map(|&i| cpts[i]).collect();
            let [sxx, sxy, syy] = centred_moments(&q);
            let k = q.len() as f64;
            let (a, b, c) = (sxx / k, sxy / k, syy / k);
            let lmin = 0.5 * (a + c) - (0.25 * (a - c).powi(2) + b * b).sqrt();
            Some(lmin.max(0.0).sqrt())
        })
        .collect();
    if th.is_empty() {
        return 0.0;
    }
    th.sort_by(|a, b| a.total_cmp(b));
    th[th.len() / 2]
}

/// Cuts a cluster where its lane-facing outline recedes from the path between two bulges (the
/// junction of two touching crowns): the nearest lateral offset per 0.1 m of path, smoothed,
/// with a valley at least [`TreeParams::valley_depth_m`] deeper than the lowest bulge on each
/// side, and at least [`TreeParams::valley_min_part_m`] of cluster on each side.
fn split_at_valleys(
    cpts: Vec<[f64; 2]>,
    frame: &PathFrame,
    params: &TreeParams,
) -> Vec<Vec<[f64; 2]>> {
    if params.valley_depth_m <= 0.0 || cpts.len() < 2 * params.min_pts.max(2) {
        return vec![cpts];
    }
    let sl: Vec<(f64, f64)> = cpts
        .iter()
        .map(|p| {
            let (s, l) = frame.project(*p);
            (s, l.abs())
        })
        .collect();
    let s0 = sl.iter().map(|v| v.0).fold(f64::INFINITY, f64::min);
    let s1 = sl.iter().map(|v| v.0).fold(f64::NEG_INFINITY, f64::max);
    let bin = 0.1;
    let nb = ((s1 - s0) / bin).floor() as usize + 1;
    if (nb as f64) * bin < 2.0 * params.valley_min_part_m {
        return vec![cpts];
    }
    let mut front = vec![f64::NAN; nb];
    for &(s, l) in &sl {
        let k = (((s - s0) / bin) as usize).min(nb - 1);
        if front[k].is_nan() || l < front[k] {
            front[k] = l;
        }
    }
    // Fill empty bins with the larger neighbour (a gap recedes), then smooth over 3 bins.
    for k in 0..nb {
        if front[k].is_nan() {
            let l = (0..k).rev().map(|j| front[j]).find(|v| !v.is_nan());
            let r = (k + 1..nb).map(|j| front[j]).find(|v| !v.is_nan());
            front[k] = match (l, r) {
                (Some(a), Some(b)) => a.max(b),
                (Some(a), None) | (None, Some(a)) => a,
                _ => 0.0,
            };
        }
    }
    let sm: Vec<f64> = (0..nb)
        .map(|k| {
            let (a, b) = (k.saturating_sub(1), (k + 1).min(nb - 1));
            front[a..=b].iter().sum::<f64>() / (b - a + 1) as f64
        })
        .collect();
    let min_bins = (params.valley_min_part_m / bin).ceil() as usize;
    let mut best: Option<(f64, usize)> = None;
    for k in min_bins..nb.saturating_sub(min_bins) {
        let left = sm[..k].iter().cloned().fold(f64::INFINITY, f64::min);
        let right = sm[k + 1..].iter().cloned().fold(f64::INFINITY, f64::min);
        let depth = sm[k] - left.max(right);
        if depth >= params.valley_depth_m && best.is_none_or(|b| depth > b.0) {
            best = Some((depth, k));
        }
    }
    let Some((_, k)) = best else {
        return vec![cpts];
    };
    let cut = s0 + (k as f64 + 0.5) * bin;
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for (p, (s, _)) in cpts.iter().zip(&sl) {
        if *s < cut {
            a.push(*p);
        } else {
            b.push(*p);
        }
    }
    let mut out = split_at_valleys(a, frame, params);
    out.extend(split_at_valleys(b, frame, params));
    out
}

/// Too big for a tree (more points than Dyn_pts or a fitted radius above Dyn_rad): split at the
/// best 1D two-means cut of the projections on the cluster's long axis, recursively. A piece
/// kept whole keeps the circle fit computed here.
fn split_oversized(cpts: Vec<[f64; 2]>, params: &TreeParams, depth: usize, out: &mut Vec<Part>) {
    let fit = (cpts.len() <= params.dyn_pts[1]).then(|| fit_circle(&cpts));
    let too_big = fit.is_none_or(|f| {
        f.is_none_or(|c| c.radius > params.dyn_rad_m[1] + params.dyn_rad_tolerance_m)
    });
    if depth == 0 || !too_big || cpts.len() < 2 * params.min_pts.max(2) {
        out.push(Part { pts: cpts, fit });
        return;
    }
    let m = mean(&cpts);
    let th = principal_angle(&cpts);
    let (c, s) = (th.cos(), th.sin());
    let mut proj: Vec<(f64, usize)> = cpts
        .iter()
        .enumerate()
        .map(|(i, p)| ((p[0] - m[0]) * c + (p[1] - m[1]) * s, i))
        .collect();
    proj.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Best cut: minimal within-part sum of squares, via prefix sums.
    let n = proj.len();
    let mut pre = vec![(0.0, 0.0); n + 1];
    for (i, (v, _)) in proj.iter().enumerate() {
        pre[i + 1] = (pre[i].0 + v, pre[i].1 + v * v);
    }
    let sse = |a: usize, b: usize| {
        let k = (b - a) as f64;
        let (s1, s2) = (pre[b].0 - pre[a].0, pre[b].1 - pre[a].1);
        s2 - s1 * s1 / k
    };
    let lo = params.min_pts.max(2);
    let Some(cut) =
        (lo..=n - lo).min_by(|&a, &b| (sse(0, a) + sse(a, n)).total_cmp(&(sse(0, b) + sse(b, n))))
    else {
        out.push(Part { pts: cpts, fit });
        return;
    };
    let left: Vec<[f64; 2]> = proj[..cut].iter().map(|(_, i)| cpts[*i]).collect();
    let right: Vec<[f64; 2]> = proj[cut..].iter().map(|(_, i)| cpts[*i]).collect();
    split_oversized(left, params, depth - 1, out);
    split_oversized(right, params, depth - 1, out);
}

/// A crown's centre lies behind the surface the lane sees: its lateral offset from the path
/// must exceed the median offset of the cluster's points by a tenth of the radius. Lane-side
/// clutter (posts, people) joined to a crown's edge fits circles centred in front of it.
fn behind_surface(c: &Circle, cpts: &[[f64; 2]], frame: &PathFrame) -> bool {
    let mut lat: Vec<f64> = cpts.iter().map(|p| frame.project(*p).1.abs()).collect();
    lat.sort_by(|a, b| a.total_cmp(b));
    let median = lat[lat.len() / 2];
    frame.project(c.centre).1.abs() >= median + 0.1 * c.radius
}

/// Step 7: circle fit, Dyn_rad and Dyn_pts. `Ok(circle)` for a tree. `fit`: the points'
/// [`fit_circle`] when it is known already.
fn dynamic_test(cpts: &[[f64; 2]], fit: Option<Option<Circle>>, params: &TreeParams) -> Verdict {
    if cpts.len() < params.dyn_pts[0] {
        return Err(Reject::FewPoints);
    }
    if cpts.len() > params.dyn_pts[1] {
        return Err(Reject::ManyPoints);
    }
    let c = fit
        .unwrap_or_else(|| fit_circle(cpts))
        .ok_or(Reject::NoCircle)?;
    let tol = params.dyn_rad_tolerance_m;
    if c.radius < params.dyn_rad_m[0] - tol {
        return Err(Reject::Small);
    }
    if c.radius > params.dyn_rad_m[1] + tol {
        return Err(Reject::Large);
    }
    // The fit must stay with its points (a nearly straight cluster gives a far-off centre).
    let m = mean(cpts);
    if (c.centre[0] - m[0]).hypot(c.centre[1] - m[1]) > c.radius + 0.1 {
        return Err(Reject::FitOff);
    }
    Ok(c)
}

#[cfg(test)]
mod tests;

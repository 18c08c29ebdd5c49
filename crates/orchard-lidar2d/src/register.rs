//! Registration of the scans into one map of both rows, in the frame of the first scan.
//!
//! Two modes ([`RegisterMode`]):
//! - `frame`: the paper's frame-to-frame ICP, each scan against the previous one. Consecutive
//!   10 Hz scans of porous crowns differ mostly by noise, so this drifts.
//! - `map` (default): each scan against a local map, an occupancy-free voxel map of the keyframe
//!   scans already registered (one point a cell, the mean of its hits), within
//!   [`RegisterParams::local_map_radius_m`] of the predicted pose. A scan becomes a keyframe (its
//!   points enter the map) after [`RegisterParams::keyframe_distance_m`] or
//!   [`RegisterParams::keyframe_angle_rad`] of motion since the last one.
//!
//! The prediction (ICP's start) is the previous pose composed with the odometry increment when
//! odometry is given, else with the previous increment (constant velocity). An alignment that
//! fails (too few pairs) or corrects the prediction by more than
//! [`RegisterParams::max_correction_m`] / [`RegisterParams::max_correction_rad`] is rejected: the
//! scan keeps the predicted pose and is counted in [`Registration::failed_frames`].
//!
//! Each scan is first reduced to one point per [`RegisterParams::scan_voxel_m`] cell (the mean
//! of its beams there, [`cell_means`]): beams a metre or two away are millimetres apart, so this
//! cuts ICP's work without losing shape.
//!
//! Our additions to the paper's ICP (each with a config switch; the paper's frame-to-frame ICP
//! stays `frame`; measured effects are in BENCHMARKS.md, "2D LiDAR"):
//! - *Odometry calibration* ([`RegisterParams::odometry_calibration_scans`]): the odometry's
//!   yaw bias per scan and its distance scale are tracked as running means of the registered
//!   increment against the odometry increment, and taken out of the prediction. Wheel odometry
//!   drifts steadily in heading, and ICP keeps part of a biased prediction in every keyframe, so
//!   without this the map bends along a long row. Point-to-line pairs
//!   ([`IcpParams::point_to_line`]) serve the same end: they converge without sliding along the
//!   crowns' outlines.
//! - *Coarse to fine* ([`RegisterParams::max_scan_points`]): ICP first runs on an even
//!   subsample of the scan, then refines on every point.
//! - *Grid queries* ([`icp::GridIndex`], inside [`icp::Target`]): the local map's nearest-point
//!   and nearest-neighbour queries go through a dense grid of map cells, exact and faster than
//!   the kd-tree (which remains the fallback for a map too wide for a grid).
//! - *Static map* ([`RegisterParams::min_keyframes`]): the output map keeps only cells seen by
//!   at least two keyframes, so walking people and the ground hits of a tilt bump (each in one
//!   keyframe's view) do not reach tree detection.
//! - *Outer alignment* ([`RegisterParams::align_outer`], through [`register_split`]): ICP aligns
//!   every return outside the lane (from each side's band inner edge outwards, at any range: the
//!   nearest rows, the rows behind them seen through the gaps, crowns beyond the bands' forward
//!   window), reduced to [`RegisterParams::align_voxel_m`] cells, while the output map still
//!   holds only the two bands. The two bands alone hold only the lane-facing surfaces of the
//!   nearest rows, a weak hold on the heading: a keyframe placed with a small heading error
//!   bends the map that later scans align to, and the error then grows linearly with distance.
//!   The lane itself stays out: people and the ground hits of tilt bumps are there.
//! - *Static alignment map* ([`RegisterParams::align_min_keyframes`]): with the outer
//!   alignment, ICP's local map also keeps only cells seen by at least two keyframes. A tilt
//!   bump's ground hits form a straight line across the scan a few metres ahead that moves with
//!   the robot; in the alignment map such a line would pair with the next bump's line and pull
//!   the scan along the row. Each such line is in one keyframe only, so the two-view filter
//!   removes it.
//!
//! - *Free space* ([`RegisterParams::free_space_margin_m`], `register/free_space.rs`): output-map
//!   cells that more keyframes' beams passed through than hit them are dropped: the trail of a
//!   person walking along the row at the robot's pace, which two keyframes see.
//!
//! The outer alignment costs about twice the ICP time per scan (more points to pair, a larger
//! local map to index) for about half the end drift.

use super::icp::{self, IcpParams};
use super::{wrap_angle, Pose2};
use orchard_core::{Error, Result};
use serde::{Deserialize, Serialize};

mod free_space;
pub mod passes;
mod registrar;
pub(crate) use registrar::{mean_step, Registrar};

/// Registration mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RegisterMode {
    /// Scan to local map (keyframes), with the odometry prior.
    Map,
    /// Frame to frame, as the paper.
    Frame,
}

impl std::str::FromStr for RegisterMode {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "map" => Ok(RegisterMode::Map),
            "frame" => Ok(RegisterMode::Frame),
            _ => Err(Error::param(
                "mode",
                format!("`{s}`: expected map or frame"),
            )),
        }
    }
}

/// Registration parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RegisterParams {
    /// map or frame.
    pub mode: RegisterMode,
    /// Cell size of the map, metres.
    pub voxel_m: f64,
    /// Each scan is reduced to one point per cell of this size before ICP (0: every point), metres.
    pub scan_voxel_m: f64,
    /// Motion after which a scan becomes a keyframe, metres.
    pub keyframe_distance_m: f64,
    /// Rotation after which a scan becomes a keyframe, radians.
    pub keyframe_angle_rad: f64,
    /// Map cells farther than this from the predicted pose are left out of the alignment, metres.
    pub local_map_radius_m: f64,
    /// Largest accepted correction of the prediction, metres.
    pub max_correction_m: f64,
    /// Largest accepted correction of the prediction, radians.
    pub max_correction_rad: f64,
    /// Scans with fewer points keep the predicted pose.
    pub min_points: usize,
    /// Coarse-to-fine ICP (our addition, for speed): the alignment first runs on at most this
    /// many points of the (reduced) scan, an even stride over them, and then refines on every
    /// point from where that converged, which then takes only a few iterations (0: every point
    /// from the start).
    pub max_scan_points: usize,
    /// The output map keeps only cells seen by at least this many keyframes (our addition):
    /// moving people and the ground hits of a tilt bump are in one keyframe's view, trees in
    /// dozens. 1 keeps every cell; a map of fewer keyframes needs only as many views as it has.
    /// (ICP always aligns to every cell.)
    pub min_keyframes: u32,
    /// Online odometry calibration (our addition): the odometry's yaw bias per scan and its
    /// distance scale are tracked as running means over about this many accepted scans
    /// (registered increment against odometry increment) and taken out of the prediction;
    /// 0 turns it off. Wheel odometry drifts in heading steadily, and ICP started from a
    /// steadily biased prediction keeps a little of the bias in every keyframe.
    pub odometry_calibration_scans: usize,
    /// Treat an alignment that stopped at [`IcpParams::max_iterations`] without its increments
    /// falling below the tolerances as failed (the scan keeps the predicted pose). Off, such an
    /// alignment is kept when its correction is plausible; either way it is counted in
    /// [`Registration::unconverged_frames`]. About 2.5 % of the 100 m scene's scans end so, with
    /// a normal residual (the trimmed pair set flips between two near-equal solutions); keeping
    /// the prediction for them raised the end drift (long scene, seeds 42–61: mean 0.147 % →
    /// 0.168 %, worst 0.28 % → 0.46 %), so it is off by default.
    pub reject_unconverged: bool,
    /// ICP aligns every valid return of a scan outside the lane (our addition): the rows behind
    /// the nearest ones and the crowns beyond the band's forward window, not only the two bands
    /// kept for the map (which still hold only the nearest rows). See the module docs for why.
    /// Used by [`register_split`] through [`super::register_log`]; false: ICP aligns the bands.
    pub align_outer: bool,
    /// With [`RegisterParams::align_outer`], the scan points ICP aligns are reduced to one per
    /// cell of this size (0: every point), metres.
    pub align_voxel_m: f64,
    /// With the outer alignment ([`register_split`] with map scans), ICP's local map holds only
    /// cells seen by at least this many keyframes (our addition; 1: every cell): what moves with
    /// the robot (the ground hits of a tilt bump, people) is in one keyframe, and a scan aligned
    /// to it is pulled along the row. [`register`] (one point set, e.g. `--bands off` on an
    /// indoor log) aligns to every cell: there, after a turn, much of what a scan sees is in
    /// one keyframe only, and the filter bent the real exp2.dat log's second loop.
    pub align_min_keyframes: u32,
    /// Free space (our addition, `register/free_space.rs`): an output-map cell that beams of
    /// more keyframes passed through (returning from at least this far beyond it, metres) than
    /// hit it, and at least two, held something that moved (a person walking along the row
    /// leaves a trail the two-view filter keeps); it is dropped. 0 turns it off.
    pub free_space_margin_m: f64,
    /// Deskew each scan by the robot's own motion during its sweep (our addition; by default
    /// decided from the data): a spinning LiDAR takes its beams one after another over the scan interval, so
    /// at 0.5 m/s and 10 Hz its last beam is taken 5 cm from where its first was, and a turn
    /// of a few milliradians during the sweep moves far returns by centimetres. With this on,
    /// beam `i` is taken to be measured at the share of one turn (2π) that its angle lies after
    /// the scan's first beam (in the file's beam order; [`passes::sweep_fractions`]), and is
    /// moved back to the sensor pose at the scan's stamp by that share of the sweep's motion,
    /// read from the registered steps ([`Registrar`]'s `sweep_step`); the first
    /// scans are registered twice, the second time deskewed by the motion the first showed.
    /// Scans taken at one instant (our simulator without `lidar2d.sim.sweep`) get worse with
    /// it. In the config: `false`, `true` or `"auto"` (the default, [`Deskew::Auto`]: decided
    /// from the data, [`passes`]). Measured effects: BENCHMARKS.md, "2D LiDAR, sessions 14
    /// and 15".
    pub deskew: Deskew,
}

/// Whether scans are deskewed ([`RegisterParams::deskew`]); in the config `false`, `true` or
/// `"auto"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Deskew {
    /// Every scan taken as one instant (`false`).
    Off,
    /// Every scan deskewed (`true`).
    On,
    /// Decided from the data (`"auto"`): the first moving scans, registered as recorded, are
    /// searched for the bend a sweep gives ([`SweepEvidence`]); when it is clearly there they
    /// are registered again deskewed, and so is the rest. The default.
    #[default]
    Auto,
}

impl Deskew {
    /// Deskewing is on without asking the data.
    pub fn is_on(self) -> bool {
        self == Deskew::On
    }
}

impl From<bool> for Deskew {
    fn from(on: bool) -> Self {
        if on {
            Deskew::On
        } else {
            Deskew::Off
        }
    }
}

impl std::fmt::Display for Deskew {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Deskew::Off => "false",
            Deskew::On => "true",
            Deskew::Auto => "auto",
        })
    }
}

impl Serialize for Deskew {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        match self {
            Deskew::Off => s.serialize_bool(false),
            Deskew::On => s.serialize_bool(true),
            Deskew::Auto => s.serialize_str("auto"),
        }
    }
}

impl<'de> Deserialize<'de> for Deskew {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Deskew;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("true, false or \"auto\"")
            }
            fn visit_bool<E: serde::de::Error>(self, v: bool) -> std::result::Result<Deskew, E> {
                Ok(v.into())
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> std::result::Result<Deskew, E> {
                match v {
                    "auto" => Ok(Deskew::Auto),
                    "true" => Ok(Deskew::On),
                    "false" => Ok(Deskew::Off),
                    _ => Err(E::custom(format!(
                        "`{v}`: expected true, false or \"auto\""
                    ))),
                }
            }
        }
        d.deserialize_any(V)
    }
}

impl Default for RegisterParams {
    fn default() -> Self {
        RegisterParams {
            mode: RegisterMode::Map,
            voxel_m: 0.05,
            scan_voxel_m: 0.02,
            keyframe_distance_m: 0.5,
            keyframe_angle_rad: 0.05,
            local_map_radius_m: 20.0,
            max_correction_m: 0.5,
            max_correction_rad: 0.2,
            min_points: 30,
            max_scan_points: 400,
            min_keyframes: 2,
            odometry_calibration_scans: 50,
            reject_unconverged: false,
            align_outer: true,
            align_voxel_m: 0.05,
            align_min_keyframes: 2,
            free_space_margin_m: 0.2,
            deskew: Deskew::Auto,
        }
    }
}

impl RegisterParams {
    /// Checks the parameters.
    pub fn check(&self) -> Result<()> {
        super::positive("lidar2d.register.voxel_m", self.voxel_m)?;
        if !(self.scan_voxel_m >= 0.0 && self.scan_voxel_m.is_finite()) {
            return Err(Error::param(
                "lidar2d.register.scan_voxel_m",
                "must be >= 0",
            ));
        }
        super::positive(
            "lidar2d.register.keyframe_distance_m",
            self.keyframe_distance_m,
        )?;
        super::positive(
            "lidar2d.register.keyframe_angle_rad",
            self.keyframe_angle_rad,
        )?;
        super::positive(
            "lidar2d.register.local_map_radius_m",
            self.local_map_radius_m,
        )?;
        super::positive("lidar2d.register.max_correction_m", self.max_correction_m)?;
        super::positive(
            "lidar2d.register.max_correction_rad",
            self.max_correction_rad,
        )?;
        if !(self.align_voxel_m >= 0.0 && self.align_voxel_m.is_finite()) {
            return Err(Error::param(
                "lidar2d.register.align_voxel_m",
                "must be >= 0",
            ));
        }
        if !(self.free_space_margin_m >= 0.0 && self.free_space_margin_m.is_finite()) {
            return Err(Error::param(
                "lidar2d.register.free_space_margin_m",
                "must be >= 0 (0 turns the free-space filter off)",
            ));
        }
        if self.min_points < 3 {
            return Err(Error::param(
                "lidar2d.register.min_points",
                "must be at least 3",
            ));
        }
        Ok(())
    }
}

/// A map cell's integer coordinates.
type Cell = (i64, i64);

/// A hash map keyed by cells, with rustc's Fx hash: the default SipHash showed in the
/// registration's profile, and the maps' contents never depend on the hash (every output is
/// sorted by cell).
pub(crate) type CellMap<V> = rustc_hash::FxHashMap<Cell, V>;
/// A map cell's sums: Σx, Σy (metres), the number of hits, the number of [`VoxelMap::add`]
/// calls (keyframes) that hit it and the last of them.
type CellSum = (f64, f64, u32, u32, u32);

/// A voxel map: one point per occupied cell, the mean of its hits. Each [`VoxelMap::add`] call
/// counts as one view (a keyframe), and every cell knows how many views hit it.
#[derive(Debug, Clone, Default)]
pub struct VoxelMap {
    cell: f64,
    cells: CellMap<CellSum>,
    adds: u32,
}

impl VoxelMap {
    /// An empty map of `cell`-metre cells.
    pub fn new(cell: f64) -> Self {
        VoxelMap {
            cell,
            cells: CellMap::default(),
            adds: 0,
        }
    }

    /// Adds points (map frame), as one view.
    pub fn add(&mut self, pts: impl IntoIterator<Item = [f64; 2]>) {
        self.adds += 1;
        let view = self.adds;
        for p in pts {
            let k = cell_of(p, self.cell);
            let e = self.cells.entry(k).or_insert((0.0, 0.0, 0, 0, 0));
            e.0 += p[0];
            e.1 += p[1];
            e.2 += 1;
            if e.4 != view {
                e.3 += 1;
                e.4 = view;
            }
        }
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.cells.len()
    }

    /// True when no cell is occupied.
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }

    /// Cell points and hit counts, sorted by cell (deterministic), optionally only within
    /// `radius` of `centre`.
    pub fn points(&self, near: Option<([f64; 2], f64)>) -> (Vec<[f64; 2]>, Vec<u32>) {
        self.points_seen(near, 1)
    }

    /// As [`VoxelMap::points`], but only the cells hit by at least `min_views` views.
    pub fn points_seen(
        &self,
        near: Option<([f64; 2], f64)>,
        min_views: u32,
    ) -> (Vec<[f64; 2]>, Vec<u32>) {
        let mut v: Vec<(&Cell, &CellSum)> = self
            .cells
            .iter()
            .filter(|(_, c)| c.3 >= min_views)
            .filter(|(_, c)| match near {
                Some((q, r)) => {
                    let (x, y) = (c.0 / c.2 as f64, c.1 / c.2 as f64);
                    (x - q[0]).powi(2) + (y - q[1]).powi(2) <= r * r
                }
                None => true,
            })
            .collect();
        v.sort_unstable_by_key(|(k, _)| **k);
        let pts = v
            .iter()
            .map(|(_, c)| [c.0 / c.2 as f64, c.1 / c.2 as f64])
            .collect();
        let hits = v.iter().map(|(_, c)| c.2).collect();
        (pts, hits)
    }
}

/// One point per occupied `cell`-metre cell of `points`, the mean of its points, in cell order:
/// the same points, bit for bit, as a [`VoxelMap`] of one view, found by sorting instead of
/// hashing (a scan's couple of thousand beams, every scan).
pub fn cell_means(points: &[[f64; 2]], cell: f64) -> Vec<[f64; 2]> {
    // (cell, input index): sorted, a cell's points stay in input order and are summed so, as the
    // map sums them (an unstable sort on unique keys is as good as a stable one, and faster).
    let keys: Vec<Cell> = points.iter().map(|p| cell_of(*p, cell)).collect();
    let order = match packed_order(&keys) {
        Some(o) => o,
        None => {
            let mut keyed: Vec<(Cell, usize)> = keys.iter().copied().zip(0..).collect();
            keyed.sort_unstable();
            keyed.into_iter().map(|(_, i)| i).collect()
        }
    };
    let mut out = Vec::new();
    let mut i = 0;
    while i < order.len() {
        let k = keys[order[i]];
        let (mut sx, mut sy, mut n) = (0.0, 0.0, 0u32);
        while i < order.len() && keys[order[i]] == k {
            let p = points[order[i]];
            sx += p[0];
            sy += p[1];
            n += 1;
            i += 1;
        }
        out.push([sx / n as f64, sy / n as f64]);
    }
    out
}

/// The cell of `p` in a grid of `cell`-metre cells: `(⌊x / cell⌋, ⌊y / cell⌋)`, the same
/// integers as `f64::floor` and a saturating cast give, without a libm call.
#[inline]
pub(crate) fn cell_of(p: [f64; 2], cell: f64) -> Cell {
    (floor_i64(p[0] / cell), floor_i64(p[1] / cell))
}

/// `x.floor() as i64` (saturating; NaN gives 0), without a libm call.
#[inline]
fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    if (t as f64) > x {
        t.saturating_sub(1)
    } else {
        t
    }
}

/// The input indices ordered by (cell, index), sorted as single `u64`s holding the cell's
/// offsets from the smallest cell and the index, when they fit in 64 bits (a scan's cells
/// always do); `None` otherwise.
fn packed_order(keys: &[Cell]) -> Option<Vec<usize>> {
    let (mut lo, mut hi) = ((i64::MAX, i64::MAX), (i64::MIN, i64::MIN));
    for k in keys {
        lo = (lo.0.min(k.0), lo.1.min(k.1));
        hi = (hi.0.max(k.0), hi.1.max(k.1));
    }
    if keys.is_empty() {
        return Some(Vec::new());
    }
    let bits = |span: u64| 64 - span.leading_zeros();
    let bx = bits(hi.0.checked_sub(lo.0)? as u64);
    let by = bits(hi.1.checked_sub(lo.1)? as u64);
    let bi = bits(keys.len() as u64 - 1);
    if bx + by + bi > 64 {
        return None;
    }
    let mut packed: Vec<u64> = keys
        .iter()
        .enumerate()
        .map(|(i, k)| {
            let (x, y) = ((k.0 - lo.0) as u64, (k.1 - lo.1) as u64);
            // Shifts of 64 are out of range; a field of 0 bits is 0 anyway.
            let hi_part = if by + bi < 64 { x << (by + bi) } else { 0 };
            let mid = if bi < 64 { y << bi } else { 0 };
            hi_part | mid | i as u64
        })
        .collect();
    packed.sort_unstable();
    let mask = if bi == 64 { u64::MAX } else { (1u64 << bi) - 1 };
    Some(packed.into_iter().map(|v| (v & mask) as usize).collect())
}

/// The registered trajectory and map.
#[derive(Debug, Clone)]
pub struct Registration {
    /// One pose per scan (sensor frame → first scan's frame).
    pub poses: Vec<Pose2>,
    /// Map points (cell means), metres, first scan's frame.
    pub map: Vec<[f64; 2]>,
    /// Hits per map point.
    pub hits: Vec<u32>,
    /// Scans whose alignment was rejected (they keep the predicted pose).
    pub failed_frames: Vec<usize>,
    /// Scans whose alignment stopped at the iteration limit without converging (kept when
    /// plausible unless [`RegisterParams::reject_unconverged`]).
    pub unconverged_frames: Vec<usize>,
    /// Scans that became keyframes.
    pub keyframes: usize,
    /// ICP iterations over all scans.
    pub icp_iterations: usize,
    /// Map cells dropped as free space (something moved there; see
    /// [`RegisterParams::free_space_margin_m`]).
    pub moving_cells: usize,
    /// Whether the scans were deskewed, and (`"auto"`) what the data showed.
    pub deskew: DeskewOutcome,
}

/// Whether a registration deskewed its scans ([`RegisterParams::deskew`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DeskewOutcome {
    /// The scans were deskewed.
    pub deskewed: bool,
    /// With `"auto"`: the comparison it was decided by (`None`: fixed by the config).
    pub evidence: Option<SweepEvidence>,
}

/// What `lidar2d.register.deskew = "auto"` measured over the first scans, registered as
/// recorded (see `passes.rs`, `SweepProbe`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepEvidence {
    /// Scans looked at.
    pub scans: usize,
    /// Of them, the scans that moved, whose residuals were used.
    pub moving_scans: usize,
    /// Point pairs with the map used.
    pub pairs: usize,
    /// Of them, the pairs whose point and map point were seen at the two ends of the sweep.
    pub seam_pairs: usize,
    /// Moving scans with such pairs (the ones the share is measured on).
    pub seam_scans: usize,
    /// The share of a sweep's jump at its start found in the residuals: the slope of each
    /// point's residual along the map's normal against the jump a sweep would give it there
    /// (sign turned; the smooth part and rigid moves taken out): about 1 for swept scans, 0
    /// for scans taken at one instant, negative for a sweep against the beam order.
    pub sweep_share: f64,
    /// [`SweepEvidence::sweep_share`] over its standard error.
    pub z: f64,
    /// The scans are taken to be swept and were deskewed.
    pub deskewed: bool,
}

impl DeskewOutcome {
    /// One line for a run's summary and manifest: on or off, and with `"auto"` why.
    pub fn describe(&self) -> String {
        match &self.evidence {
            None => format!(
                "{} (lidar2d.register.deskew)",
                if self.deskewed { "on" } else { "off" }
            ),
            Some(e) => format!(
                "{} (auto: {}; sweep share {:.2}, z {:.1}, from {} pair(s) across the sweep's start in {} of the first {} scan(s), {} moving ones probed)",
                if self.deskewed { "on" } else { "off" },
                if self.deskewed {
                    "the scans are swept"
                } else if e.seam_scans < passes::PROBE_MIN_SCANS {
                    "too little seen twice across the sweep's start to tell: not deskewed"
                } else {
                    "the scans look taken at one instant"
                },
                e.sweep_share,
                e.z,
                e.seam_pairs,
                e.seam_scans,
                e.scans,
                e.moving_scans
            ),
        }
    }
}

/// Registers `scans` (points in each scan's sensor frame, already preprocessed): ICP aligns
/// them and the map holds them. `odometry`, when given, holds one pose per scan in any fixed
/// frame; only its increments are used.
pub fn register(
    scans: &[Vec<[f64; 2]>],
    odometry: Option<&[Pose2]>,
    params: &RegisterParams,
    icp_params: &IcpParams,
) -> Result<Registration> {
    register_split(scans, None, odometry, params, icp_params)
}

/// As [`register`], but ICP aligns `align_scans` (reduced to
/// [`RegisterParams::align_voxel_m`] cells) while the output map holds `map_scans` (one list per
/// scan, the same scans, e.g. only the row bands; reduced to [`RegisterParams::scan_voxel_m`]
/// cells). With `map_scans = None` both are `align_scans` (reduced to `scan_voxel_m`), which is
/// [`register`].
pub fn register_split(
    align_scans: &[Vec<[f64; 2]>],
    map_scans: Option<&[Vec<[f64; 2]>]>,
    odometry: Option<&[Pose2]>,
    params: &RegisterParams,
    icp_params: &IcpParams,
) -> Result<Registration> {
    params.check()?;
    icp_params.check()?;
    check_scan_lists(align_scans, map_scans, odometry)?;
    let mut run = Registrar::new(
        align_scans.len(),
        map_scans.is_some(),
        odometry,
        params,
        icp_params,
    );
    for (k, full) in align_scans.iter().enumerate() {
        run.add_scan(k, full, map_scans.map(|m| &m[k][..]));
    }
    Ok(run.finish())
}

/// An error unless there are scans and the map scans and odometry poses (when given) match
/// them one to one.
fn check_scan_lists(
    scans: &[Vec<[f64; 2]>],
    map_scans: Option<&[Vec<[f64; 2]>]>,
    odometry: Option<&[Pose2]>,
) -> Result<()> {
    if scans.is_empty() {
        return Err(Error::Numeric("registration: no scan".into()));
    }
    if let Some(m) = map_scans {
        if m.len() != scans.len() {
            return Err(Error::Mismatch(format!(
                "registration: {} map scans for {} scans",
                m.len(),
                scans.len()
            )));
        }
    }
    if let Some(o) = odometry {
        if o.len() != scans.len() {
            return Err(Error::Mismatch(format!(
                "registration: {} odometry poses for {} scans",
                o.len(),
                scans.len()
            )));
        }
    }
    Ok(())
}

/// One point per `cell`-metre cell of `pts` (the mean of its points), sorted by cell; every
/// point when `cell` is 0.
fn reduce(pts: &[[f64; 2]], cell: f64) -> Vec<[f64; 2]> {
    if cell > 0.0 {
        cell_means(pts, cell)
    } else {
        pts.to_vec()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn voxel_map_means_and_order() {
        let mut m = VoxelMap::new(0.1);
        m.add([[0.01, 0.01], [0.03, 0.05], [1.0, 1.0]]);
        let (p, h) = m.points(None);
        assert_eq!(p.len(), 2);
        assert_eq!(h, vec![2, 1]);
        assert!((p[0][0] - 0.02).abs() < 1e-12);
        let (p, _) = m.points(Some(([1.0, 1.0], 0.1)));
        assert_eq!(p.len(), 1);
        // Views: a cell hit by two add() calls survives min_views = 2, one hit twice does not.
        m.add([[1.01, 1.01]]);
        let (p, h) = m.points_seen(None, 2);
        assert_eq!(p.len(), 1);
        assert_eq!(h, vec![2]);
        assert!((p[0][0] - 1.005).abs() < 1e-12);
    }

    #[test]
    fn packed_cell_order_is_the_tuple_sort() {
        use rand::{Rng, SeedableRng};
        // The tuple sort with libm's floor, as cell_means ran before the packed keys.
        let reference = |pts: &[[f64; 2]], cell: f64| {
            let mut keyed: Vec<((i64, i64), usize)> = pts
                .iter()
                .enumerate()
                .map(|(i, p)| {
                    (
                        ((p[0] / cell).floor() as i64, (p[1] / cell).floor() as i64),
                        i,
                    )
                })
                .collect();
            keyed.sort_unstable();
            keyed.into_iter().map(|(_, i)| i).collect::<Vec<usize>>()
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for (n, spread) in [
            (1usize, 1.0),
            (2, 0.0),
            (2500, 30.0),
            (700, 4000.0),
            (300, 1e7),
        ] {
            let pts: Vec<[f64; 2]> = (0..n)
                .map(|_| {
                    [
                        rng.gen_range(-spread..=spread),
                        rng.gen_range(-spread..=spread),
                    ]
                })
                .collect();
            for cell in [0.02, 0.05, 1.0] {
                let keys: Vec<Cell> = pts.iter().map(|p| cell_of(*p, cell)).collect();
                let want = reference(&pts, cell);
                let packed = packed_order(&keys);
                if spread < 1e6 {
                    assert_eq!(packed.as_deref(), Some(&want[..]), "n {n}, spread {spread}");
                } else if let Some(p) = packed {
                    assert_eq!(p, want);
                }
            }
        }
        // Cells too far apart for 64 bits: no packed order, and cell_means still works.
        let far = [[-1e15, 0.0], [1e15, 1.0], [0.0, -1e15]];
        let keys: Vec<Cell> = far.iter().map(|p| cell_of(*p, 0.02)).collect();
        assert!(packed_order(&keys).is_none());
        assert_eq!(cell_means(&far, 0.02).len(), 3);
        // The floor without libm, at the awkward values.
        for x in [
            -0.5,
            -1.0,
            0.0,
            -0.0,
            2.999_999_999,
            -1e300,
            1e300,
            f64::NAN,
            f64::INFINITY,
        ] {
            assert_eq!(floor_i64(x), x.floor() as i64, "{x}");
        }
        assert_eq!(
            floor_i64(f64::NEG_INFINITY),
            f64::NEG_INFINITY.floor() as i64
        );
    }

    #[test]
    fn cell_means_equal_a_one_view_voxel_map() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let pts: Vec<[f64; 2]> = (0..3000)
            .map(|_| [rng.gen_range(-3.0..3.0), rng.gen_range(-1.0..1.0)])
            .collect();
        for cell in [0.02, 0.1, 1.0] {
            let mut m = VoxelMap::new(cell);
            m.add(pts.iter().copied());
            // Bit for bit, in the same order.
            assert_eq!(cell_means(&pts, cell), m.points(None).0);
        }
        assert!(cell_means(&[], 0.1).is_empty());
    }

    #[test]
    fn unconverged_alignments_are_counted_and_optionally_rejected() {
        let p = super::super::Lidar2dParams::default();
        let run = super::super::sim::simulate(super::super::sim::Scene::Paper, 3, &p.sim).unwrap();
        let log = super::super::scan::from_raw(run.scans, None, &p.scan).unwrap();
        let scans: Vec<Vec<[f64; 2]>> = log.scans[..40].iter().map(|s| s.points()).collect();
        let odo = &run.odometry[..40];
        // One iteration cannot meet the tolerances from a noisy odometry prediction.
        let icp = IcpParams {
            max_iterations: 1,
            ..IcpParams::default()
        };
        let keep = register(&scans, Some(odo), &RegisterParams::default(), &icp).unwrap();
        assert!(
            keep.unconverged_frames.len() > 20,
            "{:?}",
            keep.unconverged_frames
        );
        assert!(keep.failed_frames.is_empty(), "{:?}", keep.failed_frames);
        let reject = RegisterParams {
            reject_unconverged: true,
            ..RegisterParams::default()
        };
        let r = register(&scans, Some(odo), &reject, &icp).unwrap();
        assert_eq!(r.failed_frames, r.unconverged_frames);
        // A rejected scan keeps the prediction: odometry increment from the previous pose.
        let k = r.failed_frames[0];
        let step = odo[k - 1].between(&odo[k]);
        let want = r.poses[k - 1].compose(&step);
        assert!(
            r.poses[k].distance(&want) < 0.05,
            "{:?} {:?}",
            r.poses[k],
            want
        );
        // With the default limit the paper scene converges almost everywhere.
        let ok = register(
            &scans,
            Some(odo),
            &RegisterParams::default(),
            &IcpParams::default(),
        )
        .unwrap();
        assert!(
            ok.unconverged_frames.len() < 4,
            "{:?}",
            ok.unconverged_frames
        );
    }

    #[test]
    fn odometry_mismatch_and_empty_are_errors() {
        let scans = vec![vec![[1.0, 0.0]; 40]; 3];
        let odo = vec![Pose2::identity(); 2];
        assert!(register(
            &scans,
            Some(&odo),
            &RegisterParams::default(),
            &IcpParams::default()
        )
        .is_err());
        assert!(register(&[], None, &RegisterParams::default(), &IcpParams::default()).is_err());
        // A single frame is fine: one identity pose.
        let r = register(
            &scans[..1],
            None,
            &RegisterParams::default(),
            &IcpParams::default(),
        )
        .unwrap();
        assert_eq!(r.poses.len(), 1);
    }

    #[test]
    fn split_registration_maps_only_the_map_scans() {
        // Two walls of points (ICP's view) and only the left wall for the map.
        let wall = |y: f64| (0..200).map(move |i| [-5.0 + i as f64 * 0.05, y]);
        let post = [[2.0, 0.5], [2.02, 0.5], [4.0, -0.5], [4.02, -0.5]];
        let scan: Vec<[f64; 2]> = wall(2.0).chain(wall(-2.0)).chain(post).collect();
        let left: Vec<[f64; 2]> = wall(2.0).collect();
        let scans = vec![scan; 4];
        let maps = vec![left; 4];
        let p = RegisterParams::default();
        let r = register_split(&scans, Some(&maps), None, &p, &IcpParams::default()).unwrap();
        assert_eq!(r.poses.len(), 4);
        assert!(!r.map.is_empty());
        assert!(
            r.map.iter().all(|q| (q[1] - 2.0).abs() < 0.05),
            "{:?}",
            r.map
        );
        // Without map scans the map holds both walls.
        let all = register_split(&scans, None, None, &p, &IcpParams::default()).unwrap();
        assert!(all.map.iter().any(|q| (q[1] + 2.0).abs() < 0.05));
        assert!(register_split(&scans, Some(&maps[..3]), None, &p, &IcpParams::default()).is_err());
    }
}

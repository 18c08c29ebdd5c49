//! The parameters of the tree finder ([`super::trees`]) and which detector runs.

use orchard_core::{Error, Result};
use orchard_spatial::cluster::dbscan::DbscanParams;
use serde::{Deserialize, Serialize};

/// Which detector runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TreeMethod {
    /// LAPO centres confirmed by DBSCAN (the paper's method).
    #[serde(rename = "lapo-dbscan")]
    LapoDbscan,
    /// Plain DBSCAN on the map (baseline).
    #[serde(rename = "dbscan")]
    Dbscan,
    /// LAPO centres alone, points by nearest centre (baseline).
    #[serde(rename = "lapo")]
    Lapo,
}

impl std::str::FromStr for TreeMethod {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "lapo-dbscan" => Ok(TreeMethod::LapoDbscan),
            "dbscan" => Ok(TreeMethod::Dbscan),
            "lapo" => Ok(TreeMethod::Lapo),
            _ => Err(Error::param(
                "method",
                format!("`{s}`: expected lapo-dbscan, dbscan or lapo"),
            )),
        }
    }
}

impl std::fmt::Display for TreeMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            TreeMethod::LapoDbscan => "lapo-dbscan",
            TreeMethod::Dbscan => "dbscan",
            TreeMethod::Lapo => "lapo",
        })
    }
}

/// Where the crown window (Dyn_rad and the parameters that scale with the crown size) comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum CrownWindow {
    /// Measured per detection window on its points (the crown widths along the row and the
    /// tree spacing; see `trees::window`), the configured values scaled to it.
    #[serde(rename = "data")]
    Data,
    /// The configured values as they are (the paper's: radius 0.42–0.80 m).
    #[serde(rename = "fixed")]
    Fixed,
}

/// Tree detection parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TreeParams {
    /// lapo-dbscan, dbscan or lapo.
    pub method: TreeMethod,
    /// LAPO groups (test points); paper: 4.
    pub groups: usize,
    /// Cluster centres per group; paper: 6.
    pub centres: usize,
    /// LAPO iterations; paper: 10.
    pub iterations: usize,
    /// Centres closer than this are merged (a tree diameter), metres.
    pub merge_distance_m: f64,
    /// DBSCAN radius, metres; paper: 0.58.
    pub eps_m: f64,
    /// DBSCAN minimum points; paper: 3.
    pub min_pts: usize,
    /// Dyn_rad: accepted crown radius, metres; paper: [0.42, 0.80].
    pub dyn_rad_m: [f64; 2],
    /// Dyn_rad is widened by this on both ends for the radius estimation error, metres.
    pub dyn_rad_tolerance_m: f64,
    /// Dyn_pts: accepted points (map cells of `cell_m`) per tree; paper: [3, 333] of its points;
    /// our default lower bound is 15 cells, since a crown fills 30–200 of them.
    pub dyn_pts: [usize; 2],
    /// Most merge/assign/DBSCAN rounds.
    pub max_rounds: usize,
    /// Window length along the path, metres.
    pub window_m: f64,
    /// Window extension on both ends, metres.
    pub window_overlap_m: f64,
    /// Points farther than this from the path (sideways) are ignored, metres.
    pub max_lateral_m: f64,
    /// The map is regridded to cells of this size before detection (one point a cell, the mean
    /// of the map points in it); Dyn_pts counts these cells, metres.
    pub cell_m: f64,
    /// A final cluster too big for Dyn_rad/Dyn_pts is split in two along its long axis (and the
    /// halves again, up to this depth) and the parts re-tested: 0 turns it off.
    pub split_depth: usize,
    /// A cluster is cut where its lane-facing outline recedes by at least this between two
    /// bulges (touching crowns), metres; 0 turns it off (our addition).
    pub valley_depth_m: f64,
    /// ... leaving at least this much cluster along the path on each side, metres.
    pub valley_min_part_m: f64,
    /// Two accepted trees with centres closer than this times the larger radius are joined and
    /// re-tested (our addition; 0 turns it off).
    pub overlap_merge: f64,
    /// Re-cut runs of touching clusters into a chain of crown arcs by dynamic programming
    /// (our addition, see the module docs); false keeps LAPO-DBSCAN's clusters.
    pub arc_chain: bool,
    /// Length along the path of one crown arc in the chain, [shortest, longest], metres.
    pub arc_length_m: [f64; 2],
    /// Cost of one more crown in the chain, m² (against over-splitting a crown).
    pub arc_tree_cost_m2: f64,
    /// Cost of leaving a point out of every crown (clutter), m² per point.
    pub arc_clutter_cost_m2: f64,
    /// A cluster whose outline is thinner than this (median local thickness) is a solid object,
    /// not a porous crown (our addition; 0 turns it off), metres.
    pub solid_thickness_m: f64,
    /// Crown window from the data (default) or fixed as configured (LAPO-DBSCAN only).
    pub crown_window: CrownWindow,
    /// A piece with a stretch this long along the path that fits one straight line is a solid
    /// object with straight edges (a bin), not a crown (our addition; 0 turns it off), metres.
    pub straight_edge_m: f64,
    /// ... within this RMS distance of the line, metres.
    pub straight_rms_m: f64,
}

impl Default for TreeParams {
    fn default() -> Self {
        TreeParams {
            method: TreeMethod::LapoDbscan,
            groups: 4,
            centres: 6,
            iterations: 10,
            merge_distance_m: 1.2,
            eps_m: 0.58,
            min_pts: 3,
            dyn_rad_m: [0.42, 0.80],
            dyn_rad_tolerance_m: 0.1,
            dyn_pts: [15, 333],
            max_rounds: 10,
            window_m: 21.0,
            window_overlap_m: 3.0,
            max_lateral_m: 5.0,
            cell_m: 0.1,
            split_depth: 2,
            valley_depth_m: 0.2,
            valley_min_part_m: 0.6,
            overlap_merge: 1.3,
            arc_chain: true,
            arc_length_m: [0.4, 2.4],
            arc_tree_cost_m2: 0.8,
            arc_clutter_cost_m2: 0.04,
            solid_thickness_m: 0.0,
            crown_window: CrownWindow::Data,
            straight_edge_m: 0.8,
            straight_rms_m: 0.02,
        }
    }
}

impl TreeParams {
    /// Checks the parameters.
    pub fn check(&self) -> Result<()> {
        if self.groups == 0 || self.centres == 0 {
            return Err(Error::param(
                "lidar2d.trees.groups/centres",
                "must be at least 1",
            ));
        }
        super::positive("lidar2d.trees.merge_distance_m", self.merge_distance_m)?;
        DbscanParams {
            eps: self.eps_m,
            min_pts: self.min_pts,
        }
        .check()?;
        super::range("lidar2d.trees.dyn_rad_m", self.dyn_rad_m)?;
        if !(self.dyn_rad_tolerance_m >= 0.0 && self.dyn_rad_tolerance_m.is_finite()) {
            return Err(Error::param(
                "lidar2d.trees.dyn_rad_tolerance_m",
                "must be >= 0",
            ));
        }
        if self.dyn_pts[0] > self.dyn_pts[1] {
            return Err(Error::param("lidar2d.trees.dyn_pts", "must be [low, high]"));
        }
        if self.max_rounds == 0 {
            return Err(Error::param(
                "lidar2d.trees.max_rounds",
                "must be at least 1",
            ));
        }
        super::positive("lidar2d.trees.window_m", self.window_m)?;
        super::positive("lidar2d.trees.max_lateral_m", self.max_lateral_m)?;
        super::positive("lidar2d.trees.cell_m", self.cell_m)?;
        if self.window_overlap_m.is_nan() || self.window_overlap_m < 0.0 {
            return Err(Error::param(
                "lidar2d.trees.window_overlap_m",
                "must be >= 0",
            ));
        }
        Ok(())
    }
}

//! The objects the tree finder rejected, with why (`objects.csv`), and the straight-edge test
//! that tells a fruit bin (or the trail a walking person leaves in the map) from a crown.
//!
//! Every piece that fails a test is an object; what it looks like is guessed from its size and
//! shape: a *post* (at most 0.25 m along the path), a *person* (at most 0.6 m, not straight), a
//! *bin* (a straight edge, at most 2 m), a *trail* (a straight edge longer than that: something
//! that moved along the row while the robot passed), or *clutter*.

use super::{PathFrame, Side};

/// Why a piece is not a tree.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reject {
    /// Fewer map cells than Dyn_pts.
    FewPoints,
    /// More map cells than Dyn_pts.
    ManyPoints,
    /// No circle fits (collinear or degenerate points).
    NoCircle,
    /// Fitted radius below Dyn_rad.
    Small,
    /// Fitted radius above Dyn_rad.
    Large,
    /// The circle's centre lies away from its points (a nearly straight piece).
    FitOff,
    /// The circle's centre lies in front of the surface the lane sees.
    InFront,
    /// The outline is thinner than a porous crown's ([`super::TreeParams::solid_thickness_m`]).
    Thin,
    /// A straight edge ([`super::TreeParams::straight_edge_m`]).
    Straight,
    /// A second tree overlapping a larger one, dropped in the overlap merge.
    Overlap,
}

impl Reject {
    /// The reason as written in `objects.csv`.
    pub fn as_str(&self) -> &'static str {
        match self {
            Reject::FewPoints => "too few points",
            Reject::ManyPoints => "too many points",
            Reject::NoCircle => "no circle fits",
            Reject::Small => "radius below the crown window",
            Reject::Large => "radius above the crown window",
            Reject::FitOff => "circle away from its points",
            Reject::InFront => "centre in front of its surface",
            Reject::Thin => "solid outline",
            Reject::Straight => "straight edge",
            Reject::Overlap => "overlaps a larger tree",
        }
    }
}

/// One rejected object (first scan's frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RejectedObject {
    /// 1-based id, in order along the path per side (left first).
    pub id: usize,
    /// Side of the path.
    pub side: Side,
    /// Mean of its points, metres.
    pub x: f64,
    /// Mean of its points, metres.
    pub y: f64,
    /// Length along the path, metres.
    pub extent_m: f64,
    /// Fitted circle radius, metres (0 when none fits).
    pub radius_m: f64,
    /// Map cells.
    pub points: usize,
    /// What it looks like: post, person, bin, trail or clutter (see the module docs).
    pub looks_like: &'static str,
    /// Why it is not a tree.
    pub reason: Reject,
}

/// Length of the piece along the path, metres.
pub(super) fn extent_m(cpts: &[[f64; 2]], frame: &PathFrame) -> f64 {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in cpts {
        let s = frame.project(*p).0;
        lo = lo.min(s);
        hi = hi.max(s);
    }
    (hi - lo).max(0.0)
}

/// What a rejected piece looks like, from its length along the path and whether it is straight.
pub(super) fn looks_like(extent_m: f64, straight: bool) -> &'static str {
    match (straight, extent_m) {
        (true, e) if e <= 2.0 => "bin",
        (true, _) => "trail",
        (false, e) if e <= 0.25 => "post",
        (false, e) if e <= 0.6 => "person",
        _ => "clutter",
    }
}

/// Whether the piece holds a straight edge: a stretch of its points, in order along the path,
/// at least `len_m` long that fits one line with an RMS distance below `rms_m`. A crown's front
/// bends away from any line within a few decimetres (a 0.75 m crown by 3 cm over 0.8 m); a bin's
/// face does not. `len_m <= 0` turns it off.
pub(super) fn straight_edge(cpts: &[[f64; 2]], frame: &PathFrame, len_m: f64, rms_m: f64) -> bool {
    if len_m <= 0.0 || cpts.len() < 4 {
        return false;
    }
    let mut sl: Vec<[f64; 2]> = cpts
        .iter()
        .map(|p| {
            let (s, l) = frame.project(*p);
            [s, l.abs()]
        })
        .collect();
    sl.sort_by(|a, b| a[0].total_cmp(&b[0]));
    let n = sl.len();
    // Prefix sums of x, y, xx, xy, yy for line fits of any stretch.
    let mut pre = vec![[0.0f64; 5]; n + 1];
    for (i, p) in sl.iter().enumerate() {
        let (x, y) = (p[0] - sl[0][0], p[1]);
        let q = pre[i];
        pre[i + 1] = [q[0] + x, q[1] + y, q[2] + x * x, q[3] + x * y, q[4] + y * y];
    }
    let rms = |a: usize, b: usize| {
        let k = (b - a) as f64;
        let m: Vec<f64> = (0..5).map(|c| (pre[b][c] - pre[a][c]) / k).collect();
        let (sxx, sxy, syy) = (m[2] - m[0] * m[0], m[3] - m[0] * m[1], m[4] - m[1] * m[1]);
        let lmin = 0.5 * (sxx + syy) - (0.25 * (sxx - syy).powi(2) + sxy * sxy).sqrt();
        lmin.max(0.0).sqrt()
    };
    let mut j = 0;
    for i in 0..n {
        j = j.max(i + 3);
        while j < n && sl[j][0] - sl[i][0] < len_m {
            j += 1;
        }
        if j >= n {
            return false;
        }
        if rms(i, j + 1) < rms_m {
            return true;
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Pose2;

    #[test]
    fn a_face_is_straight_and_an_arc_is_not() {
        let path: Vec<Pose2> = (0..50)
            .map(|i| Pose2::new(i as f64 * 0.3, 0.0, 0.0))
            .collect();
        let frame = PathFrame::new(&path, 0.0);
        let face: Vec<[f64; 2]> = (0..13)
            .map(|i| [3.0 + i as f64 * 0.1, 2.0 + 0.005 * (i % 3) as f64])
            .collect();
        assert!(straight_edge(&face, &frame, 0.8, 0.02));
        let r = 0.75;
        let arc: Vec<[f64; 2]> = (0..30)
            .map(|i| {
                let th = std::f64::consts::PI * (1.0 + i as f64 / 30.0);
                [5.0 + r * th.cos(), 2.0 + r + r * th.sin()]
            })
            .collect();
        assert!(!straight_edge(&arc, &frame, 0.8, 0.02));
        assert_eq!(looks_like(1.2, true), "bin");
        assert_eq!(looks_like(0.1, false), "post");
    }
}

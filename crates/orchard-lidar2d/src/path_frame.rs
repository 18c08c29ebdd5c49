//! Arc length along the robot's path and signed lateral offset of map points: the frame in
//! which the tree finder ([`super::trees`]) and the arc chain ([`super::arc_chain`]) work.

use super::Pose2;
use orchard_spatial::index::KdIndex;

/// Arc length and signed lateral offset (left positive) of points relative to a path.
pub(super) struct PathFrame {
    pos: Vec<[f64; 2]>,
    heading: Vec<f64>,
    s: Vec<f64>,
    index: KdIndex<2>,
}

impl PathFrame {
    /// The frame of `path`, with the direction of motion as heading at every position
    /// ([`super::direction::motion_headings`]); a path of one position gets `fallback`.
    pub(super) fn new(path: &[Pose2], fallback: f64) -> Self {
        let (mut pos, mut s, _) = super::direction::thin_path(path);
        if pos.is_empty() {
            pos.push([0.0, 0.0]);
            s.push(0.0);
        }
        let heading = super::direction::motion_headings(&pos, &s, fallback);
        let index = KdIndex::new(&pos);
        PathFrame {
            pos,
            heading,
            s,
            index,
        }
    }

    /// (arc length, lateral offset), metres.
    pub(super) fn project(&self, p: [f64; 2]) -> (f64, f64) {
        let (k, _) = self.index.nearest(&p).unwrap_or((0, 0.0));
        let (sn, cs) = self.heading[k].sin_cos();
        let (dx, dy) = (p[0] - self.pos[k][0], p[1] - self.pos[k][1]);
        (self.s[k] + cs * dx + sn * dy, cs * dy - sn * dx)
    }
}

/// The centroid of `pts` (the origin for an empty set).
pub(super) fn mean(pts: &[[f64; 2]]) -> [f64; 2] {
    let n = pts.len().max(1) as f64;
    [
        pts.iter().map(|p| p[0]).sum::<f64>() / n,
        pts.iter().map(|p| p[1]).sum::<f64>() / n,
    ]
}

/// Σdx², Σdx·dy, Σdy² of points about their mean (m²): the spread a principal line is found from.
pub(super) fn centred_moments(pts: &[[f64; 2]]) -> [f64; 3] {
    let m = mean(pts);
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in pts {
        let (dx, dy) = (p[0] - m[0], p[1] - m[1]);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    [sxx, sxy, syy]
}

/// Direction (radians, modulo π) of the principal axis of `pts`: the line through their mean
/// along which they spread most.
pub(super) fn principal_angle(pts: &[[f64; 2]]) -> f64 {
    let [sxx, sxy, syy] = centred_moments(pts);
    0.5 * (2.0 * sxy).atan2(sxx - syy)
}

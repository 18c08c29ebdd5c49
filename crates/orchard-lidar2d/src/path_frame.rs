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

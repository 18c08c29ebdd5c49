//! The direction of the rows and of travel, from the data, never from the axes of a scan.
//!
//! - **Row axis in the sensor frame** ([`row_axis`]): tree rows are parallel lines, so the points
//!   of a scan projected across the right direction pile up in a few narrow peaks. The axis is
//!   the angle (in [0, π), radians from the sensor's x axis) whose lateral histogram (0.1 m bins)
//!   has the largest sum of squared counts, searched in 1° steps and refined to 0.05°, over the
//!   points of up to [`AXIS_SCANS`] scans spread over the run. It has no sign: a row looks the
//!   same driven either way.
//! - **Travel** ([`Travel::from_path`]): the registered trajectory gives the sign and the
//!   direction: the principal direction of the positions over the first [`ALLEY_M`] metres driven,
//!   oriented by the net displacement, and per position the direction of motion over ±0.5 m of
//!   path ([`motion_headings`]). Standing still adds no positions, so a pause changes nothing.
//!   Below [`MIN_TRAVEL_M`] driven the path gives no direction and the caller falls back on the
//!   map's dominant line ([`row_axis_of_points`]), oriented towards the sensor's x axis.
//! - **Sensor yaw against travel** ([`Travel::sensor_yaw_rad`]): the median of (direction of
//!   motion − pose yaw), i.e. where the scans' x axis points relative to the direction of travel
//!   (0 for an x-forward sensor, −π/2 for one whose x looks to the right).

use super::principal::principal_angle;
use super::{wrap_angle, Pose2};
use std::f64::consts::PI;

/// At most this many scans (spread evenly over the run) vote for the row axis.
pub const AXIS_SCANS: usize = 25;
/// Shortest run (metres driven) whose path gives a travel direction.
pub const MIN_TRAVEL_M: f64 = 2.0;
/// The overall travel direction is fitted to the first this many metres driven (one alley).
pub const ALLEY_M: f64 = 20.0;
/// Points farther than this from the sensor do not vote for the row axis, metres.
const AXIS_RANGE_M: f64 = 15.0;
/// Lateral histogram bin of the axis search, metres.
const AXIS_BIN_M: f64 = 0.1;
/// Half window (arc length) of the per-position direction of motion, metres.
const MOTION_HALF_WINDOW_M: f64 = 0.5;

/// Angles whose lateral histograms one pass over the points fills.
const ANGLES_PER_PASS: usize = 4;

/// Sum of squared counts of the lateral offsets across each direction of `thetas` (radians),
/// into `out` (same length). The histograms of [`ANGLES_PER_PASS`] directions are filled in one
/// pass over the points (each point read once for all of them); each sum is that of its own
/// histogram, bin by bin, so the values do not depend on how the directions are grouped.
fn peakiness(points: &[[f64; 2]], thetas: &[f64], out: &mut [f64], hist: &mut Vec<u32>) {
    let nb = (2.0 * AXIS_RANGE_M / AXIS_BIN_M).ceil() as usize + 1;
    for (ths, vals) in thetas
        .chunks(ANGLES_PER_PASS)
        .zip(out.chunks_mut(ANGLES_PER_PASS))
    {
        let mut sc = [(0.0, 1.0); ANGLES_PER_PASS];
        for (t, th) in sc.iter_mut().zip(ths) {
            *t = th.sin_cos();
        }
        hist.clear();
        hist.resize(nb * ANGLES_PER_PASS, 0);
        for p in points {
            for (j, &(s, c)) in sc.iter().enumerate() {
                let lat = -s * p[0] + c * p[1];
                let k = ((lat + AXIS_RANGE_M) / AXIS_BIN_M) as usize;
                if k < nb {
                    hist[j * nb + k] += 1;
                }
            }
        }
        for (j, v) in vals.iter_mut().enumerate() {
            *v = hist[j * nb..(j + 1) * nb]
                .iter()
                .map(|&n| (n as f64) * (n as f64))
                .sum();
        }
    }
}

/// The dominant direction of parallel lines in `points` (metres, one frame), radians in [0, π),
/// or `None` with fewer than 10 points within 15 m.
pub fn row_axis_of_points(points: &[[f64; 2]]) -> Option<f64> {
    let near: Vec<[f64; 2]> = points
        .iter()
        .filter(|p| p[0].hypot(p[1]) <= AXIS_RANGE_M)
        .copied()
        .collect();
    if near.len() < 10 {
        return None;
    }
    let mut hist = Vec::new();
    let mut best = (f64::NEG_INFINITY, 0.0);
    let coarse: Vec<f64> = (0..180).map(|k| (k as f64).to_radians()).collect();
    let mut vals = vec![0.0; coarse.len()];
    peakiness(&near, &coarse, &mut vals, &mut hist);
    for (&th, &v) in coarse.iter().zip(&vals) {
        if v > best.0 {
            best = (v, th);
        }
    }
    let centre = best.1;
    let fine: Vec<f64> = (-20..=20)
        .map(|k| centre + (k as f64 * 0.05).to_radians())
        .collect();
    let mut vals = vec![0.0; fine.len()];
    peakiness(&near, &fine, &mut vals, &mut hist);
    for (&th, &v) in fine.iter().zip(&vals) {
        if v > best.0 {
            best = (v, th);
        }
    }
    Some(best.1.rem_euclid(PI))
}

/// Every how many scans one votes for the row axis in a run of `n` scans (scans 0, step,
/// 2·step, … vote: at most [`AXIS_SCANS`] of them).
pub fn axis_scan_step(n: usize) -> usize {
    n.div_ceil(AXIS_SCANS).max(1)
}

/// The row axis in the sensor frame (radians in [0, π)) from scans' points (each in its own
/// sensor frame), or `None` when there are too few points.
pub fn row_axis(scans: &[Vec<[f64; 2]>]) -> Option<f64> {
    if scans.is_empty() {
        return None;
    }
    let step = axis_scan_step(scans.len());
    let pts: Vec<[f64; 2]> = scans.iter().step_by(step).flatten().copied().collect();
    row_axis_of_points(&pts)
}

/// Positions of a path with consecutive positions at least 0.1 m apart (standing still adds
/// none), and their arc lengths, metres.
pub fn thin_path(path: &[Pose2]) -> (Vec<[f64; 2]>, Vec<f64>, Vec<usize>) {
    let mut pos: Vec<[f64; 2]> = Vec::new();
    let mut s = Vec::new();
    let mut idx = Vec::new();
    let mut acc = 0.0;
    for (i, p) in path.iter().enumerate() {
        if let Some(last) = pos.last() {
            let d = (p.x - last[0]).hypot(p.y - last[1]);
            if d < 0.1 {
                continue;
            }
            acc += d;
        }
        pos.push([p.x, p.y]);
        s.push(acc);
        idx.push(i);
    }
    (pos, s, idx)
}

/// Direction of motion at each position of a thinned path (radians): the direction from the
/// position 0.5 m of path behind to the one 0.5 m ahead (one-sided at the ends). A path of one
/// position gets `fallback`.
pub fn motion_headings(pos: &[[f64; 2]], s: &[f64], fallback: f64) -> Vec<f64> {
    let n = pos.len();
    if n < 2 {
        return vec![fallback; n];
    }
    let (mut lo, mut hi) = (0usize, 0usize);
    (0..n)
        .map(|k| {
            while s[k] - s[lo] > MOTION_HALF_WINDOW_M {
                lo += 1;
            }
            while hi + 1 < n && s[hi + 1] - s[k] <= MOTION_HALF_WINDOW_M {
                hi += 1;
            }
            let (a, b) = if hi > lo {
                (lo, hi)
            } else if k + 1 < n {
                (k, k + 1)
            } else {
                (k - 1, k)
            };
            (pos[b][1] - pos[a][1]).atan2(pos[b][0] - pos[a][0])
        })
        .collect()
}

/// The direction of travel of a registered run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Travel {
    /// Overall direction of travel (the first alley), radians, first scan's frame.
    pub heading_rad: f64,
    /// Distance driven (positions 0.1 m apart), metres.
    pub distance_m: f64,
    /// Where the scans' x axis points relative to the direction of travel (median of pose yaw
    /// − direction of motion), radians; `None` when the path gives no direction.
    pub sensor_yaw_rad: Option<f64>,
    /// True when the heading came from the path; false when the run was too short
    /// ([`MIN_TRAVEL_M`]) and `fallback` was used.
    pub from_path: bool,
}

impl Travel {
    /// Travel of `path`; below [`MIN_TRAVEL_M`] driven, `fallback` (radians) is the heading.
    pub fn from_path(path: &[Pose2], fallback: f64) -> Travel {
        let (pos, s, idx) = thin_path(path);
        let distance_m = s.last().copied().unwrap_or(0.0);
        if distance_m < MIN_TRAVEL_M {
            return Travel {
                heading_rad: wrap_angle(fallback),
                distance_m,
                sensor_yaw_rad: None,
                from_path: false,
            };
        }
        let alley: Vec<[f64; 2]> = pos
            .iter()
            .zip(&s)
            .filter(|(_, &si)| si <= ALLEY_M)
            .map(|(p, _)| *p)
            .collect();
        let theta = principal_angle(&alley);
        let last = alley[alley.len() - 1];
        let net = [last[0] - alley[0][0], last[1] - alley[0][1]];
        let along = net[0] * theta.cos() + net[1] * theta.sin();
        let heading_rad = wrap_angle(if along < 0.0 { theta + PI } else { theta });
        let heads = motion_headings(&pos, &s, heading_rad);
        let mut off: Vec<f64> = heads
            .iter()
            .zip(&idx)
            .map(|(h, &i)| wrap_angle(path[i].yaw - h))
            .collect();
        // A median on the circle: unwrap around the first value.
        let r = off[0];
        for o in off.iter_mut() {
            *o = r + wrap_angle(*o - r);
        }
        off.sort_by(|a, b| a.total_cmp(b));
        let med = wrap_angle(off[off.len() / 2]);
        Travel {
            heading_rad,
            distance_m,
            sensor_yaw_rad: Some(med),
            from_path: true,
        }
    }

    /// The row frame: origin at the first pose, x along the direction of travel, y to its left
    /// (as a transform from row coordinates into the first scan's frame).
    pub fn row_frame(&self, path: &[Pose2]) -> Pose2 {
        let o = path.first().copied().unwrap_or_default();
        Pose2::new(o.x, o.y, self.heading_rad)
    }
}

/// One line saying what was inferred about the direction of travel, for users.
pub fn describe(t: &Travel) -> String {
    if !t.from_path {
        return format!(
            "direction of travel: {:.1}° in the first scan's frame, assumed (the run drove only {:.2} m)",
            t.heading_rad.to_degrees(),
            t.distance_m
        );
    }
    format!(
        "direction of travel (inferred from the registered path, {:.1} m): {:.1}° in the first scan's frame; the scans' x axis points {:+.1}° from it",
        t.distance_m,
        t.heading_rad.to_degrees(),
        t.sensor_yaw_rad.unwrap_or(0.0).to_degrees()
    )
}

/// The frame outputs are written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputFrame {
    /// The frame of the first scan (after the sensor convention options).
    FirstScan,
    /// x along the direction of travel (the first alley), y to its left, origin at the start.
    Row,
}

impl std::str::FromStr for OutputFrame {
    type Err = orchard_core::Error;
    fn from_str(s: &str) -> orchard_core::Result<Self> {
        match s {
            "first-scan" => Ok(OutputFrame::FirstScan),
            "row" => Ok(OutputFrame::Row),
            _ => Err(orchard_core::Error::param(
                "frame",
                format!("`{s}`: expected first-scan or row"),
            )),
        }
    }
}

/// Of the two directions of an axis (radians), the one closer to `towards`.
pub fn orient(axis: f64, towards: f64) -> f64 {
    if wrap_angle(axis - towards).abs() <= PI / 2.0 {
        wrap_angle(axis)
    } else {
        wrap_angle(axis + PI)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        wrap_angle(a - b).abs() < tol
    }

    #[test]
    fn straight_trajectory_any_sensor_yaw() {
        for &(dir, yaw_off) in &[(0.0, 0.0), (1.0, -PI / 2.0), (-2.5, 0.7), (PI, PI)] {
            let path: Vec<Pose2> = (0..200)
                .map(|i| {
                    let d = i as f64 * 0.05;
                    let wob = 0.03 * (i as f64 * 0.2).sin();
                    Pose2::new(d * f64::cos(dir), d * f64::sin(dir), dir + yaw_off + wob)
                })
                .collect();
            let t = Travel::from_path(&path, 0.0);
            assert!(t.from_path && (t.distance_m - 9.9).abs() < 0.1, "{t:?}");
            assert!(close(t.heading_rad, dir, 1e-6), "{t:?} vs {dir}");
            assert!(close(t.sensor_yaw_rad.unwrap(), yaw_off, 0.02), "{t:?}");
        }
    }

    #[test]
    fn curved_trajectory_follows_the_motion() {
        // A quarter circle of radius 10 m, starting along +y, sensor x pointing right.
        let path: Vec<Pose2> = (0..400)
            .map(|i| {
                let a = i as f64 / 399.0 * PI / 2.0;
                let head = PI / 2.0 + a;
                Pose2::new(10.0 * (a.cos() - 1.0), 10.0 * a.sin(), head - PI / 2.0)
            })
            .collect();
        let (pos, s, idx) = thin_path(&path);
        let heads = motion_headings(&pos, &s, 0.0);
        for (h, &i) in heads.iter().zip(&idx) {
            let expect = path[i].yaw + PI / 2.0;
            assert!(close(*h, expect, 0.03), "{h} vs {expect}");
        }
        let t = Travel::from_path(&path, 0.0);
        // The first 20 m of a 15.7 m arc: the chord direction, between +y and −x.
        assert!(t.heading_rad > PI / 2.0 && t.heading_rad < PI, "{t:?}");
        assert!(close(t.sensor_yaw_rad.unwrap(), -PI / 2.0, 0.03), "{t:?}");
    }

    #[test]
    fn stop_and_go_and_short_runs() {
        // Drive 3 m along −x, stand still for 5 s (50 scans, with jitter), drive 3 m more.
        let mut path = Vec::new();
        for i in 0..60 {
            path.push(Pose2::new(-0.05 * i as f64, 0.0, PI));
        }
        for i in 0..50 {
            let j = 0.002 * ((i * 7 % 5) as f64 - 2.0);
            path.push(Pose2::new(-2.95 + j, j, PI + j));
        }
        for i in 1..=60 {
            path.push(Pose2::new(-2.95 - 0.05 * i as f64, 0.0, PI));
        }
        let t = Travel::from_path(&path, 0.0);
        assert!(t.from_path && close(t.heading_rad, PI, 1e-6), "{t:?}");
        assert!((t.distance_m - 5.9).abs() < 0.15, "{t:?}");
        assert!(close(t.sensor_yaw_rad.unwrap(), 0.0, 1e-6));
        let (pos, _, _) = thin_path(&path);
        assert!(pos.len() < 65, "the pause added positions: {}", pos.len());
        // Too short: the fallback is used and flagged.
        let t = Travel::from_path(&path[..30], 1.2);
        assert!(!t.from_path && close(t.heading_rad, 1.2, 1e-12));
        assert!(Travel::from_path(&[], 0.3).heading_rad == 0.3);
    }

    #[test]
    fn row_axis_of_parallel_rows_at_any_angle() {
        for &deg in &[0.0f64, 37.0, 90.0, 135.0, 179.0] {
            let th = deg.to_radians();
            let (s, c) = th.sin_cos();
            let mut pts = Vec::new();
            // Crowns every 3 m in rows 4 m apart (a lattice: the across-row columns also line
            // up), seen from the lane as arcs.
            for row in [-6.0, -2.0, 2.0, 6.0] {
                for k in -4..=4 {
                    for j in 0..12 {
                        let a = j as f64 / 11.0 * PI - PI / 2.0;
                        let side = if row > 0.0 { -1.0 } else { 1.0 };
                        let u = k as f64 * 3.0 + 0.5 * a.sin();
                        let v = row + side * 0.5 * a.cos();
                        pts.push([c * u - s * v, s * u + c * v]);
                    }
                }
            }
            let axis = row_axis_of_points(&pts).unwrap();
            let d = (axis - th.rem_euclid(PI)).abs();
            assert!(d.min(PI - d) < 0.01, "{deg}°: {}", axis.to_degrees());
        }
        assert!(row_axis_of_points(&[[1.0, 1.0]]).is_none());
        assert!(close(orient(0.1, PI), 0.1 + PI, 1e-12) && close(orient(0.1, 0.0), 0.1, 1e-12));
    }
}

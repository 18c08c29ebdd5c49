//! The alleys of a run: the stretches of the registered path that drive along the rows, apart
//! from the turns at the headlands between them.
//!
//! Each position of the thinned path ([`super::direction::thin_path`]) is classed by its
//! direction of motion ([`super::direction::motion_headings`]) against the rows' axis (the
//! direction of travel in the first alley): *up* within [`ALONG_TOLERANCE_RAD`] of it, *down*
//! within it of the reverse, and *turning* otherwise. Runs of one class shorter than
//! [`MIN_ALLEY_M`] are turns too. Consecutive runs of one direction whose median lateral offset
//! (across the axis) differs by less than [`SAME_ALLEY_M`] are one alley (a swerve, or a stop
//! and a turn on the spot, does not start a new one); otherwise a run starts a new alley. A
//! straight run is one alley; a path that gives no alley (too short, or all turns) is one alley
//! as a whole.

use super::direction::{motion_headings, thin_path};
use super::{wrap_angle, Pose2};
use std::f64::consts::PI;

/// A position moves along the rows when its direction of motion lies within this of the
/// rows' axis (either way), radians (30°).
pub const ALONG_TOLERANCE_RAD: f64 = PI / 6.0;
/// Shortest stretch along the rows that counts as (part of) an alley, metres.
pub const MIN_ALLEY_M: f64 = 4.0;
/// Runs of one direction closer than this across the rows are one alley, metres.
pub const SAME_ALLEY_M: f64 = 1.0;

/// One alley: the poses that drive it and its direction of travel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Alley {
    /// First pose (index into the path).
    pub first: usize,
    /// Last pose (inclusive).
    pub last: usize,
    /// Direction of travel, radians (the rows' axis or its reverse), first scan's frame.
    pub heading_rad: f64,
}

/// A run of positions of one class: (class: +1 up, −1 down, 0 turning; first and last thinned
/// position; arc length at its ends).
type Run = (i8, usize, usize);

/// Splits `path` into its alleys along `axis_rad` (radians, the direction of travel of the
/// first alley). Always at least one alley.
pub fn split(path: &[Pose2], axis_rad: f64) -> Vec<Alley> {
    let whole = vec![Alley {
        first: 0,
        last: path.len().saturating_sub(1),
        heading_rad: wrap_angle(axis_rad),
    }];
    let (pos, s, idx) = thin_path(path);
    if pos.len() < 2 {
        return whole;
    }
    let heads = motion_headings(&pos, &s, axis_rad);
    let class = |h: f64| -> i8 {
        let d = wrap_angle(h - axis_rad).abs();
        if d <= ALONG_TOLERANCE_RAD {
            1
        } else if PI - d <= ALONG_TOLERANCE_RAD {
            -1
        } else {
            0
        }
    };
    let mut runs: Vec<Run> = Vec::new();
    for (k, h) in heads.iter().enumerate() {
        let c = class(*h);
        match runs.last_mut() {
            Some(r) if r.0 == c => r.2 = k,
            _ => runs.push((c, k, k)),
        }
    }
    let (sa, ca) = axis_rad.sin_cos();
    let lateral = |k: usize| -sa * pos[k][0] + ca * pos[k][1];
    // Long enough runs along the rows, with their median lateral offset.
    let mut along: Vec<(i8, usize, usize, f64)> = runs
        .iter()
        .filter(|r| r.0 != 0 && s[r.2] - s[r.1] >= MIN_ALLEY_M)
        .map(|&(c, a, b)| {
            let mut lat: Vec<f64> = (a..=b).map(lateral).collect();
            lat.sort_by(|x, y| x.total_cmp(y));
            (c, a, b, lat[lat.len() / 2])
        })
        .collect();
    if along.len() < 2 {
        return whole;
    }
    // Join consecutive runs of one direction at one lateral offset.
    let mut joined: Vec<(i8, usize, usize, f64)> = Vec::new();
    for r in along.drain(..) {
        match joined.last_mut() {
            Some(j) if j.0 == r.0 && (j.3 - r.3).abs() < SAME_ALLEY_M => j.2 = r.2,
            _ => joined.push(r),
        }
    }
    if joined.len() < 2 {
        return whole;
    }
    // The poses after the last thinned position (standing still at the end) belong to it.
    let last_thinned = pos.len() - 1;
    joined
        .iter()
        .map(|&(c, a, b, _)| Alley {
            first: idx[a],
            last: if b == last_thinned {
                path.len() - 1
            } else {
                idx[b]
            },
            heading_rad: wrap_angle(if c > 0 { axis_rad } else { axis_rad + PI }),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Up x = 0 from y = 0 to 20, a half circle of radius 2 turning right, down x = 4.
    fn serpentine() -> Vec<Pose2> {
        let mut p = Vec::new();
        for i in 0..=200 {
            p.push(Pose2::new(0.0, i as f64 * 0.1, PI / 2.0));
        }
        for i in 1..60 {
            let phi = i as f64 / 60.0 * PI;
            p.push(Pose2::new(
                2.0 - 2.0 * phi.cos(),
                20.0 + 2.0 * phi.sin(),
                PI / 2.0 - phi,
            ));
        }
        for i in 0..=200 {
            p.push(Pose2::new(4.0, 20.0 - i as f64 * 0.1, -PI / 2.0));
        }
        p
    }

    #[test]
    fn a_serpentine_has_two_alleys_a_straight_run_one() {
        let path = serpentine();
        let a = split(&path, PI / 2.0);
        assert_eq!(a.len(), 2, "{a:?}");
        assert!(
            a[0].first == 0 && a[0].last > 190 && a[0].last < 215,
            "{a:?}"
        );
        assert!(a[1].first > 245 && a[1].last == path.len() - 1, "{a:?}");
        assert!((wrap_angle(a[1].heading_rad + PI / 2.0)).abs() < 1e-9);
        let straight = split(&path[..200], PI / 2.0);
        assert_eq!(straight.len(), 1);
        assert_eq!((straight[0].first, straight[0].last), (0, 199));
        // A short hop back is a turn, not an alley.
        let mut hop = path[..200].to_vec();
        hop.extend((0..20).map(|i| Pose2::new(0.5, 19.9 - 0.1 * i as f64, -PI / 2.0)));
        assert_eq!(split(&hop, PI / 2.0).len(), 1);
        assert_eq!(split(&[], 0.0).len(), 1);
    }
}

//! Deskewing: a spinning 2D LiDAR takes its beams one after another over a sweep (beam `i` at
//! `stamp + i·time_increment`), while the robot moves. Each beam is moved from the sensor frame
//! at its own time into the sensor frame at the scan's stamp, with the odometry interpolated at
//! both times (linear in time, yaw the short way round): `p' = T(stamp)⁻¹ · T(t_i) · p`.
//! A scan whose sweep lies outside the odometry's time span is left as recorded.

use super::read::poses_at;
use crate::scan::Scan;
use crate::{wrap_angle, Pose2};

/// Deskews `scan` (its valid beams; `beam_dt_s[i]`: beam `i`'s time after `stamp_ns`, seconds)
/// with `odometry` (samples sorted by time, nanoseconds, in the sensor's odometry frame).
/// Returns false, leaving the scan as it was, when there is nothing to do (no beam times) or the
/// sweep is not inside the odometry's span.
pub fn deskew(
    scan: &mut Scan,
    stamp_ns: i64,
    beam_dt_s: &[f64],
    odometry: &[(i64, Pose2)],
) -> bool {
    if beam_dt_s.is_empty() || beam_dt_s.len() != scan.ranges_m.len() || odometry.is_empty() {
        return false;
    }
    let mut stamps = Vec::with_capacity(beam_dt_s.len() + 1);
    stamps.push(stamp_ns);
    stamps.extend(
        beam_dt_s
            .iter()
            .map(|dt| stamp_ns.saturating_add((dt * 1e9).round() as i64)),
    );
    let (poses, outside) = poses_at(odometry, &stamps);
    if outside > 0 {
        return false;
    }
    let to_stamp = poses[0].inverse();
    for (i, pose) in poses[1..].iter().enumerate() {
        let (a, r) = (scan.angles_rad[i], scan.ranges_m[i]);
        let (s, c) = a.sin_cos();
        let q = to_stamp.compose(pose).apply([r * c, r * s]);
        scan.angles_rad[i] = a + wrap_angle(q[1].atan2(q[0]) - a);
        scan.ranges_m[i] = q[0].hypot(q[1]);
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sensor driving at 1 m/s along x and turning at 0.5 rad/s sweeps a wall (the line
    /// y = 3 of the world) over 0.1 s: beams taken from the moving pose, deskewed, lie on the
    /// wall as seen from the pose at the stamp; left as recorded, they do not.
    #[test]
    fn a_swept_wall_comes_out_straight() {
        let pose_at = |t: f64| Pose2::new(1.0 * t, 0.0, 0.5 * t);
        let odometry: Vec<(i64, Pose2)> = (0..=10)
            .map(|k| {
                let t = k as f64 * 0.05;
                ((t * 1e9).round() as i64, pose_at(t))
            })
            .collect();
        let stamp_ns = 100_000_000; // t = 0.1 s
        let t0 = 0.1;
        let n = 200;
        let dt = 0.1 / n as f64;
        let mut scan = Scan::default();
        let mut times = Vec::new();
        for i in 0..n {
            let t = t0 + i as f64 * dt;
            let p = pose_at(t);
            // The beam's angle in the sensor frame; its hit on the world line y = 3.
            let a = 0.3 + i as f64 * (2.4 / n as f64);
            let world_dir = p.yaw + a;
            let r = (3.0 - p.y) / world_dir.sin();
            scan.angles_rad.push(a);
            scan.ranges_m.push(r);
            times.push(i as f64 * dt);
        }
        // The wall in the frame of the pose at the stamp: points q with (T0 q).y = 3.
        let t_stamp = pose_at(t0);
        let on_wall = |s: &Scan| {
            s.points()
                .iter()
                .map(|q| (t_stamp.apply(*q)[1] - 3.0).abs())
                .fold(0.0, f64::max)
        };
        let skewed = on_wall(&scan);
        assert!(skewed > 0.02, "the sweep should skew the wall: {skewed}");
        assert!(deskew(&mut scan, stamp_ns, &times, &odometry));
        // Linear interpolation of a constant-rate motion between 50 ms samples: near exact.
        let err = on_wall(&scan);
        assert!(
            err < 2e-3,
            "deskewed wall off by {err} m (skewed: {skewed} m)"
        );
        // No beam times, or a sweep outside the odometry: unchanged.
        let before = scan.clone();
        assert!(!deskew(&mut scan, stamp_ns, &[], &odometry));
        assert!(!deskew(&mut scan, 10_000_000_000, &times, &odometry));
        assert_eq!(scan, before);
    }
}

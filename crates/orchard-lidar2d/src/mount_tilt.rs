//! A known tilt of the scan plane and a known range scale (`lidar2d.scan.mount_pitch_rad`,
//! `mount_roll_rad`, `range_scale`), for users who measured them: every beam is put on the
//! horizontal plane.
//!
//! A sensor whose scan plane is tilted measures slant ranges: a beam at angle `a` (in the frame
//! after [`super::scan::ScanParams::angle_offset_rad`], z up) of a plane rolled by `r` about the
//! x axis and then pitched by `p` about the y axis (right-hand rule, the order of ROS's
//! roll-pitch-yaw: a positive pitch tips the +x beam down, a positive roll tips the +y beam up)
//! runs along `(cos a·cos p + sin a·sin r·sin p, sin a·cos r)` over the ground, shortened by the
//! length of that vector. A fixed tilt of a few degrees scales the map by a few parts in a thousand, which
//! the scans alone cannot show when the beams meet no ground (the tilt's direction and size are
//! not in a 2D scan of vertical crowns); a range scale does the same for a sensor whose ranges
//! are known to read long or short. Both default to none, and then the beams are not touched.

use super::scan::ScanParams;

/// True when the options leave every beam as it is.
pub fn is_level(params: &ScanParams) -> bool {
    params.mount_pitch_rad == 0.0 && params.mount_roll_rad == 0.0 && params.range_scale == 1.0
}

/// The beam at `angle_rad` (after the sensor convention, radians) with range `range_m`
/// (metres), on the horizontal plane: its angle (radians, within a small turn of `angle_rad`)
/// and its horizontal range, metres.
pub fn level_beam(params: &ScanParams, angle_rad: f64, range_m: f64) -> (f64, f64) {
    let r = range_m * params.range_scale;
    if params.mount_pitch_rad == 0.0 && params.mount_roll_rad == 0.0 {
        return (angle_rad, r);
    }
    let (sa, ca) = angle_rad.sin_cos();
    let (sp, cp) = params.mount_pitch_rad.sin_cos();
    let (sr, cr) = params.mount_roll_rad.sin_cos();
    let hx = ca * cp + sa * sr * sp;
    let hy = sa * cr;
    // The turn is small: added to the angle as given, so that a scan's angles keep their order
    // and their range (a scan over 0..2π stays there).
    let turn = hy.atan2(hx) - angle_rad;
    let turn = turn - std::f64::consts::TAU * (turn / std::f64::consts::TAU).round();
    (angle_rad + turn, r * hx.hypot(hy))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(pitch: f64, roll: f64, scale: f64) -> ScanParams {
        ScanParams {
            mount_pitch_rad: pitch,
            mount_roll_rad: roll,
            range_scale: scale,
            ..Default::default()
        }
    }

    #[test]
    fn a_pitched_plane_shortens_the_beams_ahead_and_not_those_to_the_side() {
        let p = params(4f64.to_radians(), 0.0, 1.0);
        let (a, r) = level_beam(&p, 0.0, 10.0);
        assert!(a.abs() < 1e-12);
        assert!((r - 10.0 * 4f64.to_radians().cos()).abs() < 1e-12);
        let (a, r) = level_beam(&p, std::f64::consts::FRAC_PI_2, 10.0);
        assert!((a - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((r - 10.0).abs() < 1e-12);
    }

    #[test]
    fn a_rolled_plane_shortens_the_side_beams() {
        let p = params(0.0, 3f64.to_radians(), 1.0);
        let (_, r) = level_beam(&p, std::f64::consts::FRAC_PI_2, 2.0);
        assert!((r - 2.0 * 3f64.to_radians().cos()).abs() < 1e-12);
        let (_, r) = level_beam(&p, 0.0, 2.0);
        assert!((r - 2.0).abs() < 1e-12);
    }

    /// The slant range from the origin along the 3D unit direction `d` to the vertical cylinder
    /// of centre `c` and radius `rad` (its nearest crossing), if it meets it.
    fn slant_to_cylinder(d: [f64; 3], c: [f64; 2], rad: f64) -> Option<f64> {
        // |s·(dx, dy) − c|² = rad²: a quadratic in the slant range s.
        let a = d[0] * d[0] + d[1] * d[1];
        let b = -2.0 * (d[0] * c[0] + d[1] * c[1]);
        let k = c[0] * c[0] + c[1] * c[1] - rad * rad;
        let disc = b * b - 4.0 * a * k;
        (disc >= 0.0 && a > 0.0).then(|| (-b - disc.sqrt()) / (2.0 * a))
    }

    /// A beam of the sensor frame at `angle` turned into the world by roll `r` (about x), then
    /// pitch `p` (about y): the matrices multiplied out, not the closed form under test.
    fn tilted_direction(angle: f64, p: f64, r: f64) -> [f64; 3] {
        let v = [angle.cos(), angle.sin(), 0.0];
        let rx = [
            [1.0, 0.0, 0.0],
            [0.0, r.cos(), -r.sin()],
            [0.0, r.sin(), r.cos()],
        ];
        let ry = [
            [p.cos(), 0.0, p.sin()],
            [0.0, 1.0, 0.0],
            [-p.sin(), 0.0, p.cos()],
        ];
        let mul = |m: [[f64; 3]; 3], v: [f64; 3]| {
            [0, 1, 2].map(|i| m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2])
        };
        mul(ry, mul(rx, v))
    }

    #[test]
    fn a_tilted_synthetic_scan_levelled_back_gives_the_level_ranges() {
        // Vertical trunks around the sensor; a scan plane pitched 4° and rolled −3° measures
        // slant ranges to them. Levelled back, each beam must give the range a level sensor
        // measures at the levelled angle, to the same trunk.
        let trunks = [
            ([6.0, 1.5], 0.4),
            ([-3.0, 4.0], 0.6),
            ([2.0, -7.5], 0.5),
            ([-9.0, -2.0], 0.8),
            ([0.5, 12.0], 0.3),
        ];
        let (pitch, roll) = (4f64.to_radians(), (-3f64).to_radians());
        let p = params(pitch, roll, 1.0);
        let mut hits = 0;
        let mut worst_slant_error: f64 = 0.0;
        for i in 0..3600 {
            let angle = -std::f64::consts::PI + i as f64 * std::f64::consts::TAU / 3600.0;
            let d = tilted_direction(angle, pitch, roll);
            let Some((slant, c, rad)) = trunks
                .iter()
                .filter_map(|&(c, rad)| slant_to_cylinder(d, c, rad).map(|s| (s, c, rad)))
                .min_by(|a, b| a.0.total_cmp(&b.0))
            else {
                continue;
            };
            hits += 1;
            let (a, r) = level_beam(&p, angle, slant);
            let level = slant_to_cylinder([a.cos(), a.sin(), 0.0], c, rad)
                .expect("the levelled beam meets the same trunk");
            assert!(
                (r - level).abs() < 1e-9,
                "beam {angle}: levelled {r} m, level sensor {level} m"
            );
            worst_slant_error = worst_slant_error.max((slant - level).abs());
        }
        assert!(hits > 200, "only {hits} beams met a trunk");
        // Without levelling the slant ranges are off by centimetres: the test has teeth.
        assert!(worst_slant_error > 0.01, "{worst_slant_error}");
    }

    #[test]
    fn levelled_angles_keep_their_order_and_range_past_pi() {
        let p = params(5f64.to_radians(), 4f64.to_radians(), 1.0);
        let angles: Vec<f64> = (0..=720)
            .map(|i| f64::from(i) * 0.5f64.to_radians())
            .collect();
        let levelled: Vec<f64> = angles.iter().map(|&a| level_beam(&p, a, 1.0).0).collect();
        for (w, (a, l)) in levelled.windows(2).zip(angles.iter().zip(&levelled)) {
            assert!(w[1] > w[0], "{} then {}", w[0], w[1]);
            assert!((l - a).abs() < 0.01, "{a} levelled to {l}");
        }
    }

    #[test]
    fn the_defaults_leave_beams_alone_and_a_scale_scales() {
        let d = ScanParams::default();
        assert!(is_level(&d));
        assert_eq!(level_beam(&d, 0.3, 5.0), (0.3, 5.0));
        let s = params(0.0, 0.0, 0.998);
        assert!(!is_level(&s));
        assert_eq!(level_beam(&s, 0.3, 5.0), (0.3, 5.0 * 0.998));
    }
}

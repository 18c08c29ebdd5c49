//! Sensor conventions: how a driver counts its beam angles, as options
//! (`lidar2d.scan.angle_unit`, `clockwise`, `upside_down`, `angle_offset_rad`).
//!
//! Every scan source passes through [`SensorConvention::beam_angle`] right after its angles and
//! ranges are read (in [`super::scan`]'s common `finish` step), so every later stage sees angles
//! counter-clockwise seen from above, in radians, from the axis the user chose. The pipeline
//! does not need them to find its rows or the direction of travel (both come from the data,
//! [`super::direction`]); they fix the frame the outputs are written in and tell left from
//! right when a run is too short to give a direction.
//!
//! ```text
//!   file angle a (unit: angle_unit)
//!     → a · π/180 when angle_unit = "deg"
//!     → −a when clockwise XOR upside_down      (a mirrored count, or a sensor turned over)
//!     → + angle_offset_rad                      (the mounting yaw)
//!   = beam angle used everywhere, radians, counter-clockwise from the output frame's x axis
//! ```
//!
//! Odometry that describes the sensor's own motion in the file's frame goes through the same
//! change of frame ([`SensorConvention::pose`]).

use super::Pose2;

/// The angle convention of one sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorConvention {
    /// Angles in the file are degrees.
    pub degrees: bool,
    /// Mirror the angles (clockwise count, or the sensor mounted upside down).
    pub mirror: bool,
    /// Added after mirroring, radians.
    pub offset_rad: f64,
}

impl SensorConvention {
    /// True when it changes nothing.
    pub fn is_identity(&self) -> bool {
        !self.degrees && !self.mirror && self.offset_rad == 0.0
    }

    /// A file's beam angle as the pipeline's beam angle, radians.
    pub fn beam_angle(&self, a: f64) -> f64 {
        let a = if self.degrees { a.to_radians() } else { a };
        let a = if self.mirror { -a } else { a };
        a + self.offset_rad
    }

    /// A point of the file's sensor frame in the output sensor frame.
    pub fn point(&self, p: [f64; 2]) -> [f64; 2] {
        let y = if self.mirror { -p[1] } else { p[1] };
        let (s, c) = self.offset_rad.sin_cos();
        [c * p[0] - s * y, s * p[0] + c * y]
    }

    /// A pose of the sensor given in the file's frame (position and yaw of the file's frame
    /// relative to its first pose), in the output frame: the same motion seen in the new axes.
    pub fn pose(&self, p: Pose2) -> Pose2 {
        let [x, y] = self.point([p.x, p.y]);
        let yaw = if self.mirror { -p.yaw } else { p.yaw };
        Pose2::new(x, y, super::wrap_angle(yaw))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn beams_and_points_agree() {
        for conv in [
            SensorConvention {
                degrees: false,
                mirror: true,
                offset_rad: -FRAC_PI_2,
            },
            SensorConvention {
                degrees: false,
                mirror: false,
                offset_rad: 0.645,
            },
        ] {
            for &(a, r) in &[(0.3, 2.0), (-2.0, 5.0), (3.0, 1.0)] {
                let b = conv.beam_angle(a);
                let via_beam = [r * b.cos(), r * b.sin()];
                let via_point = conv.point([r * f64::cos(a), r * f64::sin(a)]);
                assert!((via_beam[0] - via_point[0]).abs() < 1e-12);
                assert!((via_beam[1] - via_point[1]).abs() < 1e-12);
            }
            // A pose moves a point as the converted pose moves the converted point.
            let p = Pose2::new(1.0, -0.4, 0.3);
            let q = [0.5, 2.0];
            let lhs = conv.point(p.apply(q));
            let rhs = conv.pose(p).apply(conv.point(q));
            assert!((lhs[0] - rhs[0]).abs() < 1e-12 && (lhs[1] - rhs[1]).abs() < 1e-12);
        }
        // paper_3101's frame (+x right, +y forward): with offset −π/2 forward is angle 0.
        let c = SensorConvention {
            degrees: false,
            mirror: false,
            offset_rad: -FRAC_PI_2,
        };
        assert!(c.beam_angle(FRAC_PI_2).abs() < 1e-12);
        let d = SensorConvention {
            degrees: true,
            mirror: false,
            offset_rad: 0.0,
        };
        assert!((d.beam_angle(90.0) - FRAC_PI_2).abs() < 1e-12 && !d.is_identity());
    }
}

//! A tilting scan plane over crowns with a height (the simulator's `tilt_rad` option).
//!
//! A real 2D LiDAR on a robot pitches and rolls with the ground: its scan plane is not level, so a
//! beam at elevation `e` meets a crown `t` metres away (horizontal distance) at height
//! `h + t·tan e` above the ground, `h` being the sensor's height. Crowns have a height profile
//! here: foliage starts at a base height drawn per crown and rounds out above it (the crown's
//! outline is scaled by [`CrownBase::scale`]), with the trunk below. So when the plane tilts, the
//! far crowns are cut at other heights, lower (narrower, or only the trunk) or higher: their
//! returns move from scan to scan by far more than the range noise. The sensor reports the slant
//! range `t / cos e`, and a beam tilted down meets the ground at `h / sin(−e)`.
//!
//! The tilt is per scan, pitch and roll each a first-order autoregressive series (correlation
//! 0.8 from one scan to the next) of standard deviation `tilt_rad`, drawn from a random stream of
//! its own, so a run without tilt is unchanged and a run with it has the same scene.

use super::{ray_polygon, Obstacle};
use orchard_core::random::standard_normal as gauss;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Height over which a crown rounds out from its base to its full outline, metres.
const ROUNDING_M: f64 = 0.5;

/// Scan-to-scan correlation of the pitch and roll.
const TILT_CORRELATION: f64 = 0.8;

/// Where a crown's foliage starts, and its trunk below.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct CrownBase {
    /// Height of the lowest foliage above the ground, metres.
    pub z_base_m: f64,
    /// Trunk radius, metres.
    pub trunk_r_m: f64,
}

impl CrownBase {
    /// The scale of the crown's outline at height `z` (metres): 0 below the base, rounding out
    /// like a quarter ellipse to 1 at [`ROUNDING_M`] above it.
    pub fn scale(&self, z: f64) -> f64 {
        let u = ((z - self.z_base_m) / ROUNDING_M).clamp(0.0, 1.0);
        (1.0 - (1.0 - u) * (1.0 - u)).sqrt()
    }
}

/// Gives every porous obstacle (the crowns) a base height in 0.4–0.6 m and a trunk of
/// 0.05–0.10 m radius.
pub(super) fn raise_crowns(statics: &mut [Obstacle], rng: &mut ChaCha8Rng) {
    for o in statics.iter_mut().filter(|o| o.porous) {
        o.base = Some(CrownBase {
            z_base_m: rng.gen_range(0.4..0.6),
            trunk_r_m: rng.gen_range(0.05..0.10),
        });
    }
}

/// The scan plane's tilt during one scan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Tilt {
    /// Nose-down pitch, radians.
    pub pitch: f64,
    /// Left-side-down roll, radians.
    pub roll: f64,
    /// Sensor height above the ground, metres.
    pub height_m: f64,
}

impl Tilt {
    /// A level plane at `height_m`.
    pub fn level(height_m: f64) -> Self {
        Tilt {
            pitch: 0.0,
            roll: 0.0,
            height_m,
        }
    }

    /// The next scan's tilt: pitch and roll follow an AR(1) series of standard deviation `sd`.
    pub fn next(&self, sd: f64, rng: &mut ChaCha8Rng) -> Self {
        let k = TILT_CORRELATION;
        let w = (1.0 - k * k).sqrt() * sd;
        Tilt {
            pitch: k * self.pitch + w * gauss(rng),
            roll: k * self.roll + w * gauss(rng),
            height_m: self.height_m,
        }
    }

    /// Elevation of the beam at sensor angle `a` (radians, from the robot's forward axis,
    /// counter-clockwise), radians: negative looks down.
    pub fn elevation(&self, a: f64) -> f64 {
        -(self.pitch * a.cos() + self.roll * a.sin())
    }

    /// Slant range at which a beam of elevation `e` meets the ground, if it looks down.
    pub fn ground_range(&self, e: f64) -> Option<f64> {
        (e < -1e-6).then(|| self.height_m / (-e).sin())
    }
}

/// Horizontal distance along the beam from `o` in direction `d` (unit) at elevation `e` to
/// obstacle `ob`, and whether the surface hit is solid (a trunk): the crown's outline is scaled
/// to the height the beam is at there (two fixed-point steps), and a beam under the crown's
/// base meets the trunk or nothing. Obstacles without a base are vertical prisms.
pub(super) fn hit(ob: &Obstacle, o: [f64; 2], d: [f64; 2], e: f64, h: f64) -> Option<(f64, bool)> {
    let full = ray_polygon(o, d, &ob.verts)?;
    let Some(base) = ob.base else {
        return Some((full, !ob.porous));
    };
    let c = ob.centre;
    let mut t = full;
    let mut found = None;
    for _ in 0..2 {
        let s = base.scale(h + t * e.tan());
        if s < 0.05 {
            found = None;
            break;
        }
        // The ray against the outline scaled by s about the centre: scale the ray's origin by
        // 1/s instead.
        let os = [c[0] + (o[0] - c[0]) / s, c[1] + (o[1] - c[1]) / s];
        match ray_polygon(os, d, &ob.verts) {
            Some(ts) => {
                t = ts * s;
                found = Some(t);
            }
            None => {
                found = None;
                break;
            }
        }
    }
    match found {
        Some(t) => Some((t, false)),
        None => trunk(c, base.trunk_r_m, o, d).map(|t| (t, true)),
    }
}

/// Distance along the ray `o + t·d` (unit `d`) to a circle of radius `r` about `c`, if hit.
fn trunk(c: [f64; 2], r: f64, o: [f64; 2], d: [f64; 2]) -> Option<f64> {
    let w = [c[0] - o[0], c[1] - o[1]];
    let along = w[0] * d[0] + w[1] * d[1];
    let miss2 = w[0] * w[0] + w[1] * w[1] - along * along;
    if along <= 0.0 || miss2 > r * r {
        return None;
    }
    Some(along - (r * r - miss2).sqrt())
}

#[cfg(test)]
mod tests {
    use super::super::polygon;
    use super::*;

    #[test]
    fn a_level_beam_at_full_height_meets_the_outline() {
        let mut ob = polygon([5.0, 0.0], 1.0, &[], 64);
        ob.base = Some(CrownBase {
            z_base_m: 0.1,
            trunk_r_m: 0.1,
        });
        let (t, solid) = hit(&ob, [0.0, 0.0], [1.0, 0.0], 0.0, 1.0).unwrap();
        assert!((t - 4.0).abs() < 0.01 && !solid, "{t}");
    }

    #[test]
    fn a_beam_under_the_crown_meets_the_trunk() {
        let mut ob = polygon([5.0, 0.0], 1.0, &[], 64);
        ob.base = Some(CrownBase {
            z_base_m: 0.5,
            trunk_r_m: 0.1,
        });
        // Sensor at 0.4 m, level: under the base all the way.
        let (t, solid) = hit(&ob, [0.0, 0.0], [1.0, 0.0], 0.0, 0.4).unwrap();
        assert!((t - 4.9).abs() < 1e-9 && solid, "{t}");
        // Just above the base the crown is narrow: hit well inside the full outline.
        let (t, solid) = hit(&ob, [0.0, 0.0], [1.0, 0.0], 0.0, 0.55).unwrap();
        assert!(t > 4.3 && t < 4.9 && !solid, "{t}");
        // Tilted up, the beam reaches the full crown by the time it gets there.
        let (t, _) = hit(&ob, [0.0, 0.0], [1.0, 0.0], 0.15, 0.4).unwrap();
        assert!(t < 4.2, "{t}");
    }

    #[test]
    fn the_tilt_series_has_its_spread_and_the_ground_is_seen_looking_down() {
        let mut rng = rand::SeedableRng::seed_from_u64(7);
        let mut t = Tilt::level(0.65);
        let mut sum2 = 0.0;
        for _ in 0..4000 {
            t = t.next(0.01, &mut rng);
            sum2 += t.pitch * t.pitch;
        }
        let sd = (sum2 / 4000.0).sqrt();
        assert!((0.008..0.012).contains(&sd), "{sd}");
        let down = Tilt {
            pitch: 0.02,
            roll: 0.0,
            height_m: 0.65,
        };
        let e = down.elevation(0.0);
        assert!((down.ground_range(e).unwrap() - 0.65 / 0.02f64.sin()).abs() < 1e-9);
        assert!(down
            .ground_range(down.elevation(std::f64::consts::PI))
            .is_none());
    }
}

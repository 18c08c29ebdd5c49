//! Colour ramps: a value in [0, 1] mapped to a colour by linear interpolation between evenly
//! spaced stops, each channel rounded to the nearest integer.

use plotters::style::RGBColor;

/// A colour ramp through evenly spaced stops (at least two), from 0 to 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ramp {
    stops: &'static [(u8, u8, u8)],
}

impl Ramp {
    /// Light yellow to dark red (ColorBrewer YlOrRd at five stops), for masses.
    pub const YELLOW_RED: Ramp = Ramp::new(&[
        (255, 255, 204),
        (254, 217, 118),
        (253, 141, 60),
        (227, 26, 28),
        (128, 0, 38),
    ]);

    /// Viridis at five stops (dark purple to yellow), for scores.
    pub const VIRIDIS: Ramp = Ramp::new(&[
        (68, 1, 84),
        (59, 82, 139),
        (33, 145, 140),
        (94, 201, 98),
        (253, 231, 37),
    ]);

    /// A ramp through `stops` (RGB, 0–255); panics (at compile time in a constant) with fewer
    /// than two.
    pub const fn new(stops: &'static [(u8, u8, u8)]) -> Ramp {
        assert!(stops.len() >= 2, "a colour ramp needs two stops");
        Ramp { stops }
    }

    /// The colour at `t`, clamped to [0, 1]; a value that is not finite gets the colour of 0.
    pub fn at(&self, t: f64) -> RGBColor {
        let s = self.stops;
        let t = if t.is_finite() {
            t.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let x = t * (s.len() - 1) as f64;
        let i = (x.floor() as usize).min(s.len() - 2);
        let f = x - i as f64;
        let (a, b) = (s[i], s[i + 1]);
        let mix = |p: u8, q: u8| (p as f64 + f * (q as f64 - p as f64)).round() as u8;
        RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_are_the_first_and_last_stops_and_the_middle_interpolates() {
        let r = Ramp::new(&[(0, 0, 0), (100, 200, 255)]);
        assert_eq!(r.at(0.0), RGBColor(0, 0, 0));
        assert_eq!(r.at(1.0), RGBColor(100, 200, 255));
        assert_eq!(r.at(0.5), RGBColor(50, 100, 128));
        assert_eq!(Ramp::VIRIDIS.at(1.0), RGBColor(253, 231, 37));
        assert_eq!(Ramp::YELLOW_RED.at(0.25), RGBColor(254, 217, 118));
    }

    #[test]
    fn out_of_range_values_are_clamped_and_nan_is_zero() {
        let r = Ramp::YELLOW_RED;
        assert_eq!(r.at(-3.0), r.at(0.0));
        assert_eq!(r.at(7.0), r.at(1.0));
        assert_eq!(r.at(f64::NAN), r.at(0.0));
        assert_eq!(r.at(f64::INFINITY), r.at(0.0));
    }
}

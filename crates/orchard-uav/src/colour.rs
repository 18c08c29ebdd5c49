//! RGB → HSV exactly as R's `grDevices::rgb2hsv`, and the red (apple) filter: keep hue in
//! [0, `hue_low_max`] ∪ [`hue_high_min`, 1], then drop value > `value_max` (white highlights) and
//! saturation < `saturation_min` (grey). All thresholds are parameters.
//!
//! The default is the paper's rule (Hobart et al. 2025; [`RedFilter::paper`]): hue ≤ 0.04 or
//! ≥ 0.96, value ≤ 0.75, saturation ≥ 0.25. A rule widened to orange and paler blush (hue ≤ 0.06,
//! saturation ≥ 0.2) finds most immature apples of our harder synthetic flights, but on the
//! independent orchards it also keeps reddish-brown wood and soil (BENCHMARKS.md, issue 15), so it
//! is only a config choice (`[colour]`).

use orchard_core::{Error, Result};
use serde::{Deserialize, Serialize};

/// HSV, each in [0, 1] as R returns them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hsv {
    /// Hue, 0–1 (0 = red, 1/3 = green, 2/3 = blue).
    pub h: f64,
    /// Saturation, 0–1.
    pub s: f64,
    /// Value (brightness), 0–1.
    pub v: f64,
}

/// Converts normalised RGB (each 0–1) to HSV with the same branch order and tie-breaking as R's
/// C implementation (`grDevices/src/colors.c`, `rgb2hsv`).
pub fn rgb_to_hsv(r: f64, g: f64, b: f64) -> Hsv {
    let (mut min, mut max) = (r, r);
    let (mut r_max, mut b_max) = (true, false);
    if min > g {
        if b < g {
            min = b;
        } else {
            min = g;
            if b > r {
                max = b;
                b_max = true;
                r_max = false;
            }
        }
    } else if b > g {
        max = b;
        b_max = true;
        r_max = false;
    } else {
        max = g;
        r_max = false;
        if b < r {
            min = b;
        }
    }
    let v = max;
    let delta = max - min;
    if max == 0.0 || delta == 0.0 {
        return Hsv { h: 0.0, s: 0.0, v };
    }
    let s = delta / max;
    let mut h = if r_max {
        (g - b) / delta
    } else if b_max {
        4.0 + (r - g) / delta
    } else {
        2.0 + (b - r) / delta
    };
    h /= 6.0;
    if h < 0.0 {
        h += 1.0;
    }
    Hsv { h, s, v }
}

/// Thresholds of the red filter (defaults: the paper's rule, [`RedFilter::paper`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RedFilter {
    /// Upper end of the low red hue band, [0, hue_low_max]. Unitless hue, 0–1.
    pub hue_low_max: f64,
    /// Lower end of the high red hue band, [hue_high_min, 1].
    pub hue_high_min: f64,
    /// Points brighter than this are dropped (white specular highlights).
    pub value_max: f64,
    /// Points less saturated than this are dropped (greys).
    pub saturation_min: f64,
}

impl Default for RedFilter {
    fn default() -> Self {
        RedFilter::paper()
    }
}

impl RedFilter {
    /// The rule of Hobart et al. 2025: hue in [0, 0.04] ∪ [0.96, 1], value ≤ 0.75, saturation
    /// ≥ 0.25.
    pub fn paper() -> Self {
        RedFilter {
            hue_low_max: 0.04,
            hue_high_min: 0.96,
            value_max: 0.75,
            saturation_min: 0.25,
        }
    }

    /// Checks the thresholds are within [0, 1] and ordered.
    pub fn check(&self) -> Result<()> {
        for (name, v) in [
            ("colour.hue_low_max", self.hue_low_max),
            ("colour.hue_high_min", self.hue_high_min),
            ("colour.value_max", self.value_max),
            ("colour.saturation_min", self.saturation_min),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(Error::param(name, format!("must be in [0, 1], got {v}")));
            }
        }
        if self.hue_low_max > self.hue_high_min {
            return Err(Error::param(
                "colour.hue_low_max",
                "must not exceed colour.hue_high_min",
            ));
        }
        Ok(())
    }

    /// True when the HSV colour counts as apple red.
    pub fn is_red_hsv(&self, c: Hsv) -> bool {
        (c.h <= self.hue_low_max || c.h >= self.hue_high_min)
            && c.v <= self.value_max
            && c.s >= self.saturation_min
    }

    /// True when the normalised RGB colour (each 0–1) counts as apple red.
    pub fn is_red(&self, rgb: [f32; 3]) -> bool {
        // Exact shortcut: while both hue bands stay within 1/6 of red, a red hue needs red to be
        // the strictly largest channel (r = g gives h = 1/6, r = b gives h = 5/6, and greys have
        // s = 0); most points of a canopy fail this before any division.
        if self.hue_low_max < 1.0 / 6.0
            && self.hue_high_min > 5.0 / 6.0
            && !(rgb[0] > rgb[1] && rgb[0] > rgb[2])
        {
            return false;
        }
        self.is_red_hsv(rgb_to_hsv(rgb[0] as f64, rgb[1] as f64, rgb[2] as f64))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values from R 4.x: `rgb2hsv(r, g, b)` (maxColorValue = 255), printed with 7 digits.
    #[test]
    fn matches_r_rgb2hsv_table() {
        let table: &[([u8; 3], [f64; 3])] = &[
            ([255, 0, 0], [0.0, 1.0, 1.0]),
            ([0, 255, 0], [1.0 / 3.0, 1.0, 1.0]),
            ([0, 0, 255], [2.0 / 3.0, 1.0, 1.0]),
            ([255, 255, 0], [1.0 / 6.0, 1.0, 1.0]),
            ([255, 0, 255], [5.0 / 6.0, 1.0, 1.0]),
            ([0, 0, 0], [0.0, 0.0, 0.0]),
            ([128, 128, 128], [0.0, 0.0, 0.5019608]),
            ([200, 30, 40], [0.9901961, 0.85, 0.7843137]),
            ([150, 40, 20], [0.02564103, 0.8666667, 0.5882353]),
            ([180, 60, 70], [0.9861111, 0.6666667, 0.7058824]),
            ([10, 200, 90], [0.4035088, 0.95, 0.7843137]),
            ([255, 255, 255], [0.0, 0.0, 1.0]),
        ];
        for (rgb, want) in table {
            let c = rgb_to_hsv(
                rgb[0] as f64 / 255.0,
                rgb[1] as f64 / 255.0,
                rgb[2] as f64 / 255.0,
            );
            for (got, w) in [c.h, c.s, c.v].iter().zip(want) {
                assert!((got - w).abs() < 5e-7, "{rgb:?}: got {c:?}, want {want:?}");
            }
        }
    }

    #[test]
    fn shortcut_agrees_with_full_hsv_on_every_8_bit_colour_step() {
        let widened = RedFilter {
            hue_low_max: 0.06,
            saturation_min: 0.2,
            ..RedFilter::paper()
        };
        for f in [RedFilter::default(), widened] {
            shortcut_agrees(&f);
        }
    }

    fn shortcut_agrees(f: &RedFilter) {
        for r in (0..=255).step_by(3) {
            for g in (0..=255).step_by(3) {
                for b in (0..=255).step_by(5) {
                    let c = [r as f32 / 255.0, g as f32 / 255.0, b as f32 / 255.0];
                    let full = f.is_red_hsv(rgb_to_hsv(c[0] as f64, c[1] as f64, c[2] as f64));
                    assert_eq!(f.is_red(c), full, "{r} {g} {b}");
                }
            }
        }
    }

    #[test]
    fn widened_rule_keeps_orange_and_pale_blush_the_paper_drops() {
        let paper = RedFilter::paper();
        let f = RedFilter {
            hue_low_max: 0.06,
            saturation_min: 0.2,
            ..paper
        };
        assert_eq!(RedFilter::default(), paper);
        let rgb = |r: u8, g: u8, b: u8| [r as f32 / 255.0, g as f32 / 255.0, b as f32 / 255.0];
        // Immature orange-red blush: h 0.051, s 0.87, v 0.59.
        assert!(f.is_red(rgb(150, 60, 20)) && !paper.is_red(rgb(150, 60, 20)));
        // Pale shaded blush: h 0.0, s 0.22, v 0.71.
        assert!(f.is_red(rgb(180, 140, 140)) && !paper.is_red(rgb(180, 140, 140)));
        // Yellow-orange (h 0.083), greys (s 0.17), green leaves and highlights stay out.
        assert!(!f.is_red(rgb(160, 100, 40)));
        assert!(!f.is_red(rgb(120, 105, 100)));
        assert!(!f.is_red(rgb(60, 140, 50)));
        assert!(!f.is_red(rgb(230, 40, 40)));
        assert!(f.check().is_ok());
    }

    #[test]
    fn red_filter_thresholds() {
        let f = RedFilter::paper();
        let red =
            |r: u8, g: u8, b: u8| f.is_red([r as f32 / 255.0, g as f32 / 255.0, b as f32 / 255.0]);
        assert!(red(150, 40, 20)); // dark red apple: h 0.026, s 0.87, v 0.59
        assert!(red(180, 60, 70)); // h 0.986
        assert!(!red(200, 30, 40)); // v 0.784 > 0.75: too bright
        assert!(!red(120, 100, 95)); // s 0.21 < 0.25: greyish
        assert!(!red(10, 200, 90)); // green
        assert!(!red(150, 60, 20)); // h 0.051: orange-brown soil
        assert!(f.check().is_ok());
        assert!(RedFilter {
            value_max: 1.5,
            ..f
        }
        .check()
        .is_err());
    }
}

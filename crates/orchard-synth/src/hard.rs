//! What makes a flight harder than our default scene: immature (orange, less saturated, more
//! yellow) fruit, a low sun that shades the far side of every apple, wind that smears an
//! apple's points along a line while the cameras pass, and reddish-brown confounders that a
//! colour rule widened towards orange also keeps: reddish bark on trunks and leaders, and low
//! scaffold limbs (bark cylinders of apple-like radius just below the lowest fruit). All effects are off by default (the
//! default scene is unchanged); [`FlightEffects::hard`] and [`super::SynthParams::hard`] give the
//! harder flight of `orchard synth --hard`.
//!
//! Every draw comes from the apple's own generator (seeded from the run seed, tile and fruit),
//! and none is made while an effect is off, so the other random streams of a tile do not move.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Flight effects on the fruit's colour and points (all 0 = off).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FlightEffects {
    /// Probability that an apple is immature: hue pulled towards orange (0.01–0.06), saturation
    /// × 0.5–0.8, a larger yellow-green side.
    pub immature_share: f64,
    /// Low sun, 0–1: the value of points facing away from the sun is scaled down by up to this
    /// much (0.6 = the dark side keeps 40 % of its brightness).
    pub low_sun: f64,
    /// Probability that an apple's points are smeared by wind.
    pub wind_share: f64,
    /// Largest smear length, metres (each smeared apple draws its length in [1/4, 1] × this).
    pub wind_smear_m: f64,
    /// Probability that a tree's bark (trunk, leader, limbs) is reddish-brown (hue 0.035–0.075,
    /// saturation 0.25–0.45) instead of grey-brown (hue 0.07, saturation 0.2–0.35).
    pub red_bark_share: f64,
    /// Most low scaffold limbs per tree (each tree draws 0 to this many): bark cylinders of
    /// radius 1.5–3.5 cm, 0.25–0.6 m long, leaving the trunk 0.35–0.7 m above the ground.
    pub low_limbs_max: u32,
}

/// An apple's base tone: hue, saturation, value and the yellow share of its surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tone {
    /// Hue of the blush, 0–1 (around 0 = red).
    pub hue: f64,
    /// Saturation of the blush.
    pub sat: f64,
    /// Value of the blush.
    pub val: f64,
    /// Share of the surface that is yellow-green (0–1).
    pub yellow: f64,
}

/// What the flight does to one apple: its tone and its smear vector (metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AppleEffect {
    /// The tone after the effects.
    pub tone: Tone,
    /// Smear vector: each point moves by (u − 0.5) × this, u uniform in [0, 1].
    pub smear: Option<[f64; 3]>,
}

impl FlightEffects {
    /// The harder flight's effects.
    pub fn hard() -> FlightEffects {
        FlightEffects {
            immature_share: 0.5,
            low_sun: 0.6,
            wind_share: 0.15,
            wind_smear_m: 0.02,
            red_bark_share: 0.6,
            low_limbs_max: 3,
        }
    }

    /// Whether every effect is off.
    pub fn is_off(&self) -> bool {
        *self == FlightEffects::default()
    }

    /// Checks shares in [0, 1] and a non-negative smear; errors name the parameter.
    pub fn check(&self) -> orchard_core::Result<()> {
        for (name, v) in [
            ("flight.immature_share", self.immature_share),
            ("flight.low_sun", self.low_sun),
            ("flight.wind_share", self.wind_share),
            ("flight.red_bark_share", self.red_bark_share),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(orchard_core::Error::param(
                    name,
                    format!("must be in [0, 1], got {v}"),
                ));
            }
        }
        if !(self.wind_smear_m.is_finite() && self.wind_smear_m >= 0.0) {
            return Err(orchard_core::Error::param(
                "flight.wind_smear_m",
                format!("must be a length >= 0 in metres, got {}", self.wind_smear_m),
            ));
        }
        if self.low_limbs_max > 10 {
            return Err(orchard_core::Error::param(
                "flight.low_limbs_max",
                format!(
                    "must be at most 10 limbs per tree, got {}",
                    self.low_limbs_max
                ),
            ));
        }
        Ok(())
    }

    /// The effect on one apple with base `tone`, drawn from `rng` (nothing drawn when off).
    pub fn apple(&self, rng: &mut ChaCha8Rng, tone: Tone) -> AppleEffect {
        let mut tone = tone;
        if self.immature_share > 0.0 && rng.gen::<f64>() < self.immature_share {
            tone.hue = rng.gen_range(0.01..0.06);
            tone.sat *= rng.gen_range(0.5..0.8);
            tone.yellow = (tone.yellow + rng.gen_range(0.1..0.35)).min(0.9);
        }
        let smear = (self.wind_share > 0.0 && rng.gen::<f64>() < self.wind_share).then(|| {
            let len = self.wind_smear_m * rng.gen_range(0.25..1.0);
            let a = rng.gen_range(0.0..std::f64::consts::TAU);
            let tilt = rng.gen_range(-0.3..0.3f64);
            [
                len * a.cos() * tilt.cos(),
                len * a.sin() * tilt.cos(),
                len * tilt.sin(),
            ]
        });
        AppleEffect { tone, smear }
    }

    /// The value factor of a surface point whose normal has cosine `cos_sun` with the sun.
    pub fn sun_factor(&self, cos_sun: f64) -> f64 {
        1.0 - self.low_sun * (1.0 - cos_sun.max(0.0))
    }
}

impl AppleEffect {
    /// Where a point at `p` lands after the smear (draws one number when the apple is smeared).
    pub fn smeared(&self, rng: &mut ChaCha8Rng, p: [f64; 3]) -> [f64; 3] {
        match self.smear {
            Some(s) => {
                let u = rng.gen::<f64>() - 0.5;
                [p[0] + u * s[0], p[1] + u * s[1], p[2] + u * s[2]]
            }
            None => p,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn off_draws_nothing_and_hard_changes_tone_and_smears() {
        let base = Tone {
            hue: 0.995,
            sat: 0.8,
            val: 0.6,
            yellow: 0.2,
        };
        let mut a = ChaCha8Rng::seed_from_u64(1);
        let e = FlightEffects::default().apple(&mut a, base);
        assert_eq!(e.tone, base);
        assert!(e.smear.is_none());
        assert_eq!(a.gen::<u64>(), ChaCha8Rng::seed_from_u64(1).gen::<u64>());
        let hard = FlightEffects::hard();
        hard.check().unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let (mut immature, mut smeared) = (0, 0);
        for _ in 0..1000 {
            let e = hard.apple(&mut rng, base);
            if e.tone.hue < 0.5 {
                immature += 1;
                assert!(e.tone.sat < base.sat && e.tone.yellow > base.yellow);
            }
            if let Some(s) = e.smear {
                smeared += 1;
                let len = (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt();
                assert!(
                    len <= hard.wind_smear_m + 1e-12 && len >= 0.25 * hard.wind_smear_m - 1e-12
                );
            }
        }
        assert!((400..600).contains(&immature), "{immature}");
        assert!((100..200).contains(&smeared), "{smeared}");
        assert!((hard.sun_factor(-1.0) - 0.4).abs() < 1e-12);
        assert_eq!(hard.sun_factor(1.0), 1.0);
        assert!(FlightEffects {
            low_sun: 2.0,
            ..Default::default()
        }
        .check()
        .is_err());
    }
}

//! How much of a block's crop the camera can see, when it should differ from block to block.
//!
//! With the default scene every block hides about the same share of its fruit (the seen share
//! varies by ±10 points), so block mass tracks the harvest closely whatever the detector misses.
//! Real orchards (and the foreign generator's) differ more: from about 35 % to 85 % of the apples
//! have a quarter of their surface seen. [`OcclusionSpread`] makes our blocks differ as much by
//! sampling, per block, the leaf extinction from a wider range and the way fruit is spread
//! through the depth of the canopy (the share hanging at the outside and how deep that outer
//! layer reaches). The traits come from their own random stream, so an orchard made without the
//! spread is the same bit for bit as before it existed.

use super::mix_seed;
use super::scene::TileSpec;
use super::SynthParams;
use orchard_core::{check, Error, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Per-block ranges of the traits that set the seen share (each sampled uniformly per block).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OcclusionSpread {
    /// Leaf extinction range over blocks, optical depth per metre (replaces `leafiness_per_m`).
    pub leafiness_per_m: [f64; 2],
    /// Range of the share of apples hanging in the outer layer of the canopy (the rest is spread
    /// evenly through the canopy's depth).
    pub outer_share: [f64; 2],
    /// Range of the mean depth of the outer layer below the canopy surface, metres.
    pub outer_depth_m: [f64; 2],
}

impl Default for OcclusionSpread {
    fn default() -> Self {
        OcclusionSpread {
            leafiness_per_m: [6.0, 30.0],
            outer_share: [0.4, 0.95],
            outer_depth_m: [0.03, 0.12],
        }
    }
}

impl OcclusionSpread {
    /// Checks the ranges; messages name the parameter.
    pub fn check(&self) -> Result<()> {
        let ordered = |name: &str, r: [f64; 2], hi: f64| -> Result<()> {
            if r[0].is_finite() && r[1].is_finite() && r[0] >= 0.0 && r[0] <= r[1] && r[1] <= hi {
                Ok(())
            } else {
                Err(Error::param(
                    name,
                    format!("must be an ordered range within [0, {hi}], got {r:?}"),
                ))
            }
        };
        ordered("occlusion.leafiness_per_m", self.leafiness_per_m, 200.0)?;
        ordered("occlusion.outer_share", self.outer_share, 1.0)?;
        ordered("occlusion.outer_depth_m", self.outer_depth_m, 0.5)?;
        check::positive("occlusion.outer_depth_m", self.outer_depth_m[0])
    }
}

/// The occlusion traits of one block.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OcclusionTraits {
    /// Leaf extinction, optical depth per metre; `None` keeps the block's default draw.
    pub leafiness_per_m: Option<f64>,
    /// Share of apples placed in the outer layer.
    pub outer_share: f64,
    /// Mean depth of the outer layer, metres.
    pub outer_depth_m: f64,
}

/// The traits of the default scene (no spread): 60 % of the apples in an outer layer of mean
/// depth 8 cm, the rest even through the canopy.
pub const EVEN: OcclusionTraits = OcclusionTraits {
    leafiness_per_m: None,
    outer_share: 0.6,
    outer_depth_m: 0.08,
};

/// Samples the occlusion traits of a tile: [`EVEN`] without a spread, else from the spread's
/// ranges with a stream of its own (seeded from the run seed and the tile index).
pub fn occlusion_traits(p: &SynthParams, spec: &TileSpec) -> OcclusionTraits {
    let Some(s) = &p.occlusion else {
        return EVEN;
    };
    let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(p.seed, &[spec.index as u64, 0x0cc1]));
    let lerp = |r: [f64; 2], t: f64| r[0] + (r[1] - r[0]) * t;
    OcclusionTraits {
        leafiness_per_m: Some(lerp(s.leafiness_per_m, rng.gen())),
        outer_share: lerp(s.outer_share, rng.gen()),
        outer_depth_m: lerp(s.outer_depth_m, rng.gen()),
    }
}

/// Depth of a new apple's centre below the hedge surface, metres, for an apple of radius `r` at
/// a place where the hedge is `hw` metres deep (half-width): with probability `outer_share`
/// exponential with mean `outer_depth_m` (minus a fifth of a radius, so some apples stick out),
/// else uniform through the canopy; clamped to [−r/2, hw − r].
pub fn fruit_depth(t: &OcclusionTraits, rng: &mut ChaCha8Rng, r: f64, hw: f64) -> f64 {
    if rng.gen::<f64>() < t.outer_share {
        -(rng.gen::<f64>().max(1e-12)).ln() * t.outer_depth_m - 0.2 * r
    } else {
        rng.gen_range(0.0..(hw - r))
    }
    .clamp(-0.5 * r, hw - r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn even_traits_draw_the_same_depths_as_the_default_scene() {
        // the default scene's rule, written out: 60 % exponential (8 cm), else uniform
        let (r, hw) = (0.036, 0.45);
        let mut a = ChaCha8Rng::seed_from_u64(5);
        let mut b = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..1000 {
            let want = if b.gen::<f64>() < 0.6 {
                -(b.gen::<f64>().max(1e-12)).ln() * 0.08 - 0.2 * r
            } else {
                b.gen_range(0.0..(hw - r))
            }
            .clamp(-0.5 * r, hw - r);
            assert_eq!(fruit_depth(&EVEN, &mut a, r, hw), want);
        }
    }

    #[test]
    fn spread_traits_stay_in_their_ranges_and_differ_between_blocks() {
        let p = SynthParams {
            occlusion: Some(OcclusionSpread::default()),
            blocks_per_row: 14,
            ..Default::default()
        };
        let sc = super::super::scene::Scene::new(&p);
        let traits: Vec<_> = sc.tiles().iter().map(|t| occlusion_traits(&p, t)).collect();
        let s = OcclusionSpread::default();
        for t in &traits {
            let k = t.leafiness_per_m.unwrap();
            assert!((s.leafiness_per_m[0]..=s.leafiness_per_m[1]).contains(&k));
            assert!((s.outer_share[0]..=s.outer_share[1]).contains(&t.outer_share));
        }
        let shares: Vec<f64> = traits.iter().map(|t| t.outer_share).collect();
        let spread = shares.iter().cloned().fold(f64::MIN, f64::max)
            - shares.iter().cloned().fold(f64::MAX, f64::min);
        assert!(spread > 0.3, "outer shares {shares:?}");
        assert!(OcclusionSpread {
            outer_share: [0.5, 1.2],
            ..Default::default()
        }
        .check()
        .is_err());
    }
}

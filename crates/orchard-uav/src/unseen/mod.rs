//! The unseen crop: an estimate of a block's whole harvest, seen and hidden, from the flight
//! itself.
//!
//! The camera sees the outside of the canopy; apples deeper inside show a small cap or nothing,
//! and how much of the crop hides differs from block to block (leafier canopy, fruit hanging
//! deeper). The estimate follows distance sampling (Buckland et al.): every detected apple
//! stands for 1/p of the apples at its depth, where p(d) is the block's detection function of
//! the depth d of the apple's front below the canopy surface ([`detection`]). The detection
//! function comes from the leaves, not from harvest data: the depths at which the camera's rays
//! stopped in this block's canopy ([`canopy`], from a bounded sample of the block's points,
//! [`sample`]). The whole mass is the Horvitz–Thompson sum Σ mᵢ / p(dᵢ).
//!
//! The 95 % interval combines the sampling error of that sum (a seeded bootstrap over the
//! detected apples) with a model error: a relative standard deviation for what the model
//! cannot know from one flight (fruit deeper than any ray reached, the path factor), set on
//! synthetic orchards. The interval is log-normal (mass is positive and the error relative).
//!
//! A block with too few canopy points, no detected apples, a hedge too thin to have a depth, or a
//! canopy wider than one row gets no estimate, with the reason in [`UnseenEstimate::note`].

pub mod canopy;
pub mod detection;
pub mod figure;
pub mod sample;

use crate::detect::Apple;
use canopy::Hedge;
use detection::{DetectionFunction, DetectionModel};
use orchard_core::{check, Error, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

pub use sample::CanopySample;

/// Settings of the unseen-crop model (`[unseen]` in the config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct UnseenParams {
    /// Whether `process` estimates the unseen crop at all (false: the whole-crop columns stay
    /// empty, with the note [`MODEL_OFF`]).
    pub enabled: bool,
    /// Most canopy points of a block's sample that model its canopy (an even, deterministic
    /// thinning of the sample beyond this), bounding the cost per block.
    pub max_points: usize,
    /// Key function of the detection function: `views` (m of N slant views clear), `depth`
    /// (exp(−(d/σ)^b), σ from the leaves) or `detections` (the same key, σ from the detected
    /// apples' depths).
    pub detection: DetectionModel,
    /// Slant views from the alleys that could see an apple (N of the `views` function).
    pub views: u32,
    /// Views that must see an apple for it to be detected (m of the `views` function).
    pub views_needed: u32,
    /// Slant path to depth d as a multiple of a reconstruction ray's path to it (k of the
    /// `views` function: each view is clear with probability S(k·d)).
    pub path_factor: f64,
    /// Quantile of the canopy points' depths below the surface taken as the block's ray depth
    /// (the `ray_depth_m` column; the scale of the `depth` function).
    pub ray_quantile: f64,
    /// Scale of the `depth` detection function as a multiple of the ray depth (σ = c·ℓ).
    pub scale_factor: f64,
    /// Shape b of the `depth` detection function p(d) = exp(−(d/σ)^b).
    pub shape: f64,
    /// Quantile (0–1] of the detected apples' front depths that scales the `detections`
    /// function.
    pub detected_quantile: f64,
    /// Scale of the `detections` function as a multiple of that quantile (σ = c·q).
    pub detected_scale: f64,
    /// Shape b of the `detections` function p(d) = exp(−(d/σ)^b).
    pub detected_shape: f64,
    /// Where the band that measures the deep fruit starts, as a share of the half-detection
    /// depth (the band ends there).
    pub band_start: f64,
    /// Weight of the deep fruit: the band's mass per metre of depth, times this, times the
    /// depth of canopy below the half-detection depth.
    pub deep_weight: f64,
    /// Relative standard deviation of the model error (added to the bootstrap error).
    pub model_sd: f64,
    /// Bootstrap replicates of the interval.
    pub bootstrap: usize,
    /// Size of the surface cells along the row and in height, metres.
    pub cell_m: f64,
    /// Quantile of a cell's across-row offsets taken as its canopy surface (0–1).
    pub surface_quantile: f64,
    /// Points above local ground that count as canopy, metres.
    pub min_height_m: f64,
    /// Fewest canopy points (in the block's sample) to model the canopy.
    pub min_canopy_points: usize,
    /// Narrowest hedge half-width that can be modelled, metres.
    pub min_half_width_m: f64,
    /// Widest hedge half-width of one row, metres.
    pub max_half_width_m: f64,
}

impl Default for UnseenParams {
    fn default() -> Self {
        UnseenParams {
            enabled: true,
            max_points: 60_000,
            detection: DetectionModel::Depth,
            views: 18,
            views_needed: 2,
            path_factor: 2.0,
            ray_quantile: 0.75,
            scale_factor: 0.75,
            shape: 1.0,
            detected_quantile: 0.8,
            detected_scale: 1.25,
            detected_shape: 1.5,
            band_start: 0.5,
            deep_weight: 0.2,
            model_sd: 0.25,
            bootstrap: 200,
            cell_m: 0.2,
            surface_quantile: 0.9,
            min_height_m: 0.4,
            min_canopy_points: 2000,
            min_half_width_m: 0.12,
            max_half_width_m: 2.0,
        }
    }
}

impl UnseenParams {
    /// Checks ranges; messages name the parameter.
    pub fn check(&self) -> Result<()> {
        let pos = check::positive;
        pos("unseen.scale_factor", self.scale_factor)?;
        pos("unseen.shape", self.shape)?;
        pos("unseen.path_factor", self.path_factor)?;
        pos("unseen.detected_scale", self.detected_scale)?;
        pos("unseen.detected_shape", self.detected_shape)?;
        if !(self.detected_quantile > 0.0 && self.detected_quantile <= 1.0) {
            return Err(Error::param(
                "unseen.detected_quantile",
                "must be in (0, 1]",
            ));
        }
        if self.views_needed == 0 || self.views_needed > self.views {
            return Err(Error::param(
                "unseen.views_needed",
                format!(
                    "must be in 1..=unseen.views ({}), got {}",
                    self.views, self.views_needed
                ),
            ));
        }
        pos("unseen.cell_m", self.cell_m)?;
        pos("unseen.min_half_width_m", self.min_half_width_m)?;
        pos("unseen.max_half_width_m", self.max_half_width_m)?;
        for (n, v) in [
            ("unseen.ray_quantile", self.ray_quantile),
            ("unseen.band_start", self.band_start),
        ] {
            if !(0.0..1.0).contains(&v) {
                return Err(Error::param(n, format!("must be in [0, 1), got {v}")));
            }
        }
        if !(self.deep_weight.is_finite() && self.deep_weight >= 0.0) {
            return Err(Error::param("unseen.deep_weight", "must be ≥ 0"));
        }
        if !(self.surface_quantile > 0.0 && self.surface_quantile <= 1.0) {
            return Err(Error::param("unseen.surface_quantile", "must be in (0, 1]"));
        }
        if !(self.model_sd.is_finite() && self.model_sd >= 0.0) {
            return Err(Error::param("unseen.model_sd", "must be ≥ 0"));
        }
        if !(self.min_height_m.is_finite() && self.min_height_m >= 0.0) {
            return Err(Error::param("unseen.min_height_m", "must be ≥ 0"));
        }
        if self.max_points < self.min_canopy_points {
            return Err(Error::param(
                "unseen.max_points",
                format!(
                    "must be at least unseen.min_canopy_points ({})",
                    self.min_canopy_points
                ),
            ));
        }
        if self.bootstrap < 20 {
            return Err(Error::param("unseen.bootstrap", "at least 20 replicates"));
        }
        Ok(())
    }
}

/// The normal quantile of the 95 % whole-mass interval: `mass_total_hi_kg` = total·exp(z·s) with
/// s the log standard deviation, so a calibration can read s back (`calibrate::weights`).
pub const INTERVAL_Z: f64 = 1.96;

/// The note of every block when the model is switched off (`unseen.enabled = false`).
pub const MODEL_OFF: &str = "unseen model switched off";

/// A block's whole-crop estimate.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct UnseenEstimate {
    /// Estimated mass of all apples, seen or not, kg (None: not modelled, see `note`).
    pub mass_total_kg: Option<f64>,
    /// Lower end of its 95 % interval, kg.
    pub mass_total_lo_kg: Option<f64>,
    /// Upper end of its 95 % interval, kg.
    pub mass_total_hi_kg: Option<f64>,
    /// Estimated number of apples, seen or not.
    pub apples_total: Option<f64>,
    /// Detected mass over estimated whole mass (0–1).
    pub seen_share: Option<f64>,
    /// The block's ray depth ℓ (the `ray_quantile` quantile of the depths at which the camera's
    /// rays stopped in the canopy), metres.
    pub ray_depth_m: Option<f64>,
    /// Why there is no estimate (empty when there is one).
    pub note: String,
}

impl UnseenEstimate {
    /// No estimate, for the reason `note`.
    pub fn none(note: &str) -> Self {
        UnseenEstimate {
            note: note.to_string(),
            ..Default::default()
        }
    }
}

/// One detected apple as the estimate sees it: mass (kg), front depth (m), detection
/// probability.
#[derive(Debug, Clone, Copy)]
struct Seen {
    mass_kg: f64,
    depth_m: f64,
    p: f64,
}

/// Whole mass and count of a block from its detected apples: Horvitz–Thompson above the
/// half-detection depth `half`, plus the deep fruit (the band's HT mass per metre of depth,
/// weighted, over the canopy depth `deep_m` below `half`).
fn whole(items: &[Seen], half: f64, deep_m: f64, p: &UnseenParams) -> (f64, f64) {
    let band0 = p.band_start * half;
    let (mut mass, mut count, mut band_mass, mut band_count) = (0.0, 0.0, 0.0, 0.0);
    for s in items {
        if s.depth_m < half {
            mass += s.mass_kg / s.p;
            count += 1.0 / s.p;
            if s.depth_m >= band0 {
                band_mass += s.mass_kg / s.p;
                band_count += 1.0 / s.p;
            }
        }
    }
    let width = (half - band0).max(1e-6);
    let deep = p.deep_weight * deep_m / width;
    (mass + deep * band_mass, count + deep * band_count)
}

/// The block's detection function of the configured kind from its canopy point depths and the
/// detected apples' front depths.
fn detection_function(
    depths: Vec<f64>,
    apple_depths: &[f64],
    p: &UnseenParams,
) -> DetectionFunction {
    match p.detection {
        DetectionModel::Detections => DetectionFunction::from_detections(
            depths,
            apple_depths,
            p.detected_quantile,
            p.detected_scale,
            p.detected_shape,
        ),
        DetectionModel::Views => {
            DetectionFunction::views(depths, p.views, p.views_needed, p.path_factor)
        }
        DetectionModel::Depth => {
            DetectionFunction::new(depths, p.ray_quantile, p.scale_factor, p.shape)
        }
    }
}

/// Estimates a block's whole crop from its point sample and detected apples (`density` in
/// kg/m³; `seed` seeds the bootstrap).
pub fn estimate_block(
    sample: &[[f64; 3]],
    apples: &[Apple],
    density_kg_m3: f64,
    p: &UnseenParams,
    seed: u64,
) -> UnseenEstimate {
    let hedge = match Hedge::from_sample(sample, p) {
        Ok(h) => h,
        Err(e) => return UnseenEstimate::none(e.note()),
    };
    if apples.is_empty() {
        return UnseenEstimate::none("no detected apples");
    }
    // apples outside every surface cell count as at the surface
    let depths: Vec<f64> = apples
        .iter()
        .map(|a| hedge.front_depth(a.centre, a.radius).unwrap_or(0.0))
        .collect();
    let f = detection_function(hedge.point_depths.clone(), &depths, p);
    if f.is_degenerate() {
        return UnseenEstimate::none("canopy too thin to model");
    }
    let items: Vec<Seen> = apples
        .iter()
        .zip(&depths)
        .map(|(a, &d)| Seen {
            mass_kg: 4.0 / 3.0 * std::f64::consts::PI * a.radius.powi(3) * density_kg_m3,
            depth_m: d,
            p: f.p(d),
        })
        .collect();
    let mean_r = apples.iter().map(|a| a.radius).sum::<f64>() / apples.len() as f64;
    let half = f.half_depth_m();
    let deep_m = (hedge.half_width_m - mean_r - half).max(0.0);
    let seen: f64 = items.iter().map(|s| s.mass_kg).sum();
    let (total, count) = whole(&items, half, deep_m, p);
    let total = total.max(seen);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = items.len();
    let mut resample = Vec::with_capacity(n);
    let reps: Vec<f64> = (0..p.bootstrap)
        .map(|_| {
            resample.clear();
            resample.extend((0..n).map(|_| items[rng.gen_range(0..n)]));
            whole(&resample, half, deep_m, p).0
        })
        .collect();
    let mean = reps.iter().sum::<f64>() / reps.len() as f64;
    let var = reps.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (reps.len() - 1) as f64;
    let cv = var.sqrt() / total;
    let sd_log = (cv * cv + p.model_sd * p.model_sd).sqrt();
    UnseenEstimate {
        mass_total_kg: Some(total),
        mass_total_lo_kg: Some((total * (-INTERVAL_Z * sd_log).exp()).max(seen)),
        mass_total_hi_kg: Some(total * (INTERVAL_Z * sd_log).exp()),
        apples_total: Some(count.max(n as f64)),
        seen_share: Some(seen / total),
        ray_depth_m: Some(f.ray_depth_m(p.ray_quantile)),
        note: String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn apple(x: f64, y: f64, z: f64) -> Apple {
        Apple {
            centre: [x, y, z],
            radius: 0.04,
            pass: 1,
            inliers: 50,
            rms: 0.002,
        }
    }

    #[test]
    fn blocks_without_canopy_or_apples_get_a_reason_not_a_number() {
        let p = UnseenParams::default();
        let none = estimate_block(&[], &[apple(0.0, 0.0, 1.0)], 1460.0, &p, 1);
        assert_eq!(none.mass_total_kg, None);
        assert_eq!(none.note, "no canopy points");
        // a flat field of points: canopy height 0
        let flat: Vec<[f64; 3]> = (0..10_000)
            .map(|i| [(i % 100) as f64 * 0.05, (i / 100) as f64 * 0.05, 0.0])
            .collect();
        assert_eq!(
            estimate_block(&flat, &[], 1460.0, &p, 1).note,
            "no canopy points"
        );
        assert!(p.check().is_ok());
        assert!(UnseenParams {
            max_points: 100,
            ..Default::default()
        }
        .check()
        .is_err());
        assert!(UnseenParams {
            views_needed: 19,
            ..Default::default()
        }
        .check()
        .is_err());
        assert!(UnseenParams {
            band_start: 1.0,
            ..Default::default()
        }
        .check()
        .is_err());
        for q in [0.0, 1.5, f64::NAN] {
            assert!(UnseenParams {
                detected_quantile: q,
                ..Default::default()
            }
            .check()
            .is_err());
        }
        assert!(UnseenParams {
            detected_scale: 0.0,
            ..Default::default()
        }
        .check()
        .is_err());
    }
}

//! The detection function of one block: the probability that an apple whose front lies `d`
//! metres below the canopy surface is detected, with its scale read from how deep the camera
//! saw into this block's canopy.
//!
//! A photogrammetric point is the first surface a camera ray meets, so the depths of the canopy
//! points below the outer surface are the depths at which rays stopped. Their upper quantile
//! (the depth that a quarter of the rays passed, by default) is the block's ray depth ℓ: deep in a
//! sparse canopy, shallow in a leafy one. The detection function is a distance-sampling key
//! function of depth (Buckland et al.), p(d) = exp(−(d/σ)^b) with scale σ = c·ℓ; c and b are set
//! on synthetic orchards, not fitted to the block (its detections alone cannot tell how much fruit
//! they miss).

/// A block's detection function.
#[derive(Debug, Clone)]
pub struct DetectionFunction {
    /// Canopy point depths below the surface, sorted ascending, metres.
    depths: Vec<f64>,
    /// Scale σ, metres.
    pub scale_m: f64,
    /// Shape b.
    pub shape: f64,
}

impl DetectionFunction {
    /// The detection function of a block from its canopy point depths (metres, any order): scale
    /// `scale_factor` × the `ray_quantile` quantile of the depths, shape `shape`.
    pub fn new(mut depths: Vec<f64>, ray_quantile: f64, scale_factor: f64, shape: f64) -> Self {
        depths.retain(|d| d.is_finite());
        depths.sort_by(|a, b| a.total_cmp(b));
        let mut f = DetectionFunction {
            depths,
            scale_m: 0.0,
            shape,
        };
        f.scale_m = scale_factor * f.ray_depth_m(ray_quantile);
        f
    }

    /// Share of canopy points deeper than `d` metres (1 at d ≤ 0; 0 with no points).
    pub fn survival(&self, d: f64) -> f64 {
        if self.depths.is_empty() {
            return 0.0;
        }
        if d <= 0.0 {
            return 1.0;
        }
        let below = self.depths.partition_point(|&x| x <= d);
        (self.depths.len() - below) as f64 / self.depths.len() as f64
    }

    /// The `q` quantile (0–1) of the depths at which rays stopped, metres (0 with no points).
    pub fn ray_depth_m(&self, q: f64) -> f64 {
        if self.depths.is_empty() {
            return 0.0;
        }
        let i = ((self.depths.len() - 1) as f64 * q.clamp(0.0, 1.0)).round() as usize;
        self.depths[i]
    }

    /// Detection probability of an apple whose front is `d` metres below the surface.
    pub fn p(&self, d: f64) -> f64 {
        if self.scale_m <= 0.0 {
            return if d <= 0.0 { 1.0 } else { 0.0 };
        }
        (-(d.max(0.0) / self.scale_m).powf(self.shape)).exp()
    }

    /// Depth where p falls to one half, metres: the deepest depth whose detections are trusted.
    pub fn half_depth_m(&self) -> f64 {
        self.scale_m * std::f64::consts::LN_2.powf(1.0 / self.shape)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exponential_ray_depths_give_the_known_detection_function() {
        // ray depths of a uniform leaf layer with extinction 20 /m: quantiles of Exp(20)
        let n = 10_000;
        let depths: Vec<f64> = (0..n)
            .map(|i| -(1.0 - (i as f64 + 0.5) / n as f64).ln() / 20.0)
            .collect();
        let f = DetectionFunction::new(depths, 0.75, 0.5, 1.0);
        for d in [0.0, 0.02, 0.05, 0.1] {
            assert!((f.survival(d) - (-20.0 * d).exp()).abs() < 0.002, "S({d})");
        }
        // the 75 % quantile of Exp(20) is ln 4 / 20 = 0.0693 m; σ = 0.5 × that
        let sigma = 0.5 * 4f64.ln() / 20.0;
        assert!((f.scale_m - sigma).abs() < 1e-3, "{}", f.scale_m);
        assert!((f.p(0.05) - (-0.05 / sigma).exp()).abs() < 0.01);
        assert!((f.p(f.half_depth_m()) - 0.5).abs() < 1e-9);
        assert_eq!(f.p(-0.01), 1.0);
        assert_eq!(DetectionFunction::new(vec![], 0.75, 1.0, 1.0).p(0.1), 0.0);
    }
}

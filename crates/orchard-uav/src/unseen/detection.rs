//! The detection function of one block: the probability that an apple whose front lies `d`
//! metres below the canopy surface is detected, read from how deep the camera saw into this
//! block's canopy.
//!
//! A photogrammetric point is the first surface a camera ray meets, so the depths of the canopy
//! points below the outer surface are the depths at which rays stopped: their survival S(d), the
//! share of points deeper than d, is the chance that a ray of the reconstruction got through the
//! leaves to depth d (Beer–Lambert gap probability, measured rather than assumed).
//!
//! Two key functions of depth (distance sampling, Buckland et al.):
//!
//! - **views**: a point of the cloud needs several images that see it, so an apple
//!   is detected when at least m of the N oblique views from the alleys have a clear slant path
//!   to it. A slant path to depth d crosses as many leaves as a reconstruction ray to depth k·d
//!   (k, the path factor, > 1: the views are more oblique than the average ray), so each view is
//!   clear with probability g = S(k·d), and p(d) = P(Binomial(N, g) ≥ m). Where g falls below
//!   about m/N, p falls off a cliff, and the cliff sits wherever this block's survival curve puts
//!   it: shallow in a leafy canopy, deep in an open one.
//! - **depth** (the default): p(d) = exp(−(d/σ)^b) with scale σ = c·ℓ, ℓ the block's ray depth (an upper
//!   quantile of the point depths). Its shape is the same in every block, only its scale moves.
//! - **detections**: the same key exp(−(d/σ)^b), with its scale read from the detected apples
//!   instead of the leaves: σ = c·q, q an upper quantile of the detected apples' front depths
//!   (where the count of detections with depth falls off). The canopy then only says how deep the
//!   fruit zone reaches.
//!
//! N, m, k (or c, b) are set on synthetic orchards, not fitted to the block: its detections alone
//! cannot tell how much fruit they miss.

use serde::{Deserialize, Serialize};

/// Which key function of depth a block's detection follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum DetectionModel {
    /// At least m of N slant views clear: p(d) = P(Binomial(N, S(k·d)) ≥ m).
    Views,
    /// p(d) = exp(−(d/σ)^b), σ = c × the ray depth.
    #[default]
    Depth,
    /// p(d) = exp(−(d/σ)^b), σ = c × an upper quantile of the detected apples' depths.
    Detections,
}

/// Smallest scale of the `detections` function, metres: when nearly every detected apple sits at
/// the surface, depths below this resolution say nothing about the fall-off.
pub const MIN_DETECTED_SCALE_M: f64 = 0.005;

/// The key function with its block-level constants.
#[derive(Debug, Clone, Copy)]
enum Key {
    /// Scale σ (metres) and shape b.
    Depth { scale_m: f64, shape: f64 },
    /// Views N, views needed m, path factor k.
    Views { views: u32, needed: u32, path: f64 },
}

/// A block's detection function.
#[derive(Debug, Clone)]
pub struct DetectionFunction {
    /// Canopy point depths below the surface, sorted ascending, metres.
    depths: Vec<f64>,
    key: Key,
}

/// P(Binomial(n, g) ≥ m), the chance that at least m of n views, each clear with probability
/// g, are clear.
pub fn at_least(n: u32, m: u32, g: f64) -> f64 {
    let g = g.clamp(0.0, 1.0);
    if m == 0 {
        return 1.0;
    }
    if m > n {
        return 0.0;
    }
    // 1 − Σ_{i<m} C(n, i) gⁱ (1 − g)ⁿ⁻ⁱ
    let mut below = 0.0;
    let mut choose = 1.0;
    for i in 0..m {
        below += choose * g.powi(i as i32) * (1.0 - g).powi((n - i) as i32);
        choose *= (n - i) as f64 / (i + 1) as f64;
    }
    (1.0 - below).clamp(0.0, 1.0)
}

impl DetectionFunction {
    /// The detection function of a block from its canopy point depths (metres, any order): scale
    /// `scale_factor` × the `ray_quantile` quantile of the depths, shape `shape`.
    pub fn new(mut depths: Vec<f64>, ray_quantile: f64, scale_factor: f64, shape: f64) -> Self {
        depths.retain(|d| d.is_finite());
        depths.sort_unstable_by(|a, b| a.total_cmp(b));
        let mut f = DetectionFunction {
            depths,
            key: Key::Depth {
                scale_m: 0.0,
                shape,
            },
        };
        f.key = Key::Depth {
            scale_m: scale_factor * f.ray_depth_m(ray_quantile),
            shape,
        };
        f
    }

    /// The detection function of a block whose scale comes from its detected apples: the canopy
    /// point depths (metres, any order; for the ray depth and survival), the detected apples'
    /// front depths (metres), scale `scale_factor` × their `quantile` quantile (at least
    /// [`MIN_DETECTED_SCALE_M`]), shape `shape`.
    pub fn from_detections(
        canopy_depths: Vec<f64>,
        apple_depths: &[f64],
        quantile: f64,
        scale_factor: f64,
        shape: f64,
    ) -> Self {
        let mut f = DetectionFunction::new(canopy_depths, 0.0, scale_factor, shape);
        let mut d: Vec<f64> = apple_depths
            .iter()
            .copied()
            .filter(|x| x.is_finite())
            .collect();
        d.sort_unstable_by(|a, b| a.total_cmp(b));
        let q = match d.len() {
            0 => 0.0,
            n => {
                // linear interpolation between order statistics (numpy's default quantile)
                let pos = (n - 1) as f64 * quantile.clamp(0.0, 1.0);
                let (i, t) = (pos.floor() as usize, pos.fract());
                d[i] + t * (d[(i + 1).min(n - 1)] - d[i])
            }
        };
        f.key = Key::Depth {
            scale_m: (scale_factor * q).max(MIN_DETECTED_SCALE_M),
            shape,
        };
        f
    }

    /// The "m of N views clear" detection function of a block from its canopy point depths
    /// (metres, any order): `views` slant views, `needed` of them clear, path factor `path`.
    pub fn views(mut depths: Vec<f64>, views: u32, needed: u32, path: f64) -> Self {
        depths.retain(|d| d.is_finite());
        depths.sort_unstable_by(|a, b| a.total_cmp(b));
        DetectionFunction {
            depths,
            key: Key::Views {
                views,
                needed,
                path,
            },
        }
    }

    /// True when the function cannot tell depths apart (no canopy depth to read): every apple
    /// below the surface would count as unseeable.
    pub fn is_degenerate(&self) -> bool {
        match self.key {
            Key::Depth { scale_m, .. } => scale_m <= 0.0,
            Key::Views { .. } => self.depths.last().is_none_or(|&d| d <= 0.0),
        }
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
        match self.key {
            Key::Depth { scale_m, shape } => {
                if scale_m <= 0.0 {
                    return if d <= 0.0 { 1.0 } else { 0.0 };
                }
                (-(d.max(0.0) / scale_m).powf(shape)).exp()
            }
            Key::Views {
                views,
                needed,
                path,
            } => at_least(views, needed, self.survival(path * d.max(0.0))),
        }
    }

    /// Depth where p falls to one half, metres: the deepest depth whose detections are trusted.
    pub fn half_depth_m(&self) -> f64 {
        match self.key {
            Key::Depth { scale_m, shape } => scale_m * std::f64::consts::LN_2.powf(1.0 / shape),
            Key::Views { path, .. } => {
                // p falls with depth: bisect between the surface and where no ray got through
                let (mut lo, mut hi) = (0.0, self.depths.last().map_or(0.0, |d| d / path));
                if self.p(hi) >= 0.5 {
                    return hi;
                }
                for _ in 0..50 {
                    let mid = 0.5 * (lo + hi);
                    if self.p(mid) >= 0.5 {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                lo
            }
        }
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
        let half = sigma * std::f64::consts::LN_2;
        assert!(
            (f.half_depth_m() - half).abs() < 1e-3,
            "{}",
            f.half_depth_m()
        );
        assert!((f.p(0.05) - (-0.05 / sigma).exp()).abs() < 0.01);
        assert!((f.p(f.half_depth_m()) - 0.5).abs() < 1e-9);
        assert_eq!(f.p(-0.01), 1.0);
        assert_eq!(DetectionFunction::new(vec![], 0.75, 1.0, 1.0).p(0.1), 0.0);
    }

    #[test]
    fn at_least_m_of_n_is_the_binomial_tail() {
        for g in [0.0, 0.1, 0.37, 0.8, 1.0] {
            // 2 of 3: 3g²(1 − g) + g³
            let want = 3.0 * g * g * (1.0 - g) + g * g * g;
            assert!((at_least(3, 2, g) - want).abs() < 1e-12, "g {g}");
            assert!((at_least(4, 1, g) - (1.0 - (1.0f64 - g).powi(4))).abs() < 1e-12);
        }
        assert_eq!(at_least(5, 0, 0.2), 1.0);
        assert_eq!(at_least(2, 3, 0.9), 0.0);
    }

    #[test]
    fn views_through_a_known_leaf_layer_give_the_known_detection_function() {
        // a uniform leaf layer of extinction 20 /m: S(d) = exp(−20 d)
        let kappa = 20.0;
        let n = 20_000;
        let depths: Vec<f64> = (0..n)
            .map(|i| -(1.0 - (i as f64 + 0.5) / n as f64).ln() / kappa)
            .collect();
        let (views, needed, path) = (18, 2, 2.0);
        let f = DetectionFunction::views(depths, views, needed, path);
        assert!(!f.is_degenerate());
        for d in [0.0, 0.01, 0.02, 0.04, 0.08] {
            let want = at_least(views, needed, (-kappa * path * d).exp());
            assert!(
                (f.p(d) - want).abs() < 0.01,
                "p({d}) {} want {want}",
                f.p(d)
            );
        }
        // a cliff: near 1 at the surface, near 0 a few centimetres deeper
        assert!(
            f.p(0.02) > 0.9 && f.p(0.12) < 0.05,
            "{} {}",
            f.p(0.02),
            f.p(0.12)
        );
        // the half depth solves P(Bin(18, e^(−κkd)) ≥ 2) = 1/2
        let half = f.half_depth_m();
        let g = (-kappa * path * half).exp();
        assert!(
            (at_least(views, needed, g) - 0.5).abs() < 0.01,
            "half {half}, g {g}"
        );
        // a leafier layer (twice the extinction) puts the cliff at half the depth
        let leafy: Vec<f64> = (0..n)
            .map(|i| -(1.0 - (i as f64 + 0.5) / n as f64).ln() / (2.0 * kappa))
            .collect();
        let g2 = DetectionFunction::views(leafy, views, needed, path).half_depth_m();
        assert!((g2 - 0.5 * half).abs() < 0.002, "{g2} vs {half}");
        assert!(DetectionFunction::views(vec![], 18, 2, 2.0).is_degenerate());
    }

    #[test]
    fn detections_set_the_scale_from_their_own_depths() {
        // detected fronts evenly from 0 to 10 cm: the 80 % quantile is 8 cm, σ = 1.25 × 8 cm
        let apples: Vec<f64> = (0..=100).map(|i| i as f64 * 0.001).collect();
        let leaves: Vec<f64> = (0..1000).map(|i| i as f64 * 0.0003).collect();
        let f = DetectionFunction::from_detections(leaves.clone(), &apples, 0.8, 1.25, 1.5);
        let sigma = 0.1;
        assert!((f.p(sigma) - (-1f64).exp()).abs() < 1e-9, "{}", f.p(sigma));
        let half = sigma * std::f64::consts::LN_2.powf(1.0 / 1.5);
        assert!((f.half_depth_m() - half).abs() < 1e-9);
        assert!((f.p(half) - 0.5).abs() < 1e-9);
        assert_eq!(f.p(0.0), 1.0);
        // the leaves still give the ray depth
        assert!((f.ray_depth_m(0.5) - leaves[500]).abs() < 1e-12);
        // twice as deep detections: twice the scale, whatever the leaves
        let deeper: Vec<f64> = apples.iter().map(|d| 2.0 * d).collect();
        let g = DetectionFunction::from_detections(leaves, &deeper, 0.8, 1.25, 1.5);
        assert!((g.half_depth_m() - 2.0 * half).abs() < 1e-9);
        // every apple at the surface: the scale stops at the depth resolution
        let flat = DetectionFunction::from_detections(vec![0.1], &[0.0; 20], 0.8, 1.25, 1.5);
        assert!(!flat.is_degenerate());
        assert!((flat.p(MIN_DETECTED_SCALE_M) - (-1f64).exp()).abs() < 1e-9);
    }
}

//! The per-block variance of a calibration on the whole-crop estimate (`--predictor
//! mass_total_kg`), and the weighted fit and prediction interval it gives.
//!
//! `mass_total_kg` comes with its own 95 % interval ([`crate::unseen`]: log-normal, upper end
//! `mass_total_hi_kg` = x·exp(z·s) with z = [`crate::unseen::INTERVAL_Z`]), so every block says
//! how sure its estimate is, and its error is relative: a block twice as large misses twice as
//! many kilograms. A calibration on it models the harvest of block i as
//!
//! ```text
//! H_i = x_iᵀβ + e_i,   Var(e_i) = σ²·v_i,   v_i = (m_i·s_i)²,   s_i = ln(hi_i / m_i) / z
//! ```
//!
//! with m_i the block's `mass_total_kg`, s_i its relative standard deviation and σ² an unknown
//! scale (1 if the unseen intervals were exact; it is estimated, since they need not be).
//! Weighted least squares with weights 1/v_i is ordinary least squares on every row divided by
//! √v_i, so [`super::stats::ols`] fits it: `(XᵀWX)⁻¹` and σ̂² = Σ e_i²/v_i / (n − p), on n − p
//! degrees of freedom. For a new block 0 the prediction error H₀ − x₀ᵀβ̂ has variance
//! σ²·(v₀ + x₀ᵀ(XᵀWX)⁻¹x₀) (its own error plus the coefficients' error, independent), and
//! σ̂²(n − p)/σ² is χ²(n − p) independent of both, so
//!
//! ```text
//! (H₀ − x₀ᵀβ̂) / (σ̂·sqrt(v₀ + x₀ᵀ(XᵀWX)⁻¹x₀))  ~  t(n − p)
//! ```
//!
//! and the prediction interval is x₀ᵀβ̂ ± t(1 − α/2, n − p)·σ̂·sqrt(v₀ + x₀ᵀ(XᵀWX)⁻¹x₀).
//! Through the origin (x = m) this is β̂·m₀ ± t(n − 1)·σ̂·m₀·sqrt(s₀² + 1/Σ s_i⁻²), with
//! β̂ = Σ(H_i/m_i)·s_i⁻² / Σ s_i⁻² (the ratios harvest / estimate, averaged with weights 1/s²):
//! the slope's uncertainty from n blocks (1/Σ s_i⁻², with Student's t on n − 1 degrees of
//! freedom) and the block's own model uncertainty (s₀²). From 3 weighed blocks with s ≈ 0.2 the
//! half-width is about 4.30 × 0.23 × σ̂ of the prediction.
//!
//! Assumptions: the relative errors of the blocks are independent and normal, and the unseen
//! intervals rank the blocks' uncertainties right up to the common scale σ. A block whose
//! interval is missing or degenerate (s not positive) leaves the whole group unweighted, as a
//! calibration on `mass_kg` is.

use super::input::Pair;
use super::model::Target;
use nalgebra::DMatrix;

/// The `variance` of a weighted model in `calibration.toml`: the per-block variance is
/// σ²·(estimate·s)², s read from [`HI_COLUMN`].
pub const UNSEEN_INTERVAL: &str = "mass_total_interval";

/// The estimates column holding the upper end of a block's whole-mass interval.
pub const HI_COLUMN: &str = "mass_total_hi_kg";

/// Relative standard deviation s of a whole-mass estimate `m` (kg) from the upper end `hi` (kg)
/// of its 95 % interval; `None` unless both are positive and finite with `hi > m`.
pub fn relative_sd(m: f64, hi: f64) -> Option<f64> {
    (m.is_finite() && hi.is_finite() && m > 0.0 && hi > m)
        .then(|| (hi / m).ln() / crate::unseen::INTERVAL_Z)
}

/// The per-block variance factor v = (m·s)² of a block with estimate `m` and interval upper end
/// `hi`, kg².
pub fn block_variance(m: f64, hi: f64) -> Option<f64> {
    relative_sd(m, hi).map(|s| (m * s).powi(2))
}

/// √v_i of every pair of a mass fit on the whole-crop estimate (the factors its rows are
/// divided by), or `None` for an unweighted fit: counts, pairs without an interval
/// (`mass_kg`), or any degenerate interval.
pub fn row_scales(pairs: &[&Pair], target: Target) -> Option<Vec<f64>> {
    if target != Target::Mass {
        return None;
    }
    pairs
        .iter()
        .map(|p| block_variance(p.estimate_kg, p.estimate_hi_kg?).map(f64::sqrt))
        .collect()
}

/// The design and response with row i divided by `scales[i]`.
pub fn scale_rows(x: &DMatrix<f64>, y: &[f64], scales: &[f64]) -> (DMatrix<f64>, Vec<f64>) {
    let mut xw = x.clone();
    for (i, s) in scales.iter().enumerate() {
        xw.row_mut(i).scale_mut(1.0 / s);
    }
    let yw = y.iter().zip(scales).map(|(v, s)| v / s).collect();
    (xw, yw)
}

/// Values of the divided rows (fitted values, leave-one-out predictions) back in kg.
pub fn unscale(values: &[f64], scales: &[f64]) -> Vec<f64> {
    values.iter().zip(scales).map(|(v, s)| v * s).collect()
}

#[cfg(test)]
mod tests {
    use super::super::stats::{ols, student_t_quantile};
    use super::*;

    /// Through the origin from three blocks, the weighted fit and its prediction variance equal
    /// the closed forms of the module docs.
    #[test]
    fn three_blocks_through_the_origin_match_the_closed_form() {
        let m = [100.0, 200.0, 400.0];
        let s = [0.2, 0.25, 0.2];
        let h = [118.0, 214.0, 490.0];
        let scales: Vec<f64> = m.iter().zip(&s).map(|(m, s)| m * s).collect();
        let x = DMatrix::from_column_slice(3, 1, &m);
        let (xw, yw) = scale_rows(&x, &h, &scales);
        let f = ols(&xw, &yw, 0.95).unwrap();
        let w: Vec<f64> = s.iter().map(|s| 1.0 / (s * s)).collect();
        let sw: f64 = w.iter().sum();
        let beta: f64 = (0..3).map(|i| h[i] / m[i] * w[i]).sum::<f64>() / sw;
        assert!((f.coefficients[0] - beta).abs() < 1e-12 * beta);
        let sigma2: f64 = (0..3)
            .map(|i| (h[i] - beta * m[i]).powi(2) / scales[i].powi(2))
            .sum::<f64>()
            / 2.0;
        assert!((f.sigma2 - sigma2).abs() < 1e-9 * sigma2);
        assert_eq!(f.df, 2);
        // (XᵀWX)⁻¹ = 1 / Σ m²/v = 1 / Σ s⁻²
        assert!((f.xtx_inv[0][0] - 1.0 / sw).abs() < 1e-12);
        let t = student_t_quantile(0.975, 2.0).unwrap();
        assert!((f.t_quantile - t).abs() < 1e-12);
        // the fitted values back in kg
        let fitted = unscale(&f.fitted, &scales);
        for i in 0..3 {
            assert!((fitted[i] - beta * m[i]).abs() < 1e-9);
        }
    }

    #[test]
    fn relative_sd_inverts_the_log_normal_interval() {
        let z = crate::unseen::INTERVAL_Z;
        let hi = 150.0 * (z * 0.3f64).exp();
        assert!((relative_sd(150.0, hi).unwrap() - 0.3).abs() < 1e-12);
        assert!((block_variance(150.0, hi).unwrap() - 45.0f64.powi(2)).abs() < 1e-9);
        assert_eq!(relative_sd(150.0, 150.0), None);
        assert_eq!(relative_sd(0.0, 10.0), None);
        assert_eq!(relative_sd(150.0, f64::NAN), None);
    }
}

//! Ordinary least squares for calibration: one or several predictors, with or without an
//! intercept column (the caller builds the design matrix), coefficient confidence intervals,
//! goodness of fit and leave-one-out cross-validation.
//!
//! # Method
//! - The fit solves `min ‖y − Xβ‖²` by a singular value decomposition of `X` after scaling every
//!   column to unit length, so the rank test does not depend on units (kg against a density in
//!   points/m²). A fit is *singular* (an error, never a NaN) when a column is all zeros or the
//!   ratio of the smallest to the largest singular value of the scaled matrix is below
//!   [`SINGULAR_RATIO`], and when there are not more observations than coefficients.
//! - `σ² = SSE / (n − p)`; standard errors are `sqrt(σ² · diag((XᵀX)⁻¹))`; confidence intervals
//!   are `β ± t(1 − α/2, n − p) · se` with the Student t quantile of [`student_t_quantile`].
//! - R² is always the *centred* one, `1 − SSE / Σ(y − ȳ)²`, for models with and without an
//!   intercept alike, so the two can be compared (the uncentred R² that some packages report for
//!   through-origin models, `1 − SSE / Σy²`, is inflated and not comparable). It can be negative
//!   for a through-origin model that fits worse than the mean. Adjusted R² is
//!   `1 − (SSE / (n − p)) / (SST / (n − 1))` with `p` the number of coefficients.
//! - RMSE is `sqrt(SSE / n)` (a description of the errors, not the residual standard error `σ`),
//!   MAE the mean absolute residual, bias the mean of `fitted − observed`.
//! - Leave-one-out cross-validation uses the exact hat-matrix shortcut of linear least squares:
//!   the prediction for observation `i` from the fit without it is `y_i − e_i / (1 − h_ii)`, with
//!   `e_i` the ordinary residual and `h_ii = x_iᵀ(XᵀX)⁻¹x_i` its leverage. This is identical to
//!   refitting `n` times (a unit test checks it against refits). When some `h_ii` is 1 (that
//!   observation alone determines a coefficient, as the x = 19 point of Anscombe's fourth set)
//!   the fit without it is singular: the LOOCV is then undefined and reported as `None`, never
//!   as NaN or infinity. LOOCV R² is `1 − PRESS / Σ(y − ȳ)²`.

use nalgebra::{DMatrix, DVector};
use orchard_core::{Error, Result};

/// Smallest ratio of singular values (of the column-scaled design matrix) accepted as full rank.
pub const SINGULAR_RATIO: f64 = 1e-9;

/// Goodness-of-fit and cross-validation figures of one fit, in the units of the response
/// (kg for masses, apples for counts) where they have units.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Metrics {
    /// Number of observations.
    pub n: usize,
    /// Number of coefficients.
    pub p: usize,
    /// Centred coefficient of determination.
    pub r2: f64,
    /// Adjusted R² (penalised for the number of coefficients).
    pub adj_r2: f64,
    /// Root mean squared residual, `sqrt(SSE / n)`.
    pub rmse: f64,
    /// Mean absolute residual.
    pub mae: f64,
    /// Mean of fitted − observed.
    pub bias: f64,
    /// Residual standard error `sqrt(SSE / (n − p))`.
    pub sigma: f64,
    /// Root mean squared leave-one-out prediction error, `sqrt(PRESS / n)`; `None` when the
    /// leave-one-out fit is undefined (an observation with leverage 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loocv_rmse: Option<f64>,
    /// Leave-one-out R², `1 − PRESS / SST`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loocv_r2: Option<f64>,
    /// Mean absolute leave-one-out prediction error.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loocv_mae: Option<f64>,
    /// Mean of leave-one-out prediction − observed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loocv_bias: Option<f64>,
}

/// The result of [`ols`].
#[derive(Debug, Clone)]
pub struct Fit {
    /// Coefficients, one per design column.
    pub coefficients: Vec<f64>,
    /// Their standard errors.
    pub std_errors: Vec<f64>,
    /// Lower ends of their confidence intervals at the requested level.
    pub ci_lower: Vec<f64>,
    /// Upper ends of their confidence intervals.
    pub ci_upper: Vec<f64>,
    /// `(XᵀX)⁻¹`, row-major `p × p`; with `σ²` it gives the variance of any prediction.
    pub xtx_inv: Vec<Vec<f64>>,
    /// Residual variance `SSE / (n − p)`.
    pub sigma2: f64,
    /// Residual degrees of freedom `n − p`.
    pub df: usize,
    /// The Student t quantile used for the intervals, `t(1 − α/2, df)`.
    pub t_quantile: f64,
    /// Fitted values.
    pub fitted: Vec<f64>,
    /// Leverages `h_ii`.
    pub leverage: Vec<f64>,
    /// Leave-one-out predictions `y_i − e_i / (1 − h_ii)`; `None` when some leverage is 1.
    pub loocv: Option<Vec<f64>>,
    /// Summary figures.
    pub metrics: Metrics,
}

/// Fits `y ≈ Xβ` by least squares. `x` is the design matrix (`n × p`, including an intercept
/// column of ones if one is wanted); `level` the confidence level of the intervals (e.g. 0.95).
/// Errors: non-finite input, `n ≤ p`, or a singular design.
pub fn ols(x: &DMatrix<f64>, y: &[f64], level: f64) -> Result<Fit> {
    let (n, p) = x.shape();
    if y.len() != n {
        return Err(Error::Numeric(format!(
            "design matrix has {n} rows but there are {} observations",
            y.len()
        )));
    }
    if !(level > 0.0 && level < 1.0) {
        return Err(Error::param("level", "must be between 0 and 1"));
    }
    if p == 0 {
        return Err(Error::Numeric("a model needs at least one term".into()));
    }
    if n <= p {
        return Err(Error::Numeric(format!(
            "{n} observations cannot fit {p} coefficients with any residual degrees of freedom \
             (need at least {})",
            p + 1
        )));
    }
    if x.iter().chain(y.iter()).any(|v| !v.is_finite()) {
        return Err(Error::Numeric("non-finite value in the data".into()));
    }
    // Scale columns to unit length.
    let scale: Vec<f64> = (0..p).map(|j| x.column(j).norm()).collect();
    if let Some(j) = scale.iter().position(|&norm| norm == 0.0) {
        return Err(Error::Numeric(format!(
            "singular fit: term {} is zero for every observation",
            j + 1
        )));
    }
    let mut xs = x.clone();
    for (j, norm) in scale.iter().enumerate() {
        xs.column_mut(j).scale_mut(1.0 / norm);
    }
    let svd = xs.clone().svd(true, true);
    let (u, v_t) = match (&svd.u, &svd.v_t) {
        (Some(u), Some(v_t)) => (u, v_t),
        _ => return Err(Error::Numeric("singular value decomposition failed".into())),
    };
    let s = &svd.singular_values;
    let s_max = s.iter().cloned().fold(0.0_f64, f64::max);
    let s_min = s.iter().cloned().fold(f64::INFINITY, f64::min);
    if s_max.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
        || s_min / s_max < SINGULAR_RATIO
    {
        return Err(Error::Numeric(format!(
            "singular fit: the terms are (nearly) collinear (singular value ratio {:.1e})",
            if s_max > 0.0 { s_min / s_max } else { 0.0 }
        )));
    }
    // Only the first p columns of U matter (thin SVD: u is n × p, v_t is p × p).
    let yv = DVector::from_column_slice(y);
    let uty = u.transpose() * &yv;
    let mut beta_s = vec![0.0_f64; p];
    for k in 0..p {
        let c = uty[k] / s[k];
        for j in 0..p {
            beta_s[j] += v_t[(k, j)] * c;
        }
    }
    let coefficients: Vec<f64> = (0..p).map(|j| beta_s[j] / scale[j]).collect();
    // (XᵀX)⁻¹ = D⁻¹ V Σ⁻² Vᵀ D⁻¹.
    let mut xtx_inv = vec![vec![0.0; p]; p];
    for (a, row) in xtx_inv.iter_mut().enumerate() {
        for (b, cell) in row.iter_mut().enumerate() {
            let mut acc = 0.0;
            for k in 0..p {
                acc += v_t[(k, a)] * v_t[(k, b)] / (s[k] * s[k]);
            }
            *cell = acc / (scale[a] * scale[b]);
        }
    }
    let beta = DVector::from_column_slice(&coefficients);
    let fitted_v = x * &beta;
    let fitted: Vec<f64> = fitted_v.iter().copied().collect();
    let leverage: Vec<f64> = (0..n)
        .map(|i| (0..p).map(|k| u[(i, k)] * u[(i, k)]).sum())
        .collect();
    let residuals: Vec<f64> = (0..n).map(|i| y[i] - fitted[i]).collect();
    let loocv: Option<Vec<f64>> = (0..n)
        .map(|i| {
            let one_minus_h = 1.0 - leverage[i];
            (one_minus_h > 1e-10).then(|| y[i] - residuals[i] / one_minus_h)
        })
        .collect();
    let df = n - p;
    let sse: f64 = residuals.iter().map(|e| e * e).sum();
    let sigma2 = sse / df as f64;
    let t_quantile = student_t_quantile(0.5 + level / 2.0, df as f64)?;
    let std_errors: Vec<f64> = (0..p)
        .map(|j| (sigma2 * xtx_inv[j][j]).max(0.0).sqrt())
        .collect();
    let ci_lower = (0..p)
        .map(|j| coefficients[j] - t_quantile * std_errors[j])
        .collect();
    let ci_upper = (0..p)
        .map(|j| coefficients[j] + t_quantile * std_errors[j])
        .collect();
    let metrics = metrics(y, &fitted, loocv.as_deref(), p);
    Ok(Fit {
        coefficients,
        std_errors,
        ci_lower,
        ci_upper,
        xtx_inv,
        sigma2,
        df,
        t_quantile,
        fitted,
        leverage,
        loocv,
        metrics,
    })
}

/// Summary figures of fitted values and leave-one-out predictions against observations `y`
/// for a model with `p` coefficients (see the module docs for the definitions). When all
/// observations are equal (`SST = 0`) R² values are reported as 1 for a perfect fit and 0
/// otherwise, never NaN.
pub fn metrics(y: &[f64], fitted: &[f64], loocv: Option<&[f64]>, p: usize) -> Metrics {
    let n = y.len();
    let nf = n as f64;
    let mean = y.iter().sum::<f64>() / nf;
    let sst: f64 = y.iter().map(|v| (v - mean) * (v - mean)).sum();
    let sse: f64 = y.iter().zip(fitted).map(|(a, b)| (a - b) * (a - b)).sum();
    let press: Option<f64> = loocv.map(|l| y.iter().zip(l).map(|(a, b)| (a - b) * (a - b)).sum());
    let r2_of = |ss: f64| {
        if sst > 0.0 {
            1.0 - ss / sst
        } else if ss == 0.0 {
            1.0
        } else {
            0.0
        }
    };
    let df = n.saturating_sub(p).max(1) as f64;
    let adj_r2 = if sst > 0.0 && n > 1 {
        1.0 - (sse / df) / (sst / (nf - 1.0))
    } else {
        r2_of(sse)
    };
    Metrics {
        n,
        p,
        r2: r2_of(sse),
        adj_r2,
        rmse: (sse / nf).sqrt(),
        mae: y
            .iter()
            .zip(fitted)
            .map(|(a, b)| (a - b).abs())
            .sum::<f64>()
            / nf,
        bias: y.iter().zip(fitted).map(|(a, b)| b - a).sum::<f64>() / nf,
        sigma: (sse / df).sqrt(),
        loocv_rmse: press.map(|s| (s / nf).sqrt()),
        loocv_r2: press.map(r2_of),
        loocv_mae: loocv.map(|l| y.iter().zip(l).map(|(a, b)| (a - b).abs()).sum::<f64>() / nf),
        loocv_bias: loocv.map(|l| y.iter().zip(l).map(|(a, b)| b - a).sum::<f64>() / nf),
    }
}

/// The `p`-quantile of Student's t distribution with `df` degrees of freedom (`df > 0`, may be
/// fractional), by bisection on the CDF [`student_t_cdf`] to machine precision.
///
/// Written here rather than taken from `statrs`: its `StudentsT::inverse_cdf` (0.18) differs
/// from this bisection in the last digits (bit-identical in 6 of 1800 cases, p in 0.8–0.9995,
/// df 1–300; relative difference up to 1.2e-12, and bisection on its CDF matches in 275), and
/// `calibration.toml` records `t_quantile` and the interval ends at full precision, so the
/// swap would change calibrate's outputs. Speed does not matter here: ~80 µs a call, a few
/// calls a run. Tested against the closed forms for 1, 2 and 4 degrees of freedom and tables.
pub fn student_t_quantile(p: f64, df: f64) -> Result<f64> {
    if !(p > 0.0 && p < 1.0 && df > 0.0 && df.is_finite()) {
        return Err(Error::Numeric(format!(
            "t quantile undefined for p = {p}, df = {df}"
        )));
    }
    if p == 0.5 {
        return Ok(0.0);
    }
    if p < 0.5 {
        return Ok(-student_t_quantile(1.0 - p, df)?);
    }
    let mut lo = 0.0_f64;
    let mut hi = 1.0_f64;
    while student_t_cdf(hi, df) < p {
        lo = hi;
        hi *= 2.0;
        if hi > 1e300 {
            return Err(Error::Numeric(format!("t quantile for p = {p} overflows")));
        }
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if student_t_cdf(mid, df) < p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(0.5 * (lo + hi))
}

/// CDF of Student's t distribution with `df` degrees of freedom at `t`:
/// `1 − ½·I_{df/(df+t²)}(df/2, ½)` for `t ≥ 0`, with `I` the regularised incomplete beta.
pub fn student_t_cdf(t: f64, df: f64) -> f64 {
    let x = df / (df + t * t);
    let tail = 0.5 * regularized_beta(x, 0.5 * df, 0.5);
    if t >= 0.0 {
        1.0 - tail
    } else {
        tail
    }
}

/// Regularised incomplete beta function `I_x(a, b)` by Lentz's continued fraction
/// (Numerical Recipes §6.4), using the symmetry `I_x(a,b) = 1 − I_{1−x}(b,a)` where the
/// fraction converges faster.
fn regularized_beta(x: f64, a: f64, b: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln();
    let front = ln_front.exp();
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_cf(x, a, b) / a
    } else {
        1.0 - front * beta_cf(1.0 - x, b, a) / b
    }
}

/// Smallest magnitude the Lentz method lets a denominator take (Numerical Recipes' `FPMIN`).
const TINY: f64 = 1e-300;

/// One term `aa` of a continued fraction by the modified Lentz method: updates `c` and `d`
/// and returns the factor `d · c` the fraction is multiplied by.
fn lentz_step(aa: f64, c: &mut f64, d: &mut f64) -> f64 {
    *d = 1.0 + aa * *d;
    if d.abs() < TINY {
        *d = TINY;
    }
    *c = 1.0 + aa / *c;
    if c.abs() < TINY {
        *c = TINY;
    }
    *d = 1.0 / *d;
    *d * *c
}

/// The continued fraction of the regularised incomplete beta function (Numerical Recipes
/// `betacf`).
fn beta_cf(x: f64, a: f64, b: f64) -> f64 {
    let qab = a + b;
    let qap = a + 1.0;
    let qam = a - 1.0;
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    if d.abs() < TINY {
        d = TINY;
    }
    d = 1.0 / d;
    let mut h = d;
    for m in 1..=500 {
        let m = m as f64;
        let m2 = 2.0 * m;
        let aa = m * (b - m) * x / ((qam + m2) * (a + m2));
        h *= lentz_step(aa, &mut c, &mut d);
        let aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        let del = lentz_step(aa, &mut c, &mut d);
        h *= del;
        if (del - 1.0).abs() < 1e-16 {
            break;
        }
    }
    h
}

/// `ln Γ(x)` for `x > 0` (Lanczos approximation, g = 7, 9 terms; relative error ~1e-15).
fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x)Γ(1−x) = π / sin(πx).
        return (std::f64::consts::PI / (std::f64::consts::PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut acc = C[0];
    for (i, c) in C.iter().enumerate().skip(1) {
        acc += c / (x + i as f64);
    }
    let t = x + G + 0.5;
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + acc.ln()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn design(xs: &[f64], intercept: bool) -> DMatrix<f64> {
        let p = if intercept { 2 } else { 1 };
        DMatrix::from_fn(
            xs.len(),
            p,
            |i, j| {
                if intercept && j == 0 {
                    1.0
                } else {
                    xs[i]
                }
            },
        )
    }

    #[test]
    fn t_quantiles_match_closed_forms_and_tables() {
        for &p in &[0.6, 0.9, 0.975, 0.995] {
            // df = 1: Cauchy, tan(π(p − ½)).
            let exact1 = (std::f64::consts::PI * (p - 0.5)).tan();
            assert!((student_t_quantile(p, 1.0).unwrap() - exact1).abs() < 1e-9 * exact1);
            // df = 2: (2p − 1) / sqrt(2p(1 − p)).
            let exact2 = (2.0 * p - 1.0) / (2.0 * p * (1.0 - p)).sqrt();
            assert!((student_t_quantile(p, 2.0).unwrap() - exact2).abs() < 1e-9 * exact2);
            // df = 4: with α = 4p(1−p), q = cos(⅓ acos(√α))/√α, t = 2·sqrt(q − 1).
            let alpha = 4.0 * p * (1.0 - p);
            let q = ((alpha.sqrt()).acos() / 3.0).cos() / alpha.sqrt();
            let exact4 = 2.0 * (q - 1.0).sqrt();
            assert!((student_t_quantile(p, 4.0).unwrap() - exact4).abs() < 1e-9 * exact4);
        }
        // Table values (two-sided 95 %).
        for &(df, t) in &[
            (3.0, 3.182_446),
            (9.0, 2.262_157),
            (10.0, 2.228_139),
            (30.0, 2.042_272),
            (1e6, 1.959_966),
        ] {
            assert!(
                (student_t_quantile(0.975, df).unwrap() - t).abs() < 2e-6,
                "df {df}"
            );
        }
        assert!((student_t_quantile(0.025, 10.0).unwrap() + 2.228_139).abs() < 2e-6);
        assert!(student_t_quantile(1.0, 3.0).is_err());
        assert!(student_t_quantile(0.9, 0.0).is_err());
    }

    /// Anscombe's quartet (Anscombe 1973): four data sets with the same regression line
    /// y = 3.00 + 0.500 x and R² = 0.67 (to two decimals).
    #[test]
    fn anscombe_quartet() {
        let x123 = [10.0, 8.0, 13.0, 9.0, 11.0, 14.0, 6.0, 4.0, 12.0, 7.0, 5.0];
        let sets: [(&[f64], [f64; 11]); 4] = [
            (
                &x123,
                [
                    8.04, 6.95, 7.58, 8.81, 8.33, 9.96, 7.24, 4.26, 10.84, 4.82, 5.68,
                ],
            ),
            (
                &x123,
                [
                    9.14, 8.14, 8.74, 8.77, 9.26, 8.10, 6.13, 3.10, 9.13, 7.26, 4.74,
                ],
            ),
            (
                &x123,
                [
                    7.46, 6.77, 12.74, 7.11, 7.81, 8.84, 6.08, 5.39, 8.15, 6.42, 5.73,
                ],
            ),
            (
                &[8.0, 8.0, 8.0, 8.0, 8.0, 8.0, 8.0, 19.0, 8.0, 8.0, 8.0],
                [
                    6.58, 5.76, 7.71, 8.84, 8.47, 7.04, 5.25, 12.50, 5.56, 7.91, 6.89,
                ],
            ),
        ];
        for (k, (xs, ys)) in sets.iter().enumerate() {
            let x = design(xs, true);
            let f = ols(&x, ys, 0.95).unwrap();
            assert!((f.coefficients[0] - 3.00).abs() < 0.005, "set {k} a");
            assert!((f.coefficients[1] - 0.500).abs() < 0.0005, "set {k} b");
            assert!((f.metrics.r2 - 0.67).abs() < 0.005, "set {k} r2");
            // Set IV: the single x = 19 point has leverage 1, so leave-one-out is undefined.
            assert_eq!(f.loocv.is_none(), k == 3, "set {k} loocv");
            assert_eq!(f.metrics.loocv_rmse.is_none(), k == 3);
        }
    }

    /// Hand-computed LOOCV on 4 points (x, y) = (1, 1), (2, 3), (3, 3), (4, 5); ȳ = 3,
    /// SST = 4 + 0 + 0 + 4 = 8.
    ///
    /// Through the origin, b = Σxy / Σx². Full fit: Σxy = 1+6+9+20 = 36, Σx² = 30, b = 1.2.
    /// - without point 1: Σxy = 35, Σx² = 29, b = 35/29, prediction 1·35/29 = 1.206897
    /// - without point 2: Σxy = 30, Σx² = 26, b = 15/13, prediction 2·15/13 = 2.307692
    /// - without point 3: Σxy = 27, Σx² = 21, b = 9/7, prediction 3·9/7 = 3.857143
    /// - without point 4: Σxy = 16, Σx² = 14, b = 8/7, prediction 4·8/7 = 4.571429
    ///
    /// Errors 6/29, −9/13, 6/7, −3/7; PRESS = 0.042806 + 0.479290 + 0.734694 + 0.183673
    /// = 1.440463; LOOCV RMSE = sqrt(1.440463 / 4) = 0.600097; LOOCV R² = 1 − 1.440463/8
    /// = 0.819942.
    ///
    /// With an intercept, b = Sxy / Sxx, a = ȳ − b·x̄. Full fit: x̄ = 2.5, Sxx = 5, Sxy = 6,
    /// b = 1.2, a = 0.
    /// - without 1: (2,3),(3,3),(4,5): x̄ = 3, ȳ = 11/3, Sxx = 2, Sxy = 2, b = 1, a = 2/3,
    ///   prediction at x = 1: 5/3
    /// - without 2: (1,1),(3,3),(4,5): x̄ = 8/3, ȳ = 3, Sxx = 14/3, Sxy = 6, b = 9/7,
    ///   a = −3/7, prediction at x = 2: 15/7
    /// - without 3: (1,1),(2,3),(4,5): x̄ = 7/3, ȳ = 3, Sxx = 14/3, Sxy = 6, b = 9/7, a = 0,
    ///   prediction at x = 3: 27/7
    /// - without 4: (1,1),(2,3),(3,3): x̄ = 2, ȳ = 7/3, Sxx = 2, Sxy = 2, b = 1, a = 1/3,
    ///   prediction at x = 4: 13/3
    ///
    /// Errors 2/3, −6/7, 6/7, −2/3; PRESS = 8/9 + 72/49 = 2.358277; LOOCV RMSE = 0.767834;
    /// LOOCV R² = 1 − 2.358277/8 = 0.705215.
    #[test]
    fn loocv_by_hand_on_four_points() {
        let xs = [1.0, 2.0, 3.0, 4.0];
        let ys = [1.0, 3.0, 3.0, 5.0];
        let f = ols(&design(&xs, false), &ys, 0.95).unwrap();
        assert!((f.coefficients[0] - 1.2).abs() < 1e-12);
        let expect = [35.0 / 29.0, 30.0 / 13.0, 27.0 / 7.0, 32.0 / 7.0];
        for (a, b) in f.loocv.as_ref().unwrap().iter().zip(expect) {
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
        assert!((f.metrics.loocv_rmse.unwrap() - 0.600_097).abs() < 1e-6);
        assert!((f.metrics.loocv_r2.unwrap() - 0.819_942).abs() < 1e-6);

        let f = ols(&design(&xs, true), &ys, 0.95).unwrap();
        assert!(f.coefficients[0].abs() < 1e-12 && (f.coefficients[1] - 1.2).abs() < 1e-12);
        let expect = [5.0 / 3.0, 15.0 / 7.0, 27.0 / 7.0, 13.0 / 3.0];
        for (a, b) in f.loocv.as_ref().unwrap().iter().zip(expect) {
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
        assert!((f.metrics.loocv_rmse.unwrap() - 0.767_834).abs() < 1e-6);
        assert!((f.metrics.loocv_r2.unwrap() - 0.705_215).abs() < 1e-6);
    }

    #[test]
    fn through_origin_on_exact_proportional_data() {
        let xs = [120.0, 340.5, 98.25, 410.0, 77.0];
        let ys: Vec<f64> = xs.iter().map(|x| 1.375 * x).collect();
        let f = ols(&design(&xs, false), &ys, 0.95).unwrap();
        assert!((f.coefficients[0] - 1.375).abs() < 1e-13);
        assert!((f.metrics.r2 - 1.0).abs() < 1e-12);
        assert!(f.metrics.rmse < 1e-10 && f.metrics.loocv_rmse.unwrap() < 1e-10);
        assert!((f.ci_upper[0] - f.ci_lower[0]).abs() < 1e-10);
    }

    /// The hat-matrix shortcut against explicit refits without each point, on a multiple
    /// regression with badly scaled columns.
    #[test]
    fn loocv_shortcut_equals_refits() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let n = 15;
        let x = DMatrix::from_fn(n, 3, |_, j| match j {
            0 => 1.0,
            1 => rng.gen_range(100.0..900.0),
            _ => rng.gen_range(0.001..0.01),
        });
        let y: Vec<f64> = (0..n)
            .map(|i| 5.0 + 1.2 * x[(i, 1)] - 3000.0 * x[(i, 2)] + rng.gen_range(-20.0..20.0))
            .collect();
        let f = ols(&x, &y, 0.95).unwrap();
        for i in 0..n {
            let rows: Vec<usize> = (0..n).filter(|&r| r != i).collect();
            let xi = x.select_rows(&rows);
            let yi: Vec<f64> = rows.iter().map(|&r| y[r]).collect();
            let fi = ols(&xi, &yi, 0.95).unwrap();
            let pred: f64 = (0..3).map(|j| x[(i, j)] * fi.coefficients[j]).sum();
            let shortcut = f.loocv.as_ref().unwrap()[i];
            assert!((pred - shortcut).abs() < 1e-8 * pred.abs().max(1.0));
        }
    }

    /// Standard errors against the textbook formulas for simple regression.
    #[test]
    fn standard_errors_match_formulas() {
        let xs = [1.0, 2.0, 4.0, 5.0, 7.0, 8.0];
        let ys = [2.1, 3.9, 8.2, 9.8, 14.5, 15.7];
        let f = ols(&design(&xs, true), &ys, 0.95).unwrap();
        let n = 6.0;
        let mx = xs.iter().sum::<f64>() / n;
        let sxx: f64 = xs.iter().map(|x| (x - mx) * (x - mx)).sum();
        let se_b = (f.sigma2 / sxx).sqrt();
        let se_a = (f.sigma2 * (1.0 / n + mx * mx / sxx)).sqrt();
        assert!((f.std_errors[1] - se_b).abs() < 1e-12);
        assert!((f.std_errors[0] - se_a).abs() < 1e-12);
        let t = student_t_quantile(0.975, 4.0).unwrap();
        assert!((f.ci_upper[1] - (f.coefficients[1] + t * se_b)).abs() < 1e-12);
    }

    #[test]
    fn singular_fits_are_errors_not_nan() {
        // All estimates zero.
        let r = ols(&design(&[0.0, 0.0, 0.0], false), &[1.0, 2.0, 3.0], 0.95);
        assert!(matches!(r, Err(Error::Numeric(ref m)) if m.contains("singular")));
        // All estimates equal with an intercept: collinear with the intercept column.
        let r = ols(
            &design(&[5.0, 5.0, 5.0, 5.0], true),
            &[1.0, 2.0, 3.0, 4.0],
            0.95,
        );
        assert!(matches!(r, Err(Error::Numeric(ref m)) if m.contains("singular")));
        // Too few observations.
        let r = ols(&design(&[1.0, 2.0], true), &[1.0, 2.0], 0.95);
        assert!(r.is_err());
        // Non-finite values.
        let r = ols(
            &design(&[1.0, f64::NAN, 3.0], false),
            &[1.0, 2.0, 3.0],
            0.95,
        );
        assert!(r.is_err());
    }
}

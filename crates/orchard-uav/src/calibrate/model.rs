//! The saved calibration (`calibration.toml`) and applying it to new estimates.
//!
//! A calibration holds, per target (harvest mass in kg, and apple counts when the harvest had
//! them) and per group (`all`, and one per cultivar with `--by cultivar`), every fitted
//! candidate model with its coefficients, their confidence intervals, `(XᵀX)⁻¹`, `σ²` and the
//! metrics, and the name of the chosen one. Applying it evaluates the chosen model; the
//! prediction interval at a new block with design row `x₀` is
//! `ŷ ± t(1 − α/2, n − p) · sqrt(σ² (1 + x₀ᵀ(XᵀX)⁻¹x₀))`, the standard interval for one new
//! observation of a linear model (it assumes the new block behaves like the calibration blocks).
//! A model fitted on the whole-crop estimate with its per-block intervals (`variance =
//! "mass_total_interval"`, see [`super::weights`]) replaces the 1 by the block's own variance
//! factor v₀ = (estimate·s₀)², read from its `mass_total_hi_kg`, and its `(XᵀX)⁻¹` is `(XᵀWX)⁻¹`.
//! Predictions are not clipped at zero: a negative calibrated mass means the estimate lies outside
//! what the model was fitted on, which the caller should see.

use super::stats::Metrics;
use orchard_core::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Version of the `calibration.toml` layout.
pub const FORMAT_VERSION: u32 = 1;

/// What a model predicts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// Harvested mass per block, kg, from the estimated `mass_kg`.
    Mass,
    /// Harvested apple count per block, from the estimated `apples`.
    Apples,
}

impl Target {
    /// The estimates column the model reads (and the stem of the calibrated column names).
    pub fn column(self) -> &'static str {
        match self {
            Target::Mass => "mass_kg",
            Target::Apples => "apples",
        }
    }
}

/// One term (design column) of a model.
#[derive(Debug, Clone, PartialEq)]
pub enum Term {
    /// The constant 1.
    Intercept,
    /// The block estimate (kg or apples).
    Estimate,
    /// A per-block diagnostic column of the estimates, added as is (`canopy_density`).
    Covariate(String),
    /// The estimate times a diagnostic (`estimate*canopy_density`): the share of fruit that is
    /// hidden varies with the diagnostic.
    ScaledCovariate(String),
}

impl Term {
    /// The name used in `calibration.toml`.
    pub fn name(&self) -> String {
        match self {
            Term::Intercept => "intercept".into(),
            Term::Estimate => "estimate".into(),
            Term::Covariate(c) => c.clone(),
            Term::ScaledCovariate(c) => format!("estimate*{c}"),
        }
    }

    /// Parses [`Term::name`].
    pub fn parse(s: &str) -> Result<Term> {
        let s = s.trim();
        Ok(match s {
            "intercept" => Term::Intercept,
            "estimate" => Term::Estimate,
            _ => match s.strip_prefix("estimate*") {
                Some(c) if !c.is_empty() => Term::ScaledCovariate(c.to_string()),
                Some(_) => return Err(Error::Numeric(format!("bad model term `{s}`"))),
                None if !s.is_empty() => Term::Covariate(s.to_string()),
                None => return Err(Error::Numeric("empty model term".into())),
            },
        })
    }

    /// The covariate this term reads, if any.
    pub fn covariate(&self) -> Option<&str> {
        match self {
            Term::Covariate(c) | Term::ScaledCovariate(c) => Some(c),
            _ => None,
        }
    }

    /// The term's value for a block with `estimate` and covariate lookup `cov`.
    pub fn value(&self, estimate: f64, cov: &dyn Fn(&str) -> Option<f64>) -> Result<f64> {
        let get = |c: &str| {
            cov(c)
                .filter(|v| v.is_finite())
                .ok_or_else(|| Error::Numeric(format!("the calibration needs covariate `{c}`")))
        };
        Ok(match self {
            Term::Intercept => 1.0,
            Term::Estimate => estimate,
            Term::Covariate(c) => get(c)?,
            Term::ScaledCovariate(c) => estimate * get(c)?,
        })
    }
}

/// One fitted candidate model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Model {
    /// `origin`, `intercept`, `origin+covariates` or `intercept+covariates`.
    pub name: String,
    /// Term names (see [`Term::name`]), one per coefficient.
    pub terms: Vec<String>,
    /// Coefficients (kg per kg for `estimate`, kg for `intercept`, …).
    pub coefficients: Vec<f64>,
    /// Standard errors of the coefficients.
    pub std_errors: Vec<f64>,
    /// Lower ends of the coefficients' confidence intervals at [`Settings::level`].
    pub ci_lower: Vec<f64>,
    /// Upper ends of the coefficients' confidence intervals.
    pub ci_upper: Vec<f64>,
    /// Residual variance `σ²` (response units squared; for a weighted model the dimensionless
    /// scale of the per-block variances, see `variance`).
    pub sigma2: f64,
    /// Residual degrees of freedom.
    pub df: usize,
    /// `t(1 − α/2, df)` used for every interval of this model.
    pub t_quantile: f64,
    /// `(XᵀX)⁻¹` (`(XᵀWX)⁻¹` for a weighted model), row-major, for prediction intervals.
    pub xtx_inv: Vec<Vec<f64>>,
    /// Fit and leave-one-out figures.
    pub metrics: Metrics,
    /// How the residual variance differs between blocks: absent for one variance for all
    /// blocks; `mass_total_interval` ([`super::weights::UNSEEN_INTERVAL`]) for σ²·(estimate·s)²
    /// with s the relative standard deviation of the block's whole-mass estimate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variance: Option<String>,
}

/// Metrics of the raw (uncalibrated) estimates against the harvest, for comparison.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMetrics {
    /// Root mean squared error of estimate − harvest.
    pub rmse: f64,
    /// Mean absolute error.
    pub mae: f64,
    /// Mean of estimate − harvest (negative: the estimates miss fruit).
    pub bias: f64,
    /// `1 − SSE/SST` taking the estimate itself as the prediction.
    pub r2: f64,
}

/// The models of one group of blocks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroupModels {
    /// `all`, or a cultivar name.
    pub group: String,
    /// Name of the chosen model.
    pub chosen: String,
    /// Why it was chosen, in words.
    pub decision: String,
    /// Raw estimates against the harvest.
    pub raw: RawMetrics,
    /// Every fitted candidate.
    pub models: Vec<Model>,
}

impl GroupModels {
    /// The chosen model.
    pub fn chosen_model(&self) -> Result<&Model> {
        self.models
            .iter()
            .find(|m| m.name == self.chosen)
            .ok_or_else(|| {
                Error::Numeric(format!(
                    "group `{}`: chosen model `{}` is not among its models",
                    self.group, self.chosen
                ))
            })
    }
}

/// All groups of one target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetModels {
    /// The estimates column used as predictor (`mass_kg` or `apples`).
    pub predictor: String,
    /// With per-cultivar models: their LOOCV RMSE against the pooled model's, in words.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub by_cultivar_comparison: Option<String>,
    /// The groups; `all` always comes first.
    pub groups: Vec<GroupModels>,
}

/// Settings the calibration was made with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Settings {
    /// Confidence level of every interval (0.95).
    pub level: f64,
    /// `none` or `cultivar`.
    pub by: String,
    /// Covariates offered to the multiple regression (estimates column names).
    pub covariates: Vec<String>,
    /// `scaled` (estimate × covariate terms) or `additive` (covariate terms).
    pub covariate_terms: String,
    /// `--exclude-row` values.
    pub excluded_rows: Vec<String>,
    /// `--exclude-block` values.
    pub excluded_blocks: Vec<String>,
    /// The pairs left out, as `label:block_id`.
    pub excluded_pairs: Vec<String>,
    /// Number of pairs fitted (all groups together).
    pub pairs_used: usize,
}

/// One input file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputRecord {
    /// `estimates` or `harvest`.
    pub role: String,
    /// The path as given.
    pub path: String,
    /// Label of an estimates file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    /// SHA-256 of the file's bytes, hex.
    pub sha256: String,
    /// Data rows read.
    pub rows: usize,
}

/// Where a calibration came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// `orchard <version>`.
    pub tool: String,
    /// UTC time the calibration was made, ISO 8601.
    pub created_utc: String,
    /// The input files.
    pub inputs: Vec<InputRecord>,
}

/// A saved calibration: what `orchard calibrate` writes and `orchard process --calibration`
/// applies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// Layout version ([`FORMAT_VERSION`]).
    pub format: u32,
    /// Inputs, date, tool version.
    pub provenance: Provenance,
    /// Settings used.
    pub settings: Settings,
    /// Harvested mass models (kg).
    pub mass: TargetModels,
    /// Apple-count models, when the harvest gave counts.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub apples: Option<TargetModels>,
    /// The mass models of every predictor the estimates offer, by leave-one-out error.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub comparison: Vec<super::compare::Comparison>,
}

/// A calibrated value with its prediction interval.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// Calibrated value (kg, or apples).
    pub value: f64,
    /// Lower end of the prediction interval at the calibration's level.
    pub lower: f64,
    /// Upper end of the prediction interval.
    pub upper: f64,
    /// Group whose model was used (`all` or a cultivar).
    pub group: String,
    /// Name of the model used.
    pub model: String,
}

impl Model {
    /// Parsed terms.
    pub fn parsed_terms(&self) -> Result<Vec<Term>> {
        self.terms.iter().map(|t| Term::parse(t)).collect()
    }

    /// Evaluates the model and its prediction interval at one block.
    pub fn predict(&self, estimate: f64, cov: &dyn Fn(&str) -> Option<f64>) -> Result<(f64, f64)> {
        if !estimate.is_finite() {
            return Err(Error::Numeric(format!("estimate {estimate} is not finite")));
        }
        let x0: Vec<f64> = self
            .parsed_terms()?
            .iter()
            .map(|t| t.value(estimate, cov))
            .collect::<Result<_>>()?;
        let value: f64 = x0.iter().zip(&self.coefficients).map(|(a, b)| a * b).sum();
        let mut q = 0.0;
        for (i, xi) in x0.iter().enumerate() {
            for (j, xj) in x0.iter().enumerate() {
                q += xi * self.xtx_inv[i][j] * xj;
            }
        }
        let v0 = self.block_variance(estimate, cov)?;
        let half = self.t_quantile * (self.sigma2 * (v0 + q.max(0.0))).sqrt();
        Ok((value, half))
    }

    /// The variance factor of one new block: 1, or for a weighted model (estimate·s)² from the
    /// block's `mass_total_hi_kg` (an error when the block has no usable interval).
    fn block_variance(&self, estimate: f64, cov: &dyn Fn(&str) -> Option<f64>) -> Result<f64> {
        if self.variance.is_none() {
            return Ok(1.0);
        }
        let hi = super::weights::HI_COLUMN;
        cov(hi)
            .and_then(|h| super::weights::block_variance(estimate, h))
            .ok_or_else(|| {
                Error::Numeric(format!(
                    "the calibration weighs blocks by their whole-mass interval: `{hi}` must be \
                     a number above the estimate {estimate}"
                ))
            })
    }

    /// Checks sizes and finiteness (a hand-edited file must not produce NaN predictions).
    fn validate(&self, where_: &str) -> Result<()> {
        let p = self.terms.len();
        let bad = |m: &str| Error::Numeric(format!("{where_}, model `{}`: {m}", self.name));
        self.parsed_terms()?;
        if p == 0
            || self.coefficients.len() != p
            || self.xtx_inv.len() != p
            || self.xtx_inv.iter().any(|r| r.len() != p)
        {
            return Err(bad("terms, coefficients and xtx_inv sizes disagree"));
        }
        let finite = self
            .coefficients
            .iter()
            .chain(self.xtx_inv.iter().flatten())
            .chain([&self.sigma2, &self.t_quantile])
            .all(|v| v.is_finite());
        if !finite || self.sigma2 < 0.0 || self.t_quantile < 0.0 {
            return Err(bad("non-finite or negative numbers"));
        }
        match self.variance.as_deref() {
            None | Some(super::weights::UNSEEN_INTERVAL) => Ok(()),
            Some(v) => Err(bad(&format!(
                "unknown variance `{v}` (known: {})",
                super::weights::UNSEEN_INTERVAL
            ))),
        }
    }
}

impl Calibration {
    /// Reads and checks a `calibration.toml`.
    pub fn load(path: impl AsRef<Path>) -> Result<Calibration> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let cal: Calibration = toml::from_str(&text)
            .map_err(|e| Error::bad_input(path, format!("not a calibration file: {e}")))?;
        if cal.format != FORMAT_VERSION {
            return Err(Error::bad_input(
                path,
                format!(
                    "calibration format {} is not supported (this version reads {FORMAT_VERSION})",
                    cal.format
                ),
            ));
        }
        for (tname, t) in cal.targets() {
            if t.groups.is_empty() {
                return Err(Error::bad_input(path, format!("`{tname}` has no groups")));
            }
            for g in &t.groups {
                for m in &g.models {
                    m.validate(&format!("{tname}, group `{}`", g.group))
                        .map_err(|e| Error::bad_input(path, e.to_string()))?;
                }
                g.chosen_model()
                    .map_err(|e| Error::bad_input(path, e.to_string()))?;
            }
        }
        Ok(cal)
    }

    /// The calibration as TOML text.
    pub fn to_toml(&self) -> Result<String> {
        toml::to_string(self).map_err(|e| Error::Numeric(format!("cannot write calibration: {e}")))
    }

    fn targets(&self) -> Vec<(&'static str, &TargetModels)> {
        let mut v = vec![("mass", &self.mass)];
        if let Some(a) = &self.apples {
            v.push(("apples", a));
        }
        v
    }

    /// The models of a target, if the calibration has them.
    pub fn target(&self, target: Target) -> Option<&TargetModels> {
        match target {
            Target::Mass => Some(&self.mass),
            Target::Apples => self.apples.as_ref(),
        }
    }

    /// Covariate (estimates column) names the chosen models of `target` read; the caller must
    /// supply these through the lookup passed to [`Calibration::predict`].
    pub fn required_covariates(&self, target: Target) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        if let Some(t) = self.target(target) {
            for g in &t.groups {
                if let Ok(m) = g.chosen_model() {
                    for term in m.parsed_terms().unwrap_or_default() {
                        if let Some(c) = term.covariate() {
                            if !out.iter().any(|o| o == c) {
                                out.push(c.to_string());
                            }
                        }
                    }
                }
            }
        }
        out
    }

    /// The estimates column, beside the predictor and the covariates, that the chosen models of
    /// `target` read: `mass_total_hi_kg` when one of them weighs blocks by their whole-mass
    /// interval.
    pub fn required_interval_column(&self, target: Target) -> Option<&'static str> {
        let t = self.target(target)?;
        t.groups
            .iter()
            .filter_map(|g| g.chosen_model().ok())
            .any(|m| m.variance.is_some())
            .then_some(super::weights::HI_COLUMN)
    }

    /// The group model that applies to a block of `cultivar`: its cultivar's (matched
    /// case-insensitively) with `--by cultivar`, else `all`.
    pub fn group_for(&self, target: Target, cultivar: Option<&str>) -> Result<&GroupModels> {
        let t = self.target(target).ok_or_else(|| {
            Error::Numeric(format!(
                "the calibration has no `{}` models",
                target.column()
            ))
        })?;
        if let Some(c) = cultivar {
            if let Some(g) = t
                .groups
                .iter()
                .find(|g| g.group != "all" && g.group.eq_ignore_ascii_case(c.trim()))
            {
                return Ok(g);
            }
        }
        t.groups
            .iter()
            .find(|g| g.group == "all")
            .or(t.groups.first())
            .ok_or_else(|| Error::Numeric("the calibration has no groups".into()))
    }

    /// Calibrates one block: `estimate` in the predictor's units (kg for [`Target::Mass`]),
    /// `cultivar` for `--by cultivar` calibrations, `covariate(name)` the block's value of a
    /// diagnostic column (see [`Calibration::required_covariates`]). Returns the calibrated value
    /// and its prediction interval at the calibration's level (95 % by default).
    pub fn predict(
        &self,
        target: Target,
        cultivar: Option<&str>,
        estimate: f64,
        covariate: &dyn Fn(&str) -> Option<f64>,
    ) -> Result<Prediction> {
        let g = self.group_for(target, cultivar)?;
        let m = g.chosen_model()?;
        let (value, half) = m.predict(estimate, covariate)?;
        Ok(Prediction {
            value,
            lower: value - half,
            upper: value + half,
            group: g.group.clone(),
            model: m.name.clone(),
        })
    }

    /// Shorthand for [`Calibration::predict`] with [`Target::Mass`]: calibrated block mass, kg.
    pub fn predict_mass(
        &self,
        cultivar: Option<&str>,
        estimate_kg: f64,
        covariate: &dyn Fn(&str) -> Option<f64>,
    ) -> Result<Prediction> {
        self.predict(Target::Mass, cultivar, estimate_kg, covariate)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn terms_round_trip() {
        for t in [
            Term::Intercept,
            Term::Estimate,
            Term::Covariate("red_share".into()),
            Term::ScaledCovariate("canopy_density".into()),
        ] {
            assert_eq!(Term::parse(&t.name()).unwrap(), t);
        }
        assert!(Term::parse("estimate*").is_err());
    }

    #[test]
    fn load_rejects_bad_files() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("c.toml");
        std::fs::write(&p, "format = 1\nnonsense = true\n").unwrap();
        let e = Calibration::load(&p).unwrap_err().to_string();
        assert!(
            e.contains("not a calibration file") && e.contains("c.toml"),
            "{e}"
        );
        assert!(Calibration::load(d.path().join("missing.toml")).is_err());
    }

    #[test]
    fn prediction_interval_of_simple_regression() {
        // y = 2 + 3x fitted on x = 1..4 with σ² = 0.5, df = 2: at x0 = 5,
        // x0ᵀ(XᵀX)⁻¹x0 = 1/n + (x0 − x̄)²/Sxx = 1/4 + 6.25/5 = 1.5.
        let xtx_inv = vec![vec![1.5, -0.5], vec![-0.5, 0.2]];
        let m = Model {
            name: "intercept".into(),
            terms: vec!["intercept".into(), "estimate".into()],
            coefficients: vec![2.0, 3.0],
            std_errors: vec![0.0, 0.0],
            ci_lower: vec![0.0, 0.0],
            ci_upper: vec![0.0, 0.0],
            sigma2: 0.5,
            df: 2,
            t_quantile: 4.302_652_729_911_275,
            xtx_inv,
            metrics: super::super::stats::metrics(&[1.0, 2.0], &[1.0, 2.0], None, 1),
            variance: None,
        };
        let (v, half) = m.predict(5.0, &|_| None).unwrap();
        assert!((v - 17.0).abs() < 1e-12);
        let expect = 4.302_652_729_911_275 * (0.5_f64 * (1.0 + 1.5)).sqrt();
        assert!((half - expect).abs() < 1e-12);
    }

    #[test]
    fn weighted_prediction_interval_carries_the_blocks_own_uncertainty() {
        // through the origin, slope 1.1, (XᵀWX)⁻¹ = 1/Σ s⁻² = 0.0133 (three blocks of s = 0.2),
        // σ² = 0.6: at an estimate of 300 kg whose interval says s₀ = 0.25,
        // half = t(2) · sqrt(0.6 · ((300 · 0.25)² + 300² · 0.0133)).
        let z = crate::unseen::INTERVAL_Z;
        let t = 4.302_652_729_911_275;
        let m = Model {
            name: "origin".into(),
            terms: vec!["estimate".into()],
            coefficients: vec![1.1],
            std_errors: vec![0.0],
            ci_lower: vec![0.0],
            ci_upper: vec![0.0],
            sigma2: 0.6,
            df: 2,
            t_quantile: t,
            xtx_inv: vec![vec![0.04 / 3.0]],
            metrics: super::super::stats::metrics(&[1.0, 2.0], &[1.0, 2.0], None, 1),
            variance: Some(super::super::weights::UNSEEN_INTERVAL.into()),
        };
        let hi = 300.0 * (z * 0.25f64).exp();
        let cov = |c: &str| (c == "mass_total_hi_kg").then_some(hi);
        let (v, half) = m.predict(300.0, &cov).unwrap();
        assert!((v - 330.0).abs() < 1e-9);
        let expect = t * (0.6 * (75.0f64.powi(2) + 300.0f64.powi(2) * 0.04 / 3.0)).sqrt();
        assert!((half - expect).abs() < 1e-9, "{half} {expect}");
        let e = m.predict(300.0, &|_| None).unwrap_err().to_string();
        assert!(e.contains("mass_total_hi_kg"), "{e}");
    }
}

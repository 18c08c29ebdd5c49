//! The comparison of predictors: the same blocks fitted from the detected mass (`mass_kg`),
//! from the unseen-crop model's whole mass (`mass_total_kg`) and, when covariates are given,
//! with them, each judged by its leave-one-out error. It is reported whichever predictor the
//! calibration itself uses, so that a grower sees what the whole-mass estimate buys.

use super::fit::{self, CovariateTerms};
use super::input::{Pair, Predictor};
use super::model::Target;
use orchard_core::Result;
use serde::{Deserialize, Serialize};

/// One predictor and model, fitted on the pooled blocks, with its leave-one-out figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Comparison {
    /// The estimates column (`mass_kg` or `mass_total_kg`).
    pub predictor: String,
    /// The model (`origin`, `intercept`, `origin+covariates`, …).
    pub model: String,
    /// Blocks fitted (the same for every row).
    pub n: usize,
    /// R² of the model's fit (in sample).
    pub r2: f64,
    /// Mean of raw predictor − harvest over mean harvest (negative: the predictor misses fruit).
    pub raw_relative_bias: f64,
    /// Leave-one-out RMSE, kg (None: undefined, one block alone determines the fit).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loocv_rmse_kg: Option<f64>,
    /// Leave-one-out R².
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loocv_r2: Option<f64>,
}

/// Fits every candidate on the used pairs for each predictor that all of them have (the
/// detected mass always; the whole mass when every used block has one). A predictor whose fit
/// fails (all estimates zero, too few blocks) is left out of the table with a warning.
pub fn compare_predictors(
    pairs: &[Pair],
    covariates: &[String],
    terms: CovariateTerms,
    level: f64,
    warnings: &mut Vec<String>,
) -> Result<Vec<Comparison>> {
    let used: Vec<&Pair> = pairs.iter().filter(|p| p.excluded.is_none()).collect();
    let mean_harvest = used.iter().map(|p| p.harvest_kg).sum::<f64>() / used.len().max(1) as f64;
    let mut out = Vec::new();
    for (k, predictor) in [Predictor::MassKg, Predictor::MassTotalKg]
        .into_iter()
        .enumerate()
    {
        let Some(with): Option<Vec<Pair>> = used
            .iter()
            .map(|p| {
                p.masses[k].map(|m| Pair {
                    estimate_kg: m,
                    // the whole mass is fitted as its calibration would be: weighted by its
                    // intervals
                    estimate_hi_kg: if k == 1 { p.total_hi_kg } else { None },
                    ..(*p).clone()
                })
            })
            .collect()
        else {
            continue;
        };
        let refs: Vec<&Pair> = with.iter().collect();
        let mut sets: Vec<&[String]> = vec![&[]];
        if !covariates.is_empty() {
            sets.push(covariates);
        }
        for (s, covs) in sets.into_iter().enumerate() {
            let (g, _, _) = match fit::fit_group("all", &refs, Target::Mass, covs, terms, level) {
                Ok(r) => r,
                Err(e) => {
                    warnings.push(format!(
                        "comparison of predictors: `{}` cannot be fitted: {e}",
                        predictor.column()
                    ));
                    break;
                }
            };
            // the covariate run repeats the one-variable models: keep only its extension
            for m in g.models.iter().skip(if s == 0 { 0 } else { 2 }) {
                out.push(Comparison {
                    predictor: predictor.column().into(),
                    model: m.name.clone(),
                    n: m.metrics.n,
                    r2: m.metrics.r2,
                    raw_relative_bias: g.raw.bias / mean_harvest,
                    loocv_rmse_kg: m.metrics.loocv_rmse,
                    loocv_r2: m.metrics.loocv_r2,
                });
            }
        }
    }
    Ok(out)
}

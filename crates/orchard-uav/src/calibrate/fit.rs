//! Fitting and choosing the calibration models of one group of blocks.
//!
//! # Choice
//! Candidates are judged by their leave-one-out RMSE, the error of predicting a block the model
//! has not seen (the honest number). The through-origin model `harvest = b·estimate` is the
//! simpler one and is kept unless the model with intercept `a + b·estimate` has a strictly lower
//! LOOCV RMSE (beyond floating-point noise, see `beats`). When covariates are given, the chosen one-variable model is extended by one term
//! per covariate (`scaled`: `c·estimate·z`, the hidden share of fruit grows with the diagnostic
//! `z`; `additive`: `c·z`) and the extension is kept only if its LOOCV RMSE is strictly lower
//! again. A candidate whose LOOCV is undefined (leverage 1) cannot be validated and is not
//! chosen, nor is one whose leave-one-out refits keep no residual degree of freedom (the
//! intercept model on 3 blocks: its 2-point refits fit exactly, and choosing it by chance of a
//! small 1-df σ² made 74 % of its prediction intervals cover instead of 95 %).
//!
//! # Weights
//! On the whole-crop estimate (`--predictor mass_total_kg`) every candidate is fitted by weighted
//! least squares, each block's variance proportional to (estimate × its relative standard
//! deviation)², read from its `mass_total_hi_kg` (see [`super::weights`]); the figures (R²,
//! LOOCV) are in kg as for the unweighted fits. Without those intervals, and for `mass_kg` and
//! counts, the fits are unweighted.
//!
//! When pooled estimate files share one harvest (or cover several years of the same trees), a
//! block id occurs once per file; the cross-validation then leaves out a whole block (all its
//! pairs) at a time, by refits, so that a block's twin from another flight cannot predict it.

use super::input::Pair;
use super::model::{GroupModels, Model, RawMetrics, Target, Term};
use super::stats::{ols, Metrics};
use nalgebra::DMatrix;
use orchard_core::{Error, Result};

/// How covariates enter the multiple regression.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CovariateTerms {
    /// `c·estimate·z`: the hidden share scales the estimate (default).
    Scaled,
    /// `c·z`: a fixed amount per unit of the diagnostic.
    Additive,
}

impl CovariateTerms {
    /// The name in `calibration.toml` and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            CovariateTerms::Scaled => "scaled",
            CovariateTerms::Additive => "additive",
        }
    }
}

/// Per-pair results of a group's chosen model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairFit {
    /// Fitted value of the chosen model (kg or apples).
    pub fitted: f64,
    /// Leave-one-out prediction, when defined.
    pub loocv: Option<f64>,
}

/// The estimate and harvest of a pair for `target`.
pub fn xy(p: &Pair, target: Target) -> Option<(f64, f64)> {
    match target {
        Target::Mass => Some((p.estimate_kg, p.harvest_kg)),
        Target::Apples => Some((p.estimate_apples?, p.harvest_apples?)),
    }
}

fn raw_metrics(x: &[f64], y: &[f64]) -> RawMetrics {
    let m: Metrics = super::stats::metrics(y, x, None, 0);
    RawMetrics {
        rmse: m.rmse,
        mae: m.mae,
        bias: m.bias,
        r2: m.r2,
    }
}

struct Candidate {
    model: Model,
    fitted: Vec<f64>,
    loocv: Option<Vec<f64>>,
}

fn fit_terms(
    name: &str,
    terms: &[Term],
    pairs: &[&Pair],
    target: Target,
    covariates: &[String],
    level: f64,
) -> Result<Candidate> {
    let n = pairs.len();
    let p = terms.len();
    let mut x = DMatrix::zeros(n, p);
    let mut y = Vec::with_capacity(n);
    for (i, pair) in pairs.iter().enumerate() {
        let (est, obs) = xy(pair, target).ok_or_else(|| Error::Numeric("missing counts".into()))?;
        y.push(obs);
        let cov = |c: &str| {
            covariates
                .iter()
                .position(|k| k == c)
                .and_then(|k| pair.covariates.get(k).copied())
        };
        for (j, t) in terms.iter().enumerate() {
            x[(i, j)] = t.value(est, &cov)?;
        }
    }
    // on the whole-crop estimate with its intervals: weighted least squares (see `weights`)
    let scales = super::weights::row_scales(pairs, target);
    let (xw, yw) = match &scales {
        Some(s) => super::weights::scale_rows(&x, &y, s),
        None => (x.clone(), y.clone()),
    };
    let f = ols(&xw, &yw, level).map_err(|e| {
        let hint = if terms.iter().any(|t| t.covariate().is_some()) {
            " (is a covariate constant, or a multiple of another term?)"
        } else if terms.contains(&Term::Intercept) {
            " (are all estimates equal?)"
        } else {
            ""
        };
        Error::Numeric(format!("model `{name}`: {e}{hint}"))
    })?;
    let mut f = f;
    let mut cv = leave_one_block_out(&xw, &yw, pairs, level);
    if let Some(s) = &scales {
        // fitted values and leave-one-out predictions back in kg, and the figures from them
        f.fitted = super::weights::unscale(&f.fitted, s);
        f.loocv = f.loocv.map(|l| super::weights::unscale(&l, s));
        cv = cv.map(|c| c.map(|l| super::weights::unscale(&l, s)));
        f.metrics = super::stats::metrics(&y, &f.fitted, f.loocv.as_deref(), p);
    }
    if let Some(cv) = cv {
        f.metrics = super::stats::metrics(&y, &f.fitted, cv.as_deref(), p);
        f.loocv = cv;
    }
    let model = Model {
        name: name.to_string(),
        terms: terms.iter().map(Term::name).collect(),
        coefficients: f.coefficients,
        std_errors: f.std_errors,
        ci_lower: f.ci_lower,
        ci_upper: f.ci_upper,
        sigma2: f.sigma2,
        df: f.df,
        t_quantile: f.t_quantile,
        xtx_inv: f.xtx_inv,
        metrics: f.metrics,
        variance: scales
            .is_some()
            .then(|| super::weights::UNSEEN_INTERVAL.to_string()),
    };
    Ok(Candidate {
        model,
        fitted: f.fitted,
        loocv: f.loocv,
    })
}

/// When a block id occurs more than once (pooled flights over one harvest, or several years of
/// the same trees), leaving out one *pair* would leave its twin in the fit and flatter the model; so the cross-validation then
/// leaves out one *block* (all its pairs) at a time, by refitting. Returns `None` when every
/// block id is unique (the ordinary LOOCV of [`ols`] applies), `Some(None)` when some refit is
/// singular (undefined), else the predictions.
#[allow(clippy::option_option)]
fn leave_one_block_out(
    x: &DMatrix<f64>,
    y: &[f64],
    pairs: &[&Pair],
    level: f64,
) -> Option<Option<Vec<f64>>> {
    let mut ids: Vec<&str> = pairs.iter().map(|p| p.block_id.as_str()).collect();
    ids.sort_unstable();
    if ids.windows(2).all(|w| w[0] != w[1]) {
        return None;
    }
    let mut pred = vec![0.0; y.len()];
    for i in 0..y.len() {
        let id = &pairs[i].block_id;
        let keep: Vec<usize> = (0..y.len()).filter(|&k| &pairs[k].block_id != id).collect();
        let xs = x.select_rows(&keep);
        let ys: Vec<f64> = keep.iter().map(|&k| y[k]).collect();
        let Ok(fit) = ols(&xs, &ys, level) else {
            return Some(None);
        };
        pred[i] = (0..x.ncols())
            .map(|j| x[(i, j)] * fit.coefficients[j])
            .sum();
    }
    Some(Some(pred))
}

/// Whether a model's leave-one-out refits keep a residual degree of freedom (n − 1 > p). When
/// they do not (the intercept model on 3 blocks), every refit passes exactly through its points:
/// its LOOCV error says nothing about the residual spread, and choosing the model by it picks it
/// when its 1-df σ² happens to be small, which makes the prediction intervals too narrow.
pub fn validated(m: &Model) -> bool {
    m.metrics.n >= m.metrics.p + 2
}

/// Whether `a` has a lower LOOCV RMSE than `b`, by more than rounding: the margin is
/// `max(1e-9·b, 1e-12·scale)` with `scale` the RMS of the response, so two exact fits
/// (both LOOCV RMSE ≈ 0) do not pick the more complex one by floating-point noise. A model that
/// leave-one-out cannot validate ([`validated`]) never beats another.
fn beats(a: &Model, b: &Model, scale: f64) -> bool {
    if !validated(a) {
        return false;
    }
    match (a.metrics.loocv_rmse, b.metrics.loocv_rmse) {
        (Some(x), Some(y)) => x < y - (1e-9 * y).max(1e-12 * scale),
        (Some(_), None) => true,
        _ => false,
    }
}

fn fmt_loocv(m: &Model) -> String {
    m.metrics
        .loocv_rmse
        .map(|v| format!("{v:.4}"))
        .unwrap_or_else(|| "undefined".into())
}

/// Fits the candidates of one group and chooses one. `pairs` are the group's included pairs
/// (all with values for `target`); `covariates` the requested names, in the order of
/// [`Pair::covariates`]. Returns the group's models, the per-pair results of the chosen model
/// (in `pairs` order) and warnings.
pub fn fit_group(
    group: &str,
    pairs: &[&Pair],
    target: Target,
    covariates: &[String],
    terms_kind: CovariateTerms,
    level: f64,
) -> Result<(GroupModels, Vec<PairFit>, Vec<String>)> {
    let g = GroupSetup {
        group,
        pairs,
        target,
        covariates,
        level,
    };
    let mut warnings = Vec::new();
    let (x, y): (Vec<f64>, Vec<f64>) = pairs.iter().filter_map(|p| xy(p, target)).unzip();
    if x.len() < 3 {
        return Err(g.err(Error::Mismatch(format!(
            "only {} pair(s); at least 3 are needed",
            x.len()
        ))));
    }
    if x.iter().all(|&v| v == 0.0) {
        return Err(g.err(Error::Numeric(format!(
            "all {} estimates are zero: there is nothing to calibrate (did detection find any \
             apples?)",
            x.len()
        ))));
    }
    let raw = raw_metrics(&x, &y);
    let scale = (y.iter().map(|v| v * v).sum::<f64>() / y.len() as f64).sqrt();
    let origin = g.fit("origin", &[Term::Estimate])?;
    let intercept = g.fit("intercept", &[Term::Intercept, Term::Estimate])?;
    let unit = g.unit();
    let (base, other) = if beats(&intercept.model, &origin.model, scale) {
        (intercept, origin)
    } else {
        (origin, intercept)
    };
    if base.model.metrics.loocv_rmse.is_none() {
        return Err(g.err(Error::Numeric(
            "leave-one-out validation is undefined for both one-variable models (one block \
             alone determines the fit)"
                .into(),
        )));
    }
    let mut decision = format!(
        "{}: LOOCV RMSE {}{unit} vs {} {}{unit}{}",
        base.model.name,
        fmt_loocv(&base.model),
        other.model.name,
        fmt_loocv(&other.model),
        if base.model.name != "origin" {
            ""
        } else if validated(&other.model) {
            " (the simpler model is kept unless the other is better)"
        } else {
            " (too few blocks to validate the intercept model: its leave-one-out refits fit \
             their points exactly)"
        }
    );
    let (cov_candidate, chosen_is_cov) = if covariates.is_empty() {
        (None, false)
    } else {
        covariate_candidate(&g, terms_kind, &base, scale, &mut decision, &mut warnings)?
    };
    let chosen = if chosen_is_cov {
        cov_candidate.as_ref().unwrap_or(&base)
    } else {
        &base
    };
    let per_pair: Vec<PairFit> = (0..pairs.len())
        .map(|i| PairFit {
            fitted: chosen.fitted[i],
            loocv: chosen.loocv.as_ref().map(|l| l[i]),
        })
        .collect();
    let chosen_name = chosen.model.name.clone();
    let mut models = vec![];
    // Stable order in the file: origin, intercept, then the covariate model.
    let (o, i) = if base.model.name == "origin" {
        (base, other)
    } else {
        (other, base)
    };
    models.push(o.model);
    models.push(i.model);
    if let Some(c) = cov_candidate {
        models.push(c.model);
    }
    Ok((
        GroupModels {
            group: group.to_string(),
            chosen: chosen_name,
            decision,
            raw,
            models,
        },
        per_pair,
        warnings,
    ))
}

/// What every candidate model of one group shares.
struct GroupSetup<'a> {
    group: &'a str,
    pairs: &'a [&'a Pair],
    target: Target,
    covariates: &'a [String],
    level: f64,
}

impl GroupSetup<'_> {
    /// `e` prefixed with the target and the group.
    fn err(&self, e: Error) -> Error {
        let group = self.group;
        Error::Numeric(format!(
            "{} calibration, group `{group}`: {e}",
            self.target.column()
        ))
    }

    /// Fits the candidate `name` with `terms` to the group's pairs.
    fn fit(&self, name: &str, terms: &[Term]) -> Result<Candidate> {
        fit_terms(
            name,
            terms,
            self.pairs,
            self.target,
            self.covariates,
            self.level,
        )
        .map_err(|e| self.err(e))
    }

    /// The target's unit as written after a number.
    fn unit(&self) -> &'static str {
        match self.target {
            Target::Mass => " kg",
            Target::Apples => " apples",
        }
    }
}

/// The `base` model plus the covariates, fitted when there are enough pairs (else a warning),
/// and whether it beats `base`; the decision says which is kept.
fn covariate_candidate(
    g: &GroupSetup,
    terms_kind: CovariateTerms,
    base: &Candidate,
    scale: f64,
    decision: &mut String,
    warnings: &mut Vec<String>,
) -> Result<(Option<Candidate>, bool)> {
    let (group, target, covariates, unit) = (g.group, g.target, g.covariates, g.unit());
    let n_pairs = g.pairs.iter().filter_map(|p| xy(p, target)).count();
    let mut chosen_is_cov = false;
    let mut cov_candidate = None;
    let mut terms = base.model.parsed_terms()?;
    for c in covariates {
        terms.push(match terms_kind {
            CovariateTerms::Scaled => Term::ScaledCovariate(c.clone()),
            CovariateTerms::Additive => Term::Covariate(c.clone()),
        });
    }
    let name = format!("{}+covariates", base.model.name);
    if n_pairs <= terms.len() {
        warnings.push(format!(
            "{} calibration, group `{group}`: {} pairs are too few for `{name}` ({} \
             coefficients); covariates not used",
            target.column(),
            n_pairs,
            terms.len()
        ));
    } else {
        let c = g.fit(&name, &terms)?;
        if beats(&c.model, &base.model, scale) {
            decision.push_str(&format!(
                "; covariates ({}) lower the LOOCV RMSE to {}{unit}: kept",
                covariates.join(", "),
                fmt_loocv(&c.model)
            ));
            chosen_is_cov = true;
        } else {
            decision.push_str(&format!(
                "; covariates ({}) give LOOCV RMSE {}{unit}, no better: the simpler model is \
                 kept",
                covariates.join(", "),
                fmt_loocv(&c.model)
            ));
        }
        cov_candidate = Some(c);
    }
    Ok((cov_candidate, chosen_is_cov))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pair(id: &str, est: f64, harvest: f64) -> Pair {
        Pair {
            label: "f".into(),
            block_id: id.into(),
            row: None,
            cultivar: None,
            estimate_kg: est,
            estimate_hi_kg: None,
            masses: [Some(est), None],
            total_hi_kg: None,
            harvest_kg: harvest,
            estimate_apples: None,
            harvest_apples: None,
            covariates: vec![],
            excluded: None,
        }
    }

    /// The group models fitted to blocks whose harvest is exactly 10 kg + the estimate.
    fn on_a_line_with_intercept(estimates: &[f64]) -> GroupModels {
        let pairs: Vec<Pair> = estimates
            .iter()
            .enumerate()
            .map(|(i, &x)| pair(&format!("B{i}"), x, 10.0 + x))
            .collect();
        let refs: Vec<&Pair> = pairs.iter().collect();
        fit_group(
            "all",
            &refs,
            Target::Mass,
            &[],
            CovariateTerms::Scaled,
            0.95,
        )
        .unwrap()
        .0
    }

    #[test]
    fn three_blocks_cannot_choose_the_intercept_model() {
        // the intercept model's 2-point refits predict every left-out block without error, yet
        // they validate nothing
        let g = on_a_line_with_intercept(&[10.0, 20.0, 30.0]);
        assert_eq!(g.chosen, "origin", "{}", g.decision);
        assert!(g.decision.contains("too few blocks"), "{}", g.decision);
        // with a fourth block the same line is validated and chosen
        let g = on_a_line_with_intercept(&[10.0, 20.0, 30.0, 45.0]);
        assert_eq!(g.chosen, "intercept", "{}", g.decision);
    }
}

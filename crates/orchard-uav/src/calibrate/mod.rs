//! Calibration of block yield estimates against harvest weights (`orchard calibrate`).
//!
//! Growers trust an estimate after it has been checked against the scales. This module joins
//! the per-block estimates of one or more `orchard process` runs (`blocks.csv`) with a harvest
//! sheet, fits linear calibration models, validates them by leave-one-out cross-validation,
//! saves the chosen model (`calibration.toml`) and applies it to new estimates.
//!
//! - [`input`]: reading and joining (by block id, per flight/year when the harvest says so),
//!   exclusions (`--exclude-row`, `--exclude-block`, as the paper dropped its last-flown rows).
//! - [`stats`]: least squares, intervals, R², RMSE, MAE, bias, LOOCV (hat-matrix shortcut).
//! - [`fit`]: candidates (through the origin, with intercept, with covariates) and the choice by
//!   LOOCV RMSE, keeping the simpler model unless the other is strictly better.
//! - [`model`]: the saved calibration and [`Calibration::predict`] with a prediction interval.
//! - [`plot`]: the scatter plot (PNG + SVG).
//! - [`compare`]: the same blocks fitted from `mass_kg`, `mass_total_kg` and with covariates,
//!   by leave-one-out error.
//! - [`predict`]: a prediction with interval for every estimates block, harvested or not.
//! - [`weights`]: on `mass_total_kg`, the per-block variance from the whole-mass interval, the
//!   weighted fit and its prediction interval (honest from as few as 3 weighed blocks).
//! - [`apply`]: a saved calibration applied to an estimates CSV.
//!
//! The mass models read one predictor column: `mass_kg` (the detected apples, default) or
//! `mass_total_kg` (the unseen-crop whole mass); `calibration.toml` names it
//! (`mass.predictor`) and applying the calibration reads the same column.
//!
//! Models are fitted for the harvested mass (kg) and, when the harvest gives counts, for the
//! apple count; with `by_cultivar` also per cultivar (a cultivar needs at least 3 pairs, else its
//! blocks use the pooled `all` model, with a warning), and the per-cultivar models are compared
//! with the pooled one by LOOCV RMSE over the same blocks.
//!
//! Outputs ([`write_outputs`]): `calibration.toml`, `pairs.csv`, `calibration.png`/`.svg` (and
//! `calibration_apples.png`/`.svg` with count models); all checked against `force` before any
//! is written, each written atomically.
//!
//! Applying a saved calibration to a block (what `orchard process --calibration` does):
//!
//! ```no_run
//! use orchard_uav::calibrate::Calibration;
//! # fn main() -> orchard_core::Result<()> {
//! let cal = Calibration::load("calibration.toml")?;
//! // The diagnostic columns the chosen model reads (empty for one-variable models).
//! let needed = cal.required_covariates(orchard_uav::calibrate::Target::Mass);
//! let p = cal.predict_mass(Some("Gala"), 812.5, &|name| match name {
//!     "canopy_density" => Some(1.3),
//!     _ => None,
//! })?;
//! println!("{needed:?}: {:.1} kg [{:.1}, {:.1}]", p.value, p.lower, p.upper);
//! # Ok(())
//! # }
//! ```

pub mod apply;
pub mod compare;
pub mod fit;
pub mod input;
pub mod model;
pub mod plot;
pub mod predict;
pub mod stats;
mod table;
pub mod weights;

pub use apply::{apply_csv, ApplySummary};
pub use fit::CovariateTerms;
pub use input::Predictor;
pub use model::{Calibration, Prediction, Target};

use input::{EstimateRow, EstimateSource, Pair};
use model::{GroupModels, InputRecord, Provenance, Settings, TargetModels};
use orchard_core::{Error, Result};
use orchard_io::atomic::OutputDir;
use orchard_io::checksum::sha256_file;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Everything `orchard calibrate` needs, as plain values.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrateParams {
    /// Estimates files (`blocks.csv` of `orchard process`), pooled.
    pub estimates: Vec<PathBuf>,
    /// One label per estimates file, or empty for the defaults (see [`input::label_sources`]).
    pub labels: Vec<String>,
    /// Harvest CSV (`block_id,mass_kg`, optional `cultivar,apples,flight|year`).
    pub harvest: PathBuf,
    /// Fit one model per cultivar (plus the pooled one).
    pub by_cultivar: bool,
    /// Diagnostic columns for the multiple regression (e.g. `canopy_density`).
    pub covariates: Vec<String>,
    /// How covariates enter the model.
    pub covariate_terms: CovariateTerms,
    /// Rows to leave out (`row` column of the estimates).
    pub exclude_rows: Vec<String>,
    /// Block ids to leave out.
    pub exclude_blocks: Vec<String>,
    /// Confidence level of all intervals (0.95).
    pub level: f64,
    /// The estimates column the mass models read.
    pub predictor: Predictor,
}

impl CalibrateParams {
    /// Checks values that do not need the files.
    pub fn check(&self) -> Result<()> {
        if self.estimates.is_empty() {
            return Err(Error::param(
                "estimates",
                "give at least one estimates file",
            ));
        }
        if !(self.level > 0.5 && self.level < 1.0) {
            return Err(Error::param("level", "must be in (0.5, 1), e.g. 0.95"));
        }
        let mut seen = std::collections::BTreeSet::new();
        for c in &self.covariates {
            let c = c.trim().to_ascii_lowercase();
            if c.is_empty() || c.contains('*') {
                return Err(Error::param("covariates", format!("bad column name `{c}`")));
            }
            if [
                "mass_kg",
                "mass_total_kg",
                "apples",
                "block_id",
                "row",
                "cultivar",
            ]
            .contains(&c.as_str())
            {
                return Err(Error::param(
                    "covariates",
                    format!("`{c}` is not a diagnostic column"),
                ));
            }
            if !seen.insert(c.clone()) {
                return Err(Error::param("covariates", format!("`{c}` given twice")));
            }
        }
        Ok(())
    }
}

/// One joined block with the chosen model's results.
#[derive(Debug, Clone, PartialEq)]
pub struct PairResult {
    /// The joined block.
    pub pair: Pair,
    /// Group whose model applies (`all` or a cultivar).
    pub group: String,
    /// Mass: fitted value (prediction for excluded blocks) and LOOCV prediction, kg.
    pub mass: fit::PairFit,
    /// Apple count results, when there are apple models.
    pub apples: Option<fit::PairFit>,
}

/// The result of [`calibrate`]: the calibration, the per-block table and warnings.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The calibration to save.
    pub calibration: Calibration,
    /// Every joined block (excluded ones too, marked).
    pub pairs: Vec<PairResult>,
    /// Every estimates block's prediction (the blocks without harvest too).
    pub predictions: Vec<predict::BlockPrediction>,
    /// Warnings for the user (unmatched blocks, ignored columns, skipped groups).
    pub warnings: Vec<String>,
}

/// File names written by [`write_outputs`].
pub const OUTPUT_FILES: [&str; 5] = [
    "calibration.toml",
    "pairs.csv",
    "predictions.csv",
    "calibration.png",
    "calibration.svg",
];

/// Extra plot files written when there are apple-count models.
pub const APPLE_PLOT_FILES: [&str; 2] = ["calibration_apples.png", "calibration_apples.svg"];

/// Current UTC time as `YYYY-MM-DDTHH:MM:SSZ` (whole seconds).
pub fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    utc_from_unix_seconds(secs).unwrap_or_else(|| "1970-01-01T00:00:00Z".into())
}

/// `secs` seconds after 1970-01-01T00:00:00Z (negative: before it) as `YYYY-MM-DDTHH:MM:SSZ`;
/// `None` outside the years −9999 to 9999 that the `time` crate's civil calendar covers.
pub fn utc_from_unix_seconds(secs: i64) -> Option<String> {
    let t = time::OffsetDateTime::from_unix_timestamp(secs).ok()?;
    Some(format!(
        "{:04}-{:02}-{:02}T{:02}:{:02}:{:02}Z",
        t.year(),
        u8::from(t.month()),
        t.day(),
        t.hour(),
        t.minute(),
        t.second()
    ))
}

/// Reads the inputs, joins them, fits and chooses the models. Pure apart from reading files;
/// nothing is written. Warnings are in [`Outcome::warnings`]; use [`calibrate_collecting`] to
/// keep them when the run fails.
pub fn calibrate(params: &CalibrateParams) -> Result<Outcome> {
    calibrate_collecting(params, &mut Vec::new())
}

/// [`calibrate`], pushing every warning into `warnings` as it arises, so that a failed run
/// still tells which blocks were unmatched or which columns ignored.
pub fn calibrate_collecting(
    params: &CalibrateParams,
    all_warnings: &mut Vec<String>,
) -> Result<Outcome> {
    let start = all_warnings.len();
    let r = calibrate_inner(params, all_warnings);
    r.map(|mut o| {
        o.warnings = all_warnings[start..].to_vec();
        o
    })
}

fn calibrate_inner(params: &CalibrateParams, warnings: &mut Vec<String>) -> Result<Outcome> {
    params.check()?;
    let covariates: Vec<String> = params
        .covariates
        .iter()
        .map(|c| c.trim().to_ascii_lowercase())
        .collect();
    let inputs = read_inputs(params, &covariates, warnings)?;
    let pairs = &inputs.pairs;
    let used: Vec<&Pair> = pairs.iter().filter(|p| p.excluded.is_none()).collect();
    check_enough_pairs(&used, &inputs)?;
    let group_names = model_groups(params, &used, warnings)?;
    let targets = fit_targets(&inputs.harvest, &used, warnings);
    let (mut target_models, loocv) =
        fit_models(params, pairs, &covariates, &group_names, &targets, warnings)?;
    let comparison = compare::compare_predictors(
        pairs,
        &covariates,
        params.covariate_terms,
        params.level,
        warnings,
    )?;

    let excluded_pairs = pairs
        .iter()
        .filter(|p| p.excluded.is_some())
        .map(|p| format!("{}:{}", p.label, p.block_id))
        .collect();
    let calibration = Calibration {
        format: model::FORMAT_VERSION,
        provenance: Provenance {
            tool: format!("orchard {}", env!("CARGO_PKG_VERSION")),
            created_utc: utc_now(),
            inputs: inputs.records,
        },
        settings: Settings {
            level: params.level,
            by: if params.by_cultivar {
                "cultivar"
            } else {
                "none"
            }
            .into(),
            covariates: covariates.clone(),
            covariate_terms: params.covariate_terms.name().into(),
            excluded_rows: params.exclude_rows.clone(),
            excluded_blocks: params.exclude_blocks.clone(),
            excluded_pairs,
            pairs_used: used.len(),
        },
        mass: target_models
            .remove("mass_kg")
            .ok_or_else(|| Error::Numeric("no mass models".into()))?,
        apples: target_models.remove("apples"),
        comparison,
    };
    let results = pair_results(&calibration, pairs, &covariates, &loocv)?;
    let predictions = predict::predict_blocks(
        &calibration,
        &inputs.estimates,
        pairs,
        params.predictor,
        &covariates,
    )?;
    Ok(Outcome {
        calibration,
        pairs: results,
        predictions,
        warnings: Vec::new(),
    })
}

/// The estimates and harvest read, their records for the provenance, and the joined pairs
/// with the exclusions marked.
struct Inputs {
    sources: Vec<EstimateSource>,
    records: Vec<InputRecord>,
    harvest: input::Harvest,
    estimates: Vec<EstimateRow>,
    pairs: Vec<Pair>,
}

/// LOOCV prediction per (target column, pair index in the joined pairs).
type Loocv = BTreeMap<(&'static str, usize), Option<f64>>;

/// Reads the estimates and the harvest, joins them and marks the exclusions.
fn read_inputs(
    params: &CalibrateParams,
    covariates: &[String],
    warnings: &mut Vec<String>,
) -> Result<Inputs> {
    let sources: Vec<EstimateSource> = input::label_sources(&params.estimates, &params.labels)?;
    let mut estimates = Vec::new();
    let mut records = Vec::new();
    for s in &sources {
        let rows = input::read_estimates(s, covariates)?;
        records.push(InputRecord {
            role: "estimates".into(),
            path: s.path.display().to_string(),
            label: Some(s.label.clone()),
            sha256: sha256_file(&s.path)?,
            rows: rows.len(),
        });
        estimates.extend(rows);
    }
    let (harvest, w) = input::read_harvest(&params.harvest)?;
    warnings.extend(w);
    records.push(InputRecord {
        role: "harvest".into(),
        path: params.harvest.display().to_string(),
        label: None,
        sha256: sha256_file(&params.harvest)?,
        rows: harvest.rows.len(),
    });
    let (mut pairs, w) = input::join(&estimates, &harvest, params.predictor)?;
    warnings.extend(w);
    warnings.extend(input::exclude(
        &mut pairs,
        &params.exclude_rows,
        &params.exclude_blocks,
    ));
    Ok(Inputs {
        sources,
        records,
        harvest,
        estimates,
        pairs,
    })
}

/// An error unless at least 3 pairs remain after the exclusions, with a hint when the harvest
/// is keyed by flight.
fn check_enough_pairs(used: &[&Pair], inputs: &Inputs) -> Result<()> {
    let (harvest, sources) = (&inputs.harvest, &inputs.sources);
    if used.len() < 3 {
        let hint = match &harvest.key_column {
            Some(k) => format!(
                " (the harvest is keyed by `{k}`: its values must equal the estimate labels {:?}; \
                 set them with --label)",
                sources.iter().map(|s| s.label.as_str()).collect::<Vec<_>>()
            ),
            None => String::new(),
        };
        return Err(Error::Mismatch(format!(
            "only {} block(s) pair up between the estimates and {} after exclusions; at least 3 \
             are needed{hint}",
            used.len(),
            harvest.path.display(),
        )));
    }
    Ok(())
}

/// The model groups: `all`, plus (with `by_cultivar`) the cultivars with at least 3 pairs.
fn model_groups(
    params: &CalibrateParams,
    used: &[&Pair],
    warnings: &mut Vec<String>,
) -> Result<Vec<String>> {
    let mut group_names = vec!["all".to_string()];
    if params.by_cultivar {
        let mut counts: BTreeMap<String, usize> = BTreeMap::new();
        let mut unnamed = 0;
        for p in used {
            match &p.cultivar {
                Some(c) => *counts.entry(c.clone()).or_default() += 1,
                None => unnamed += 1,
            }
        }
        if unnamed > 0 {
            warnings.push(format!(
                "{unnamed} block(s) have no cultivar: they use the pooled model"
            ));
        }
        for (c, n) in counts {
            if c == "all" {
                return Err(Error::Mismatch(
                    "a cultivar named `all` clashes with the pooled group's name".into(),
                ));
            }
            if n >= 3 {
                group_names.push(c);
            } else {
                warnings.push(format!(
                    "cultivar `{c}` has only {n} pair(s) (3 needed): its blocks use the pooled \
                     model"
                ));
            }
        }
    }
    Ok(group_names)
}

/// The targets modelled: mass, and the apple count when the harvest gives counts for every
/// used block.
fn fit_targets(
    harvest: &input::Harvest,
    used: &[&Pair],
    warnings: &mut Vec<String>,
) -> Vec<Target> {
    let mut targets = vec![Target::Mass];
    if harvest.has_apples {
        let with_counts = used.iter().filter(|p| p.harvest_apples.is_some()).count();
        if with_counts == used.len() {
            targets.push(Target::Apples);
        } else {
            warnings.push(format!(
                "the harvest gives apple counts but {} of {} estimate blocks have no `apples` \
                 column: no apple-count model",
                used.len() - with_counts,
                used.len()
            ));
        }
    }
    targets
}

/// Fits every group's models for every target; returns them by target column, with the LOOCV
/// prediction of each used pair from the model that applies to it.
fn fit_models(
    params: &CalibrateParams,
    pairs: &[Pair],
    covariates: &[String],
    group_names: &[String],
    targets: &[Target],
    warnings: &mut Vec<String>,
) -> Result<(BTreeMap<&'static str, TargetModels>, Loocv)> {
    let in_group = |p: &Pair, g: &str| {
        g == "all"
            || p.cultivar
                .as_deref()
                .is_some_and(|c| c.eq_ignore_ascii_case(g))
    };
    let mut target_models: BTreeMap<&str, TargetModels> = BTreeMap::new();
    let mut loocv: Loocv = BTreeMap::new();
    for &target in targets {
        let mut groups: Vec<GroupModels> = Vec::new();
        let mut pooled_loocv: BTreeMap<usize, Option<f64>> = BTreeMap::new();
        for g in group_names {
            let idx: Vec<usize> = (0..pairs.len())
                .filter(|&i| pairs[i].excluded.is_none() && in_group(&pairs[i], g))
                .collect();
            let members: Vec<&Pair> = idx.iter().map(|&i| &pairs[i]).collect();
            let (gm, per_pair, w) = fit::fit_group(
                g,
                &members,
                target,
                covariates,
                params.covariate_terms,
                params.level,
            )?;
            warnings.extend(w);
            // A block's LOOCV comes from the group whose model applies to it: its cultivar's
            // when there is one, which is fitted after `all` and so overwrites it.
            for (k, &i) in idx.iter().enumerate() {
                loocv.insert((target.column(), i), per_pair[k].loocv);
                if g == "all" {
                    pooled_loocv.insert(i, per_pair[k].loocv);
                }
            }
            groups.push(gm);
        }
        let by_cultivar_comparison =
            (groups.len() > 1).then(|| compare_with_pooled(pairs, target, &loocv, &pooled_loocv));
        target_models.insert(
            target.column(),
            TargetModels {
                predictor: match target {
                    Target::Mass => params.predictor.column(),
                    Target::Apples => target.column(),
                }
                .to_string(),
                by_cultivar_comparison,
                groups,
            },
        );
    }
    Ok((target_models, loocv))
}

/// Same blocks, two honest errors: LOOCV of the model that applies to each block (its
/// cultivar's, else pooled) against LOOCV of the pooled model, as one sentence.
fn compare_with_pooled(
    pairs: &[Pair],
    target: Target,
    loocv: &Loocv,
    pooled_loocv: &BTreeMap<usize, Option<f64>>,
) -> String {
    let mut se = (0.0, 0.0, 0usize);
    for (&i, pooled) in pooled_loocv {
        let own = loocv.get(&(target.column(), i)).copied().flatten();
        if let (Some(own), Some(pooled), Some((_, obs))) =
            (own, *pooled, fit::xy(&pairs[i], target))
        {
            se.0 += (own - obs) * (own - obs);
            se.1 += (pooled - obs) * (pooled - obs);
            se.2 += 1;
        }
    }
    let n = se.2.max(1) as f64;
    let (own, pooled) = ((se.0 / n).sqrt(), (se.1 / n).sqrt());
    format!(
        "over the same {} blocks, LOOCV RMSE with per-cultivar models {own:.4} vs pooled \
         model {pooled:.4}: {}",
        se.2,
        if own < pooled {
            "per-cultivar models predict better"
        } else {
            "per-cultivar models do not predict better than the pooled one"
        }
    )
}

/// Per-block results: fitted values through the saved model itself, so applying the
/// calibration reproduces them exactly.
fn pair_results(
    calibration: &Calibration,
    pairs: &[Pair],
    covariates: &[String],
    loocv: &Loocv,
) -> Result<Vec<PairResult>> {
    let mut results = Vec::with_capacity(pairs.len());
    for (i, p) in pairs.iter().enumerate() {
        let cov = |c: &str| {
            if c == weights::HI_COLUMN {
                return p.estimate_hi_kg;
            }
            covariates
                .iter()
                .position(|k| k == c)
                .and_then(|k| p.covariates.get(k).copied())
        };
        let m = calibration.predict(Target::Mass, p.cultivar.as_deref(), p.estimate_kg, &cov)?;
        let apples = match (&calibration.apples, p.estimate_apples) {
            (Some(_), Some(est)) => {
                let a = calibration.predict(Target::Apples, p.cultivar.as_deref(), est, &cov)?;
                Some(fit::PairFit {
                    fitted: a.value,
                    loocv: loocv.get(&("apples", i)).copied().flatten(),
                })
            }
            _ => None,
        };
        results.push(PairResult {
            pair: p.clone(),
            group: m.group.clone(),
            mass: fit::PairFit {
                fitted: m.value,
                loocv: loocv.get(&("mass_kg", i)).copied().flatten(),
            },
            apples,
        });
    }
    Ok(results)
}

fn num(v: f64) -> String {
    format!("{v:.6}")
}

fn opt(v: Option<f64>) -> String {
    v.map(num).unwrap_or_default()
}

/// Writes `pairs.csv`: one row per joined block with estimate, harvest, fitted value (the
/// model's prediction for excluded blocks), LOOCV prediction (empty for excluded blocks) and
/// residual = harvest − fitted; then the same for apple counts when modelled.
pub fn write_pairs_csv(w: &mut dyn Write, outcome: &Outcome) -> std::io::Result<()> {
    let apples = outcome.calibration.apples.is_some();
    let mut header = vec![
        "label",
        "block_id",
        "row",
        "cultivar",
        "group",
        "excluded",
        "estimate_kg",
        "harvest_kg",
        "fitted_kg",
        "loocv_kg",
        "residual_kg",
    ];
    if apples {
        header.extend([
            "estimate_apples",
            "harvest_apples",
            "fitted_apples",
            "loocv_apples",
            "residual_apples",
        ]);
    }
    let mut wr = csv::Writer::from_writer(w);
    wr.write_record(&header)?;
    for r in &outcome.pairs {
        let p = &r.pair;
        let mut rec = vec![
            p.label.clone(),
            p.block_id.clone(),
            p.row.clone().unwrap_or_default(),
            p.cultivar.clone().unwrap_or_default(),
            r.group.clone(),
            p.excluded.clone().unwrap_or_default(),
            num(p.estimate_kg),
            num(p.harvest_kg),
            num(r.mass.fitted),
            opt(r.mass.loocv),
            num(p.harvest_kg - r.mass.fitted),
        ];
        if apples {
            let a = r.apples;
            rec.extend([
                opt(p.estimate_apples),
                opt(p.harvest_apples),
                opt(a.map(|a| a.fitted)),
                opt(a.and_then(|a| a.loocv)),
                opt(p.harvest_apples.zip(a).map(|(h, a)| h - a.fitted)),
            ]);
        }
        wr.write_record(&rec)?;
    }
    wr.flush()
}

/// Writes `calibration.toml`, `pairs.csv` and the plots into `out`. Every output is checked
/// against `force` before anything is written, and each is written atomically; the plots are
/// rendered to memory first, so a failure leaves no partial file.
pub fn write_outputs(outcome: &Outcome, out: &Path, force: bool) -> Result<Vec<PathBuf>> {
    let dir = OutputDir::create(out, force)?;
    let mut names: Vec<&str> = OUTPUT_FILES.to_vec();
    if outcome.calibration.apples.is_some() {
        names.extend(APPLE_PLOT_FILES);
    }
    dir.check(&names)?;
    let toml_text = outcome.calibration.to_toml()?;
    let mut csv_bytes = Vec::new();
    write_pairs_csv(&mut csv_bytes, outcome).map_err(|e| Error::io(dir.path("pairs.csv"), e))?;
    let mut pred_bytes = Vec::new();
    let predictor = Predictor::parse(&outcome.calibration.mass.predictor)?;
    predict::write_predictions_csv(&mut pred_bytes, predictor, &outcome.predictions)
        .map_err(|e| Error::io(dir.path("predictions.csv"), e))?;
    let mut plots = vec![(
        plot::render(outcome, Target::Mass)?,
        "calibration.png",
        "calibration.svg",
    )];
    if outcome.calibration.apples.is_some() {
        plots.push((
            plot::render(outcome, Target::Apples)?,
            APPLE_PLOT_FILES[0],
            APPLE_PLOT_FILES[1],
        ));
    }
    dir.write_with("calibration.toml", |w| w.write_all(toml_text.as_bytes()))?;
    dir.write_with("pairs.csv", |w| w.write_all(&csv_bytes))?;
    dir.write_with("predictions.csv", |w| w.write_all(&pred_bytes))?;
    for (rendered, png, svg) in &plots {
        dir.write_with(png, |w| w.write_all(&rendered.png))?;
        dir.write_with(svg, |w| w.write_all(rendered.svg.as_bytes()))?;
    }
    Ok(names.iter().map(|n| dir.path(n)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_dates_match_the_civil_calendar() {
        // Values from Python's datetime: the epoch, a leap day, the non-leap 2100, before 1970.
        for (secs, date) in [
            (0, "1970-01-01T00:00:00Z"),
            (951_786_061, "2000-02-29T01:01:01Z"),
            (4_107_542_399, "2100-02-28T23:59:59Z"),
            (-86_400, "1969-12-31T00:00:00Z"),
        ] {
            assert_eq!(utc_from_unix_seconds(secs).as_deref(), Some(date));
        }
        assert_eq!(utc_from_unix_seconds(i64::MAX), None);
    }

    #[test]
    fn utc_now_is_iso() {
        let s = utc_now();
        assert_eq!(s.len(), 20, "{s}");
        assert!(s.ends_with('Z') && s.as_bytes()[10] == b'T');
        let year: i32 = s[..4].parse().unwrap();
        assert!(year >= 2024);
    }
}

//! `orchard calibrate`: fit block estimates to harvest weights, validate by leave-one-out,
//! save the model; or, with `--apply`, calibrate an estimates file with a saved model.

use super::Common;
use anyhow::Context;
use orchard::calibrate::{self, CalibrateParams, Calibration, CovariateTerms};
use std::path::PathBuf;

/// How covariates enter the multiple regression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Terms {
    /// estimate × covariate (the hidden share of fruit varies with the diagnostic).
    Scaled,
    /// covariate as is.
    Additive,
}

/// The estimates column the mass models read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PredictorArg {
    /// `mass_kg`: the mass of the detected apples.
    #[value(name = "mass_kg")]
    MassKg,
    /// `mass_total_kg`: the unseen-crop model's whole mass, seen and hidden.
    #[value(name = "mass_total_kg")]
    MassTotalKg,
}

/// Grouping of the models.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum By {
    /// One pooled model.
    None,
    /// One model per cultivar (plus the pooled one for cultivars with fewer than 3 blocks).
    Cultivar,
}

/// Arguments of `orchard calibrate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Block estimates (`blocks.csv` of `orchard process`); several files are pooled.
    #[arg(long, required = true, num_args = 1.., value_name = "CSV")]
    pub estimates: Vec<PathBuf>,
    /// Label of each estimates file, in order (matched against the harvest's `flight`/`year`);
    /// default: the file stem, or the folder name when stems repeat.
    #[arg(long, value_name = "LABEL", num_args = 1..)]
    pub label: Vec<String>,
    /// Harvest CSV: `block_id,mass_kg`, optional `cultivar,apples,flight|year`.
    #[arg(
        long,
        value_name = "CSV",
        required_unless_present = "apply",
        conflicts_with = "apply"
    )]
    pub harvest: Option<PathBuf>,
    /// Output folder (calibration.toml, pairs.csv, calibration.png/.svg; with --apply:
    /// blocks_calibrated.csv).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Model options (boxed: they are many, and clap's command enum stays small).
    #[command(flatten)]
    pub model: Box<ModelArgs>,
    /// Apply this calibration.toml to the (single) estimates file instead of fitting.
    #[arg(long, value_name = "TOML")]
    pub apply: Option<PathBuf>,
}

/// Model options of `orchard calibrate`.
#[derive(Debug, clap::Args)]
pub struct ModelArgs {
    /// Fit one model per cultivar.
    #[arg(long, value_enum, default_value = "none")]
    pub by: By,
    /// Diagnostic columns for a multiple regression, e.g. canopy_density,red_share.
    #[arg(long, value_delimiter = ',', value_name = "COLS")]
    pub covariates: Vec<String>,
    /// How covariates enter the model.
    #[arg(long, value_enum, default_value = "scaled")]
    pub covariate_terms: Terms,
    /// Leave out the blocks of these rows (repeat or comma-separate).
    #[arg(long, value_delimiter = ',', value_name = "ROW")]
    pub exclude_row: Vec<String>,
    /// Leave out these block ids (repeat or comma-separate).
    #[arg(long, value_delimiter = ',', value_name = "ID")]
    pub exclude_block: Vec<String>,
    /// Confidence level of every interval.
    #[arg(long, default_value_t = 0.95)]
    pub level: f64,
    /// The estimates column the mass models read (named in calibration.toml; applying the
    /// calibration reads the same column).
    #[arg(long, value_enum, default_value = "mass_kg")]
    pub predictor: PredictorArg,
}

/// Runs `orchard calibrate`.
pub fn run(args: &Args, common: &Common) -> anyhow::Result<()> {
    if let Some(cal_path) = &args.apply {
        return apply(args, cal_path, common);
    }
    let harvest = args
        .harvest
        .clone()
        .context("--harvest is required unless --apply is given")?;
    let m = &args.model;
    let params = CalibrateParams {
        estimates: args.estimates.clone(),
        labels: args.label.clone(),
        harvest,
        by_cultivar: m.by == By::Cultivar,
        covariates: m.covariates.clone(),
        covariate_terms: match m.covariate_terms {
            Terms::Scaled => CovariateTerms::Scaled,
            Terms::Additive => CovariateTerms::Additive,
        },
        exclude_rows: m.exclude_row.clone(),
        exclude_blocks: m.exclude_block.clone(),
        level: m.level,
        predictor: match m.predictor {
            PredictorArg::MassKg => calibrate::Predictor::MassKg,
            PredictorArg::MassTotalKg => calibrate::Predictor::MassTotalKg,
        },
    };
    params.check()?;
    // Refuse before any work when outputs exist; the apple plots are this run's outputs even
    // when it has no apple counts to draw (an old run's must not stay beside the new set).
    let mut inputs: Vec<&std::path::Path> = args.estimates.iter().map(PathBuf::as_path).collect();
    inputs.push(&params.harvest);
    let mut names = calibrate::OUTPUT_FILES.to_vec();
    names.extend(calibrate::APPLE_PLOT_FILES);
    let set = super::begin_set(&args.out, common.force, &inputs, &names)?;
    let mut warnings = Vec::new();
    let result = calibrate::calibrate_collecting(&params, &mut warnings);
    for w in &warnings {
        errln!("warning: {w}");
    }
    let outcome = result?;
    let written = calibrate::write_outputs(&outcome, &set.dir().dir, true)?;
    let staging = set.dir().dir.clone();
    super::commit_outputs(set, &mut Vec::new())?;
    if !common.quiet {
        print_summary(&outcome.calibration)?;
        for p in written {
            let p = p
                .strip_prefix(&staging)
                .map_or(p.clone(), |n| args.out.join(n));
            outln!("wrote {}", p.display());
        }
    }
    Ok(())
}

fn apply(args: &Args, cal_path: &std::path::Path, common: &Common) -> anyhow::Result<()> {
    if args.estimates.len() != 1 {
        anyhow::bail!("--apply calibrates one estimates file at a time");
    }
    let cal = Calibration::load(cal_path)?;
    let name = "blocks_calibrated.csv";
    let set = super::begin_set(
        &args.out,
        common.force,
        &[&args.estimates[0], cal_path],
        &[name],
    )?;
    let s = calibrate::apply_csv(&cal, &args.estimates[0], &set.dir().path(name), true)?;
    super::commit_outputs(set, &mut Vec::new())?;
    let out = args.out.join(name);
    if let Some(w) = s.pooled_warning() {
        errln!("warning: {w}");
    }
    if s.negative > 0 {
        errln!(
            "warning: {} block(s) have a negative calibrated mass: their estimates lie outside \
             the range the calibration was fitted on",
            s.negative
        );
    }
    if s.missing > 0 {
        errln!(
            "warning: {} block(s) have no mass_total_kg (see their mass_total_note): their \
             calibrated columns are empty",
            s.missing
        );
    }
    if !common.quiet {
        outln!("calibrated {} blocks → {}", s.rows, out.display());
    }
    Ok(())
}

/// Three decimals, without a "-0.000" for values that are zero up to rounding.
fn f3(v: f64) -> String {
    let s = format!("{v:.3}");
    if s == "-0.000" {
        "0.000".into()
    } else {
        s
    }
}

fn print_summary(cal: &Calibration) -> anyhow::Result<()> {
    let mut targets = vec![("mass (kg)", &cal.mass)];
    if let Some(a) = &cal.apples {
        targets.push(("apples", a));
    }
    for (what, t) in targets {
        outln!("{what}, from `{}`:", t.predictor);
        outln!(
            "  {:<14} {:<22} {:>4} {:>7} {:>7} {:>9} {:>9} {:>9} {:>11} {:>9}",
            "group",
            "model",
            "n",
            "R²",
            "adj R²",
            "RMSE",
            "MAE",
            "bias",
            "LOOCV RMSE",
            "LOOCV R²"
        );
        for g in &t.groups {
            outln!(
                "  {:<14} {:<22} {:>4} {:>7} {:>7} {:>9.3} {:>9.3} {:>9} {:>11} {:>9}",
                g.group,
                "raw estimate",
                "",
                format!("{:.3}", g.raw.r2),
                "",
                g.raw.rmse,
                g.raw.mae,
                f3(g.raw.bias),
                "",
                ""
            );
            for m in &g.models {
                let mark = if m.name == g.chosen { "*" } else { " " };
                let me = &m.metrics;
                outln!(
                    "  {:<14} {:<22} {:>4} {:>7.3} {:>7.3} {:>9.3} {:>9.3} {:>9} {:>11} {:>9}",
                    "",
                    format!("{mark}{}", m.name),
                    me.n,
                    me.r2,
                    me.adj_r2,
                    me.rmse,
                    me.mae,
                    f3(me.bias),
                    me.loocv_rmse
                        .map(|v| format!("{v:.3}"))
                        .unwrap_or("—".into()),
                    me.loocv_r2.map(|v| format!("{v:.3}")).unwrap_or("—".into()),
                );
                for (k, term) in m.terms.iter().enumerate() {
                    outln!(
                        "  {:<14}   {:<20} {:>12.5} [{:.5}, {:.5}]",
                        "",
                        term,
                        m.coefficients[k],
                        m.ci_lower[k],
                        m.ci_upper[k]
                    );
                }
            }
            outln!("  {:<14} choice: {}", "", g.decision);
        }
        if let Some(c) = &t.by_cultivar_comparison {
            outln!("  by cultivar: {c}");
        }
    }
    print_comparison(cal)
}

/// The comparison of predictors (all blocks, pooled), by leave-one-out error.
fn print_comparison(cal: &Calibration) -> anyhow::Result<()> {
    if cal.comparison.is_empty() {
        return Ok(());
    }
    outln!("predictors compared (same blocks, leave-one-out):");
    outln!(
        "  {:<14} {:<22} {:>4} {:>9} {:>7} {:>11} {:>9}",
        "predictor",
        "model",
        "n",
        "raw bias",
        "R²",
        "LOOCV RMSE",
        "LOOCV R²"
    );
    let opt = |v: Option<f64>| v.map(|v| format!("{v:.3}")).unwrap_or("—".into());
    for c in &cal.comparison {
        outln!(
            "  {:<14} {:<22} {:>4} {:>8.1}% {:>7.3} {:>11} {:>9}",
            c.predictor,
            c.model,
            c.n,
            100.0 * c.raw_relative_bias,
            c.r2,
            opt(c.loocv_rmse_kg),
            opt(c.loocv_r2)
        );
    }
    Ok(())
}

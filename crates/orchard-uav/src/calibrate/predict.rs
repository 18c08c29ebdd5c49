//! Predictions for every block of the estimates, harvested or not (`predictions.csv`).
//!
//! Growers weigh a few blocks (or hand-count a few trees) and want the rest: a calibration
//! fitted on the harvested blocks predicts each other block from its predictor value, with the
//! model's prediction interval for one new block (see [`super::model`]). With few calibration
//! blocks the interval is wide (Student's t with n − p degrees of freedom), as it should be. On
//! `mass_total_kg` the interval also carries the block's own whole-mass uncertainty (from its
//! `mass_total_hi_kg`, [`super::weights`]).

use super::input::{EstimateRow, Pair, Predictor};
use super::model::{Calibration, Target};
use orchard_core::Result;
use std::io::Write;

/// One block's calibrated prediction.
#[derive(Debug, Clone, PartialEq)]
pub struct BlockPrediction {
    /// Label of the estimates file.
    pub label: String,
    /// Block id.
    pub block_id: String,
    /// Row, when known.
    pub row: Option<String>,
    /// Cultivar, when known.
    pub cultivar: Option<String>,
    /// The predictor's value, kg (None: the block has none).
    pub estimate_kg: Option<f64>,
    /// Whether the block was among the fitted ones (`harvested`), left out by an exclusion
    /// (`excluded`), or has no harvest row (`predicted`).
    pub role: &'static str,
    /// Predicted harvest, kg, and its prediction interval (None without an estimate).
    pub prediction: Option<(f64, f64, f64)>,
    /// Why there is no prediction.
    pub note: String,
}

/// Predicts every estimates block with the calibration's mass model from `predictor`.
pub fn predict_blocks(
    calibration: &Calibration,
    estimates: &[EstimateRow],
    pairs: &[Pair],
    predictor: Predictor,
    covariates: &[String],
) -> Result<Vec<BlockPrediction>> {
    let mut out = Vec::with_capacity(estimates.len());
    for e in estimates {
        let pair = pairs
            .iter()
            .find(|p| p.label == e.label && p.block_id == e.block_id);
        let role = match pair {
            Some(p) if p.excluded.is_some() => "excluded",
            Some(_) => "harvested",
            None => "predicted",
        };
        let cov = |c: &str| {
            if c == super::weights::HI_COLUMN {
                return e.mass_total_hi_kg;
            }
            covariates
                .iter()
                .position(|k| k == c)
                .and_then(|k| e.covariates.get(k).copied())
        };
        let estimate_kg = e.predictor(predictor);
        let (prediction, note) = match estimate_kg {
            Some(x) => {
                let p = calibration.predict(Target::Mass, e.cultivar.as_deref(), x, &cov)?;
                (Some((p.value, p.lower, p.upper)), String::new())
            }
            None => (
                None,
                format!(
                    "no {}{}",
                    predictor.column(),
                    e.mass_total_note
                        .as_deref()
                        .map(|n| format!(": {n}"))
                        .unwrap_or_default()
                ),
            ),
        };
        out.push(BlockPrediction {
            label: e.label.clone(),
            block_id: e.block_id.clone(),
            row: e.row.clone(),
            cultivar: e.cultivar.clone(),
            estimate_kg,
            role,
            prediction,
            note,
        });
    }
    Ok(out)
}

/// Writes `predictions.csv`: label, block, row, cultivar, role, predictor and its value, the
/// predicted harvest with its interval, and a note when there is no prediction.
pub fn write_predictions_csv(
    w: &mut dyn Write,
    predictor: Predictor,
    rows: &[BlockPrediction],
) -> std::io::Result<()> {
    let num = |v: Option<f64>| v.map(|v| format!("{v:.6}")).unwrap_or_default();
    let mut wr = csv::Writer::from_writer(w);
    wr.write_record([
        "label",
        "block_id",
        "row",
        "cultivar",
        "role",
        "predictor",
        "estimate_kg",
        "predicted_kg",
        "lower_kg",
        "upper_kg",
        "note",
    ])?;
    for r in rows {
        let p = r.prediction;
        wr.write_record([
            r.label.as_str(),
            &r.block_id,
            r.row.as_deref().unwrap_or(""),
            r.cultivar.as_deref().unwrap_or(""),
            r.role,
            predictor.column(),
            &num(r.estimate_kg),
            &num(p.map(|p| p.0)),
            &num(p.map(|p| p.1)),
            &num(p.map(|p| p.2)),
            &r.note,
        ])?;
    }
    wr.flush()
}

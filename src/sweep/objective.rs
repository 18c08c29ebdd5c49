//! What a sweep compares its settings against, and how a setting is scored.
//!
//! # References
//! - `--reference counts.csv`: `block_id` and `apples` and/or `mass_kg` per block, e.g. a manual
//!   count of one test block as in Hobart et al.'s Fig. 4.
//! - `--harvest harvest.csv`: the harvest sheet `orchard calibrate` reads (`block_id,mass_kg`,
//!   optional `apples`, `cultivar`; a sheet keyed by `flight`/`year` must name each block once).
//! - `--truth DIR`: a synthetic orchard (`orchard synth`): its `harvest.csv` gives the per-block
//!   apples and mass, its `truth_apples.csv` precision, recall and F1 ([`crate::evaluate`]).
//!
//! # Errors per quantity (apples, mass), over the blocks that have a reference value
//! Signed difference Σ estimate − Σ reference; MAE and RMSE over blocks; R² of the least-squares
//! line reference ~ estimate ([`crate::evaluate::fit`], the measure the paper reports against
//! harvest weights; only with ≥ 3 blocks and spread on both sides, else empty).
//!
//! # Objective
//! One of these numbers picks the best setting. Defaults: F1 on apples ≥ 25 % visible with
//! `--truth`; apple-count MAE when the reference gives counts; mass MAE when it gives masses
//! only; with `--harvest`, mass R² when ≥ 3 blocks are compared (the harvest holds apples no
//! camera saw, so a scale-free measure is fairer) and mass MAE otherwise. Ties go to the earlier
//! setting in grid order; a setting whose objective cannot be computed ranks last.

use crate::evaluate::{self, Truth};
use orchard_core::{Error, Result};
use serde::Serialize;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// One block's reference values.
#[derive(Debug, Clone, PartialEq)]
pub struct RefBlock {
    /// Block id.
    pub block_id: String,
    /// Reference apple count, when known.
    pub apples: Option<f64>,
    /// Reference mass, kg, when known.
    pub mass_kg: Option<f64>,
}

/// Where the reference came from.
#[derive(Debug, Clone, PartialEq)]
pub enum ReferenceKind {
    /// A counts file (`--reference`).
    Counts,
    /// A harvest sheet (`--harvest`).
    Harvest,
    /// A synthetic orchard's truth (`--truth`).
    Truth(Box<Truth>),
}

/// The reference of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    /// The file or folder it was read from.
    pub path: PathBuf,
    /// Its kind.
    pub kind: ReferenceKind,
    /// Per block, in file order.
    pub blocks: Vec<RefBlock>,
}

fn number(path: &Path, line: u64, col: &str, s: &str) -> Result<Option<f64>> {
    let s = s.trim();
    if s.is_empty() {
        return Ok(None);
    }
    let v: f64 = s.parse().map_err(|_| {
        Error::bad_input(path, format!("line {line}: `{col}` is not a number: {s:?}"))
    })?;
    if !v.is_finite() || v < 0.0 {
        return Err(Error::bad_input(
            path,
            format!("line {line}: `{col}` must be a finite number ≥ 0, got {s}"),
        ));
    }
    Ok(Some(v))
}

impl Reference {
    /// Reads a counts file: `block_id` plus `apples` and/or `mass_kg` (other columns ignored;
    /// an empty cell means "no reference value").
    pub fn counts(path: &Path) -> Result<Reference> {
        let mut rdr = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_path(path)
            .map_err(|e| Error::bad_input(path, e.to_string()))?;
        let header: Vec<String> = rdr
            .headers()
            .map_err(|e| Error::bad_input(path, e.to_string()))?
            .iter()
            .map(|h| h.trim().to_ascii_lowercase())
            .collect();
        let col = |n: &str| header.iter().position(|h| h == n);
        let c_id = col("block_id").ok_or_else(|| Error::bad_input(path, "no `block_id` column"))?;
        let (c_apples, c_mass) = (col("apples"), col("mass_kg"));
        if c_apples.is_none() && c_mass.is_none() {
            return Err(Error::bad_input(
                path,
                "needs an `apples` and/or a `mass_kg` column",
            ));
        }
        let mut blocks: Vec<RefBlock> = Vec::new();
        for (k, rec) in rdr.records().enumerate() {
            let line = k as u64 + 2;
            let rec = rec.map_err(|e| Error::bad_input(path, e.to_string()))?;
            let id = rec.get(c_id).unwrap_or("").trim().to_string();
            if id.is_empty() {
                return Err(Error::bad_input(
                    path,
                    format!("line {line}: empty block_id"),
                ));
            }
            if blocks.iter().any(|b| b.block_id == id) {
                return Err(Error::bad_input(
                    path,
                    format!("line {line}: block `{id}` appears twice"),
                ));
            }
            let get = |c: Option<usize>, n: &str| match c {
                Some(c) => number(path, line, n, rec.get(c).unwrap_or("")),
                None => Ok(None),
            };
            blocks.push(RefBlock {
                block_id: id,
                apples: get(c_apples, "apples")?,
                mass_kg: get(c_mass, "mass_kg")?,
            });
        }
        if blocks.is_empty() {
            return Err(Error::bad_input(path, "no blocks in this file"));
        }
        Ok(Reference {
            path: path.to_path_buf(),
            kind: ReferenceKind::Counts,
            blocks,
        })
    }

    /// Reads a harvest sheet (the format of `orchard calibrate --harvest`); returns it with the
    /// reader's warnings.
    pub fn harvest(path: &Path) -> Result<(Reference, Vec<String>)> {
        let (h, warnings) = orchard_uav::calibrate::input::read_harvest(path)?;
        let mut blocks: Vec<RefBlock> = Vec::new();
        for r in &h.rows {
            if blocks.iter().any(|b| b.block_id == r.block_id) {
                return Err(Error::bad_input(
                    path,
                    format!(
                        "block `{}` appears more than once (the sheet is keyed by {}); a sweep \
                         compares one flight: keep that flight's rows only",
                        r.block_id,
                        h.key_column.as_deref().unwrap_or("flight/year")
                    ),
                ));
            }
            blocks.push(RefBlock {
                block_id: r.block_id.clone(),
                apples: r.apples,
                mass_kg: Some(r.mass_kg),
            });
        }
        Ok((
            Reference {
                path: path.to_path_buf(),
                kind: ReferenceKind::Harvest,
                blocks,
            },
            warnings,
        ))
    }

    /// Reads a synthetic orchard's truth folder.
    pub fn truth(dir: &Path) -> Result<Reference> {
        let t = Truth::load(dir)?;
        let blocks = t
            .harvest
            .iter()
            .map(|h| RefBlock {
                block_id: h.block_id.clone(),
                apples: Some(h.apples as f64),
                mass_kg: Some(h.mass_kg),
            })
            .collect();
        Ok(Reference {
            path: dir.to_path_buf(),
            kind: ReferenceKind::Truth(Box::new(t)),
            blocks,
        })
    }

    /// Whether any block has a reference count.
    pub fn has_apples(&self) -> bool {
        self.blocks.iter().any(|b| b.apples.is_some())
    }

    /// Whether any block has a reference mass.
    pub fn has_mass(&self) -> bool {
        self.blocks.iter().any(|b| b.mass_kg.is_some())
    }

    /// Checks that every reference block is one of `known` (the polygons' ids): an error listing
    /// the strangers otherwise.
    pub fn check_blocks(&self, known: &[String], polygons: &Path) -> Result<()> {
        let set: BTreeSet<&str> = known.iter().map(|s| s.as_str()).collect();
        let missing: Vec<String> = self
            .blocks
            .iter()
            .filter(|b| !set.contains(b.block_id.as_str()))
            .map(|b| b.block_id.clone())
            .collect();
        if missing.is_empty() {
            return Ok(());
        }
        Err(Error::Mismatch(format!(
            "the reference {} names block(s) that are not in the polygons {}: {} (the polygons hold {})",
            self.path.display(),
            polygons.display(),
            orchard_core::blocks::id_list(&missing),
            orchard_core::blocks::id_list(known)
        )))
    }

    /// The truth restricted to `blocks` (apples and harvest rows of other blocks dropped), for
    /// runs limited with `--only-blocks`.
    pub fn truth_for(&self, blocks: &[String]) -> Option<Truth> {
        let ReferenceKind::Truth(t) = &self.kind else {
            return None;
        };
        let set: BTreeSet<&str> = blocks.iter().map(|s| s.as_str()).collect();
        let mut t = (**t).clone();
        t.apples.retain(|a| set.contains(a.block_id.as_str()));
        t.harvest.retain(|h| set.contains(h.block_id.as_str()));
        Some(t)
    }
}

/// The number a sweep ranks its settings by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Objective {
    /// Mean absolute error of the apple count over blocks (lower is better).
    ApplesMae,
    /// Root-mean-square error of the apple count (lower is better).
    ApplesRmse,
    /// |Σ estimated − Σ reference| apples (lower is better).
    ApplesDiff,
    /// R² of the line reference count ~ estimate (higher is better).
    ApplesR2,
    /// Mean absolute error of the mass, kg (lower is better).
    MassMae,
    /// Root-mean-square error of the mass, kg (lower is better).
    MassRmse,
    /// |Σ estimated − Σ reference| kg (lower is better).
    MassDiff,
    /// R² of the line reference mass ~ estimate (higher is better).
    MassR2,
    /// F1 over all true apples (`--truth` only; higher is better).
    F1,
    /// F1 over true apples ≥ 25 % visible (`--truth` only; higher is better).
    F1Visible25,
}

impl Objective {
    /// Every objective with its command-line name.
    pub const ALL: [(Objective, &'static str); 10] = [
        (Objective::ApplesMae, "apples-mae"),
        (Objective::ApplesRmse, "apples-rmse"),
        (Objective::ApplesDiff, "apples-diff"),
        (Objective::ApplesR2, "apples-r2"),
        (Objective::MassMae, "mass-mae"),
        (Objective::MassRmse, "mass-rmse"),
        (Objective::MassDiff, "mass-diff"),
        (Objective::MassR2, "mass-r2"),
        (Objective::F1, "f1"),
        (Objective::F1Visible25, "f1-visible25"),
    ];

    /// Parses a command-line name (`apples-mae`, `mass-r2`, `f1-visible25`, …).
    pub fn parse(s: &str) -> Result<Objective> {
        Self::ALL
            .iter()
            .find(|(_, n)| *n == s)
            .map(|(o, _)| *o)
            .ok_or_else(|| {
                Error::param(
                    "objective",
                    format!(
                        "unknown objective `{s}`; known: {}",
                        Self::ALL
                            .iter()
                            .map(|(_, n)| *n)
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                )
            })
    }

    /// The command-line name.
    pub fn name(self) -> &'static str {
        Self::ALL
            .iter()
            .find(|(o, _)| *o == self)
            .map(|(_, n)| *n)
            .unwrap_or("?")
    }

    /// A label for plots and reports, with units.
    pub fn label(self) -> &'static str {
        match self {
            Objective::ApplesMae => "apple count MAE per block",
            Objective::ApplesRmse => "apple count RMSE per block",
            Objective::ApplesDiff => "|total apples − reference|",
            Objective::ApplesR2 => "R² of reference count ~ estimate",
            Objective::MassMae => "mass MAE per block (kg)",
            Objective::MassRmse => "mass RMSE per block (kg)",
            Objective::MassDiff => "|total mass − reference| (kg)",
            Objective::MassR2 => "R² of reference mass ~ estimate",
            Objective::F1 => "F1 (all apples)",
            Objective::F1Visible25 => "F1 (apples ≥ 25 % visible)",
        }
    }

    /// Whether higher values are better.
    pub fn higher_is_better(self) -> bool {
        matches!(
            self,
            Objective::ApplesR2 | Objective::MassR2 | Objective::F1 | Objective::F1Visible25
        )
    }

    /// The default for a reference with `compared` blocks (see the module docs).
    pub fn default_for(r: &Reference, compared_mass: usize) -> Objective {
        match r.kind {
            ReferenceKind::Truth(_) => Objective::F1Visible25,
            ReferenceKind::Harvest if compared_mass >= 3 => Objective::MassR2,
            ReferenceKind::Harvest => Objective::MassMae,
            ReferenceKind::Counts if r.has_apples() => Objective::ApplesMae,
            ReferenceKind::Counts => Objective::MassMae,
        }
    }

    /// Checks, before work, that the objective can be computed from this reference over blocks
    /// with `n_apples` reference counts and `n_mass` reference masses.
    pub fn check(self, r: &Reference, n_apples: usize, n_mass: usize) -> Result<()> {
        let truth = matches!(r.kind, ReferenceKind::Truth(_));
        let fail = |m: String| Err(Error::param("objective", m));
        match self {
            Objective::F1 | Objective::F1Visible25 if !truth => fail(format!(
                "`{}` needs a synthetic orchard's truth (--truth DIR)",
                self.name()
            )),
            Objective::ApplesMae | Objective::ApplesRmse | Objective::ApplesDiff
                if n_apples == 0 =>
            {
                fail(format!(
                    "`{}` needs reference apple counts, and {} gives none for the swept blocks",
                    self.name(),
                    r.path.display()
                ))
            }
            Objective::MassMae | Objective::MassRmse | Objective::MassDiff if n_mass == 0 => {
                fail(format!(
                    "`{}` needs reference masses, and {} gives none for the swept blocks",
                    self.name(),
                    r.path.display()
                ))
            }
            Objective::ApplesR2 if n_apples < 3 => fail(format!(
                "`apples-r2` needs reference counts for at least 3 blocks, {n_apples} given"
            )),
            Objective::MassR2 if n_mass < 3 => fail(format!(
                "`mass-r2` needs reference masses for at least 3 blocks, {n_mass} given"
            )),
            _ => Ok(()),
        }
    }
}

/// Errors of one quantity (apples or mass) against the reference.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Errors {
    /// Blocks compared.
    pub n: usize,
    /// Σ estimate − Σ reference.
    pub diff: Option<f64>,
    /// Mean absolute error over blocks.
    pub mae: Option<f64>,
    /// Root-mean-square error over blocks.
    pub rmse: Option<f64>,
    /// R² of the least-squares line reference ~ estimate (≥ 3 blocks, spread on both sides).
    pub r2: Option<f64>,
}

impl Errors {
    /// Errors of `estimate` against `reference` (same order).
    pub fn new(estimate: &[f64], reference: &[f64]) -> Errors {
        let n = estimate.len().min(reference.len());
        if n == 0 {
            return Errors::default();
        }
        let (e, r) = (&estimate[..n], &reference[..n]);
        let diff = e.iter().sum::<f64>() - r.iter().sum::<f64>();
        let mae = e.iter().zip(r).map(|(a, b)| (a - b).abs()).sum::<f64>() / n as f64;
        let fit = evaluate::fit(e, r);
        Errors {
            n,
            diff: Some(diff),
            mae: Some(mae),
            rmse: fit.rmse,
            r2: fit.r2_linear,
        }
    }
}

/// Detection scores against a synthetic truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TruthScores {
    /// Precision over all apples.
    pub precision: Option<f64>,
    /// Recall over all apples.
    pub recall: Option<f64>,
    /// F1 over all apples.
    pub f1: Option<f64>,
    /// Precision over apples ≥ 25 % visible.
    pub precision_visible25: Option<f64>,
    /// Recall over apples ≥ 25 % visible.
    pub recall_visible25: Option<f64>,
    /// F1 over apples ≥ 25 % visible.
    pub f1_visible25: Option<f64>,
    /// Radius MAE over matched apples, metres.
    pub radius_mae_m: Option<f64>,
    /// R² of the line visible (≥ 25 %) mass ~ estimated mass over blocks.
    pub mass_r2_visible25: Option<f64>,
}

impl TruthScores {
    /// From an evaluation.
    pub fn from_evaluation(e: &evaluate::Evaluation) -> TruthScores {
        TruthScores {
            precision: e.all.precision,
            recall: e.all.recall,
            f1: e.all.f1,
            precision_visible25: e.visible25.precision,
            recall_visible25: e.visible25.recall,
            f1_visible25: e.visible25.f1,
            radius_mae_m: e.radius_mae_m,
            mass_r2_visible25: e.mass_vs_visible25.r2_linear,
        }
    }
}

/// The objective's value from a setting's errors and scores.
pub fn objective_value(
    o: Objective,
    apples: &Errors,
    mass: &Errors,
    truth: Option<&TruthScores>,
) -> Option<f64> {
    match o {
        Objective::ApplesMae => apples.mae,
        Objective::ApplesRmse => apples.rmse,
        Objective::ApplesDiff => apples.diff.map(f64::abs),
        Objective::ApplesR2 => apples.r2,
        Objective::MassMae => mass.mae,
        Objective::MassRmse => mass.rmse,
        Objective::MassDiff => mass.diff.map(f64::abs),
        Objective::MassR2 => mass.r2,
        Objective::F1 => truth.and_then(|t| t.f1),
        Objective::F1Visible25 => truth.and_then(|t| t.f1_visible25),
    }
}

/// Index of the best value (ties: the first; `None` values rank last; all `None`: `None`).
pub fn best_index(o: Objective, values: &[Option<f64>]) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (i, v) in values.iter().enumerate() {
        let Some(v) = *v else { continue };
        if !v.is_finite() {
            continue;
        }
        let better = match best {
            None => true,
            Some((_, b)) => {
                if o.higher_is_better() {
                    v > b
                } else {
                    v < b
                }
            }
        };
        if better {
            best = Some((i, v));
        }
    }
    best.map(|(i, _)| i)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_by_hand() {
        let e = Errors::new(&[10.0, 20.0, 35.0], &[12.0, 20.0, 30.0]);
        assert_eq!(e.n, 3);
        assert!((e.diff.unwrap() - 3.0).abs() < 1e-12);
        assert!((e.mae.unwrap() - 7.0 / 3.0).abs() < 1e-12);
        assert!((e.rmse.unwrap() - (29.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!(e.r2.unwrap() > 0.9 && e.r2.unwrap() <= 1.0);
        let one = Errors::new(&[5.0], &[7.0]);
        assert_eq!(one.r2, None);
        assert_eq!(one.mae, Some(2.0));
        assert_eq!(Errors::new(&[], &[]).mae, None);
    }

    #[test]
    fn best_respects_direction_ties_and_missing() {
        let v = [Some(3.0), None, Some(1.0), Some(1.0), Some(f64::NAN)];
        assert_eq!(best_index(Objective::ApplesMae, &v), Some(2));
        assert_eq!(best_index(Objective::F1, &v), Some(0));
        assert_eq!(best_index(Objective::F1, &[None, None]), None);
    }

    #[test]
    fn objective_names_round_trip() {
        for (o, n) in Objective::ALL {
            assert_eq!(Objective::parse(n).unwrap(), o);
            assert_eq!(o.name(), n);
        }
        assert!(Objective::parse("mae")
            .unwrap_err()
            .to_string()
            .contains("apples-mae"));
    }

    #[test]
    fn counts_file_reading() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("c.csv");
        std::fs::write(&p, "block_id,apples\nA,10\nB,\n").unwrap();
        let r = Reference::counts(&p).unwrap();
        assert_eq!(r.blocks.len(), 2);
        assert_eq!(r.blocks[0].apples, Some(10.0));
        assert_eq!(r.blocks[1].apples, None);
        assert!(!r.has_mass());
        assert_eq!(Objective::default_for(&r, 0), Objective::ApplesMae);
        let e = r
            .check_blocks(&["A".into()], Path::new("blocks.geojson"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("B") && e.contains("not in the polygons"), "{e}");
        std::fs::write(&p, "block_id,count\nA,10\n").unwrap();
        assert!(Reference::counts(&p).is_err());
        std::fs::write(&p, "block_id,apples\nA,-1\n").unwrap();
        assert!(Reference::counts(&p).is_err());
        std::fs::write(&p, "block_id,apples\nA,1\nA,2\n").unwrap();
        assert!(Reference::counts(&p)
            .unwrap_err()
            .to_string()
            .contains("twice"));
    }
}

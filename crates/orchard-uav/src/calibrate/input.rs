//! Reading the block estimates (`blocks.csv` from `orchard process`) and the harvest sheet,
//! and joining them by block id.
//!
//! # Interpretation choices
//! - Columns are found by header name, trimmed and case-insensitively. Estimates need
//!   `block_id` and `mass_kg`; `row`, `cultivar`, `apples` and the requested covariates are read
//!   when present; every other column (size classes, earlier calibrated masses) is ignored.
//! - The harvest needs `block_id` and `mass_kg`; `cultivar`, `apples`, `flight` and `year` are
//!   optional. Any other column is ignored *with a warning* naming it: harvest sheets often carry
//!   notes (picker, date), but a misspelt optional column (`cultvar`) must not pass silently.
//! - Several estimate files can be pooled, each under a label (given, or the file stem, or the
//!   parent folder when stems repeat). When the harvest has a `flight` column (else a `year`
//!   column), a harvest row joins the estimates whose label equals that value; without such a
//!   column every estimate file joins the same harvest rows (e.g. two flight heights over one
//!   harvest; the cross-validation then leaves out both pairs of a block together, see
//!   [`super::fit`]).
//! - Masses must be finite and ≥ 0, counts too; a non-numeric, missing, negative or non-finite
//!   value is an error naming the file, line and column. A block id twice in one estimates file,
//!   or twice for the same flight in the harvest, is an error.
//! - When both files give a cultivar and they differ, the join is probably wrong: an error.
//! - The predictor is `mass_kg` (the detected apples) or `mass_total_kg` (the unseen-crop
//!   estimate, [`crate::unseen`]); `mass_total_kg` is also read, when the file has it, for the
//!   comparison of predictors. An empty `mass_total_kg` (a block the unseen model could not
//!   estimate) is not an error: with that predictor the block is left out with a warning naming
//!   it and the file's `mass_total_note`.

use super::table::{opt_text, Table};
use orchard_core::blocks::id_list;
use orchard_core::{Error, Result};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// One estimates file and the label its blocks are pooled under.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimateSource {
    /// The CSV written by `orchard process`.
    pub path: PathBuf,
    /// Its label (flight or year), matched against the harvest's `flight`/`year` column.
    pub label: String,
}

/// One block of an estimates file.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimateRow {
    /// Label of the file it came from.
    pub label: String,
    /// Block id.
    pub block_id: String,
    /// Row of the block, when given.
    pub row: Option<String>,
    /// Cultivar, when given.
    pub cultivar: Option<String>,
    /// Estimated mass of the detected apples, kg.
    pub mass_kg: f64,
    /// Estimated whole mass, seen and unseen, kg (None: no such column, or an empty value).
    pub mass_total_kg: Option<f64>,
    /// Why `mass_total_kg` is empty (the file's `mass_total_note`), when it is.
    pub mass_total_note: Option<String>,
    /// Upper end of the 95 % interval of `mass_total_kg`, kg (None: no such column, or empty).
    pub mass_total_hi_kg: Option<f64>,
    /// Estimated apple count, when the file has an `apples` column.
    pub apples: Option<f64>,
    /// The requested covariates, in the requested order.
    pub covariates: Vec<f64>,
}

impl EstimateRow {
    /// The value of the predictor column `predictor` (`mass_kg` or `mass_total_kg`).
    pub fn predictor(&self, predictor: Predictor) -> Option<f64> {
        match predictor {
            Predictor::MassKg => Some(self.mass_kg),
            Predictor::MassTotalKg => self.mass_total_kg,
        }
    }
}

/// The estimates column a mass calibration reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Predictor {
    /// `mass_kg`: the mass of the detected apples.
    #[default]
    MassKg,
    /// `mass_total_kg`: the unseen-crop model's whole mass.
    MassTotalKg,
}

impl Predictor {
    /// The column name.
    pub fn column(self) -> &'static str {
        match self {
            Predictor::MassKg => "mass_kg",
            Predictor::MassTotalKg => "mass_total_kg",
        }
    }

    /// Parses a column name (case-insensitive).
    pub fn parse(s: &str) -> Result<Predictor> {
        match s.trim().to_ascii_lowercase().as_str() {
            "mass_kg" => Ok(Predictor::MassKg),
            "mass_total_kg" => Ok(Predictor::MassTotalKg),
            other => Err(Error::param(
                "predictor",
                format!("`{other}` is not a predictor (mass_kg or mass_total_kg)"),
            )),
        }
    }
}

/// One row of the harvest sheet.
#[derive(Debug, Clone, PartialEq)]
pub struct HarvestRow {
    /// Block id.
    pub block_id: String,
    /// Flight or year the row belongs to, when the sheet has such a column.
    pub key: Option<String>,
    /// Harvested mass, kg.
    pub mass_kg: f64,
    /// Harvested apple count, when the sheet has an `apples` column.
    pub apples: Option<f64>,
    /// Cultivar, when given.
    pub cultivar: Option<String>,
}

/// The harvest sheet.
#[derive(Debug, Clone, PartialEq)]
pub struct Harvest {
    /// The file.
    pub path: PathBuf,
    /// Its rows in file order.
    pub rows: Vec<HarvestRow>,
    /// `flight` or `year` when rows are keyed by one of them.
    pub key_column: Option<String>,
    /// Whether the sheet gives apple counts.
    pub has_apples: bool,
}

/// An estimate joined to its harvest.
#[derive(Debug, Clone, PartialEq)]
pub struct Pair {
    /// Label of the estimates file.
    pub label: String,
    /// Block id.
    pub block_id: String,
    /// Row, when known.
    pub row: Option<String>,
    /// Cultivar (from the estimates, else from the harvest).
    pub cultivar: Option<String>,
    /// Estimated mass, kg: the predictor's value.
    pub estimate_kg: f64,
    /// Upper end of the predictor's 95 % interval, kg: `mass_total_hi_kg` with the whole-mass
    /// predictor (its calibration weighs blocks by it, see [`super::weights`]), else None.
    pub estimate_hi_kg: Option<f64>,
    /// The block's `mass_kg` and `mass_total_kg` (when given), for the comparison of predictors.
    pub masses: [Option<f64>; 2],
    /// The block's `mass_total_hi_kg`, when given, for the comparison of predictors.
    pub total_hi_kg: Option<f64>,
    /// Harvested mass, kg.
    pub harvest_kg: f64,
    /// Estimated apple count, when both files give counts.
    pub estimate_apples: Option<f64>,
    /// Harvested apple count, when both files give counts.
    pub harvest_apples: Option<f64>,
    /// Covariate values in the requested order.
    pub covariates: Vec<f64>,
    /// Why the pair is left out of the fits (`--exclude-row` / `--exclude-block`), if it is.
    pub excluded: Option<String>,
}

/// Chooses a label for every estimates file: the given ones (one per file), else the file
/// stems, else (when stems repeat) the parent folder names. Labels must be distinct.
pub fn label_sources(paths: &[PathBuf], labels: &[String]) -> Result<Vec<EstimateSource>> {
    let chosen: Vec<String> = if !labels.is_empty() {
        if labels.len() != paths.len() {
            return Err(Error::param(
                "label",
                format!(
                    "{} labels for {} estimate files: give one --label per file, in order",
                    labels.len(),
                    paths.len()
                ),
            ));
        }
        labels.iter().map(|l| l.trim().to_string()).collect()
    } else {
        let stem = |p: &Path| {
            p.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default()
        };
        let stems: Vec<String> = paths.iter().map(|p| stem(p)).collect();
        if distinct(&stems) {
            stems
        } else {
            paths
                .iter()
                .map(|p| {
                    p.parent()
                        .and_then(|d| d.file_name())
                        .map(|s| s.to_string_lossy().into_owned())
                        .unwrap_or_else(|| stem(p))
                })
                .collect()
        }
    };
    if chosen.iter().any(|l| l.is_empty()) || !distinct(&chosen) {
        return Err(Error::param(
            "label",
            format!(
                "estimate files need distinct, non-empty labels (got {:?}); give one --label per file",
                chosen
            ),
        ));
    }
    Ok(paths
        .iter()
        .zip(chosen)
        .map(|(p, label)| EstimateSource {
            path: p.clone(),
            label,
        })
        .collect())
}

fn distinct(v: &[String]) -> bool {
    v.iter().collect::<BTreeSet<_>>().len() == v.len()
}

/// Reads one estimates file. `covariates` are the diagnostic columns to read (lower case);
/// a missing one is an error listing the file's columns.
pub fn read_estimates(source: &EstimateSource, covariates: &[String]) -> Result<Vec<EstimateRow>> {
    let t = Table::read(&source.path)?;
    let c_id = t.require("block_id")?;
    let c_mass = t.require("mass_kg")?;
    let c_row = t.col("row");
    let c_cult = t.col("cultivar");
    let c_apples = t.col("apples");
    let c_total = t.col("mass_total_kg");
    let c_note = t.col("mass_total_note");
    let c_hi = t.col(super::weights::HI_COLUMN);
    let c_cov: Vec<usize> = covariates
        .iter()
        .map(|c| {
            t.col(c).ok_or_else(|| {
                Error::bad_input(
                    &source.path,
                    format!(
                        "covariate `{c}` is not a column of this file (columns: {})",
                        t.header.join(", ")
                    ),
                )
            })
        })
        .collect::<Result<_>>()?;
    let mut seen = BTreeMap::new();
    let mut out = Vec::with_capacity(t.rows.len());
    for (line, rec) in &t.rows {
        let block_id = t.text(rec, c_id);
        if block_id.is_empty() {
            return Err(Error::bad_input(
                &source.path,
                format!("line {line}: empty block_id"),
            ));
        }
        if let Some(first) = seen.insert(block_id.clone(), *line) {
            return Err(Error::bad_input(
                &source.path,
                format!("block `{block_id}` appears twice (lines {first} and {line})"),
            ));
        }
        out.push(EstimateRow {
            label: source.label.clone(),
            row: c_row.and_then(|c| opt_text(t.text(rec, c))),
            cultivar: c_cult.and_then(|c| opt_text(t.text(rec, c))),
            mass_kg: t.amount(*line, rec, c_mass)?,
            mass_total_kg: match c_total {
                Some(c) if !t.text(rec, c).is_empty() => Some(t.amount(*line, rec, c)?),
                _ => None,
            },
            mass_total_note: c_note.and_then(|c| opt_text(t.text(rec, c))),
            mass_total_hi_kg: match c_hi {
                Some(c) if !t.text(rec, c).is_empty() => Some(t.amount(*line, rec, c)?),
                _ => None,
            },
            apples: c_apples.map(|c| t.amount(*line, rec, c)).transpose()?,
            covariates: c_cov
                .iter()
                .map(|&c| t.number(*line, rec, c))
                .collect::<Result<_>>()?,
            block_id,
        });
    }
    if out.is_empty() {
        return Err(Error::bad_input(&source.path, "no blocks in this file"));
    }
    Ok(out)
}

/// Reads the harvest sheet; returns it with warnings (unknown columns).
pub fn read_harvest(path: &Path) -> Result<(Harvest, Vec<String>)> {
    let t = Table::read(path)?;
    let mut warnings = Vec::new();
    let c_id = t.require("block_id")?;
    let c_mass = t.require("mass_kg")?;
    let c_cult = t.col("cultivar");
    let c_apples = t.col("apples");
    let (key_column, c_key) = match (t.col("flight"), t.col("year")) {
        (Some(c), _) => (Some("flight".to_string()), Some(c)),
        (None, Some(c)) => (Some("year".to_string()), Some(c)),
        _ => (None, None),
    };
    const KNOWN: [&str; 6] = [
        "block_id", "mass_kg", "cultivar", "apples", "flight", "year",
    ];
    let unknown: Vec<&str> = t
        .header
        .iter()
        .filter(|h| !KNOWN.contains(&h.as_str()))
        .map(|h| h.as_str())
        .collect();
    if !unknown.is_empty() {
        warnings.push(format!(
            "{}: ignoring unknown column(s) {} (known: {})",
            path.display(),
            unknown
                .iter()
                .map(|u| format!("`{u}`"))
                .collect::<Vec<_>>()
                .join(", "),
            KNOWN.join(", ")
        ));
    }
    let mut seen: BTreeMap<(Option<String>, String), u64> = BTreeMap::new();
    let mut rows = Vec::with_capacity(t.rows.len());
    for (line, rec) in &t.rows {
        let block_id = t.text(rec, c_id);
        if block_id.is_empty() {
            return Err(Error::bad_input(
                path,
                format!("line {line}: empty block_id"),
            ));
        }
        let key = c_key.and_then(|c| opt_text(t.text(rec, c)));
        if c_key.is_some() && key.is_none() {
            return Err(Error::bad_input(
                path,
                format!(
                    "line {line}: empty `{}`",
                    key_column.as_deref().unwrap_or("flight")
                ),
            ));
        }
        if let Some(first) = seen.insert((key.clone(), block_id.clone()), *line) {
            let which = key
                .as_ref()
                .map(|k| format!(" for {} {k}", key_column.as_deref().unwrap_or("")))
                .unwrap_or_default();
            return Err(Error::bad_input(
                path,
                format!("block `{block_id}` appears twice{which} (lines {first} and {line})"),
            ));
        }
        rows.push(HarvestRow {
            mass_kg: t.amount(*line, rec, c_mass)?,
            apples: c_apples.map(|c| t.amount(*line, rec, c)).transpose()?,
            cultivar: c_cult.and_then(|c| opt_text(t.text(rec, c))),
            key,
            block_id,
        });
    }
    if rows.is_empty() {
        return Err(Error::bad_input(path, "no harvest rows in this file"));
    }
    Ok((
        Harvest {
            path: path.to_path_buf(),
            rows,
            key_column,
            has_apples: c_apples.is_some(),
        },
        warnings,
    ))
}

/// Joins estimates to the harvest by (label when the harvest is keyed by flight/year, block
/// id), taking `predictor` as the estimate. Returns the pairs in estimate order with warnings
/// for blocks found on one side only and for blocks without a value of the predictor (left out).
pub fn join(
    estimates: &[EstimateRow],
    harvest: &Harvest,
    predictor: Predictor,
) -> Result<(Vec<Pair>, Vec<String>)> {
    let mut warnings = Vec::new();
    let mut no_value = Vec::new();
    let keyed = harvest.key_column.is_some();
    let mut index: BTreeMap<(Option<&str>, &str), usize> = BTreeMap::new();
    for (i, h) in harvest.rows.iter().enumerate() {
        index.insert((h.key.as_deref(), h.block_id.as_str()), i);
    }
    let mut used = vec![false; harvest.rows.len()];
    let mut pairs = Vec::new();
    let mut missing: BTreeMap<&str, Vec<String>> = BTreeMap::new();
    let mut cultivar_clash = Vec::new();
    for e in estimates {
        let key = keyed.then_some(e.label.as_str());
        let Some(&i) = index.get(&(key, e.block_id.as_str())) else {
            missing
                .entry(&e.label)
                .or_default()
                .push(e.block_id.clone());
            continue;
        };
        used[i] = true;
        let h = &harvest.rows[i];
        let Some(estimate_kg) = e.predictor(predictor) else {
            no_value.push(match &e.mass_total_note {
                Some(n) => format!("{} ({n})", e.block_id),
                None => e.block_id.clone(),
            });
            continue;
        };
        if let (Some(a), Some(b)) = (&e.cultivar, &h.cultivar) {
            if !a.eq_ignore_ascii_case(b) {
                cultivar_clash.push(format!("{} ({a} vs {b})", e.block_id));
            }
        }
        let counts = match (e.apples, h.apples) {
            (Some(a), Some(b)) => (Some(a), Some(b)),
            _ => (None, None),
        };
        pairs.push(Pair {
            label: e.label.clone(),
            block_id: e.block_id.clone(),
            row: e.row.clone(),
            cultivar: e.cultivar.clone().or_else(|| h.cultivar.clone()),
            estimate_kg,
            estimate_hi_kg: match predictor {
                Predictor::MassKg => None,
                Predictor::MassTotalKg => e.mass_total_hi_kg,
            },
            masses: [Some(e.mass_kg), e.mass_total_kg],
            total_hi_kg: e.mass_total_hi_kg,
            harvest_kg: h.mass_kg,
            estimate_apples: counts.0,
            harvest_apples: counts.1,
            covariates: e.covariates.clone(),
            excluded: None,
        });
    }
    if !cultivar_clash.is_empty() {
        return Err(Error::Mismatch(format!(
            "estimates and harvest name different cultivars for block(s) {} — are the block ids \
             of the same orchard?",
            id_list(&cultivar_clash)
        )));
    }
    if !no_value.is_empty() {
        warnings.push(format!(
            "{} block(s) have no `{}` and are left out: {}",
            no_value.len(),
            predictor.column(),
            id_list(&no_value)
        ));
    }
    for (label, ids) in &missing {
        warnings.push(format!(
            "{} block(s) of estimates `{label}` have no harvest row{}: {}",
            ids.len(),
            if keyed {
                format!(
                    " with {} = {label}",
                    harvest.key_column.as_deref().unwrap_or("")
                )
            } else {
                String::new()
            },
            id_list(ids)
        ));
    }
    let unused: Vec<String> = harvest
        .rows
        .iter()
        .zip(&used)
        .filter(|(_, u)| !**u)
        .map(|(h, _)| match &h.key {
            Some(k) => format!("{k}:{}", h.block_id),
            None => h.block_id.clone(),
        })
        .collect();
    if !unused.is_empty() {
        warnings.push(format!(
            "{} harvest row(s) of {} have no estimate: {}",
            unused.len(),
            harvest.path.display(),
            id_list(&unused)
        ));
    }
    Ok((pairs, warnings))
}

/// Marks pairs excluded by row or block id; warns about exclusions that match nothing.
pub fn exclude(pairs: &mut [Pair], rows: &[String], blocks: &[String]) -> Vec<String> {
    let mut warnings = Vec::new();
    let same_row = |a: &str, b: &str| {
        a == b || matches!((a.parse::<f64>(), b.parse::<f64>()), (Ok(x), Ok(y)) if x == y)
    };
    for r in rows {
        let mut hit = false;
        for p in pairs.iter_mut() {
            if p.row
                .as_deref()
                .is_some_and(|pr| same_row(pr.trim(), r.trim()))
            {
                hit = true;
                p.excluded.get_or_insert_with(|| format!("row {r}"));
            }
        }
        if !hit {
            warnings.push(format!("--exclude-row {r} matches no joined block"));
        }
    }
    for b in blocks {
        let mut hit = false;
        for p in pairs.iter_mut() {
            if p.block_id == b.trim() {
                hit = true;
                p.excluded.get_or_insert_with(|| format!("block {b}"));
            }
        }
        if !hit {
            warnings.push(format!("--exclude-block {b} matches no joined block"));
        }
    }
    warnings
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn file(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::File::create(&p)
            .unwrap()
            .write_all(text.as_bytes())
            .unwrap();
        p
    }

    fn src(p: PathBuf) -> EstimateSource {
        EstimateSource {
            path: p,
            label: "f".into(),
        }
    }

    #[test]
    fn reads_by_header_name_and_ignores_extra_columns() {
        let d = tempfile::tempdir().unwrap();
        let p = file(
            d.path(),
            "b.csv",
            "Mass_kg,block_id,extra,Row,cultivar,apples,canopy_density\n12.5,B1,x,3,Gala,80,0.5\n",
        );
        let r = read_estimates(&src(p), &["canopy_density".into()]).unwrap();
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].block_id, "B1");
        assert_eq!(r[0].mass_kg, 12.5);
        assert_eq!(r[0].row.as_deref(), Some("3"));
        assert_eq!(r[0].apples, Some(80.0));
        assert_eq!(r[0].covariates, vec![0.5]);
    }

    #[test]
    fn line_numbers_count_crlf_lines_as_an_editor_does() {
        let d = tempfile::tempdir().unwrap();
        for eol in ["\n", "\r\n"] {
            let text = ["block_id,mass_kg", "B1,3", "", "B2,abc", ""].join(eol);
            let p = file(d.path(), "h.csv", &text);
            let e = read_harvest(&p).unwrap_err().to_string();
            assert!(e.contains("line 4:"), "{eol:?}: {e}");
            let text = ["block_id,mass_kg", "B1,3", "B2,4,5", ""].join(eol);
            let p = file(d.path(), "h.csv", &text);
            let e = read_harvest(&p).unwrap_err().to_string();
            assert!(e.contains("line 3:"), "{eol:?}: {e}");
        }
    }

    #[test]
    fn semicolon_separators_and_decimal_commas_get_a_hint() {
        let d = tempfile::tempdir().unwrap();
        let p = file(d.path(), "h.csv", "block_id;mass_kg\nB1;3,5\n");
        let e = read_harvest(&p).unwrap_err().to_string();
        assert!(e.contains("separates its columns with `;`"), "{e}");
        let p = file(d.path(), "h.csv", "block_id,mass_kg\nB1,\"3,5\"\n");
        let e = read_harvest(&p).unwrap_err().to_string();
        assert!(e.contains("line 2:") && e.contains("decimal commas"), "{e}");
    }

    #[test]
    fn bad_values_are_errors_with_line_and_column() {
        let d = tempfile::tempdir().unwrap();
        for (body, needle) in [
            ("B1,abc\n", "not a number"),
            ("B1,-3\n", "negative"),
            ("B1,NaN\n", "not a finite number"),
            ("B1,\n", "empty"),
            ("B1,3\nB1,4\n", "appears twice"),
        ] {
            let p = file(d.path(), "h.csv", &format!("block_id,mass_kg\n{body}"));
            let e = read_harvest(&p).unwrap_err().to_string();
            assert!(e.contains(needle) && e.contains("h.csv"), "{e}");
            let e = read_estimates(&src(p), &[]).unwrap_err().to_string();
            assert!(e.contains(needle), "{e}");
        }
        let p = file(d.path(), "h.csv", "block_id,mass\nB1,3\n");
        let e = read_harvest(&p).unwrap_err().to_string();
        assert!(e.contains("no `mass_kg` column"), "{e}");
    }

    #[test]
    fn unknown_harvest_column_warns() {
        let d = tempfile::tempdir().unwrap();
        let p = file(d.path(), "h.csv", "block_id,mass_kg,cultvar\nB1,3,Gala\n");
        let (h, w) = read_harvest(&p).unwrap();
        assert_eq!(h.rows.len(), 1);
        assert_eq!(w.len(), 1);
        assert!(w[0].contains("`cultvar`"));
    }

    #[test]
    fn join_warns_both_ways_and_keys_by_flight() {
        let est = |label: &str, id: &str| EstimateRow {
            label: label.into(),
            block_id: id.into(),
            row: None,
            cultivar: None,
            mass_kg: 1.0,
            mass_total_kg: (id != "B").then_some(1.5),
            mass_total_note: (id == "B").then(|| "no detected apples".into()),
            mass_total_hi_kg: (id != "B").then_some(2.5),
            apples: None,
            covariates: vec![],
        };
        let h = |key: Option<&str>, id: &str| HarvestRow {
            block_id: id.into(),
            key: key.map(|k| k.into()),
            mass_kg: 2.0,
            apples: None,
            cultivar: None,
        };
        let harvest = Harvest {
            path: "h.csv".into(),
            rows: vec![
                h(Some("2023"), "A"),
                h(Some("2024"), "A"),
                h(Some("2023"), "C"),
            ],
            key_column: Some("year".into()),
            has_apples: false,
        };
        let three = [est("2023", "A"), est("2023", "B"), est("2024", "A")];
        let (pairs, w) = join(&three, &harvest, Predictor::MassKg).unwrap();
        assert_eq!(pairs.len(), 2);
        assert_eq!(w.len(), 2);
        assert!(w[0].contains("B") && w[0].contains("2023"));
        assert!(w[1].contains("2023:C"));
        assert_eq!(pairs[0].estimate_kg, 1.0);
        // the whole-mass predictor; B has a harvest row here but no mass_total_kg
        let mut with_b = harvest.clone();
        with_b.rows.push(h(Some("2023"), "B"));
        let (pairs, w) = join(&three, &with_b, Predictor::MassTotalKg).unwrap();
        assert_eq!(pairs.len(), 2);
        assert_eq!(pairs[0].estimate_kg, 1.5);
        assert_eq!(pairs[0].masses, [Some(1.0), Some(1.5)]);
        assert!(
            w[0].contains("no `mass_total_kg`") && w[0].contains("B (no detected apples)"),
            "{w:?}"
        );
    }

    #[test]
    fn default_labels_fall_back_to_folders() {
        let s = label_sources(
            &["a/2023/blocks.csv".into(), "a/2024/blocks.csv".into()],
            &[],
        )
        .unwrap();
        assert_eq!(s[0].label, "2023");
        assert_eq!(s[1].label, "2024");
        assert!(label_sources(&["a.csv".into(), "b.csv".into()], &["x".into()]).is_err());
    }
}

//! Applying a saved calibration to an estimates CSV (`orchard process --calibration` and
//! `orchard calibrate --apply`): every column copied, the calibrated columns appended.

use super::*;

/// Summary of [`apply_csv`].
#[derive(Debug, Clone, PartialEq)]
pub struct ApplySummary {
    /// Rows calibrated.
    pub rows: usize,
    /// Rows whose calibrated mass is negative (estimate outside the calibration's range).
    pub negative: usize,
    /// Rows left uncalibrated (empty columns) because their `mass_total_kg` is empty.
    pub missing: usize,
    /// With a per-cultivar calibration: rows whose cultivar has no model of its own, so that
    /// the pooled `all` model calibrated them, by cultivar (empty name: no cultivar given).
    pub pooled: BTreeMap<String, usize>,
}

impl ApplySummary {
    /// The warning for rows of a per-cultivar calibration that the pooled model calibrated
    /// (a cultivar the calibration does not know, or none), with their counts; `None` when
    /// every row got its cultivar's model (or the calibration is pooled only).
    pub fn pooled_warning(&self) -> Option<String> {
        let n: usize = self.pooled.values().sum();
        if n == 0 {
            return None;
        }
        let list: Vec<String> = self
            .pooled
            .iter()
            .map(|(c, k)| {
                if c.is_empty() {
                    format!("no cultivar ({k})")
                } else {
                    format!("`{c}` ({k})")
                }
            })
            .collect();
        Some(format!(
            "{n} block(s) were calibrated with the pooled model because the per-cultivar calibration has no model for their cultivar: {}; check the spelling, or calibrate again with harvests of that cultivar",
            list.join(", ")
        ))
    }
}

/// Applies a calibration to an estimates CSV: copies every column and appends
/// `mass_kg_calibrated`, `mass_kg_calibrated_lower`, `mass_kg_calibrated_upper` (and the same
/// for `apples` when the calibration has apple models and the file an `apples` column),
/// replacing such columns if the file already has them. The mass models read the calibration's
/// predictor column (`mass_kg` or `mass_total_kg`; an empty `mass_total_kg` leaves the row's
/// calibrated columns empty, counted in [`ApplySummary::missing`]). Written atomically to
/// `output`.
pub fn apply_csv(
    cal: &Calibration,
    input_path: &Path,
    output: &Path,
    force: bool,
) -> Result<ApplySummary> {
    orchard_io::atomic::check_writable(output, force)?;
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(input_path)
        .map_err(|e| Error::bad_input(input_path, e.to_string()))?;
    let header: Vec<String> = rdr
        .headers()
        .map_err(|e| Error::bad_input(input_path, e.to_string()))?
        .iter()
        .map(|h| h.to_string())
        .collect();
    let lower: Vec<String> = header.iter().map(|h| h.to_ascii_lowercase()).collect();
    let col = |name: &str| lower.iter().position(|h| h == name);
    let mut targets = vec![Target::Mass];
    if cal.apples.is_some() && col("apples").is_some() {
        targets.push(Target::Apples);
    }
    let new_cols: Vec<String> = targets
        .iter()
        .flat_map(|t| {
            let c = t.column();
            [
                format!("{c}_calibrated"),
                format!("{c}_calibrated_lower"),
                format!("{c}_calibrated_upper"),
            ]
        })
        .collect();
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| !new_cols.contains(&lower[i]))
        .collect();
    // the column each target's model reads: the mass models name theirs
    let source = |t: Target| match t {
        Target::Mass => cal.mass.predictor.to_ascii_lowercase(),
        Target::Apples => t.column().to_string(),
    };
    for t in &targets {
        if col(&source(*t)).is_none() {
            return Err(Error::bad_input(
                input_path,
                format!("no `{}` column", source(*t)),
            ));
        }
        let interval = cal.required_interval_column(*t).map(str::to_string);
        for c in cal.required_covariates(*t).into_iter().chain(interval) {
            if col(&c).is_none() {
                return Err(Error::bad_input(
                    input_path,
                    format!("the calibration needs column `{c}`, which this file lacks"),
                ));
            }
        }
    }
    let c_cult = col("cultivar");
    let by_cultivar = cal.mass.groups.iter().any(|g| g.group != "all");
    let mut pooled: BTreeMap<String, usize> = BTreeMap::new();
    let mut rows_out: Vec<Vec<String>> = Vec::new();
    let (mut negative, mut missing) = (0, 0);
    for rec in rdr.records() {
        let rec = rec.map_err(|e| Error::bad_input(input_path, e.to_string()))?;
        let line = rec.position().map(|p| p.line()).unwrap_or(0);
        let field = |name: &str| col(name).and_then(|i| rec.get(i));
        let numeric = |name: &str| field(name).and_then(|s| s.trim().parse::<f64>().ok());
        let mut out: Vec<String> = keep
            .iter()
            .map(|&i| rec.get(i).unwrap_or("").to_string())
            .collect();
        for t in &targets {
            let column = source(*t);
            // a block the unseen model could not estimate has an empty whole mass
            if column == "mass_total_kg" && field(&column).is_some_and(|s| s.trim().is_empty()) {
                missing += 1;
                out.extend([String::new(), String::new(), String::new()]);
                continue;
            }
            let est = numeric(&column).filter(|v| v.is_finite()).ok_or_else(|| {
                Error::bad_input(
                    input_path,
                    format!("line {line}: `{column}` is not a number"),
                )
            })?;
            let cultivar = c_cult.and_then(|i| rec.get(i)).filter(|s| !s.is_empty());
            let p = cal
                .predict(*t, cultivar, est, &|c: &str| numeric(c))
                .map_err(|e| Error::bad_input(input_path, format!("line {line}: {e}")))?;
            if *t == Target::Mass && p.value < 0.0 {
                negative += 1;
            }
            if *t == Target::Mass && by_cultivar && p.group == "all" {
                *pooled
                    .entry(cultivar.unwrap_or("").trim().to_string())
                    .or_default() += 1;
            }
            out.extend([num(p.value), num(p.lower), num(p.upper)]);
        }
        rows_out.push(out);
    }
    let mut out_header: Vec<String> = keep.iter().map(|&i| header[i].clone()).collect();
    out_header.extend(new_cols);
    orchard_io::atomic::write_with(output, force, |w| {
        let mut wr = csv::Writer::from_writer(w);
        wr.write_record(&out_header)?;
        for r in &rows_out {
            wr.write_record(r)?;
        }
        wr.flush()
    })?;
    Ok(ApplySummary {
        rows: rows_out.len(),
        negative,
        missing,
        pooled,
    })
}

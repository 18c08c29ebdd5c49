//! Outputs of a sweep, each written atomically: `sweep.csv` (one row per setting),
//! `best.toml` (the best setting as a complete config file that `orchard process --config`
//! accepts; the objective and the swept values are in its leading comments, which the config
//! parser ignores), and the heatmap `sweep.png` / `sweep.svg` ([`super::plot`]).

use super::grid::show;
use super::{SettingResult, Swept};
use orchard_core::Result;
use orchard_io::atomic::OutputDir;
use std::io::Write;
use std::time::Instant;

/// The files a sweep writes into its output folder.
pub const OUTPUTS: [&str; 4] = ["sweep.csv", "best.toml", "sweep.png", "sweep.svg"];

fn opt(v: Option<f64>, decimals: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.decimals$}"),
        _ => String::new(),
    }
}

/// The header of `sweep.csv`.
pub fn csv_header(s: &Swept) -> Vec<String> {
    let mut h = vec!["setting".to_string()];
    h.extend(s.plan.grid.params.iter().map(|p| p.name.clone()));
    for c in [
        "total_apples",
        "total_mass_kg",
        "apples_diff",
        "apples_mae",
        "apples_rmse",
        "apples_r2",
        "mass_diff_kg",
        "mass_mae_kg",
        "mass_rmse_kg",
        "mass_r2",
    ] {
        h.push(c.into());
    }
    if s.plan.reference.truth_for(&[]).is_some() {
        for c in [
            "precision",
            "recall",
            "f1",
            "precision_visible25",
            "recall_visible25",
            "f1_visible25",
            "radius_mae_m",
            "mass_r2_visible25",
        ] {
            h.push(c.into());
        }
    }
    h.push(format!("objective_{}", s.plan.objective.name()));
    h.push("best".into());
    h.push("doubled_blocks".into());
    if let Some(first) = s.results.first() {
        for b in &first.blocks {
            h.push(format!("{}_apples", b.block_id));
            h.push(format!("{}_mass_kg", b.block_id));
        }
    }
    h
}

/// One row of `sweep.csv`.
pub fn csv_row(s: &Swept, r: &SettingResult) -> Vec<String> {
    let mut row = vec![r.index.to_string()];
    row.extend(r.values.iter().map(show));
    row.push(r.total_apples.to_string());
    row.push(format!("{:.3}", r.total_mass_kg));
    row.push(opt(r.apples.diff, 0));
    row.push(opt(r.apples.mae, 3));
    row.push(opt(r.apples.rmse, 3));
    row.push(opt(r.apples.r2, 4));
    row.push(opt(r.mass.diff, 3));
    row.push(opt(r.mass.mae, 3));
    row.push(opt(r.mass.rmse, 3));
    row.push(opt(r.mass.r2, 4));
    if s.plan.reference.truth_for(&[]).is_some() {
        let t = r.truth.as_ref();
        let g = |f: fn(&super::TruthScores) -> Option<f64>, d| opt(t.and_then(f), d);
        row.push(g(|t| t.precision, 4));
        row.push(g(|t| t.recall, 4));
        row.push(g(|t| t.f1, 4));
        row.push(g(|t| t.precision_visible25, 4));
        row.push(g(|t| t.recall_visible25, 4));
        row.push(g(|t| t.f1_visible25, 4));
        row.push(g(|t| t.radius_mae_m, 5));
        row.push(g(|t| t.mass_r2_visible25, 4));
    }
    row.push(opt(r.objective, 6));
    row.push(if s.best == Some(r.index) { "1" } else { "0" }.into());
    row.push(r.doubled_blocks.to_string());
    for b in &r.blocks {
        row.push(b.apples.to_string());
        row.push(format!("{:.3}", b.mass_kg));
    }
    row
}

/// Writes `sweep.csv`.
pub fn write_csv(w: &mut dyn Write, s: &Swept) -> std::io::Result<()> {
    let mut c = csv::Writer::from_writer(w);
    c.write_record(csv_header(s))?;
    for r in &s.results {
        c.write_record(csv_row(s, r))?;
    }
    c.flush()?;
    Ok(())
}

/// The text of `best.toml` for the best setting (None when there is none).
pub fn best_toml(s: &Swept) -> Option<String> {
    let b = s.best?;
    let setting = &s.plan.settings[b];
    let r = &s.results[b];
    let mut t = String::new();
    t.push_str(
        "# Best setting of an `orchard sweep`: a complete config for `orchard process --config`.\n",
    );
    t.push_str(&format!(
        "# objective: {} ({}; {} is better) = {}\n",
        s.plan.objective.name(),
        s.plan.objective.label(),
        if s.plan.objective.higher_is_better() {
            "higher"
        } else {
            "lower"
        },
        opt(r.objective, 6)
    ));
    t.push_str(&format!(
        "# reference: {}\n",
        s.plan
            .reference
            .path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    ));
    t.push_str(&format!(
        "# setting {} of {}:\n",
        setting.index,
        s.plan.settings.len()
    ));
    for (p, v) in s.plan.grid.params.iter().zip(&setting.values) {
        t.push_str(&format!("#   {} = {}\n", p.name, show(v)));
    }
    t.push_str(&format!(
        "# apples {}, mass {:.3} kg over {} block(s)\n\n",
        r.total_apples,
        r.total_mass_kg,
        r.blocks.len()
    ));
    t.push_str(&setting.config.to_toml());
    Some(t)
}

/// Writes every output (checked against `force` first, so a refused sweep writes nothing).
pub fn write_outputs(dir: &OutputDir, s: &mut Swept) -> Result<()> {
    let t = Instant::now();
    dir.check(&OUTPUTS)?;
    dir.write_with("sweep.csv", |w| write_csv(w, s))?;
    if let Some(text) = best_toml(s) {
        dir.write_with("best.toml", |w| w.write_all(text.as_bytes()))?;
    }
    super::plot::write_heatmap(dir, s)?;
    s.timings.write = t.elapsed().as_secs_f64();
    Ok(())
}

//! The outputs of `process`, each written atomically (temporary file + rename):
//! `blocks.csv`, `apples.csv`, `blocks.geojson`, `apples.geojson`, `yield_map.png`/`.svg` and
//! `manifest.json`. All but the manifest (which holds timings) are byte-identical for the same
//! input, config and seed, whatever the thread count: numbers are printed with fixed decimals
//! and rows follow block order.
//!
//! GeoJSON goes through [`orchard_io::write_polygons`] (named EPSG `crs` member, which QGIS and
//! GDAL read): blocks with their attributes and yield columns, apples as 3D points (x, y, z).

use super::{InputFile, Processed};
use crate::config::Config;
use orchard_core::Result;
use orchard_io::atomic::OutputDir;
use orchard_io::write_polygons::{write_blocks_geojson, write_points_geojson, Column};
use orchard_uav::yields::size_class_names;
use serde_json::{json, Value};
use std::io::Write;

/// File names `process` writes, in order.
pub const OUTPUTS: [&str; 7] = [
    "blocks.csv",
    "apples.csv",
    "blocks.geojson",
    "apples.geojson",
    "yield_map.png",
    "yield_map.svg",
    "manifest.json",
];

/// The fixed columns of `blocks.csv`, before the size classes.
pub const BLOCK_COLUMNS: [&str; 13] = [
    "block_id",
    "row",
    "cultivar",
    "points_in_block",
    "red_points",
    "apples",
    "mean_diameter_mm",
    "volume_m3",
    "mass_kg",
    "canopy_points",
    "canopy_density",
    "red_share",
    "explained_share",
];

/// The whole-crop columns of `blocks.csv`, after the size classes ([`orchard_uav::unseen`]); empty
/// values where the block could not be modelled, with the reason in `mass_total_note`.
pub const UNSEEN_COLUMNS: [&str; 7] = [
    "mass_total_kg",
    "mass_total_lo_kg",
    "mass_total_hi_kg",
    "apples_total",
    "seen_share",
    "mass_total_note",
    "ray_depth_m",
];

fn opt(v: Option<f64>, decimals: usize) -> String {
    v.filter(|x| x.is_finite())
        .map(|x| format!("{x:.decimals$}"))
        .unwrap_or_default()
}

/// The columns of `apples.csv`.
pub const APPLE_COLUMNS: [&str; 9] = [
    "apple_id", "block_id", "x", "y", "z", "radius_m", "pass", "inliers", "rms_m",
];

/// Writes `blocks.csv` (header and one row per block).
pub fn write_blocks_csv(w: &mut dyn Write, p: &Processed) -> std::io::Result<()> {
    let mut header: Vec<String> = BLOCK_COLUMNS.iter().map(|s| s.to_string()).collect();
    header.extend(size_class_names());
    header.extend(UNSEEN_COLUMNS.iter().map(|s| s.to_string()));
    let mut csv = csv::Writer::from_writer(w);
    csv.write_record(&header)?;
    for r in &p.results {
        let b = &p.blocks.blocks[r.index];
        let y = &r.yields;
        let mut rec = vec![
            b.id.clone(),
            b.row.clone().unwrap_or_default(),
            b.cultivar.clone().unwrap_or_default(),
            r.points_in_block.to_string(),
            r.red_points.to_string(),
            y.apples.to_string(),
            format!("{:.2}", y.mean_diameter_mm),
            format!("{:.6}", y.volume_m3),
            format!("{:.3}", y.mass_kg),
            r.canopy_points.to_string(),
            format!("{:.3}", r.canopy_density),
            format!("{:.6}", r.red_share),
            format!("{:.6}", r.explained_share),
        ];
        rec.extend(y.size_classes.iter().map(|c| c.to_string()));
        let u = &r.unseen;
        rec.extend([
            opt(u.mass_total_kg, 3),
            opt(u.mass_total_lo_kg, 3),
            opt(u.mass_total_hi_kg, 3),
            opt(u.apples_total, 1),
            opt(u.seen_share, 4),
            u.note.clone(),
            opt(u.ray_depth_m, 4),
        ]);
        csv.write_record(&rec)?;
    }
    csv.flush()
}

/// Writes `apples.csv`; apple ids run from 1 over blocks in block order.
pub fn write_apples_csv(w: &mut dyn Write, p: &Processed) -> std::io::Result<()> {
    let mut csv = csv::Writer::from_writer(w);
    csv.write_record(APPLE_COLUMNS)?;
    let mut id = 0u64;
    for r in &p.results {
        for a in &r.detection.apples {
            id += 1;
            csv.write_record([
                id.to_string(),
                r.block_id.clone(),
                format!("{:.4}", a.centre[0]),
                format!("{:.4}", a.centre[1]),
                format!("{:.4}", a.centre[2]),
                format!("{:.5}", a.radius),
                a.pass.to_string(),
                a.inliers.to_string(),
                format!("{:.5}", a.rms),
            ])?;
        }
    }
    csv.flush()
}

fn round(v: f64, decimals: i32) -> Value {
    if !v.is_finite() {
        return Value::Null;
    }
    let s = 10f64.powi(decimals);
    json!((v * s).round() / s)
}

/// The yield columns of `blocks.geojson`, one value per block.
pub fn block_columns(p: &Processed) -> Vec<Column> {
    let r = &p.results;
    let int = |name: &str, f: &dyn Fn(&super::BlockResult) -> u64| {
        Column::int(name, r.iter().map(|x| f(x) as i64).collect())
    };
    let num = |name: &str, f: &dyn Fn(&super::BlockResult) -> f64| {
        Column::num(name, r.iter().map(f).collect())
    };
    let mut cols = vec![
        int("points_in_block", &|x| x.points_in_block),
        int("red_points", &|x| x.red_points as u64),
        int("apples", &|x| x.yields.apples as u64),
        num("mean_diameter_mm", &|x| x.yields.mean_diameter_mm),
        num("volume_m3", &|x| x.yields.volume_m3),
        num("mass_kg", &|x| x.yields.mass_kg),
        int("canopy_points", &|x| x.canopy_points),
        num("canopy_density", &|x| x.canopy_density),
        num("red_share", &|x| x.red_share),
        num("explained_share", &|x| x.explained_share),
    ];
    for (k, name) in size_class_names().iter().enumerate() {
        cols.push(Column::int(
            name,
            r.iter().map(|x| x.yields.size_classes[k] as i64).collect(),
        ));
    }
    let nan = |v: Option<f64>| v.unwrap_or(f64::NAN);
    cols.extend([
        num("mass_total_kg", &|x| nan(x.unseen.mass_total_kg)),
        num("mass_total_lo_kg", &|x| nan(x.unseen.mass_total_lo_kg)),
        num("mass_total_hi_kg", &|x| nan(x.unseen.mass_total_hi_kg)),
        num("apples_total", &|x| nan(x.unseen.apples_total)),
        num("seen_share", &|x| nan(x.unseen.seen_share)),
        Column::text(
            "mass_total_note",
            r.iter().map(|x| x.unseen.note.clone()).collect(),
        ),
    ]);
    cols
}

/// Apple centres (world coordinates) and their columns, apple ids from 1 in block order.
pub fn apple_columns(p: &Processed) -> (Vec<[f64; 3]>, Vec<Column>) {
    let mut xyz = Vec::new();
    let (mut id, mut block, mut radius, mut dia, mut pass, mut inl, mut rms) =
        (vec![], vec![], vec![], vec![], vec![], vec![], vec![]);
    for r in &p.results {
        for a in &r.detection.apples {
            xyz.push(a.centre);
            id.push(xyz.len() as i64);
            block.push(r.block_id.clone());
            radius.push(a.radius);
            dia.push(2000.0 * a.radius);
            pass.push(a.pass as i64);
            inl.push(a.inliers as i64);
            rms.push(a.rms);
        }
    }
    let cols = vec![
        Column::int("apple_id", id),
        Column::text("block_id", block),
        Column::num("radius_m", radius),
        Column::num("diameter_mm", dia),
        Column::int("pass", pass),
        Column::int("inliers", inl),
        Column::num("rms_m", rms),
    ];
    (xyz, cols)
}

/// `manifest.json`: tool version, effective config, seed, inputs (size, fingerprint: see
/// [`super::fingerprint`]; the top-level `checksum` names the mode), counts after
/// every stage, time per stage, warnings.
pub fn manifest(p: &Processed, cfg: &Config, inputs: &[InputFile]) -> Value {
    let apples: usize = p.results.iter().map(|r| r.yields.apples).sum();
    let mass: f64 = p.results.iter().map(|r| r.yields.mass_kg).sum();
    let passes = p
        .results
        .iter()
        .map(|r| r.detection.passes.len())
        .max()
        .unwrap_or(0);
    let per_pass: Vec<Value> = (0..passes)
        .map(|k| {
            let mut s = orchard_uav::detect::PassStats {
                pass: k as u32 + 1,
                ..Default::default()
            };
            for r in &p.results {
                if let Some(q) = r.detection.passes.get(k) {
                    s.add(q);
                }
            }
            serde_json::to_value(s).unwrap_or(Value::Null)
        })
        .collect();
    let blocks: Vec<Value> = p
        .results
        .iter()
        .map(|r| {
            json!({
                "block_id": r.block_id,
                "points_in_block": r.points_in_block,
                "red_points": r.red_points,
                "apples": r.yields.apples,
                "mass_kg": round(r.yields.mass_kg, 3),
                "density_kg_m3": r.yields.density_kg_m3,
                "explained_points": r.detection.explained_points,
                "invalid_points": r.detection.invalid_points,
                "passes": r.detection.passes,
                "rejected": r.detection.rejected,
                "doubling": r.detection.doubling,
                "seconds": round(r.seconds, 4),
            })
        })
        .collect();
    json!({
        "tool": "orchard",
        "version": env!("CARGO_PKG_VERSION"),
        "command": "process",
        "seed": p.seed,
        "ground_filter": p.ground_filter,
        "ground_mode": p.ground_mode,
        "config": cfg,
        "inputs": inputs,
        "checksum": inputs.first().map(|i| json!({
            "mode": i.checksum,
            "covers": i.checksum.description(),
        })),
        "cloud": p.cloud,
        "cloud_units": p.units,
        "polygons_reprojected": p.reprojection,
        "counts": {
            "read": p.counts,
            "blocks": p.results.len(),
            "apples": apples,
            "mass_kg": round(mass, 3),
            "passes": per_pass,
        },
        "blocks": blocks,
        "doubled_blocks": p.results.iter().filter(|r| r.detection.doubling.suspected)
            .map(|r| r.block_id.clone()).collect::<Vec<_>>(),
        "timings_s": p.timings,
        "warnings": p.warnings,
        "outputs": OUTPUTS,
    })
}

fn write_json(w: &mut dyn Write, v: &Value) -> std::io::Result<()> {
    serde_json::to_writer_pretty(&mut *w, v).map_err(std::io::Error::other)?;
    writeln!(w)
}

/// Writes every output into `dir` (checked for existing files first, so a refused run leaves
/// nothing behind). `inputs` are the described input files for the manifest. Fills
/// `p.timings.write`.
pub fn write_outputs(
    dir: &OutputDir,
    p: &mut Processed,
    cfg: &Config,
    inputs: &[InputFile],
) -> Result<()> {
    write_outputs_with_notes(dir, p, cfg, inputs, serde_json::Map::new())
}

/// [`write_outputs`] with extra top-level manifest keys (`merge` records its parts there).
pub fn write_outputs_with_notes(
    dir: &OutputDir,
    p: &mut Processed,
    cfg: &Config,
    inputs: &[InputFile],
    notes: serde_json::Map<String, Value>,
) -> Result<()> {
    let t = std::time::Instant::now();
    dir.check(&OUTPUTS)?;
    dir.write_with("blocks.csv", |w| write_blocks_csv(w, p))?;
    dir.write_with("apples.csv", |w| write_apples_csv(w, p))?;
    // The blocks carry their own CRS; when the polygon file names none, the cloud's is used.
    let crs = p.blocks.crs.clone().or_else(|| p.cloud.crs.clone());
    let mut blocks = p.blocks.clone();
    blocks.crs = crs.clone();
    write_blocks_geojson(
        &dir.path("blocks.geojson"),
        &blocks,
        &block_columns(p),
        dir.force,
    )?;
    let (xyz, cols) = apple_columns(p);
    write_points_geojson(
        &dir.path("apples.geojson"),
        crs.as_ref(),
        &xyz,
        &cols,
        dir.force,
    )?;
    // The map is an illustration: when the polygons cannot be drawn (e.g. coordinates near
    // 1e308), the run warns and writes the tables without it.
    let map_drawn = match super::plot::yield_map_svg(p) {
        Ok(svg) => {
            // a failure here is a write error (disk full): the run fails
            super::plot::write_yield_map_files(dir, p, &svg)?;
            true
        }
        Err(e) => {
            p.warnings
                .push(format!("yield_map.png and yield_map.svg not written: {e}"));
            false
        }
    };
    p.timings.write = t.elapsed().as_secs_f64();
    p.timings.total += p.timings.write;
    let mut m = manifest(p, cfg, inputs);
    if let Some(obj) = m.as_object_mut() {
        obj.extend(notes);
    }
    if !map_drawn {
        let written: Vec<&str> = OUTPUTS
            .iter()
            .copied()
            .filter(|n| !n.starts_with("yield_map."))
            .collect();
        m["outputs"] = json!(written);
    }
    dir.write_with("manifest.json", |w| write_json(w, &m))?;
    Ok(())
}

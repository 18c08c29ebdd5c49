//! `orchard info FILE…`: what a cloud or polygon file holds (like `pdal info` / `lasinfo`).
//! One failing file is reported and the rest still described; the exit code is 1 if any failed.

use super::Common;
use orchard::cloud::{Bounds, PointChunk};
use orchard::io::polygons::read_blocks;
use orchard::io::reader::{CloudReader, DEFAULT_CHUNK};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// Arguments of `orchard info`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Cloud files (LAS/LAZ/COPC/PLY), polygon files (.shp/.geojson/.gpkg), 2D LiDAR scan
    /// files (.csv/.dat) and ROS bags (rosbag2 folder, .mcap, .db3, ROS 1 .bag).
    #[arg(required = true, value_name = "FILE")]
    pub files: Vec<PathBuf>,
    /// Print JSON (one array of objects) for scripts.
    #[arg(long)]
    pub json: bool,
    /// Read every point: verifies the point count and computes the real bounds (PLY headers
    /// have no bounds, so PLY files are always read in full).
    #[arg(long)]
    pub check: bool,
}

fn is_polygon_file(p: &Path) -> bool {
    matches!(
        p.extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .as_deref(),
        Some("shp" | "geojson" | "json" | "gpkg")
    )
}

/// Scan files of the 2D LiDAR (CSV, BreezySLAM .dat): described by [`orchard::lidar2d::scan_info`].
fn is_scan_file(p: &Path) -> bool {
    matches!(
        p.extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .as_deref(),
        Some("csv" | "dat")
    )
}

fn bounds_json(b: &Bounds) -> Value {
    if b.is_empty() {
        Value::Null
    } else {
        json!({"min": b.min, "max": b.max})
    }
}

fn describe_cloud(path: &Path, check: bool) -> orchard_core::Result<Value> {
    let mut reader = CloudReader::open(path)?;
    let info = reader.info().clone();
    let is_ply = matches!(info.format, orchard::cloud::CloudFormat::Ply { .. });
    let mut v = serde_json::to_value(&info).unwrap_or(Value::Null);
    v["kind"] = json!("cloud");
    v["bounds"] = bounds_json(&info.bounds);
    v["units"] = json!(orchard::crs::Units::of(info.crs.as_ref(), None));
    if check || is_ply {
        let mut chunk = PointChunk::default();
        let mut bounds = Bounds::empty();
        let (mut n, mut invalid) = (0u64, 0u64);
        while reader.read_chunk(DEFAULT_CHUNK, &mut chunk)? > 0 {
            for i in 0..chunk.len() {
                let p = [chunk.x[i], chunk.y[i], chunk.z[i]];
                if p.iter().all(|c| c.is_finite()) {
                    bounds.grow(p);
                } else {
                    invalid += 1;
                }
            }
            n += chunk.len() as u64;
        }
        v["points_read"] = json!(n);
        v["points_invalid"] = json!(invalid);
        v["bounds_read"] = bounds_json(&bounds);
        if is_ply {
            v["bounds"] = bounds_json(&bounds);
        }
    }
    // Some warnings about the file are known only once it has been read to the end.
    let warnings = &reader.info().warnings;
    if !warnings.is_empty() {
        v["warnings"] = json!(warnings);
    }
    for w in warnings {
        errln!("warning: {w}");
    }
    Ok(v)
}

/// The polygons' CRS as PROJ describes it, and (when `cloud_crs`, the CRS of the first cloud
/// named in the same `info`, is given) what reprojecting them to it does.
fn describe_polygon_crs(
    set: &orchard::blocks::BlockSet,
    cloud_crs: Option<&orchard::crs::Crs>,
) -> (Value, Value) {
    let proj = match set.crs.as_ref().map(|c| c.proj_definition()) {
        Some(Ok(p)) => json!(p),
        Some(Err(why)) => json!({ "error": why }),
        None => Value::Null,
    };
    let reprojection = match cloud_crs {
        Some(to) => {
            let mut copy = set.clone();
            match orchard::reproject::reproject_blocks(&mut copy, Some(to)) {
                Ok(Some(r)) => json!(r),
                Ok(None) => json!("none needed"),
                Err(e) => json!({ "error": e.to_string() }),
            }
        }
        None => Value::Null,
    };
    (proj, reprojection)
}

fn describe_polygons(
    path: &Path,
    cloud_crs: Option<&orchard::crs::Crs>,
) -> orchard_core::Result<(Value, Vec<String>)> {
    let (set, warnings) = read_blocks(path, &orchard::blocks::BlockColumns::default())?;
    let mut bounds = Bounds::empty();
    let mut fields: Vec<String> = Vec::new();
    for b in &set.blocks {
        for p in &b.geometry.0 {
            for c in p.exterior().0.iter() {
                bounds.grow([c.x, c.y, 0.0]);
            }
        }
        for k in b.attributes.keys() {
            if !fields.contains(k) {
                fields.push(k.clone());
            }
        }
    }
    let holes: usize = set
        .blocks
        .iter()
        .flat_map(|b| b.geometry.0.iter())
        .map(|p| p.interiors().len())
        .sum();
    let parts: usize = set.blocks.iter().map(|b| b.geometry.0.len()).sum();
    let (proj, reprojection) = describe_polygon_crs(&set, cloud_crs);
    let mut v = json!({
        "kind": "polygons",
        "path": path,
        "features": set.blocks.len(),
        "polygon_parts": parts,
        "holes": holes,
        "attributes": fields,
        "crs": set.crs,
        "bounds": {"min": [bounds.min[0], bounds.min[1]], "max": [bounds.max[0], bounds.max[1]]},
        "block_ids": set.blocks.iter().take(20).map(|b| b.id.clone()).collect::<Vec<_>>(),
        "crs_proj": proj,
    });
    if !reprojection.is_null() {
        v["reprojection_to_cloud"] = reprojection;
    }
    Ok((v, warnings))
}

fn print_text(v: &Value) -> anyhow::Result<()> {
    if v["kind"] == "bag" {
        return super::bag_info::print_text(v);
    }
    outln!("{}", v["path"].as_str().unwrap_or("?"));
    if let Value::Object(map) = v {
        for (k, val) in map {
            if k == "path" {
                continue;
            }
            let text = match val {
                Value::String(s) => s.clone(),
                other => other.to_string(),
            };
            outln!("  {k:<14} {text}");
        }
    }
    Ok(())
}

/// Describes each file; fails (exit 1) if any file could not be read.
pub fn run(args: &Args, common: &Common) -> anyhow::Result<()> {
    let mut all = Vec::new();
    let mut failed = 0;
    // The CRS of the first cloud named, against which polygon files are described.
    let cloud_crs = if args.files.iter().any(|f| is_polygon_file(f)) {
        args.files
            .iter()
            .filter(|f| {
                !is_polygon_file(f) && !is_scan_file(f) && !orchard::lidar2d::bag::is_bag(f)
            })
            .find_map(|f| CloudReader::open(f).ok().and_then(|r| r.info().crs.clone()))
    } else {
        None
    };
    for f in &args.files {
        let result = if is_polygon_file(f) {
            describe_polygons(f, cloud_crs.as_ref()).map(|(v, w)| {
                for w in w {
                    errln!("warning: {w}");
                }
                v
            })
        } else if orchard::lidar2d::bag::is_bag(f) {
            super::bag_info::describe(f)
        } else if is_scan_file(f) {
            let scan_params = common.load_config()?.lidar2d.scan;
            orchard::lidar2d::scan_info::scan_info(f, &scan_params)
                .map(|i| serde_json::to_value(i).unwrap_or(Value::Null))
        } else {
            describe_cloud(f, args.check)
        };
        match result {
            Ok(v) => {
                if !args.json {
                    print_text(&v)?;
                }
                all.push(v);
            }
            Err(e) => {
                failed += 1;
                errln!("error: {e}");
                all.push(json!({"path": f, "error": e.to_string()}));
            }
        }
    }
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&all)?);
    }
    if failed > 0 {
        anyhow::bail!("{failed} of {} file(s) could not be read", args.files.len());
    }
    Ok(())
}

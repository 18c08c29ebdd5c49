//! `orchard process`: apples and yield per block from one flight's cloud and the block polygons.
//! Writes `DIR/blocks.csv`, `apples.csv`, `blocks.geojson`, `apples.geojson`, `yield_map.png`,
//! `yield_map.svg` and `manifest.json` (see [`orchard::process`]), then prints a per-block table.

use super::{progress, Common};
use anyhow::Context;
use orchard::process::part::{Part, PART_FILE};
use orchard::process::{self, write::OUTPUTS, ProcessOptions};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};

/// Arguments of `orchard process`.
#[derive(Debug, clap::Args)]
#[command(mut_args(super::help_of(
    "blocks",
    "Block polygons (.shp, .geojson, .gpkg) with block id, row and cultivar columns"
)))]
pub struct Args {
    /// The flight's cloud and polygons, and the output folder.
    #[command(flatten)]
    pub flight: super::FlightArgs,
    /// Ground handling: `local` (default: red points less than `[local_ground] min_height_m`
    /// above the lowest points of a coarse raster are dropped, in the same read of the cloud:
    /// fallen apples and plates), `csf` (cloth simulation filter, config section `[ground]`;
    /// reads the cloud one more time; `canopy_points` then counts non-ground points only) or
    /// `none` (every red point is a fruit candidate, as the paper's default run).
    #[arg(long, value_parser = ["local", "none", "csf"], default_value = "local")]
    pub ground: String,
    /// A calibration from `orchard calibrate`: adds `mass_kg_calibrated` with its 95 %
    /// prediction interval (`_lower`, `_upper`) to blocks.csv (and the same for apples when the
    /// calibration has a count model).
    #[arg(long, value_name = "TOML")]
    pub calibration: Option<PathBuf>,
    /// Only these blocks (comma-separated ids): outputs hold just them, each with the result it
    /// has in a whole run, plus `part.json` for `orchard merge`.
    #[arg(long, value_delimiter = ',', value_name = "IDS")]
    pub only_blocks: Vec<String>,
    /// What the manifest's input fingerprint covers: `quick` (size + modification time + BLAKE3
    /// of the first and last MiB: reads 2 MiB per file), `blake3` (BLAKE3 of the whole file, on
    /// all cores) or `full` (BLAKE3 and SHA-256 of the whole file, filling `sha256`).
    #[arg(long, value_parser = ["quick", "blake3", "full"], default_value = "quick")]
    pub checksum: String,
    /// The unit of the cloud's coordinates when its CRS states a wrong one or none (`metre`,
    /// `foot`, `us-foot`); default: as the CRS says, metres when it says nothing. A cloud in
    /// feet or degrees is refused (every parameter is in metres).
    #[arg(long, value_name = "UNIT", value_parser = parse_units)]
    pub cloud_units: Option<orchard::crs::LinearUnit>,
    /// Polygon attribute columns.
    #[command(flatten)]
    pub columns: super::BlockColumnArgs,
}

/// Parses `--cloud-units` (of `process` and `sweep`).
pub fn parse_units(s: &str) -> Result<orchard::crs::LinearUnit, String> {
    orchard::crs::LinearUnit::parse(s)
        .filter(|u| *u != orchard::crs::LinearUnit::Degree)
        .ok_or_else(|| format!("`{s}` is not a unit: metre, foot (international) or us-foot"))
}

/// Runs `orchard process`.
pub fn run(args: &Args, common: &Common) -> anyhow::Result<()> {
    let mut cfg = common.load_config()?;
    args.columns.apply(&mut cfg.blocks);
    // Parameters and existing outputs are checked before any work.
    cfg.detect.check()?;
    cfg.yields.check()?;
    cfg.colour.check()?;
    if args.ground == "csf" {
        cfg.ground.check()?;
    }
    let calibration = match &args.calibration {
        Some(path) => Some(load_calibration(path)?),
        None => None,
    };
    let only = super::clean_ids(&args.only_blocks);
    // One output set: staged beside --out, swapped in at the end (nothing left on failure).
    let calibration_file: Vec<PathBuf> = args.calibration.iter().cloned().collect();
    let mut out_set = args.flight.begin_outputs(common.force, &calibration_file)?;
    out_set.check(&OUTPUTS)?;
    if !only.is_empty() {
        out_set.check(&[PART_FILE])?;
    }
    let out_dir = out_set.dir();

    // Fingerprints run alongside the pipeline (the files are in the page cache after the read).
    let files = process::input_files(&args.flight.cloud, &args.flight.blocks);
    let mode = process::ChecksumMode::parse(&args.checksum)?;
    let hasher = std::thread::spawn(move || {
        let t = std::time::Instant::now();
        let r: orchard_core::Result<Vec<_>> = files
            .iter()
            .map(|f| process::describe_input(f, mode))
            .collect();
        (r, t.elapsed().as_secs_f64())
    });

    let header = orchard::io::CloudReader::point_count(&args.flight.cloud)?;
    let bar = progress::bar(header, "clip", common.quiet);
    let blocks_bar = progress::bar(0, "detect", common.quiet);
    let done = AtomicU64::new(0);
    let opts = ProcessOptions {
        ground: args.ground == "csf",
        local_ground: args.ground == "local",
        only_blocks: only.clone(),
        cloud_units: args.cloud_units,
        // spilled points go into the staging folder beside --out: removed with it
        spill_dir: Some(out_dir.dir.clone()),
    };
    let mut processed = process::process(
        &args.flight.cloud,
        &args.flight.blocks,
        &cfg,
        &opts,
        &progress::Bars::new(common.quiet),
        &|n| bar.set_position(n),
        &|total| {
            let k = done.fetch_add(1, Ordering::Relaxed) + 1;
            blocks_bar.set_length(total as u64);
            blocks_bar.set_position(k);
        },
    )
    .with_context(|| format!("processing {}", args.flight.cloud.display()))?;
    bar.finish_and_clear();
    blocks_bar.finish_and_clear();

    let (inputs, hash_s) = hasher
        .join()
        .map_err(|_| anyhow::anyhow!("the checksum thread failed"))?;
    let inputs = inputs?;
    processed.timings.checksums = hash_s;
    // A limited run says so in its manifest: counts in blocks cover these blocks only.
    let mut notes = serde_json::Map::new();
    if !only.is_empty() {
        let ids: Vec<&str> = processed
            .results
            .iter()
            .map(|r| r.block_id.as_str())
            .collect();
        notes.insert("only_blocks".into(), serde_json::json!(ids));
    }
    process::write::write_outputs_with_notes(out_dir, &mut processed, &cfg, &inputs, notes)
        .with_context(|| format!("writing outputs to {}", args.flight.out.display()))?;
    if !only.is_empty() {
        Part::of(&processed, &cfg, &inputs)
            .write(out_dir)
            .with_context(|| format!("writing the part record to {}", args.flight.out.display()))?;
    }
    if let Some(cal) = &calibration {
        // blocks.csv was just written by this run: rewrite it (atomically) with the columns added
        let path = out_dir.path("blocks.csv");
        let summary = orchard::calibrate::apply_csv(cal, &path, &path, true)
            .with_context(|| "applying the calibration to blocks.csv")?;
        if let Some(w) = summary.pooled_warning() {
            errln!("warning: {w}");
        }
        if summary.negative > 0 {
            errln!(
                "warning: {} block(s) get a negative calibrated mass: their estimate lies outside the range the calibration was fitted on",
                summary.negative
            );
        }
    }

    super::commit_outputs(out_set, &mut processed.warnings)?;
    if !common.quiet {
        print_table(&processed)?;
        let t = &processed.timings;
        errln!(
            "time: blocks {:.2} s, ground {:.2} s, read+clip {:.2} s, detect {:.2} s (sum over blocks {:.2} s), write {:.2} s; total {:.2} s",
            t.read_blocks, t.ground, t.clip, t.detect, t.detect_block_sum, t.write, t.total
        );
        let s = &processed.spilled;
        if s.bytes > 0 {
            errln!(
                "spilled {:.1} MB of the blocks' points to {} temporary file(s) ({} time(s) over [process] memory_budget_mb = {})",
                s.bytes as f64 * 1e-6,
                s.files,
                s.spills,
                cfg.process.memory_budget_mb
            );
        }
        errln!("outputs in {}", args.flight.out.display());
    }
    Ok(())
}

/// Loads a calibration and checks, before any work, that every covariate it needs is a column
/// that `process` writes.
fn load_calibration(path: &std::path::Path) -> anyhow::Result<orchard::calibrate::Calibration> {
    use orchard::calibrate::{Calibration, Target};
    let cal = Calibration::load(path)?;
    for target in [Target::Mass, Target::Apples] {
        for c in cal.required_covariates(target) {
            if !process::write::BLOCK_COLUMNS.contains(&c.as_str()) {
                anyhow::bail!(
                    "{}: the calibration needs covariate `{c}`, which `process` does not write (it writes {})",
                    path.display(),
                    process::write::BLOCK_COLUMNS.join(", ")
                );
            }
        }
    }
    Ok(cal)
}

/// Prints the per-block table on stdout.
fn print_table(p: &process::Processed) -> anyhow::Result<()> {
    outln!(
        "{:<12} {:>5} {:<12} {:>11} {:>9} {:>7} {:>8} {:>9} {:>9}",
        "block",
        "row",
        "cultivar",
        "points",
        "red",
        "apples",
        "diam_mm",
        "mass_kg",
        "explained"
    );
    let (mut n, mut red, mut apples, mut mass) = (0u64, 0usize, 0usize, 0.0);
    for r in &p.results {
        let b = &p.blocks.blocks[r.index];
        outln!(
            "{:<12} {:>5} {:<12} {:>11} {:>9} {:>7} {:>8.1} {:>9.2} {:>8.1}%",
            b.id,
            b.row.as_deref().unwrap_or(""),
            b.cultivar.as_deref().unwrap_or(""),
            r.points_in_block,
            r.red_points,
            r.yields.apples,
            r.yields.mean_diameter_mm,
            r.yields.mass_kg,
            100.0 * r.explained_share
        );
        n += r.points_in_block;
        red += r.red_points;
        apples += r.yields.apples;
        mass += r.yields.mass_kg;
    }
    outln!(
        "{:<12} {:>5} {:<12} {:>11} {:>9} {:>7} {:>8} {:>9.2}",
        "total",
        "",
        "",
        n,
        red,
        apples,
        "",
        mass
    );
    Ok(())
}

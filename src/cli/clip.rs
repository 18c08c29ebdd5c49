//! `orchard clip`: per block, the points inside its polygon and the red (apple-coloured) ones.
//! Writes `DIR/blocks.csv` and one LAS/LAZ file of red points per block (original coordinates
//! to the input's resolution, colours and CRS kept).

use super::{progress, Common};
use anyhow::Context;
use orchard::blocks::BlockSet;
use orchard::clip::{block_areas, clip_cloud, clip_cloud_within, ClipOutput};
use orchard::io::write::{write_cloud, WriteOptions};
use rayon::prelude::*;

/// Arguments of `orchard clip`.
#[derive(Debug, clap::Args)]
#[command(mut_args(super::help_of("cloud", "The flight's dense cloud (LAS/LAZ/COPC/PLY)")))]
pub struct Args {
    /// The flight's cloud and polygons, and the output folder.
    #[command(flatten)]
    pub flight: super::FlightArgs,
    /// Format of the per-block red-point files (default: laz for LAZ input, else las).
    #[arg(long, value_parser = ["las", "laz"])]
    pub format: Option<String>,
    /// Remove ground and below-ground points first: `csf` (cloth simulation filter, config
    /// section `[ground]`) or `none`.
    #[arg(long, value_parser = ["none", "csf"], default_value = "none")]
    pub ground: String,
    /// Only these blocks (comma-separated ids): one file and one blocks.csv row for each.
    /// Clipping still uses every polygon, so a point in two overlapping polygons goes where a
    /// whole run puts it.
    #[arg(long, value_delimiter = ',', value_name = "IDS")]
    pub only_blocks: Vec<String>,
    /// Polygon attribute columns.
    #[command(flatten)]
    pub columns: super::BlockColumnArgs,
}

/// A block id made safe as a file name.
pub fn file_stem(id: &str) -> String {
    let s: String = id
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() || s.starts_with('.') {
        format!("block_{s}")
    } else {
        s
    }
}

/// One file stem per block id, all different even where ids sanitise to the same stem (`a/b`
/// and `a_b`) or differ only in case (case-insensitive file systems): a later block whose stem
/// is taken gets `_2`, `_3`, … appended. Deterministic in block order.
pub fn unique_file_stems<'a>(ids: impl IntoIterator<Item = &'a str>) -> Vec<String> {
    let mut taken = std::collections::HashSet::new();
    let mut out = Vec::new();
    for id in ids {
        let base = file_stem(id);
        let mut stem = base.clone();
        let mut k = 1;
        while !taken.insert(stem.to_lowercase()) {
            k += 1;
            stem = format!("{base}_{k}");
        }
        out.push(stem);
    }
    out
}

/// Prints the warnings a clip produced (overlaps, invalid points, empty blocks).
pub fn report_clip_warnings(blocks: &BlockSet, out: &ClipOutput) {
    if out.points_invalid > 0 {
        errln!(
            "warning: dropped {} point(s) with NaN or infinite coordinates",
            out.points_invalid
        );
    }
    if out.points_in_overlaps > 0 {
        errln!(
            "warning: {} point(s) fall in two or more overlapping block polygons; each was counted in the first block (file order) only",
            out.points_in_overlaps
        );
    }
    let empty: Vec<&str> = blocks
        .blocks
        .iter()
        .zip(&out.blocks)
        .filter(|(_, p)| p.points_in_block == 0)
        .map(|(b, _)| b.id.as_str())
        .collect();
    if !empty.is_empty() {
        errln!(
            "warning: {} block(s) contain no points: {}",
            empty.len(),
            empty.join(", ")
        );
    }
}

/// Runs `orchard clip`.
pub fn run(args: &Args, common: &Common) -> anyhow::Result<()> {
    let mut cfg = common.load_config()?;
    args.columns.apply(&mut cfg.blocks);
    let (all_blocks, warnings, _) =
        orchard::process::read_blocks_matching(&args.flight.cloud, &args.flight.blocks, &cfg)?;
    for w in &warnings {
        errln!("warning: {w}");
    }
    let selected = all_blocks.select(&super::clean_ids(&args.only_blocks))?;
    let blocks = all_blocks.subset(&selected);
    let ext = match args.format.as_deref() {
        Some(f) => f.to_string(),
        None => match args.flight.cloud.extension().and_then(|e| e.to_str()) {
            Some(e) if e.eq_ignore_ascii_case("laz") => "laz".into(),
            _ => "las".into(),
        },
    };
    let mut out_set = args.flight.begin_outputs(common.force, &[])?;
    let names = block_file_names(&blocks, &ext);
    let mut all: Vec<&str> = names.iter().map(String::as_str).collect();
    all.push("blocks.csv");
    out_set.check(&all)?;
    let out_dir = out_set.dir();

    let header = orchard::io::CloudReader::point_count(&args.flight.cloud)?;
    let bar = progress::bar(header, "clip", common.quiet);
    let on_points = |n| bar.set_position(n);
    let mut clipped = if args.only_blocks.is_empty() {
        clip_cloud(
            &args.flight.cloud,
            &all_blocks,
            &cfg.colour,
            None,
            &on_points,
        )?
    } else {
        // A COPC input: only the octree nodes over the selected blocks are read.
        let areas = block_areas(&blocks, 0.0);
        clip_cloud_within(
            &args.flight.cloud,
            &all_blocks,
            &cfg.colour,
            None,
            None,
            &areas,
            &on_points,
        )?
    };
    bar.finish_and_clear();
    clipped.keep_blocks(&selected);
    report_clip_warnings(&blocks, &clipped);

    let opts = WriteOptions {
        crs: clipped.cloud.crs.clone(),
        scale: clipped.cloud.scale.unwrap_or([0.001; 3]),
        offset: clipped.cloud.offset,
        ..Default::default()
    };
    // One file per block, written in parallel; the first error in block order is reported.
    let written: Vec<anyhow::Result<u64>> = clipped
        .blocks
        .par_iter()
        .enumerate()
        .map(|(k, b)| {
            let path = out_dir.path(&names[k]);
            write_cloud(&path, &b.red, &opts, common.force)
                .with_context(|| format!("writing the red points of block {}", blocks.blocks[k].id))
        })
        .collect();
    written.into_iter().collect::<anyhow::Result<Vec<u64>>>()?;
    write_blocks_csv(out_dir, &blocks, &clipped, &names)?;
    if let Some(w) = out_set.commit()? {
        errln!("warning: {w}");
    }
    if !common.quiet {
        print_summary(&clipped, blocks.blocks.len(), &args.flight.out);
    }
    Ok(())
}

/// The output file name of each block (`<safe id>.<ext>`): ids that give the same safe name get
/// a number, with one warning that lists them.
fn block_file_names(blocks: &BlockSet, ext: &str) -> Vec<String> {
    let stems = unique_file_stems(blocks.blocks.iter().map(|b| b.id.as_str()));
    let renamed: Vec<String> = blocks
        .blocks
        .iter()
        .zip(&stems)
        .filter(|(b, s)| file_stem(&b.id) != **s)
        .map(|(b, s)| format!("{} -> {s}.{ext}", b.id))
        .collect();
    if !renamed.is_empty() {
        errln!(
            "warning: {} block id(s) give the same file name as an earlier block once made safe for a file name; their files get a number (see the `file` column of blocks.csv): {}",
            renamed.len(),
            renamed.join(", ")
        );
    }
    stems.iter().map(|s| format!("{s}.{ext}")).collect()
}

/// Writes `blocks.csv`: one row per block with its area, point counts and file name.
fn write_blocks_csv(
    out_dir: &orchard::io::atomic::OutputDir,
    blocks: &BlockSet,
    clipped: &ClipOutput,
    names: &[String],
) -> anyhow::Result<()> {
    out_dir.write_with("blocks.csv", |w| {
        writeln!(
            w,
            "block_id,row,cultivar,area_m2,points_in_block,red_points,file"
        )?;
        let mut csv = csv::Writer::from_writer(w);
        for ((b, p), file) in blocks.blocks.iter().zip(&clipped.blocks).zip(names) {
            csv.write_record([
                b.id.clone(),
                b.row.clone().unwrap_or_default(),
                b.cultivar.clone().unwrap_or_default(),
                format!("{:.3}", p.area_m2),
                p.points_in_block.to_string(),
                p.red.len().to_string(),
                file.clone(),
            ])?;
        }
        csv.flush()
    })?;
    Ok(())
}

/// Prints the ground-filter counts and the read speed and totals of the run.
fn print_summary(clipped: &ClipOutput, n_blocks: usize, out: &std::path::Path) {
    if let Some(g) = &clipped.ground {
        errln!(
            "ground filter: removed {} ground and {} below-ground point(s); {} above ground",
            g.ground,
            g.below_ground,
            g.above_ground
        );
    }
    let red: usize = clipped.blocks.iter().map(|b| b.red.len()).sum();
    let inside: u64 = clipped.blocks.iter().map(|b| b.points_in_block).sum();
    errln!(
        "{} points read in {:.2} s ({:.1} M points/s); {} in {} blocks, {} red; outputs in {}",
        clipped.points_read,
        clipped.seconds_total,
        clipped.points_read as f64 / clipped.seconds_total.max(1e-9) / 1e6,
        inside,
        n_blocks,
        red,
        out.display()
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_file_names_are_unique_per_block() {
        let stems = unique_file_stems(["a/b", "a_b", "A_B", "a_b_2", "", "x"]);
        assert_eq!(stems, ["a_b", "a_b_2", "A_B_3", "a_b_2_2", "block_", "x"]);
    }
}

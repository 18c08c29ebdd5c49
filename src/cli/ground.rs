//! `orchard ground`: the cloth simulation ground filter on a LAS/LAZ/PLY cloud. Writes the
//! cloud with classification 2 for ground (7 for below ground), all other fields kept (from a
//! PLY input: x, y, z, colour and the class), and prints the counts. Flags override the config's `[ground]` section.

use super::Common;
use anyhow::Context;
use orchard::ground::{self, raster::RasterMode, CsfParams};
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `orchard ground`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Input cloud (LAS, LAZ or PLY).
    #[arg(long, value_name = "FILE")]
    pub cloud: PathBuf,
    /// Labelled output cloud (LAS, or LAZ by extension; from a PLY input also PLY, with a
    /// `classification` property). Without it only the counts are printed.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Counts, cloth statistics, parameters and timings as JSON.
    #[arg(long, value_name = "FILE")]
    pub stats: Option<PathBuf>,
    /// Cloth resolution, metres (ground.resolution_m).
    #[arg(long, value_name = "M")]
    pub resolution: Option<f64>,
    /// Rigidness 1 (steep), 2 (relief), 3 (flat) (ground.rigidness).
    #[arg(long, value_name = "N")]
    pub rigidness: Option<u8>,
    /// Class threshold, metres (ground.class_threshold_m).
    #[arg(long, value_name = "M")]
    pub class_threshold: Option<f64>,
    /// Depth under the cloth beyond which points are below ground, metres (ground.below_ground_m).
    #[arg(long, value_name = "M")]
    pub below_ground: Option<f64>,
    /// Iteration cap (ground.max_iterations).
    #[arg(long, value_name = "N")]
    pub iterations: Option<u32>,
    /// Turn the slope post-processing off (ground.slope_smooth = false).
    #[arg(long)]
    pub no_slope_smooth: bool,
    /// Terrain under each particle: nearest point (reference) or lowest point (ground.raster).
    #[arg(long, value_name = "MODE", value_parser = ["nearest", "lowest"])]
    pub raster: Option<String>,
    /// Metres per coordinate unit of the cloud, e.g. 0.3048 for feet (ground.unit_m).
    #[arg(long, value_name = "M")]
    pub unit_m: Option<f64>,
    /// Block polygons, for `--only-blocks`.
    #[arg(long, value_name = "FILE", requires = "only_blocks")]
    pub blocks: Option<PathBuf>,
    /// Only the points of these blocks (comma-separated ids, with `--blocks`) are counted and
    /// written; the cloth is still built over the whole cloud, so each keeps its whole-run class.
    #[arg(long, value_delimiter = ',', value_name = "IDS", requires = "blocks")]
    pub only_blocks: Vec<String>,
    /// Polygon attribute columns (with `--blocks`).
    #[command(flatten)]
    pub columns: super::BlockColumnArgs,
    /// Ground refinement, metres, 0 = off: in cells with something standing above the ground
    /// band, ground only up to this height above the cloth (ground.refine_threshold_m).
    #[arg(long, value_name = "M")]
    pub refine_threshold: Option<f64>,
}

impl Args {
    /// The effective parameters: config, then flags.
    pub fn params(&self, mut p: CsfParams) -> CsfParams {
        if let Some(v) = self.resolution {
            p.resolution_m = v;
        }
        if let Some(v) = self.rigidness {
            p.rigidness = v;
        }
        if let Some(v) = self.class_threshold {
            p.class_threshold_m = v;
            // keep the default "ground / below / above" partition when only the threshold moves
            if self.below_ground.is_none() && p.below_ground_m < v {
                p.below_ground_m = v;
            }
        }
        if let Some(v) = self.below_ground {
            p.below_ground_m = v;
        }
        if let Some(v) = self.iterations {
            p.max_iterations = v;
        }
        if self.no_slope_smooth {
            p.slope_smooth = false;
        }
        match self.raster.as_deref() {
            Some("lowest") => p.raster = RasterMode::Lowest,
            Some("nearest") => p.raster = RasterMode::Nearest,
            _ => {}
        }
        if let Some(v) = self.unit_m {
            p.unit_m = v;
        }
        if let Some(v) = self.refine_threshold {
            p.refine_threshold_m = v;
        }
        p
    }
}

#[derive(Serialize)]
struct Report<'a> {
    cloud: &'a std::path::Path,
    counts: ground::GroundCounts,
    cloth: &'a ground::ClothStats,
    params: &'a CsfParams,
    seconds_pass1_and_cloth: f64,
    seconds_pass2: f64,
    warnings: &'a [String],
}

/// Runs `orchard ground`.
pub fn run(args: &Args, common: &Common) -> anyhow::Result<()> {
    let mut cfg = common.load_config()?;
    args.columns.apply(&mut cfg.blocks);
    let params = args.params(cfg.ground.clone());
    params.check()?;
    // With --only-blocks: the polygons and the selection, checked before any work.
    let selection = block_selection(args, &cfg)?;
    // Both outputs are written into staging folders and renamed in only when both are
    // complete (see orchard::io::file_set): checked before any work.
    let targets: Vec<&std::path::Path> = args
        .out
        .iter()
        .chain(&args.stats)
        .map(PathBuf::as_path)
        .collect();
    let mut inputs = vec![args.cloud.as_path()];
    inputs.extend(args.blocks.as_deref());
    let set = orchard::io::file_set::FileSet::begin(&targets, common.force, &inputs)?;
    let staged_out = args.out.as_ref().map(|_| set.path(0).to_path_buf());

    let t0 = Instant::now();
    let model = ground::build_ground_model(
        &args.cloud,
        &params,
        &super::progress::Bars::new(common.quiet),
    )
    .with_context(|| format!("ground filter of {}", args.cloud.display()))?;
    let t1 = t0.elapsed().as_secs_f64();
    for w in &model.warnings {
        errln!("warning: {}: {w}", args.cloud.display());
    }
    let t2 = Instant::now();
    let counts = match (staged_out.as_deref(), &selection) {
        (out, Some((index, selected, areas))) => {
            let filter = ground::subset::BlockFilter {
                index,
                selected,
                areas,
            };
            ground::subset::label_blocks(&args.cloud, out, &model, &filter, true)?
        }
        (Some(out), None) => ground::write_labelled_las(
            &args.cloud,
            out,
            &model,
            true,
            &super::progress::Bars::new(common.quiet),
        )?,
        (None, None) => ground::label_las(
            &args.cloud,
            &model,
            &super::progress::Bars::new(common.quiet),
        )?,
    };
    let t3 = t2.elapsed().as_secs_f64();

    if args.stats.is_some() {
        let report = Report {
            cloud: &args.cloud,
            counts,
            cloth: &model.stats,
            params: &params,
            seconds_pass1_and_cloth: t1,
            seconds_pass2: t3,
            warnings: &model.warnings,
        };
        orchard::io::atomic::write_with(set.path(targets.len() - 1), true, |w| {
            serde_json::to_writer_pretty(&mut *w, &report)?;
            writeln!(w)
        })?;
    }
    set.commit()?;

    print_summary(&args.cloud, &counts, &model, &params, t1, t3)
}

/// The block polygons' index, a selected flag per polygon and the selected blocks' areas, when
/// `--blocks` is given (the selection is `--only-blocks`, or every block).
fn block_selection(
    args: &Args,
    cfg: &orchard::config::Config,
) -> anyhow::Result<Option<BlockSelection>> {
    Ok(match &args.blocks {
        Some(path) => {
            let (blocks, warnings) = orchard::io::polygons::read_blocks(path, &cfg.blocks)?;
            for w in &warnings {
                errln!("warning: {w}");
            }
            let chosen = blocks.select(&super::clean_ids(&args.only_blocks))?;
            let mut selected = vec![false; blocks.blocks.len()];
            for &k in &chosen {
                selected[k] = true;
            }
            let chosen_blocks = blocks.subset(&chosen);
            let areas = orchard::clip::block_areas(&chosen_blocks, 0.0);
            Some((
                orchard::block_index::BlockIndex::new(&blocks),
                selected,
                areas,
            ))
        }
        None => None,
    })
}

/// What `block_selection` returns: the polygon index, selected flags, selected areas.
type BlockSelection = (
    orchard::block_index::BlockIndex,
    Vec<bool>,
    Vec<orchard::io::copc::Area>,
);

/// Prints the class counts and the cloth's figures (size, iterations, pinned particles, times).
fn print_summary(
    cloud: &std::path::Path,
    counts: &ground::GroundCounts,
    model: &ground::GroundModel,
    params: &CsfParams,
    t1: f64,
    t3: f64,
) -> anyhow::Result<()> {
    let total = counts.total().max(1) as f64;
    let pct = |n: u64| 100.0 * n as f64 / total;
    outln!(
        "{}: {} points: ground {} ({:.1} %), below ground {} ({:.1} %), above ground {} ({:.1} %)",
        cloud.display(),
        counts.total(),
        counts.ground,
        pct(counts.ground),
        counts.below_ground,
        pct(counts.below_ground),
        counts.above_ground,
        pct(counts.above_ground),
    );
    outln!(
        "cloth {} x {} particles at {} m, {} iterations{}, {} pinned ({} by slope processing), \
         {} with the refined ground band; pass 1 + cloth {:.2} s, pass 2 {:.2} s",
        model.stats.width,
        model.stats.height,
        params.resolution_m,
        model.stats.iterations,
        if model.stats.converged {
            " (settled)"
        } else {
            ""
        },
        model.stats.pinned,
        model.stats.slope_pinned,
        model.stats.refined_particles,
        t1,
        t3
    );
    Ok(())
}

//! `orchard synth`: make a synthetic orchard with ground truth (see [`orchard::synth`]).

use super::Common;
use anyhow::Context;
use orchard::io::write::CloudFileKind;
use orchard::synth::{write_orchard, Preset, SynthParams};
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `orchard synth`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scene size: tiny (1 block), small (2 blocks), medium (1 row × 14 blocks), paper (4 × 14).
    #[arg(long, default_value = "small")]
    pub preset: String,
    /// Output folder (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Cloud format: laz, las or ply.
    #[arg(long, default_value = "laz")]
    pub format: String,
    /// Override the number of rows.
    #[arg(long)]
    pub rows: Option<usize>,
    /// Override the number of blocks per row.
    #[arg(long)]
    pub blocks_per_row: Option<usize>,
    /// Override the trees per block.
    #[arg(long)]
    pub trees_per_block: Option<usize>,
    /// Apple surface point density range over blocks, points/cm², e.g. `1,4`.
    #[arg(
        long,
        value_delimiter = ',',
        allow_negative_numbers = true,
        value_name = "LO,HI"
    )]
    pub apple_density: Option<Vec<f64>>,
    /// Position noise sd range over blocks, millimetres, e.g. `2,4`.
    #[arg(
        long,
        value_delimiter = ',',
        allow_negative_numbers = true,
        value_name = "LO,HI"
    )]
    pub noise_mm: Option<Vec<f64>>,
    /// Target yield range over blocks, kg, e.g. `30,170`.
    #[arg(
        long,
        value_delimiter = ',',
        allow_negative_numbers = true,
        value_name = "LO,HI"
    )]
    pub yield_kg: Option<Vec<f64>>,
    /// Leaf surface density as a multiple of the apple density.
    #[arg(long)]
    pub leaf_density_factor: Option<f64>,
    /// The harder flight: coarser, noisier, leafier, more outliers and fallen apples, immature
    /// colour, low sun, wind smear, reddish bark and low limbs (see `SynthParams::hard`); range
    /// flags still override its ranges.
    #[arg(long)]
    pub hard: bool,
    /// Ground density as a multiple of the apple density.
    #[arg(long)]
    pub ground_density_factor: Option<f64>,
    /// The paper's failed flight: superimpose a copy of part of the cloud shifted by this many
    /// metres (e.g. 0.04).
    #[arg(long, value_name = "METRES")]
    pub double_shift: Option<f64>,
    /// Share of the blocks that get the shifted copy (with --double-shift).
    #[arg(long, value_name = "FRACTION")]
    pub double_shift_fraction: Option<f64>,
    /// How alike blocks are in the share of their crop the camera sees: `even` (the default
    /// scene) or `varied` (per-block leafiness and fruit depth spread, seen share ≈ 30–85 %).
    #[arg(long, default_value = "even", value_name = "even|varied")]
    pub occlusion: String,
    /// Also write a side view of one block as PNG (DIR/preview.png).
    #[arg(long)]
    pub preview: bool,
    /// Which block the preview shows (0 = first, row-major).
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub preview_block: usize,
}

fn pair(v: &Option<Vec<f64>>, scale: f64, flag: &str) -> anyhow::Result<Option<[f64; 2]>> {
    match v {
        None => Ok(None),
        Some(v) if v.len() == 2 => Ok(Some([v[0] * scale, v[1] * scale])),
        Some(v) => anyhow::bail!("--{flag} takes two values LO,HI, got {}", v.len()),
    }
}

/// The synthesis parameters the flags describe (preset, then overrides, then the seed).
pub fn params(args: &Args, seed: u64) -> anyhow::Result<SynthParams> {
    let preset: Preset = args.preset.parse()?;
    let mut p = SynthParams::preset(preset);
    if args.hard {
        p = p.hard();
    }
    p.seed = seed;
    if let Some(n) = args.rows {
        p.rows = n;
    }
    if let Some(n) = args.blocks_per_row {
        p.blocks_per_row = n;
    }
    if let Some(n) = args.trees_per_block {
        p.trees_per_block = n;
    }
    if let Some(r) = pair(&args.apple_density, 1.0, "apple-density")? {
        p.apple_density_per_cm2 = r;
    }
    if let Some(r) = pair(&args.noise_mm, 0.001, "noise-mm")? {
        p.noise_sd_m = r;
    }
    if let Some(r) = pair(&args.yield_kg, 1.0, "yield-kg")? {
        p.block_yield_kg = r;
    }
    if let Some(f) = args.leaf_density_factor {
        p.leaf_density_factor = f;
    }
    if let Some(f) = args.ground_density_factor {
        p.ground_density_factor = f;
    }
    p.occlusion = match args.occlusion.to_ascii_lowercase().as_str() {
        "even" => None,
        "varied" => Some(orchard::synth::occlusion::OcclusionSpread::default()),
        other => anyhow::bail!("--occlusion takes `even` or `varied`, got `{other}`"),
    };
    p.double_shift_m = args.double_shift;
    if let Some(f) = args.double_shift_fraction {
        p.double_shift_fraction = f;
    }
    p.check()?;
    Ok(p)
}

/// Runs `orchard synth`.
pub fn run(args: &Args, common: &Common) -> anyhow::Result<()> {
    let cfg = common.load_config()?;
    let p = params(args, cfg.run.seed)?;
    let kind = match args.format.to_ascii_lowercase().as_str() {
        "laz" => CloudFileKind::Laz,
        "las" => CloudFileKind::Las,
        "ply" => CloudFileKind::Ply,
        other => anyhow::bail!("unknown --format `{other}`: use laz, las or ply"),
    };
    let tiles = (p.rows * p.blocks_per_row) as u64;
    if args.preview && args.preview_block as u64 >= tiles {
        anyhow::bail!(
            "--preview-block {} does not exist: the scene has {tiles} blocks",
            args.preview_block
        );
    }
    // Every file of the scene is written into a staging folder and swapped in at the end; the
    // preview is this run's output even when it is not asked for (no old one stays beside).
    let names = orchard::synth::output::output_names(kind);
    let mut checked: Vec<&str> = names.iter().map(String::as_str).collect();
    checked.push("preview.png");
    let set = super::begin_set(&args.out, common.force, &[], &checked)?;
    let bar = super::progress::bar(tiles, "blocks", common.quiet);
    let png = set.dir().path("preview.png");
    let t0 = Instant::now();
    let summary = write_orchard(
        &p,
        &set.dir().dir,
        kind,
        true,
        args.preview.then_some((png.as_path(), args.preview_block)),
        |n| bar.set_position(n as u64),
    )
    .with_context(|| format!("synthesising into {}", args.out.display()))?;
    super::commit_outputs(set, &mut Vec::new())?;
    bar.finish_and_clear();
    let secs = t0.elapsed().as_secs_f64();
    let m = &summary.meta;
    if !common.quiet {
        errln!(
            "{} blocks, {} points, {} apples in {:.1} s ({:.2} M points/s) → {}",
            m.blocks.len(),
            m.points,
            summary.apples,
            secs,
            m.points as f64 / secs.max(1e-9) / 1e6,
            args.out.display()
        );
        errln!(
            "{:<8} {:>10} {:>6} {:>7} {:>9} {:>8} {:>8} {:>6}",
            "block",
            "cultivar",
            "pts/cm2",
            "noise",
            "points",
            "apples",
            "vis25",
            "crab"
        );
        for b in &m.blocks {
            errln!(
                "{:<8} {:>10} {:>6.2} {:>5.1}mm {:>9} {:>8} {:>8} {:>6}",
                b.block_id,
                b.cultivar,
                b.traits.apple_density_per_cm2,
                b.traits.noise_sd_m * 1000.0,
                b.points,
                b.apples,
                b.apples_visible25,
                b.crabapples
            );
        }
        let counts: Vec<String> = m.counts.iter().map(|(k, v)| format!("{k} {v}")).collect();
        errln!("points per class: {}", counts.join(", "));
    }
    Ok(())
}

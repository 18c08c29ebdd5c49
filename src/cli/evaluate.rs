//! `orchard evaluate`: score detected apples against a synthetic orchard's truth
//! (see [`orchard::evaluate`] for the matching and the metrics).

use super::Common;
use anyhow::Context;
use orchard::evaluate::{evaluate, format_table, read_block_estimates, read_detected, Truth};
use std::path::PathBuf;

/// Arguments of `orchard evaluate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Folder of an orchard's truth (truth_apples.csv, harvest.csv, optional truth_distractors.csv),
    /// as `orchard synth` or another generator wrote it (mass_kg and tree_kind optional).
    #[arg(long, value_name = "DIR")]
    pub truth: PathBuf,
    /// Detected apples (apples.csv of `orchard process`).
    #[arg(long, value_name = "CSV")]
    pub apples: PathBuf,
    /// Block estimates (blocks.csv of `orchard process`: block_id, apples, mass_kg); without it,
    /// block estimates are built from apples.csv.
    #[arg(long, value_name = "CSV")]
    pub blocks: Option<PathBuf>,
    /// Print JSON instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// Runs `orchard evaluate`.
pub fn run(args: &Args, common: &Common) -> anyhow::Result<()> {
    let config = common.load_config()?;
    let truth = Truth::load_with(&args.truth, &config.yields).context("reading the truth")?;
    let detected = read_detected(&args.apples).context("reading the detections")?;
    let blocks = match &args.blocks {
        Some(p) => Some(read_block_estimates(p).context("reading the block estimates")?),
        None => None,
    };
    let e = evaluate(&truth, &detected, blocks.as_deref());
    for n in &e.notes {
        if !common.quiet {
            errln!("note: {n}");
        }
    }
    for w in &e.warnings {
        errln!("warning: {w}");
    }
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&e)?);
    } else {
        out!("{}", format_table(&e));
    }
    Ok(())
}

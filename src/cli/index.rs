//! `orchard index --cloud C --out C.copc.laz`: writes a COPC file (LAS 1.4, an octree of LAZ
//! chunks) from a LAS/LAZ cloud, so that `clip`, `process` and `ground` with `--only-blocks`
//! read only the nodes over the blocks asked for. Prints what was written.

use super::Common;
use orchard::io::copc_write::{write_copc, IndexOptions};
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `orchard index`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Input cloud (LAS or LAZ, any point format).
    #[arg(long, value_name = "FILE")]
    pub cloud: PathBuf,
    /// The COPC file to write (by convention `NAME.copc.laz`).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Most points an octree node holds before it is split.
    #[arg(long, value_name = "N", default_value_t = IndexOptions::default().max_node_points)]
    pub max_node_points: u64,
    /// Raw point records held in memory while writing nodes, MiB.
    #[arg(long, value_name = "MIB", default_value_t = IndexOptions::default().memory_bytes >> 20)]
    pub memory_mib: u64,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs `orchard index`.
pub fn run(args: &Args, common: &Common) -> anyhow::Result<()> {
    let t = Instant::now();
    let total = orchard::io::CloudReader::point_count(&args.cloud)?;
    let bar = super::progress::bar(total, "indexing", common.quiet);
    let opts = IndexOptions {
        max_node_points: args.max_node_points,
        memory_bytes: args.memory_mib.max(1) << 20,
    };
    let progress = |n: u64| bar.set_position(n);
    let summary = write_copc(&args.cloud, &args.out, &opts, common.force, &progress)?;
    bar.finish_and_clear();
    let seconds = t.elapsed().as_secs_f64();
    if args.json {
        let mut v = serde_json::to_value(&summary)?;
        v["seconds"] = serde_json::json!(seconds);
        v["out"] = serde_json::json!(args.out.display().to_string());
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        outln!(
            "{}: {} points (format {} -> {}), {} nodes, levels 0..{}, {} bytes, {:.1} s",
            args.out.display(),
            summary.points,
            summary.input_point_format,
            summary.point_format,
            summary.nodes,
            summary.max_level,
            summary.bytes,
            seconds
        );
    }
    Ok(())
}

//! Draws the picture "seen vs estimated per block" (PNG and SVG) from a `blocks.csv` of
//! `orchard process` and the harvest sheet of the same orchard:
//!
//! ```sh
//! cargo run --release -p orchard-uav --example seen_vs_total -- \
//!     OUT/blocks.csv HARVEST.csv docs/seen_vs_total "title"
//! ```
//!
//! writes `docs/seen_vs_total.png` and `docs/seen_vs_total.svg` (refusing to overwrite).

// An example sees every dependency of the crate and uses few of them.
#![allow(unused_crate_dependencies)]

use orchard_uav::unseen::figure::{read_block_masses, SeenVsTotal};
use std::path::{Path, PathBuf};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 3 {
        return Err("usage: seen_vs_total BLOCKS.csv HARVEST.csv OUT_STEM [TITLE]".into());
    }
    let blocks = read_block_masses(Path::new(&args[0]), Path::new(&args[1]))?;
    if blocks.is_empty() {
        return Err(format!("no block of {} is in {}", args[0], args[1]).into());
    }
    let fig = SeenVsTotal {
        blocks: &blocks,
        title: args
            .get(3)
            .cloned()
            .unwrap_or_else(|| "Seen and estimated mass per block".into()),
    };
    let stem = PathBuf::from(&args[2]);
    let svg = orchard_plot::svg(&fig)?;
    orchard_plot::write_png(&fig, &stem.with_extension("png"), false)?;
    let svg_path = stem.with_extension("svg");
    orchard_io::atomic::write_with(&svg_path, false, |w| w.write_all(svg.as_bytes()))?;
    println!(
        "wrote {} and {}",
        stem.with_extension("png").display(),
        svg_path.display()
    );
    Ok(())
}

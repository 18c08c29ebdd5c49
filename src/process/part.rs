//! `part.json`: what a `process --only-blocks` run writes next to its usual outputs so that
//! `orchard merge` can join it with the other parts of the same run.
//!
//! It holds everything of the part's [`Processed`] that the outputs are made from, at full
//! precision (serde_json writes the shortest string that reads back as the same `f64`, and reads
//! it back exactly): the per-block results with their apples, the read counts, the run's
//! warnings, and what must match between parts: tool version, effective config, seed, ground
//! filter, input fingerprints and the polygon file's block ids. Block geometry and the cloud's
//! header are not copied: `merge` reads them from the inputs again and checks their size and
//! end hashes.

use super::{block_warnings, BlockResult, ClipCounts, InputFile, Processed, Timings};
use crate::config::Config;
use orchard_core::{Error, Result};
use orchard_io::atomic::OutputDir;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// File name of the part record.
pub const PART_FILE: &str = "part.json";

/// Format tag of the part record (changes when its layout does).
pub const PART_FORMAT: &str = "orchard-part/1";

/// The part record of one `process --only-blocks` run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Part {
    /// [`PART_FORMAT`].
    pub format: String,
    /// Version of the orchard that wrote it.
    pub version: String,
    /// The effective configuration (seed included).
    pub config: Config,
    /// Run seed.
    pub seed: u64,
    /// Whether the ground filter ran.
    pub ground_filter: bool,
    /// The ground handling: `none`, `local`, `csf`.
    pub ground_mode: String,
    /// The run's inputs (cloud first, then the polygon file and its sidecars).
    pub inputs: Vec<InputFile>,
    /// Every block id of the polygon file, in file order.
    pub all_block_ids: Vec<String>,
    /// The blocks this part processed, in file order.
    pub block_ids: Vec<String>,
    /// Read counts (points in blocks and red points over this part's blocks only).
    pub counts: ClipCounts,
    /// Stage times of this part.
    pub timings: Timings,
    /// Warnings that concern the whole run (polygons, dropped points, overlaps), in order.
    pub run_warnings: Vec<String>,
    /// Per-block results, in file order.
    pub results: Vec<BlockResult>,
}

impl Part {
    /// The part record of a processed run.
    pub fn of(p: &Processed, cfg: &Config, inputs: &[InputFile]) -> Part {
        let per_block = block_warnings(&p.results).len();
        let run_warnings = p.warnings[..p.warnings.len().saturating_sub(per_block)].to_vec();
        Part {
            format: PART_FORMAT.into(),
            version: env!("CARGO_PKG_VERSION").into(),
            config: cfg.clone(),
            seed: p.seed,
            ground_filter: p.ground_filter,
            ground_mode: p.ground_mode.clone(),
            inputs: inputs.to_vec(),
            all_block_ids: p.all_block_ids.clone(),
            block_ids: p.results.iter().map(|r| r.block_id.clone()).collect(),
            counts: p.counts,
            timings: p.timings.clone(),
            run_warnings,
            results: p.results.clone(),
        }
    }

    /// Writes the record as `part.json` into `dir` (atomically).
    pub fn write(&self, dir: &OutputDir) -> Result<()> {
        dir.write_with(PART_FILE, |w| {
            serde_json::to_writer(&mut *w, self).map_err(std::io::Error::other)?;
            writeln!(w)
        })
    }

    /// Reads `dir/part.json`; a missing or unreadable record is an error naming the file.
    pub fn read(dir: &Path) -> Result<Part> {
        let path = dir.join(PART_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            if e.kind() == std::io::ErrorKind::NotFound {
                Error::bad_input(
                    &path,
                    "no part record: the folder is not the output of `orchard process --only-blocks`",
                )
            } else {
                Error::io(&path, e)
            }
        })?;
        let part: Part = serde_json::from_str(&text)
            .map_err(|e| Error::bad_input(&path, format!("not a part record: {e}")))?;
        if part.format != PART_FORMAT {
            return Err(Error::bad_input(
                &path,
                format!(
                    "part record format `{}`, this orchard reads `{PART_FORMAT}`",
                    part.format
                ),
            ));
        }
        Ok(part)
    }
}

//! `merge`: the part records of `process --only-blocks` runs ([`super::part`]) joined into the
//! [`Processed`] of one whole run, so the usual writer produces the same `blocks.csv` and
//! `apples.csv`, byte for byte, as one `process` over every block.
//!
//! This holds because a block's result depends only on its own points and its own seed (run
//! seed + block id, [`orchard_uav::detect::stable_seed`]), and every part clips with every polygon.
//! Before anything is joined, the parts must agree on the tool version (and be this one's), the
//! effective config, seed, ground filter, input fingerprints, the polygon file's block ids and
//! the whole-read counts; every block must be in exactly one part. The polygons and the cloud's
//! header are read again from the recorded paths, after checking their size and end hashes.

use super::part::Part;
use super::{block_warnings, describe_input, ChecksumMode, ClipCounts, Processed, Timings};
use crate::config::Config;
use orchard_core::{Error, Result};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What merging produced: the joined run and what its manifest needs.
#[derive(Debug, Clone)]
pub struct Merged {
    /// The joined run, as one `process` over every block would have made it (timings are sums
    /// over the parts).
    pub processed: Processed,
    /// The parts' common effective config.
    pub config: Config,
    /// The parts' common inputs.
    pub inputs: Vec<super::InputFile>,
    /// The part folders, in the order given.
    pub parts: Vec<PathBuf>,
}

fn refuse(part: &Path, what: String) -> Error {
    Error::Mismatch(format!("part {}: {what}", part.display()))
}

/// The top-level config sections in which two configs differ.
fn config_difference(a: &Config, b: &Config) -> Vec<String> {
    let (va, vb) = (
        serde_json::to_value(a).unwrap_or_default(),
        serde_json::to_value(b).unwrap_or_default(),
    );
    let mut keys: Vec<String> = Vec::new();
    if let (Some(ma), Some(mb)) = (va.as_object(), vb.as_object()) {
        for (k, x) in ma {
            if mb.get(k) != Some(x) {
                keys.push(k.clone());
            }
        }
    }
    if keys.is_empty() {
        keys.push("(config)".into());
    }
    keys
}

/// Checks `part` against the first part `first` (everything but the blocks).
fn check_same_run(first: &Part, first_dir: &Path, part: &Part, dir: &Path) -> Result<()> {
    let other = first_dir.display();
    if part.config != first.config {
        return Err(refuse(
            dir,
            format!(
                "made with another config than {other} (sections differ: {})",
                config_difference(&first.config, &part.config).join(", ")
            ),
        ));
    }
    if part.seed != first.seed
        || part.ground_filter != first.ground_filter
        || part.ground_mode != first.ground_mode
    {
        return Err(refuse(
            dir,
            format!(
                "seed {} / ground {} but {other} has seed {} / ground {}",
                part.seed, part.ground_mode, first.seed, first.ground_mode
            ),
        ));
    }
    let same_inputs = part.inputs.len() == first.inputs.len()
        && part
            .inputs
            .iter()
            .zip(&first.inputs)
            .all(|(a, b)| a.name == b.name && a.same_content(b));
    if !same_inputs {
        let names = |p: &Part| {
            p.inputs
                .iter()
                .map(|i| format!("{} ({})", i.path.display(), i.fingerprint))
                .collect::<Vec<_>>()
                .join(", ")
        };
        return Err(refuse(
            dir,
            format!(
                "made from other inputs than {other}: {} vs {}",
                names(part),
                names(first)
            ),
        ));
    }
    if part.all_block_ids != first.all_block_ids {
        return Err(refuse(
            dir,
            format!("its polygon file holds other blocks than that of {other}"),
        ));
    }
    let whole = |c: &ClipCounts| {
        (
            c.points_read,
            c.points_invalid,
            c.points_ground,
            c.points_outside,
            c.points_in_overlaps,
        )
    };
    if whole(&part.counts) != whole(&first.counts) {
        return Err(refuse(
            dir,
            format!(
                "read other points than {other} (read, invalid, ground, outside, overlaps: {:?} vs {:?})",
                whole(&part.counts),
                whole(&first.counts)
            ),
        ));
    }
    Ok(())
}

/// Checks that the file at `recorded.path` still has the recorded size and end hash.
fn check_unchanged(recorded: &super::InputFile) -> Result<()> {
    let now = describe_input(&recorded.path, ChecksumMode::Quick)?;
    if now.bytes != recorded.bytes || now.ends_blake3 != recorded.ends_blake3 {
        return Err(Error::Mismatch(format!(
            "{} changed since the parts were made ({} bytes now, {} then)",
            recorded.path.display(),
            now.bytes,
            recorded.bytes
        )));
    }
    Ok(())
}

fn sum_timings(parts: &[Part]) -> Timings {
    let mut t = Timings::default();
    for p in parts {
        let s = &p.timings;
        t.read_blocks += s.read_blocks;
        t.ground += s.ground;
        t.clip += s.clip;
        t.detect += s.detect;
        t.detect_block_sum += s.detect_block_sum;
        t.checksums += s.checksums;
        t.total += s.total - s.write;
    }
    t
}

/// Reads and checks the parts in `dirs` and joins them (see the module docs). Nothing is
/// written.
pub fn merge_parts(dirs: &[PathBuf]) -> Result<Merged> {
    if dirs.is_empty() {
        return Err(Error::param("parts", "no part folders given"));
    }
    let parts: Vec<Part> = dirs.iter().map(|d| Part::read(d)).collect::<Result<_>>()?;
    let version = env!("CARGO_PKG_VERSION");
    for (p, d) in parts.iter().zip(dirs) {
        if p.version != version {
            return Err(refuse(
                d,
                format!(
                    "written by orchard {}, this is orchard {version}",
                    p.version
                ),
            ));
        }
    }
    let first = &parts[0];
    for (p, d) in parts.iter().zip(dirs).skip(1) {
        check_same_run(first, &dirs[0], p, d)?;
    }
    // Every block in exactly one part.
    let mut owner: BTreeMap<&str, usize> = BTreeMap::new();
    let mut doubled = Vec::new();
    for (k, p) in parts.iter().enumerate() {
        for r in &p.results {
            if let Some(&j) = owner.get(r.block_id.as_str()) {
                doubled.push(format!(
                    "{} (in {} and {})",
                    r.block_id,
                    dirs[j].display(),
                    dirs[k].display()
                ));
            } else {
                owner.insert(&r.block_id, k);
            }
        }
    }
    if !doubled.is_empty() {
        return Err(Error::Mismatch(format!(
            "blocks in more than one part: {}",
            orchard_core::blocks::id_list(&doubled)
        )));
    }
    let missing: Vec<String> = first
        .all_block_ids
        .iter()
        .filter(|id| !owner.contains_key(id.as_str()))
        .cloned()
        .collect();
    if !missing.is_empty() {
        return Err(Error::Mismatch(format!(
            "{} block(s) are in no part: {}",
            missing.len(),
            orchard_core::blocks::id_list(&missing)
        )));
    }
    // The inputs again: polygons for the GeoJSON and map, the cloud's header for the manifest.
    for input in &first.inputs {
        check_unchanged(input)?;
    }
    let cloud_path = &first.inputs[0].path;
    let blocks_path = first
        .inputs
        .get(1)
        .map(|i| i.path.clone())
        .ok_or_else(|| refuse(&dirs[0], "the part record names no polygon file".into()))?;
    let (blocks, _, reprojection) =
        super::read_blocks_matching(cloud_path, &blocks_path, &first.config)?;
    let ids: Vec<String> = blocks.blocks.iter().map(|b| b.id.clone()).collect();
    if ids != first.all_block_ids {
        return Err(Error::Mismatch(format!(
            "the polygons {} now hold other block ids than when the parts were made",
            blocks_path.display()
        )));
    }
    let cloud = orchard_io::CloudReader::open(cloud_path)?.info().clone();
    let cloud_crs = cloud.crs.clone();

    let position: BTreeMap<&str, usize> = ids
        .iter()
        .enumerate()
        .map(|(i, id)| (id.as_str(), i))
        .collect();
    let mut results: Vec<super::BlockResult> = parts
        .iter()
        .flat_map(|p| p.results.iter().cloned())
        .collect();
    for r in &mut results {
        r.index = position[r.block_id.as_str()];
    }
    results.sort_by_key(|r| r.index);
    let mut counts = first.counts;
    counts.points_in_blocks = parts.iter().map(|p| p.counts.points_in_blocks).sum();
    counts.red_points = parts.iter().map(|p| p.counts.red_points).sum();
    counts.red_points_low = parts.iter().map(|p| p.counts.red_points_low).sum();
    let mut warnings = first.run_warnings.clone();
    warnings.extend(block_warnings(&results));
    let processed = Processed {
        cloud,
        blocks,
        results,
        counts,
        timings: sum_timings(&parts),
        warnings,
        seed: first.seed,
        ground_filter: first.ground_filter,
        ground_mode: first.ground_mode.clone(),
        all_block_ids: ids,
        units: orchard_core::crs::Units::of(cloud_crs.as_ref(), None),
        reprojection,
        spilled: Default::default(),
    };
    Ok(Merged {
        processed,
        config: first.config.clone(),
        inputs: first.inputs.clone(),
        parts: dirs.to_vec(),
    })
}

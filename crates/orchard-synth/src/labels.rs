//! Per-point truth labels and their side file `labels.bin`.
//!
//! Format: no header; one little-endian u32 per point, in the order of the points in the cloud
//! file (the cloud writers keep order). File size = 4 × point count.
//!
//! Values:
//! - 0 ground, 1 wood (trunk, leader), 2 leaf,
//! - 3 red marker plate (on the ground), 4 red tag (on a tree), 5 red leaf,
//! - 6 fallen apple (on the ground), 7 crabapple fruit (pollinator tree), 8 outlier,
//! - `APPLE_BASE + apple_id` (≥ 1000) a point of the apple with that id in `truth_apples.csv`.
//!
//! With `--double-shift`, the superimposed shifted copy carries the original label with bit 31
//! set ([`SHIFTED_BIT`]).
//!
//! Plates and fallen apples lie on the ground (within ≈ 10 cm), so a ground filter with the usual
//! 0.5 m threshold is right to call them ground: [`is_on_ground`] says which labels are.

use orchard_core::{Error, Result};
use std::path::Path;

/// Ground (grass, soil, reddish soil).
pub const GROUND: u32 = 0;
/// Trunks and the central leader.
pub const WOOD: u32 = 1;
/// Leaves.
pub const LEAF: u32 = 2;
/// Red marker plates lying on the ground.
pub const PLATE: u32 = 3;
/// Red tags hanging on trees.
pub const TAG: u32 = 4;
/// Red leaves in the canopy.
pub const RED_LEAF: u32 = 5;
/// Fallen apples on the ground (not part of the harvest).
pub const FALLEN_APPLE: u32 = 6;
/// Crabapple fruit of pollinator trees (not part of the harvest).
pub const CRABAPPLE: u32 = 7;
/// Outliers (points displaced off any surface).
pub const OUTLIER: u32 = 8;
/// Labels from this value up are apples: label = `APPLE_BASE + apple_id`.
pub const APPLE_BASE: u32 = 1000;
/// Set on points of the superimposed, shifted copy (`--double-shift`).
pub const SHIFTED_BIT: u32 = 1 << 31;

/// Names of the class labels 0–8, for meta.json and reports.
pub const CLASS_NAMES: [&str; 9] = [
    "ground",
    "wood",
    "leaf",
    "plate",
    "tag",
    "red_leaf",
    "fallen_apple",
    "crabapple",
    "outlier",
];

/// The apple id of a label, if it is an apple point (the shifted bit is ignored).
pub fn apple_id(label: u32) -> Option<u32> {
    let l = label & !SHIFTED_BIT;
    (l >= APPLE_BASE).then(|| l - APPLE_BASE)
}

/// True for labels of things lying on the ground surface (ground, plates, fallen apples).
pub fn is_on_ground(label: u32) -> bool {
    matches!(label & !SHIFTED_BIT, GROUND | PLATE | FALLEN_APPLE)
}

/// Encodes labels as the bytes of `labels.bin`.
pub fn to_bytes(labels: &[u32]) -> Vec<u8> {
    labels.iter().flat_map(|l| l.to_le_bytes()).collect()
}

/// Reads `labels.bin`.
pub fn read_labels(path: &Path) -> Result<Vec<u32>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    if bytes.len() % 4 != 0 {
        return Err(Error::bad_input(
            path,
            format!("{} bytes is not a whole number of u32 labels", bytes.len()),
        ));
    }
    Ok(bytes
        .chunks_exact(4)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect())
}

//! Tree blocks: the polygons users draw in QGIS, with their block id, row and cultivar.

use crate::io::crs::Crs;
use geo::MultiPolygon;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// One tree block: its polygon(s) and attributes.
#[derive(Debug, Clone, PartialEq)]
pub struct Block {
    /// Block id (from the configured column, or the feature index when it is missing).
    pub id: String,
    /// Row, when the polygons carry one.
    pub row: Option<String>,
    /// Cultivar name, when the polygons carry one.
    pub cultivar: Option<String>,
    /// Geometry in the polygons' CRS; holes respected. World coordinates (metres for UTM).
    pub geometry: MultiPolygon<f64>,
    /// Every attribute of the feature as text, for outputs that carry them along.
    pub attributes: BTreeMap<String, String>,
}

/// All blocks of one polygon file.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BlockSet {
    /// The file they came from (empty for blocks built in memory, e.g. by `synth`).
    pub path: PathBuf,
    /// The blocks, in file order.
    pub blocks: Vec<Block>,
    /// CRS the file states, if any.
    pub crs: Option<Crs>,
}

impl BlockSet {
    /// Indices (file order) of the blocks named in `only`; every block when `only` is empty.
    /// An id not in the set is an error naming the polygon file and the ids it holds.
    pub fn select(&self, only: &[String]) -> crate::Result<Vec<usize>> {
        if only.is_empty() {
            return Ok((0..self.blocks.len()).collect());
        }
        let ids: Vec<String> = self.blocks.iter().map(|b| b.id.clone()).collect();
        let unknown: Vec<String> = only.iter().filter(|o| !ids.contains(o)).cloned().collect();
        if !unknown.is_empty() {
            return Err(crate::Error::param(
                "only-blocks",
                format!(
                    "block(s) {} are not in the polygons {} (they hold {})",
                    crate::calibrate::input::id_list(&unknown),
                    self.path.display(),
                    crate::calibrate::input::id_list(&ids)
                ),
            ));
        }
        Ok((0..ids.len()).filter(|&i| only.contains(&ids[i])).collect())
    }

    /// The blocks at `indices`, in that order, with the same file and CRS.
    pub fn subset(&self, indices: &[usize]) -> BlockSet {
        BlockSet {
            path: self.path.clone(),
            blocks: indices.iter().map(|&i| self.blocks[i].clone()).collect(),
            crs: self.crs.clone(),
        }
    }
}

//! Tree blocks: the polygons users draw in QGIS, with their block id, row and cultivar.

use crate::crs::Crs;
use geo::MultiPolygon;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Which polygon attribute columns hold the block id, row and cultivar.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BlockColumns {
    /// Column with the block id; when missing, the feature index is used (with a warning).
    pub block_id: String,
    /// Column with the row number or name.
    pub row: String,
    /// Column with the cultivar name (matched against `yields.densities`).
    pub cultivar: String,
    /// The GeoPackage layer (table) to read; empty: the only polygon layer (a file with several
    /// is refused with their names), `*`: every polygon layer.
    #[serde(skip_serializing_if = "String::is_empty")]
    pub layer: String,
    /// The polygons' CRS when the file states none or a wrong one: `EPSG:n` or a PROJ string
    /// (`+proj=…`); empty: as the file states it.
    #[serde(skip_serializing_if = "String::is_empty")]
    pub crs: String,
}

impl Default for BlockColumns {
    fn default() -> Self {
        BlockColumns {
            block_id: "block_id".into(),
            row: "row".into(),
            cultivar: "cultivar".into(),
            layer: String::new(),
            crs: String::new(),
        }
    }
}

/// A list of ids for a message: the first 20, then "and N more".
pub fn id_list(ids: &[String]) -> String {
    const MAX: usize = 20;
    let mut s = ids.iter().take(MAX).cloned().collect::<Vec<_>>().join(", ");
    if ids.len() > MAX {
        s.push_str(&format!(" and {} more", ids.len() - MAX));
    }
    s
}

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

impl Block {
    /// A block with an id and polygon(s) only (no row, cultivar or other attributes).
    pub fn new(id: impl Into<String>, geometry: MultiPolygon<f64>) -> Self {
        Block {
            id: id.into(),
            row: None,
            cultivar: None,
            geometry,
            attributes: BTreeMap::new(),
        }
    }
}

impl BlockSet {
    /// Blocks built in memory (no file, no CRS).
    pub fn from_blocks(blocks: Vec<Block>) -> Self {
        BlockSet {
            blocks,
            ..Default::default()
        }
    }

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
                    id_list(&unknown),
                    self.path.display(),
                    id_list(&ids)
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

/// Rings longer than this are not checked by [`ring_crossing`] (the test is quadratic).
pub const MAX_CHECKED_RING: usize = 4000;

/// A point where a ring of `geometry` crosses itself (a bow-tie), if any: two non-adjacent
/// edges of one ring that properly cross (touching at a vertex does not count). Such a polygon
/// has a meaningless area (its lobes cancel). Rings over [`MAX_CHECKED_RING`] vertices are
/// skipped.
pub fn ring_crossing(geometry: &MultiPolygon<f64>) -> Option<(f64, f64)> {
    geometry
        .0
        .iter()
        .flat_map(|p| std::iter::once(p.exterior()).chain(p.interiors()))
        .find_map(|ring| {
            let c: Vec<[f64; 2]> = ring.coords().map(|c| [c.x, c.y]).collect();
            let n = c.len().saturating_sub(1); // closed: last == first
            if !(4..=MAX_CHECKED_RING).contains(&n) {
                return None;
            }
            for i in 0..n {
                for j in i + 2..n {
                    if i == 0 && j == n - 1 {
                        continue; // adjacent through the closing vertex
                    }
                    if let Some(p) = proper_crossing(c[i], c[i + 1], c[j], c[j + 1]) {
                        return Some(p);
                    }
                }
            }
            None
        })
}

/// The point where segments a–b and c–d cross in their interiors, if they do.
fn proper_crossing(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> Option<(f64, f64)> {
    let orient = |p: [f64; 2], q: [f64; 2], r: [f64; 2]| {
        (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])
    };
    let (d1, d2) = (orient(a, b, c), orient(a, b, d));
    let (d3, d4) = (orient(c, d, a), orient(c, d, b));
    if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
        let t = d3 / (d3 - d4);
        Some((a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])))
    } else {
        None
    }
}

#[cfg(test)]
mod validity_tests {
    use super::*;
    use geo::{LineString, Polygon};

    fn poly(pts: &[(f64, f64)]) -> MultiPolygon<f64> {
        MultiPolygon(vec![Polygon::new(LineString::from(pts.to_vec()), vec![])])
    }

    #[test]
    fn bow_tie_polygons_are_found_and_simple_ones_pass() {
        let bow = poly(&[(0.0, 0.0), (2.0, 2.0), (2.0, 0.0), (0.0, 2.0), (0.0, 0.0)]);
        let at = ring_crossing(&bow).expect("a bow-tie crosses itself");
        assert!((at.0 - 1.0).abs() < 1e-12 && (at.1 - 1.0).abs() < 1e-12);
        let square = poly(&[(0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (0.0, 2.0), (0.0, 0.0)]);
        assert_eq!(ring_crossing(&square), None);
        // an L shape whose edges only meet at vertices
        let l = poly(&[
            (0.0, 0.0),
            (2.0, 0.0),
            (2.0, 1.0),
            (1.0, 1.0),
            (1.0, 2.0),
            (0.0, 2.0),
            (0.0, 0.0),
        ]);
        assert_eq!(ring_crossing(&l), None);
    }
}

//! Which block polygon a point lies in, in O(1) per point whatever the number of blocks.
//!
//! A uniform grid over the blocks' extent lists, per cell, the blocks whose bounding box meets
//! it, so each point is tested against one or two polygons: cost ≈ O(N) for N points, whatever
//! the number of blocks. Point-in-polygon is the crossing-number test with half-open edges:
//! a point exactly on an edge shared by two adjacent blocks belongs to exactly one of them (the
//! block on its right/upper side, the usual convention of rasterisers), never to both or neither;
//! holes use the same rule. A point inside two overlapping polygons goes to the first block in
//! file order and is flagged as an overlap.

use crate::blocks::BlockSet;
use crate::cloud::Bounds;
use geo::{BoundingRect, MultiPolygon};

/// Rings of one block flattened for fast point-in-polygon tests.
#[derive(Debug, Clone)]
struct BlockShape {
    /// Every ring (outer and holes) as a closed vertex list; even-odd crossing counts holes.
    /// Parts of a MultiPolygon are tested separately: inside any part means inside.
    parts: Vec<Vec<Vec<[f64; 2]>>>,
    bbox: [f64; 4],
}

impl BlockShape {
    fn new(mp: &MultiPolygon<f64>) -> Self {
        let parts =
            mp.0.iter()
                .map(|p| {
                    std::iter::once(p.exterior())
                        .chain(p.interiors())
                        .map(|r| r.0.iter().map(|c| [c.x, c.y]).collect())
                        .collect()
                })
                .collect();
        let bbox = match mp.bounding_rect() {
            Some(r) => [r.min().x, r.min().y, r.max().x, r.max().y],
            None => [
                f64::INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NEG_INFINITY,
            ],
        };
        BlockShape { parts, bbox }
    }

    /// True when some ring edge touches the closed rectangle [x0, x1] × [y0, y1].
    fn edge_touches(&self, x0: f64, y0: f64, x1: f64, y1: f64) -> bool {
        if self.bbox[2] < x0 || self.bbox[0] > x1 || self.bbox[3] < y0 || self.bbox[1] > y1 {
            return false;
        }
        self.parts.iter().flatten().any(|ring| {
            let n = ring.len();
            (0..n).any(|i| segment_touches_rect(ring[i], ring[(i + 1) % n], x0, y0, x1, y1))
        })
    }

    fn contains(&self, x: f64, y: f64) -> bool {
        if x < self.bbox[0] || x > self.bbox[2] || y < self.bbox[1] || y > self.bbox[3] {
            return false;
        }
        self.parts.iter().any(|rings| {
            let mut inside = false;
            for ring in rings {
                let n = ring.len();
                if n < 3 {
                    continue;
                }
                let mut j = n - 1;
                for i in 0..n {
                    let (a, b) = (ring[i], ring[j]);
                    // half-open in y: an edge counts for y in [min, max)
                    if (a[1] > y) != (b[1] > y) {
                        let t = (y - a[1]) / (b[1] - a[1]);
                        let xc = a[0] + t * (b[0] - a[0]);
                        if x < xc {
                            inside = !inside;
                        }
                    }
                    j = i;
                }
            }
            inside
        })
    }
}

/// Liang–Barsky: does the segment a–b meet the closed rectangle?
fn segment_touches_rect(a: [f64; 2], b: [f64; 2], x0: f64, y0: f64, x1: f64, y1: f64) -> bool {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a[0] - x0),
        (dx, x1 - a[0]),
        (-dy, a[1] - y0),
        (dy, y1 - a[1]),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return false;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}

/// What a grid cell knows about the blocks.
#[derive(Debug, Clone, Copy)]
enum Cell {
    /// No block reaches the cell.
    Empty,
    /// The whole closed cell lies inside this block and outside every other: no test needed.
    Inside(u32),
    /// Test the candidates `start..start + len` of the flat candidate list.
    Test(u32, u32),
}

/// Blocks with a grid index for finding the few polygons a point may fall in.
pub struct BlockIndex {
    shapes: Vec<BlockShape>,
    origin: [f64; 2],
    /// 1 / cell size, so locating a point multiplies instead of divides.
    inv_cell: f64,
    dims: [usize; 2],
    cells: Vec<Cell>,
    candidates: Vec<u32>,
    /// Union of the blocks' bounding boxes.
    pub extent: Bounds,
}

impl BlockIndex {
    /// The number of blocks indexed (the length of the per-block tallies the caller keeps).
    pub fn block_count(&self) -> usize {
        self.shapes.len()
    }

    /// Builds the index over a block set.
    pub fn new(blocks: &BlockSet) -> Self {
        let shapes: Vec<BlockShape> = blocks
            .blocks
            .iter()
            .map(|b| BlockShape::new(&b.geometry))
            .collect();
        let mut extent = Bounds::empty();
        for s in &shapes {
            if s.bbox[0] <= s.bbox[2] {
                extent.grow([s.bbox[0], s.bbox[1], 0.0]);
                extent.grow([s.bbox[2], s.bbox[3], 0.0]);
            }
        }
        let (w, h) = if extent.is_empty() {
            (1.0, 1.0)
        } else {
            (
                (extent.max[0] - extent.min[0]).max(1e-9),
                (extent.max[1] - extent.min[1]).max(1e-9),
            )
        };
        // Cells of about 1/16 of a typical block's short side, so most cells lie wholly inside one
        // block and need no polygon test; at most 1024 × 1024 cells.
        let mut short: Vec<f64> = shapes
            .iter()
            .filter(|s| s.bbox[0] <= s.bbox[2])
            .map(|s| (s.bbox[2] - s.bbox[0]).min(s.bbox[3] - s.bbox[1]))
            .filter(|d| *d > 0.0)
            .collect();
        short.sort_by(f64::total_cmp);
        let typical = short.get(short.len() / 2).copied().unwrap_or(w.max(h));
        let cell = (typical / 16.0).max(w.max(h) / 1024.0);
        let dims = [
            ((w / cell).ceil() as usize).clamp(1, 1024),
            ((h / cell).ceil() as usize).clamp(1, 1024),
        ];
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); dims[0] * dims[1]];
        let origin = [extent.min[0], extent.min[1]];
        for (k, s) in shapes.iter().enumerate() {
            if s.bbox[0] > s.bbox[2] {
                continue;
            }
            let c0 = Self::cell_of(origin, 1.0 / cell, dims, s.bbox[0], s.bbox[1]);
            let c1 = Self::cell_of(origin, 1.0 / cell, dims, s.bbox[2], s.bbox[3]);
            for cy in c0[1]..=c1[1] {
                for cx in c0[0]..=c1[0] {
                    lists[cy * dims[0] + cx].push(k as u32);
                }
            }
        }
        let mut cells = Vec::with_capacity(lists.len());
        let mut candidates = Vec::new();
        for (i, list) in lists.iter().enumerate() {
            if list.is_empty() {
                cells.push(Cell::Empty);
                continue;
            }
            let (cx, cy) = ((i % dims[0]) as f64, (i / dims[0]) as f64);
            let (x0, y0) = (origin[0] + cx * cell, origin[1] + cy * cell);
            let (x1, y1) = (x0 + cell, y0 + cell);
            let (mx, my) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
            // A block whose edges miss the closed cell is either around all of it or none of it.
            let mut inside = Vec::new();
            let mut touched = false;
            for &k in list {
                let sh = &shapes[k as usize];
                if sh.edge_touches(x0, y0, x1, y1) {
                    touched = true;
                    break;
                }
                if sh.contains(mx, my) {
                    inside.push(k);
                }
            }
            if !touched && inside.is_empty() {
                cells.push(Cell::Empty);
            } else if !touched && inside.len() == 1 {
                cells.push(Cell::Inside(inside[0]));
            } else {
                cells.push(Cell::Test(candidates.len() as u32, list.len() as u32));
                candidates.extend_from_slice(list);
            }
        }
        BlockIndex {
            shapes,
            origin,
            inv_cell: 1.0 / cell,
            dims,
            cells,
            candidates,
            extent,
        }
    }

    #[inline(always)]
    fn cell_of(origin: [f64; 2], inv_cell: f64, dims: [usize; 2], x: f64, y: f64) -> [usize; 2] {
        // `as usize` truncates toward zero and saturates at 0 for negatives: floor for x ≥ origin
        let cx = (((x - origin[0]) * inv_cell) as usize).min(dims[0] - 1);
        let cy = (((y - origin[1]) * inv_cell) as usize).min(dims[1] - 1);
        [cx, cy]
    }

    /// The blocks containing (x, y): the first in file order, and whether another also does.
    #[inline]
    pub fn locate(&self, x: f64, y: f64) -> Option<(usize, bool)> {
        if self.extent.is_empty()
            || x < self.extent.min[0]
            || x > self.extent.max[0]
            || y < self.extent.min[1]
            || y > self.extent.max[1]
        {
            return None;
        }
        let c = Self::cell_of(self.origin, self.inv_cell, self.dims, x, y);
        let (start, len) = match self.cells[c[1] * self.dims[0] + c[0]] {
            Cell::Empty => return None,
            Cell::Inside(k) => return Some((k as usize, false)),
            Cell::Test(start, len) => (start as usize, len as usize),
        };
        let mut found = None;
        for &k in &self.candidates[start..start + len] {
            if self.shapes[k as usize].contains(x, y) {
                match found {
                    None => found = Some((k as usize, false)),
                    Some((first, _)) => return Some((first, true)),
                }
            }
        }
        found
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::blocks::Block;
    use geo::{polygon, MultiPolygon};

    #[test]
    fn shared_edge_points_belong_to_exactly_one_block_and_holes_are_outside() {
        let left = polygon![(x: 0.0, y: 0.0), (x: 1.0, y: 0.0), (x: 1.0, y: 1.0), (x: 0.0, y: 1.0)];
        let right =
            polygon![(x: 1.0, y: 0.0), (x: 2.0, y: 0.0), (x: 2.0, y: 1.0), (x: 1.0, y: 1.0)];
        let with_hole = polygon!(
            exterior: [(x: 0.0, y: 2.0), (x: 2.0, y: 2.0), (x: 2.0, y: 4.0), (x: 0.0, y: 4.0)],
            interiors: [[(x: 0.5, y: 2.5), (x: 1.5, y: 2.5), (x: 1.5, y: 3.5), (x: 0.5, y: 3.5)]],
        );
        let multi = MultiPolygon(vec![
            polygon![(x: 5.0, y: 0.0), (x: 6.0, y: 0.0), (x: 6.0, y: 1.0), (x: 5.0, y: 1.0)],
            polygon![(x: 7.0, y: 0.0), (x: 8.0, y: 0.0), (x: 8.0, y: 1.0), (x: 7.0, y: 1.0)],
        ]);
        let bs = BlockSet::from_blocks(vec![
            Block::new("L", MultiPolygon(vec![left])),
            Block::new("R", MultiPolygon(vec![right])),
            Block::new("H", MultiPolygon(vec![with_hole])),
            Block::new("M", multi),
        ]);
        let idx = BlockIndex::new(&bs);
        assert_eq!(idx.locate(0.5, 0.5), Some((0, false)));
        assert_eq!(idx.locate(1.5, 0.5), Some((1, false)));
        // exactly on the shared edge x = 1: one block, never both
        for y in [0.0, 0.25, 0.5, 0.999] {
            let hits: Vec<usize> = [0usize, 1]
                .iter()
                .copied()
                .filter(|&k| idx.shapes[k].contains(1.0, y))
                .collect();
            assert_eq!(hits.len(), 1, "y = {y}: {hits:?}");
        }
        assert_eq!(idx.locate(1.0, 0.5), Some((1, false)));
        // hole
        assert_eq!(idx.locate(1.0, 3.0), None);
        assert_eq!(idx.locate(0.25, 3.0), Some((2, false)));
        // multipolygon parts and the gap between them
        assert_eq!(idx.locate(5.5, 0.5), Some((3, false)));
        assert_eq!(idx.locate(7.5, 0.5), Some((3, false)));
        assert_eq!(idx.locate(6.5, 0.5), None);
        assert_eq!(idx.locate(-1.0, 0.5), None);
    }

    #[test]
    fn overlapping_blocks_go_to_the_first_and_are_flagged() {
        let a = polygon![(x: 0.0, y: 0.0), (x: 2.0, y: 0.0), (x: 2.0, y: 2.0), (x: 0.0, y: 2.0)];
        let b = polygon![(x: 1.0, y: 1.0), (x: 3.0, y: 1.0), (x: 3.0, y: 3.0), (x: 1.0, y: 3.0)];
        let bs = BlockSet::from_blocks(vec![
            Block::new("A", MultiPolygon(vec![a])),
            Block::new("B", MultiPolygon(vec![b])),
        ]);
        let idx = BlockIndex::new(&bs);
        assert_eq!(idx.locate(1.5, 1.5), Some((0, true)));
        assert_eq!(idx.locate(2.5, 2.5), Some((1, false)));
    }

    #[test]
    fn grid_index_agrees_with_testing_every_block() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut blocks = Vec::new();
        for r in 0..4 {
            for c in 0..14 {
                let (x0, y0) = (c as f64 * 6.0, r as f64 * 5.0);
                let p = polygon![(x: x0, y: y0), (x: x0 + 6.0, y: y0 + 0.5), (x: x0 + 5.5, y: y0 + 2.0), (x: x0 + 0.2, y: y0 + 1.8)];
                blocks.push(Block::new(format!("R{r}B{c}"), MultiPolygon(vec![p])));
            }
        }
        // a block with a hole, overlapping others, to exercise mixed cells
        blocks.push(Block::new(
            "H",
            MultiPolygon(vec![polygon!(
                exterior: [(x: 10.0, y: 3.0), (x: 30.0, y: 3.0), (x: 30.0, y: 12.0), (x: 10.0, y: 12.0)],
                interiors: [[(x: 12.0, y: 4.0), (x: 28.0, y: 4.0), (x: 28.0, y: 11.0), (x: 12.0, y: 11.0)]],
            )]),
        ));
        let bs = BlockSet::from_blocks(blocks);
        let idx = BlockIndex::new(&bs);
        assert!(idx.cells.iter().any(|c| matches!(c, Cell::Inside(_))));
        for _ in 0..200_000 {
            let (x, y) = (rng.gen_range(-5.0..90.0), rng.gen_range(-2.0..22.0));
            let brute = (0..idx.shapes.len()).find(|&k| idx.shapes[k].contains(x, y));
            assert_eq!(idx.locate(x, y).map(|v| v.0), brute, "({x}, {y})");
        }
    }
}

//! Free space (our addition, [`RegisterParams::free_space_margin_m`]): output-map cells that
//! other keyframes' beams passed through held something that moved.
//!
//! A person walking along the row at about the robot's pace stays in view of several
//! keyframes, so the two-view filter ([`RegisterParams::min_keyframes`]) keeps the trail it
//! leaves in the map: a band of cells a few decimetres in front of the crowns. The tree
//! finder then joins the trail to the crowns behind it, and the pieces fail as trees. Every
//! keyframe keeps its beams (angle and range in its own frame, sorted by angle); a map cell is
//! *passed* by a keyframe when every beam of that keyframe across the cell (and the nearest beam
//! on each side, no more than [`MAX_BEAM_GAP_RAD`] apart beyond the cell's width) returned from
//! at least the margin beyond it. A cell passed by at least two keyframes and by more keyframes
//! than hit it is dropped. A static surface is hit by most keyframes that see it; a crown's
//! porous edge is passed by a few of them, and hit by more; a trail is hit by two or three and
//! passed by every keyframe that saw the crown behind it before and after.

use super::{Cell, CellMap, Pose2, VoxelMap};

/// Keyframes farther than this from a cell are not asked about it, metres.
const REACH_M: f64 = 8.0;
/// Side of the tiles keyframes are filed under by position, metres.
const TILE_M: f64 = 2.0;
/// Largest angle between the beams bracketing a cell beyond the cell's own width, radians
/// (1°): a wider gap (beams without a return, a partial field of view) leaves the cell unknown.
pub const MAX_BEAM_GAP_RAD: f64 = 0.0175;

/// One keyframe's beams.
struct KeyBeams {
    /// The keyframe's pose, inverted (map → sensor frame).
    to_sensor: Pose2,
    /// Beam angle (radians, sensor frame) and range (metres), sorted by angle.
    beams: Vec<(f32, f32)>,
}

/// The keyframes' beams, filed by position.
pub(crate) struct FreeSpace {
    margin_m: f64,
    keys: Vec<KeyBeams>,
    tiles: CellMap<Vec<u32>>,
}

impl FreeSpace {
    /// No keyframe yet; a cell counts as passed when beams returned from `margin_m` beyond it.
    pub(crate) fn new(margin_m: f64) -> Self {
        FreeSpace {
            margin_m,
            keys: Vec::new(),
            tiles: CellMap::default(),
        }
    }

    /// Adds a keyframe at `pose` with its returns `pts` (its own frame, metres).
    pub(crate) fn add(&mut self, pose: Pose2, pts: &[[f64; 2]]) {
        let mut beams: Vec<(f32, f32)> = pts
            .iter()
            .map(|p| (p[1].atan2(p[0]) as f32, p[0].hypot(p[1]) as f32))
            .collect();
        beams.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        let tile = tile_of([pose.x, pose.y]);
        self.tiles
            .entry(tile)
            .or_default()
            .push(self.keys.len() as u32);
        self.keys.push(KeyBeams {
            to_sensor: pose.inverse(),
            beams,
        });
    }

    /// How many keyframes passed through the cell of side `cell_m` centred at `c`.
    fn passes(&self, c: [f64; 2], cell_m: f64) -> u32 {
        let t = tile_of(c);
        let reach = (REACH_M / TILE_M).ceil() as i64;
        let mut n = 0;
        for tx in t.0 - reach..=t.0 + reach {
            for ty in t.1 - reach..=t.1 + reach {
                let Some(ks) = self.tiles.get(&(tx, ty)) else {
                    continue;
                };
                for &k in ks {
                    n += u32::from(self.keys[k as usize].passes(c, cell_m, self.margin_m));
                }
            }
        }
        n
    }

    /// The cells of `map` (seen by at least `min_views` keyframes) that no moving thing left:
    /// points and hits as [`VoxelMap::points_seen`] gives them, and how many cells were dropped.
    pub(crate) fn static_points(
        &self,
        map: &VoxelMap,
        min_views: u32,
    ) -> (Vec<[f64; 2]>, Vec<u32>, usize) {
        let mut v: Vec<(&Cell, &super::CellSum)> =
            map.cells.iter().filter(|(_, c)| c.3 >= min_views).collect();
        v.sort_unstable_by_key(|(k, _)| **k);
        let (mut pts, mut hits) = (Vec::with_capacity(v.len()), Vec::with_capacity(v.len()));
        let mut dropped = 0;
        for (_, c) in v {
            let p = [c.0 / c.2 as f64, c.1 / c.2 as f64];
            let passed = self.passes(p, map.cell);
            if passed >= 2 && passed > c.3 {
                dropped += 1;
                continue;
            }
            pts.push(p);
            hits.push(c.2);
        }
        (pts, hits, dropped)
    }
}

impl KeyBeams {
    /// True when this keyframe's beams passed the cell of side `cell_m` at `c` (map frame) by
    /// at least `margin_m`.
    fn passes(&self, c: [f64; 2], cell_m: f64, margin_m: f64) -> bool {
        let q = self.to_sensor.apply(c);
        let rho = q[0].hypot(q[1]);
        if !(rho > cell_m && rho <= REACH_M) {
            return false;
        }
        let theta = q[1].atan2(q[0]);
        let half = 0.5 * cell_m / rho;
        let b = &self.beams;
        let lo = b.partition_point(|x| (x.0 as f64) < theta - half);
        let hi = b.partition_point(|x| (x.0 as f64) <= theta + half);
        if lo == 0 || hi >= b.len() {
            return false;
        }
        if (b[hi].0 - b[lo - 1].0) as f64 > 2.0 * half + MAX_BEAM_GAP_RAD {
            return false;
        }
        let beyond = (rho + margin_m) as f32;
        b[lo - 1..=hi].iter().all(|x| x.1 > beyond)
    }
}

/// The tile holding `p`.
fn tile_of(p: [f64; 2]) -> Cell {
    (
        (p[0] / TILE_M).floor() as i64,
        (p[1] / TILE_M).floor() as i64,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A full turn of beams from the origin, each returning at `range(angle)`.
    fn ring(range: impl Fn(f64) -> f64) -> Vec<[f64; 2]> {
        (0..2000)
            .map(|i| {
                let a = -std::f64::consts::PI + (i as f64 + 0.5) * std::f64::consts::TAU / 2000.0;
                let r = range(a);
                [r * a.cos(), r * a.sin()]
            })
            .collect()
    }

    #[test]
    fn a_cell_in_front_of_a_wall_is_passed_and_a_cell_on_it_is_not() {
        let mut fs = FreeSpace::new(0.2);
        // A wall 3 m ahead along +x: beams within ±45° return from it.
        let wall = |a: f64| {
            if a.abs() < 0.78 {
                3.0 / a.cos()
            } else {
                0.0
            }
        };
        let pts: Vec<[f64; 2]> = ring(wall)
            .into_iter()
            .filter(|p| p[0] != 0.0 || p[1] != 0.0)
            .collect();
        fs.add(Pose2::identity(), &pts);
        assert_eq!(fs.passes([2.0, 0.3], 0.05), 1);
        assert_eq!(fs.passes([3.0, 0.3], 0.05), 0);
        // Beyond the wall: unknown, not passed.
        assert_eq!(fs.passes([4.0, 0.3], 0.05), 0);
        // Where no beam returned (behind the sensor): unknown.
        assert_eq!(fs.passes([-2.0, 0.0], 0.05), 0);
    }

    #[test]
    fn a_trail_seen_by_two_keyframes_and_passed_by_more_is_dropped() {
        let wall = |a: f64| {
            if a.abs() < 1.2 {
                3.0 / a.cos()
            } else {
                0.0
            }
        };
        let mut fs = FreeSpace::new(0.2);
        let mut map = VoxelMap::new(0.05);
        for k in 0..6 {
            let pose = Pose2::new(0.0, -1.0 + 0.4 * k as f64, 0.0);
            let pts: Vec<[f64; 2]> = ring(wall)
                .into_iter()
                .filter(|p| p[0] != 0.0 || p[1] != 0.0)
                .collect();
            fs.add(pose, &pts);
            // The wall (static) in every keyframe; a person at (2, 0.5) in two of them.
            let mut seen: Vec<[f64; 2]> = pts.iter().map(|p| pose.apply(*p)).collect();
            if k == 2 || k == 3 {
                seen.push([2.02, 0.52]);
            }
            map.add(seen);
        }
        let (pts, _, dropped) = fs.static_points(&map, 2);
        assert_eq!(dropped, 1);
        assert!(pts.iter().all(|p| p[0] > 2.9));
        assert!(!pts.is_empty());
    }
}

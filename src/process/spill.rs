//! The spill store of `process`: held points moved to temporary files during the read, when
//! they would exceed the memory budget (`[process] memory_budget_mb`, [`ProcessParams`]).
//!
//! Until the read ends, `process` holds for every block its red and near-red points (with
//! their colour when the saturation test runs) and its canopy sample for the unseen-crop model
//! (see [`orchard_uav::clip::BlockPoints`]). A file need not be ordered by block, so no block
//! can be detected before the read has ended; at 10⁹ points that is several GB. The store is
//! the [`Spill`] of the clip: after each round of the read (about 1 M points) it adds up the
//! bytes the blocks hold, and when they exceed the budget it moves the largest blocks' points,
//! largest first, until at most half the budget is held, appending each block's points as one
//! segment to the file of its group of [`GROUP_BLOCKS`] consecutive blocks.
//!
//! After the read, [`SpillStore::load`] gives back one block at a time: its segments in the
//! order they were written (file order, as the read met them), then the points still in memory
//! (those came later), so the block gets exactly the points, in exactly the order, of a run that
//! held everything; the canopy sample is rebuilt with
//! [`orchard_uav::unseen::CanopySample::restore`], which gives the same sample whatever was
//! taken out when. Detection loads each block when a worker starts it and frees it when done,
//! so after the read memory holds one block per thread; a group's file is deleted once all of
//! its blocks have been loaded. Outputs are byte for byte those of a run without spilling, for
//! any budget and any thread count.
//!
//! The files live in a temporary folder ([`SpillStore::create`] in the folder it is given:
//! `process` gives the staging folder of its output set, beside `--out`). The folder is removed
//! when the store is dropped: on success, on error and on a panic; a run killed outright leaves
//! it inside its staging folder, which the next run into the same `--out` removes with it. A
//! write that fails (a full disk) is an error naming the file.
//!
//! File format (private to one run, native to nothing else): per segment, little-endian, the
//! red points' x, y, z (`f64` each), their colours (`[u16; 3]`), the near-red points' x, y, z
//! and colours, then the canopy sample's points (`[f64; 3]`); the counts are kept in memory.

use orchard_core::cloud::PointChunk;
use orchard_core::{Error, Result};
use orchard_uav::clip::{BlockPoints, Spill};
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Blocks per spill file (consecutive blocks of the block set).
pub const GROUP_BLOCKS: usize = 64;

/// The `[process]` section: resources of a `process` run. They never change a result, so the
/// section is not written into manifests or `orchard config`'s print (parts of a plan made
/// with different budgets merge).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ProcessParams {
    /// Most megabytes (10⁶ bytes) of blocks' points held in memory during the read; beyond
    /// it they are spilled to temporary files beside `--out` (0: never spill). The run's peak
    /// memory is about this plus the read's own buffers (≈ 100–200 MB).
    pub memory_budget_mb: u64,
}

impl Default for ProcessParams {
    fn default() -> Self {
        ProcessParams {
            memory_budget_mb: 640,
        }
    }
}

impl ProcessParams {
    /// The budget in bytes (`None`: never spill).
    pub fn budget_bytes(&self) -> Option<usize> {
        (self.memory_budget_mb > 0)
            .then(|| (self.memory_budget_mb as usize).saturating_mul(1_000_000))
    }
}

/// Bytes a block's held points take (their allocations).
pub fn held_bytes(b: &BlockPoints) -> usize {
    chunk_bytes(&b.red) + chunk_bytes(&b.near) + b.canopy.held_bytes()
}

/// Bytes of a chunk's allocations.
fn chunk_bytes(c: &PointChunk) -> usize {
    (c.x.capacity() + c.y.capacity() + c.z.capacity()) * 8 + c.rgb.capacity() * 6
}

/// One block's points written at `offset` of its group's file.
#[derive(Debug, Clone, Copy)]
struct Segment {
    offset: u64,
    red: usize,
    red_rgb: usize,
    near: usize,
    near_rgb: usize,
    canopy: usize,
}

impl Segment {
    /// Its length in the file.
    fn bytes(&self) -> u64 {
        ((self.red + self.near + self.canopy) * 24 + (self.red_rgb + self.near_rgb) * 6) as u64
    }
}

/// One group's temporary file.
#[derive(Debug)]
struct GroupFile {
    path: PathBuf,
    file: Option<File>,
    len: u64,
    /// Blocks of the group not yet loaded.
    left: usize,
}

#[derive(Debug)]
struct Inner {
    groups: Vec<GroupFile>,
    /// Per block, its segments in the order they were written.
    segments: Vec<Vec<Segment>>,
    /// Bytes written in all.
    written: u64,
    /// Times the budget was exceeded.
    spills: u64,
}

/// The spill store of one run (see the module docs).
#[derive(Debug)]
pub struct SpillStore {
    dir: tempfile::TempDir,
    budget: usize,
    inner: Mutex<Inner>,
}

/// What a store did, for the run's log.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SpillSummary {
    /// Times the held points exceeded the budget.
    pub spills: u64,
    /// Bytes written to the temporary files.
    pub bytes: u64,
    /// Files written.
    pub files: usize,
}

impl SpillStore {
    /// A store for `blocks` blocks with a budget of `budget` bytes, its folder created in
    /// `parent`.
    pub fn create(parent: &Path, blocks: usize, budget: usize) -> Result<Self> {
        let dir = tempfile::Builder::new()
            .prefix(".orchard-spill-")
            .tempdir_in(parent)
            .map_err(|e| Error::io(parent, e))?;
        let groups = (0..blocks.div_ceil(GROUP_BLOCKS))
            .map(|g| GroupFile {
                path: dir.path().join(format!("group-{g:05}.bin")),
                file: None,
                len: 0,
                left: GROUP_BLOCKS.min(blocks - g * GROUP_BLOCKS),
            })
            .collect();
        Ok(SpillStore {
            dir,
            budget,
            inner: Mutex::new(Inner {
                groups,
                segments: vec![Vec::new(); blocks],
                written: 0,
                spills: 0,
            }),
        })
    }

    /// The folder holding the files.
    pub fn path(&self) -> &Path {
        self.dir.path()
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// What the store did so far.
    pub fn summary(&self) -> SpillSummary {
        let inner = self.lock();
        SpillSummary {
            spills: inner.spills,
            bytes: inner.written,
            files: inner.groups.iter().filter(|g| g.len > 0).count(),
        }
    }

    /// Red points block `k` holds in all (spilled and in memory), for the detection order.
    pub fn red_points(&self, k: usize, in_memory: &BlockPoints) -> usize {
        let inner = self.lock();
        inner.segments[k].iter().map(|s| s.red).sum::<usize>() + in_memory.red.len()
    }

    /// Block `k`'s points: its spilled segments, then `rest` (what stayed in memory). Deletes
    /// the group's file once every block of the group was loaded.
    pub fn load(&self, k: usize, rest: BlockPoints) -> Result<BlockPoints> {
        let mut inner = self.lock();
        let g = k / GROUP_BLOCKS;
        let segments = std::mem::take(&mut inner.segments[k]);
        let mut out = BlockPoints {
            red: PointChunk::default(),
            near: PointChunk::default(),
            ..rest
        };
        if !segments.is_empty() {
            let group = &mut inner.groups[g];
            let path = group.path.clone();
            let file = group
                .file
                .as_mut()
                .ok_or_else(|| Error::Numeric(format!("{}: spill file missing", path.display())))?;
            let total = |f: fn(&Segment) -> usize| segments.iter().map(f).sum::<usize>();
            let mut red = with_capacity(
                total(|s| s.red) + rest.red.len(),
                total(|s| s.red_rgb) + rest.red.rgb.len(),
            );
            let mut near = with_capacity(
                total(|s| s.near) + rest.near.len(),
                total(|s| s.near_rgb) + rest.near.rgb.len(),
            );
            let mut canopy = Vec::new();
            let mut buf = Vec::new();
            for s in &segments {
                let n = s.bytes() as usize;
                buf.resize(n, 0);
                file.seek(SeekFrom::Start(s.offset))
                    .and_then(|_| file.read_exact(&mut buf))
                    .map_err(|e| spill_error(&path, "reading back", e))?;
                let mut r = Decoder { bytes: &buf, at: 0 };
                r.chunk(&mut red, s.red, s.red_rgb);
                r.chunk(&mut near, s.near, s.near_rgb);
                canopy.clear();
                canopy.extend((0..s.canopy).map(|_| [r.f64(), r.f64(), r.f64()]));
                out.canopy.restore(&canopy);
            }
            append(&mut red, &rest.red);
            append(&mut near, &rest.near);
            out.red = red;
            out.near = near;
        } else {
            out.red = rest.red;
            out.near = rest.near;
        }
        let group = &mut inner.groups[g];
        group.left = group.left.saturating_sub(1);
        if group.left == 0 && group.file.take().is_some() {
            let _ = std::fs::remove_file(&group.path);
        }
        Ok(out)
    }

    /// Moves block `k`'s held points to its group's file.
    fn spill_block(inner: &mut Inner, k: usize, b: &mut BlockPoints) -> Result<()> {
        let canopy = b.canopy.take_held();
        let red = std::mem::take(&mut b.red);
        let near = std::mem::take(&mut b.near);
        let seg = Segment {
            offset: 0,
            red: red.len(),
            red_rgb: red.rgb.len(),
            near: near.len(),
            near_rgb: near.rgb.len(),
            canopy: canopy.len(),
        };
        let mut bytes = Vec::with_capacity(seg.bytes() as usize);
        encode(&mut bytes, &red);
        encode(&mut bytes, &near);
        for p in &canopy {
            for v in p {
                bytes.extend_from_slice(&v.to_le_bytes());
            }
        }
        drop((red, near, canopy));
        let group = &mut inner.groups[k / GROUP_BLOCKS];
        let file = match group.file.take() {
            Some(f) => f,
            None => std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create_new(true)
                .open(&group.path)
                .map_err(|e| spill_error(&group.path, "creating", e))?,
        };
        let file = group.file.insert(file);
        file.seek(SeekFrom::Start(group.len))
            .and_then(|_| file.write_all(&bytes))
            .map_err(|e| spill_error(&group.path, "writing", e))?;
        inner.segments[k].push(Segment {
            offset: group.len,
            ..seg
        });
        group.len += bytes.len() as u64;
        inner.written += bytes.len() as u64;
        Ok(())
    }
}

impl Spill for SpillStore {
    fn after_round(&self, blocks: &mut [BlockPoints]) -> Result<()> {
        let held: Vec<usize> = blocks.iter().map(held_bytes).collect();
        let mut total: usize = held.iter().sum();
        if total <= self.budget {
            return Ok(());
        }
        let mut inner = self.lock();
        inner.spills += 1;
        let mut order: Vec<usize> = (0..blocks.len()).collect();
        order.sort_by_key(|&k| (std::cmp::Reverse(held[k]), k));
        for k in order {
            if total <= self.budget / 2 || held[k] == 0 {
                break;
            }
            Self::spill_block(&mut inner, k, &mut blocks[k])?;
            total -= held[k];
        }
        Ok(())
    }
}

/// An error of the spill file `path`, with the advice a full disk needs.
fn spill_error(path: &Path, doing: &str, e: std::io::Error) -> Error {
    let hint = if e.kind() == std::io::ErrorKind::StorageFull {
        " (the disk is full)"
    } else {
        ""
    };
    Error::io(
        path,
        std::io::Error::new(
            e.kind(),
            format!(
                "{doing} the temporary spill file of the blocks' points: {e}{hint}; free space beside --out, or raise [process] memory_budget_mb (0: never spill) to hold more in memory"
            ),
        ),
    )
}

fn with_capacity(points: usize, colours: usize) -> PointChunk {
    PointChunk {
        x: Vec::with_capacity(points),
        y: Vec::with_capacity(points),
        z: Vec::with_capacity(points),
        rgb: Vec::with_capacity(colours),
    }
}

fn append(to: &mut PointChunk, from: &PointChunk) {
    to.x.extend_from_slice(&from.x);
    to.y.extend_from_slice(&from.y);
    to.z.extend_from_slice(&from.z);
    to.rgb.extend_from_slice(&from.rgb);
}

fn encode(bytes: &mut Vec<u8>, c: &PointChunk) {
    for v in [&c.x, &c.y, &c.z] {
        for x in v.iter() {
            bytes.extend_from_slice(&x.to_le_bytes());
        }
    }
    for rgb in &c.rgb {
        for v in rgb {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
}

/// Reads back what [`encode`] wrote.
struct Decoder<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Decoder<'_> {
    fn f64(&mut self) -> f64 {
        let v = f64::from_le_bytes(
            self.bytes[self.at..self.at + 8]
                .try_into()
                .unwrap_or_default(),
        );
        self.at += 8;
        v
    }

    fn u16(&mut self) -> u16 {
        let v = u16::from_le_bytes([self.bytes[self.at], self.bytes[self.at + 1]]);
        self.at += 2;
        v
    }

    fn chunk(&mut self, to: &mut PointChunk, points: usize, colours: usize) {
        let start = to.x.len();
        to.x.extend((0..points).map(|_| self.f64()));
        to.y.extend((0..points).map(|_| self.f64()));
        to.z.extend((0..points).map(|_| self.f64()));
        debug_assert_eq!(to.x.len() - start, points);
        to.rgb
            .extend((0..colours).map(|_| [self.u16(), self.u16(), self.u16()]));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use orchard_uav::unseen::CanopySample;

    /// A little of every kind of held point for block `k` in round `round`.
    fn feed(b: &mut BlockPoints, k: usize, round: usize) {
        for i in 0..(50 + 13 * k % 40) {
            let t = (round * 1000 + i) as f64 * 0.001 + k as f64;
            b.red.push(
                t,
                t.sin(),
                t.cos(),
                Some([i as u16, k as u16, round as u16]),
            );
            if i % 3 == 0 {
                b.near.push(t, -t, 0.5 * t, Some([1, 2, 3]));
            }
            b.canopy.offer(t, t * 0.5, t.sin());
            b.canopy.offer(t * 0.25, t, 1.0 - t);
        }
        b.points_in_block += 1;
    }

    fn empty_blocks(n: usize) -> Vec<BlockPoints> {
        (0..n)
            .map(|_| BlockPoints {
                canopy: CanopySample::with_cap(300),
                ..Default::default()
            })
            .collect()
    }

    #[test]
    fn loaded_blocks_equal_the_blocks_held_in_memory_and_the_files_go() {
        let n = GROUP_BLOCKS + 6; // two groups
        let tmp = tempfile::tempdir().unwrap();
        let store = SpillStore::create(tmp.path(), n, 40_000).unwrap();
        let (mut held, mut spilled) = (empty_blocks(n), empty_blocks(n));
        for round in 0..12 {
            for k in 0..n {
                feed(&mut held[k], k, round);
                feed(&mut spilled[k], k, round);
            }
            store.after_round(&mut spilled).unwrap();
            let now: usize = spilled.iter().map(held_bytes).sum();
            assert!(now <= 40_000, "round {round}: {now} bytes held");
        }
        let summary = store.summary();
        assert!(summary.spills >= 5 && summary.files == 2, "{summary:?}");
        let dir = store.path().to_path_buf();
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 2);
        for k in 0..n {
            let red = store.red_points(k, &spilled[k]);
            assert_eq!(red, held[k].red.len());
            let b = store.load(k, std::mem::take(&mut spilled[k])).unwrap();
            let h = &held[k];
            assert_eq!(
                (&b.red.x, &b.red.y, &b.red.z),
                (&h.red.x, &h.red.y, &h.red.z)
            );
            assert_eq!(b.red.rgb, h.red.rgb);
            assert_eq!(
                (&b.near.x, &b.near.z, &b.near.rgb),
                (&h.near.x, &h.near.z, &h.near.rgb)
            );
            assert_eq!(b.canopy, h.canopy, "block {k}");
            assert_eq!(b.points_in_block, h.points_in_block);
            if k == GROUP_BLOCKS - 1 {
                // the first group is loaded: its file is gone
                assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
            }
        }
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
        drop(store);
        assert!(!dir.exists(), "the store's folder is removed with it");
    }

    #[test]
    fn a_spill_file_that_cannot_be_written_is_an_error_naming_it() {
        let tmp = tempfile::tempdir().unwrap();
        let store = SpillStore::create(tmp.path(), 1, 100).unwrap();
        // a folder where the group's file goes
        let blocker = store.path().join("group-00000.bin");
        std::fs::create_dir(&blocker).unwrap();
        let mut blocks = empty_blocks(1);
        feed(&mut blocks[0], 0, 0);
        let e = store.after_round(&mut blocks).unwrap_err().to_string();
        assert!(e.contains(&blocker.display().to_string()), "{e}");
        assert!(e.contains("memory_budget_mb"), "{e}");
        // a full disk says so
        let full = spill_error(&blocker, "writing", std::io::ErrorKind::StorageFull.into());
        assert!(full.to_string().contains("the disk is full"), "{full}");
    }

    #[test]
    fn a_budget_of_zero_never_spills() {
        let p = ProcessParams {
            memory_budget_mb: 0,
        };
        assert_eq!(p.budget_bytes(), None);
        assert_eq!(ProcessParams::default().budget_bytes(), Some(640_000_000));
    }
}

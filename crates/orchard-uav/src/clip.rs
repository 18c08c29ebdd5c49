//! Assigning points to tree-block polygons and keeping the red (apple-coloured) points of each.
//!
//! Each point is located in its block by [`orchard_core::block_index::BlockIndex`] (a grid over the
//! blocks' extent, then crossing-number point-in-polygon); a point inside two overlapping
//! polygons goes to the first block in file order and is counted as an overlap (reported as a
//! warning).

use crate::colour::RedFilter;
use crate::ground::local::LowRaster;
use crate::ground::{GroundCounts, GroundModel, PointClass};
use crate::unseen::CanopySample;
use geo::Area;
use orchard_core::block_index::BlockIndex;
use orchard_core::blocks::BlockSet;
use orchard_core::cloud::{Bounds, CloudInfo, ColourDepth, PointChunk};
use orchard_core::{Error, Result};
use orchard_io::reader::{CloudReader, CloudRecords, DEFAULT_CHUNK};
use orchard_io::records::{prefetch, PointRecords, PREFETCH_AHEAD};
use rayon::prelude::*;
use std::path::Path;
use std::time::Instant;

/// The points of one block that the later stages need.
#[derive(Debug, Clone, Default)]
pub struct BlockPoints {
    /// Points inside the block polygon (after ground removal, when asked).
    pub points_in_block: u64,
    /// Area of the block polygon, m² (square units of the CRS).
    pub area_m2: f64,
    /// The red points, world coordinates and raw colour.
    pub red: PointChunk,
    /// The near-red points (fruit-coloured but not red; [`crate::detect::Grow`]), world
    /// coordinates and (as for the red points) raw colour; empty unless the clip was asked for them ([`ClipStages::near_red`]).
    pub near: PointChunk,
    /// Bounds of all points in the block.
    pub bounds: Bounds,
    /// A bounded sample of all the block's points, for the canopy structure of the unseen-crop
    /// model ([`crate::unseen`]; at most the cap the clip was given, see [`ClipStages`]).
    pub canopy: CanopySample,
}

/// Somewhere to move the blocks' held points to during the read (a spill to disk when they
/// would exceed a memory budget). [`Spill::after_round`] is called on the reading thread after
/// each round of the read (about 1 M points) has been merged into the blocks, in file order.
pub trait Spill: Sync + std::fmt::Debug {
    /// May move held points out of `blocks` (one entry per block of the block set, in its
    /// order). What stays must be the points that came after the moved ones, so that the moved
    /// points followed by those left give each block the points of a read without spilling, in
    /// the same order (see [`crate::unseen::CanopySample::take_held`] for the canopy samples).
    fn after_round(&self, blocks: &mut [BlockPoints]) -> Result<()>;
}

/// What clipping a cloud produced.
#[derive(Debug, Clone)]
pub struct ClipOutput {
    /// The cloud's header information (colour depth included).
    pub cloud: CloudInfo,
    /// One entry per block, in the order of the block set.
    pub blocks: Vec<BlockPoints>,
    /// Points read from the file.
    pub points_read: u64,
    /// Points dropped for NaN or infinite coordinates.
    pub points_invalid: u64,
    /// Ground / below-ground / above-ground counts when a ground model was applied (ground and
    /// below-ground points are removed before clipping).
    pub ground: Option<GroundCounts>,
    /// Points outside every block.
    pub points_outside: u64,
    /// Points inside two or more overlapping blocks (each counted in the first only).
    pub points_in_overlaps: u64,
    /// Bounds of all valid points read.
    pub cloud_bounds: Bounds,
    /// The lowest point of each cell over the blocks and a margin (when the local-ground test
    /// of [`crate::ground::local`] was asked for).
    pub low: Option<LowRaster>,
    /// Wall time reading and decoding, seconds (overlaps with clipping when pipelined).
    pub seconds_total: f64,
}

impl ClipOutput {
    /// Keeps only the blocks at `selected` (indices into [`ClipOutput::blocks`], in that
    /// order), for runs limited to some blocks: every polygon was clipped, so each kept block
    /// holds exactly the points a run over all blocks gives it.
    pub fn keep_blocks(&mut self, selected: &[usize]) {
        let mut all = std::mem::take(&mut self.blocks);
        self.blocks = selected
            .iter()
            .map(|&i| std::mem::take(&mut all[i]))
            .collect();
    }
}

/// Checks, before reading points, that the cloud and the polygons can belong together.
pub fn check_compatible(cloud: &CloudInfo, blocks: &BlockSet, index: &BlockIndex) -> Result<()> {
    if let (Some(a), Some(b)) = (&cloud.crs, &blocks.crs) {
        if a.same_as(b) == Some(false) {
            return Err(Error::Mismatch(format!(
                "CRS mismatch: the cloud {} is in {} but the polygons {} are in {}; reproject the polygons (e.g. in QGIS) to the cloud's CRS",
                cloud.path.display(),
                a.label(),
                blocks.path.display(),
                b.label()
            )));
        }
    }
    // No refusal on the header's bounds alone: they can be wrong while every point lies
    // inside the blocks. `clip_cloud` refuses after the read, on the points' own bounds.
    let _ = index;
    Ok(())
}

fn no_overlap(cloud: &CloudInfo, blocks: &BlockSet, cb: &Bounds, pb: &Bounds) -> Error {
    let hint = if pb.min[0].abs() <= 180.0 && pb.max[1].abs() <= 90.0 && cb.max[0].abs() > 1000.0 {
        " The polygons look like longitude/latitude degrees (EPSG:4326) while the cloud is projected: reproject the polygons to the cloud's CRS."
    } else {
        ""
    };
    Error::Mismatch(format!(
        "the polygons {} do not overlap the cloud {} at all: cloud x {:.2}..{:.2}, y {:.2}..{:.2}; polygons x {:.2}..{:.2}, y {:.2}..{:.2}.{hint}",
        blocks.path.display(),
        cloud.path.display(),
        cb.min[0], cb.max[0], cb.min[1], cb.max[1],
        pb.min[0], pb.max[0], pb.min[1], pb.max[1],
    ))
}

/// Per-worker partial result for one slice of a chunk.
#[derive(Default)]
struct Partial {
    in_block: Vec<u64>,
    red: Vec<PointChunk>,
    near: Vec<PointChunk>,
    canopy: Vec<CanopySample>,
    bounds: Vec<Bounds>,
    invalid: u64,
    ground: GroundCounts,
    outside: u64,
    overlaps: u64,
    cloud_bounds: Bounds,
    low: Option<LowRaster>,
}

/// What every point is tested against.
#[derive(Clone, Copy)]
struct ClipContext<'a> {
    index: &'a BlockIndex,
    colour: &'a RedFilter,
    depth: ColourDepth,
    ground: Option<&'a GroundModel>,
    /// An empty low raster over the blocks when the local-ground test was asked for.
    low: Option<&'a LowRaster>,
    /// Keep the red points' raw colour ([`ClipStages::red_colour`]).
    red_colour: bool,
    /// Keep the near-red points of this band ([`ClipStages::near_red`]).
    near_red: Option<&'a crate::detect::Grow>,
    /// Per block: keep its red points and canopy sample (`None`: every block's).
    kept: Option<&'a [bool]>,
    /// Where held points may go after each round ([`ClipStages::spill`]).
    spill: Option<&'a dyn Spill>,
}

impl Partial {
    /// An empty partial whose canopy samples start from `samples` (the run's samples so far,
    /// one per block): a point those would refuse is not kept here either.
    fn new(samples: &[CanopySample]) -> Self {
        let blocks = samples.len();
        Partial {
            in_block: vec![0; blocks],
            red: vec![PointChunk::default(); blocks],
            near: vec![PointChunk::default(); blocks],
            canopy: samples.iter().map(CanopySample::empty_like).collect(),
            bounds: vec![Bounds::empty(); blocks],
            cloud_bounds: Bounds::empty(),
            ..Default::default()
        }
    }

    /// Invalid / ground / outside / block and red: the whole per-point decision.
    #[inline(always)]
    fn add(&mut self, ctx: &ClipContext, x: f64, y: f64, z: f64, c: [u16; 3]) {
        if !(x.is_finite() && y.is_finite() && z.is_finite()) {
            self.invalid += 1;
            return;
        }
        self.cloud_bounds.grow([x, y, z]);
        if let Some(t) = ctx.low {
            self.low.get_or_insert_with(|| t.clone()).add(x, y, z);
        }
        if let Some(g) = ctx.ground {
            let class = g.classify(x, y, z);
            self.ground.add(class);
            if class != PointClass::AboveGround {
                return;
            }
        }
        let Some((k, overlap)) = ctx.index.locate(x, y) else {
            self.outside += 1;
            return;
        };
        if overlap {
            self.overlaps += 1;
        }
        self.in_block[k] += 1;
        self.bounds[k].grow([x, y, z]);
        if ctx.kept.is_some_and(|kept| !kept[k]) {
            return;
        }
        self.canopy[k].offer(x, y, z);
        let rgb = ctx.depth.normalise(c);
        if ctx.colour.is_red(rgb) {
            self.red[k].push(x, y, z, ctx.red_colour.then_some(c));
        } else if ctx.near_red.is_some_and(|g| g.is_near_red(ctx.colour, rgb)) {
            self.near[k].push(x, y, z, ctx.red_colour.then_some(c));
        }
    }
}

fn clip_slice(
    chunk: &PointChunk,
    range: std::ops::Range<usize>,
    ctx: &ClipContext,
    samples: &[CanopySample],
) -> Partial {
    let mut p = Partial::new(samples);
    for i in range {
        p.add(ctx, chunk.x[i], chunk.y[i], chunk.z[i], chunk.rgb[i]);
    }
    p
}

/// Records per parallel task when reading an uncompressed LAS by position (≈ 2 MB of records).
const RECORD_SLICE: u64 = 1 << 16;
/// Tasks between merges and progress updates (≈ 1 M points): the round's partials are held
/// until they are merged, and a block's first round keeps nearly every point of it in its
/// partial canopy samples (≈ 24 MB for a round of 1 M points).
const SLICES_PER_ROUND: u64 = 16;

/// Clips a file of fixed-size records (uncompressed LAS, binary PLY) in one pass: every task
/// reads its own records by position and decodes and clips them at once, on all cores. Tasks
/// are merged in file order, so the result is the same for any thread count.
fn clip_records(
    records: &impl PointRecords,
    ctx: &ClipContext,
    out: &mut ClipOutput,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<()> {
    let n = records.count();
    let rec = records.record_len();
    let slices = n.div_ceil(RECORD_SLICE);
    let mut s0 = 0;
    while s0 < slices {
        let s1 = (s0 + SLICES_PER_ROUND).min(slices);
        let samples = canopy_samples(out);
        let parts: Vec<Partial> = (s0..s1)
            .into_par_iter()
            .map_init(Vec::new, |buf, s| -> Result<Partial> {
                let first = s * RECORD_SLICE;
                let m = RECORD_SLICE.min(n - first) as usize;
                records.with_slice(first, m, buf, |bytes| {
                    let mut p = Partial::new(&samples);
                    for (i, r) in bytes.chunks_exact(rec).enumerate() {
                        prefetch(bytes, i * rec + PREFETCH_AHEAD);
                        let [x, y, z] = records.xyz(r);
                        p.add(ctx, x, y, z, records.rgb(r));
                    }
                    p
                })
            })
            .collect::<Result<_>>()?;
        merge(out, parts);
        if let Some(spill) = ctx.spill {
            spill.after_round(&mut out.blocks)?;
        }
        out.points_read = (s1 * RECORD_SLICE).min(n);
        progress(out.points_read);
        s0 = s1;
    }
    Ok(())
}

/// Empty copies of the run's canopy samples so far, to start a round's partials from.
fn canopy_samples(out: &ClipOutput) -> Vec<CanopySample> {
    out.blocks.iter().map(|b| b.canopy.empty_like()).collect()
}

/// Adds a round's partials to `out`, in file order; the blocks are merged in parallel (each
/// block takes the parts in file order, so the result is the same for any thread count).
fn merge(out: &mut ClipOutput, parts: Vec<Partial>) {
    for p in &parts {
        if let Some(l) = &p.low {
            match out.low.as_mut() {
                Some(m) => m.merge(l),
                None => out.low = Some(l.clone()),
            }
        }
        out.points_invalid += p.invalid;
        if let Some(g) = out.ground.as_mut() {
            g.ground += p.ground.ground;
            g.below_ground += p.ground.below_ground;
            g.above_ground += p.ground.above_ground;
        }
        out.points_outside += p.outside;
        out.points_in_overlaps += p.overlaps;
        if !p.cloud_bounds.is_empty() {
            out.cloud_bounds.grow(p.cloud_bounds.min);
            out.cloud_bounds.grow(p.cloud_bounds.max);
        }
    }
    out.blocks.par_iter_mut().enumerate().for_each(|(k, b)| {
        let red: usize = parts.iter().map(|p| p.red[k].len()).sum();
        let colours: usize = parts.iter().map(|p| p.red[k].rgb.len()).sum();
        grow(&mut b.red.x, red);
        grow(&mut b.red.y, red);
        grow(&mut b.red.z, red);
        grow(&mut b.red.rgb, colours);
        let near: usize = parts.iter().map(|p| p.near[k].len()).sum();
        grow(&mut b.near.x, near);
        grow(&mut b.near.y, near);
        grow(&mut b.near.z, near);
        grow(
            &mut b.near.rgb,
            parts.iter().map(|p| p.near[k].rgb.len()).sum(),
        );
        for p in &parts {
            b.points_in_block += p.in_block[k];
            if !p.bounds[k].is_empty() {
                b.bounds.grow(p.bounds[k].min);
                b.bounds.grow(p.bounds[k].max);
            }
            let r = &p.red[k];
            b.red.x.extend_from_slice(&r.x);
            b.red.y.extend_from_slice(&r.y);
            b.red.z.extend_from_slice(&r.z);
            b.red.rgb.extend_from_slice(&r.rgb);
            let q = &p.near[k];
            b.near.x.extend_from_slice(&q.x);
            b.near.y.extend_from_slice(&q.y);
            b.near.z.extend_from_slice(&q.z);
            b.near.rgb.extend_from_slice(&q.rgb);
        }
        // the round's samples at once: a block's first round brings many times the cap
        b.canopy.merge_all(parts.iter().map(|p| &p.canopy[k]));
    });
}

/// Makes room in `v` for `more` elements, growing by at most a quarter beyond what is needed
/// (a Vec's own reserve doubles, which can leave half of the red points' memory unused).
fn grow<T>(v: &mut Vec<T>, more: usize) {
    if v.capacity() - v.len() < more {
        v.reserve_exact(more.max(v.len() / 4));
    }
}

/// Clips any cloud through its chunked reader. The reader stays on this thread (the LAZ decoder
/// is not Send); clipping runs on a second thread (and the rayon pool) so decoding chunk k+1
/// overlaps with clipping chunk k.
fn clip_chunks(
    cloud: &Path,
    reader: &mut CloudReader,
    ctx: ClipContext,
    mut out: ClipOutput,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<ClipOutput> {
    let (tx, rx) = std::sync::mpsc::sync_channel::<PointChunk>(1);
    let (back_tx, back_rx) = std::sync::mpsc::channel::<PointChunk>();
    std::thread::scope(|scope| -> Result<ClipOutput> {
        let worker = scope.spawn(move || -> Result<ClipOutput> {
            for chunk in rx {
                let n = chunk.len();
                if chunk.rgb.len() != n {
                    return Err(Error::bad_input(cloud, "colour missing on some points"));
                }
                const SLICE: usize = 1 << 16;
                let samples = canopy_samples(&out);
                let parts: Vec<Partial> = (0..n.div_ceil(SLICE))
                    .into_par_iter()
                    .map(|s| {
                        let range = s * SLICE..((s + 1) * SLICE).min(n);
                        clip_slice(&chunk, range, &ctx, &samples)
                    })
                    .collect();
                merge(&mut out, parts);
                if let Some(spill) = ctx.spill {
                    spill.after_round(&mut out.blocks)?;
                }
                out.points_read += n as u64;
                progress(out.points_read);
                let _ = back_tx.send(chunk);
            }
            Ok(out)
        });
        let mut read_err = None;
        loop {
            let mut chunk = back_rx.try_recv().unwrap_or_default();
            match reader.read_chunk(DEFAULT_CHUNK, &mut chunk) {
                Ok(0) => break,
                Ok(_) => {
                    if tx.send(chunk).is_err() {
                        break; // the worker stopped with an error
                    }
                }
                Err(e) => {
                    read_err = Some(e);
                    break;
                }
            }
        }
        drop(tx);
        let result = worker
            .join()
            .map_err(|_| Error::Numeric("clipping thread panicked".into()))?;
        match read_err {
            Some(e) => Err(e),
            None => result,
        }
    })
}

/// Reads the cloud once, in chunks, and returns per block its point count and red points.
/// With a `ground` model, ground and below-ground points are removed before clipping. Decoding of the next chunk
/// overlaps with clipping of the current one.
pub fn clip_cloud(
    cloud: &Path,
    blocks: &BlockSet,
    colour: &RedFilter,
    ground: Option<&GroundModel>,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<ClipOutput> {
    let stages = ClipStages {
        ground,
        ..Default::default()
    };
    clip_cloud_via(cloud, blocks, colour, &stages, None, progress, true)
}

/// [`clip_cloud`] that also keeps the lowest point of every `low_cell_m` cell over the blocks
/// ([`ClipOutput::low`], for the local-ground test of [`crate::ground::local`]) when
/// `low_cell_m` is given.
pub fn clip_cloud_with_low(
    cloud: &Path,
    blocks: &BlockSet,
    colour: &RedFilter,
    ground: Option<&GroundModel>,
    low_cell_m: Option<f64>,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<ClipOutput> {
    let stages = ClipStages {
        ground,
        low_cell_m,
        ..Default::default()
    };
    clip_cloud_via(cloud, blocks, colour, &stages, None, progress, true)
}

/// [`clip_cloud_with_low`] over the points inside `areas` only, when the cloud is a COPC file
/// (only the octree nodes over them are decompressed); any other cloud is read whole. Every
/// point of a block lies inside its bounding box, so a block whose box (grown by the local
/// ground's reach, see [`block_areas`]) is among `areas` gets the same points either way.
pub fn clip_cloud_within(
    cloud: &Path,
    blocks: &BlockSet,
    colour: &RedFilter,
    ground: Option<&GroundModel>,
    low_cell_m: Option<f64>,
    areas: &[orchard_io::copc::Area],
    progress: &(dyn Fn(u64) + Sync),
) -> Result<ClipOutput> {
    let stages = ClipStages {
        ground,
        low_cell_m,
        ..Default::default()
    };
    clip_cloud_via(cloud, blocks, colour, &stages, Some(areas), progress, true)
}

/// What the clipping pass does besides clipping and the red filter.
#[derive(Debug, Clone, Copy)]
pub struct ClipStages<'a> {
    /// Drop ground and below-ground points of this model before clipping.
    pub ground: Option<&'a GroundModel>,
    /// Keep the lowest point of every cell of this size (metres) over the blocks, for the
    /// local-ground test ([`ClipOutput::low`]).
    pub low_cell_m: Option<f64>,
    /// Most points of each block's canopy sample ([`BlockPoints::canopy`]; 0: none kept). The
    /// unseen-crop model uses at most its `max_points`, so that is the cap `process` gives.
    pub canopy_cap: usize,
    /// Keep the raw colour of the red (and near-red) points (`clip` writes it; the detector
    /// needs it only for its saturation test, so `process` without that test saves 6 of every
    /// 30 bytes of them).
    pub red_colour: bool,
    /// Keep the near-red points of this band too ([`BlockPoints::near`], for the detector's
    /// growth passes; `None`: not kept).
    pub near_red: Option<&'a crate::detect::Grow>,
    /// Keep red points and canopy samples only for these blocks (indices into the block set;
    /// `None`: every block). The other blocks still clip (a point in two overlapping polygons
    /// goes where a whole run puts it) and count their points, so a run limited to some blocks
    /// holds memory for those alone.
    pub kept: Option<&'a [usize]>,
    /// Hand the held points to this after each round of the read (`None`: all stay in
    /// memory until the read ends).
    pub spill: Option<&'a dyn Spill>,
}

impl Default for ClipStages<'_> {
    fn default() -> Self {
        ClipStages {
            ground: None,
            low_cell_m: None,
            canopy_cap: crate::unseen::sample::DEFAULT_CAP,
            red_colour: true,
            near_red: None,
            kept: None,
            spill: None,
        }
    }
}

/// The clipping pass with every stage chosen by `stages`, over the whole cloud (`areas`
/// `None`) or, for a COPC file, the points inside `areas` only (see [`clip_cloud_within`]).
pub fn clip_cloud_with(
    cloud: &Path,
    blocks: &BlockSet,
    colour: &RedFilter,
    stages: &ClipStages,
    areas: Option<&[orchard_io::copc::Area]>,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<ClipOutput> {
    clip_cloud_via(cloud, blocks, colour, stages, areas, progress, true)
}

/// The bounding box of every block, grown by `margin_m` (file units) on each side: what a
/// COPC read needs for these blocks. With the local ground test, the margin must reach the
/// 3 × 3 low cells around any point of a block: 3 cells ([`local_ground_margin`]).
pub fn block_areas(blocks: &BlockSet, margin_m: f64) -> Vec<orchard_io::copc::Area> {
    use geo::BoundingRect;
    blocks
        .blocks
        .iter()
        .filter_map(|b| b.geometry.bounding_rect())
        .map(|r| {
            orchard_io::copc::Area {
                min: [r.min().x, r.min().y],
                max: [r.max().x, r.max().y],
            }
            .grown(margin_m)
        })
        .collect()
}

/// The margin around blocks whose points the local ground test reads: the low cells around a
/// point reach one cell beyond its own, so 3 cells covers them with room to spare.
pub fn local_ground_margin(low_cell_m: Option<f64>) -> f64 {
    low_cell_m.map_or(0.0, |c| 3.0 * c)
}

/// [`clip_cloud`], choosing whether an uncompressed LAS is read by position (`by_position`)
/// or through the chunk reader like every other format (the tests compare the two), over the
/// whole cloud or (`areas`, COPC) the points inside some rectangles.
fn clip_cloud_via(
    cloud: &Path,
    blocks: &BlockSet,
    colour: &RedFilter,
    stages: &ClipStages,
    areas: Option<&[orchard_io::copc::Area]>,
    progress: &(dyn Fn(u64) + Sync),
    by_position: bool,
) -> Result<ClipOutput> {
    let (ground, low_cell_m) = (stages.ground, stages.low_cell_m);
    colour.check()?;
    let start = Instant::now();
    let mut reader = match areas {
        Some(a) => CloudReader::open_within(cloud, a)?,
        None => CloudReader::open(cloud)?,
    };
    let info = reader.info().clone();
    let index = BlockIndex::new(blocks);
    check_compatible(&info, blocks, &index)?;
    if !info.has_colour {
        return Err(Error::bad_input(
            cloud,
            "the cloud has no RGB colour, which the red (apple) filter needs",
        ));
    }
    let depth = info.colour_depth.unwrap_or(ColourDepth::Bits16);
    let mut out = ClipOutput {
        cloud: info.clone(),
        blocks: blocks
            .blocks
            .iter()
            .map(|b| BlockPoints {
                area_m2: b.geometry.unsigned_area(),
                bounds: Bounds::empty(),
                canopy: CanopySample::with_cap(stages.canopy_cap),
                ..Default::default()
            })
            .collect(),
        points_read: 0,
        points_invalid: 0,
        ground: ground.map(|_| GroundCounts::default()),
        points_outside: 0,
        points_in_overlaps: 0,
        cloud_bounds: Bounds::empty(),
        low: None,
        seconds_total: 0.0,
    };
    let low: Option<LowRaster> = low_cell_m.map(|cell| {
        let e = &index.extent;
        let m = 3.0 * cell;
        let z0 = if info.bounds.is_empty() {
            0.0
        } else {
            info.bounds.min[2]
        };
        LowRaster::new(
            [e.min[0] - m, e.min[1] - m],
            [e.max[0] + m, e.max[1] + m],
            cell,
            z0,
        )
    });
    let kept: Option<Vec<bool>> = stages.kept.map(|sel| {
        let mut mask = vec![false; blocks.blocks.len()];
        for &i in sel {
            if let Some(m) = mask.get_mut(i) {
                *m = true;
            }
        }
        mask
    });
    let ctx = ClipContext {
        index: &index,
        colour,
        depth,
        ground,
        low: low.as_ref(),
        red_colour: stages.red_colour,
        near_red: stages.near_red,
        kept: kept.as_deref(),
        spill: stages.spill,
    };
    // Fixed-size records (uncompressed LAS, binary PLY): read by position on every core;
    // anything else through the chunk reader.
    let records = if by_position { reader.records()? } else { None };
    let mut out = match records {
        Some(CloudRecords::Las(r)) => {
            clip_records(&r, &ctx, &mut out, progress)?;
            out
        }
        Some(CloudRecords::Ply(r)) => {
            clip_records(&r, &ctx, &mut out, progress)?;
            out
        }
        None => clip_chunks(cloud, &mut reader, ctx, out, progress)?,
    };
    if out.points_read > 0
        && out.blocks.iter().all(|b| b.points_in_block == 0)
        && !out.cloud_bounds.overlaps_xy(&index.extent)
        && out.points_invalid < out.points_read
    {
        // what the reader noticed (a header count smaller than the data, …) may explain it
        let warnings = reader.info().warnings.clone();
        return Err(
            no_overlap(&info, blocks, &out.cloud_bounds, &index.extent).after_warnings(warnings)
        );
    }
    out.seconds_total = start.elapsed().as_secs_f64();
    // A reader learns some things about the file only at its end (surplus ascii PLY lines).
    out.cloud.warnings.clone_from(&reader.info().warnings);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use geo::{polygon, MultiPolygon};
    use orchard_core::blocks::Block;

    /// An apple red colour when `red`, else a leaf green (16-bit channels).
    fn red_if(red: bool) -> [u16; 3] {
        if red {
            [40_000, 8_000, 9_000]
        } else {
            [20_000, 40_000, 10_000]
        }
    }

    /// `pts` written as `dir/cloud.las` with millimetre coordinates.
    fn write_mm_las(dir: &Path, pts: &PointChunk) -> std::path::PathBuf {
        use orchard_io::write::{write_cloud, WriteOptions};
        let path = dir.join("cloud.las");
        let opts = WriteOptions {
            scale: [0.001; 3],
            ..Default::default()
        };
        write_cloud(&path, pts, &opts, false).unwrap();
        path
    }

    #[test]
    fn reading_by_position_equals_the_chunk_reader_for_any_thread_count() {
        use orchard_io::write::{write_cloud, WriteOptions};
        // 300 k points over two overlapping blocks and beyond, a third of them red, so the
        // by-position path spans several tasks and rounds.
        let mut pts = PointChunk::default();
        let mut state = 12345u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for i in 0..300_000 {
            let (x, y, z) = (next() * 12.0 - 1.0, next() * 6.0 - 1.0, next() * 3.0);
            pts.push(x, y, z, Some(red_if(i % 3 == 0)));
        }
        let dir = tempfile::tempdir().unwrap();
        let path = write_mm_las(dir.path(), &pts);
        // The same points as the writer's binary PLY, and as a big-endian PLY with an element
        // before the vertices, an extra vertex property and faces after them.
        let ply = dir.path().join("cloud.ply");
        write_cloud(&ply, &pts, &WriteOptions::default(), false).unwrap();
        let ply_be = dir.path().join("cloud-be.ply");
        {
            use std::io::Write;
            let mut f = std::io::BufWriter::new(std::fs::File::create(&ply_be).unwrap());
            write!(
                f,
                "ply\nformat binary_big_endian 1.0\nelement camera 1\nproperty float k\n\
                 element vertex {}\nproperty double x\nproperty double y\nproperty double z\n\
                 property float confidence\nproperty ushort red\nproperty ushort green\n\
                 property ushort blue\nelement face 1\nproperty list uchar int vertex_indices\n\
                 end_header\n",
                pts.len()
            )
            .unwrap();
            f.write_all(&1.5f32.to_be_bytes()).unwrap();
            for i in 0..pts.len() {
                for v in [pts.x[i], pts.y[i], pts.z[i]] {
                    f.write_all(&v.to_be_bytes()).unwrap();
                }
                f.write_all(&0.25f32.to_be_bytes()).unwrap();
                for c in pts.rgb[i] {
                    f.write_all(&c.to_be_bytes()).unwrap();
                }
            }
            f.write_all(&[3]).unwrap();
            for v in [0i32, 1, 2] {
                f.write_all(&v.to_be_bytes()).unwrap();
            }
        }
        let a = polygon![(x: 0.0, y: 0.0), (x: 6.0, y: 0.0), (x: 6.0, y: 4.0), (x: 0.0, y: 4.0)];
        let b = polygon![(x: 5.0, y: 1.0), (x: 10.0, y: 0.5), (x: 9.0, y: 4.5), (x: 5.5, y: 3.0)];
        let bs = BlockSet::from_blocks(vec![
            Block::new("A", MultiPolygon(vec![a])),
            Block::new("B", MultiPolygon(vec![b])),
        ]);
        let filter = RedFilter::default();
        for path in [&path, &ply, &ply_be] {
            let run = |threads: usize, by_position: bool| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap()
                    .install(|| {
                        let stages = ClipStages::default();
                        clip_cloud_via(path, &bs, &filter, &stages, None, &|_| {}, by_position)
                    })
                    .unwrap()
            };
            let reader = CloudReader::open(path).unwrap();
            assert!(reader.records().unwrap().is_some(), "{}", path.display());
            let chunked = run(2, false);
            assert_eq!(chunked.points_read, 300_000);
            assert!(chunked.points_in_overlaps > 0 && chunked.points_outside > 0);
            assert!(chunked.blocks.iter().all(|b| b.red.len() > 1000));
            for threads in [1, 2, 3] {
                let direct = run(threads, true);
                assert_eq!(direct.points_read, chunked.points_read);
                assert_eq!(direct.points_outside, chunked.points_outside);
                assert_eq!(direct.points_in_overlaps, chunked.points_in_overlaps);
                assert_eq!(direct.cloud_bounds, chunked.cloud_bounds);
                for (d, c) in direct.blocks.iter().zip(&chunked.blocks) {
                    assert_eq!(d.points_in_block, c.points_in_block);
                    assert_eq!(d.bounds, c.bounds);
                    assert_eq!(d.red.x, c.red.x);
                    assert_eq!(d.red.y, c.red.y);
                    assert_eq!(d.red.z, c.red.z);
                    assert_eq!(d.red.rgb, c.red.rgb);
                    assert_eq!(d.canopy, c.canopy);
                    assert!(d.canopy.len() == d.points_in_block.min(60_000) as usize);
                }
            }
        }
    }

    #[test]
    fn a_run_keeping_some_blocks_gives_them_the_points_of_a_whole_run() {
        let mut pts = PointChunk::default();
        for i in 0..40_000u32 {
            let t = i as f64;
            let (x, y, z) = (
                (t * 0.618).fract() * 10.0,
                (t * 0.377).fract() * 4.0,
                t * 1e-4,
            );
            pts.push(x, y, z, Some(red_if(i % 4 == 0)));
        }
        let dir = tempfile::tempdir().unwrap();
        let path = write_mm_las(dir.path(), &pts);
        // three blocks, the middle one overlapping both others
        let a = polygon![(x: 0.0, y: 0.0), (x: 4.0, y: 0.0), (x: 4.0, y: 4.0), (x: 0.0, y: 4.0)];
        let b = polygon![(x: 3.0, y: 0.0), (x: 7.0, y: 0.0), (x: 7.0, y: 4.0), (x: 3.0, y: 4.0)];
        let c = polygon![(x: 6.0, y: 0.0), (x: 10.0, y: 0.0), (x: 10.0, y: 4.0), (x: 6.0, y: 4.0)];
        let bs = BlockSet::from_blocks(vec![
            Block::new("A", MultiPolygon(vec![a])),
            Block::new("B", MultiPolygon(vec![b])),
            Block::new("C", MultiPolygon(vec![c])),
        ]);
        let filter = RedFilter::default();
        let stages = ClipStages {
            canopy_cap: 500,
            ..Default::default()
        };
        let whole = clip_cloud_with(&path, &bs, &filter, &stages, None, &|_| {}).unwrap();
        let kept = [1usize];
        let limited = ClipStages {
            kept: Some(&kept),
            ..stages
        };
        let part = clip_cloud_with(&path, &bs, &filter, &limited, None, &|_| {}).unwrap();
        assert_eq!(part.points_in_overlaps, whole.points_in_overlaps);
        assert!(whole.points_in_overlaps > 0);
        for (k, (p, w)) in part.blocks.iter().zip(&whole.blocks).enumerate() {
            assert_eq!(p.points_in_block, w.points_in_block, "block {k}");
            assert!(w.red.len() > 100 && w.canopy.len() == 500, "block {k}");
            if k == 1 {
                assert_eq!(
                    (&p.red.x, &p.red.y, &p.red.z),
                    (&w.red.x, &w.red.y, &w.red.z)
                );
                assert_eq!(p.red.rgb, w.red.rgb);
                assert_eq!(p.canopy, w.canopy);
            } else {
                assert!(
                    p.red.is_empty() && p.canopy.is_empty(),
                    "block {k} not kept"
                );
            }
        }
        // without the colour, the same coordinates
        let plain = ClipStages {
            red_colour: false,
            ..limited
        };
        let grey = clip_cloud_with(&path, &bs, &filter, &plain, None, &|_| {}).unwrap();
        assert_eq!(grey.blocks[1].red.x, whole.blocks[1].red.x);
        assert!(grey.blocks[1].red.rgb.is_empty());
    }

    #[test]
    fn near_red_points_are_kept_apart_only_when_asked() {
        // every third point red, every third orange (a blush the red rule misses), the rest
        // leaf green
        let orange = [150 * 257, 60 * 257, 20 * 257];
        let mut pts = PointChunk::default();
        for i in 0..3_000u32 {
            let t = i as f64;
            let c = match i % 3 {
                0 => red_if(true),
                1 => orange,
                _ => red_if(false),
            };
            pts.push(
                (t * 0.618).fract() * 4.0,
                (t * 0.377).fract() * 4.0,
                1.0,
                Some(c),
            );
        }
        let dir = tempfile::tempdir().unwrap();
        let path = write_mm_las(dir.path(), &pts);
        let a = polygon![(x: 0.0, y: 0.0), (x: 4.0, y: 0.0), (x: 4.0, y: 4.0), (x: 0.0, y: 4.0)];
        let bs = BlockSet::from_blocks(vec![Block::new("A", MultiPolygon(vec![a]))]);
        let filter = RedFilter::default();
        let grow = crate::detect::Grow::default();
        let stages = ClipStages {
            near_red: Some(&grow),
            ..Default::default()
        };
        let with = clip_cloud_with(&path, &bs, &filter, &stages, None, &|_| {}).unwrap();
        let b = &with.blocks[0];
        assert_eq!((b.red.len(), b.near.len()), (1_000, 1_000));
        assert!(b.near.rgb.iter().all(|&c| c == orange));
        assert!(b.red.rgb.iter().all(|&c| c == red_if(true)));
        // the colour is dropped for both when not asked for
        let plain = ClipStages {
            red_colour: false,
            ..stages
        };
        let grey = clip_cloud_with(&path, &bs, &filter, &plain, None, &|_| {}).unwrap();
        assert_eq!(grey.blocks[0].near.x, b.near.x);
        assert!(grey.blocks[0].near.rgb.is_empty() && grey.blocks[0].red.rgb.is_empty());
        // without the band, no near-red point is kept and the red ones are the same
        let off =
            clip_cloud_with(&path, &bs, &filter, &ClipStages::default(), None, &|_| {}).unwrap();
        assert!(off.blocks[0].near.is_empty());
        assert_eq!(off.blocks[0].red.x, b.red.x);
    }
}

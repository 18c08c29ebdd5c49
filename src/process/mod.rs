//! `process`: one flight's dense cloud + block polygons → apples and yield per block.
//!
//! The pipeline is read blocks → (optional cloth ground filter) → clip + red filter (one
//! streaming read, [`orchard_uav::clip::clip_cloud`]) → per block, in parallel: the four-pass detector
//! ([`orchard_uav::detect::detect_block`]) and the yield ([`orchard_uav::yields`]). Every block's random
//! stages are seeded from the run seed and the block id ([`orchard_uav::detect::stable_seed`]), so a
//! block's result depends neither on the thread count nor on which other blocks are in the file.
//!
//! Everything that can be checked before the cloud is read is checked first: parameters, and the
//! cultivar of every block (an unknown cultivar is an error listing the known ones, unless a
//! default density is configured). A block with no red points or no apples is a row of zeros.
//! Outputs are written by [`mod@write`]; the yield map by [`plot`].

pub mod fingerprint;
pub mod merge;
pub mod part;
pub mod plot;
pub mod spill;
pub mod write;

pub use fingerprint::{describe_input, ChecksumMode, InputFile};

use crate::config::Config;
use orchard_core::blocks::BlockSet;
use orchard_core::cloud::{CloudInfo, PointChunk};
use orchard_core::Result;
use orchard_io::polygons::read_blocks;
use orchard_uav::clip::{
    block_areas, clip_cloud_with, local_ground_margin, BlockPoints, ClipOutput, ClipStages,
};
use orchard_uav::detect::{
    detect_block_grown, saturation, stable_seed, BlockDetection, DetectParams,
};
use orchard_uav::ground::local::GroundSurface;
use orchard_uav::unseen::{estimate_block, UnseenEstimate, UnseenParams};
use orchard_uav::yields::{block_yield, BlockYield, YieldParams};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Options of a `process` run that are not detection parameters.
#[derive(Debug, Clone, Default)]
pub struct ProcessOptions {
    /// Run the cloth simulation ground filter first (an extra read of the cloud) and drop ground
    /// and below-ground points before clipping; `canopy_points` then counts non-ground points.
    pub ground: bool,
    /// Drop red points less than `[local_ground] min_height_m` above the local ground (the
    /// lowest points of a coarse raster built in the clipping pass, [`orchard_uav::ground::local`]):
    /// fallen apples and plates without a second read of the cloud.
    pub local_ground: bool,
    /// Detect only these block ids (empty: every block). Clipping still uses every polygon, so
    /// a point in two overlapping polygons goes where a whole run puts it, and each block keeps
    /// its seed: a block's result does not depend on which other blocks run.
    pub only_blocks: Vec<String>,
    /// The unit of the cloud's coordinates when its CRS states a wrong one or none
    /// (`--cloud-units`); `None`: as the CRS says, metres when it says nothing.
    pub cloud_units: Option<orchard_core::crs::LinearUnit>,
    /// The folder to make the spill store's temporary folder in when the blocks' points
    /// exceed `[process] memory_budget_mb` ([`spill`]); `None`: the system's temporary folder.
    pub spill_dir: Option<PathBuf>,
}

impl ProcessOptions {
    /// The ground handling as it is named on the command line and in the manifest.
    pub fn ground_mode(&self) -> &'static str {
        match (self.ground, self.local_ground) {
            (true, true) => "csf+local",
            (true, false) => "csf",
            (false, true) => "local",
            (false, false) => "none",
        }
    }
}

/// The result for one block.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlockResult {
    /// Index of the block in the block set.
    pub index: usize,
    /// Block id.
    pub block_id: String,
    /// Points inside the block polygon (ground removed when the ground filter ran).
    pub points_in_block: u64,
    /// Red points of the block.
    pub red_points: usize,
    /// Block polygon area, m².
    pub area_m2: f64,
    /// Non-ground points in the block (all points when the ground filter did not run).
    pub canopy_points: u64,
    /// Canopy points per m² of block area.
    pub canopy_density: f64,
    /// Red points over canopy points (0–1).
    pub red_share: f64,
    /// Red points explained by kept spheres over red points (0–1).
    pub explained_share: f64,
    /// What the detector found.
    pub detection: BlockDetection,
    /// Yield from the detected apples.
    pub yields: BlockYield,
    /// Whole-crop estimate, seen and hidden ([`orchard_uav::unseen`]; empty until
    /// [`estimate_unseen`] ran).
    pub unseen: UnseenEstimate,
    /// Detection wall time of this block, seconds (not written to the CSV: it varies per run).
    #[serde(skip)]
    pub seconds: f64,
}

/// Counts of the read/clip stage.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ClipCounts {
    /// Points read from the file.
    pub points_read: u64,
    /// Points with NaN/infinite coordinates, dropped.
    pub points_invalid: u64,
    /// Points removed by the ground filter (ground and below ground).
    pub points_ground: u64,
    /// Points outside every block.
    pub points_outside: u64,
    /// Points in two or more overlapping blocks (counted in the first only).
    pub points_in_overlaps: u64,
    /// Points inside blocks.
    pub points_in_blocks: u64,
    /// Red points inside blocks (after the local-ground test).
    pub red_points: u64,
    /// Red points dropped by the local-ground test (less than `min_height_m` above the local
    /// ground).
    pub red_points_low: u64,
}

/// Wall time of each stage, seconds.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Timings {
    /// Reading the block polygons.
    pub read_blocks: f64,
    /// Ground filter (model building; 0 when off).
    pub ground: f64,
    /// Reading, clipping and colour-filtering the cloud.
    pub clip: f64,
    /// Detection + yield + the unseen-crop model over all blocks (wall time, blocks in
    /// parallel; each block's model runs right after its detection).
    pub detect: f64,
    /// Sum of the per-block detection times (CPU-side view of the detect stage).
    pub detect_block_sum: f64,
    /// Unseen-crop model: the sum of the blocks' model times (it runs inside the detect
    /// stage, block by block).
    pub unseen: f64,
    /// Writing outputs (filled by the writer).
    pub write: f64,
    /// Input checksums (run alongside the other stages).
    pub checksums: f64,
    /// Whole run.
    pub total: f64,
}

/// Everything a `process` run produced.
#[derive(Debug, Clone)]
pub struct Processed {
    /// The cloud's header information.
    pub cloud: CloudInfo,
    /// The block polygons.
    pub blocks: BlockSet,
    /// One result per block, in block order.
    pub results: Vec<BlockResult>,
    /// Read/clip counts.
    pub counts: ClipCounts,
    /// Stage times.
    pub timings: Timings,
    /// Things the user should know (polygon warnings, dropped points, doubled clouds).
    pub warnings: Vec<String>,
    /// Run seed.
    pub seed: u64,
    /// Whether the ground filter ran.
    pub ground_filter: bool,
    /// The ground handling: `none`, `local`, `csf` (see [`ProcessOptions::ground_mode`]).
    pub ground_mode: String,
    /// Every block id of the polygon file, in file order (`blocks` holds only the processed
    /// ones when the run was limited with [`ProcessOptions::only_blocks`]).
    pub all_block_ids: Vec<String>,
    /// The unit of the cloud's coordinates and where it comes from.
    pub units: orchard_core::crs::Units,
    /// What the polygons were reprojected from and to, when they were.
    pub reprojection: Option<orchard_core::reproject::Reprojection>,
    /// What the spill store did (all zero when nothing was spilled; see [`spill`]).
    pub spilled: spill::SpillSummary,
}

/// Checks, before any point is read, that every block has a known density.
pub fn check_cultivars(blocks: &BlockSet, yields: &YieldParams) -> Result<Vec<f64>> {
    blocks
        .blocks
        .iter()
        .map(|b| {
            yields.density(b.cultivar.as_deref()).map_err(|e| match e {
                orchard_core::Error::InvalidParam { name, message } => {
                    orchard_core::Error::param(name, format!("block {}: {message}", b.id))
                }
                other => other,
            })
        })
        .collect()
}

/// Detection and yield for every block, in parallel (rayon), results in block order.
/// `densities` are the blocks' densities (kg/m³, from [`check_cultivars`]); `progress` is called
/// once per finished block with the number of blocks. Reused by `sweep` on the same clipped
/// points.
pub fn detect_blocks(
    blocks: &BlockSet,
    points: &[BlockPoints],
    densities: &[f64],
    detect: &DetectParams,
    seed: u64,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Vec<BlockResult>> {
    let sizes: Vec<usize> = points.iter().map(|p| p.red.len()).collect();
    let load = |k: usize| Ok(Cow::Borrowed(&points[k]));
    detect_blocks_then(
        blocks,
        &sizes,
        &load,
        densities,
        detect,
        seed,
        progress,
        &|_, _| {},
    )
}

/// Gives block `k`'s points to the detection (borrowed, or loaded and owned: then freed right
/// after the block's detection).
type LoadBlock<'a> = dyn Fn(usize) -> Result<Cow<'a, BlockPoints>> + Sync + 'a;

/// [`detect_blocks`] on the points `load` gives for each block (`sizes`: the blocks' red
/// points, for the order), and `then` on each block's result and points, by the worker that
/// detected it, right after the detection (so `process` runs a block's unseen-crop model
/// without waiting for the other blocks). The blocks with the most red points start first
/// ([`LargestFirst`]), so the last block to finish is a small one.
#[allow(clippy::too_many_arguments)]
fn detect_blocks_then<'a>(
    blocks: &BlockSet,
    sizes: &[usize],
    load: &LoadBlock<'a>,
    densities: &[f64],
    detect: &DetectParams,
    seed: u64,
    progress: &(dyn Fn(usize) + Sync),
    then: &(dyn Fn(&mut BlockResult, &BlockPoints) + Sync),
) -> Result<Vec<BlockResult>> {
    detect.check()?;
    LargestFirst::new(sizes)
        .map(|k| {
            let start = Instant::now();
            let b = &blocks.blocks[k];
            let p = load(k)?;
            let p: &BlockPoints = &p;
            let red = &p.red;
            let xyz = red.positions();
            let near = &p.near;
            let near_xyz = near.positions();
            let sat: Vec<f32> = if detect.saturation.share > 0.0 {
                red.rgb
                    .iter()
                    .chain(&near.rgb)
                    .map(|&c| saturation(c))
                    .collect()
            } else {
                Vec::new()
            };
            let detection =
                detect_block_grown(&xyz, &near_xyz, &sat, detect, stable_seed(seed, &b.id, 0))?;
            let yields = block_yield(detection.apples.iter().map(|a| a.radius), densities[k]);
            let canopy = p.points_in_block;
            let frac = |a: f64, b: f64| if b > 0.0 { a / b } else { 0.0 };
            let mut res = BlockResult {
                index: k,
                block_id: b.id.clone(),
                points_in_block: p.points_in_block,
                red_points: red.len(),
                area_m2: p.area_m2,
                canopy_points: canopy,
                canopy_density: frac(canopy as f64, p.area_m2),
                red_share: frac(red.len() as f64, canopy as f64),
                explained_share: detection.explained_share(),
                detection,
                yields,
                unseen: UnseenEstimate::default(),
                seconds: start.elapsed().as_secs_f64(),
            };
            then(&mut res, p);
            progress(blocks.blocks.len());
            Ok(res)
        })
        .collect()
}

/// Jobs `0..n` of known sizes run on rayon's workers, the largest first (equal sizes by
/// index), each job taken by the next free worker: unlike a parallel iterator, which splits
/// the jobs into halves up front, no worker ends up with a large job at the end while the
/// others are idle. Results come back in job order.
struct LargestFirst {
    /// The jobs, largest first.
    order: Vec<usize>,
}

impl LargestFirst {
    /// The jobs `0..sizes.len()`; `sizes[k]` is job `k`'s size (any unit: only the order
    /// counts).
    fn new(sizes: &[usize]) -> Self {
        let mut order: Vec<usize> = (0..sizes.len()).collect();
        order.sort_by_key(|&k| (std::cmp::Reverse(sizes[k]), k));
        LargestFirst { order }
    }

    /// Runs `f` on every job; after a job fails no job is started (those running finish).
    fn map<T: Send>(self, f: impl Fn(usize) -> Result<T> + Sync) -> JobResults<T> {
        use std::sync::atomic::{AtomicUsize, Ordering};
        use std::sync::Mutex;
        let n = self.order.len();
        let next = AtomicUsize::new(0);
        let done: Mutex<Vec<Option<Result<T>>>> = Mutex::new((0..n).map(|_| None).collect());
        let work = || {
            while let Some(&k) = self.order.get(next.fetch_add(1, Ordering::Relaxed)) {
                let res = f(k);
                let failed = res.is_err();
                done.lock().unwrap_or_else(|e| e.into_inner())[k] = Some(res);
                if failed {
                    next.store(n, Ordering::Relaxed);
                }
            }
        };
        let workers = rayon::current_num_threads().clamp(1, n.max(1));
        rayon::scope(|s| {
            for _ in 1..workers {
                s.spawn(|_| work());
            }
            work();
        });
        JobResults(done.into_inner().unwrap_or_else(|e| e.into_inner()))
    }
}

/// The results of [`LargestFirst::map`] in job order (`None`: not started after a failure).
struct JobResults<T>(Vec<Option<Result<T>>>);

impl<T> JobResults<T> {
    /// All the results, or the error of the first failed job (in job order).
    fn collect(self) -> Result<Vec<T>> {
        let mut all = Vec::with_capacity(self.0.len());
        let mut skipped = false;
        for slot in self.0 {
            match slot {
                Some(Ok(t)) => all.push(t),
                Some(Err(e)) => return Err(e),
                None => skipped = true,
            }
        }
        if skipped {
            // a job is only skipped after another failed, whose error was returned above
            return Err(orchard_core::Error::Numeric(
                "a block was left undone without an error".into(),
            ));
        }
        Ok(all)
    }
}

/// The whole-crop estimate of every block (in parallel), from its point sample and detected
/// apples; a block that cannot be modelled keeps the reason in its note (see
/// [`block_warnings`]).
pub fn estimate_unseen(
    results: &mut [BlockResult],
    points: &[BlockPoints],
    densities: &[f64],
    params: &UnseenParams,
    seed: u64,
) {
    results
        .par_iter_mut()
        .for_each(|r| estimate_one(r, &points[r.index], densities, params, seed));
}

/// The whole-crop estimate of one block's result `r` (see [`estimate_unseen`]).
fn estimate_one(
    r: &mut BlockResult,
    points: &BlockPoints,
    densities: &[f64],
    params: &UnseenParams,
    seed: u64,
) {
    if !params.enabled {
        r.unseen = UnseenEstimate::none(orchard_uav::unseen::MODEL_OFF);
        return;
    }
    let k = r.index;
    // The canopy model sums over the sample in its order: the sample comes in the canonical
    // order, so the estimate is a function of the sampled points alone.
    let sample = points.canopy.points();
    r.unseen = estimate_block(
        &sample,
        &r.detection.apples,
        densities[k],
        params,
        stable_seed(seed, &r.block_id, 2),
    );
}

/// [`detect_blocks`] and then [`estimate_unseen`] of each block in one go, by the worker that
/// detected it (the same results, but no worker waits for the others between the two
/// stages). Returns the results and the sum of the blocks' unseen-model times (seconds).
fn detect_and_estimate(
    blocks: &BlockSet,
    source: &BlockSource,
    densities: &[f64],
    cfg: &Config,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<(Vec<BlockResult>, f64)> {
    let unseen_ns = std::sync::atomic::AtomicU64::new(0);
    let load = |k: usize| source.load(k).map(Cow::Owned);
    let results = detect_blocks_then(
        blocks,
        &source.sizes,
        &load,
        densities,
        &cfg.detect,
        cfg.run.seed,
        progress,
        &|r, points| {
            let t = Instant::now();
            estimate_one(r, points, densities, &cfg.unseen, cfg.run.seed);
            let ns = t.elapsed().as_nanos() as u64;
            unseen_ns.fetch_add(ns, std::sync::atomic::Ordering::Relaxed);
        },
    )?;
    Ok((results, unseen_ns.into_inner() as f64 * 1e-9))
}

/// The input files of a run: the cloud, the polygon file and its sidecars (.dbf, .shx, .prj,
/// .cpg for shapefiles) when present.
pub fn input_files(cloud: &Path, blocks: &Path) -> Vec<PathBuf> {
    let mut out = vec![cloud.to_path_buf(), blocks.to_path_buf()];
    let is_shp = blocks
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("shp"));
    if is_shp {
        for ext in ["dbf", "shx", "prj", "cpg"] {
            let p = blocks.with_extension(ext);
            if p.exists() {
                out.push(p);
            }
        }
    }
    out
}

/// Fails when the cloud gives nothing to measure: no points at all, or no point with finite
/// coordinates (a yield of 0 would look like an answer).
pub fn check_usable_points(cloud: &Path, counts: &ClipCounts) -> Result<()> {
    if counts.points_read == 0 {
        return Err(orchard_core::Error::bad_input(
            cloud,
            "the cloud holds no points",
        ));
    }
    if counts.points_invalid == counts.points_read {
        return Err(orchard_core::Error::bad_input(
            cloud,
            format!(
                "every one of its {} point(s) has a NaN or infinite coordinate",
                counts.points_read
            ),
        ));
    }
    Ok(())
}

/// Refuses a cloud whose coordinates are in feet (as its CRS states, or `--cloud-units`), or in
/// degrees (its own CRS is geographic, or its points' bounds look like longitude/latitude: see
/// [`looks_like_degrees`]): every parameter of the detection (DBSCAN eps, sphere radii,
/// densities per m³) is in metres, and such a run would silently misfit. The polygons' CRS
/// gives the unit when the cloud states none. `--cloud-units metre` overrides both refusals.
/// Returns the unit the run takes.
pub fn check_metric(
    cloud: &orchard_core::cloud::CloudInfo,
    points: &orchard_core::cloud::Bounds,
    blocks_crs: Option<&orchard_core::crs::Crs>,
    given: Option<orchard_core::crs::LinearUnit>,
) -> Result<orchard_core::crs::Units> {
    use orchard_core::crs::{LinearUnit, Units};
    let mut units = Units::of(cloud.crs.as_ref().or(blocks_crs), given);
    let refuse = |msg: String| Err(orchard_core::Error::bad_input(&cloud.path, msg));
    let b = points;
    let degrees_like = looks_like_degrees(b);
    if units.unit == LinearUnit::Degree && cloud.crs.is_none() && !degrees_like {
        // polygons in longitude/latitude (RFC 7946 GeoJSON) over a cloud that states no CRS
        // and whose coordinates are no degrees: the cloud's own coordinates decide
        units = Units::of(None, None);
    }
    match units.unit {
        LinearUnit::Foot | LinearUnit::UsFoot => refuse(format!(
            "its coordinates are in {} feet ({}), but orchard's parameters (DBSCAN eps, sphere radii, densities per m³) are in metres: reproject the cloud and the polygons to a metre CRS first (e.g. PDAL filters.reprojection, QGIS); if the coordinates are in fact metres and the header is wrong, set --cloud-units metre",
            if units.unit == LinearUnit::UsFoot { "US survey" } else { "international" },
            units.source
        )),
        LinearUnit::Degree => refuse(format!(
            "its coordinates are longitude/latitude degrees ({}), but orchard's parameters (DBSCAN eps, sphere radii, densities per m³) are in metres: reproject the cloud and the polygons to a metre CRS first (e.g. UTM, with PDAL filters.reprojection or QGIS); if the coordinates are in fact metres, set --cloud-units metre",
            units.source
        )),
        LinearUnit::Metre if given.is_none() && degrees_like => refuse(format!(
            "its coordinates look like longitude/latitude degrees (x {:.6}..{:.6}, y {:.6}..{:.6}: {:.2e} units across but {:.2} high), not metres ({}), and orchard's parameters (DBSCAN eps, sphere radii, densities per m³) are in metres: reproject the cloud and the polygons to a metre CRS (e.g. UTM) first; if the coordinates are in fact metres (a local frame), set --cloud-units metre",
            b.min[0],
            b.max[0],
            b.min[1],
            b.max[1],
            horizontal_span(b),
            b.max[2] - b.min[2],
            units.source
        )),
        _ => Ok(units),
    }
}

/// The larger of a box's x and y extents (cloud units).
fn horizontal_span(b: &orchard_core::cloud::Bounds) -> f64 {
    (b.max[0] - b.min[0]).max(b.max[1] - b.min[1])
}

/// True when a box looks like longitude/latitude in degrees with heights in metres: |x| ≤ 180
/// and |y| ≤ 90, less than 0.5 units across (an orchard spans a few hundredths of a degree) and
/// more than 10 times higher than wide (trees a few metres high over 0.001°). A local metre
/// frame near the origin is wider than high, so it passes.
pub fn looks_like_degrees(b: &orchard_core::cloud::Bounds) -> bool {
    let finite = b.min.iter().chain(&b.max).all(|v| v.is_finite());
    let inside = b.min[0] >= -180.0 && b.max[0] <= 180.0 && b.min[1] >= -90.0 && b.max[1] <= 90.0;
    let across = horizontal_span(b);
    let high = b.max[2] - b.min[2];
    finite && inside && across > 0.0 && across < 0.5 && high > 10.0 * across
}

/// The warnings of single blocks (a doubled cloud, dropped red points), in block order.
pub fn block_warnings(results: &[BlockResult]) -> Vec<String> {
    let mut warnings = Vec::new();
    for r in results {
        let d = &r.detection.doubling;
        if d.suspected {
            warnings.push(format!(
                "block {}: the cloud looks doubled (two copies of the surface shifted by \
                 ({:.3}, {:.3}, {:.3}) m: {} sphere pairs, {:.0} % of apples); apple counts and \
                 masses are unreliable",
                r.block_id,
                d.shift[0],
                d.shift[1],
                d.shift[2],
                d.pairs,
                100.0 * d.paired_share
            ));
        }
        if r.detection.invalid_points > 0 {
            warnings.push(format!(
                "block {}: dropped {} red point(s) with non-finite coordinates",
                r.block_id, r.detection.invalid_points
            ));
        }
        if !r.unseen.note.is_empty() && r.unseen.note != orchard_uav::unseen::MODEL_OFF {
            warnings.push(format!(
                "block {}: no whole-crop estimate ({})",
                r.block_id, r.unseen.note
            ));
        }
    }
    warnings
}

/// Where the detection takes each block's points from after the read: the clip's blocks, each
/// taken out (and freed after its detection) when a worker starts it, with its spilled points
/// when there is a spill store; the red points too close to the local ground (when its raster
/// was built) are dropped then, and counted.
struct BlockSource<'a> {
    /// What stayed in memory of each block (taken when loaded).
    slots: Vec<std::sync::Mutex<BlockPoints>>,
    /// Each block's index in the spill store (its index among all the polygons).
    store_index: &'a [usize],
    spill: Option<&'a spill::SpillStore>,
    /// The local ground of the raster built in the clipping pass, one height per cell.
    low: Option<GroundSurface>,
    min_height_m: f64,
    /// Red points of each block in all (spilled and in memory), before the local-ground test.
    sizes: Vec<usize>,
    /// Red points kept, and dropped by the local-ground test, over the loaded blocks.
    red: std::sync::atomic::AtomicU64,
    red_low: std::sync::atomic::AtomicU64,
}

impl<'a> BlockSource<'a> {
    fn new(
        clipped: &mut ClipOutput,
        store_index: &'a [usize],
        spill: Option<&'a spill::SpillStore>,
        min_height_m: f64,
    ) -> Self {
        let blocks = std::mem::take(&mut clipped.blocks);
        let sizes = blocks
            .iter()
            .zip(store_index)
            .map(|(b, &i)| spill.map_or(b.red.len(), |s| s.red_points(i, b)))
            .collect();
        BlockSource {
            slots: blocks.into_iter().map(std::sync::Mutex::new).collect(),
            store_index,
            spill,
            low: clipped.low.take().map(|r| GroundSurface::of(&r)),
            min_height_m,
            sizes,
            red: Default::default(),
            red_low: Default::default(),
        }
    }

    /// Block `k`'s points (once: its slot is emptied).
    fn load(&self, k: usize) -> Result<BlockPoints> {
        use std::sync::atomic::Ordering::Relaxed;
        let rest = std::mem::take(&mut *self.slots[k].lock().unwrap_or_else(|e| e.into_inner()));
        let mut b = match self.spill {
            Some(s) => s.load(self.store_index[k], rest)?,
            None => rest,
        };
        if let Some(low) = &self.low {
            let dropped = drop_low_points(&mut b, low, self.min_height_m);
            self.red_low.fetch_add(dropped as u64, Relaxed);
        }
        self.red.fetch_add(b.red.len() as u64, Relaxed);
        Ok(b)
    }
}

/// Counts the points of each kind that the clip saw (the red ones are counted when the blocks
/// are loaded for detection: [`BlockSource`]).
fn count_points(clipped: &ClipOutput) -> ClipCounts {
    ClipCounts {
        points_read: clipped.points_read,
        points_invalid: clipped.points_invalid,
        points_ground: clipped
            .ground
            .map(|g| g.ground + g.below_ground)
            .unwrap_or(0),
        points_outside: clipped.points_outside,
        points_in_overlaps: clipped.points_in_overlaps,
        points_in_blocks: clipped.blocks.iter().map(|b| b.points_in_block).sum(),
        red_points: 0,
        red_points_low: 0,
    }
}

/// Runs the whole pipeline (no output written). `ground_progress` hears the ground filter's
/// passes; `clip_progress` gets the points read so far;
/// `block_progress` is called once per finished block with the number of blocks.
pub fn process(
    cloud: &Path,
    blocks_path: &Path,
    cfg: &Config,
    opts: &ProcessOptions,
    ground_progress: &dyn orchard_core::progress::Progress,
    clip_progress: &(dyn Fn(u64) + Sync),
    block_progress: &(dyn Fn(usize) + Sync),
) -> Result<Processed> {
    // Warnings gathered before a refusal often explain it: the error carries them.
    let mut warnings = Vec::new();
    let progress = (ground_progress, clip_progress, block_progress);
    run_pipeline(cloud, blocks_path, cfg, opts, progress, &mut warnings)
        .map_err(|e| e.after_warnings(warnings))
}

/// The listeners of [`process`]'s progress: ground passes, points read, finished blocks.
type ProgressSinks<'a> = (
    &'a dyn orchard_core::progress::Progress,
    &'a (dyn Fn(u64) + Sync),
    &'a (dyn Fn(usize) + Sync),
);

/// [`process`]'s stages, each warning pushed to `warnings` as it arises.
fn run_pipeline(
    cloud: &Path,
    blocks_path: &Path,
    cfg: &Config,
    opts: &ProcessOptions,
    (ground_progress, clip_progress, block_progress): ProgressSinks,
    warnings: &mut Vec<String>,
) -> Result<Processed> {
    let t0 = Instant::now();
    check_settings(cfg, opts)?;
    let mut timings = Timings::default();
    let (all_blocks, read_warnings, reprojection) = read_blocks_matching(cloud, blocks_path, cfg)?;
    warnings.extend(read_warnings);
    let selected = all_blocks.select(&opts.only_blocks)?;
    let blocks = all_blocks.subset(&selected);
    let densities = check_cultivars(&blocks, &cfg.yields)?;
    timings.read_blocks = t0.elapsed().as_secs_f64();

    let t = Instant::now();
    let model = if opts.ground {
        let m = orchard_uav::ground::build_ground_model(cloud, &cfg.ground, ground_progress)?;
        warnings.extend(m.warnings.iter().map(|w| format!("ground filter: {w}")));
        Some(m)
    } else {
        None
    };
    timings.ground = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let store = match cfg.process.budget_bytes() {
        Some(budget) => {
            let parent = opts.spill_dir.clone().unwrap_or_else(std::env::temp_dir);
            Some(spill::SpillStore::create(
                &parent,
                all_blocks.blocks.len(),
                budget,
            )?)
        }
        None => None,
    };
    let low_cell = opts.local_ground.then_some(cfg.local_ground.cell_m);
    // Every polygon clips (and feeds the local ground raster), so a block's points and ground
    // are the same whichever blocks were asked for.
    let stages = ClipStages {
        ground: model.as_ref(),
        low_cell_m: low_cell,
        // the unseen-crop model uses at most `max_points` of a block's sample
        canopy_cap: if cfg.unseen.enabled {
            cfg.unseen.max_points
        } else {
            0
        },
        // the detector's saturation test uses the red (and near-red) points' colour
        red_colour: cfg.detect.saturation.share > 0.0,
        // the detector's growth passes use the near-red points' coordinates
        near_red: cfg.detect.grow.enabled.then_some(&cfg.detect.grow),
        // a run limited to some blocks keeps the red points and samples of those alone
        kept: (!opts.only_blocks.is_empty()).then_some(selected.as_slice()),
        // beyond the memory budget, held points go to temporary files
        spill: store.as_ref().map(|s| s as &dyn orchard_uav::clip::Spill),
    };
    // A COPC input: only the octree nodes over the selected blocks (and the local ground's
    // reach around them) are read.
    let areas =
        (!opts.only_blocks.is_empty()).then(|| block_areas(&blocks, local_ground_margin(low_cell)));
    let mut clipped = clip_cloud_with(
        cloud,
        &all_blocks,
        &cfg.colour,
        &stages,
        areas.as_deref(),
        clip_progress,
    )?;
    timings.clip = t.elapsed().as_secs_f64();
    clipped.keep_blocks(&selected);
    let mut counts = count_points(&clipped);
    warnings.extend(clipped.cloud.warnings.iter().cloned());
    check_usable_points(cloud, &counts)?;
    let units = check_metric(
        &clipped.cloud,
        &clipped.cloud_bounds,
        blocks.crs.as_ref(),
        opts.cloud_units,
    )?;

    let t = Instant::now();
    let min_height = cfg.local_ground.min_height_m;
    let source = BlockSource::new(&mut clipped, &selected, store.as_ref(), min_height);
    let (results, unseen_seconds) =
        detect_and_estimate(&blocks, &source, &densities, cfg, block_progress)?;
    counts.red_points = source.red.into_inner();
    counts.red_points_low = source.red_low.into_inner();
    warnings.extend(clip_warnings(&counts));
    let spilled = store.as_ref().map(|s| s.summary()).unwrap_or_default();
    drop(store);
    timings.detect = t.elapsed().as_secs_f64();
    timings.detect_block_sum = results.iter().map(|r| r.seconds).sum();
    timings.unseen = unseen_seconds;
    warnings.extend(block_warnings(&results));
    timings.total = t0.elapsed().as_secs_f64();
    Ok(Processed {
        cloud: clipped.cloud,
        blocks,
        results,
        counts,
        timings,
        warnings: std::mem::take(warnings),
        seed: cfg.run.seed,
        ground_filter: opts.ground,
        ground_mode: opts.ground_mode().to_string(),
        all_block_ids: all_blocks.blocks.iter().map(|b| b.id.clone()).collect(),
        units,
        reprojection,
        spilled,
    })
}

/// Reads the block polygons, reprojected to the cloud's CRS when theirs differs (the cloud's
/// header is read only when the polygons state a CRS).
pub fn read_blocks_matching(
    cloud: &Path,
    blocks_path: &Path,
    cfg: &Config,
) -> Result<(
    BlockSet,
    Vec<String>,
    Option<orchard_core::reproject::Reprojection>,
)> {
    let (mut set, mut warnings) = read_blocks(blocks_path, &cfg.blocks)?;
    if set.crs.is_none() {
        return Ok((set, warnings, None));
    }
    let reprojected = orchard_io::CloudReader::open(cloud).and_then(|reader| {
        orchard_core::reproject::reproject_blocks(&mut set, reader.info().crs.as_ref())
    });
    let reprojected = match reprojected {
        Ok(r) => r,
        Err(e) => return Err(e.after_warnings(warnings)),
    };
    let done = orchard_io::polygons::describe_reprojection(blocks_path, reprojected, &mut warnings);
    Ok((set, warnings, done))
}

/// Checks the settings the run uses (the ground filters' only when they are on).
fn check_settings(cfg: &Config, opts: &ProcessOptions) -> Result<()> {
    cfg.detect.check()?;
    cfg.yields.check()?;
    cfg.colour.check()?;
    cfg.unseen.check()?;
    if opts.ground {
        cfg.ground.check()?;
    }
    if opts.local_ground {
        cfg.local_ground.check()?;
    }
    Ok(())
}

/// The warnings the clip counts call for: invalid points, no red point in the blocks, points
/// in overlapping blocks.
fn clip_warnings(counts: &ClipCounts) -> Vec<String> {
    let mut warnings = Vec::new();
    if counts.points_invalid > 0 {
        warnings.push(format!(
            "dropped {} point(s) with NaN or infinite coordinates",
            counts.points_invalid
        ));
    }
    if counts.points_in_blocks > 0 && counts.red_points == 0 {
        warnings.push(format!(
            "none of the {} point(s) inside the blocks is red, so every yield is 0: check the cloud's colours (`orchard info --check`; all-black colour means the file stores none)",
            counts.points_in_blocks
        ));
    }
    if counts.points_in_overlaps > 0 {
        warnings.push(format!(
            "{} point(s) fall in two or more overlapping block polygons; each was counted in the first block (file order) only",
            counts.points_in_overlaps
        ));
    }
    warnings
}

/// Drops the red points of `block` that lie less than `min_height_m` above the local ground of
/// `low`; returns how many were dropped.
fn drop_low_points(block: &mut BlockPoints, low: &GroundSurface, min_height_m: f64) -> usize {
    drop_low(&mut block.near, low, min_height_m);
    drop_low(&mut block.red, low, min_height_m)
}

/// Drops the points of `red` less than `min_height_m` above the local ground of `low`; returns
/// how many were dropped.
fn drop_low(red: &mut PointChunk, low: &GroundSurface, min_height_m: f64) -> usize {
    let n = red.len();
    let mut w = 0;
    for i in 0..n {
        if low.is_ground(red.x[i], red.y[i], red.z[i], min_height_m) {
            continue;
        }
        red.x[w] = red.x[i];
        red.y[w] = red.y[i];
        red.z[w] = red.z[i];
        if let Some(c) = red.rgb.get(i).copied() {
            red.rgb[w] = c;
        }
        w += 1;
    }
    red.x.truncate(w);
    red.y.truncate(w);
    red.z.truncate(w);
    red.rgb.truncate(w.min(red.rgb.len()));
    n - w
}

//! `sweep`: the detection over a grid of parameter settings, scored against a reference, as
//! Hobart et al. chose eps = 1.5 cm and minPts = 6 from 15 combinations (their Fig. 4).
//!
//! # Work is shared, not repeated
//! Settings are grouped by what the read stage depends on: the red filter (`colour.*`), the
//! polygon columns (`blocks.*`), the near-red band of the growth (`detect.grow.hue_max` and
//! `near_saturation_min`, when it is on) and, with the ground filter, `ground.*`. Each group's cloud is
//! read, (ground-filtered,) clipped and colour-filtered once ([`orchard_uav::clip::clip_cloud`]) and
//! its red points held in memory while all its settings run in parallel (rayon, settings ×
//! blocks), each through the very function `process` uses
//! ([`crate::process::detect_blocks`]) with the setting's own seed. So a sweep's row is exactly
//! what `process` gives with that setting alone, whatever the thread count.
//!
//! The detector builds its DBSCAN cell grid per pass inside [`orchard_uav::detect::detect_block`]
//! (cells of eps/√3, so it depends on the setting's eps, and after the first pass on the points
//! the setting's fits removed); a setting shares the clipped points with the others but not
//! the grid.
//!
//! # Checked before any work
//! The grid (names, empty lists, every setting's values through the stages' `check()`), the
//! reference (its blocks must be in the polygons; see [`objective`]), `--only-blocks` (ids must
//! be in the polygons), the objective (computable from this reference), the cultivars of the
//! swept blocks, and the output files ([`write::OUTPUTS`], refused without `force`).
//!
//! `--only-blocks` limits detection to some blocks; clipping still uses every polygon, so a point
//! in two overlapping polygons goes where `process` would put it.

pub mod grid;
pub mod objective;
pub mod plot;
pub mod write;

use crate::config::Config;
use crate::evaluate::{evaluate, BlockEstimate, DetectedApple};
use crate::process::{check_cultivars, detect_blocks};
pub use grid::{Grid, Setting};
pub use objective::{Errors, Objective, Reference, TruthScores};
use orchard_core::blocks::BlockColumns;
use orchard_core::blocks::BlockSet;
use orchard_core::{Error, Result};
use orchard_uav::clip::{clip_cloud_with, BlockPoints, ClipStages};
use rayon::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Options of a sweep that are not config parameters.
#[derive(Debug, Clone, Default)]
pub struct SweepOptions {
    /// Run the cloth simulation ground filter before clipping (as `process --ground csf`).
    pub ground: bool,
    /// Limit detection to these block ids (empty: every block).
    pub only_blocks: Vec<String>,
    /// The objective; `None`: the default for the reference ([`Objective::default_for`]).
    pub objective: Option<Objective>,
    /// The unit of the cloud's coordinates when its CRS is wrong or silent (`--cloud-units`);
    /// clouds in feet or degrees are refused ([`crate::process::check_metric`]).
    pub cloud_units: Option<orchard_core::crs::LinearUnit>,
}

/// One clip group: settings that share the read stage.
#[derive(Debug, Clone)]
pub struct Group {
    /// Indices of its settings.
    pub settings: Vec<usize>,
    /// Index into [`Plan::block_sets`].
    pub block_set: usize,
}

/// The polygons read with one `blocks.*` column setting.
#[derive(Debug, Clone)]
pub struct PlannedBlocks {
    /// The column setting.
    pub columns: BlockColumns,
    /// All blocks of the file.
    pub blocks: BlockSet,
    /// Indices of the swept blocks (all, or the `--only-blocks` ones, in file order).
    pub selected: Vec<usize>,
    /// Warnings from reading the polygons.
    pub warnings: Vec<String>,
}

/// Everything checked and prepared before the cloud is read.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The cloud.
    pub cloud: PathBuf,
    /// The polygon file.
    pub blocks_path: PathBuf,
    /// The grid.
    pub grid: Grid,
    /// Every setting, checked.
    pub settings: Vec<Setting>,
    /// Per setting, the densities (kg/m³) of the selected blocks of its block set.
    pub densities: Vec<Vec<f64>>,
    /// Polygons, one entry per distinct `blocks.*` setting.
    pub block_sets: Vec<PlannedBlocks>,
    /// Clip groups, in order of their first setting.
    pub groups: Vec<Group>,
    /// The reference.
    pub reference: Reference,
    /// The objective.
    pub objective: Objective,
    /// Options.
    pub options: SweepOptions,
}

/// One block's estimate under one setting.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BlockSummary {
    /// Block id.
    pub block_id: String,
    /// Detected apples.
    pub apples: usize,
    /// Estimated mass, kg.
    pub mass_kg: f64,
    /// Red points of the block.
    pub red_points: usize,
}

/// What one setting gave.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SettingResult {
    /// The setting's index in the grid.
    pub index: usize,
    /// Its parameter values (grid order).
    #[serde(skip)]
    pub values: Vec<toml::Value>,
    /// Per swept block, in block order.
    pub blocks: Vec<BlockSummary>,
    /// Σ apples over the swept blocks.
    pub total_apples: usize,
    /// Σ mass over the swept blocks, kg.
    pub total_mass_kg: f64,
    /// Apple-count errors against the reference.
    pub apples: Errors,
    /// Mass errors against the reference, kg.
    pub mass: Errors,
    /// Scores against the synthetic truth (`--truth` only).
    pub truth: Option<TruthScores>,
    /// The objective's value (None when it cannot be computed for this setting).
    pub objective: Option<f64>,
    /// Blocks flagged as doubled clouds under this setting.
    pub doubled_blocks: usize,
}

/// Wall times, seconds.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct SweepTimings {
    /// Checks and reading the polygons.
    pub plan: f64,
    /// Ground filter model building (all groups).
    pub ground: f64,
    /// Reading + clipping + colour filtering (all groups).
    pub clip: f64,
    /// Detection + yield + scoring over all settings.
    pub detect: f64,
    /// Writing outputs (filled by the writer).
    pub write: f64,
    /// Whole sweep.
    pub total: f64,
}

/// The outcome of a sweep.
#[derive(Debug, Clone)]
pub struct Swept {
    /// The plan it ran.
    pub plan: Plan,
    /// One result per setting, in grid order.
    pub results: Vec<SettingResult>,
    /// Index of the best setting (None when no setting's objective could be computed).
    pub best: Option<usize>,
    /// Things the user should know.
    pub warnings: Vec<String>,
    /// Stage times.
    pub timings: SweepTimings,
    /// Points read per group (one read per group).
    pub reads: usize,
}

fn group_key(cfg: &Config, ground: bool) -> String {
    let g = if ground {
        serde_json::to_string(&cfg.ground).unwrap_or_default()
    } else {
        String::new()
    };
    // the growth's near-red band decides which non-red points the clip keeps
    let grow = &cfg.detect.grow;
    let near = if grow.enabled {
        format!("{}|{}", grow.hue_max, grow.near_saturation_min)
    } else {
        String::new()
    };
    format!(
        "{}|{}|{g}|{near}",
        serde_json::to_string(&cfg.colour).unwrap_or_default(),
        serde_json::to_string(&cfg.blocks).unwrap_or_default()
    )
}

/// Checks everything and reads the polygons; no point is read (see the module docs).
pub fn plan(
    cloud: &Path,
    blocks_path: &Path,
    grid: &Grid,
    base: &Config,
    reference: Reference,
    options: SweepOptions,
) -> Result<Plan> {
    let settings = grid.settings(base, options.ground)?;
    // Polygons per distinct column setting.
    let mut block_sets: Vec<PlannedBlocks> = Vec::new();
    let mut set_of = Vec::with_capacity(settings.len());
    for s in &settings {
        let k = match block_sets.iter().position(|b| b.columns == s.config.blocks) {
            Some(k) => k,
            None => {
                let (blocks, warnings, _) =
                    crate::process::read_blocks_matching(cloud, blocks_path, &s.config)?;
                let ids: Vec<String> = blocks.blocks.iter().map(|b| b.id.clone()).collect();
                let selected = blocks.select(&options.only_blocks)?;
                reference.check_blocks(&ids, blocks_path)?;
                block_sets.push(PlannedBlocks {
                    columns: s.config.blocks.clone(),
                    blocks,
                    selected,
                    warnings,
                });
                block_sets.len() - 1
            }
        };
        set_of.push(k);
    }
    // Densities of the swept blocks, per setting.
    let mut densities = Vec::with_capacity(settings.len());
    for (s, &k) in settings.iter().zip(&set_of) {
        let sub = block_sets[k].blocks.subset(&block_sets[k].selected);
        densities.push(check_cultivars(&sub, &s.config.yields)?);
    }
    // The objective must be computable over the swept blocks.
    let swept: Vec<String> = block_sets[0]
        .selected
        .iter()
        .map(|&i| block_sets[0].blocks.blocks[i].id.clone())
        .collect();
    let (n_apples, n_mass) = reference
        .blocks
        .iter()
        .filter(|b| swept.contains(&b.block_id))
        .fold((0, 0), |(a, m), b| {
            (
                a + b.apples.is_some() as usize,
                m + b.mass_kg.is_some() as usize,
            )
        });
    if n_apples + n_mass == 0 {
        return Err(Error::Mismatch(format!(
            "the reference {} has no value for any of the swept blocks ({})",
            reference.path.display(),
            orchard_core::blocks::id_list(&swept)
        )));
    }
    let objective = options
        .objective
        .unwrap_or_else(|| Objective::default_for(&reference, n_mass));
    objective.check(&reference, n_apples, n_mass)?;
    // Clip groups.
    let mut groups: Vec<(String, Group)> = Vec::new();
    for (i, s) in settings.iter().enumerate() {
        let key = group_key(&s.config, options.ground);
        match groups.iter_mut().find(|(k, _)| *k == key) {
            Some((_, g)) => g.settings.push(i),
            None => groups.push((
                key,
                Group {
                    settings: vec![i],
                    block_set: set_of[i],
                },
            )),
        }
    }
    Ok(Plan {
        cloud: cloud.to_path_buf(),
        blocks_path: blocks_path.to_path_buf(),
        grid: grid.clone(),
        settings,
        densities,
        block_sets,
        groups: groups.into_iter().map(|(_, g)| g).collect(),
        reference,
        objective,
        options,
    })
}

/// Progress callbacks of [`run`].
pub struct Progress<'a> {
    /// A group's read starts: (group number from 0, groups).
    pub group: &'a (dyn Fn(usize, usize) + Sync),
    /// Points read so far in the current group.
    pub points: &'a (dyn Fn(u64) + Sync),
    /// One block of one setting finished.
    pub block: &'a (dyn Fn() + Sync),
    /// The ground filter's passes.
    pub ground: &'a dyn orchard_core::progress::Progress,
}

/// Runs a planned sweep (no output written).
pub fn run(plan: Plan, progress: &Progress) -> Result<Swept> {
    let t0 = Instant::now();
    // Warnings gathered before a refusal often explain it: the error carries them.
    let mut warnings: Vec<String> = plan
        .block_sets
        .iter()
        .flat_map(|b| b.warnings.iter().cloned())
        .collect();
    let (results, mut timings) = match run_settings(&plan, progress, &mut warnings) {
        Ok(r) => r,
        Err(e) => return Err(e.after_warnings(warnings)),
    };
    let values: Vec<Option<f64>> = results.iter().map(|r| r.objective).collect();
    let best = objective::best_index(plan.objective, &values);
    if best.is_none() {
        warnings.push(format!(
            "no setting gave a value for the objective `{}`; best.toml is not written",
            plan.objective.name()
        ));
    }
    let doubled: usize = results.iter().filter(|r| r.doubled_blocks > 0).count();
    if doubled > 0 {
        warnings.push(format!(
            "{doubled} setting(s) flagged blocks as doubled clouds (two shifted copies of the surface); their counts are unreliable"
        ));
    }
    timings.total = t0.elapsed().as_secs_f64();
    let reads = plan.groups.len();
    Ok(Swept {
        plan,
        results,
        best,
        warnings,
        timings,
        reads,
    })
}

/// Every setting of `plan`, group by group (one read of the cloud per group), in setting
/// order; warnings pushed to `warnings` as they arise.
fn run_settings(
    plan: &Plan,
    progress: &Progress,
    warnings: &mut Vec<String>,
) -> Result<(Vec<SettingResult>, SweepTimings)> {
    let mut timings = SweepTimings::default();
    let mut results: Vec<Option<SettingResult>> = vec![None; plan.settings.len()];
    for (gi, g) in plan.groups.iter().enumerate() {
        (progress.group)(gi, plan.groups.len());
        let first = &plan.settings[g.settings[0]].config;
        let pb = &plan.block_sets[g.block_set];
        let t = Instant::now();
        let model = if plan.options.ground {
            let m = orchard_uav::ground::build_ground_model(
                &plan.cloud,
                &first.ground,
                progress.ground,
            )?;
            warnings.extend(m.warnings.iter().map(|w| format!("ground filter: {w}")));
            Some(m)
        } else {
            None
        };
        timings.ground += t.elapsed().as_secs_f64();
        let t = Instant::now();
        // the group's settings share the near-red band (`group_key`), and keep the red points'
        // colour for the saturation test of those that run it
        // A sweep of some blocks (`--only-blocks`) holds the red points of those alone and
        // reads only their octree nodes of a COPC; every polygon still clips, so a point in
        // two overlapping polygons goes to the same block as in a sweep of all.
        let limited = !plan.options.only_blocks.is_empty();
        let stages = ClipStages {
            ground: model.as_ref(),
            near_red: first.detect.grow.enabled.then_some(&first.detect.grow),
            kept: limited.then_some(pb.selected.as_slice()),
            ..Default::default()
        };
        let areas =
            limited.then(|| orchard_uav::clip::block_areas(&pb.blocks.subset(&pb.selected), 0.0));
        let clipped = clip_cloud_with(
            &plan.cloud,
            &pb.blocks,
            &first.colour,
            &stages,
            areas.as_deref(),
            progress.points,
        )?;
        drop(model);
        timings.clip += t.elapsed().as_secs_f64();
        if gi == 0 {
            crate::process::check_metric(
                &clipped.cloud,
                &clipped.cloud_bounds,
                pb.blocks.crs.as_ref(),
                plan.options.cloud_units,
            )?;
        }
        if clipped.points_invalid > 0 && gi == 0 {
            warnings.push(format!(
                "dropped {} point(s) with NaN or infinite coordinates",
                clipped.points_invalid
            ));
        }
        let sub = pb.blocks.subset(&pb.selected);
        let mut all = clipped.blocks;
        let points: Vec<BlockPoints> = pb
            .selected
            .iter()
            .map(|&i| std::mem::take(&mut all[i]))
            .collect();
        drop(all);
        let ids: Vec<String> = sub.blocks.iter().map(|b| b.id.clone()).collect();
        let truth = plan.reference.truth_for(&ids);
        let t = Instant::now();
        let done: Vec<SettingResult> = g
            .settings
            .par_iter()
            .map(|&si| {
                let s = &plan.settings[si];
                let r = detect_blocks(
                    &sub,
                    &points,
                    &plan.densities[si],
                    &s.config.detect,
                    s.config.run.seed,
                    &|_total| (progress.block)(),
                )?;
                Ok(score(s, &r, plan, truth.as_ref()))
            })
            .collect::<Result<_>>()?;
        timings.detect += t.elapsed().as_secs_f64();
        for r in done {
            let i = r.index;
            results[i] = Some(r);
        }
    }
    let results: Vec<SettingResult> = results.into_iter().flatten().collect();
    if results.len() != plan.settings.len() {
        return Err(Error::Numeric("a sweep setting produced no result".into()));
    }
    Ok((results, timings))
}

fn score(
    s: &Setting,
    r: &[crate::process::BlockResult],
    plan: &Plan,
    truth: Option<&crate::evaluate::Truth>,
) -> SettingResult {
    let blocks: Vec<BlockSummary> = r
        .iter()
        .map(|b| BlockSummary {
            block_id: b.block_id.clone(),
            apples: b.yields.apples,
            mass_kg: b.yields.mass_kg,
            red_points: b.red_points,
        })
        .collect();
    let (mut ea, mut ra, mut em, mut rm) = (vec![], vec![], vec![], vec![]);
    for rb in &plan.reference.blocks {
        let Some(b) = blocks.iter().find(|b| b.block_id == rb.block_id) else {
            continue;
        };
        if let Some(a) = rb.apples {
            ea.push(b.apples as f64);
            ra.push(a);
        }
        if let Some(m) = rb.mass_kg {
            em.push(b.mass_kg);
            rm.push(m);
        }
    }
    let apples = Errors::new(&ea, &ra);
    let mass = Errors::new(&em, &rm);
    let truth = truth.map(|t| {
        let detected: Vec<DetectedApple> = r
            .iter()
            .flat_map(|b| {
                b.detection
                    .apples
                    .iter()
                    .enumerate()
                    .map(move |(k, a)| DetectedApple {
                        apple_id: format!("{}-{k}", b.block_id),
                        block_id: b.block_id.clone(),
                        x: a.centre[0],
                        y: a.centre[1],
                        z: a.centre[2],
                        radius_m: a.radius,
                    })
            })
            .collect();
        let est: Vec<BlockEstimate> = blocks
            .iter()
            .map(|b| BlockEstimate {
                block_id: b.block_id.clone(),
                apples: b.apples as f64,
                mass_kg: b.mass_kg,
            })
            .collect();
        TruthScores::from_evaluation(&evaluate(t, &detected, Some(&est)))
    });
    let objective = objective::objective_value(plan.objective, &apples, &mass, truth.as_ref());
    SettingResult {
        index: s.index,
        values: s.values.clone(),
        total_apples: blocks.iter().map(|b| b.apples).sum(),
        total_mass_kg: blocks.iter().map(|b| b.mass_kg).sum(),
        blocks,
        apples,
        mass,
        truth,
        objective,
        doubled_blocks: r.iter().filter(|b| b.detection.doubling.suspected).count(),
    }
}

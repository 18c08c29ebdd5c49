//! Synthetic apple orchards with ground truth, as a UAV photogrammetric dense cloud would show
//! them (the scene of Hobart et al., Drones 2025, 9, 60).
//!
//! # The scene
//! Rows 5 m apart run at an angle to the UTM grid (EPSG:25833, eastings ≈ 363 000, northings
//! ≈ 5 815 000). Each row is a continuous fruit wall (hedge ≈ 1 m wide, ≈ 3 m high) of trees
//! 0.75 m apart, cut into blocks of 8 trees; between two blocks one tree position is left without
//! fruit (a buffer tree, sometimes a crabapple pollinator). Ground is sloped and undulating
//! (heights ≈ 35–38 m): grass alleys with bare wheel tracks, a bare herbicide strip under the
//! trees, patches of reddish-brown soil.
//!
//! Every block and row piece is a *tile* (the block plus its buffer position, 6.75 m × 5 m),
//! generated independently from a seed mixed from the run seed and the tile id, so the result does
//! not depend on the number of threads ([`rayon`] over tiles).
//!
//! # What a camera sees
//! Leaves are a random medium: a leaf density field (3D value noise on a 5 cm lattice, scaled by
//! the block's leafiness) inside the hedge. A surface point of an apple gets a point when it is seen
//! from at least two of the 18 oblique view directions (two alleys × 3 elevations × 3 azimuths;
//! the cameras' directions, not positions): for each direction the ray towards the camera must
//! face away from the apple's surface, miss every other fruit, collect a leaf optical depth
//! below 1 on its way out of the hedge, and clear the neighbouring row's hedge (a wall of the
//! nominal canopy height; edge rows have one open alley). Leaf points are the first leaf hit of inward rays from the
//! hedge surface (depth where the optical depth passes an exponential variate), wood points where
//! such a ray reaches the central leader, and nothing where the ray would hit a fruit first
//! (the fruit's own points come from its sampling). So apples at the outside show a large cap,
//! apples deep in the canopy a small patch or nothing, and leafy or badly reconstructed blocks
//! show less of their crop.
//!
//! # Blocks differ
//! Per block (seeded): apple surface point density 1–4 points/cm² (all other surfaces scale with
//! it), position noise sd 2–4 mm (Gaussian, truncated at 4 sd), leafiness, target yield
//! 30–170 kg, cultivar (Gala / Jonaprince alternating from block to block), a crabapple pollinator
//! in some buffer positions or in the block itself.
//!
//! # Truth
//! See [`output`] for the files. Per-point labels ([`labels`]) go to `labels.bin` (u32 per point,
//! cloud order), never into the LAS classification.

pub mod hard;
pub mod labels;
pub mod noise;
pub mod occlusion;
pub mod output;
pub mod preview;
pub mod scene;
pub mod tile;

use orchard_core::{check, Error, Result};
use serde::{Deserialize, Serialize};

/// A named scene size.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// One block (one row × 1 block of 8 trees).
    Tiny,
    /// Two blocks in one row.
    Small,
    /// One row of 14 blocks (≈ 6–10 M points).
    Medium,
    /// Four rows of 14 blocks, the paper's orchard.
    Paper,
}

impl std::str::FromStr for Preset {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.to_ascii_lowercase().as_str() {
            "tiny" => Ok(Preset::Tiny),
            "small" => Ok(Preset::Small),
            "medium" => Ok(Preset::Medium),
            "paper" => Ok(Preset::Paper),
            other => Err(Error::param(
                "preset",
                format!("unknown preset `{other}`; known: tiny, small, medium, paper"),
            )),
        }
    }
}

/// Cultivar of a block: name, fruit radius distribution, flesh density.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CultivarSpec {
    /// Name as written into the block attributes (matched against the yield densities).
    pub name: String,
    /// Mean fruit radius, metres.
    pub radius_mean_m: f64,
    /// Standard deviation of the fruit radius, metres.
    pub radius_sd_m: f64,
    /// Fruit density, kg/m³ (Hobart et al.: Gala 1459.73, Jonaprince 1465.39).
    pub density_kg_m3: f64,
}

/// Every parameter of a synthetic orchard. Lengths in metres, densities in points per cm².
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SynthParams {
    /// Run seed; every tile mixes it with its own id.
    pub seed: u64,
    /// Number of tree rows.
    pub rows: usize,
    /// Blocks per row.
    pub blocks_per_row: usize,
    /// Trees per block.
    pub trees_per_block: usize,
    /// Distance between rows, metres.
    pub row_spacing_m: f64,
    /// Distance between trees in a row, metres.
    pub tree_spacing_m: f64,
    /// Hedge half-width at its widest, metres.
    pub hedge_half_width_m: f64,
    /// Height of the bottom of the canopy above ground, metres.
    pub canopy_bottom_m: f64,
    /// Height of the top of the canopy above ground, metres.
    pub canopy_top_m: f64,
    /// Row direction, radians anticlockwise from east.
    pub row_angle_rad: f64,
    /// Easting of the scene origin (first tree position of row 1), metres.
    pub origin_e: f64,
    /// Northing of the scene origin, metres.
    pub origin_n: f64,
    /// Ground height at the origin, metres.
    pub ground_z0: f64,
    /// Apple surface point density range over blocks, points/cm² (sampled per block).
    pub apple_density_per_cm2: [f64; 2],
    /// Leaf surface density as a multiple of the block's apple density.
    pub leaf_density_factor: f64,
    /// Ground density as a multiple of the block's apple density.
    pub ground_density_factor: f64,
    /// Position noise sd range over blocks, metres.
    pub noise_sd_m: [f64; 2],
    /// Leaf extinction range over blocks (mean leaf optical depth per metre of canopy).
    pub leafiness_per_m: [f64; 2],
    /// Target block yield range, kg (sampled per block).
    pub block_yield_kg: [f64; 2],
    /// Probability that an apple starts a clump of 2–4 touching apples.
    pub clump_probability: f64,
    /// Share of points turned into outliers (displaced 2–15 cm).
    pub outlier_fraction: f64,
    /// Probability that a buffer position holds a crabapple pollinator.
    pub pollinator_probability: f64,
    /// Crabapple fruit radius mean, metres.
    pub crabapple_radius_m: f64,
    /// Fallen apples per block on the ground (maximum; 0 to this many).
    pub fallen_apples_max: usize,
    /// Cultivars, assigned to blocks in turn.
    pub cultivars: Vec<CultivarSpec>,
    /// Relative sd of the per-apple flesh density (harvest mass scatter).
    pub density_scatter: f64,
    /// The paper's failed flight: superimpose a copy of part of the cloud shifted by this
    /// distance, metres (None = off).
    pub double_shift_m: Option<f64>,
    /// Share of tiles that get the shifted copy when `double_shift_m` is set.
    pub double_shift_fraction: f64,
    /// Immature colour, low sun and wind smear of the fruit (all off by default; see [`hard`]).
    pub flight: hard::FlightEffects,

    /// Per-block spread of leafiness and fruit depth, so blocks hide different shares of their
    /// crop (None = every block alike, the default scene).
    pub occlusion: Option<occlusion::OcclusionSpread>,
}

impl Default for SynthParams {
    fn default() -> Self {
        SynthParams {
            seed: 42,
            rows: 1,
            blocks_per_row: 2,
            trees_per_block: 8,
            row_spacing_m: 5.0,
            tree_spacing_m: 0.75,
            hedge_half_width_m: 0.5,
            canopy_bottom_m: 0.6,
            canopy_top_m: 3.0,
            row_angle_rad: 0.35,
            origin_e: 363_012.0,
            origin_n: 5_815_034.0,
            ground_z0: 35.6,
            apple_density_per_cm2: [1.0, 4.0],
            leaf_density_factor: 0.28,
            ground_density_factor: 0.2,
            noise_sd_m: [0.002, 0.004],
            leafiness_per_m: [12.0, 26.0],
            block_yield_kg: [30.0, 170.0],
            clump_probability: 0.2,
            outlier_fraction: 0.003,
            pollinator_probability: 0.4,
            crabapple_radius_m: 0.01,
            fallen_apples_max: 6,
            cultivars: vec![
                CultivarSpec {
                    name: "Gala".into(),
                    radius_mean_m: 0.036,
                    radius_sd_m: 0.004,
                    density_kg_m3: 1459.73,
                },
                CultivarSpec {
                    name: "Jonaprince".into(),
                    radius_mean_m: 0.040,
                    radius_sd_m: 0.004,
                    density_kg_m3: 1465.39,
                },
            ],
            density_scatter: 0.02,
            double_shift_m: None,
            double_shift_fraction: 0.5,
            flight: hard::FlightEffects::default(),

            occlusion: None,
        }
    }
}

impl SynthParams {
    /// The parameters of a preset (everything else default).
    pub fn preset(p: Preset) -> Self {
        let (rows, blocks) = match p {
            Preset::Tiny => (1, 1),
            Preset::Small => (1, 2),
            Preset::Medium => (1, 14),
            Preset::Paper => (4, 14),
        };
        SynthParams {
            rows,
            blocks_per_row: blocks,
            ..Default::default()
        }
    }

    /// The harder flight on top of these parameters: coarser (1.5–2.5 points/cm², spacing
    /// about 6–8 mm) and noisier (5–7 mm) reconstructions, leafier canopies, more outliers and
    /// fallen apples, and the [`hard::FlightEffects::hard`] colour, sun and wind effects with
    /// reddish-brown bark and low limbs as colour confounders.
    pub fn hard(self) -> Self {
        SynthParams {
            apple_density_per_cm2: [1.5, 2.5],
            noise_sd_m: [0.005, 0.007],
            leafiness_per_m: [20.0, 34.0],
            outlier_fraction: 0.006,
            fallen_apples_max: 12,
            flight: hard::FlightEffects::hard(),
            ..self
        }
    }

    /// Checks ranges; every message names the parameter.
    pub fn check(&self) -> Result<()> {
        self.flight.check()?;
        let (pos, nonneg) = (check::positive, check::non_negative);
        let range = |name: &str, r: [f64; 2], positive: bool| -> Result<()> {
            if !(r[0].is_finite() && r[1].is_finite())
                || r[0] > r[1]
                || r[0] < 0.0
                || (positive && r[0] <= 0.0)
            {
                return Err(Error::param(
                    name,
                    format!(
                        "must be an ordered range of {} numbers, got {r:?}",
                        if positive { "positive" } else { "non-negative" }
                    ),
                ));
            }
            Ok(())
        };
        if self.rows == 0 || self.blocks_per_row == 0 || self.trees_per_block == 0 {
            return Err(Error::param(
                "rows/blocks_per_row/trees_per_block",
                "must be at least 1",
            ));
        }
        if self.rows * self.blocks_per_row > 10_000 || self.trees_per_block > 1000 {
            return Err(Error::param(
                "rows/blocks_per_row",
                "scene too large (max 10 000 blocks, 1000 trees per block)",
            ));
        }
        pos("row_spacing_m", self.row_spacing_m)?;
        pos("tree_spacing_m", self.tree_spacing_m)?;
        pos("hedge_half_width_m", self.hedge_half_width_m)?;
        nonneg("canopy_bottom_m", self.canopy_bottom_m)?;
        if !(self.canopy_top_m.is_finite() && self.canopy_top_m > self.canopy_bottom_m + 0.5) {
            return Err(Error::param(
                "canopy_top_m",
                "must be at least 0.5 m above canopy_bottom_m",
            ));
        }
        if self.row_spacing_m < 2.0 * self.hedge_half_width_m + 1.0 {
            return Err(Error::param(
                "row_spacing_m",
                "rows must leave an alley of at least 1 m",
            ));
        }
        for (n, v) in [
            ("row_angle_rad", self.row_angle_rad),
            ("origin_e", self.origin_e),
            ("origin_n", self.origin_n),
            ("ground_z0", self.ground_z0),
        ] {
            if !v.is_finite() {
                return Err(Error::param(n, "must be finite"));
            }
        }
        range("apple_density_per_cm2", self.apple_density_per_cm2, true)?;
        if self.apple_density_per_cm2[1] > 50.0 {
            return Err(Error::param(
                "apple_density_per_cm2",
                "at most 50 points/cm²",
            ));
        }
        pos("leaf_density_factor", self.leaf_density_factor)?;
        pos("ground_density_factor", self.ground_density_factor)?;
        range("noise_sd_m", self.noise_sd_m, false)?;
        if self.noise_sd_m[1] > 0.05 {
            return Err(Error::param("noise_sd_m", "at most 0.05 m"));
        }
        range("leafiness_per_m", self.leafiness_per_m, false)?;
        range("block_yield_kg", self.block_yield_kg, false)?;
        if self.block_yield_kg[1] > 2000.0 {
            return Err(Error::param("block_yield_kg", "at most 2000 kg per block"));
        }
        for (n, v) in [
            ("clump_probability", self.clump_probability),
            ("outlier_fraction", self.outlier_fraction),
            ("pollinator_probability", self.pollinator_probability),
            ("double_shift_fraction", self.double_shift_fraction),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(Error::param(n, format!("must be in [0, 1], got {v}")));
            }
        }
        pos("crabapple_radius_m", self.crabapple_radius_m)?;
        nonneg("density_scatter", self.density_scatter)?;
        if self.cultivars.is_empty() {
            return Err(Error::param("cultivars", "at least one cultivar is needed"));
        }
        for c in &self.cultivars {
            pos("cultivars.radius_mean_m", c.radius_mean_m)?;
            nonneg("cultivars.radius_sd_m", c.radius_sd_m)?;
            pos("cultivars.density_kg_m3", c.density_kg_m3)?;
            if c.radius_mean_m > 0.1 {
                return Err(Error::param("cultivars.radius_mean_m", "at most 0.1 m"));
            }
        }
        if let Some(o) = &self.occlusion {
            o.check()?;
        }
        if let Some(s) = self.double_shift_m {
            if !(s.is_finite() && s > 0.0 && s <= 1.0) {
                return Err(Error::param(
                    "double_shift_m",
                    format!("must be in (0, 1] m, got {s}"),
                ));
            }
        }
        Ok(())
    }
}

/// Mixes a run seed with stable ids into a seed for one random stream (splitmix64).
pub use orchard_core::random::mix_seed_ids as mix_seed;

pub use output::{generate, write_orchard, HarvestRow, Orchard, TruthApple};

//! Ground filtering with the cloth simulation filter (CSF) of Zhang et al., "An Easy-to-Use
//! Airborne LiDAR Data Filtering Method Based on Cloth Simulation", Remote Sensing 2016, 8(6),
//! 501, streamed so that clouds larger than memory can be filtered.
//!
//! The method: turn the cloud upside down, drop a cloth of particles (one per grid node at
//! `resolution_m`) onto it under gravity, with internal springs whose stiffness is set by
//! `rigidness` (1 steep slopes, 2 relief, 3 flat), let particles that reach the inverted surface
//! stick, optionally pin gently sloping movable parts to the surface (slope post-processing),
//! and call every point within `class_threshold_m` of the cloth ground. The behaviour follows
//! the authors' C++ code (the `cloth-simulation-filter` Python package): same grid layout and
//! border, same rasterisation (nearest point to each particle), same Verlet step, spring table,
//! early stop (5 mm) and post-processing. See [`cloth`] for the simulation and [`raster`] for the
//! terrain under the cloth.
//!
//! Streaming: pass 1 reads the cloud once and keeps one height per particle ([`raster::Raster`]);
//! the cloth is simulated on that; pass 2 reads the cloud again and labels every point by its
//! height above the cloth ([`GroundModel::classify`]). Memory is proportional to the number of
//! particles, not points.
//!
//! Interpretation choices (documented because they are ours, not the paper's):
//! - **Units.** The reference's constants (gravity step, 5 mm early stop, 0.3 m slope step) are
//!   in the cloud's units. We simulate in metres: coordinates are multiplied by `unit_m` (1 for
//!   UTM; 0.3048 for a CRS in international feet), so the same parameters mean the same thing
//!   whatever the file's unit. All parameters are in metres.
//! - **Below ground.** Points more than `below_ground_m` under the cloth are
//!   [`PointClass::BelowGround`] (photogrammetric noise under the terrain, which the paper
//!   deleted by hand); `process` drops them with the ground. With the default
//!   (`below_ground_m = class_threshold_m`) every point is exactly one of ground, below, above.
//! - **Outside the cloth.** A point outside the cloth's grid (not one of the cloud the model was
//!   built from) has no ground height and is [`PointClass::AboveGround`].
//! - **Bounds.** The grid comes from the file header's bounds; if points fall outside them, pass 1
//!   is repeated on the bounds actually seen, with a warning.
//! - **Ground refinement** (`refine_threshold_m`, 0.2 m by default; not in the paper; 0 gives
//!   the paper's plain CSF, identical to CloudCompare's and the authors' package). With the
//!   0.5 m class threshold, plain CSF calls the lowest 0.5 m of every trunk and plant ground: on
//!   the synthetic orchards these trunk bases are nearly all of its errors (about 1.7 % of the
//!   points, spread evenly over 0–0.5 m above the cloth), while true ground lies within 0.1 m of
//!   the cloth. With the refinement on, pass 1 also keeps the highest point of every
//!   particle's cell; where that point is at least `class_threshold_m` above the cloth
//!   (something stands in the cell), points are ground only up to `refine_threshold_m` above
//!   the cloth (the band below the cloth is unchanged). Open cells keep the full band, so the
//!   refinement does not cost ground where the cloth follows rough terrain loosely. Points
//!   lost to ground this way can only become above-ground, never the reverse: no point is
//!   ground with the refinement that is not ground without it.

pub mod cloth;
pub mod local;
pub mod raster;
pub mod stream;
pub mod subset;

use orchard_core::{check, Error, Result};
use raster::{ClothGrid, Raster, RasterMode};
use serde::{Deserialize, Serialize};

pub use stream::{build_ground_model, label_las, raster_las, write_labelled_las};

/// Largest cloth we agree to build (particles); about 50 bytes each.
pub const MAX_PARTICLES: usize = 200_000_000;

/// Parameters of the cloth simulation filter; defaults are those of Hobart et al. (2025) in
/// CloudCompare: rigidness 2 ("relief"), slope processing on, cloth resolution 0.5 m, at most
/// 600 iterations, class threshold 0.5 m, time step 0.65.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CsfParams {
    /// Spacing of the cloth's particles, metres.
    pub resolution_m: f64,
    /// Cloth stiffness: 1 (steep slopes), 2 (relief), 3 (flat terrain).
    pub rigidness: u8,
    /// Time step of the simulation (dimensionless, 0.65 in the paper).
    pub time_step: f64,
    /// Iteration cap of the simulation.
    pub max_iterations: u32,
    /// Points closer than this to the cloth (above or below) are ground, metres.
    pub class_threshold_m: f64,
    /// Points more than this below the cloth are below ground (dropped by `process`), metres;
    /// at least `class_threshold_m`.
    pub below_ground_m: f64,
    /// Slope post-processing: pin gently sloping movable parts of the cloth to the terrain.
    pub slope_smooth: bool,
    /// Largest terrain step between neighbouring particles that the slope post-processing
    /// follows, metres (0.3 in the reference).
    pub slope_step_m: f64,
    /// Which point of a particle's cell sets the terrain under it: "nearest" (reference) or
    /// "lowest".
    pub raster: RasterMode,
    /// Length of one coordinate unit of the cloud in metres (1 for UTM; 0.3048 for a CRS in
    /// international feet, 0.3048006096 for US survey feet).
    pub unit_m: f64,
    /// Ground refinement, metres; 0 turns it off (the paper's plain CSF). Ours, not the
    /// paper's: in the cell of a particle that holds a point at least `class_threshold_m`
    /// above the cloth (something stands there: a trunk, a plant), points are ground only up
    /// to this height above the cloth; elsewhere the class threshold holds. At most
    /// `class_threshold_m`.
    pub refine_threshold_m: f64,
}

impl Default for CsfParams {
    fn default() -> Self {
        CsfParams {
            resolution_m: 0.5,
            rigidness: 2,
            time_step: 0.65,
            max_iterations: 600,
            class_threshold_m: 0.5,
            below_ground_m: 0.5,
            slope_smooth: true,
            slope_step_m: 0.3,
            raster: RasterMode::Nearest,
            unit_m: 1.0,
            refine_threshold_m: 0.2,
        }
    }
}

impl CsfParams {
    /// Checks every parameter; errors name the config key.
    pub fn check(&self) -> Result<()> {
        let positive = |name: &str, v: f64| check::positive(&format!("ground.{name}"), v);
        positive("resolution_m", self.resolution_m)?;
        positive("time_step", self.time_step)?;
        positive("class_threshold_m", self.class_threshold_m)?;
        positive("below_ground_m", self.below_ground_m)?;
        positive("slope_step_m", self.slope_step_m)?;
        positive("unit_m", self.unit_m)?;
        if !(1..=3).contains(&self.rigidness) {
            return Err(Error::param(
                "ground.rigidness",
                format!(
                    "must be 1 (steep slopes), 2 (relief) or 3 (flat), got {}",
                    self.rigidness
                ),
            ));
        }
        if !(self.refine_threshold_m.is_finite()
            && (0.0..=self.class_threshold_m).contains(&self.refine_threshold_m))
        {
            return Err(Error::param(
                "ground.refine_threshold_m",
                format!(
                    "must be 0 (off) or a height up to class_threshold_m ({} m), got {}",
                    self.class_threshold_m, self.refine_threshold_m
                ),
            ));
        }
        if self.max_iterations == 0 {
            return Err(Error::param("ground.max_iterations", "must be at least 1"));
        }
        if self.below_ground_m < self.class_threshold_m {
            return Err(Error::param(
                "ground.below_ground_m",
                format!(
                    "must be at least class_threshold_m ({} m), got {} m",
                    self.class_threshold_m, self.below_ground_m
                ),
            ));
        }
        Ok(())
    }

    /// The cloth grid over an x–y box given in cloud units; errors when it would be too large.
    pub fn grid_for(&self, min_x: f64, min_y: f64, max_x: f64, max_y: f64) -> Result<ClothGrid> {
        if ![min_x, min_y, max_x, max_y].iter().all(|v| v.is_finite())
            || min_x > max_x
            || min_y > max_y
        {
            return Err(Error::Numeric(format!(
                "cloud bounds are not usable: x {min_x}..{max_x}, y {min_y}..{max_y}"
            )));
        }
        let r = self.resolution_m / self.unit_m;
        let nx = (max_x - min_x) / r + 5.0;
        let ny = (max_y - min_y) / r + 5.0;
        if nx * ny > MAX_PARTICLES as f64 {
            return Err(Error::param(
                "ground.resolution_m",
                format!(
                    "a cloth at {} m over {:.0} × {:.0} m would have {:.2e} particles (limit {:.0e}); \
                     use a coarser resolution or check ground.unit_m",
                    self.resolution_m,
                    (max_x - min_x) * self.unit_m,
                    (max_y - min_y) * self.unit_m,
                    nx * ny,
                    MAX_PARTICLES as f64
                ),
            ));
        }
        Ok(ClothGrid::over(min_x, min_y, max_x, max_y, r))
    }
}

/// What a point is, relative to the cloth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PointClass {
    /// Within the class threshold of the cloth.
    Ground,
    /// More than `below_ground_m` under the cloth (noise under the terrain).
    BelowGround,
    /// Everything else: vegetation, objects, and points with no ground height.
    AboveGround,
}

/// How the simulation went (for logs and the run manifest).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ClothStats {
    /// Finite points seen in pass 1.
    pub points: u64,
    /// Points skipped in pass 1 because a coordinate was NaN or infinite.
    pub non_finite_points: u64,
    /// Particles along x.
    pub width: usize,
    /// Particles along y.
    pub height: usize,
    /// Particles that received a point in pass 1.
    pub particles_with_points: usize,
    /// Iterations run.
    pub iterations: u32,
    /// True when the cloth settled (5 mm early stop) before the iteration cap.
    pub converged: bool,
    /// Particles pinned to the terrain at the end.
    pub pinned: usize,
    /// Of which pinned by the slope post-processing.
    pub slope_pinned: usize,
    /// Particles whose cell holds an above-ground point, where the ground refinement narrows
    /// the ground band (0 when the refinement is off).
    pub refined_particles: usize,
}

/// Point counts of a labelling pass (for the run manifest).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct GroundCounts {
    /// Ground points.
    pub ground: u64,
    /// Below-ground points.
    pub below_ground: u64,
    /// Above-ground points (including those with no ground height).
    pub above_ground: u64,
    /// Of the above-ground ones: points with a NaN/infinite coordinate or outside the cloth.
    pub unlabelled: u64,
}

impl GroundCounts {
    /// All points counted.
    pub fn total(&self) -> u64 {
        self.ground + self.below_ground + self.above_ground
    }

    /// Adds another set of counts.
    pub fn merge(&mut self, o: &GroundCounts) {
        self.ground += o.ground;
        self.below_ground += o.below_ground;
        self.above_ground += o.above_ground;
        self.unlabelled += o.unlabelled;
    }

    /// Counts one point.
    #[inline]
    pub fn add(&mut self, c: PointClass) {
        match c {
            PointClass::Ground => self.ground += 1,
            PointClass::BelowGround => self.below_ground += 1,
            PointClass::AboveGround => self.above_ground += 1,
        }
    }
}

/// The settled cloth as a ground-height grid, and the rule that labels points by it.
#[derive(Debug, Clone)]
pub struct GroundModel {
    /// The grid (origin and spacing in cloud units).
    pub grid: ClothGrid,
    /// Ground height at each particle (cloud units), row-major (`j * width + i`).
    pub ground_z: Vec<f64>,
    /// Ground band half-width (cloud units).
    pub class_threshold: f64,
    /// Top of the ground band per particle's cell (cloud units above the cloth): the class
    /// threshold, or the refinement threshold where the cell holds an above-ground point.
    /// Empty when the refinement is off (the class threshold everywhere).
    pub band_top: Vec<f64>,
    /// Depth under the cloth beyond which a point is below ground (cloud units).
    pub below_ground: f64,
    /// How the simulation went.
    pub stats: ClothStats,
    /// Things the user should know (tiny or flat clouds, skipped points, bad header bounds).
    pub warnings: Vec<String>,
}

impl GroundModel {
    /// Ground height under `(x, y)` (cloud units), bilinear between the four surrounding
    /// particles as the reference does; `None` outside the cloth.
    #[inline]
    pub fn height_at(&self, x: f64, y: f64) -> Option<f64> {
        let g = &self.grid;
        let fx = (x - g.origin_x) / g.resolution;
        let fy = (y - g.origin_y) / g.resolution;
        if !(fx >= 0.0 && fy >= 0.0) {
            return None;
        }
        self.bilinear(fx, fy)
    }

    /// Ground height at grid position (`fx`, `fy`) (particle spacings from the origin, both
    /// ≥ 0), bilinear between the four surrounding particles; `None` outside the
    /// cloth.
    #[inline(always)]
    fn bilinear(&self, fx: f64, fy: f64) -> Option<f64> {
        let g = &self.grid;
        // (Saturating casts: an infinite coordinate becomes usize::MAX, which must not wrap.)
        let (c, r) = (fx as usize, fy as usize);
        if c >= g.width.saturating_sub(1) || r >= g.height.saturating_sub(1) {
            return None;
        }
        let (sx, sy) = (fx - c as f64, fy - r as f64);
        let k = r * g.width + c;
        let z = &self.ground_z;
        Some(
            z[k] * (1.0 - sx) * (1.0 - sy)
                + z[k + g.width] * (1.0 - sx) * sy
                + z[k + g.width + 1] * sx * sy
                + z[k + 1] * sx * (1.0 - sy),
        )
    }

    /// The class of a point (cloud units); a point with no ground height (outside the cloth,
    /// or a NaN/infinite coordinate) is above ground.
    #[inline]
    pub fn classify(&self, x: f64, y: f64, z: f64) -> PointClass {
        self.classify_point(x, y, z)
            .unwrap_or(PointClass::AboveGround)
    }

    /// The class of a point (cloud units), `None` when it has no ground height (outside the
    /// cloth, or a NaN/infinite coordinate).
    #[inline(always)]
    pub fn classify_point(&self, x: f64, y: f64, z: f64) -> Option<PointClass> {
        let g = &self.grid;
        // A multiply by the inverse spacing (hoisted out of callers' loops) instead of two
        // divisions per point, as in pass 1.
        let inv = 1.0 / g.resolution;
        let fx = (x - g.origin_x) * inv;
        let fy = (y - g.origin_y) * inv;
        if !(fx >= 0.0 && fy >= 0.0 && z.is_finite()) {
            return None;
        }
        let d = z - self.bilinear(fx, fy)?;
        let top = if self.band_top.is_empty() {
            self.class_threshold
        } else {
            // The particle nearest to the point, as in pass 1.
            let (ni, nj) = ((fx + 0.5) as usize, (fy + 0.5) as usize);
            self.band_top[nj * g.width + ni]
        };
        Some(if d <= -self.below_ground {
            PointClass::BelowGround
        } else if d > -self.class_threshold && d < top {
            PointClass::Ground
        } else {
            PointClass::AboveGround
        })
    }

    /// Classifies a chunk of points into `out` (cleared first) and returns their counts.
    pub fn classify_chunk(
        &self,
        xs: &[f64],
        ys: &[f64],
        zs: &[f64],
        out: &mut Vec<PointClass>,
    ) -> GroundCounts {
        out.clear();
        out.resize(
            xs.len().min(ys.len()).min(zs.len()),
            PointClass::AboveGround,
        );
        self.classify_into(xs, ys, zs, out)
    }

    /// As [`GroundModel::classify_chunk`], over blocks of the chunk in parallel (rayon); the
    /// result does not depend on the number of threads.
    pub fn classify_chunk_par(
        &self,
        xs: &[f64],
        ys: &[f64],
        zs: &[f64],
        out: &mut Vec<PointClass>,
    ) -> GroundCounts {
        use rayon::prelude::*;
        const BLOCK: usize = 1 << 16;
        out.clear();
        out.resize(
            xs.len().min(ys.len()).min(zs.len()),
            PointClass::AboveGround,
        );
        out.par_chunks_mut(BLOCK)
            .enumerate()
            .map(|(b, o)| {
                let r = b * BLOCK..b * BLOCK + o.len();
                self.classify_into(&xs[r.clone()], &ys[r.clone()], &zs[r], o)
            })
            .reduce(GroundCounts::default, |mut a, b| {
                a.merge(&b);
                a
            })
    }

    fn classify_into(
        &self,
        xs: &[f64],
        ys: &[f64],
        zs: &[f64],
        out: &mut [PointClass],
    ) -> GroundCounts {
        let mut counts = GroundCounts::default();
        for (((&x, &y), &z), o) in xs.iter().zip(ys).zip(zs).zip(out.iter_mut()) {
            let c = self.classify_point(x, y, z).unwrap_or_else(|| {
                counts.unlabelled += 1;
                PointClass::AboveGround
            });
            counts.add(c);
            *o = c;
        }
        counts
    }
}

/// Builds the ground model from pass 1's raster: fills holes, simulates, converts back to cloud
/// units. Errors when no point reached the raster.
pub fn model_from_raster(raster: &Raster, params: &CsfParams) -> Result<GroundModel> {
    params.check()?;
    let unit = params.unit_m;
    let Some(terrain_z) = raster.filled_heights() else {
        return Err(Error::Numeric(
            "no point with finite coordinates: nothing to put a cloth on".into(),
        ));
    };
    let g = raster.grid;
    let z_ref = raster.min[2];
    // Inverted terrain in metres relative to the lowest point.
    let terrain: Vec<f64> = terrain_z.iter().map(|z| -(z - z_ref) * unit).collect();
    let settings = cloth::ClothSettings {
        rigidness: params.rigidness,
        time_step: params.time_step,
        max_iterations: params.max_iterations,
        slope_smooth: params.slope_smooth,
        slope_step_m: params.slope_step_m,
    };
    // The reference starts the cloth 0.05 above the highest inverted point.
    let st = cloth::simulate(g.width, g.height, &terrain, 0.05, &settings);
    let ground_z: Vec<f64> = st.pos.iter().map(|h| z_ref - h / unit).collect();

    let mut warnings = Vec::new();
    if raster.non_finite > 0 {
        warnings.push(format!(
            "{} points with a NaN or infinite coordinate were skipped (and are left out of a labelled output)",
            raster.non_finite
        ));
    }
    if raster.points == 1 {
        warnings.push("the cloud has a single point; it is labelled ground".into());
    }
    let extent_x = (raster.max[0] - raster.min[0]) * unit;
    let extent_y = (raster.max[1] - raster.min[1]) * unit;
    if extent_x < params.resolution_m || extent_y < params.resolution_m {
        warnings.push(format!(
            "the cloth resolution ({} m) is larger than the cloud's extent ({:.3} × {:.3} m): \
             the cloth has only {} × {} particles and follows the terrain coarsely",
            params.resolution_m, extent_x, extent_y, g.width, g.height
        ));
    }
    let range_z = (raster.max[2] - raster.min[2]) * unit;
    if raster.points > 1 && range_z < params.class_threshold_m {
        warnings.push(format!(
            "the cloud is flat (heights span {range_z:.3} m, less than the class threshold \
             {} m): every point will be ground",
            params.class_threshold_m
        ));
    }
    if !st.converged {
        warnings.push(format!(
            "the cloth did not settle within {} iterations; raise ground.max_iterations if the \
             ground looks wrong",
            params.max_iterations
        ));
    }
    let pinned = st.pinned.iter().filter(|&&p| p).count();
    let class_threshold = params.class_threshold_m / unit;
    let band_top: Vec<f64> = if params.refine_threshold_m > 0.0 && !raster.z_max.is_empty() {
        let refine = params.refine_threshold_m / unit;
        raster
            .z_max
            .iter()
            .zip(&ground_z)
            .map(|(&top, &cloth)| {
                if top - cloth >= class_threshold {
                    refine
                } else {
                    class_threshold
                }
            })
            .collect()
    } else {
        Vec::new()
    };
    let refined_particles = band_top.iter().filter(|&&t| t < class_threshold).count();
    Ok(GroundModel {
        grid: g,
        ground_z,
        class_threshold,
        band_top,
        below_ground: params.below_ground_m / unit,
        stats: ClothStats {
            points: raster.points,
            non_finite_points: raster.non_finite,
            width: g.width,
            height: g.height,
            particles_with_points: raster.filled(),
            iterations: st.iterations,
            converged: st.converged,
            pinned,
            slope_pinned: st.slope_pinned,
            refined_particles,
        },
        warnings,
    })
}

/// Builds the ground model of points held in memory (both passes' first half): grid from their
/// bounding box, raster, simulation. For tests, small clouds and callers that already hold the
/// points; files go through [`build_ground_model`].
pub fn model_from_points(
    xs: &[f64],
    ys: &[f64],
    zs: &[f64],
    params: &CsfParams,
) -> Result<GroundModel> {
    params.check()?;
    let mut probe = Raster::new(
        ClothGrid {
            origin_x: 0.0,
            origin_y: 0.0,
            resolution: 1.0,
            width: 0,
            height: 0,
        },
        params.raster,
    );
    probe.add(xs, ys, zs);
    if probe.points == 0 {
        return Err(Error::Numeric(
            "no point with finite coordinates: nothing to put a cloth on".into(),
        ));
    }
    let grid = params.grid_for(probe.min[0], probe.min[1], probe.max[0], probe.max[1])?;
    let mut raster = Raster::for_params(grid, params);
    raster.add(xs, ys, zs);
    model_from_raster(&raster, params)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flat ground at z = 10 (a point every 0.1 m over 20 × 20 m) and a trunk of radius
    /// 0.1 m at (10, 10), 2 m tall, sampled every 0.05 m in height.
    fn ground_and_trunk() -> (Vec<f64>, Vec<f64>, Vec<f64>, usize) {
        let (mut xs, mut ys, mut zs) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..200 {
            for j in 0..200 {
                xs.push(i as f64 * 0.1 + 0.05);
                ys.push(j as f64 * 0.1 + 0.05);
                zs.push(10.0);
            }
        }
        let first_trunk = xs.len();
        for h in 1..40 {
            for a in 0..8 {
                let t = a as f64 * std::f64::consts::FRAC_PI_4;
                xs.push(10.0 + 0.1 * t.cos());
                ys.push(10.0 + 0.1 * t.sin());
                zs.push(10.0 + h as f64 * 0.05);
            }
        }
        (xs, ys, zs, first_trunk)
    }

    #[test]
    fn refinement_drops_trunk_bases_and_keeps_ground() {
        let (xs, ys, zs, first_trunk) = ground_and_trunk();
        let plain = CsfParams {
            refine_threshold_m: 0.0,
            ..CsfParams::default()
        };
        let refined = CsfParams {
            refine_threshold_m: 0.2,
            ..CsfParams::default()
        };
        let a = model_from_points(&xs, &ys, &zs, &plain).unwrap();
        let b = model_from_points(&xs, &ys, &zs, &refined).unwrap();
        assert!(a.band_top.is_empty() && a.stats.refined_particles == 0);
        assert!(b.stats.refined_particles > 0 && b.stats.refined_particles < 10);
        // Same cloth; every ground point stays ground.
        assert_eq!(a.ground_z, b.ground_z);
        for k in 0..first_trunk {
            assert_eq!(a.classify(xs[k], ys[k], zs[k]), PointClass::Ground);
            assert_eq!(b.classify(xs[k], ys[k], zs[k]), PointClass::Ground);
        }
        // Trunk points between 0.2 and 0.5 m: ground without the refinement, not with it.
        let (mut plain_ground, mut refined_ground, mut in_band) = (0, 0, 0);
        for k in first_trunk..xs.len() {
            let h = zs[k] - 10.0;
            let (ca, cb) = (
                a.classify(xs[k], ys[k], zs[k]),
                b.classify(xs[k], ys[k], zs[k]),
            );
            if h > 0.2 + 1e-9 && h < 0.5 - 1e-9 {
                in_band += 1;
                plain_ground += (ca == PointClass::Ground) as usize;
                refined_ground += (cb == PointClass::Ground) as usize;
            }
            if h < 0.2 - 1e-9 {
                assert_eq!(cb, PointClass::Ground, "trunk point at {h} m");
            }
            if h > 0.5 + 1e-9 {
                assert_eq!(cb, PointClass::AboveGround);
            }
        }
        assert!(in_band > 0);
        assert_eq!(plain_ground, in_band);
        assert_eq!(refined_ground, 0);
        // The chunked classifiers agree with the single-point one.
        let mut out = Vec::new();
        let counts = b.classify_chunk_par(&xs, &ys, &zs, &mut out);
        let direct: Vec<_> = (0..xs.len())
            .map(|k| b.classify(xs[k], ys[k], zs[k]))
            .collect();
        assert_eq!(out, direct);
        assert_eq!(counts.total(), xs.len() as u64);
    }

    #[test]
    fn refinement_leaves_open_ground_alone() {
        // A low step of 0.3 m (a kerb) in the open: no cell holds a point 0.5 m above the
        // cloth, so the refinement changes nothing.
        let (mut xs, mut ys, mut zs) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..100 {
            for j in 0..100 {
                xs.push(i as f64 * 0.2);
                ys.push(j as f64 * 0.2);
                zs.push(if (45..50).contains(&i) { 0.3 } else { 0.0 });
            }
        }
        let plain = CsfParams {
            refine_threshold_m: 0.0,
            ..CsfParams::default()
        };
        let plain = model_from_points(&xs, &ys, &zs, &plain).unwrap();
        let refined = CsfParams {
            refine_threshold_m: 0.1,
            ..CsfParams::default()
        };
        let refined = model_from_points(&xs, &ys, &zs, &refined).unwrap();
        assert_eq!(refined.stats.refined_particles, 0);
        for k in 0..xs.len() {
            assert_eq!(
                plain.classify(xs[k], ys[k], zs[k]),
                refined.classify(xs[k], ys[k], zs[k])
            );
        }
    }

    #[test]
    fn refinement_threshold_is_checked() {
        for v in [-0.1, 0.6, f64::NAN] {
            let p = CsfParams {
                refine_threshold_m: v,
                ..CsfParams::default()
            };
            let e = p.check().unwrap_err().to_string();
            assert!(e.contains("ground.refine_threshold_m"), "{e}");
        }
        let p = CsfParams {
            refine_threshold_m: 0.5,
            ..CsfParams::default()
        };
        assert!(p.check().is_ok());
    }
}

//! The four-pass apple detector of Hobart et al. (Drones 2025, 9, 60), made robust.
//!
//! # Method, per block (on the red points of the block)
//! Coordinates are first centred on the middle of the block's bounding box, so every kernel works
//! on small numbers (world UTM values have ~6e6 m northings); apple centres are shifted back to
//! world coordinates at the end. Non-finite points are counted and dropped. Then, for each pass
//! (default 4):
//! 1. **DBSCAN** ([`orchard_spatial::cluster::dbscan`], eps 1.5 cm, minPts 6, border points in) of the
//!    points not yet explained, on a grid of eps/√3 cells (`dbscan_cells`: the same labels as
//!    the point-by-point expansion over a k-d tree, computed with far fewer distance tests).
//! 2. **Split.** A cluster whose bounding box is longer than `split_factor` × the mean apple
//!    diameter (2 × 2 × 4.25 cm by default) along its longest side is cut by k-means (Lloyd with
//!    k-means++, [`orchard_spatial::cluster::kmeans`]). k is the number of apple diameters the cluster spans
//!    along its two longest sides, multiplied: k = max(1, round(s₀/D)) · max(1, round(s₁/D)),
//!    clamped to [2, `max_split`] and to at most one part per `min_inliers` points. Why: apples are
//!    seen from the side of the row, so a clump is a 2D arrangement on the two long sides of its
//!    box (a line of three is 3 × 1, a 2 × 2 clump 4); the point count would be a worse guide,
//!    because point density varies several-fold with flight height and lighting. Errors either
//!    way are repaired later: an over-split apple gives overlapping spheres (the overlap rule keeps
//!    one), an under-split clump leaves the unfitted apples' points for the next pass.
//! 3. **Sphere fit** per (sub-)cluster: RANSAC + least squares ([`orchard_spatial::fit::sphere`]), seeded by
//!    [`stable_seed`] from the block seed, the pass and the cluster's index, so results never
//!    depend on thread scheduling. Clusters with fewer than max(4, `min_inliers`) points are
//!    skipped (no sphere could be kept from them).
//! 4. **Acceptance.** A sphere is kept when its radius is in [`radius_min`, `radius_max`]
//!    (1.8–5.8 cm), it has at least `min_inliers` inliers, and its inliers cover a cap of at least
//!    `min_cap_angle` half-angle. The cap test is our addition: it uses the mean resultant length
//!    R̄ of the inliers' unit directions from the centre (a cap of half-angle θ, sampled uniformly
//!    by area, has R̄ = (1 + cos θ)/2), and rejects small patches of flat red things (leaves,
//!    plates, labels) whose fitted sphere is ill-determined. Then the flatness and interior
//!    tests, and the curvature test (`detect/curvature.rs`, `max_anisotropy`): a sphere whose
//!    inliers bend clearly more one way than the other sits on a limb or trunk, not an apple.
//!    Optionally (`detect.refit`, off by default, `detect/refit.rs`) an accepted sphere is then
//!    refitted on the points within a band of a few of its own noise widths, and its radius
//!    freed of the noise inflation σ²/r (the RANSAC inliers are still the points it explains).
//! 5. **Overlap rule.** Two spheres overlap when their intersection volume divided by the volume
//!    of the smaller one exceeds `max_overlap` (10 %); of such a pair the one whose radius is
//!    further from `target_radius` (4.25 cm) is deleted. Implemented greedily: the pass's
//!    candidates are ranked by |r − target| (ties: more inliers, then cluster order), and each is
//!    kept unless it overlaps an already kept sphere (of this or an earlier pass). Earlier passes'
//!    apples are final, so their points are never returned.
//! 6. The inliers of kept spheres are removed and the next pass starts. Removing points only
//!    lowers densities, so noise stays noise, and a cluster that lost no point would come back
//!    unchanged; the next pass therefore clusters only the remaining points of clusters that
//!    lost inliers (clumps with apples left, second shells of doubled clouds). This differs from
//!    re-clustering everything only in border-point ties between neighbouring clusters, and
//!    saves most of the cost of passes 2–4. A pass that keeps nothing ends the loop early.
//!
//! 7. **Radius prior** (after the last pass, on by default; `detect.radius_prior`): spheres whose
//!    radius the points barely fix (small, sparse caps) are pulled towards the median radius of
//!    the block's well-determined spheres, by one Gauss–Newton step of the posterior (see
//!    [`RadiusPrior`] and `detect/prior.rs`). The paper keeps every least-squares radius.
//!
//! 8. **Small-fruit neighbourhoods** (after the last pass, before the prior; ours, on by
//!    default; `detect.small_fruit`): a kept sphere below 0.7 × the block's median radius with
//!    another such small fitted sphere (kept or not) within 30 cm is removed: it
//!    sits in a bunch of small fruit (a pollinator tree) or on a limb cut into parts
//!    (`detect/small_fruit.rs`).
//!
//! 9. **Growth from red seeds** (after the red passes, before 7 and 8; ours, on by default;
//!    `detect.grow`): the red points no kept sphere explains and the near-red (orange) points
//!    beside them run the same passes once more (`detect/grow.rs`).
//!
//! 10. **Saturation test** (after the growth; ours, on by default; `detect.saturation`): a kept
//!     sphere much paler than the block's red-pass apples is removed (`detect/saturation.rs`).
//!
//! # Doubled clouds
//! A failed photogrammetric reconstruction can hold two copies of the surface shifted by a few
//! centimetres (the paper's 7.5 m flight of 2020). Each apple then yields two spheres of about the
//! same radius, offset by the same vector; the overlap rule deletes one, but the pair remains in
//! the candidates. [`Doubling`] collects all accepted candidates (kept or deleted by overlap),
//! forms the shift vectors of pairs with similar radii between `min_shift` and `max_shift` apart,
//! and finds the most common shift (±, within `tolerance`). When at least `min_pairs` pairs and
//! `warn_share` of the spheres agree on one shift, the block is flagged. Touching apples in clumps
//! are 2r apart in all directions, so they do not agree on one vector.

// Index loops over the three coordinates read better than zipped iterators here.
#![allow(clippy::needless_range_loop)]

use orchard_core::check::positive;
use orchard_core::floor::floor;
use orchard_core::{Error, Result};
use orchard_spatial::cluster::dbscan::DbscanParams;
use orchard_spatial::cluster::kmeans::KMeansParams;
use orchard_spatial::fit::sphere::RansacParams;
use serde::{Deserialize, Serialize};

/// Parameters of the doubled-cloud diagnostic.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DoublingParams {
    /// Smallest centre distance of a sphere pair counted as a shift, metres.
    pub min_shift: f64,
    /// Largest centre distance of a sphere pair counted as a shift, metres.
    pub max_shift: f64,
    /// Two shift vectors agree when they differ by at most this, metres.
    pub tolerance: f64,
    /// Radii of a pair may differ by at most this fraction of the larger one.
    pub radius_tolerance: f64,
    /// Minimum number of agreeing pairs for a warning.
    pub min_pairs: usize,
    /// Minimum share of spheres (0–1) in agreeing pairs for a warning.
    pub warn_share: f64,
}

impl Default for DoublingParams {
    fn default() -> Self {
        DoublingParams {
            min_shift: 0.01,
            max_shift: 0.15,
            tolerance: 0.01,
            radius_tolerance: 0.2,
            min_pairs: 5,
            warn_share: 0.3,
        }
    }
}

/// Parameters of the apple detector (`[detect]` in the config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DetectParams {
    /// Number of cluster → fit → remove passes.
    pub passes: u32,
    /// Smallest radius of a kept apple, metres.
    pub radius_min: f64,
    /// Largest radius of a kept apple, metres.
    pub radius_max: f64,
    /// Mean apple radius, metres: the split size (as a diameter) and the overlap tie-breaker.
    pub target_radius: f64,
    /// Clusters longer than `split_factor` × 2 × `target_radius` are split by k-means.
    pub split_factor: f64,
    /// Most parts a cluster is split into.
    pub max_split: usize,
    /// Fewest RANSAC inliers of a kept sphere.
    pub min_inliers: usize,
    /// Smallest half-angle of the cap the inliers must cover, radians (0 disables the test).
    pub min_cap_angle: f64,
    /// A kept sphere's inliers must lie at least this many times further (RMS) from their best
    /// plane than from the sphere (0 disables the test); rejects flat red leaves and plates.
    pub min_flatness_ratio: f64,
    /// Largest number of cluster points lying inside the sphere (nearer the centre than
    /// r − 1.5 × ransac.threshold), as a share of its inliers (1 disables the test); rejects envelope spheres
    /// of bunches of small fruit.
    pub max_interior_share: f64,
    /// Largest curvature anisotropy of a kept sphere's inliers (0 sphere, about 1 a cylinder of
    /// its radius), exceeded by 3 standard errors to reject (0 disables the test); rejects
    /// spheres fitted to red-brown limbs and trunks (`detect/curvature.rs`).
    pub max_anisotropy: f64,
    /// Largest allowed intersection volume over the smaller sphere's volume (0–1).
    pub max_overlap: f64,
    /// RANSAC candidate window: hypotheses with radius outside
    /// [radius_min / hypothesis_slack, radius_max × hypothesis_slack] are not scored.
    pub hypothesis_slack: f64,
    /// DBSCAN clustering.
    pub dbscan: DbscanParams,
    /// RANSAC sphere fit.
    pub ransac: RansacParams,
    /// k-means split.
    pub kmeans: KMeansParams,
    /// Doubled-cloud diagnostic.
    pub doubling: DoublingParams,
    /// The block's radius prior for weakly determined spheres (see [`prior`](self::RadiusPrior)).
    pub radius_prior: RadiusPrior,
    /// The final refit of accepted spheres in a band of their own noise width (see [`Refit`]).
    pub refit: Refit,
    /// The small-fruit neighbourhood test after the last pass (see [`SmallFruit`]).
    pub small_fruit: SmallFruit,
    /// The growth from red seeds with near-red points after the red passes (see [`Grow`]).
    pub grow: Grow,
    /// The saturation test against the block's own apples (see [`SaturationTest`]).
    pub saturation: SaturationTest,
}

impl Default for DetectParams {
    fn default() -> Self {
        DetectParams {
            passes: 4,
            radius_min: 0.018,
            radius_max: 0.058,
            target_radius: 0.0425,
            split_factor: 2.0,
            max_split: 16,
            min_inliers: 15,
            min_cap_angle: 0.5,
            min_flatness_ratio: 1.3,
            max_interior_share: 0.05,
            max_anisotropy: 0.7,
            max_overlap: 0.10,
            hypothesis_slack: 1.25,
            // Wider than the paper's eps 1.5 cm / minPts 6 / 8 mm: chosen on our harder synth
            // (sparser, noisier, smeared caps), where they raise F1 (>= 25 % seen) from 0.76 to
            // 0.83 and leave the default synth unchanged (BENCHMARKS.md, issue 15).
            dbscan: DbscanParams {
                eps: 0.018,
                min_pts: 5,
            },
            ransac: RansacParams {
                threshold: 0.012,
                ..RansacParams::default()
            },
            kmeans: KMeansParams::default(),
            doubling: DoublingParams::default(),
            radius_prior: RadiusPrior::default(),
            refit: Refit::default(),
            small_fruit: SmallFruit::default(),
            grow: Grow::default(),
            saturation: SaturationTest::default(),
        }
    }
}

impl DetectParams {
    /// Checks every parameter before any work starts; errors name the config key.
    pub fn check(&self) -> Result<()> {
        if self.passes == 0 {
            return Err(Error::param("detect.passes", "must be at least 1"));
        }
        positive("detect.radius_min", self.radius_min)?;
        positive("detect.radius_max", self.radius_max)?;
        if self.radius_min >= self.radius_max {
            return Err(Error::param(
                "detect.radius_min",
                format!(
                    "must be below detect.radius_max ({} >= {})",
                    self.radius_min, self.radius_max
                ),
            ));
        }
        positive("detect.target_radius", self.target_radius)?;
        positive("detect.split_factor", self.split_factor)?;
        if self.max_split < 2 {
            return Err(Error::param("detect.max_split", "must be at least 2"));
        }
        if !(self.min_cap_angle.is_finite()
            && (0.0..std::f64::consts::PI).contains(&self.min_cap_angle))
        {
            return Err(Error::param(
                "detect.min_cap_angle",
                format!("must be in [0, pi) radians, got {}", self.min_cap_angle),
            ));
        }
        if !(self.min_flatness_ratio.is_finite() && self.min_flatness_ratio >= 0.0) {
            return Err(Error::param(
                "detect.min_flatness_ratio",
                format!("must be >= 0, got {}", self.min_flatness_ratio),
            ));
        }
        if !(self.max_interior_share.is_finite() && self.max_interior_share >= 0.0) {
            return Err(Error::param(
                "detect.max_interior_share",
                format!("must be >= 0, got {}", self.max_interior_share),
            ));
        }
        if !(self.max_anisotropy.is_finite() && self.max_anisotropy >= 0.0) {
            return Err(Error::param(
                "detect.max_anisotropy",
                format!("must be >= 0, got {}", self.max_anisotropy),
            ));
        }
        if !(self.max_overlap.is_finite() && (0.0..=1.0).contains(&self.max_overlap)) {
            return Err(Error::param(
                "detect.max_overlap",
                format!("must be in [0, 1], got {}", self.max_overlap),
            ));
        }
        if !(self.hypothesis_slack.is_finite() && self.hypothesis_slack >= 1.0) {
            return Err(Error::param(
                "detect.hypothesis_slack",
                format!("must be >= 1, got {}", self.hypothesis_slack),
            ));
        }
        self.dbscan.check().map_err(|e| match e {
            Error::InvalidParam { name, message } => {
                Error::param(format!("detect.dbscan.{name}"), message)
            }
            other => other,
        })?;
        self.ransac.check()?;
        self.kmeans.check().map_err(|e| match e {
            Error::InvalidParam { name, message } => {
                Error::param(format!("detect.{name}"), message)
            }
            other => other,
        })?;
        self.radius_prior.check()?;
        self.refit.check()?;
        self.small_fruit.check()?;
        self.grow.check()?;
        self.saturation.check()?;
        let d = &self.doubling;
        positive("detect.doubling.min_shift", d.min_shift)?;
        positive("detect.doubling.max_shift", d.max_shift)?;
        positive("detect.doubling.tolerance", d.tolerance)?;
        if d.min_shift >= d.max_shift {
            return Err(Error::param(
                "detect.doubling.min_shift",
                "must be below detect.doubling.max_shift",
            ));
        }
        if !(0.0..=1.0).contains(&d.radius_tolerance) {
            return Err(Error::param(
                "detect.doubling.radius_tolerance",
                "must be in [0, 1]",
            ));
        }
        if !(0.0..=1.0).contains(&d.warn_share) {
            return Err(Error::param(
                "detect.doubling.warn_share",
                "must be in [0, 1]",
            ));
        }
        Ok(())
    }
}

/// One detected apple.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Apple {
    /// Sphere centre, world coordinates (the cloud's, metres).
    pub centre: [f64; 3],
    /// Sphere radius, metres.
    pub radius: f64,
    /// Pass (1-based) that found it.
    pub pass: u32,
    /// Number of RANSAC inliers after refinement.
    pub inliers: usize,
    /// RMS radial residual of the inliers, metres.
    pub rms: f64,
}

/// Why candidate spheres were not kept, counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Rejections {
    /// Clusters too small to hold a kept sphere (fewer than max(4, min_inliers) points).
    pub small_cluster: usize,
    /// No sphere could be fitted (degenerate points).
    pub no_fit: usize,
    /// Radius outside the window.
    pub radius: usize,
    /// Too few inliers.
    pub inliers: usize,
    /// Inliers cover too small a cap.
    pub cap: usize,
    /// Inliers are about as well explained by a plane (flat red things).
    pub flat: usize,
    /// Too many points inside the sphere (bunches of small fruit).
    pub interior: usize,
    /// The inliers bend clearly more in one direction than the other (limbs, trunks).
    #[serde(default)]
    pub cylinder: usize,
    /// Deleted by the overlap rule.
    pub overlap: usize,
    /// Removed after the last pass: small for the block, among small fitted spheres
    /// (crabapple bunches, limbs; `detect/small_fruit.rs`).
    #[serde(default)]
    pub small_fruit: usize,
    /// Spheres of the growth passes with too few red inliers (`detect/grow.rs`; not written
    /// when 0, so a run without the growth writes what it did before).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub few_red: usize,
    /// Removed after the growth: much paler than the block's apples (`detect/saturation.rs`;
    /// not written when 0).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub pale: usize,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

impl Rejections {
    fn add(&mut self, o: &Rejections) {
        self.small_cluster += o.small_cluster;
        self.no_fit += o.no_fit;
        self.radius += o.radius;
        self.inliers += o.inliers;
        self.cap += o.cap;
        self.flat += o.flat;
        self.interior += o.interior;
        self.cylinder += o.cylinder;
        self.overlap += o.overlap;
        self.small_fruit += o.small_fruit;
        self.few_red += o.few_red;
        self.pale += o.pale;
    }
}

/// What one pass did.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PassStats {
    /// Pass number, 1-based.
    pub pass: u32,
    /// Points clustered in this pass (not yet explained).
    pub points: usize,
    /// DBSCAN clusters.
    pub clusters: usize,
    /// Clusters split by k-means.
    pub split_clusters: usize,
    /// Sphere fits attempted (clusters and parts).
    pub fits: usize,
    /// Apples kept.
    pub kept: usize,
    /// Points explained (removed) by the kept apples.
    pub explained_points: usize,
    /// Rejected candidates, by reason.
    pub rejected: Rejections,
}

impl PassStats {
    /// Adds another block's counts for the same pass (the pass number is kept).
    pub fn add(&mut self, o: &PassStats) {
        self.points += o.points;
        self.clusters += o.clusters;
        self.split_clusters += o.split_clusters;
        self.fits += o.fits;
        self.kept += o.kept;
        self.explained_points += o.explained_points;
        self.rejected.add(&o.rejected);
    }
}

/// Result of the doubled-cloud diagnostic.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Doubling {
    /// Spheres examined (kept and deleted by the overlap rule).
    pub spheres: usize,
    /// Sphere pairs agreeing on the most common shift.
    pub pairs: usize,
    /// Share of kept apples involved in those pairs (0–1).
    pub paired_share: f64,
    /// The most common shift vector, metres (zero when there is none).
    pub shift: [f64; 3],
    /// True when the block looks like a doubled (superimposed, shifted) cloud.
    pub suspected: bool,
}

/// Everything the detector found in one block.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BlockDetection {
    /// Kept apples, in the order found.
    pub apples: Vec<Apple>,
    /// Points given.
    pub input_points: usize,
    /// Non-finite points dropped.
    pub invalid_points: usize,
    /// Points explained by kept apples (inliers removed).
    pub explained_points: usize,
    /// Per-pass counts.
    pub passes: Vec<PassStats>,
    /// Rejections summed over passes.
    pub rejected: Rejections,
    /// Doubled-cloud diagnostic.
    pub doubling: Doubling,
}

impl BlockDetection {
    /// Share of valid points explained by kept apples (0 when there are none).
    pub fn explained_share(&self) -> f64 {
        let valid = self.input_points - self.invalid_points;
        if valid == 0 {
            0.0
        } else {
            self.explained_points as f64 / valid as f64
        }
    }
}

pub use orchard_core::random::stable_seed;

/// Intersection volume of two spheres over the volume of the smaller one (0–1).
pub fn overlap_fraction(c1: &[f64; 3], r1: f64, c2: &[f64; 3], r2: f64) -> f64 {
    let d = ((c1[0] - c2[0]).powi(2) + (c1[1] - c2[1]).powi(2) + (c1[2] - c2[2]).powi(2)).sqrt();
    let rs = r1.min(r2);
    if rs.is_nan() || rs <= 0.0 || d >= r1 + r2 {
        return 0.0;
    }
    if d <= (r1 - r2).abs() {
        return 1.0;
    }
    // Lens volume of two intersecting spheres.
    let v = std::f64::consts::PI
        * (r1 + r2 - d).powi(2)
        * (d * d + 2.0 * d * (r1 + r2) - 3.0 * (r1 - r2).powi(2))
        / (12.0 * d);
    (v / crate::yields::sphere_volume(rs)).clamp(0.0, 1.0)
}

/// A map from grid cells (integer coordinates) to what they hold, hashed by rustc's Fx hash: the
/// grid is queried once per point in the growth and the saturation test, where the standard
/// SipHash cost more than everything else those steps do (BENCHMARKS.md, "Detector accuracy,
/// session 13"). Only the bucket layout depends on the hash, never a result.
pub(crate) type CellMap<V> = rustc_hash::FxHashMap<[i64; 3], V>;

/// A uniform grid over kept sphere centres, for overlap queries in O(1) per sphere.
struct CentreGrid {
    cell: f64,
    cells: CellMap<Vec<usize>>,
}

impl CentreGrid {
    fn new(cell: f64) -> Self {
        CentreGrid {
            cell,
            cells: CellMap::default(),
        }
    }
    fn key(&self, c: &[f64; 3]) -> [i64; 3] {
        [
            floor(c[0] / self.cell) as i64,
            floor(c[1] / self.cell) as i64,
            floor(c[2] / self.cell) as i64,
        ]
    }
    fn insert(&mut self, c: &[f64; 3], id: usize) {
        let k = self.key(c);
        self.cells.entry(k).or_default().push(id);
    }
    /// Ids in the 27 cells around `c` (all spheres that could touch one at `c`).
    fn near(&self, c: &[f64; 3], f: impl FnMut(usize) -> bool) -> bool {
        self.near_within(c, f64::INFINITY, f)
    }
    /// The ids of [`CentreGrid::near`] in the cells that a cube of half-side `reach` (metres)
    /// around `c` overlaps, in the same order: all centres within `reach` of `c` in every
    /// coordinate (and more). A point query whose spheres can only count when their centre is
    /// that close (`reach` at most the cell size) visits about 9 of the 27 cells.
    fn near_within(&self, c: &[f64; 3], reach: f64, mut f: impl FnMut(usize) -> bool) -> bool {
        let k = self.key(c);
        // Per axis the cells from the cube's low to its high side, never beyond the 27 of
        // `near` (a NaN reach or coordinate keeps all three).
        let range = |a: usize| -> (i64, i64) {
            // f64::max / min return the other operand for a NaN
            let lo = floor((c[a] - reach) / self.cell).max((k[a] - 1) as f64);
            let hi = floor((c[a] + reach) / self.cell).min((k[a] + 1) as f64);
            (lo as i64, hi as i64)
        };
        let (x, y, z) = (range(0), range(1), range(2));
        for i in x.0..=x.1 {
            for j in y.0..=y.1 {
                for l in z.0..=z.1 {
                    if let Some(v) = self.cells.get(&[i, j, l]) {
                        for &id in v {
                            if f(id) {
                                return true;
                            }
                        }
                    }
                }
            }
        }
        false
    }
    /// The largest distance (metres, a little more to cover rounding) from a sphere's centre
    /// at which a point lies within `threshold` of its surface or inside: max radius +
    /// `threshold` over `spheres`.
    fn point_reach(spheres: &[Apple], threshold: f64) -> f64 {
        let r = spheres.iter().map(|a| a.radius).fold(0.0f64, f64::max);
        (r + threshold) * (1.0 + 1e-9) + 1e-9
    }
}

/// Runs the detector on one block's red points (world coordinates, metres) with a block seed
/// (derive it with [`stable_seed`] from the run seed and the block id).
pub fn detect_block(
    points: &[[f64; 3]],
    params: &DetectParams,
    seed: u64,
) -> Result<BlockDetection> {
    detect_block_grown(points, &[], &[], params, seed)
}

/// [`detect_block`] with the block's near-red points (world coordinates; see [`Grow`]) for the
/// growth passes, which run when `params.grow.enabled` and there are near-red points, and the
/// saturation (0–1) of every red then every near-red point for the saturation test (see
/// [`SaturationTest`]; skipped when `saturation` does not hold one value per point).
pub fn detect_block_grown(
    points: &[[f64; 3]],
    near: &[[f64; 3]],
    saturation: &[f32],
    params: &DetectParams,
    seed: u64,
) -> Result<BlockDetection> {
    params.check()?;
    let mut out = BlockDetection {
        input_points: points.len(),
        ..Default::default()
    };
    let Some((origin, mut active)) = centred_finite_points(points, &mut out) else {
        return Ok(out);
    };
    // Clustering, k-means and RANSAC pick points by index: in the canonical order the result is
    // a function of the point set, whatever order the file (LAS, COPC by node) delivered.
    orchard_core::point_order::sort_points(&mut active);
    let mut detector = Detector::new(params, seed);
    let grow = params.grow.enabled && !near.is_empty();
    let red = if grow { active.clone() } else { Vec::new() };
    detector.run(active, &mut out);
    if grow {
        let near: Vec<[f64; 3]> = near
            .iter()
            .filter(|p| p.iter().all(|x| x.is_finite()))
            .map(|p| [p[0] - origin[0], p[1] - origin[1], p[2] - origin[2]])
            .collect();
        let (points, is_red) = grow::seeded_points(
            &red,
            &near,
            &detector.kept,
            params.ransac.threshold,
            params.grow.reach_m,
            params.radius_max,
        );
        detector.run_grown(points, is_red, params.grow.min_red_inliers, &mut out);
    }
    if saturation.len() == points.len() + near.len() && params.saturation.share > 0.0 {
        let coloured: Vec<([f64; 3], f32)> = points
            .iter()
            .chain(near)
            .zip(saturation)
            .filter(|(p, _)| p.iter().all(|x| x.is_finite()))
            .map(|(p, &s)| ([p[0] - origin[0], p[1] - origin[1], p[2] - origin[2]], s))
            .collect();
        out.rejected.pale = saturation::apply(
            &mut detector.kept,
            &mut detector.kept_information,
            &coloured,
            &params.saturation,
            params.ransac.threshold,
            params.radius_max,
            params.passes,
        );
    }
    out.doubling = doubling(&detector.accepted, detector.kept.len(), &params.doubling);
    out.rejected.small_fruit = small_fruit::apply(
        &mut detector.kept,
        &mut detector.kept_information,
        &detector.fits,
        &params.small_fruit,
    );
    prior::apply(
        &mut detector.kept,
        &detector.kept_information,
        &params.radius_prior,
        (params.radius_min, params.radius_max),
    );
    out.apples = detector
        .kept
        .into_iter()
        .map(|mut a| {
            for k in 0..3 {
                a.centre[k] += origin[k];
            }
            a
        })
        .collect();
    Ok(out)
}

/// Centres the finite points on the middle of their bounding box, counting the others in
/// `out`; returns the centre and the centred points, or `None` when no point is finite.
fn centred_finite_points(
    points: &[[f64; 3]],
    out: &mut BlockDetection,
) -> Option<([f64; 3], Vec<[f64; 3]>)> {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in points {
        if p.iter().all(|x| x.is_finite()) {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        } else {
            out.invalid_points += 1;
        }
    }
    if out.invalid_points == points.len() {
        return None;
    }
    let origin: [f64; 3] = std::array::from_fn(|k| 0.5 * (lo[k] + hi[k]));
    let active: Vec<[f64; 3]> = points
        .iter()
        .filter(|p| p.iter().all(|x| x.is_finite()))
        .map(|p| [p[0] - origin[0], p[1] - origin[1], p[2] - origin[2]])
        .collect();
    Some((origin, active))
}

mod candidate;
mod curvature;
mod doubling;
mod grow;
mod pass;
mod prior;
mod refit;
mod saturation;
mod small_fruit;

pub use doubling::{doubling, DoublingSphere};
pub use grow::Grow;
use pass::Detector;
pub use prior::RadiusPrior;
pub use refit::Refit;
pub use saturation::{saturation, SaturationTest};
pub use small_fruit::SmallFruit;

#[cfg(any(test, feature = "testkit"))]
pub mod scene;

#[cfg(test)]
mod known_answers;

#[cfg(test)]
mod tests;

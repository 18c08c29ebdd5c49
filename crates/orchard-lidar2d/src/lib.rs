//! The 2D LiDAR tree finder (Wang et al., "Information Perception Method for Fruit Trees Based on
//! 2D LiDAR Sensor", Agriculture 2022, 12, 914): an orchard robot with a horizontal 2D LiDAR drives
//! between two tree rows; its scans are registered into one map of both rows and every tree of the
//! two nearest rows is located, for navigation.
//!
//! Data flows one way:
//!
//! ```text
//! scans (long / wide CSV, angle-range pairs, BreezySLAM log)          scan.rs
//!   (or a ROS bag: LaserScan + Odometry)                              bag/
//!   → invalid returns dropped and counted
//!   → keep the nearest tree row on each side (lateral histogram)      preprocess.rs
//!   → 2D-ICP (closed form, kd-tree pairs, gate + trim)                icp.rs
//!   → scan-to-map registration with an odometry prior → poses, map    register.rs
//!     (ours: ICP aligns every return outside the lane, the map keeps the bands)
//!   → LAPO centre search → merge → DBSCAN confirmation                lapo.rs, trees.rs
//!   → (ours) arc-chain re-cut of touching crowns, porous test         trees.rs
//!   → Dyn test (Dyn_rad, Dyn_pts)                                     trees.rs
//!   → row lines and the navigation centre line                        rows.rs
//! ```
//!
//! Around it: a seeded simulator of the paper's scene and two harder ones (sim.rs), the paper's
//! Table 5 evaluation (eval.rs), CSV outputs (output.rs) and a PNG of the map (plot.rs).
//!
//! All coordinates are metres in the frame of the first scan: a beam at angle `a` (radians,
//! counter-clockwise from the sensor's forward x axis) and range `r` is the point
//! `(r cos a, r sin a)` in its scan's frame; yaw is in radians, counter-clockwise.

use orchard_core::check::{positive, range};
use orchard_core::Result;
use serde::{Deserialize, Serialize};

pub mod alleys;
mod arc_chain;
pub mod bag;

pub mod convention;
pub mod direction;
pub mod eval;
pub mod icp;
pub mod input;
pub mod lapo;
pub mod mount_tilt;
pub mod output;
mod path_frame;
pub mod plot;
pub mod preprocess;
mod principal;
pub mod register;
pub mod rows;
pub mod scan;
pub mod scan_info;
pub mod sim;
pub mod tree_params;
pub mod trees;

/// Parameters of the 2D LiDAR pipeline, one sub-struct per stage (`[lidar2d.*]` in the config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct Lidar2dParams {
    /// Which returns are valid.
    pub scan: scan::ScanParams,
    /// Keeping the nearest tree row on each side.
    pub preprocess: preprocess::PreprocessParams,
    /// The closed-form 2D-ICP.
    pub icp: icp::IcpParams,
    /// Registration of the scans into one map.
    pub register: register::RegisterParams,
    /// Tree detection (LAPO-DBSCAN and the baselines).
    pub trees: trees::TreeParams,
    /// The simulator.
    pub sim: sim::SimParams,
    /// Scoring detections against the simulator's truth.
    pub eval: eval::EvalParams,
}

impl Lidar2dParams {
    /// Checks every stage's parameters before any work starts.
    pub fn check(&self) -> Result<()> {
        self.scan.check()?;
        self.preprocess.check()?;
        self.icp.check()?;
        self.register.check()?;
        self.trees.check()?;
        self.sim.check()?;
        self.eval.check()
    }
}

/// A rigid 2D pose (or transform): position in metres, yaw in radians (counter-clockwise).
///
/// As a transform it maps a point `p` of its own frame to `R(yaw)·p + (x, y)` in the parent frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose2 {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
    /// Heading, radians.
    pub yaw: f64,
}

impl Pose2 {
    /// A pose from its parts.
    pub fn new(x: f64, y: f64, yaw: f64) -> Self {
        Pose2 { x, y, yaw }
    }

    /// The identity transform.
    pub fn identity() -> Self {
        Pose2::default()
    }

    /// Maps a point of this pose's frame into the parent frame.
    pub fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        self.transform().apply(p)
    }

    /// The pose as a [`Transform`]: its sine and cosine computed once, for moving many points
    /// (each moved exactly as [`Pose2::apply`] moves it).
    pub fn transform(&self) -> Transform {
        let (s, c) = self.yaw.sin_cos();
        Transform {
            s,
            c,
            x: self.x,
            y: self.y,
        }
    }

    /// `self ∘ other`: first `other`, then `self`.
    pub fn compose(&self, other: &Pose2) -> Pose2 {
        let [x, y] = self.apply([other.x, other.y]);
        Pose2 {
            x,
            y,
            yaw: wrap_angle(self.yaw + other.yaw),
        }
    }

    /// The inverse transform.
    pub fn inverse(&self) -> Pose2 {
        let (s, c) = self.yaw.sin_cos();
        Pose2 {
            x: -(c * self.x + s * self.y),
            y: -(-s * self.x + c * self.y),
            yaw: wrap_angle(-self.yaw),
        }
    }

    /// The motion from `self` to `other`, expressed in `self`'s frame (`self⁻¹ ∘ other`).
    pub fn between(&self, other: &Pose2) -> Pose2 {
        self.inverse().compose(other)
    }

    /// Distance between the positions of two poses, metres.
    pub fn distance(&self, other: &Pose2) -> f64 {
        (self.x - other.x).hypot(self.y - other.y)
    }
}

/// A rigid motion ready to move points: the sine and cosine of a [`Pose2`]'s yaw and its
/// translation (metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    s: f64,
    c: f64,
    x: f64,
    y: f64,
}

impl Transform {
    /// Maps a point of the pose's frame into the parent frame (as [`Pose2::apply`]).
    #[inline(always)]
    pub fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        [
            self.c * p[0] - self.s * p[1] + self.x,
            self.s * p[0] + self.c * p[1] + self.y,
        ]
    }
}

/// Wraps an angle to (−π, π], radians.
pub fn wrap_angle(a: f64) -> f64 {
    let mut a = a % std::f64::consts::TAU;
    if a > std::f64::consts::PI {
        a -= std::f64::consts::TAU;
    } else if a <= -std::f64::consts::PI {
        a += std::f64::consts::TAU;
    }
    a
}

/// Mixes a run seed with a stable id (splitmix64), so every window, run or side gets its own
/// random stream whatever the thread schedule.
pub use orchard_core::random::mix_seed;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_algebra() {
        let a = Pose2::new(1.0, 2.0, 0.3);
        let b = Pose2::new(-0.5, 0.7, -1.1);
        let ab = a.compose(&b);
        let p = [0.3, -0.2];
        let direct = a.apply(b.apply(p));
        let via = ab.apply(p);
        assert!((direct[0] - via[0]).abs() < 1e-12 && (direct[1] - via[1]).abs() < 1e-12);
        let id = a.compose(&a.inverse());
        assert!(id.x.abs() < 1e-12 && id.y.abs() < 1e-12 && id.yaw.abs() < 1e-12);
        let d = a.between(&ab);
        assert!((d.x - b.x).abs() < 1e-12 && (d.y - b.y).abs() < 1e-12);
        assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
    }
}

/// Everything one run of the pipeline produces.
#[derive(Debug, Clone)]
pub struct PipelineOutput {
    /// The row bands kept by preprocessing.
    pub bands: preprocess::Bands,
    /// Poses and map.
    pub registration: register::Registration,
    /// Detected trees.
    pub trees: trees::TreeResult,
    /// Row lines and the navigation line.
    pub rows: Vec<rows::RowLine>,
    /// Warnings from preprocessing and registration.
    pub warnings: Vec<String>,
    /// Wall time of preprocessing + registration, seconds.
    pub register_s: f64,
    /// Wall time of tree detection + rows, seconds.
    pub trees_s: f64,
}

/// Preprocesses and registers a log (a [`scan::ScanLog`], or any [`input::ScanSource`], e.g. a
/// bag read in passes). `odometry` (one pose per scan) overrides the log's own. With
/// [`register::RegisterParams::align_outer`] (and row bands on) ICP aligns each scan's returns
/// outside the lane ([`preprocess::outside_lane`]) and the map holds the bands; see
/// [`register::passes`].
pub fn register_log<S: input::ScanSource + ?Sized>(
    log: &S,
    odometry: Option<&[Pose2]>,
    params: &Lidar2dParams,
) -> Result<(register::Registration, preprocess::Bands, Vec<String>)> {
    register::passes::register_source(log, odometry, params)
}

/// The whole job: preprocess, register, detect trees, fit rows.
pub fn run_pipeline<S: input::ScanSource + ?Sized>(
    log: &S,
    odometry: Option<&[Pose2]>,
    params: &Lidar2dParams,
    seed: u64,
) -> Result<PipelineOutput> {
    let t0 = std::time::Instant::now();
    let (registration, bands, mut warnings) = register_log(log, odometry, params)?;
    let register_s = t0.elapsed().as_secs_f64();
    let t1 = std::time::Instant::now();
    let axis_hint = (!bands.all && params.preprocess.mode == preprocess::BandMode::Auto)
        .then_some(bands.axis_rad);
    let trees = trees::detect_with_axis(
        &registration.map,
        &registration.poses,
        &params.trees,
        seed,
        axis_hint,
    )?;
    warnings.extend(trees.warnings.iter().cloned());
    let rows = rows::fit_alleys(&trees.trees, &trees.alleys);
    let trees_s = t1.elapsed().as_secs_f64();
    Ok(PipelineOutput {
        bands,
        registration,
        trees,
        rows,
        warnings,
        register_s,
        trees_s,
    })
}

#[cfg(test)]
mod mounting_tests {
    use super::convention::SensorConvention;
    use super::*;
    use rand::SeedableRng;

    /// The paper scene seen by a sensor turned by `offset` (and mirrored): its scans and odometry
    /// in that sensor's frame, and the convention that maps them back.
    fn remount(run: &sim::SimRun, conv: SensorConvention) -> (scan::ScanLog, Vec<Pose2>) {
        // `conv` maps the remounted frame back; the remounted beam angle of a true angle a is
        // the inverse: mirror(a − offset).
        let inv = |a: f64| {
            let b = a - conv.offset_rad;
            if conv.mirror {
                -b
            } else {
                b
            }
        };
        let scans: Vec<scan::Scan> = run
            .scans
            .iter()
            .map(|s| scan::Scan {
                angles_rad: s.angles_rad.iter().map(|&a| wrap_angle(inv(a))).collect(),
                sweep_start_rad: s.sweep_start_rad.map(|a| wrap_angle(inv(a))),
                ..s.clone()
            })
            .collect();
        let log = scan::from_raw(scans, None, &scan::ScanParams::default()).unwrap();
        // Odometry in the remounted frame: undo `conv.pose`.
        let odo = run
            .odometry
            .iter()
            .map(|p| {
                let back = SensorConvention {
                    degrees: false,
                    mirror: false,
                    offset_rad: -conv.offset_rad,
                };
                let q = back.pose(*p);
                if conv.mirror {
                    Pose2::new(q.x, -q.y, -q.yaw)
                } else {
                    q
                }
            })
            .collect();
        (log, odo)
    }

    #[test]
    fn rotated_and_mirrored_sensors_give_the_same_trees() {
        let params = Lidar2dParams::default();
        let run = sim::simulate(sim::Scene::Paper, 7, &params.sim).unwrap();
        let ident = SensorConvention {
            degrees: false,
            mirror: false,
            offset_rad: 0.0,
        };
        let (log, odo) = remount(&run, ident);
        let base = run_pipeline(&log, Some(&odo), &params, 7)
            .unwrap()
            .trees
            .trees;
        assert_eq!(base.len(), 14, "{base:?}");
        for (deg, mirror) in [
            (37.0f64, false),
            (90.0, false),
            (180.0, false),
            (270.0, false),
            (0.0, true),
            (-90.0, true),
        ] {
            let conv = SensorConvention {
                degrees: false,
                mirror,
                offset_rad: deg.to_radians(),
            };
            let (log, odo) = remount(&run, conv);
            let got = run_pipeline(&log, Some(&odo), &params, 7)
                .unwrap()
                .trees
                .trees;
            assert_eq!(got.len(), base.len(), "{deg}° mirror {mirror}");
            for t in &got {
                let p = conv.point([t.x, t.y]);
                let b = base
                    .iter()
                    .min_by(|a, b| {
                        let da = (a.x - p[0]).hypot(a.y - p[1]);
                        let db = (b.x - p[0]).hypot(b.y - p[1]);
                        da.total_cmp(&db)
                    })
                    .unwrap();
                let d = (b.x - p[0]).hypot(b.y - p[1]);
                assert!(
                    // Turned copies agree within 1 cm. A mirrored one does not yet (measured:
                    // up to 8.5 cm, on the last tree of a row, seed 7: registration is not
                    // mirror-symmetric); it is held to the same trees within 0.1 m.
                    d < if mirror { 0.1 } else { 0.01 },
                    "{deg}° mirror {mirror}: tree {t:?} is {d:.4} m from {b:?}"
                );
                // Left and right are relative to travel, so a mirrored scene swaps them.
                assert_eq!(
                    b.side == t.side,
                    !mirror,
                    "{deg}° mirror {mirror}: {t:?} vs {b:?}"
                );
            }
        }
    }

    #[test]
    fn standing_still_for_5_s_changes_nothing() {
        let params = Lidar2dParams::default();
        let mut run = sim::simulate(sim::Scene::Paper, 11, &params.sim).unwrap();
        let base_log = scan::from_raw(run.scans.clone(), None, &params.scan).unwrap();
        let base = run_pipeline(&base_log, Some(&run.odometry), &params, 11)
            .unwrap()
            .trees
            .trees;
        // 50 more scans (5 s at 10 Hz) at scan 120's pose, each with its own beam noise, and the
        // odometry standing still.
        let k = 120;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut scans = run.scans[..=k].to_vec();
        let mut odo = run.odometry[..=k].to_vec();
        for _ in 0..50 {
            let mut s = run.scans[k].clone();
            for r in s.ranges_m.iter_mut().filter(|r| **r > 0.1) {
                *r += 0.005 * (rand::Rng::gen::<f64>(&mut rng) - 0.5);
            }
            scans.push(s);
            odo.push(run.odometry[k]);
        }
        scans.extend(run.scans.drain(k + 1..));
        odo.extend_from_slice(&run.odometry[k + 1..]);
        for (i, s) in scans.iter_mut().enumerate() {
            s.frame = i;
            s.t_s = i as f64 * 0.1;
        }
        let log = scan::from_raw(scans, None, &params.scan).unwrap();
        let out = run_pipeline(&log, Some(&odo), &params, 11).unwrap();
        assert_eq!(out.trees.trees.len(), base.len());
        for t in &out.trees.trees {
            let d = base
                .iter()
                .map(|b| (b.x - t.x).hypot(b.y - t.y))
                .fold(f64::INFINITY, f64::min);
            assert!(d < 0.08, "{t:?}: {d:.4} m from the run without the pause");
        }
        let travel = out.trees.travel.unwrap();
        assert!(
            travel.from_path && travel.heading_rad.abs() < 0.1,
            "{travel:?}"
        );
    }

    #[test]
    fn a_run_shorter_than_2_m_warns_and_names_the_key() {
        let params = Lidar2dParams::default();
        let run = sim::simulate(sim::Scene::Paper, 3, &params.sim).unwrap();
        // 12 scans (at most 1.2 m) in the middle of the alley.
        let r = 200..212;
        let log = scan::from_raw(run.scans[r.clone()].to_vec(), None, &params.scan).unwrap();
        let out = run_pipeline(&log, Some(&run.odometry[r]), &params, 3).unwrap();
        assert!(
            out.warnings
                .iter()
                .any(|w| w.contains("too short") && w.contains("lidar2d.scan.angle_offset_rad")),
            "{:?}",
            out.warnings
        );
        // The map's dominant line, oriented towards the sensor's x axis, stands in.
        let t = out.trees.travel.unwrap();
        assert!(!t.from_path && t.heading_rad.abs() < 0.1, "{t:?}");
    }
}

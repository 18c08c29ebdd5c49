//! A seeded simulator of the paper's scene and three harder ones, with truth trees and poses.
//!
//! World frame: the paper's (x across the rows, y along them, metres); the robot drives +y. Scenes
//! ([`Scene`]):
//! - `paper`: the 14 trees of the paper's Tables 3–4 (centres as listed, radius = outline length
//!   / 2π), one more row behind each side, the robot from y = −2 to 23 m.
//! - `long`: 100 m of two rows, 3 m apart along the row (±0.15 m), random radii in
//!   [0.42, 0.80] m, one missing tree (left) and one forked, two-lobed crown (right).
//! - `hard`: nearly touching, strongly lobed crowns (gaps of 0.05–0.25 m), posts in the row line,
//!   a standing worker at the left row and a walking one along the right row, a fruit bin in a
//!   gap, twice the noise, 5 % dropouts and tilt bumps that put ground hits into the scan.
//! - `dense`: harder still, with no crown size to lean on (module `dense`): crown size and
//!   foliage depth drawn per run, touching and overlapping lobed crowns with foliage gaps,
//!   walking people, posts, a bin, twice the vibration and a 5 s pause.
//! - `serpentine`: three rows and two alleys (module `serpentine`): up the first alley, a U-turn
//!   on a half circle at the headland, back down the second; the middle row is seen from both.
//!
//! Crowns are star-shaped polygons `r(θ) = r0·(1 + Σ_k a_k cos(kθ + φ_k))`, k = 2..5 (no k = 1
//! term, so the nominal centre stays the centre), porous: a beam passes through a crown with a
//! small probability (leaf gap) and otherwise stops a random depth (exponential, 6 cm mean)
//! inside the outline. The robot drives at a speed drawn in [`SimParams::speed_mps`], with a
//! slow heading wobble, lateral wander and per-scan vibration (pose jitter); beams are ray-cast
//! at 360°/2000 with range noise (Gaussian, clipped at ±3 cm in the paper and long scenes). The
//! sensor's own mount returns 0.05 m at the back (below the minimum range: the "zero points").
//! Odometry is the true motion with a scale error and yaw noise.

use super::scan::Scan;
use super::trees::Side;
use super::{mix_seed, wrap_angle, Pose2};
use orchard_core::random::standard_normal as gauss;
use orchard_core::{Error, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI, TAU};

mod dense;
mod scenes;
mod serpentine;
mod tilt;

/// The simulated scenes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scene {
    /// The paper's 14 trees.
    Paper,
    /// 100 m of rows with a missing and a forked tree.
    Long,
    /// Touching lobed crowns, posts, workers, a bin, noise, dropouts, tilt bumps.
    Hard,
    /// Harder: crowns of a size and spacing drawn per run (0.35–0.75 m radius), touching and
    /// lobed, dense or filled foliage with gaps, walking people, posts, a bin, a 5 s pause.
    Dense,
    /// Three rows, two alleys: up the first, a U-turn at the headland, back down the second.
    Serpentine,
}

impl std::str::FromStr for Scene {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "paper" => Ok(Scene::Paper),
            "long" => Ok(Scene::Long),
            "hard" => Ok(Scene::Hard),
            "dense" => Ok(Scene::Dense),
            "serpentine" => Ok(Scene::Serpentine),
            _ => Err(Error::param(
                "scene",
                format!("`{s}`: expected paper, long, hard, dense or serpentine"),
            )),
        }
    }
}

impl std::fmt::Display for Scene {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Scene::Paper => "paper",
            Scene::Long => "long",
            Scene::Hard => "hard",
            Scene::Dense => "dense",
            Scene::Serpentine => "serpentine",
        })
    }
}

/// Simulator parameters (the hard scene doubles the noise and adds dropouts and bumps).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimParams {
    /// Driving speed range, m/s (one speed per run, ±10 % fluctuation).
    pub speed_mps: [f64; 2],
    /// Beams per 360° scan.
    pub beams: usize,
    /// Scan rate, Hz.
    pub rate_hz: f64,
    /// Sensor range, metres.
    pub max_range_m: f64,
    /// Range noise standard deviation, metres.
    pub noise_sigma_m: f64,
    /// Range noise clip, metres (the paper's ±30 mm).
    pub noise_max_m: f64,
    /// Heading wobble amplitude, radians.
    pub wobble_rad: f64,
    /// Per-scan vibration (yaw jitter), radians.
    pub vibration_rad: f64,
    /// Per-scan vibration (position jitter), metres.
    pub vibration_m: f64,
    /// Probability that a beam passes through a crown (leaf gap).
    pub leaf_gap: f64,
    /// Odometry scale error, standard deviation (fraction).
    pub odometry_scale_sigma: f64,
    /// Odometry yaw noise per scan, radians.
    pub odometry_yaw_sigma_rad: f64,
    /// Tilt of the scan plane (our option, 0: level): the pitch and roll of every scan are a
    /// slowly varying series of this standard deviation, radians, and the crowns get a height
    /// (foliage from a base height of 0.4–0.6 m, a trunk below), so a tilted plane cuts the far
    /// crowns at other heights (module `tilt`).
    pub tilt_rad: f64,
    /// Height of the scan plane above the ground, metres (with [`SimParams::tilt_rad`]).
    pub sensor_height_m: f64,
    /// A spinning sensor (our option; false: every beam of a scan from one pose): beam `k` of
    /// `n`, at angle −π + k·2π/n, is cast `k/n` of a scan interval after the scan's stamp, from
    /// the pose moved that far along the sensor's heading at the current speed (the rotation
    /// during one sweep is left out), as a real 10 Hz LiDAR takes its beams one after another.
    pub sweep: bool,
    /// Bearing of the first beam of each scan in the file and, with [`SimParams::sweep`], where
    /// the sweep starts, radians (our option; default −π, behind the robot, where its mount
    /// hides the beams): the beams run counter-clockwise from the one nearest this bearing, so
    /// −π/2 starts a scan (and its sweep) at the robot's right, facing the right row.
    pub first_beam_rad: f64,
}

/// The largest [`SimParams::tilt_rad`] accepted is just below this, radians (about 11.5°).
pub const MAX_TILT_RAD: f64 = 0.2;

impl Default for SimParams {
    fn default() -> Self {
        SimParams {
            speed_mps: [0.3, 1.0],
            beams: 2000,
            rate_hz: 10.0,
            max_range_m: 30.0,
            noise_sigma_m: 0.01,
            noise_max_m: 0.03,
            wobble_rad: 0.035,
            vibration_rad: 0.003,
            vibration_m: 0.005,
            leaf_gap: 0.05,
            odometry_scale_sigma: 0.02,
            odometry_yaw_sigma_rad: 0.002,
            tilt_rad: 0.0,
            sensor_height_m: 0.9,
            sweep: false,
            first_beam_rad: -std::f64::consts::PI,
        }
    }
}

impl SimParams {
    /// Checks the parameters.
    pub fn check(&self) -> Result<()> {
        super::range("lidar2d.sim.speed_mps", self.speed_mps)?;
        super::positive("lidar2d.sim.speed_mps", self.speed_mps[0])?;
        if self.beams < 8 {
            return Err(Error::param("lidar2d.sim.beams", "must be at least 8"));
        }
        super::positive("lidar2d.sim.rate_hz", self.rate_hz)?;
        if !(self.first_beam_rad.is_finite() && self.first_beam_rad.abs() <= TAU) {
            return Err(Error::param(
                "lidar2d.sim.first_beam_rad",
                "must be a bearing within ±2π radians",
            ));
        }
        super::positive("lidar2d.sim.max_range_m", self.max_range_m)?;
        if !(0.0..MAX_TILT_RAD).contains(&self.tilt_rad) {
            return Err(Error::param(
                "lidar2d.sim.tilt_rad",
                "must be in [0, 0.2) radians",
            ));
        }
        super::positive("lidar2d.sim.sensor_height_m", self.sensor_height_m)?;
        if !(0.0..1.0).contains(&self.leaf_gap) {
            return Err(Error::param("lidar2d.sim.leaf_gap", "must be in [0, 1)"));
        }
        Ok(())
    }
}

/// A true tree (world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthTree {
    /// Side of the lane.
    pub side: Side,
    /// Centre x, metres.
    pub x: f64,
    /// Centre y, metres.
    pub y: f64,
    /// Nominal crown radius, metres.
    pub radius_m: f64,
    /// Row number across the field, from 1: the first alley's left row is 1, numbers grow to
    /// its right (0 = unknown).
    pub row: usize,
}

/// One simulated run.
#[derive(Debug, Clone)]
pub struct SimRun {
    /// The scene.
    pub scene: Scene,
    /// Scans with every beam (0 = no return).
    pub scans: Vec<Scan>,
    /// True sensor poses, world frame.
    pub truth_poses: Vec<Pose2>,
    /// Odometry poses (own frame, starting at identity).
    pub odometry: Vec<Pose2>,
    /// The trees of the two nearest rows, world frame.
    pub truth_trees: Vec<TruthTree>,
}

impl SimRun {
    /// Truth poses and trees in the frame of the first scan (the frame of every output).
    pub fn truth_in_first_frame(&self) -> (Vec<Pose2>, Vec<TruthTree>) {
        let inv = self.truth_poses[0].inverse();
        let poses = self.truth_poses.iter().map(|p| inv.compose(p)).collect();
        let trees = self
            .truth_trees
            .iter()
            .map(|t| {
                let [x, y] = inv.apply([t.x, t.y]);
                TruthTree { x, y, ..*t }
            })
            .collect();
        (poses, trees)
    }

    /// Turns the sensor against the robot: every beam angle grows by `turn_rad` (so +π/2 gives a
    /// sensor with +x to the robot's right and +y forward); poses and odometry follow (they are
    /// the sensor's), the trees stay where they are.
    pub fn turn_sensor(&mut self, turn_rad: f64) {
        if turn_rad == 0.0 {
            return;
        }
        for s in &mut self.scans {
            for a in &mut s.angles_rad {
                *a = wrap_angle(*a + turn_rad);
            }
            s.sweep_start_rad = s.sweep_start_rad.map(|a| wrap_angle(a + turn_rad));
        }
        let mount = Pose2::new(0.0, 0.0, -turn_rad);
        for p in &mut self.truth_poses {
            *p = p.compose(&mount);
        }
        let conv = super::convention::SensorConvention {
            degrees: false,
            mirror: false,
            offset_rad: turn_rad,
        };
        for p in &mut self.odometry {
            *p = conv.pose(*p);
        }
    }

    /// Distance driven, metres.
    pub fn distance_m(&self) -> f64 {
        self.truth_poses
            .windows(2)
            .map(|w| w[0].distance(&w[1]))
            .sum()
    }
}

/// An obstacle outline (world frame).
struct Obstacle {
    verts: Vec<[f64; 2]>,
    centre: [f64; 2],
    rmax: f64,
    porous: bool,
    /// Mean depth a beam reaches into a porous outline, metres.
    depth_m: f64,
    /// Foliage gaps: bearings (from the centre, radians) and half widths where beams pass
    /// through with [`FOLIAGE_GAP_PASS`].
    gaps: Vec<(f64, f64)>,
    /// A crown's base height and trunk (only with a tilting scan plane; `None`: a vertical
    /// prism).
    base: Option<tilt::CrownBase>,
}

/// The chance that a beam passes through a crown's foliage gap.
const FOLIAGE_GAP_PASS: f64 = 0.8;

fn polygon(centre: [f64; 2], r0: f64, harm: &[(f64, f64, f64)], n: usize) -> Obstacle {
    let verts: Vec<[f64; 2]> = (0..n)
        .map(|i| {
            let th = i as f64 * TAU / n as f64;
            let f: f64 = 1.0
                + harm
                    .iter()
                    .map(|(k, a, ph)| a * (k * th + ph).cos())
                    .sum::<f64>();
            let r = r0 * f.max(0.3);
            [centre[0] + r * th.cos(), centre[1] + r * th.sin()]
        })
        .collect();
    let rmax = verts
        .iter()
        .map(|v| (v[0] - centre[0]).hypot(v[1] - centre[1]))
        .fold(0.0, f64::max);
    Obstacle {
        verts,
        centre,
        rmax,
        porous: true,
        depth_m: 0.06,
        gaps: Vec::new(),
        base: None,
    }
}

fn solid_circle(centre: [f64; 2], r: f64) -> Obstacle {
    let mut o = polygon(centre, r, &[], 16);
    o.porous = false;
    o
}

fn solid_box(centre: [f64; 2], hx: f64, hy: f64) -> Obstacle {
    let verts = vec![
        [centre[0] - hx, centre[1] - hy],
        [centre[0] + hx, centre[1] - hy],
        [centre[0] + hx, centre[1] + hy],
        [centre[0] - hx, centre[1] + hy],
    ];
    Obstacle {
        verts,
        centre,
        rmax: hx.hypot(hy),
        porous: false,
        depth_m: 0.0,
        gaps: Vec::new(),
        base: None,
    }
}

/// A fruit bin (1.2 × 1.0 m, its long side along the row) standing in a row's gap at `centre`;
/// returns its half-length along the row, metres (the next crown's spacing starts there).
fn fruit_bin(centre: [f64; 2], statics: &mut Vec<Obstacle>) -> f64 {
    statics.push(solid_box(centre, 0.5, 0.6));
    0.6
}

fn harmonics(rng: &mut ChaCha8Rng, max_amp: f64) -> Vec<(f64, f64, f64)> {
    (2..=5)
        .map(|k| {
            (
                k as f64,
                rng.gen_range(0.0..max_amp),
                rng.gen_range(0.0..TAU),
            )
        })
        .collect()
}

/// A moving worker: start position, velocity (m/s), radius.
struct Walker {
    start: [f64; 2],
    vel: [f64; 2],
    r: f64,
}

/// A scene: its obstacles, truth and how the robot drives through it.
struct World {
    statics: Vec<Obstacle>,
    walkers: Vec<Walker>,
    truth: Vec<TruthTree>,
    lane_x: f64,
    y0: f64,
    y1: f64,
    noise_scale: f64,
    dropout: f64,
    bumps: bool,
    /// The robot stops at this y for this many seconds.
    pause: Option<(f64, f64)>,
    /// Scale of the per-scan vibration.
    vibration_scale: f64,
    /// How the robot drives.
    route: Route,
}

/// The robot's route: its progress `p` (metres, from `World::y0`) gives a position and heading.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Route {
    /// Along +y at `lane_x`, from `y0` to `y1`.
    Straight,
    /// Up the alley at `lane_x` to `y1`, a half circle of this radius (metres) turning right at
    /// the headland, then down the next alley (at `lane_x + 2·radius`) to `y0`.
    Serpentine(f64),
}

impl Route {
    /// The progress at which the route ends.
    fn end(&self, w: &World) -> f64 {
        match *self {
            Route::Straight => w.y1,
            Route::Serpentine(r) => w.y1 + PI * r + (w.y1 - w.y0),
        }
    }

    /// Position and heading (radians) at progress `p` of a turning route (`Serpentine`).
    fn at(&self, w: &World, p: f64) -> ([f64; 2], f64) {
        let r = match *self {
            Route::Straight => return ([w.lane_x, p], FRAC_PI_2),
            Route::Serpentine(r) => r,
        };
        if p <= w.y1 {
            ([w.lane_x, p], FRAC_PI_2)
        } else if p <= w.y1 + PI * r {
            let phi = (p - w.y1) / r;
            (
                [w.lane_x + r - r * phi.cos(), w.y1 + r * phi.sin()],
                FRAC_PI_2 - phi,
            )
        } else {
            let q = p - w.y1 - PI * r;
            ([w.lane_x + 2.0 * r, w.y1 - q], -FRAC_PI_2)
        }
    }
}

/// The row number of a tree of a one-alley scene: 1 on the left, 2 on the right.
fn side_row(side: Side) -> usize {
    match side {
        Side::Left => 1,
        Side::Right => 2,
    }
}

fn behind_row(rng: &mut ChaCha8Rng, x: f64, y0: f64, y1: f64, out: &mut Vec<Obstacle>) {
    let mut y = y0;
    while y < y1 {
        let r = rng.gen_range(0.45..0.8);
        let h = harmonics(rng, 0.06);
        out.push(polygon([x + rng.gen_range(-0.2..0.2), y], r, &h, 48));
        y += 3.0 + rng.gen_range(-0.2..0.2);
    }
}

fn build(scene: Scene, rng: &mut ChaCha8Rng) -> World {
    match scene {
        Scene::Paper => scenes::paper_world(rng),
        Scene::Long => scenes::long_world(rng),
        Scene::Hard => scenes::hard_world(rng),
        Scene::Dense => dense::dense_world(rng),
        Scene::Serpentine => serpentine::serpentine_world(rng),
    }
}

/// How the robot sways about its route in one run: a slow wander across the direction of
/// travel (0.1 m), a yaw wobble, and vibration (radians, metres, per scan).
struct Sway {
    wobble_rad: f64,
    wob_period: f64,
    wob_phase: f64,
    wander_period: f64,
    wander_phase: f64,
    vib_rad: f64,
    vib_m: f64,
}

impl Sway {
    /// The true pose at route position `y` (metres along the route) after `tm` seconds of
    /// driving.
    /// The pose at `y`, `tm` without the vibration: the sensor's smooth motion, which a
    /// sweep follows between two scans.
    fn smooth_pose(&self, world: &World, y: f64, tm: f64) -> Pose2 {
        let quiet = Sway {
            vib_rad: 0.0,
            vib_m: 0.0,
            ..*self
        };
        // No noise is drawn with the vibration at zero; the generator is a throwaway.
        quiet.pose(world, y, tm, &mut ChaCha8Rng::seed_from_u64(0))
    }

    fn pose(&self, world: &World, y: f64, tm: f64, rng: &mut ChaCha8Rng) -> Pose2 {
        let wander = 0.1 * (TAU * tm / self.wander_period + self.wander_phase).sin();
        if world.route == Route::Straight {
            let yaw = FRAC_PI_2
                + self.wobble_rad * (TAU * tm / self.wob_period + self.wob_phase).sin()
                + self.vib_rad * gauss(rng);
            Pose2::new(
                world.lane_x + wander + self.vib_m * gauss(rng),
                y + self.vib_m * gauss(rng),
                wrap_angle(yaw),
            )
        } else {
            // Wander across the direction of travel (to its right), wobble about it.
            let ([cx, cy], h) = world.route.at(world, y);
            let yaw = h
                + self.wobble_rad * (TAU * tm / self.wob_period + self.wob_phase).sin()
                + self.vib_rad * gauss(rng);
            Pose2::new(
                cx + wander * h.sin() + self.vib_m * gauss(rng),
                cy - wander * h.cos() + self.vib_m * gauss(rng),
                wrap_angle(yaw),
            )
        }
    }
}

/// Simulates one run of `scene` with `seed`.
pub fn simulate(scene: Scene, seed: u64, params: &SimParams) -> Result<SimRun> {
    params.check()?;
    let scene_id = match scene {
        Scene::Paper => 1,
        Scene::Long => 2,
        Scene::Hard => 3,
        Scene::Dense => 4,
        Scene::Serpentine => 5,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(seed, scene_id));
    let mut world = build(scene, &mut rng);
    // The tilt draws from a stream of its own: without it the run is unchanged.
    let mut tilt_rng = ChaCha8Rng::seed_from_u64(mix_seed(seed, 100 + scene_id));
    let tilting = params.tilt_rad > 0.0;
    if tilting {
        tilt::raise_crowns(&mut world.statics, &mut tilt_rng);
    }
    let mut plane = tilt::Tilt::level(params.sensor_height_m);
    let speed = rng.gen_range(params.speed_mps[0]..=params.speed_mps[1]);
    let dt = 1.0 / params.rate_hz;
    let wob_period = rng.gen_range(4.0..9.0);
    let wob_phase = rng.gen_range(0.0..TAU);
    let wander_period = rng.gen_range(8.0..15.0);
    let wander_phase = rng.gen_range(0.0..TAU);
    let sway = Sway {
        wobble_rad: params.wobble_rad,
        wob_period,
        wob_phase,
        wander_period,
        wander_phase,
        vib_rad: params.vibration_rad * world.vibration_scale,
        vib_m: params.vibration_m * world.vibration_scale,
    };
    let speed_period = rng.gen_range(5.0..10.0);
    let odo_scale = 1.0 + params.odometry_scale_sigma * gauss(&mut rng);
    let odo_bias = params.odometry_yaw_sigma_rad * 0.2 * gauss(&mut rng);
    let mut poses = Vec::new();
    let mut scans = Vec::new();
    let mut odometry = Vec::new();
    let mut y = world.y0;
    let mut t = 0.0;
    let mut odo = Pose2::identity();
    let mut prev_true: Option<Pose2> = None;
    let mut bump_until = -1.0;
    let mut bump_pitch = 0.0;
    let mut next_bump = rng.gen_range(1.0..4.0);
    let inc = TAU / params.beams as f64;
    let noise_sigma = params.noise_sigma_m * world.noise_scale;
    let noise_max = params.noise_max_m * world.noise_scale;
    let first =
        ((params.first_beam_rad + PI).rem_euclid(TAU) / inc).round() as usize % params.beams;
    let beams = Beams {
        params,
        inc,
        first,
        noise_sigma,
        noise_max,
        dropout: world.dropout,
    };
    // Seconds stood still so far; wander and wobble follow the driving time only.
    let mut paused_s = 0.0;
    let mut pause = world.pause;
    let end = world.route.end(&world);
    while y <= end {
        let tm = t - paused_s;
        let pose = sway.pose(&world, y, tm, &mut rng);
        if let Some(p) = prev_true {
            let d = p.between(&pose);
            let noisy = Pose2::new(
                d.x * odo_scale,
                d.y * odo_scale,
                d.yaw + odo_bias + params.odometry_yaw_sigma_rad * gauss(&mut rng),
            );
            odo = odo.compose(&noisy);
        }
        odometry.push(odo);
        prev_true = Some(pose);
        if world.bumps && t >= next_bump {
            bump_until = t + 0.2;
            bump_pitch = rng.gen_range(2.0f64..5.0).to_radians();
            next_bump = t + rng.gen_range(2.0..5.0);
        }
        let pitch = if t < bump_until { bump_pitch } else { 0.0 };
        let tilt = if tilting {
            plane = plane.next(params.tilt_rad, &mut tilt_rng);
            Some(plane)
        } else {
            None
        };
        let mut ranges = vec![f64::INFINITY; params.beams];
        // With a sweep: the sensor's smooth motion over one scan interval, in its own frame
        // (none while it stands still).
        let sweep = if params.sweep && !matches!(pause, Some((at, _)) if y >= at) {
            let v = speed * (1.0 + 0.1 * (TAU * tm / speed_period).sin());
            let here = sway.smooth_pose(&world, y, tm);
            Some(here.between(&sway.smooth_pose(&world, y + v * dt, tm + dt)))
        } else {
            None
        };
        for o in &world.statics {
            beams.cast(o, pose, sweep, tilt, &mut ranges, &mut rng);
        }
        for w in &world.walkers {
            let c = [w.start[0] + w.vel[0] * t, w.start[1] + w.vel[1] * t];
            let o = solid_circle(c, w.r);
            beams.cast(&o, pose, sweep, tilt, &mut ranges, &mut rng);
        }
        let mut angles = beams.finish(&mut ranges, pitch, tilt, &mut rng);
        // The file's beams from the first one on (the sweep's order).
        angles.rotate_left(beams.first);
        ranges.rotate_left(beams.first);
        scans.push(Scan {
            frame: scans.len(),
            t_s: t,
            angles_rad: angles,
            ranges_m: ranges,
            sweep_start_rad: params.sweep.then_some(-PI + beams.first as f64 * inc),
        });
        poses.push(pose);
        t += dt;
        if let Some((at, secs)) = pause {
            if y >= at {
                paused_s += dt;
                if paused_s >= secs {
                    pause = None;
                }
                continue;
            }
        }
        let v = speed * (1.0 + 0.1 * (TAU * tm / speed_period).sin());
        y += v * dt;
    }
    Ok(SimRun {
        scene,
        scans,
        truth_poses: poses,
        odometry,
        truth_trees: world.truth,
    })
}

/// How the scanner's beams are laid out and disturbed in one run.
struct Beams<'a> {
    params: &'a SimParams,
    /// The first beam of the file and of the sweep (beam `k` lies at −π + k·inc).
    first: usize,
    /// Angle between beams, radians.
    inc: f64,
    /// Range noise sd and bound, metres.
    noise_sigma: f64,
    noise_max: f64,
    /// Share of beams that return nothing.
    dropout: f64,
}

impl Beams<'_> {
    /// Shortens the ranges of the beams from `pose` that hit obstacle `o` (a porous crown lets
    /// some through and is hit somewhat inside its outline); with a `tilt`, the crowns are cut
    /// at the height each beam is at and the ranges are slant ranges.
    fn cast(
        &self,
        o: &Obstacle,
        pose: Pose2,
        sweep: Option<Pose2>,
        tilt: Option<tilt::Tilt>,
        ranges: &mut [f64],
        rng: &mut ChaCha8Rng,
    ) {
        let (params, inc) = (self.params, self.inc);
        let (dx, dy) = (o.centre[0] - pose.x, o.centre[1] - pose.y);
        let d = dx.hypot(dy);
        // The beams that can reach the obstacle, from anywhere along the sweep's motion.
        let (shift, turn) = sweep.map_or((0.0, 0.0), |m| (m.x.hypot(m.y), m.yaw.abs()));
        let reach = o.rmax + shift;
        if d <= reach + 0.05 || d - o.rmax > params.max_range_m {
            return;
        }
        let phi = wrap_angle(dy.atan2(dx) - pose.yaw);
        let alpha = (reach / d).asin() + turn;
        let k0 = ((phi - alpha + PI) / inc).floor() as i64;
        let k1 = ((phi + alpha + PI) / inc).ceil() as i64;
        let n = params.beams as f64;
        for kk in k0..=k1 {
            let k = kk.rem_euclid(params.beams as i64) as usize;
            // Beam k is taken k/n of the way through the sweep, from the pose moved that far.
            let at = match sweep {
                None => pose,
                Some(m) => {
                    let f = ((k + params.beams - self.first) % params.beams) as f64 / n;
                    pose.compose(&Pose2::new(m.x * f, m.y * f, m.yaw * f))
                }
            };
            let a = -PI + k as f64 * inc + at.yaw;
            let origin = [at.x, at.y];
            let dir = [a.cos(), a.sin()];
            let (found, elevation) = match tilt {
                None => (
                    ray_polygon(origin, dir, &o.verts).map(|t| (t, !o.porous)),
                    0.0,
                ),
                Some(tl) => {
                    let e = tl.elevation(-PI + k as f64 * inc);
                    (tilt::hit(o, origin, dir, e, tl.height_m), e)
                }
            };
            if let Some((tt, solid)) = found {
                let tt = if !solid {
                    let pass = if o.gaps.is_empty() {
                        params.leaf_gap
                    } else {
                        let hit = [origin[0] + tt * dir[0], origin[1] + tt * dir[1]];
                        let bearing = (hit[1] - o.centre[1]).atan2(hit[0] - o.centre[0]);
                        let in_gap = o
                            .gaps
                            .iter()
                            .any(|&(b, hw)| wrap_angle(bearing - b).abs() < hw);
                        if in_gap {
                            FOLIAGE_GAP_PASS
                        } else {
                            params.leaf_gap
                        }
                    };
                    if rng.gen::<f64>() < pass {
                        continue;
                    }
                    let depth = -o.depth_m * (1.0 - rng.gen::<f64>()).ln();
                    tt + depth.min(0.4 * o.rmax)
                } else {
                    tt
                };
                let tt = if tilt.is_some() {
                    tt / elevation.cos()
                } else {
                    tt
                };
                if tt < ranges[k] {
                    ranges[k] = tt;
                }
            }
        }
    }

    /// The beam angles of a scan; the ranges get the ground seen when the sensor pitches, the
    /// mount behind the sensor, the dropouts (0) and the range noise.
    fn finish(
        &self,
        ranges: &mut [f64],
        pitch: f64,
        tilt: Option<tilt::Tilt>,
        rng: &mut ChaCha8Rng,
    ) -> Vec<f64> {
        let (params, inc) = (self.params, self.inc);
        let (noise_sigma, noise_max) = (self.noise_sigma, self.noise_max);
        let mut angles = Vec::with_capacity(params.beams);
        for (k, r) in ranges.iter_mut().enumerate() {
            let a = -PI + k as f64 * inc;
            angles.push(a);
            if pitch > 0.0 && a.cos() > 0.05 {
                let rg = 0.65 / (pitch.sin() * a.cos());
                if rg < *r {
                    *r = rg;
                }
            }
            if let Some(rg) = tilt.and_then(|t| t.ground_range(t.elevation(a))) {
                *r = r.min(rg);
            }
            if a.abs() > 170f64.to_radians() {
                *r = 0.05; // the mount behind the sensor
                continue;
            }
            if !r.is_finite() || *r > params.max_range_m || rng.gen::<f64>() < self.dropout {
                *r = 0.0;
                continue;
            }
            *r += (noise_sigma * gauss(rng)).clamp(-noise_max, noise_max);
        }
        angles
    }
}

/// Distance along the ray `o + t·d` to the nearest polygon edge, if any.
fn ray_polygon(o: [f64; 2], d: [f64; 2], verts: &[[f64; 2]]) -> Option<f64> {
    let mut best = f64::INFINITY;
    let n = verts.len();
    for i in 0..n {
        let a = verts[i];
        let b = verts[(i + 1) % n];
        let e = [b[0] - a[0], b[1] - a[1]];
        let den = d[0] * e[1] - d[1] * e[0];
        if den.abs() < 1e-12 {
            continue;
        }
        let w = [a[0] - o[0], a[1] - o[1]];
        let t = (w[0] * e[1] - w[1] * e[0]) / den;
        let u = (w[0] * d[1] - w[1] * d[0]) / den;
        if t > 0.0 && (0.0..=1.0).contains(&u) && t < best {
            best = t;
        }
    }
    best.is_finite().then_some(best)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ray_hits_a_square() {
        let sq = solid_box([5.0, 0.0], 1.0, 1.0);
        let t = ray_polygon([0.0, 0.0], [1.0, 0.0], &sq.verts).unwrap();
        assert!((t - 4.0).abs() < 1e-12);
        assert!(ray_polygon([0.0, 0.0], [-1.0, 0.0], &sq.verts).is_none());
    }

    #[test]
    fn paper_scene_is_seeded_and_sees_its_trees() {
        let p = SimParams::default();
        let a = simulate(Scene::Paper, 3, &p).unwrap();
        let b = simulate(Scene::Paper, 3, &p).unwrap();
        assert_eq!(a.scans.len(), b.scans.len());
        assert_eq!(a.scans[10].ranges_m, b.scans[10].ranges_m);
        assert_eq!(a.truth_trees.len(), 14);
        assert_eq!(a.scans[0].ranges_m.len(), 2000);
        let d = a.distance_m();
        assert!((24.0..27.0).contains(&d), "{d}");
        // Some beams hit something within a few metres, in every scan.
        assert!(a.scans.iter().all(|s| s
            .ranges_m
            .iter()
            .filter(|r| **r > 0.5 && **r < 4.0)
            .count()
            > 50));
        let (tp, tt) = a.truth_in_first_frame();
        assert!(tp[0].x.abs() < 1e-12 && tp[0].yaw.abs() < 1e-12);
        // In the first frame the rows run along +x; left trees have y > 0.
        assert!(tt.iter().all(|t| (t.side == Side::Left) == (t.y > 0.0)));
        let long = simulate(Scene::Long, 1, &p).unwrap();
        assert_eq!(long.truth_trees.len(), 67);
        let hard = simulate(Scene::Hard, 1, &p).unwrap();
        assert!(hard.truth_trees.len() >= 20);
    }
}

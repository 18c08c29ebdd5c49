//! Scoring against the simulator's truth, as the paper's Table 5: positive detection rate (true
//! trees found / true trees) and false detection rate (false detections / detections), plus the
//! mean centre error of the found trees and the registration's trajectory error (RMS of the
//! position error over all scans) and end drift (position error of the last scan), all in the
//! frame of the first scan.
//!
//! A detection finds a true tree when their centres are within
//! [`EvalParams::match_distance_m`]; pairs are matched one to one, closest first.

use super::sim::{self, Scene, TruthTree};
use super::trees::{Side, Tree, TreeMethod};
use super::{Lidar2dParams, Pose2};
use orchard_core::{Error, Result};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Evaluation parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvalParams {
    /// A detection within this distance of a true tree finds it, metres.
    pub match_distance_m: f64,
    /// Register with the simulator's (noisy) odometry as prior.
    pub use_odometry: bool,
    /// Turn the sensor frame by this before running (every beam angle grows by it; truth and
    /// odometry follow), degrees: the pipeline must find the same trees at any mounting.
    pub sensor_turn_deg: f64,
}

impl Default for EvalParams {
    fn default() -> Self {
        EvalParams {
            match_distance_m: 0.5,
            use_odometry: true,
            sensor_turn_deg: 0.0,
        }
    }
}

impl EvalParams {
    /// Checks the parameters.
    pub fn check(&self) -> Result<()> {
        super::positive("lidar2d.eval.match_distance_m", self.match_distance_m)?;
        if !self.sensor_turn_deg.is_finite() {
            return Err(Error::param(
                "lidar2d.eval.sensor_turn_deg",
                "must be a finite number of degrees",
            ));
        }
        Ok(())
    }
}

/// Detection scores of one map.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DetectionScore {
    /// True trees.
    pub truth: usize,
    /// Detections.
    pub detections: usize,
    /// Detections matched to a true tree.
    pub matched: usize,
    /// Mean centre error of the matched detections, metres (0 when none).
    pub centre_error_m: f64,
    /// Largest centre error of the matched detections, metres.
    pub max_centre_error_m: f64,
    /// Matched detections whose true tree has a known row (truth row > 0).
    pub row_known: usize,
    /// Of those, the detections given the true tree's row.
    pub row_right: usize,
}

impl DetectionScore {
    /// True trees found / true trees.
    pub fn positive_rate(&self) -> f64 {
        if self.truth == 0 {
            1.0
        } else {
            self.matched as f64 / self.truth as f64
        }
    }

    /// False detections / detections.
    pub fn false_rate(&self) -> f64 {
        if self.detections == 0 {
            0.0
        } else {
            (self.detections - self.matched) as f64 / self.detections as f64
        }
    }
}

/// Matches detections to truth one to one, closest pairs first.
pub fn score_detections(
    det: &[Tree],
    truth: &[TruthTree],
    match_distance_m: f64,
) -> DetectionScore {
    let mut pairs = Vec::new();
    for (i, d) in det.iter().enumerate() {
        for (j, t) in truth.iter().enumerate() {
            let e = (d.x - t.x).hypot(d.y - t.y);
            if e <= match_distance_m {
                pairs.push((e, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut used_d = vec![false; det.len()];
    let mut used_t = vec![false; truth.len()];
    let mut s = DetectionScore {
        truth: truth.len(),
        detections: det.len(),
        ..Default::default()
    };
    let mut sum = 0.0;
    for (e, i, j) in pairs {
        if used_d[i] || used_t[j] {
            continue;
        }
        used_d[i] = true;
        used_t[j] = true;
        s.matched += 1;
        if truth[j].row > 0 {
            s.row_known += 1;
            s.row_right += usize::from(det[i].row == truth[j].row);
        }
        sum += e;
        s.max_centre_error_m = s.max_centre_error_m.max(e);
    }
    if s.matched > 0 {
        s.centre_error_m = sum / s.matched as f64;
    }
    s
}

/// Trajectory RMS error and end drift (metres) of `est` against `truth` (same frame, same length).
pub fn trajectory_error(est: &[Pose2], truth: &[Pose2]) -> (f64, f64) {
    let n = est.len().min(truth.len());
    if n == 0 {
        return (0.0, 0.0);
    }
    let sq: f64 = (0..n).map(|i| est[i].distance(&truth[i]).powi(2)).sum();
    ((sq / n as f64).sqrt(), est[n - 1].distance(&truth[n - 1]))
}

/// The scores of one simulated run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunScore {
    /// The run's seed.
    pub seed: u64,
    /// Detection scores.
    pub detection: DetectionScore,
    /// Trajectory RMS error, metres.
    pub trajectory_rms_m: f64,
    /// End drift, metres.
    pub end_drift_m: f64,
    /// Distance driven, metres.
    pub distance_m: f64,
    /// Scans in the run.
    pub scans: usize,
    /// Preprocessing + registration time, seconds.
    pub register_s: f64,
    /// Tree detection time, seconds.
    pub trees_s: f64,
    /// Whether the scans were deskewed, and (`"auto"`) why.
    pub deskew: super::register::DeskewOutcome,
}

/// Simulates, runs and scores one seeded run.
pub fn run_once(scene: Scene, seed: u64, params: &Lidar2dParams) -> Result<RunScore> {
    let mut run = sim::simulate(scene, seed, &params.sim)?;
    run.turn_sensor(params.eval.sensor_turn_deg.to_radians());
    let distance_m = run.distance_m();
    let (truth_poses, truth_trees) = run.truth_in_first_frame();
    let odometry = run.odometry.clone();
    let log = super::scan::from_raw(run.scans, None, &params.scan)?;
    let input = Truthed {
        log,
        odometry: Some(odometry),
        truth_poses,
        truth_trees,
        distance_m,
    };
    score(&input, params, seed)
}

/// Scans with their truth (trees and poses in the first scan's frame), ready to be scored.
#[derive(Debug, Clone)]
pub struct Truthed {
    /// The scans.
    pub log: super::scan::ScanLog,
    /// Odometry, one pose per scan (the registration prior when
    /// [`EvalParams::use_odometry`]).
    pub odometry: Option<Vec<Pose2>>,
    /// True poses, one per scan.
    pub truth_poses: Vec<Pose2>,
    /// True trees.
    pub truth_trees: Vec<TruthTree>,
    /// Distance driven, metres.
    pub distance_m: f64,
}

/// Runs the pipeline on `input` with `seed` and scores it.
pub fn score(input: &Truthed, params: &Lidar2dParams, seed: u64) -> Result<RunScore> {
    let odo = if params.eval.use_odometry {
        input.odometry.as_deref()
    } else {
        None
    };
    let out = super::run_pipeline(&input.log, odo, params, seed)?;
    let (rms, end) = trajectory_error(&out.registration.poses, &input.truth_poses);
    Ok(RunScore {
        seed,
        detection: score_detections(
            &out.trees.trees,
            &input.truth_trees,
            params.eval.match_distance_m,
        ),
        trajectory_rms_m: rms,
        end_drift_m: end,
        distance_m: input.distance_m,
        scans: input.log.scans.len(),
        register_s: out.register_s,
        trees_s: out.trees_s,
        deskew: out.registration.deskew,
    })
}

/// Reads a folder of scans with truth, as `../shared/data/foreign/lidar2d/*` holds them:
/// `scans.csv`, `poses_truth.csv` (frame,t_s,x,y,yaw), `trees_truth.csv` (x, y, radius_m and a
/// `side` of L/R or left/right), and `odometry.csv` when present. The sensor frame is turned by
/// [`EvalParams::sensor_turn_deg`] (scans, truth and odometry alike).
pub fn read_folder(dir: &std::path::Path, params: &Lidar2dParams) -> Result<Truthed> {
    use super::scan;
    let turn = params.eval.sensor_turn_deg.to_radians();
    let mut sp = params.scan;
    sp.angle_offset_rad += turn;
    let log = crate::input::read_scans(&dir.join("scans.csv"), scan::ScanFormat::Auto, &sp)?;
    let odo_path = dir.join("odometry.csv");
    let odometry = if odo_path.exists() {
        Some(scan::convert_odometry(
            &sp,
            scan::read_odometry(&odo_path, &log.scans)?,
        ))
    } else {
        None
    };
    let truth_conv = sp.convention();
    let truth_poses: Vec<Pose2> = super::output::read_poses(&dir.join("poses_truth.csv"))?
        .into_iter()
        .map(|p| truth_conv.pose(p))
        .collect();
    if truth_poses.len() != log.scans.len() {
        return Err(Error::bad_input(
            dir.join("poses_truth.csv"),
            format!("{} poses for {} scans", truth_poses.len(), log.scans.len()),
        ));
    }
    let truth_trees = read_truth_trees(&dir.join("trees_truth.csv"))?
        .into_iter()
        .map(|t| {
            let [x, y] = truth_conv.point([t.x, t.y]);
            let side = if truth_conv.mirror {
                match t.side {
                    Side::Left => Side::Right,
                    Side::Right => Side::Left,
                }
            } else {
                t.side
            };
            TruthTree { x, y, side, ..t }
        })
        .collect();
    let distance_m = truth_poses.windows(2).map(|w| w[0].distance(&w[1])).sum();
    Ok(Truthed {
        log,
        odometry,
        truth_poses,
        truth_trees,
        distance_m,
    })
}

/// Reads a truth tree CSV by header names: x, y, radius_m (optional), side (L/R/left/right).
fn read_truth_trees(path: &std::path::Path) -> Result<Vec<TruthTree>> {
    let mut rdr =
        csv::Reader::from_path(path).map_err(|e| Error::bad_input(path, e.to_string()))?;
    let h = rdr
        .headers()
        .map_err(|e| Error::bad_input(path, e.to_string()))?
        .clone();
    let col = |n: &str| h.iter().position(|c| c.trim() == n);
    let (Some(cx), Some(cy)) = (col("x"), col("y")) else {
        return Err(Error::bad_input(path, "truth trees need columns x and y"));
    };
    let (cr, cs, crow) = (col("radius_m"), col("side"), col("row"));
    let mut out = Vec::new();
    for (i, rec) in rdr.records().enumerate() {
        let rec = rec.map_err(|e| Error::bad_input(path, format!("line {}: {e}", i + 2)))?;
        let num = |c: usize| -> Result<f64> {
            rec.get(c)
                .and_then(|v| v.trim().parse::<f64>().ok())
                .ok_or_else(|| Error::bad_input(path, format!("line {}: not a number", i + 2)))
        };
        let side = match cs.and_then(|c| rec.get(c)).map(str::trim) {
            Some("R" | "right") => Side::Right,
            _ => Side::Left,
        };
        out.push(TruthTree {
            side,
            x: num(cx)?,
            y: num(cy)?,
            radius_m: cr.map(num).transpose()?.unwrap_or(0.0),
            row: crow.map(num).transpose()?.map_or(0, |r| r as usize),
        });
    }
    Ok(out)
}

/// Scores the pipeline on a folder ([`read_folder`]) with `runs` seeds (`seed0..`): the
/// detector's random search is what varies.
pub fn evaluate_folder(
    dir: &std::path::Path,
    runs: usize,
    seed0: u64,
    params: &Lidar2dParams,
    progress: impl Fn() + Sync,
) -> Result<Vec<RunScore>> {
    if runs == 0 {
        return Err(Error::param("runs", "must be at least 1"));
    }
    let input = read_folder(dir, params)?;
    (0..runs as u64)
        .into_par_iter()
        .map(|i| {
            let r = score(&input, params, seed0 + i);
            progress();
            r
        })
        .collect()
}

/// Aggregate over runs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Summary {
    /// Runs.
    pub runs: usize,
    /// Pooled positive detection rate (found / true over all runs).
    pub positive_rate: f64,
    /// Pooled false detection rate (false / detections over all runs).
    pub false_rate: f64,
    /// Worst run's positive rate.
    pub min_positive_rate: f64,
    /// Worst run's false rate.
    pub max_false_rate: f64,
    /// Mean centre error over all matched trees, metres.
    pub centre_error_m: f64,
    /// Worst centre error of any matched tree, metres.
    pub max_centre_error_m: f64,
    /// Mean trajectory RMS error, metres.
    pub trajectory_rms_m: f64,
    /// Mean end drift as a fraction of the distance driven.
    pub drift_fraction: f64,
    /// Worst end drift as a fraction of the distance driven.
    pub max_drift_fraction: f64,
    /// Matched trees with a known true row, and the share given that row (1 when none known).
    pub row_known: usize,
    /// Share of [`Summary::row_known`] given their true row.
    pub row_rate: f64,
    /// Mean registration time per scan, seconds.
    pub register_s_per_scan: f64,
    /// Mean tree detection time per run, seconds.
    pub trees_s: f64,
}

/// Summarises run scores.
pub fn summarise(scores: &[RunScore]) -> Summary {
    let n = scores.len();
    if n == 0 {
        return Summary::default();
    }
    let truth: usize = scores.iter().map(|s| s.detection.truth).sum();
    let det: usize = scores.iter().map(|s| s.detection.detections).sum();
    let matched: usize = scores.iter().map(|s| s.detection.matched).sum();
    let err_sum: f64 = scores
        .iter()
        .map(|s| s.detection.centre_error_m * s.detection.matched as f64)
        .sum();
    let scans: usize = scores.iter().map(|s| s.scans).sum();
    let row_known: usize = scores.iter().map(|s| s.detection.row_known).sum();
    let row_right: usize = scores.iter().map(|s| s.detection.row_right).sum();
    Summary {
        row_known,
        row_rate: if row_known == 0 {
            1.0
        } else {
            row_right as f64 / row_known as f64
        },
        runs: n,
        positive_rate: matched as f64 / truth.max(1) as f64,
        false_rate: if det == 0 {
            0.0
        } else {
            (det - matched) as f64 / det as f64
        },
        min_positive_rate: scores
            .iter()
            .map(|s| s.detection.positive_rate())
            .fold(1.0, f64::min),
        max_false_rate: scores
            .iter()
            .map(|s| s.detection.false_rate())
            .fold(0.0, f64::max),
        centre_error_m: err_sum / matched.max(1) as f64,
        max_centre_error_m: scores
            .iter()
            .map(|s| s.detection.max_centre_error_m)
            .fold(0.0, f64::max),
        trajectory_rms_m: scores.iter().map(|s| s.trajectory_rms_m).sum::<f64>() / n as f64,
        drift_fraction: scores
            .iter()
            .map(|s| s.end_drift_m / s.distance_m.max(1e-9))
            .sum::<f64>()
            / n as f64,
        max_drift_fraction: scores
            .iter()
            .map(|s| s.end_drift_m / s.distance_m.max(1e-9))
            .fold(0.0, f64::max),
        register_s_per_scan: scores.iter().map(|s| s.register_s).sum::<f64>() / scans.max(1) as f64,
        trees_s: scores.iter().map(|s| s.trees_s).sum::<f64>() / n as f64,
    }
}

/// Runs `runs` seeded runs (seeds `seed0..seed0+runs`) of `scene` with `method`, in parallel;
/// each run depends only on its seed.
pub fn evaluate(
    scene: Scene,
    runs: usize,
    seed0: u64,
    method: TreeMethod,
    params: &Lidar2dParams,
    progress: impl Fn() + Sync,
) -> Result<Vec<RunScore>> {
    if runs == 0 {
        return Err(Error::param("runs", "must be at least 1"));
    }
    let mut p = params.clone();
    p.trees.method = method;
    (0..runs as u64)
        .into_par_iter()
        .map(|i| {
            let r = run_once(scene, seed0 + i, &p);
            progress();
            r
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scoring_is_one_to_one() {
        let t = |x: f64| TruthTree {
            side: Side::Left,
            x,
            y: 0.0,
            radius_m: 0.5,
            row: 1,
        };
        let d = |x: f64| Tree {
            id: 0,
            side: Side::Left,
            x,
            y: 0.0,
            radius_m: 0.5,
            points: 9,
            row: 1,
        };
        let s = score_detections(&[d(0.1), d(0.15), d(9.0)], &[t(0.0), t(3.0)], 0.5);
        assert_eq!(s.matched, 1);
        assert!((s.positive_rate() - 0.5).abs() < 1e-12);
        assert!((s.false_rate() - 2.0 / 3.0).abs() < 1e-12);
        assert!((s.centre_error_m - 0.1).abs() < 1e-12);
        assert_eq!((s.row_known, s.row_right), (1, 1));
        let (rms, end) = trajectory_error(
            &[Pose2::identity(), Pose2::new(1.0, 0.0, 0.0)],
            &[Pose2::identity(), Pose2::new(1.0, 0.1, 0.0)],
        );
        assert!((end - 0.1).abs() < 1e-12 && rms > 0.0);
    }
}

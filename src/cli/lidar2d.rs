//! `orchard lidar2d`: the 2D LiDAR tree finder (register | trees | run | simulate | evaluate).

use super::Common;
use anyhow::Context;
use clap::{Args as ClapArgs, Subcommand};
use orchard::lidar2d::{self, eval, output, plot, scan, sim, Pose2};
use std::path::{Path, PathBuf};

/// Arguments of `orchard lidar2d`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// What to do.
    #[command(subcommand)]
    pub command: Lidar2dCommand,
}

/// The `lidar2d` subcommands.
#[derive(Debug, Subcommand)]
pub enum Lidar2dCommand {
    /// Register scans into one map: poses.csv, map.csv, map.png.
    Register(RegisterArgs),
    /// Find trees in a registered map: trees.csv, objects.csv, rows.csv, trees.png.
    Trees(TreesArgs),
    /// The whole job: poses.csv, map.csv, trees.csv, objects.csv, rows.csv, map.png.
    Run(RegisterArgs),
    /// Simulate a scene: scans.csv, odometry.csv, truth_trees.csv, truth_poses.csv.
    Simulate(SimulateArgs),
    /// Score the pipeline over seeded simulated runs (the paper's Table 5).
    Evaluate(EvaluateArgs),
}

/// Inputs of `register` and `run`.
#[derive(Debug, ClapArgs)]
pub struct RegisterArgs {
    /// Scan file (long CSV, wide CSV, angle-range pairs, BreezySLAM .dat) or ROS bag (rosbag2
    /// folder, .mcap, .db3, ROS 1 .bag).
    #[arg(long, value_name = "FILE")]
    pub scans: PathBuf,
    /// Bag only: the sensor_msgs/LaserScan topic (default: the bag's only one).
    #[arg(long, value_name = "TOPIC")]
    pub scan_topic: Option<String>,
    /// Bag only: the nav_msgs/Odometry topic (default: the bag's only one, if any).
    #[arg(long, value_name = "TOPIC")]
    pub odom_topic: Option<String>,
    /// Bag only: deskew each scan by the robot's motion during its sweep (per-beam times from
    /// time_increment, motion from the bag's odometry).
    #[arg(long)]
    pub deskew: bool,
    /// Scan format: auto, long, wide, pairs, breezy.
    #[arg(long, default_value = "auto")]
    pub format: String,
    /// Odometry CSV (t_s,x,y,yaw; optional frame), used as the registration prior; `none`: no
    /// odometry at all (not the bag's either).
    #[arg(long, value_name = "FILE")]
    pub odometry: Option<PathBuf>,
    /// Ignore odometry carried by the scan file itself.
    #[arg(long)]
    pub no_odometry: bool,
    /// Registration mode: map (scan to local map) or frame (frame to frame, as the paper).
    #[arg(long)]
    pub mode: Option<String>,
    /// Row bands: auto, fixed or off (keep every point, e.g. indoor logs).
    #[arg(long)]
    pub bands: Option<String>,
    /// Tree detector (run only): lapo-dbscan, dbscan or lapo.
    #[arg(long)]
    pub method: Option<String>,
    /// Output frame: first-scan, or row (x along the alley, y to the left, origin at the start).
    #[arg(long, default_value = "first-scan")]
    pub frame: String,
    /// Output folder.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// Inputs of `trees`.
#[derive(Debug, ClapArgs)]
pub struct TreesArgs {
    /// Map CSV (x,y columns), as `register` writes it.
    #[arg(long, value_name = "FILE")]
    pub map: PathBuf,
    /// Poses CSV (x,y,yaw), to tell left from right; without it the map's frame is used.
    #[arg(long, value_name = "FILE")]
    pub poses: Option<PathBuf>,
    /// Tree detector: lapo-dbscan, dbscan or lapo.
    #[arg(long)]
    pub method: Option<String>,
    /// Output folder.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// Inputs of `simulate`.
#[derive(Debug, ClapArgs)]
pub struct SimulateArgs {
    /// Scene: paper, long, hard, dense or serpentine.
    #[arg(long, default_value = "paper")]
    pub scene: String,
    /// Sensor frame of the written scans: x-forward, or x-right (+x to the robot's right, +y
    /// forward; truth and odometry are then in that frame too).
    #[arg(long, default_value = "x-forward")]
    pub sensor_frame: String,
    /// Tilt the scan plane: pitch and roll vary from scan to scan with this standard deviation,
    /// degrees, and the crowns get a height (lidar2d.sim.tilt_rad).
    #[arg(long, value_name = "DEG")]
    pub tilt_deg: Option<f64>,
    /// Simulate a spinning sensor: each beam taken from where the robot is when the sweep
    /// reaches it (lidar2d.sim.sweep).
    #[arg(long)]
    pub sweep: bool,
    /// Output folder.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// Inputs of `evaluate`.
#[derive(Debug, ClapArgs)]
pub struct EvaluateArgs {
    /// Scene: paper, long, hard, dense or serpentine.
    #[arg(long, default_value = "paper")]
    pub scene: String,
    /// Seeded runs (seeds seed, seed+1, ...).
    #[arg(long, default_value_t = 100)]
    pub runs: usize,
    /// Tree detector: lapo-dbscan, dbscan or lapo.
    #[arg(long)]
    pub method: Option<String>,
    /// Registration mode: map or frame.
    #[arg(long)]
    pub mode: Option<String>,
    /// Register without the simulated odometry prior.
    #[arg(long)]
    pub no_odometry: bool,
    /// Also write one line per run to this CSV.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Score a folder of scans with truth (scans.csv, poses_truth.csv, trees_truth.csv,
    /// odometry.csv) instead of a simulated scene; the seeds vary the detector's search.
    #[arg(long, value_name = "DIR")]
    pub data: Option<PathBuf>,
    /// Turn the sensor frame by this many degrees first (lidar2d.eval.sensor_turn_deg).
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub turn_deg: Option<f64>,
    /// Simulate a tilting scan plane, degrees (standard deviation; lidar2d.sim.tilt_rad).
    #[arg(long, value_name = "DEG")]
    pub tilt_deg: Option<f64>,
    /// Simulate a spinning sensor: each beam taken from where the robot is when the sweep
    /// reaches it (lidar2d.sim.sweep).
    #[arg(long)]
    pub sweep: bool,
    /// Deskew each scan by the motion over its sweep (lidar2d.register.deskew = true; the
    /// default "auto" decides from the data).
    #[arg(long)]
    pub deskew: bool,
}

/// Runs `orchard lidar2d`.
pub fn run(args: &Args, common: &Common) -> anyhow::Result<()> {
    let cfg = common.load_config()?;
    let mut params = cfg.lidar2d.clone();
    let seed = cfg.run.seed;
    match &args.command {
        Lidar2dCommand::Register(a) | Lidar2dCommand::Run(a) => {
            apply_overrides(
                &mut params,
                a.mode.as_deref(),
                a.bands.as_deref(),
                a.method.as_deref(),
            )?;
            let find_trees = matches!(args.command, Lidar2dCommand::Run(_));
            register_cmd(a, &params, common, seed, find_trees)
        }
        Lidar2dCommand::Trees(a) => {
            apply_overrides(&mut params, None, None, a.method.as_deref())?;
            trees_cmd(a, &params, common, seed)
        }
        Lidar2dCommand::Simulate(a) => {
            if let Some(t) = a.tilt_deg {
                params.sim.tilt_rad = tilt_from_degrees(t)?;
            }
            if a.sweep {
                params.sim.sweep = true;
            }
            params.check()?;
            simulate_cmd(a, &params, common, seed)
        }
        Lidar2dCommand::Evaluate(a) => {
            apply_overrides(&mut params, a.mode.as_deref(), None, a.method.as_deref())?;
            if a.no_odometry {
                params.eval.use_odometry = false;
            }
            if let Some(t) = a.turn_deg {
                params.eval.sensor_turn_deg = t;
            }
            if let Some(t) = a.tilt_deg {
                params.sim.tilt_rad = tilt_from_degrees(t)?;
            }
            if a.sweep {
                params.sim.sweep = true;
            }
            if a.deskew {
                params.register.deskew = lidar2d::register::Deskew::On;
            }
            params.check()?;
            evaluate_cmd(a, &params, common, seed)
        }
    }
}

/// `--tilt-deg D` as `lidar2d.sim.tilt_rad`, with an error in the flag's own unit (the config
/// check names the key in radians).
fn tilt_from_degrees(deg: f64) -> anyhow::Result<f64> {
    let max_deg = lidar2d::sim::MAX_TILT_RAD.to_degrees();
    if !(0.0..max_deg).contains(&deg) {
        anyhow::bail!(
            "--tilt-deg {deg}: must be at least 0 and below {max_deg:.1} degrees (the standard deviation of the scan plane's pitch and roll)"
        );
    }
    Ok(deg.to_radians())
}

fn apply_overrides(
    p: &mut lidar2d::Lidar2dParams,
    mode: Option<&str>,
    bands: Option<&str>,
    method: Option<&str>,
) -> anyhow::Result<()> {
    if let Some(m) = mode {
        p.register.mode = m.parse()?;
    }
    if let Some(b) = bands {
        p.preprocess.mode = match b {
            "auto" => lidar2d::preprocess::BandMode::Auto,
            "fixed" => lidar2d::preprocess::BandMode::Fixed,
            "off" => lidar2d::preprocess::BandMode::Off,
            _ => anyhow::bail!("--bands `{b}`: expected auto, fixed or off"),
        };
    }
    if let Some(m) = method {
        p.trees.method = m.parse()?;
    }
    p.check()?;
    Ok(())
}

fn warn(common: &Common, msgs: &[String]) {
    for m in msgs {
        errln!("warning: {m}");
    }
    let _ = common;
}

fn register_cmd(
    a: &RegisterArgs,
    params: &lidar2d::Lidar2dParams,
    common: &Common,
    seed: u64,
    with_trees: bool,
) -> anyhow::Result<()> {
    let format: scan::ScanFormat = a.format.parse()?;
    let mut names = vec!["poses.csv", "map.csv", "map.png"];
    if with_trees {
        names.extend(["trees.csv", "objects.csv", "rows.csv"]);
    }
    let mut inputs = vec![a.scans.as_path()];
    inputs.extend(a.odometry.as_deref());
    let set = super::begin_set(&a.out, common.force, &inputs, &names)?;
    let out = set.dir().clone();
    let odometry_none = super::scan_input::odometry_none(a.odometry.as_deref());
    let mut input = super::scan_input::read(
        &a.scans,
        format,
        a.scan_topic.as_deref(),
        a.odom_topic.as_deref(),
        !(a.no_odometry || odometry_none),
        a.deskew,
        &params.scan,
    )?;
    let log = &mut input.log;
    if a.no_odometry || odometry_none {
        log.odometry = None;
    }
    if !common.quiet {
        errln!("{}", scan::describe(&a.scans, log));
    }
    warn(common, &log.warnings);
    let odo = match a.odometry.as_deref().filter(|_| !odometry_none) {
        Some(p) => {
            let poses = scan::read_odometry(p, &log.scans)?;
            warn(
                common,
                &Vec::from_iter(scan::odometry_yaw_unit_warning(p, &poses)),
            );
            Some(scan::convert_odometry(&params.scan, poses))
        }
        None => None,
    };
    let frame: lidar2d::direction::OutputFrame = a.frame.parse()?;
    let t0 = std::time::Instant::now();
    let mut objects = Vec::new();
    let (mut reg, mut trees, mut rows, warnings, travel) = if with_trees {
        let o = lidar2d::run_pipeline(&input, odo.as_deref(), params, seed)?;
        let travel = o.trees.travel;
        objects = o.trees.objects;
        (o.registration, o.trees.trees, o.rows, o.warnings, travel)
    } else {
        let (r, _, w) = lidar2d::register_log(&input, odo.as_deref(), params)?;
        let travel = lidar2d::direction::Travel::from_path(&r.poses, 0.0);
        (r, Vec::new(), Vec::new(), w, Some(travel))
    };
    let elapsed = t0.elapsed().as_secs_f64();
    let log = &input.log;
    let name = a.scans.display();
    for w in &warnings {
        errln!("warning: {name}: {w}");
    }
    if !common.quiet {
        errln!("deskew: {}", reg.deskew.describe());
    }
    if let Some(t) = travel {
        if !common.quiet {
            errln!("{}", lidar2d::direction::describe(&t));
        }
        if frame == lidar2d::direction::OutputFrame::Row {
            let to = lidar2d::trees::into_row_frame(&t, &mut reg.poses, &mut reg.map, &mut trees);
            rows = rows.iter().map(|r| r.transformed(&to)).collect();
            for o in &mut objects {
                [o.x, o.y] = to.apply([o.x, o.y]);
            }
        }
    }
    output::write_poses(&out, "poses.csv", &log.scans, &reg.poses)?;
    output::write_map(&out, &reg.map, &reg.hits)?;
    if with_trees {
        output::write_trees(&out, &trees)?;
        output::write_objects(&out, &objects)?;
        output::write_rows(&out, &rows)?;
    }
    draw_map_png(&out, a, common.force, log.scans.len(), &reg, &trees, &rows)?;
    let last = reg.poses.last().copied().unwrap_or_default();
    outln!(
        "{} scans registered ({} keyframes, {} kept the prediction, {:.1} ICP iterations per scan), {} map points, {:.3} ms per scan{}; end pose x {:.3} m, y {:.3} m, yaw {:.4} rad",
        log.scans.len(),
        reg.keyframes,
        reg.failed_frames.len(),
        reg.icp_iterations as f64 / log.scans.len().max(1) as f64,
        reg.map.len(),
        elapsed * 1000.0 / log.scans.len().max(1) as f64,
        if with_trees { " (incl. tree detection)" } else { "" },
        last.x,
        last.y,
        last.yaw
    );
    super::commit_outputs(set, &mut Vec::new())?;
    if with_trees {
        outln!("{} trees; outputs in {}", trees.len(), a.out.display());
        print_rows(&rows)?;
    }
    Ok(())
}

/// Draws `map.png`: the registered map, the trajectory, the trees and the row lines.
fn draw_map_png(
    out: &orchard::io::atomic::OutputDir,
    a: &RegisterArgs,
    force: bool,
    n_scans: usize,
    reg: &lidar2d::register::Registration,
    trees: &[lidar2d::trees::Tree],
    rows: &[lidar2d::rows::RowLine],
) -> anyhow::Result<()> {
    let title = format!(
        "{}: {} scans, {} trees",
        a.scans
            .file_name()
            .and_then(|s| s.to_str())
            .unwrap_or("scans"),
        n_scans,
        trees.len()
    );
    plot::draw_map(
        &out.path("map.png"),
        force,
        &reg.map,
        &reg.poses,
        trees,
        rows,
        &title,
    )?;
    Ok(())
}

/// Prints each alley's row lines (heading, offset, trees, rms).
fn print_rows(rows: &[lidar2d::rows::RowLine]) -> anyhow::Result<()> {
    for r in rows {
        outln!(
            "  alley {} {} line{}: heading {:.4} rad, offset {:.3} m, {} trees, rms {:.3} m",
            r.alley,
            r.name,
            if r.row > 0 {
                format!(" (row {})", r.row)
            } else {
                String::new()
            },
            r.heading_rad,
            r.offset_m,
            r.trees,
            r.rms_m
        );
    }
    Ok(())
}

fn trees_cmd(
    a: &TreesArgs,
    params: &lidar2d::Lidar2dParams,
    common: &Common,
    seed: u64,
) -> anyhow::Result<()> {
    let mut inputs = vec![a.map.as_path()];
    inputs.extend(a.poses.as_deref());
    let names = ["trees.csv", "objects.csv", "rows.csv", "trees.png"];
    let set = super::begin_set(&a.out, common.force, &inputs, &names)?;
    let out = set.dir().clone();
    let map = output::read_map(&a.map)?;
    let poses = match &a.poses {
        Some(p) => output::read_poses(p)?,
        None => vec![Pose2::identity()],
    };
    let t0 = std::time::Instant::now();
    let res = lidar2d::trees::detect(&map, &poses, &params.trees, seed)?;
    warn(common, &res.warnings);
    let rows = lidar2d::rows::fit_alleys(&res.trees, &res.alleys);
    let ms = t0.elapsed().as_secs_f64() * 1000.0;
    output::write_trees(&out, &res.trees)?;
    output::write_objects(&out, &res.objects)?;
    output::write_rows(&out, &rows)?;
    plot::draw_map(
        &out.path("trees.png"),
        common.force,
        &map,
        &poses,
        &res.trees,
        &rows,
        &format!("{} trees ({})", res.trees.len(), params.trees.method),
    )?;
    super::commit_outputs(set, &mut Vec::new())?;
    outln!(
        "{} trees ({} clusters rejected, see objects.csv) from {} map points in {:.2} ms",
        res.trees.len(),
        res.rejected,
        map.len(),
        ms
    );
    Ok(())
}

fn simulate_cmd(
    a: &SimulateArgs,
    params: &lidar2d::Lidar2dParams,
    common: &Common,
    seed: u64,
) -> anyhow::Result<()> {
    let scene: sim::Scene = a.scene.parse()?;
    let names = [
        "scans.csv",
        "odometry.csv",
        "truth_trees.csv",
        "truth_poses.csv",
    ];
    let set = super::begin_set(&a.out, common.force, &[], &names)?;
    let out = set.dir().clone();
    let turn = match a.sensor_frame.as_str() {
        "x-forward" => 0.0,
        "x-right" => std::f64::consts::FRAC_PI_2,
        s => anyhow::bail!("--sensor-frame `{s}`: expected x-forward or x-right"),
    };
    let mut run = sim::simulate(scene, seed, &params.sim)?;
    run.turn_sensor(turn);
    let (tp, tt) = run.truth_in_first_frame();
    output::write_scans_long(&out, "scans.csv", &run.scans)?;
    output::write_poses(&out, "odometry.csv", &run.scans, &run.odometry)?;
    output::write_poses(&out, "truth_poses.csv", &run.scans, &tp)?;
    output::write_truth_trees(&out, "truth_trees.csv", &tt)?;
    super::commit_outputs(set, &mut Vec::new())?;
    outln!(
        "{scene} scene, seed {seed}: {} scans, {} true trees, {:.1} m driven; outputs in {}",
        run.scans.len(),
        tt.len(),
        run.distance_m(),
        a.out.display()
    );
    Ok(())
}

fn evaluate_cmd(
    a: &EvaluateArgs,
    params: &lidar2d::Lidar2dParams,
    common: &Common,
    seed: u64,
) -> anyhow::Result<()> {
    if let Some(p) = &a.csv {
        orchard::io::atomic::check_writable(p, common.force)?;
    }
    let bar = super::progress::bar(a.runs as u64, "runs", common.quiet);
    let t0 = std::time::Instant::now();
    let (scene, scores) = match &a.data {
        Some(dir) => (
            dir.display().to_string(),
            eval::evaluate_folder(dir, a.runs, seed, params, || bar.inc(1))
                .with_context(|| format!("evaluating {}", dir.display()))?,
        ),
        None => {
            let scene: sim::Scene = a.scene.parse()?;
            let s = eval::evaluate(scene, a.runs, seed, params.trees.method, params, || {
                bar.inc(1)
            })
            .with_context(|| format!("evaluating the {scene} scene"))?;
            (scene.to_string(), s)
        }
    };
    bar.finish_and_clear();
    let s = eval::summarise(&scores);
    outln!(
        "scene {scene}, sensor turned {}°, method {}, registration {:?}{}, {} runs (seeds {}..{}), {:.1} s",
        params.eval.sensor_turn_deg,
        params.trees.method,
        params.register.mode,
        if params.eval.use_odometry {
            " + odometry"
        } else {
            ""
        },
        s.runs,
        seed,
        seed + a.runs as u64 - 1,
        t0.elapsed().as_secs_f64()
    );
    outln!(
        "positive detection {:.2} % (worst run {:.2} %), false detection {:.2} % (worst run {:.2} %)",
        100.0 * s.positive_rate,
        100.0 * s.min_positive_rate,
        100.0 * s.false_rate,
        100.0 * s.max_false_rate
    );
    outln!(
        "centre error mean {:.3} m (worst tree {:.3} m); trajectory RMS {:.3} m; end drift mean {:.3} % (worst {:.3} %) of distance",
        s.centre_error_m,
        s.max_centre_error_m,
        s.trajectory_rms_m,
        100.0 * s.drift_fraction,
        100.0 * s.max_drift_fraction
    );
    if let Some(first) = scores.first() {
        outln!(
            "deskew {}: on in {} of {} runs; first run {}",
            params.register.deskew,
            scores.iter().filter(|r| r.deskew.deskewed).count(),
            scores.len(),
            first.deskew.describe()
        );
    }
    if s.row_known > 0 {
        outln!(
            "rows: {:.2} % of {} found trees given their true row",
            100.0 * s.row_rate,
            s.row_known
        );
    }
    outln!(
        "registration {:.3} ms per scan, tree detection {:.2} ms per run",
        1000.0 * s.register_s_per_scan,
        1000.0 * s.trees_s
    );
    if let Some(p) = &a.csv {
        write_eval_csv(p, common.force, &scores)?;
    }
    Ok(())
}

fn write_eval_csv(path: &Path, force: bool, scores: &[eval::RunScore]) -> anyhow::Result<()> {
    orchard::io::atomic::write_with(path, force, |w| {
        writeln!(w, "seed,true_trees,detections,matched,positive_rate,false_rate,centre_error_m,trajectory_rms_m,end_drift_m,distance_m,scans,register_s,trees_s,row_known,row_right")?;
        for r in scores {
            writeln!(
                w,
                "{},{},{},{},{:.5},{:.5},{:.4},{:.4},{:.4},{:.2},{},{:.4},{:.5},{},{}",
                r.seed,
                r.detection.truth,
                r.detection.detections,
                r.detection.matched,
                r.detection.positive_rate(),
                r.detection.false_rate(),
                r.detection.centre_error_m,
                r.trajectory_rms_m,
                r.end_drift_m,
                r.distance_m,
                r.scans,
                r.register_s,
                r.trees_s,
                r.detection.row_known,
                r.detection.row_right
            )?;
        }
        Ok(())
    })?;
    Ok(())
}

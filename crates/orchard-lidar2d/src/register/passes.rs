//! A whole log registered in passes over a [`ScanSource`], so that a bag is read scan by scan
//! and never held: memory is the maps, one pose per scan and the few scans that vote for the
//! row axis.
//!
//! 1. (bands `auto`) the voting scans ([`direction::axis_scan_step`]): the row axis, which turns
//!    the scans into a frame along the rows (oriented by the odometry's net motion when there is
//!    odometry, so +x is the direction of travel, else towards the sensor's x);
//! 2. (bands `auto`) the lateral histogram of every scan in that frame: the bands;
//! 3. registration, scan by scan ([`Registrar`]): ICP aligns each scan's returns outside the
//!    lane ([`preprocess::outside_lane`], with [`RegisterParams::align_outer`]) or its bands, and
//!    the map holds the bands.
//!
//! Poses and map are turned back into the first scan's frame at the end. The result is the
//! same, bit for bit, as holding every scan and running each stage over all of them.

use super::{
    cell_of, mean_step, CellMap, Deskew, DeskewOutcome, Registrar, Registration, SweepEvidence,
};
use crate::input::ScanSource;
use crate::preprocess::{self, BandMode, Bands};
use crate::{direction, wrap_angle, Lidar2dParams, Pose2};
use orchard_core::{Error, Result};

/// Registers the scans of `src`; `odometry` (one pose per scan) overrides the source's own.
/// Returns the registration, the bands (axis in the first scan's frame) and warnings.
pub fn register_source<S: ScanSource + ?Sized>(
    src: &S,
    odometry: Option<&[Pose2]>,
    params: &Lidar2dParams,
) -> Result<(Registration, Bands, Vec<String>)> {
    params.check()?;
    let n = src.scan_count();
    if n == 0 {
        return Err(Error::Numeric("registration: no scan".into()));
    }
    let odo_in = odometry.or(src.odometry());
    if let Some(o) = odo_in.filter(|o| o.len() != n) {
        return Err(Error::Mismatch(format!(
            "registration: {} odometry poses for {n} scans",
            o.len()
        )));
    }
    let mut warnings = Vec::new();
    let auto = params.preprocess.mode == BandMode::Auto;
    // Pass 1: the voting scans' points (sensor frame, concatenated in scan order).
    let mut votes = Vec::new();
    if auto {
        let step = direction::axis_scan_step(n);
        src.each_scan(&mut |k, s| {
            if k % step == 0 {
                votes.extend(s.points());
            }
            Ok(())
        })?;
    }
    let towards = odo_in
        .and_then(|o| {
            let (a, b) = (o.first()?, o.last()?);
            (a.distance(b) > 0.5).then(|| (b.y - a.y).atan2(b.x - a.x))
        })
        .unwrap_or(0.0);
    let axis = if auto {
        direction::row_axis_of_points(&votes).map_or(0.0, |a| direction::orient(a, towards))
    } else {
        0.0
    };
    let canon = Pose2::new(0.0, 0.0, -axis);
    let turn = |pts: Vec<[f64; 2]>| -> Vec<[f64; 2]> {
        if axis == 0.0 {
            pts
        } else {
            let t = canon.transform();
            pts.into_iter().map(|p| t.apply(p)).collect()
        }
    };
    // Pass 2: the bands, from the scans turned onto the rows' axis.
    let bands = match preprocess::preset_bands(&params.preprocess) {
        Some(b) => b,
        None => {
            let found = direction::row_axis_of_points(&turn(std::mem::take(&mut votes)));
            let band_axis = preprocess::axis_or_x(found, &mut warnings);
            let mut hist = preprocess::LateralHistogram::new(band_axis, &params.preprocess);
            src.each_scan(&mut |_, s| {
                hist.add(&turn(s.points()));
                Ok(())
            })?;
            hist.bands(&mut warnings)
        }
    };
    let odometry_canon: Option<Vec<Pose2>> = odo_in.map(|o| {
        o.iter()
            .map(|p| canon.compose(p).compose(&canon.inverse()))
            .collect()
    });
    // Pass 3: registration.
    let split = params.register.align_outer && !bands.all;
    let new_run = || {
        Registrar::new(
            n,
            split,
            odometry_canon.as_deref(),
            &params.register,
            &params.icp,
        )
    };
    let feed = |run: &mut Registrar, k: usize, raw: &[[f64; 2]]| {
        let kept = preprocess::apply(raw, &bands, &params.preprocess);
        if split {
            run.add_scan(k, &preprocess::outside_lane(raw, &bands), Some(&kept));
        } else {
            run.add_scan(k, &kept, None);
        }
    };
    let fixed = match params.register.deskew {
        Deskew::Off => Some(false),
        Deskew::On => Some(true),
        Deskew::Auto => None,
    };
    // `auto`: the first scans are registered as recorded and held while the probe looks for
    // the bend of a sweep in their residuals ([`SweepProbe`]); when it finds one, they are
    // registered again from the start, deskewed. Either way the result is the fixed choice's,
    // bit for bit.
    let mut hyp = Hypothesis::new(fixed.unwrap_or(false), new_run());
    let mut probe = fixed.is_none().then(SweepProbe::default);
    let mut held: Vec<HeldScan> = Vec::new();
    let mut evidence = None;
    let mut not_deskewed = 0usize;
    let warm_scans = WARM_START_SCANS.min(n);
    src.each_scan(&mut |k, s| {
        let raw = turn(s.points());
        let fractions = (hyp.deskew || probe.is_some())
            .then(|| sweep_fractions(&s.angles_rad, s.sweep_start_rad));
        if fractions.as_ref().is_some_and(|f| f.is_none()) {
            not_deskewed += 1;
        }
        let fractions = fractions.flatten();
        let Some(p) = probe.as_mut() else {
            hyp.add(k, raw, fractions.as_deref(), warm_scans, &new_run, &feed);
            return Ok(());
        };
        let keyframes = hyp.run.keyframes();
        hyp.add(k, raw.clone(), None, warm_scans, &new_run, &feed);
        if let Some(f) = fractions.as_deref() {
            let keyframe = hyp.run.keyframes() > keyframes;
            p.add(&mut hyp.run, k, &raw, f, keyframe);
        }
        held.push((raw, fractions));
        if let Some(ev) = p.decision(k, n) {
            if ev.deskewed {
                hyp = Hypothesis::new(true, new_run());
                for (j, (r, f)) in held.drain(..).enumerate() {
                    hyp.add(j, r, f.as_deref(), warm_scans, &new_run, &feed);
                }
            }
            held = Vec::new();
            evidence = Some(ev);
            probe = None;
        }
        Ok(())
    })?;
    let deskewed = hyp.deskew;
    if deskewed && not_deskewed > 0 {
        warnings.push(format!(
            "lidar2d.register.deskew: {not_deskewed} of {n} scan(s) left as recorded: their beam angles do not run one way round within one turn"
        ));
    }
    let run = hyp.run;
    let mut reg = run.finish();
    reg.deskew = DeskewOutcome { deskewed, evidence };
    if reg.poses.len() != n {
        return Err(Error::Mismatch(format!(
            "registration: the source gave {} scans of {n}",
            reg.poses.len()
        )));
    }
    warnings.extend(frame_warnings(&reg, n, params));
    if axis != 0.0 {
        let back = canon.inverse();
        for p in reg.poses.iter_mut() {
            *p = back.compose(p).compose(&canon);
        }
        let t = back.transform();
        for p in reg.map.iter_mut() {
            *p = t.apply(*p);
        }
    }
    let mut bands = bands;
    bands.axis_rad = wrap_angle(bands.axis_rad + axis);
    Ok((reg, bands, warnings))
}

/// Warnings on the scans that kept their prediction or did not converge.
fn frame_warnings(reg: &Registration, n: usize, params: &Lidar2dParams) -> Vec<String> {
    let mut warnings = Vec::new();
    if !reg.failed_frames.is_empty() {
        warnings.push(format!(
            "{} of {} scan(s) kept their predicted pose (ICP failed, too few points, or an implausible correction)",
            reg.failed_frames.len(),
            n
        ));
    }
    if !reg.unconverged_frames.is_empty() {
        warnings.push(format!(
            "{} of {} scan(s): ICP stopped at the iteration limit ({}) without converging; {}",
            reg.unconverged_frames.len(),
            n,
            params.icp.max_iterations,
            if params.register.reject_unconverged {
                "they kept their predicted pose"
            } else {
                "their last estimate was kept where the correction was plausible"
            }
        ));
    }
    warnings
}

/// The share of one sweep (one turn, 2π) after the sweep's start at which each beam of
/// `angles` (radians, in the order the file gives them, which is the order they were taken) was
/// measured: the angle swept since `start` (the scan's first beam, valid or not; `None`: its
/// first valid beam) over 2π. `None` when the angles do not run one way round (a step against
/// the others' direction, or more than one turn in all): such a scan (e.g. a list of pairs in
/// no order) cannot be deskewed from its angles.
pub fn sweep_fractions(angles: &[f64], start: Option<f64>) -> Option<Vec<f64>> {
    let turn = std::f64::consts::TAU;
    let mut sign = 0.0;
    for w in angles.windows(2) {
        let d = wrap_angle(w[1] - w[0]);
        if d != 0.0 {
            if sign == 0.0 {
                sign = d.signum();
            } else if d.signum() != sign {
                return None;
            }
        }
    }
    // From the sweep's start to the first valid beam, the way the beams run.
    let mut swept = match (start, angles.first()) {
        (Some(s), Some(a)) if sign != 0.0 => (sign * (a - s)).rem_euclid(turn),
        _ => 0.0,
    };
    let mut out = Vec::with_capacity(angles.len());
    for (i, a) in angles.iter().enumerate() {
        if i > 0 {
            swept += wrap_angle(a - angles[i - 1]).abs();
        }
        if swept > turn * (1.0 + 1e-9) {
            return None;
        }
        out.push(swept / turn);
    }
    Some(out)
}

/// One way of registering the scans (as recorded, or deskewed) and its state.
struct Hypothesis<'a> {
    deskew: bool,
    run: Registrar<'a>,
    /// The first scans, held until the warm start ([`warm_start`]) when deskewing.
    warm: Vec<HeldScan>,
}

impl<'a> Hypothesis<'a> {
    fn new(deskew: bool, run: Registrar<'a>) -> Self {
        Hypothesis {
            deskew,
            run,
            warm: Vec::new(),
        }
    }

    /// Registers scan `k` (`raw`: its points, rows' frame; `fractions`: its beams' sweep
    /// fractions, `None` when not deskewable): as recorded, or deskewed (the first
    /// `warm_scans` registered twice, [`warm_start`]).
    fn add(
        &mut self,
        k: usize,
        mut raw: Vec<[f64; 2]>,
        fractions: Option<&[f64]>,
        warm_scans: usize,
        new_run: &dyn Fn() -> Registrar<'a>,
        feed: &FeedScan,
    ) {
        if !self.deskew {
            feed(&mut self.run, k, &raw);
            return;
        }
        if k < warm_scans {
            feed(&mut self.run, k, &raw);
            self.warm.push((raw, fractions.map(<[f64]>::to_vec)));
            if k + 1 == warm_scans {
                let first = std::mem::replace(&mut self.run, new_run());
                warm_start(&mut self.run, first.poses(), &mut self.warm, feed);
            }
            return;
        }
        if let Some(f) = fractions {
            deskew_points(&mut raw, f, self.run.sweep_step(k));
        }
        feed(&mut self.run, k, &raw);
    }
}

/// Moving scans with pairs across the sweep's start the probe measures on ([`SweepProbe`]):
/// about 3 s at 10 Hz.
pub const PROBE_SEAM_SCANS: usize = 30;
/// The probe decides after this many moving scans (15 s at 10 Hz) at the latest, whatever it
/// has seen ...
pub const PROBE_MAX_MOVING: usize = 150;
/// ... or at this scan, moving or not (a minute at 10 Hz: a run that starts standing still
/// is still judged on its drive; the scans are held until the decision).
pub const PROBE_MAX_SCANS: usize = 600;
/// ... or once the sensor has travelled this far (metres, two of the paper's tree spacings:
/// every crown beside the path seen from ahead and from behind) with fewer than
/// [`PROBE_MIN_SCANS`] scans showing pairs across the sweep's start: the start faces nothing
/// seen twice, and it will not.
pub const PROBE_GIVE_UP_M: f64 = 6.0;
/// A scan moves when its registered step (as recorded) is at least this long, metres
/// (0.1 m/s at 10 Hz), or turns at least [`PROBE_MIN_TURN_RAD`].
pub const PROBE_MIN_STEP_M: f64 = 0.01;
/// See [`PROBE_MIN_STEP_M`], radians.
pub const PROBE_MIN_TURN_RAD: f64 = 0.005;
/// Every this many points of a scan are paired by the probe.
pub const PROBE_STRIDE: usize = 4;
/// Pairs farther apart than this (or ICP's gate, if smaller) are left out of the probe, metres.
pub const PROBE_GATE_M: f64 = 0.15;
/// Registered steps the probe's sweep motion is the mean of.
pub const PROBE_STEPS: usize = 4;
/// The scans are taken to be swept when the jump a sweep gives at its start is found in the
/// residuals at at least this share of its size ([`SweepEvidence::sweep_share`]: about 1 for
/// swept scans, 0 for scans taken at one instant) ...
pub const PROBE_MIN_SHARE: f64 = 0.5;
/// ... that share is at least this many standard errors from 0 ...
pub const PROBE_MIN_Z: f64 = 5.0;
/// ... and it was measured on at least this many scans.
pub const PROBE_MIN_SCANS: usize = 10;

/// `lidar2d.register.deskew = "auto"`: the first scans, registered as recorded, are searched
/// for the bend a sweep gives them. The keyframes' beams leave in each cell of the map the
/// mean sweep share of the beams that hit it; a new scan's point, paired with a map point, is
/// off it along the map's normal by `r`. A swept scan as recorded has each beam taken from
/// where the sensor was at its share `f` of the sweep, so against a map point seen at share
/// `f_map` it lies off by `−(f − f_map)` times the move deskewing gives at share 1. Most of
/// that is smooth in the bearing and cannot be told from a crown's visible edge moving as
/// the bearing changes; but where the sweep starts (a map point seen at the end of one sweep,
/// a point at the start of another: `f − f_map` beyond ±½) it jumps by a whole sweep's motion,
/// and nothing else jumps there. The slope of `r` on that jump, with the smooth part and the
/// rigid moves taken out ([`Registrar`]'s `skew_sums`), is the share of the sweep found: about
/// 1 for swept scans, 0 for scans taken at one instant. Scans whose sweep starts where nothing
/// is seen twice (our simulator's: behind the robot, at its mount) give no such pairs: the
/// probe then cannot tell, and leaves them as recorded.
#[derive(Debug, Default)]
struct SweepProbe {
    /// Scans that moved, and of them the scans with pairs across the sweep's start.
    moving: usize,
    seam_scans: usize,
    /// Path length registered so far, metres.
    travelled_m: f64,
    /// Σ x·r and Σ x² over the moving scans, rigid moves taken out ([`SkewSums::reduced`]).
    xr: f64,
    xx: f64,
    /// Σ r², pairs, and pairs across the sweep's start.
    rr: f64,
    pairs: usize,
    seam_pairs: usize,
    /// Per map cell (the registration's map cells), Σ sweep share and beams of the keyframes'
    /// beams in it.
    shares: CellMap<(f64, u32)>,
}

impl SweepProbe {
    /// Takes in scan `k`, just registered by `run` as recorded (`pts`: its points as the
    /// registration took them; `fractions`: their sweep shares).
    fn add(
        &mut self,
        run: &mut Registrar,
        k: usize,
        pts: &[[f64; 2]],
        fractions: &[f64],
        keyframe: bool,
    ) {
        let poses = run.poses();
        let pose = poses[k];
        let cell_m = run.map_cell_m();
        let moves = k >= 1 && {
            let step = poses[k - 1].between(&pose);
            self.travelled_m += step.x.hypot(step.y);
            step.x.hypot(step.y) >= PROBE_MIN_STEP_M || step.yaw.abs() >= PROBE_MIN_TURN_RAD
        };
        if moves {
            self.moving += 1;
            let sweep = mean_step(poses, PROBE_STEPS);
            let gate = run.icp_gate_m().min(PROBE_GATE_M);
            let shares = &self.shares;
            let share_at = |t: [f64; 2]| {
                shares
                    .get(&cell_of(t, cell_m))
                    .map(|&(sf, n)| sf / f64::from(n))
            };
            let sums = run.skew_sums(k, pts, fractions, sweep, PROBE_STRIDE, gate, &share_at);
            if let Some(sums) = sums {
                if let Some((xr, xx)) = sums.reduced() {
                    self.seam_scans += 1;
                    self.xr += xr;
                    self.xx += xx;
                    self.rr += sums.rr;
                    self.pairs += sums.pairs;
                    self.seam_pairs += sums.seam_pairs;
                }
            }
        }
        if keyframe {
            let to_map = pose.transform();
            for (p, &f) in pts.iter().zip(fractions) {
                let e = self
                    .shares
                    .entry(cell_of(to_map.apply(*p), cell_m))
                    .or_insert((0.0, 0));
                e.0 += f;
                e.1 += 1;
            }
        }
    }

    /// The decision once it is due after scan `k` of `n`: enough scans measured, no hope of
    /// them, the probe's limit, or the last scan.
    fn decision(&self, k: usize, n: usize) -> Option<SweepEvidence> {
        let hopeless = self.travelled_m >= PROBE_GIVE_UP_M && self.seam_scans < PROBE_MIN_SCANS;
        let due = self.seam_scans >= PROBE_SEAM_SCANS
            || hopeless
            || self.moving >= PROBE_MAX_MOVING
            || k + 1 >= PROBE_MAX_SCANS
            || k + 1 == n;
        if !due {
            return None;
        }
        // r ≈ −β·x: β is the share of the sweep's bend in the residuals.
        let (share, z) = if self.xx > 0.0 && self.pairs > 2 {
            let beta = -self.xr / self.xx;
            let resid = (self.rr - beta * beta * self.xx).max(0.0);
            let sd = (resid / (self.pairs - 1) as f64).sqrt();
            let se = sd / self.xx.sqrt();
            (beta, if se > 0.0 { beta / se } else { 0.0 })
        } else {
            (0.0, 0.0)
        };
        Some(SweepEvidence {
            scans: k + 1,
            moving_scans: self.moving,
            pairs: self.pairs,
            seam_pairs: self.seam_pairs,
            sweep_share: share,
            z,
            seam_scans: self.seam_scans,
            deskewed: self.seam_scans >= PROBE_MIN_SCANS
                && share >= PROBE_MIN_SHARE
                && z >= PROBE_MIN_Z,
        })
    }
}

/// A scan held for the warm start: its points (rows' frame, metres) and its beams' sweep
/// fractions (`None`: not deskewable).
type HeldScan = (Vec<[f64; 2]>, Option<Vec<f64>>);

/// Preprocesses a scan's points and registers them as scan `k`.
type FeedScan<'f> = dyn Fn(&mut Registrar, usize, &[[f64; 2]]) + 'f;

/// Scans registered twice when deskewing ([`warm_start`]): a second at 10 Hz, more than the
/// [`super::registrar::SWEEP_VELOCITY_SCANS`] steps the velocity is averaged over.
const WARM_START_SCANS: usize = 10;

/// Registers the first scans again into the empty `run`, each deskewed by the velocity the
/// first registration (`first`, as recorded) shows around it: the mean step over up to two
/// scans either side.
fn warm_start(run: &mut Registrar, first: &[Pose2], warm: &mut Vec<HeldScan>, feed: &FeedScan) {
    let n = first.len();
    for (k, (raw, fractions)) in warm.iter_mut().enumerate() {
        if let Some(f) = fractions {
            let (a, b) = (k.saturating_sub(2), (k + 3).min(n));
            deskew_points(raw, f, mean_step(&first[a..b], b - a));
        }
        feed(run, k, raw);
    }
    warm.clear();
}

/// Moves each point of a scan (`pts`, metres, as measured) to where it lies seen from the
/// sensor at the scan's stamp (the start of its sweep): a beam measured `fractions[i]` of the
/// way through `step` (the sensor's motion over the sweep, taken as linear in x, y and yaw) is
/// moved by the motion from the stamp to then.
pub fn deskew_points(pts: &mut [[f64; 2]], fractions: &[f64], step: Pose2) {
    for (p, &f) in pts.iter_mut().zip(fractions) {
        let at = Pose2::new(step.x * f, step.y * f, step.yaw * f);
        *p = at.transform().apply(*p);
    }
}

#[cfg(test)]
mod deskew_tests {
    use super::*;

    #[test]
    fn sweep_fractions_follow_the_angle_swept_either_way_round_and_refuse_disorder() {
        let n = 2000;
        let inc = std::f64::consts::TAU / n as f64;
        let ccw: Vec<f64> = (0..n)
            .map(|i| -std::f64::consts::PI + i as f64 * inc)
            .collect();
        let f = sweep_fractions(&ccw, None).unwrap();
        assert_eq!(f[0], 0.0);
        assert!((f[1000] - 0.5).abs() < 1e-12, "{}", f[1000]);
        assert!((f[n - 1] - (n - 1) as f64 / n as f64).abs() < 1e-9);
        // Clockwise, with a gap of 100 missing beams: the gap's time counts.
        let cw: Vec<f64> = (0..n)
            .filter(|i| !(500..600).contains(i))
            .map(|i| 1.0 - i as f64 * inc)
            .collect();
        let g = sweep_fractions(&cw, Some(1.0)).unwrap();
        assert!((g[500] - 600.0 / n as f64).abs() < 1e-9, "{}", g[500]);
        // Out of order, or more than a turn: refused.
        assert!(sweep_fractions(&[0.0, 0.2, 0.1], None).is_none());
        let twice: Vec<f64> = (0..2 * n).map(|i| i as f64 * inc).collect();
        assert!(sweep_fractions(&twice, None).is_none());
        // The first 10 beams missing: timed from the sweep's start, not from the first valid one.
        let h = sweep_fractions(&ccw[10..], Some(-std::f64::consts::PI)).unwrap();
        assert!((h[0] - 10.0 / n as f64).abs() < 1e-9, "{}", h[0]);
    }

    #[test]
    fn a_wall_swept_while_driving_is_straight_again_after_deskewing() {
        // The sensor drives +0.05 m along x during the sweep of a wall at y = 3 m: each beam,
        // taken from where the sensor then was, lands short by its share of the drive.
        let n = 360;
        let step = Pose2::new(0.05, 0.0, 0.0);
        let mut angles = Vec::new();
        let mut pts = Vec::new();
        let mut truth = Vec::new();
        for i in 0..n {
            let a = 0.3 + i as f64 * 0.0075; // a 2.7 rad fan towards +y
            let f = (a - 0.3) / std::f64::consts::TAU;
            let sensor_x = step.x * f;
            let r = 3.0 / a.sin();
            let wall_x = sensor_x + r * a.cos();
            angles.push(a);
            pts.push([r * a.cos(), r * a.sin()]);
            truth.push([wall_x, 3.0]);
        }
        let skewed = pts
            .iter()
            .zip(&truth)
            .map(|(p, t)| (p[0] - t[0]).abs())
            .fold(0.0, f64::max);
        let f = sweep_fractions(&angles, Some(0.3)).unwrap();
        deskew_points(&mut pts, &f, step);
        let err = pts
            .iter()
            .zip(&truth)
            .map(|(p, t)| (p[0] - t[0]).hypot(p[1] - t[1]))
            .fold(0.0, f64::max);
        assert!(skewed > 0.02, "skew {skewed}");
        assert!(err < 1e-9, "deskewed off by {err} m");
    }
}

#[cfg(test)]
mod probe_tests {
    use super::*;
    use crate::sim::{simulate, Scene};

    /// The paper scene from our simulator with each scan's first beam at the robot's right,
    /// swept or taken at one instant, registered with `deskew = "auto"`.
    fn probed(sweep: bool, seed: u64) -> DeskewOutcome {
        let mut params = Lidar2dParams::default();
        params.register.deskew = Deskew::Auto;
        params.sim.sweep = sweep;
        params.sim.first_beam_rad = -std::f64::consts::FRAC_PI_2;
        let run = simulate(Scene::Paper, seed, &params.sim).unwrap();
        let odometry = run.odometry.clone();
        let log = crate::scan::from_raw(run.scans, None, &params.scan).unwrap();
        let (reg, _, _) = register_source(&log, Some(&odometry), &params).unwrap();
        reg.deskew
    }

    #[test]
    fn the_probe_deskews_swept_scans_and_leaves_scans_taken_at_one_instant() {
        for seed in [42, 43] {
            let swept = probed(true, seed);
            let e = swept.evidence.expect("auto measures");
            assert!(swept.deskewed, "seed {seed}, swept: {e:?}");
            assert!(e.sweep_share > 0.5, "seed {seed}: {e:?}");
            let still = probed(false, seed);
            let e = still.evidence.expect("auto measures");
            assert!(!still.deskewed, "seed {seed}, one instant: {e:?}");
            assert!(e.seam_scans >= PROBE_MIN_SCANS, "seed {seed}: {e:?}");
            assert!(e.sweep_share.abs() < 0.3, "seed {seed}: {e:?}");
        }
    }

    #[test]
    fn auto_gives_the_fixed_choices_registration_bit_for_bit() {
        let mut params = Lidar2dParams::default();
        params.sim.sweep = true;
        params.sim.first_beam_rad = -std::f64::consts::FRAC_PI_2;
        let run = simulate(Scene::Paper, 44, &params.sim).unwrap();
        let odometry = run.odometry.clone();
        let log = crate::scan::from_raw(run.scans, None, &params.scan).unwrap();
        let reg = |d: Deskew| {
            let mut p = params.clone();
            p.register.deskew = d;
            register_source(&log, Some(&odometry), &p).unwrap().0
        };
        let auto = reg(Deskew::Auto);
        assert!(auto.deskew.deskewed, "{:?}", auto.deskew);
        let on = reg(Deskew::On);
        assert_eq!(auto.poses, on.poses);
        assert_eq!(auto.map, on.map);
        assert_ne!(reg(Deskew::Off).poses, on.poses);
    }

    #[test]
    fn deskew_reads_true_false_and_auto_and_names_what_it_expects() {
        #[derive(serde::Deserialize)]
        struct T {
            d: Deskew,
        }
        let read = |s: &str| toml::from_str::<T>(s).map(|t| t.d);
        assert_eq!(read("d = true").unwrap(), Deskew::On);
        assert_eq!(read("d = false").unwrap(), Deskew::Off);
        assert_eq!(read("d = \"auto\"").unwrap(), Deskew::Auto);
        let e = read("d = \"maybe\"").unwrap_err().to_string();
        assert!(e.contains("auto"), "{e}");
        assert_eq!(Deskew::Auto.to_string(), "auto");
    }
}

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

use super::{Registrar, Registration};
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
    let mut run = new_run();
    let feed = |run: &mut Registrar, k: usize, raw: &[[f64; 2]]| {
        let kept = preprocess::apply(raw, &bands, &params.preprocess);
        if split {
            run.add_scan(k, &preprocess::outside_lane(raw, &bands), Some(&kept));
        } else {
            run.add_scan(k, &kept, None);
        }
    };
    let deskew = params.register.deskew;
    let mut not_deskewed = 0usize;
    // Deskewing: the first scans, registered as recorded, give the velocity the sweep needs
    // from the start (the robot may already be moving); then the registration starts again
    // with them deskewed ([`warm_start`]), and goes on deskewing each scan by the mean of the
    // last registered steps.
    let mut warm: Vec<HeldScan> = Vec::new();
    let warm_scans = WARM_START_SCANS.min(n);
    src.each_scan(&mut |k, s| {
        let mut raw = turn(s.points());
        if !deskew {
            feed(&mut run, k, &raw);
            return Ok(());
        }
        let fractions = sweep_fractions(&s.angles_rad, s.sweep_start_rad);
        if fractions.is_none() {
            not_deskewed += 1;
        }
        if k < warm_scans {
            feed(&mut run, k, &raw);
            warm.push((raw, fractions));
            if k + 1 == warm_scans {
                let first = std::mem::replace(&mut run, new_run());
                warm_start(&mut run, first.poses(), &mut warm, &feed);
            }
            return Ok(());
        }
        if let Some(f) = fractions {
            deskew_points(&mut raw, &f, run.sweep_step(k));
        }
        feed(&mut run, k, &raw);
        Ok(())
    })?;
    if not_deskewed > 0 {
        warnings.push(format!(
            "lidar2d.register.deskew: {not_deskewed} of {n} scan(s) left as recorded: their beam angles do not run one way round within one turn"
        ));
    }
    let mut reg = run.finish();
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
            deskew_points(raw, f, super::mean_step(&first[a..b], b - a));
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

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
    let mut run = Registrar::new(
        n,
        split,
        odometry_canon.as_deref(),
        &params.register,
        &params.icp,
    );
    src.each_scan(&mut |k, s| {
        let raw = turn(s.points());
        let kept = preprocess::apply(&raw, &bands, &params.preprocess);
        if split {
            run.add_scan(k, &preprocess::outside_lane(&raw, &bands), Some(&kept));
        } else {
            run.add_scan(k, &kept, None);
        }
        Ok(())
    })?;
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

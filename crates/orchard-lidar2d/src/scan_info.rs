//! What a scan file holds, for `orchard info`: beams per scan, angle range and step, scan rate,
//! and what the data say about the rows (their axis in the sensor frame).

use super::input::read_scans;
use super::scan::{ScanFormat, ScanParams};
use orchard_core::Result;
use serde::Serialize;
use std::path::Path;

/// A summary of one scan file (angles after the sensor convention options, radians).
#[derive(Debug, Clone, Serialize)]
pub struct ScanInfo {
    /// Always "lidar2d scans".
    pub kind: &'static str,
    /// The file.
    pub path: String,
    /// Scans in the file.
    pub scans: usize,
    /// Beams read per scan (valid or not): [fewest, most].
    pub beams_per_scan: [usize; 2],
    /// Share of the beams dropped (zero, invalid or out of range).
    pub dropped_fraction: f64,
    /// Smallest and largest valid beam angle, radians.
    pub angle_range_rad: [f64; 2],
    /// Median step between consecutive valid beams of a scan, radians.
    pub angle_step_rad: f64,
    /// Scans per second (median time step), Hz; `None` without time stamps.
    pub rate_hz: Option<f64>,
    /// Time covered, seconds.
    pub duration_s: f64,
    /// Valid ranges: [shortest, longest], metres.
    pub range_m: [f64; 2],
    /// The rows' axis in the sensor frame inferred from the data (radians from x, in [0, π)).
    pub inferred_row_axis_rad: Option<f64>,
    /// Whether the file carries odometry.
    pub odometry: bool,
    /// Reader warnings.
    pub warnings: Vec<String>,
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    Some(v[v.len() / 2])
}

/// Reads a scan file (any format [`read_scans`] reads) and summarises it.
pub fn scan_info(path: &Path, params: &ScanParams) -> Result<ScanInfo> {
    let log = read_scans(path, ScanFormat::Auto, params)?;
    let mut amin = f64::INFINITY;
    let mut amax = f64::NEG_INFINITY;
    let mut rmin = f64::INFINITY;
    let mut rmax = f64::NEG_INFINITY;
    let mut steps = Vec::new();
    for s in &log.scans {
        for (a, r) in s.angles_rad.iter().zip(&s.ranges_m) {
            amin = amin.min(*a);
            amax = amax.max(*a);
            rmin = rmin.min(*r);
            rmax = rmax.max(*r);
        }
        if steps.len() < 20_000 {
            steps.extend(s.angles_rad.windows(2).map(|w| (w[1] - w[0]).abs()));
        }
    }
    let dts: Vec<f64> = log
        .scans
        .windows(2)
        .map(|w| w[1].t_s - w[0].t_s)
        .filter(|d| *d > 0.0)
        .collect();
    let per_scan = log.beams_read as f64 / log.scans.len().max(1) as f64;
    let raw_counts = log.raw_beams_per_scan;
    let pts: Vec<Vec<[f64; 2]>> = log.scans.iter().map(|s| s.points()).collect();
    Ok(ScanInfo {
        kind: "lidar2d scans",
        path: path.display().to_string(),
        scans: log.scans.len(),
        beams_per_scan: if raw_counts[1] > 0 {
            raw_counts
        } else {
            [per_scan as usize; 2]
        },
        dropped_fraction: log.beams_dropped as f64 / log.beams_read.max(1) as f64,
        angle_range_rad: [amin, amax],
        angle_step_rad: median(steps).unwrap_or(0.0),
        rate_hz: median(dts).map(|d| 1.0 / d),
        duration_s: log.scans.last().map_or(0.0, |s| s.t_s) - log.scans[0].t_s,
        range_m: [rmin, rmax],
        inferred_row_axis_rad: super::direction::row_axis(&pts),
        odometry: log.odometry.is_some(),
        warnings: log.warnings,
    })
}

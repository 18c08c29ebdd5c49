//! Preprocessing: points in the sensor frame, keeping only the nearest tree row on each side, as
//! the paper does (it discards the rows behind and the "zero points").
//!
//! The band of each side is found from the data: first the direction of the rows in the sensor
//! frame ([`super::direction::row_axis`]; the sensor may be mounted at any yaw), then a histogram
//! of the lateral offset across that axis of all points within
//! [`PreprocessParams::forward_window_m`] along it, over all scans (the robot follows the row, so
//! its wobble only blurs the peaks). "Left" and "right" here are the two sides of the axis, not
//! yet of the direction of travel (which registration gives). On each side the
//! nearest bin whose (3-bin smoothed) count reaches [`PreprocessParams::min_peak_fraction`] of
//! that side's largest bin starts the row; the local maximum after it is the row line, and the
//! band is the row line ± [`PreprocessParams::band_half_width_m`]. With `mode = "fixed"` the bands
//! come from the config, and with `mode = "off"` every point is kept (e.g. indoor logs).

use orchard_core::{Error, Result};
use serde::{Deserialize, Serialize};

/// How the row bands are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BandMode {
    /// From a lateral histogram of the data.
    Auto,
    /// From `left_band_m` / `right_band_m`.
    Fixed,
    /// Keep every valid point.
    Off,
}

/// Parameters of the row-band preprocessing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PreprocessParams {
    /// auto, fixed or off.
    pub mode: BandMode,
    /// Points farther than this ahead or behind the sensor are dropped, metres (their lateral
    /// offset is blurred by heading wobble).
    pub forward_window_m: f64,
    /// Histogram bin width, metres.
    pub histogram_bin_m: f64,
    /// Largest lateral offset searched for a row, metres.
    pub max_lateral_m: f64,
    /// Half width of a row band around its row line, metres (crown radius + wobble).
    pub band_half_width_m: f64,
    /// A side's row starts at the first bin reaching this fraction of the side's largest bin.
    pub min_peak_fraction: f64,
    /// Left band (lateral offset y, metres) for `mode = "fixed"`.
    pub left_band_m: [f64; 2],
    /// Right band (lateral offset y, metres) for `mode = "fixed"`.
    pub right_band_m: [f64; 2],
}

impl Default for PreprocessParams {
    fn default() -> Self {
        PreprocessParams {
            mode: BandMode::Auto,
            forward_window_m: 15.0,
            histogram_bin_m: 0.1,
            max_lateral_m: 12.0,
            band_half_width_m: 1.3,
            min_peak_fraction: 0.3,
            left_band_m: [0.9, 3.7],
            right_band_m: [-3.7, -0.9],
        }
    }
}

impl PreprocessParams {
    /// Checks the parameters.
    pub fn check(&self) -> Result<()> {
        super::positive("lidar2d.preprocess.forward_window_m", self.forward_window_m)?;
        super::positive("lidar2d.preprocess.histogram_bin_m", self.histogram_bin_m)?;
        super::positive("lidar2d.preprocess.max_lateral_m", self.max_lateral_m)?;
        super::positive(
            "lidar2d.preprocess.band_half_width_m",
            self.band_half_width_m,
        )?;
        if !(self.min_peak_fraction > 0.0 && self.min_peak_fraction <= 1.0) {
            return Err(Error::param(
                "lidar2d.preprocess.min_peak_fraction",
                "must be in (0, 1]",
            ));
        }
        super::range("lidar2d.preprocess.left_band_m", self.left_band_m)?;
        super::range("lidar2d.preprocess.right_band_m", self.right_band_m)
    }
}

/// The lateral bands kept, metres across the row axis in the sensor frame (`None`: that side is
/// dropped).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bands {
    /// Direction of the rows in the sensor frame, radians from its x axis (0 for fixed bands and
    /// for mode off): points are measured along (`u`) and across (`v`, "lateral") it.
    pub axis_rad: f64,
    /// Left band [low, high] (y > 0).
    pub left: Option<[f64; 2]>,
    /// Right band [low, high] (y < 0).
    pub right: Option<[f64; 2]>,
    /// Keep everything (mode off).
    pub all: bool,
}

/// The bands of a mode that needs no data: `Some` for `off` and `fixed`, `None` for `auto`.
pub fn preset_bands(params: &PreprocessParams) -> Option<Bands> {
    match params.mode {
        BandMode::Off => Some(Bands {
            axis_rad: 0.0,
            left: None,
            right: None,
            all: true,
        }),
        BandMode::Fixed => Some(Bands {
            axis_rad: 0.0,
            left: Some(params.left_band_m),
            right: Some(params.right_band_m),
            all: false,
        }),
        BandMode::Auto => None,
    }
}

/// The row axis found from the data ([`super::direction::row_axis`]), or 0 (the sensor's x
/// axis) with a warning when there were too few points.
pub fn axis_or_x(found: Option<f64>, warnings: &mut Vec<String>) -> f64 {
    found.unwrap_or_else(|| {
        warnings.push(
            "too few points to find the direction of the rows; the sensor's x axis is taken as the row"
                .into(),
        );
        0.0
    })
}

/// The lateral histogram of `auto` mode, filled scan by scan (so the scans need not be held):
/// counts of the points within the forward window, per bin of |offset| across the row axis, for
/// each side.
#[derive(Debug, Clone)]
pub struct LateralHistogram {
    axis_rad: f64,
    left: Vec<f64>,
    right: Vec<f64>,
    params: PreprocessParams,
}

impl LateralHistogram {
    /// An empty histogram across the row axis `axis_rad` (radians, sensor frame).
    pub fn new(axis_rad: f64, params: &PreprocessParams) -> Self {
        let nb = (params.max_lateral_m / params.histogram_bin_m).ceil() as usize;
        LateralHistogram {
            axis_rad,
            left: vec![0f64; nb],
            right: vec![0f64; nb],
            params: *params,
        }
    }

    /// Counts one scan's points (sensor frame, metres).
    pub fn add(&mut self, points: &[[f64; 2]]) {
        let nb = self.left.len();
        let turn = axis_turn(self.axis_rad);
        for p in points {
            let p = to_axis(*p, turn);
            if p[0].abs() > self.params.forward_window_m {
                continue;
            }
            let k = (p[1].abs() / self.params.histogram_bin_m) as usize;
            if k >= nb {
                continue;
            }
            if p[1] >= 0.0 {
                self.left[k] += 1.0;
            } else {
                self.right[k] += 1.0;
            }
        }
    }

    /// The bands the counts show (a side without a row is dropped, with a warning).
    pub fn bands(&self, warnings: &mut Vec<String>) -> Bands {
        let params = &self.params;
        let l = row_line(&self.left, params);
        let r = row_line(&self.right, params);
        if l.is_none() {
            warnings.push("no tree row found on one side of the lane; that side dropped".into());
        }
        if r.is_none() {
            warnings
                .push("no tree row found on the other side of the lane; that side dropped".into());
        }
        let h = params.band_half_width_m;
        Bands {
            axis_rad: self.axis_rad,
            left: l.map(|y| [(y - h).max(0.0), y + h]),
            right: r.map(|y| [-(y + h), -(y - h).max(0.0)]),
            all: false,
        }
    }
}

/// Finds the bands from the scans' points (sensor frames). Warnings go to `warnings`.
pub fn find_bands(
    scans: &[Vec<[f64; 2]>],
    params: &PreprocessParams,
    warnings: &mut Vec<String>,
) -> Bands {
    if let Some(b) = preset_bands(params) {
        return b;
    }
    let axis_rad = axis_or_x(super::direction::row_axis(scans), warnings);
    let mut hist = LateralHistogram::new(axis_rad, params);
    for s in scans {
        hist.add(s);
    }
    hist.bands(warnings)
}

/// A sensor-frame point as (along, across) the row axis `axis_rad`, metres.
fn to_axis(p: [f64; 2], axis: AxisTurn) -> [f64; 2] {
    match axis {
        None => p,
        Some((s, c)) => [c * p[0] + s * p[1], -s * p[0] + c * p[1]],
    }
}

/// The sine and cosine of a row axis (radians), or `None` for the axis 0 (no turn), computed
/// once per scan rather than once per point.
type AxisTurn = Option<(f64, f64)>;

/// The [`AxisTurn`] of `axis_rad`.
fn axis_turn(axis_rad: f64) -> AxisTurn {
    (axis_rad != 0.0).then(|| axis_rad.sin_cos())
}

/// The lateral offset (|y|, metres) of the nearest row in one side's histogram.
fn row_line(hist: &[f64], params: &PreprocessParams) -> Option<f64> {
    let n = hist.len();
    let smooth: Vec<f64> = (0..n)
        .map(|i| {
            let lo = i.saturating_sub(1);
            let hi = (i + 1).min(n - 1);
            hist[lo..=hi].iter().sum::<f64>() / (hi - lo + 1) as f64
        })
        .collect();
    let max = smooth.iter().cloned().fold(0.0, f64::max);
    if max <= 0.0 {
        return None;
    }
    let start = smooth
        .iter()
        .position(|&c| c >= params.min_peak_fraction * max)?;
    let mut k = start;
    while k + 1 < n && smooth[k + 1] >= smooth[k] {
        k += 1;
    }
    // Weighted centre of the peak's neighbourhood (±2 bins).
    let lo = k.saturating_sub(2);
    let hi = (k + 2).min(n - 1);
    let (mut w, mut s) = (0.0, 0.0);
    for (i, c) in smooth.iter().enumerate().take(hi + 1).skip(lo) {
        w += c;
        s += c * (i as f64 + 0.5) * params.histogram_bin_m;
    }
    Some(s / w)
}

/// Keeps the points inside the bands (and inside the forward window).
pub fn apply(points: &[[f64; 2]], bands: &Bands, params: &PreprocessParams) -> Vec<[f64; 2]> {
    if bands.all {
        return points.to_vec();
    }
    let turn = axis_turn(bands.axis_rad);
    points
        .iter()
        .filter(|p| {
            let p = to_axis(**p, turn);
            p[0].abs() <= params.forward_window_m
                && (bands.left.is_some_and(|b| p[1] >= b[0] && p[1] <= b[1])
                    || bands.right.is_some_and(|b| p[1] >= b[0] && p[1] <= b[1]))
        })
        .copied()
        .collect()
}

/// The points outside the lane (our addition, for registration): everything from each side's
/// band inwards edge outwards, at any range, so the rows behind the nearest ones and the crowns
/// beyond the forward window stay in, and what is in the lane (people, the ground hits of a tilt
/// bump ahead, the robot's own mount) stays out. A side without a band keeps nothing, as
/// [`apply`]; with `bands.all` every point is kept.
pub fn outside_lane(points: &[[f64; 2]], bands: &Bands) -> Vec<[f64; 2]> {
    if bands.all {
        return points.to_vec();
    }
    let turn = axis_turn(bands.axis_rad);
    points
        .iter()
        .filter(|p| {
            let p = to_axis(**p, turn);
            bands.left.is_some_and(|b| p[1] >= b[0]) || bands.right.is_some_and(|b| p[1] <= b[1])
        })
        .copied()
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_nearest_rows_and_drops_rows_behind() {
        // Rows at y = +2.3, -1.8 (near) and +6.3, -5.8 (behind, fewer points).
        let mut pts = Vec::new();
        for i in 0..200 {
            let x = -6.0 + i as f64 * 0.06;
            pts.push([x, 2.3 + 0.3 * (i as f64).sin()]);
            pts.push([x, -1.8 + 0.3 * (i as f64).cos()]);
            if i % 3 == 0 {
                pts.push([x, 6.3]);
                pts.push([x, -5.8]);
            }
        }
        let mut w = Vec::new();
        let b = find_bands(&[pts.clone()], &PreprocessParams::default(), &mut w);
        let l = b.left.unwrap();
        let r = b.right.unwrap();
        assert!(l[0] < 2.0 && l[1] > 2.6 && l[1] < 6.0, "{l:?}");
        assert!(r[1] > -1.5 && r[0] < -2.1 && r[0] > -5.5, "{r:?}");
        let kept = apply(&pts, &b, &PreprocessParams::default());
        assert!(kept.iter().all(|p| p[1].abs() < 4.0));
        assert!(kept.len() >= 390);
        assert!(w.is_empty());
        let b = find_bands(&[vec![]], &PreprocessParams::default(), &mut w);
        assert!(b.left.is_none() && w.len() == 3, "{w:?}");
    }

    #[test]
    fn outside_lane_keeps_the_rows_behind_and_far_points() {
        let b = Bands {
            axis_rad: 0.0,
            left: Some([1.0, 3.5]),
            right: Some([-3.2, -0.8]),
            all: false,
        };
        let pts = [
            [0.0, 0.5],   // in the lane: out
            [20.0, -0.5], // in the lane, far ahead: out
            [20.0, 2.0],  // nearest row beyond the forward window: in
            [3.0, 6.3],   // row behind: in
            [-4.0, -5.8], // row behind: in
            [1.0, -0.9],  // nearest row: in
        ];
        let o = outside_lane(&pts, &b);
        assert_eq!(o, pts[2..].to_vec());
        assert!(apply(&pts, &b, &PreprocessParams::default()).len() < o.len());
        let one = Bands { left: None, ..b };
        assert_eq!(outside_lane(&pts, &one), vec![pts[4], pts[5]]);
    }
}

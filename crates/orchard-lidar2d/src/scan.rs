//! Scan readers: every format ends as a list of [`Scan`]s of valid beams (angle, range), with the
//! dropped returns counted and anything odd reported as a warning rather than a panic.
//!
//! Formats ([`ScanFormat`]):
//! - **long** CSV, one beam a line, columns found by header name: `angle_rad`, `range_m` (required),
//!   `frame` and/or `t_s` (optional; consecutive lines with the same frame form a scan); any other
//!   column (e.g. `beam`) is ignored.
//! - **wide** CSV, one scan a line: `t_s,angle_min,angle_increment,range_0,range_1,…` (radians,
//!   metres), with or without a header line; an empty range field is a missing return.
//! - **pairs**: headerless `angle_rad,range_m` lines forming one scan (the PythonRobotics
//!   `lidar01.csv`, CRLF line ends, angles not monotonic).
//! - **breezy**: a BreezySLAM log (`exp2.dat`): one scan a line, whitespace-separated; token 0 the
//!   timestamp in microseconds, tokens 2 and 3 the left and right wheel encoder ticks, tokens 24 to
//!   the second-to-last the ranges in millimetres (the last token is ignored, as upstream does) of a
//!   Hokuyo URG-04LX: 240° field of view, beam `i` of `n` at `-120° + i·240°/(n−1)`. Ranges below
//!   20 mm are the sensor's error codes and ranges above 4 m beyond its rated range; both are
//!   dropped. Wheel odometry follows BreezySLAM's `Rover`/`WheeledVehicle` model (wheel radius
//!   77 mm, half axle 165 mm, ticks × 180/2000 = wheel degrees, forward motion = radius × (left +
//!   right wheel radians), yaw change = radius/half-axle × (right − left)), as upstream computes it.
//!
//! Sensor conventions ([`ScanParams::angle_unit`], [`ScanParams::clockwise`],
//! [`ScanParams::upside_down`], [`ScanParams::angle_offset_rad`]; see [`super::convention`]) are
//! applied to every beam in one place, `finish`, which every reader (and [`from_raw`]) ends in.
//! Angles beyond ±2π read as radians look like degrees: that is an error naming the file and the
//! key to set.
//!
//! Validity: a return is kept when its range is finite and within
//! [`ScanParams::min_range_m`, `ScanParams::max_range_m`]; zero ("no return") and over-range values
//! are dropped and counted.

use super::Pose2;
use formats::{parse_breezy, parse_long, parse_pairs, parse_wide};
use orchard_core::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

mod formats;

/// Which returns are valid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScanParams {
    /// Shortest valid range, metres (zero returns and hits on the robot itself are below it).
    pub min_range_m: f64,
    /// Longest valid range, metres (the paper's sensor: 30 m).
    pub max_range_m: f64,
    /// Unit of the beam angles in the file: "rad" or "deg".
    pub angle_unit: AngleUnit,
    /// The driver counts angles clockwise (seen from above).
    pub clockwise: bool,
    /// The sensor is mounted upside down (its count runs clockwise seen from above).
    pub upside_down: bool,
    /// Mounting yaw: added to every beam angle (after mirroring), radians. Set it so that angle 0
    /// looks forward to get outputs in an x-forward frame; the pipeline itself finds the rows and
    /// the direction of travel from the data.
    pub angle_offset_rad: f64,
    /// A known pitch of the scan plane about the y axis of the frame after the mounting yaw
    /// (right-hand rule: positive tips the +x beam down), radians: beams are put on the
    /// horizontal plane ([`super::mount_tilt`]). 0: level.
    pub mount_pitch_rad: f64,
    /// A known roll of the scan plane about the x axis of that frame, applied before the pitch
    /// (right-hand rule: positive tips the +y beam up), radians. 0: level.
    pub mount_roll_rad: f64,
    /// A known range scale: every valid range is multiplied by it (after the range window).
    /// 1: as measured.
    pub range_scale: f64,
}

/// Unit of the beam angles in a scan file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AngleUnit {
    /// Radians.
    Rad,
    /// Degrees.
    Deg,
}

impl Default for ScanParams {
    fn default() -> Self {
        ScanParams {
            min_range_m: 0.1,
            max_range_m: 30.0,
            angle_unit: AngleUnit::Rad,
            clockwise: false,
            upside_down: false,
            angle_offset_rad: 0.0,
            mount_pitch_rad: 0.0,
            mount_roll_rad: 0.0,
            range_scale: 1.0,
        }
    }
}

impl ScanParams {
    /// Checks the range window.
    pub fn check(&self) -> Result<()> {
        super::range(
            "lidar2d.scan.[min_range_m, max_range_m]",
            [self.min_range_m, self.max_range_m],
        )?;
        super::positive("lidar2d.scan.max_range_m", self.max_range_m)?;
        if !self.angle_offset_rad.is_finite() {
            return Err(Error::param(
                "lidar2d.scan.angle_offset_rad",
                "must be a finite number of radians",
            ));
        }
        for (key, v) in [
            ("lidar2d.scan.mount_pitch_rad", self.mount_pitch_rad),
            ("lidar2d.scan.mount_roll_rad", self.mount_roll_rad),
        ] {
            if !(v.is_finite() && v.abs() < 1.0) {
                return Err(Error::param(
                    key,
                    "must be a tilt in radians below 1 (57°) in size",
                ));
            }
        }
        if !(self.range_scale.is_finite() && self.range_scale > 0.5 && self.range_scale < 2.0) {
            return Err(Error::param(
                "lidar2d.scan.range_scale",
                "must be a factor between 0.5 and 2 (1: ranges as measured)",
            ));
        }
        Ok(())
    }

    /// The sensor convention these options describe.
    pub fn convention(&self) -> super::convention::SensorConvention {
        super::convention::SensorConvention {
            degrees: self.angle_unit == AngleUnit::Deg,
            mirror: self.clockwise != self.upside_down,
            offset_rad: self.angle_offset_rad,
        }
    }
}

/// Odometry of the sensor in the file's frame, converted with the sensor convention of `params`
/// (as the scans are, see [`super::convention`]).
pub fn convert_odometry(params: &ScanParams, odometry: Vec<Pose2>) -> Vec<Pose2> {
    let c = params.convention();
    if c.is_identity() {
        return odometry;
    }
    odometry.into_iter().map(|p| c.pose(p)).collect()
}

/// One scan: its valid beams only.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scan {
    /// Frame number (from the file, or the scan's index).
    pub frame: usize,
    /// Time stamp, seconds.
    pub t_s: f64,
    /// Beam angles, radians, counter-clockwise from the sensor's x axis.
    pub angles_rad: Vec<f64>,
    /// Ranges, metres.
    pub ranges_m: Vec<f64>,
    /// Angle of the scan's first beam as the file gives it (valid or not), after the sensor
    /// conventions, radians: where its sweep began (`None`: unknown, e.g. a simulated scan).
    /// Deskewing ([`crate::register::RegisterParams::deskew`]) times the beams from it.
    pub sweep_start_rad: Option<f64>,
}

impl Scan {
    /// The beams as points `(r cos a, r sin a)` in the scan's own frame, metres.
    pub fn points(&self) -> Vec<[f64; 2]> {
        self.angles_rad
            .iter()
            .zip(&self.ranges_m)
            .map(|(a, r)| {
                let (s, c) = a.sin_cos();
                [r * c, r * s]
            })
            .collect()
    }
}

/// The scans of one file, with what was dropped and any warnings.
#[derive(Debug, Clone, Default)]
pub struct ScanLog {
    /// The scans in file order.
    pub scans: Vec<Scan>,
    /// Odometry poses, one per scan, in the odometry's own frame (BreezySLAM logs carry it).
    pub odometry: Option<Vec<Pose2>>,
    /// Beams read, valid or not.
    pub beams_read: usize,
    /// Beams dropped as zero, invalid or out of range.
    pub beams_dropped: usize,
    /// Beams read per scan, valid or not: [fewest, most].
    pub raw_beams_per_scan: [usize; 2],
    /// Things a user should know (non-monotonic angles, empty scans, mismatched beam counts).
    pub warnings: Vec<String>,
}

/// The scan file formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScanFormat {
    /// Guess from the extension and the first line.
    Auto,
    /// Long CSV, one beam a line.
    Long,
    /// Wide CSV, one scan a line.
    Wide,
    /// Headerless `angle_rad,range_m` pairs, one scan.
    Pairs,
    /// BreezySLAM log.
    Breezy,
}

impl std::str::FromStr for ScanFormat {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.to_ascii_lowercase().as_str() {
            "auto" => Ok(ScanFormat::Auto),
            "long" => Ok(ScanFormat::Long),
            "wide" => Ok(ScanFormat::Wide),
            "pairs" => Ok(ScanFormat::Pairs),
            "breezy" => Ok(ScanFormat::Breezy),
            _ => Err(Error::param(
                "format",
                format!("unknown scan format `{s}` (auto, long, wide, pairs, breezy)"),
            )),
        }
    }
}

/// A scan before validity filtering.
struct RawScan {
    frame: usize,
    t_s: f64,
    angles: Vec<f64>,
    ranges: Vec<f64>,
    /// Angle of the sweep's first beam when the caller knows it better than `angles[0]`
    /// (a scan already reduced to its valid beams), radians, before the sensor conventions.
    sweep_start: Option<f64>,
}

/// Reads a scan file (CSV or BreezySLAM log) of the given format (or guessed with
/// [`ScanFormat::Auto`]). ROS bags are read by [`crate::bag`]; [`crate::input::read_scans`]
/// takes either.
pub fn read_scan_file(path: &Path, format: ScanFormat, params: &ScanParams) -> Result<ScanLog> {
    params.check()?;
    let text = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let text = String::from_utf8_lossy(&text);
    let format = match format {
        ScanFormat::Auto => guess_format(path, &text)?,
        f => f,
    };
    let mut warnings = Vec::new();
    let (raw, odometry, limits) = match format {
        ScanFormat::Long => (parse_long(path, &text, &mut warnings)?, None, None),
        ScanFormat::Wide => (parse_wide(path, &text, &mut warnings)?, None, None),
        ScanFormat::Pairs => (parse_pairs(path, &text)?, None, None),
        ScanFormat::Breezy => {
            let (raw, odo) = parse_breezy(path, &text, &mut warnings)?;
            (raw, Some(odo), Some((0.02, 4.0)))
        }
        ScanFormat::Auto => unreachable!("resolved above"),
    };
    finish(path, raw, odometry, params, limits, warnings)
}

fn guess_format(path: &Path, text: &str) -> Result<ScanFormat> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    if ext == "dat" || ext == "log" {
        return Ok(ScanFormat::Breezy);
    }
    let first = text
        .lines()
        .find(|l| !l.trim().is_empty())
        .ok_or_else(|| Error::bad_input(path, "the file is empty"))?;
    let lower = first.to_ascii_lowercase();
    if lower.contains("angle_min") || lower.contains("angle_increment") {
        return Ok(ScanFormat::Wide);
    }
    if lower.contains("range") || lower.contains("angle") {
        return Ok(ScanFormat::Long);
    }
    let fields: Vec<&str> = first.split(',').collect();
    let numeric = fields.iter().all(|f| f.trim().parse::<f64>().is_ok());
    if !numeric {
        if first.split_whitespace().count() > 24 {
            return Ok(ScanFormat::Breezy);
        }
        return Err(Error::bad_input(
            path,
            "cannot tell the scan format: the first line is neither a known header \
             (angle_rad, range_m / angle_min, angle_increment) nor numbers; give --format",
        ));
    }
    match fields.len() {
        2 => Ok(ScanFormat::Pairs),
        n if n >= 4 => Ok(ScanFormat::Wide),
        n => Err(Error::bad_input(
            path,
            format!("a headerless line of {n} numbers is no known scan format; give --format"),
        )),
    }
}

fn csv_reader(text: &str, headers: bool) -> csv::Reader<&[u8]> {
    csv_reader_trimmed(text, headers, csv::Trim::All)
}

/// A reader that trims as `trim` says (the csv crate's trimming copies every record: the long
/// format, one beam a line, trims its few fields itself).
fn csv_reader_trimmed(text: &str, headers: bool, trim: csv::Trim) -> csv::Reader<&[u8]> {
    csv::ReaderBuilder::new()
        .has_headers(headers)
        .flexible(true)
        .trim(trim)
        .comment(Some(b'#'))
        .from_reader(text.as_bytes())
}

fn parse_f64(path: &Path, line: u64, what: &str, s: &str) -> Result<f64> {
    if s.is_empty() {
        return Ok(f64::NAN);
    }
    s.parse::<f64>()
        .map_err(|_| Error::bad_input(path, format!("line {line}: {what} `{s}` is not a number")))
}

/// Keeps the valid beams of every scan, converts the odometry and checks that something is
/// left to register.
fn finish(
    path: &Path,
    raw: Vec<RawScan>,
    odometry: Option<Vec<Pose2>>,
    params: &ScanParams,
    format_limits: Option<(f64, f64)>,
    mut warnings: Vec<String>,
) -> Result<ScanLog> {
    if raw.is_empty() {
        return Err(Error::bad_input(path, "no scan in the file"));
    }
    let (lo, hi) = match format_limits {
        Some((a, b)) => (params.min_range_m.max(a), params.max_range_m.min(b)),
        None => (params.min_range_m, params.max_range_m),
    };
    let conv = params.convention();
    if !conv.degrees {
        check_not_degrees(path, &raw)?;
    }
    let level = !super::mount_tilt::is_level(params);
    let odometry = odometry.map(|o| convert_odometry(params, o));
    let mut log = ScanLog {
        odometry,
        ..Default::default()
    };
    let mut counts = BeamCounts::default();
    log.raw_beams_per_scan = [usize::MAX, 0];
    for r in raw {
        let mut s = valid_beams(r, &conv, (lo, hi), &mut log, &mut counts);
        if level {
            level_scan(&mut s, params);
        }
        log.scans.push(s);
    }
    counts.warn(&mut warnings);
    if log.beams_read > 0 && counts.zero_beams == log.beams_read {
        return Err(Error::bad_input(
            path,
            format!(
                "every range of every scan is 0 (no return; {} beams read): nothing to register; check that the range column holds the ranges",
                log.beams_read
            ),
        ));
    }
    if log.scans.iter().all(|s| s.ranges_m.is_empty()) {
        return Err(Error::bad_input(
            path,
            format!(
                "no valid return in any scan ({} beams read, valid range {lo}..{hi} m)",
                log.beams_read
            ),
        ));
    }
    if log.scans.len() == 1 {
        warnings.push("a single scan: registration has nothing to align".to_string());
    }
    log.warnings = warnings;
    Ok(log)
}

/// Puts the beams of `s` on the horizontal plane with the known tilt and range scale of
/// `params` ([`super::mount_tilt`]).
pub(crate) fn level_scan(s: &mut Scan, params: &ScanParams) {
    for (a, r) in s.angles_rad.iter_mut().zip(s.ranges_m.iter_mut()) {
        (*a, *r) = super::mount_tilt::level_beam(params, *a, *r);
    }
}

/// An error when beam angles said to be radians reach beyond ±2π (they look like degrees).
fn check_not_degrees(path: &Path, raw: &[RawScan]) -> Result<()> {
    let widest = raw
        .iter()
        .flat_map(|r| r.angles.iter())
        .filter(|a| a.is_finite())
        .fold(0.0f64, |m, a| m.max(a.abs()));
    if widest > std::f64::consts::TAU + 1e-6 {
        return Err(Error::bad_input(
            path,
            format!(
                "beam angles reach {widest:.3}, beyond ±2π: they look like degrees; set lidar2d.scan.angle_unit = \"deg\" (or convert them to radians)"
            ),
        ));
    }
    Ok(())
}

/// What the validity filter saw over all scans, for the warnings.
#[derive(Default)]
struct BeamCounts {
    /// Beams of range exactly 0 (no return).
    zero_beams: usize,
    /// Scans whose beam angles step against their main direction.
    non_monotonic: usize,
    /// Scans with no valid return.
    empty: usize,
    /// Beams dropped for a non-finite angle.
    bad_angles: usize,
}

impl BeamCounts {
    /// Adds the warnings these counts call for.
    fn warn(&self, warnings: &mut Vec<String>) {
        let (non_monotonic, bad_angles, empty) = (self.non_monotonic, self.bad_angles, self.empty);
        if non_monotonic > 0 {
            warnings.push(format!(
                "{non_monotonic} scan(s) have non-monotonic beam angles (kept: each beam is used as its own angle says)"
            ));
        }
        if bad_angles > 0 {
            warnings.push(format!(
                "{bad_angles} beam(s) with a non-finite angle dropped"
            ));
        }
        if empty > 0 {
            warnings.push(format!("{empty} scan(s) have no valid return"));
        }
    }
}

/// True when the angles step against their main direction other than by a wrap (a jump of
/// about 2π): the beams are out of order.
fn steps_against(angles: &[f64]) -> bool {
    let (mut rising, mut falling, mut up_steps, mut down_steps) = (0usize, 0usize, 0usize, 0usize);
    for w in angles.windows(2) {
        let d = w[1] - w[0];
        if d > 0.0 {
            rising += 1;
            if d < std::f64::consts::PI {
                up_steps += 1;
            }
        } else if d < 0.0 {
            falling += 1;
            if -d < std::f64::consts::PI {
                down_steps += 1;
            }
        }
    }
    let against = if rising >= falling {
        down_steps
    } else {
        up_steps
    };
    against > 0
}

/// The scan with its valid beams (finite angle, range in `limits`), counting the others in
/// `log` and `counts`.
fn valid_beams(
    r: RawScan,
    conv: &super::convention::SensorConvention,
    (lo, hi): (f64, f64),
    log: &mut ScanLog,
    counts: &mut BeamCounts,
) -> Scan {
    let mut s = Scan {
        frame: r.frame,
        t_s: if r.t_s.is_finite() {
            r.t_s
        } else {
            r.frame as f64 * 0.1
        },
        sweep_start_rad: r
            .sweep_start
            .or(r.angles.first().copied())
            .map(|a| conv.beam_angle(a))
            .filter(|a| a.is_finite()),
        ..Default::default()
    };
    log.beams_read += r.ranges.len();
    log.raw_beams_per_scan[0] = log.raw_beams_per_scan[0].min(r.ranges.len());
    log.raw_beams_per_scan[1] = log.raw_beams_per_scan[1].max(r.ranges.len());
    if steps_against(&r.angles) {
        counts.non_monotonic += 1;
    }
    for (a, d) in r.angles.iter().zip(&r.ranges) {
        if *d == 0.0 {
            counts.zero_beams += 1;
        }
        let a = &conv.beam_angle(*a);
        if !a.is_finite() {
            counts.bad_angles += 1;
            log.beams_dropped += 1;
            continue;
        }
        if d.is_finite() && *d >= lo && *d <= hi {
            s.angles_rad.push(*a);
            s.ranges_m.push(*d);
        } else {
            log.beams_dropped += 1;
        }
    }
    if s.ranges_m.is_empty() {
        counts.empty += 1;
    }
    s
}

/// Reads an odometry CSV (`t_s,x,y,yaw`, optional `frame`; metres, radians) and returns one pose
/// per scan: by frame number when the file has a `frame` column, by line when it has as many lines
/// as there are scans, otherwise interpolated linearly in time.
pub fn read_odometry(path: &Path, scans: &[Scan]) -> Result<Vec<Pose2>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut rdr = csv_reader(&text, true);
    let headers = rdr
        .headers()
        .map_err(|e| Error::bad_input(path, format!("cannot read the header line: {e}")))?
        .clone();
    let col = |n: &str| headers.iter().position(|h| h.eq_ignore_ascii_case(n));
    let (cx, cy, cyaw) = match (col("x"), col("y"), col("yaw")) {
        (Some(a), Some(b), Some(c)) => (a, b, c),
        _ => return Err(Error::bad_input(path, "odometry needs columns x, y, yaw")),
    };
    let cf = col("frame");
    let ct = col("t_s");
    let mut rows: Vec<(Option<usize>, f64, Pose2)> = Vec::new();
    for (i, rec) in rdr.records().enumerate() {
        let line = i as u64 + 2;
        let rec = rec.map_err(|e| Error::bad_input(path, format!("line {line}: {e}")))?;
        let g = |c: usize| rec.get(c).unwrap_or("");
        let p = Pose2::new(
            parse_f64(path, line, "x", g(cx))?,
            parse_f64(path, line, "y", g(cy))?,
            parse_f64(path, line, "yaw", g(cyaw))?,
        );
        if !(p.x.is_finite() && p.y.is_finite() && p.yaw.is_finite()) {
            return Err(Error::bad_input(
                path,
                format!("line {line}: non-finite pose"),
            ));
        }
        let f = match cf {
            Some(c) => Some(g(c).parse::<usize>().map_err(|_| {
                Error::bad_input(path, format!("line {line}: frame is not an integer"))
            })?),
            None => None,
        };
        let t = match ct {
            Some(c) => parse_f64(path, line, "t_s", g(c))?,
            None => f64::NAN,
        };
        rows.push((f, t, p));
    }
    if rows.is_empty() {
        return Err(Error::bad_input(path, "no odometry line"));
    }
    if cf.is_some() {
        let map: std::collections::HashMap<usize, Pose2> =
            rows.iter().map(|(f, _, p)| (f.unwrap_or(0), *p)).collect();
        return scans
            .iter()
            .map(|s| {
                map.get(&s.frame).copied().ok_or_else(|| {
                    Error::Mismatch(format!(
                        "{}: no odometry for scan frame {}",
                        path.display(),
                        s.frame
                    ))
                })
            })
            .collect();
    }
    if rows.len() == scans.len() {
        return Ok(rows.iter().map(|r| r.2).collect());
    }
    if ct.is_none() || rows.iter().any(|r| !r.1.is_finite()) {
        return Err(Error::Mismatch(format!(
            "{}: {} odometry lines for {} scans and no usable t_s column to interpolate",
            path.display(),
            rows.len(),
            scans.len()
        )));
    }
    rows.sort_by(|a, b| a.1.total_cmp(&b.1));
    Ok(scans
        .iter()
        .map(|s| {
            let k = rows.partition_point(|r| r.1 <= s.t_s);
            if k == 0 {
                rows[0].2
            } else if k >= rows.len() {
                rows[rows.len() - 1].2
            } else {
                let (t0, p0) = (rows[k - 1].1, rows[k - 1].2);
                let (t1, p1) = (rows[k].1, rows[k].2);
                let w = if t1 > t0 {
                    (s.t_s - t0) / (t1 - t0)
                } else {
                    0.0
                };
                Pose2::new(
                    p0.x + w * (p1.x - p0.x),
                    p0.y + w * (p1.y - p0.y),
                    p0.yaw + w * super::wrap_angle(p1.yaw - p0.yaw),
                )
            }
        })
        .collect())
}

/// The median, over the steps of `poses` that move at least 2 cm, of how far the direction of
/// travel (forward or backward) lies from the heading `yaw × scale` plus the one constant offset
/// that fits best (a sensor or odometry frame whose x is not the robot's forward axis), radians
/// (0 to π/2); `None` with fewer than 10 such steps.
fn median_heading_misfit(poses: &[Pose2], scale: f64) -> Option<f64> {
    use std::f64::consts::PI;
    let half_turn = |d: f64| d - PI * (d / PI).round();
    let gaps: Vec<f64> = poses
        .windows(2)
        .filter_map(|w| {
            let (dx, dy) = (w[1].x - w[0].x, w[1].y - w[0].y);
            if dx.hypot(dy) < 0.02 {
                return None;
            }
            let (a0, a1) = (w[0].yaw * scale, w[1].yaw * scale);
            let heading = a0 + 0.5 * super::wrap_angle(a1 - a0);
            Some(half_turn(dy.atan2(dx) - heading))
        })
        .collect();
    if gaps.len() < 10 {
        return None;
    }
    // the mean direction of the doubled gaps (defined modulo π) is the best constant offset
    let (s, c) = gaps.iter().fold((0.0, 0.0), |(s, c), g| {
        (s + (2.0 * g).sin(), c + (2.0 * g).cos())
    });
    let offset = 0.5 * s.atan2(c);
    let mut misfit: Vec<f64> = gaps.iter().map(|g| half_turn(g - offset).abs()).collect();
    let mid = misfit.len() / 2;
    Some(*misfit.select_nth_unstable_by(mid, f64::total_cmp).1)
}

/// A warning when the yaw of an odometry file (read as radians, as its columns are documented)
/// looks like degrees: the robot travels along its heading (forward or backward, give or take
/// one constant offset) when the yaw is read as degrees (median misfit under 0.2 rad) but not
/// when read as radians (over 0.4 rad, and three times the degrees misfit). Simulated runs in
/// radians misfit 0.06–0.16 rad as radians; the same in degrees 0.60–0.77 (0.6 on the foreign
/// run).
/// Yaw within ±2π cannot be told apart by its range, as beam angles can; this checks the
/// motion instead. `None` when the file fits radians or is too short to tell.
pub fn odometry_yaw_unit_warning(path: &Path, poses: &[Pose2]) -> Option<String> {
    let as_rad = median_heading_misfit(poses, 1.0)?;
    let as_deg = median_heading_misfit(poses, std::f64::consts::PI / 180.0)?;
    (as_rad > 0.4 && as_deg < 0.2 && 3.0 * as_deg < as_rad).then(|| {
        format!(
            "{}: the odometry yaw looks like degrees: the robot moves along its heading when the yaw is read as degrees (median misfit {:.2} rad) but not as radians ({:.2} rad); the yaw column must be radians: convert it (radians = degrees × π/180)",
            path.display(),
            as_deg,
            as_rad
        )
    })
}

/// Turns scans holding every beam (zero or out-of-range ranges included, as the simulator writes
/// them) into a [`ScanLog`] of valid beams, with the same counting and warnings as the readers.
pub fn from_raw(
    scans: Vec<Scan>,
    odometry: Option<Vec<Pose2>>,
    params: &ScanParams,
) -> Result<ScanLog> {
    params.check()?;
    let raw = scans
        .into_iter()
        .map(|s| RawScan {
            frame: s.frame,
            t_s: s.t_s,
            angles: s.angles_rad,
            ranges: s.ranges_m,
            sweep_start: s.sweep_start_rad,
        })
        .collect();
    finish(
        Path::new("<simulated>"),
        raw,
        odometry,
        params,
        None,
        Vec::new(),
    )
}

/// The path a log was read from, for messages.
pub fn describe(path: &Path, log: &ScanLog) -> String {
    let p: PathBuf = path.to_path_buf();
    format!(
        "{}: {} scan(s), {} beams read, {} dropped (zero, invalid or out of range)",
        p.display(),
        log.scans.len(),
        log.beams_read,
        log.beams_dropped
    )
}

#[cfg(test)]
mod tests;

//! The text scan formats: long (one beam a line), wide (one scan a line), pairs (one scan of
//! angle/range pairs) and BreezySLAM logs (scans with wheel odometry).

use super::{csv_reader, csv_reader_trimmed, parse_f64, RawScan};
use crate::Pose2;
use orchard_core::{Error, Result};
use std::path::Path;

/// The long format: one beam a line, columns named by the header.
pub(super) fn parse_long(
    path: &Path,
    text: &str,
    warnings: &mut Vec<String>,
) -> Result<Vec<RawScan>> {
    let mut rdr = csv_reader_trimmed(text, true, csv::Trim::None);
    let headers = rdr
        .headers()
        .map_err(|e| Error::bad_input(path, format!("cannot read the header line: {e}")))?
        .clone();
    let find = |names: &[&str]| {
        headers
            .iter()
            .position(|h| names.iter().any(|n| h.trim().eq_ignore_ascii_case(n)))
    };
    let angle = find(&["angle_rad", "angle"])
        .ok_or_else(|| Error::bad_input(path, "no `angle_rad` column in the header"))?;
    let range = find(&["range_m", "range"])
        .ok_or_else(|| Error::bad_input(path, "no `range_m` column in the header"))?;
    let frame_col = find(&["frame"]);
    let t_col = find(&["t_s", "time_s", "t"]);
    let mut out: Vec<RawScan> = Vec::new();
    let mut key_prev: Option<String> = None;
    let mut backwards = 0usize;
    let mut last_frame: Option<i64> = None;
    // One record reused for every line (no allocation per beam).
    let mut rec = csv::StringRecord::new();
    for i in 0.. {
        let line = i as u64 + 2;
        match rdr.read_record(&mut rec) {
            Ok(true) => {}
            Ok(false) => break,
            Err(e) => return Err(Error::bad_input(path, format!("line {line}: {e}"))),
        }
        let get = |c: usize| rec.get(c).unwrap_or("").trim();
        let a = parse_f64(path, line, "angle_rad", get(angle))?;
        let r = parse_f64(path, line, "range_m", get(range))?;
        let t = match t_col {
            Some(c) => parse_f64(path, line, "t_s", get(c))?,
            None => f64::NAN,
        };
        let key = match (frame_col, t_col) {
            (Some(c), _) => get(c),
            (None, Some(c)) => get(c),
            (None, None) => "",
        };
        if key_prev.as_deref() != Some(key) {
            let frame = match frame_col {
                Some(_) => {
                    let f: i64 = key.parse().map_err(|_| {
                        Error::bad_input(
                            path,
                            format!("line {line}: frame `{key}` is not an integer"),
                        )
                    })?;
                    if f < 0 {
                        return Err(Error::bad_input(
                            path,
                            format!("line {line}: negative frame {f}"),
                        ));
                    }
                    if last_frame.is_some_and(|p| f < p) {
                        backwards += 1;
                    }
                    last_frame = Some(f);
                    f as usize
                }
                None => out.len(),
            };
            out.push(RawScan {
                sweep_start: None,
                frame,
                t_s: t,
                angles: Vec::new(),
                ranges: Vec::new(),
            });
            key_prev = Some(key.to_string());
        }
        let s = out.last_mut().expect("pushed above");
        s.angles.push(a);
        s.ranges.push(r);
    }
    if backwards > 0 {
        warnings.push(format!(
            "{backwards} time(s) the frame number went backwards; scans are kept in file order"
        ));
    }
    Ok(out)
}

/// The wide format: one scan a line (`angle_min`, `angle_increment`, then the ranges).
pub(super) fn parse_wide(
    path: &Path,
    text: &str,
    warnings: &mut Vec<String>,
) -> Result<Vec<RawScan>> {
    let first = text.lines().next().unwrap_or("");
    let has_header = first
        .split(',')
        .next()
        .is_some_and(|f| f.trim().parse::<f64>().is_err());
    let mut rdr = csv_reader(text, has_header);
    let mut out = Vec::new();
    let mut counts_differ = 0usize;
    let mut first_count = None;
    for (i, rec) in rdr.records().enumerate() {
        let line = i as u64 + 1 + has_header as u64;
        let rec = rec.map_err(|e| Error::bad_input(path, format!("line {line}: {e}")))?;
        if rec.len() < 4 {
            return Err(Error::bad_input(
                path,
                format!("line {line}: a wide scan line needs t_s, angle_min, angle_increment and ranges; got {} fields", rec.len()),
            ));
        }
        let t = parse_f64(path, line, "t_s", &rec[0])?;
        let a0 = parse_f64(path, line, "angle_min", &rec[1])?;
        let da = parse_f64(path, line, "angle_increment", &rec[2])?;
        if !(a0.is_finite() && da.is_finite()) || da == 0.0 {
            return Err(Error::bad_input(
                path,
                format!(
                    "line {line}: angle_min and angle_increment must be finite, increment non-zero"
                ),
            ));
        }
        let n = rec.len() - 3;
        match first_count {
            None => first_count = Some(n),
            Some(m) if m != n => counts_differ += 1,
            _ => {}
        }
        let mut ranges = Vec::with_capacity(n);
        for f in rec.iter().skip(3) {
            ranges.push(parse_f64(path, line, "range", f)?);
        }
        out.push(RawScan {
            sweep_start: None,
            frame: out.len(),
            t_s: t,
            angles: (0..n).map(|k| a0 + k as f64 * da).collect(),
            ranges,
        });
    }
    if counts_differ > 0 {
        warnings.push(format!(
            "{counts_differ} scan line(s) have a beam count different from the first line's {}",
            first_count.unwrap_or(0)
        ));
    }
    Ok(out)
}

/// Headerless `angle_rad,range_m` pairs: one scan.
pub(super) fn parse_pairs(path: &Path, text: &str) -> Result<Vec<RawScan>> {
    let mut rdr = csv_reader(text, false);
    let mut scan = RawScan {
        sweep_start: None,
        frame: 0,
        t_s: 0.0,
        angles: Vec::new(),
        ranges: Vec::new(),
    };
    for (i, rec) in rdr.records().enumerate() {
        let line = i as u64 + 1;
        let rec = rec.map_err(|e| Error::bad_input(path, format!("line {line}: {e}")))?;
        if rec.len() < 2 {
            return Err(Error::bad_input(
                path,
                format!("line {line}: expected angle_rad,range_m"),
            ));
        }
        scan.angles
            .push(parse_f64(path, line, "angle_rad", &rec[0])?);
        scan.ranges.push(parse_f64(path, line, "range_m", &rec[1])?);
    }
    Ok(vec![scan])
}

/// BreezySLAM `Rover` odometry constants.
const WHEEL_RADIUS_M: f64 = 0.077;
const HALF_AXLE_M: f64 = 0.165;
const TICKS_TO_DEG: f64 = 180.0 / 2000.0;

/// A BreezySLAM log: one scan a line after the time stamp and wheel odometry ticks; returns
/// the scans and the odometry poses.
pub(super) fn parse_breezy(
    path: &Path,
    text: &str,
    warnings: &mut Vec<String>,
) -> Result<(Vec<RawScan>, Vec<Pose2>)> {
    let mut out = Vec::new();
    let mut odo = Vec::new();
    let mut pose = Pose2::identity();
    let mut prev_ticks: Option<(f64, f64)> = None;
    let mut t0 = None;
    let mut counts_differ = 0usize;
    for (i, line) in text.lines().enumerate() {
        let toks: Vec<&str> = line.split_whitespace().collect();
        if toks.is_empty() {
            continue;
        }
        let ln = i + 1;
        if toks.len() < 26 {
            return Err(Error::bad_input(
                path,
                format!("line {ln}: {} tokens; a BreezySLAM scan line has timestamp, odometry and ranges from token 24 on", toks.len()),
            ));
        }
        let num = |k: usize, what: &str| -> Result<f64> {
            toks[k].parse::<f64>().map_err(|_| {
                Error::bad_input(
                    path,
                    format!("line {ln}: {what} `{}` is not a number", toks[k]),
                )
            })
        };
        let t_us = num(0, "timestamp")?;
        let left = num(2, "left wheel ticks")?;
        let right = num(3, "right wheel ticks")?;
        let ranges_tok = &toks[24..toks.len() - 1];
        let n = ranges_tok.len();
        if let Some(first) = out.first().map(|s: &RawScan| s.ranges.len()) {
            if first != n {
                counts_differ += 1;
            }
        }
        let mut ranges = Vec::with_capacity(n);
        for (k, tok) in ranges_tok.iter().enumerate() {
            let mm: f64 = tok.parse().map_err(|_| {
                Error::bad_input(
                    path,
                    format!("line {ln}: range token {} `{tok}` is not a number", k + 24),
                )
            })?;
            ranges.push(mm / 1000.0);
        }
        let fov = 240f64.to_radians();
        let angles = (0..n)
            .map(|k| -fov / 2.0 + k as f64 * fov / (n.max(2) - 1) as f64)
            .collect();
        let t0v = *t0.get_or_insert(t_us);
        if let Some((pl, pr)) = prev_ticks {
            let dl = ((left - pl) * TICKS_TO_DEG).to_radians();
            let dr = ((right - pr) * TICKS_TO_DEG).to_radians();
            let dxy = WHEEL_RADIUS_M * (dl + dr);
            let dth = WHEEL_RADIUS_M / HALF_AXLE_M * (dr - dl);
            let mid = pose.yaw + dth / 2.0;
            pose = Pose2::new(
                pose.x + dxy * mid.cos(),
                pose.y + dxy * mid.sin(),
                crate::wrap_angle(pose.yaw + dth),
            );
        }
        prev_ticks = Some((left, right));
        odo.push(pose);
        out.push(RawScan {
            sweep_start: None,
            frame: out.len(),
            t_s: (t_us - t0v) / 1e6,
            angles,
            ranges,
        });
    }
    if counts_differ > 0 {
        warnings.push(format!(
            "{counts_differ} scan line(s) have a different beam count from the first"
        ));
    }
    Ok((out, odo))
}

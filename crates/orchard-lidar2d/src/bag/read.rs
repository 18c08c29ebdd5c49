//! A bag's LaserScan topic as a [`ScanLog`]: valid beams only, scans in header-stamp order (a
//! scan recorded late is put back in its place), and, when the bag has odometry, one odometry
//! pose per scan interpolated at the scan's stamp.
//!
//! A beam is valid when its range is finite and within both the message's
//! `range_min..=range_max` and [`ScanParams`]' window. A scan's time `t_s` is its header stamp
//! (the first beam's time, as ROS defines it) in seconds after the first scan's; beam `i` lies at
//! `angle_min + i·angle_increment`, taken at `stamp + i·time_increment`. By default the pipeline
//! treats each scan as taken at one instant; with [`BagOptions::deskew`] (and odometry) every
//! beam is moved to where the sensor was at the stamp (`deskew.rs`).

use super::decode::{LaserScan, OdometryPose, Wire};
use super::deskew::deskew;
use super::source::Topic;
use super::types::{self, Known, TypeEvidence};
use super::{bag_files, open_file, union_topics};
use crate::scan::{convert_odometry, Scan, ScanLog, ScanParams};
use crate::{wrap_angle, Pose2};
use orchard_core::{Error, Result};
use std::path::Path;

/// Which topics to read.
#[derive(Debug, Clone, PartialEq)]
pub struct BagOptions {
    /// The LaserScan topic; `None`: the bag's only LaserScan topic.
    pub scan_topic: Option<String>,
    /// The Odometry topic; `None`: the bag's only Odometry topic, if it has one.
    pub odom_topic: Option<String>,
    /// Read odometry at all (`--odometry none` turns it off).
    pub odometry: bool,
    /// Deskew each scan by the robot's motion during its sweep (per-beam times from
    /// `time_increment`, motion from the odometry); nothing changes where `time_increment` is 0.
    pub deskew: bool,
}

impl Default for BagOptions {
    fn default() -> Self {
        BagOptions {
            scan_topic: None,
            odom_topic: None,
            odometry: true,
            deskew: false,
        }
    }
}

fn list(topics: &[&Topic]) -> String {
    topics
        .iter()
        .map(|t| format!("{} ({})", t.name, t.msg_type))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The topic to read for `known`: the one named, or the only one of that type. `Ok(None)` when
/// none was named and the bag has none (an error for LaserScan).
fn choose<'a>(
    path: &Path,
    topics: &'a [Topic],
    named: Option<&str>,
    known: Known,
    flag: &str,
) -> Result<Option<&'a Topic>> {
    let all: Vec<&Topic> = topics.iter().collect();
    let of_type: Vec<&Topic> = topics
        .iter()
        .filter(|t| t.msg_type == known.name())
        .collect();
    let t = match named {
        Some(name) => {
            let t = topics.iter().find(|t| t.name == name).ok_or_else(|| {
                Error::bad_input(path, format!("no topic {name} (topics: {})", list(&all)))
            })?;
            if t.msg_type != known.name() {
                return Err(Error::bad_input(
                    path,
                    format!("topic {name} is {}, not {}", t.msg_type, known.name()),
                ));
            }
            t
        }
        None => match of_type.as_slice() {
            [] if known == Known::Odometry => return Ok(None),
            [] => {
                return Err(Error::bad_input(
                    path,
                    format!(
                        "no {} topic (topics: {})",
                        known.name(),
                        if all.is_empty() {
                            "none".to_string()
                        } else {
                            list(&all)
                        }
                    ),
                ))
            }
            [t] => t,
            several => {
                return Err(Error::bad_input(
                    path,
                    format!(
                        "{} {} topics: {}; choose one with {flag}",
                        several.len(),
                        known.name(),
                        several
                            .iter()
                            .map(|t| t.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ))
            }
        },
    };
    let ev = TypeEvidence {
        hash: t.hash.as_deref(),
        definition: t.definition.as_deref(),
    };
    types::check(known, &ev).map_err(|why| {
        Error::bad_input(
            path,
            format!("topic {}: recorded as {}, but {why}", t.name, known.name()),
        )
    })?;
    if t.wire().is_none() {
        return Err(Error::bad_input(
            path,
            format!(
                "topic {}: serialization `{}` is neither cdr nor ros1",
                t.name, t.encoding
            ),
        ));
    }
    Ok(Some(t))
}

/// One item of a bag stream, in file order.
#[derive(Debug, Clone, PartialEq)]
pub enum BagItem {
    /// A scan of valid beams (`frame` and `t_s` not yet set: they follow from the stamp order).
    Scan {
        /// Header stamp (record time when the stamp is zero), nanoseconds since the epoch.
        stamp_ns: i64,
        /// The valid beams.
        scan: Scan,
        /// Each valid beam's time after the stamp, seconds (empty unless
        /// [`BagOptions::deskew`] and `time_increment` ≠ 0).
        beam_dt_s: Vec<f64>,
    },
    /// An odometry sample.
    Odometry {
        /// Header stamp (record time when the stamp is zero), nanoseconds since the epoch.
        stamp_ns: i64,
        /// Planar pose in the odometry frame.
        pose: Pose2,
    },
}

/// Tallies of a bag stream.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BagStats {
    /// The LaserScan topic read.
    pub scan_topic: String,
    /// The Odometry topic read, if any.
    pub odom_topic: Option<String>,
    /// LaserScan messages read.
    pub scan_messages: u64,
    /// Beams read, valid or not.
    pub beams_read: usize,
    /// Beams dropped as no return or out of range.
    pub beams_dropped: usize,
    /// Beams per LaserScan message, valid or not: [fewest, most] (0, 0 before any message).
    pub raw_beams_per_scan: [usize; 2],
    /// Scans dropped for a non-finite or zero angle step.
    pub bad_geometry: usize,
    /// Scans with no valid beam.
    pub empty: usize,
    /// Messages whose header stamp is zero.
    pub no_stamp: usize,
    /// Scans with per-beam times (deskewing asked for and `time_increment` ≠ 0).
    pub timed_scans: usize,
    /// Files whose reading stopped early, with why and how much was read.
    pub stopped: Vec<String>,
}

/// Streams a bag's LaserScan (and, unless turned off, Odometry) messages in file order to `sink`
/// as they are read: nothing is kept here, so memory is one chunk or record of the file.
pub fn stream_bag(
    path: &Path,
    opts: &BagOptions,
    params: &ScanParams,
    sink: &mut dyn FnMut(BagItem) -> Result<()>,
) -> Result<BagStats> {
    params.check()?;
    let files = bag_files(path)?;
    let mut sources = Vec::new();
    for f in &files {
        sources.push(open_file(f)?);
    }
    let topics = union_topics(&sources);
    let scan_topic = choose(
        path,
        &topics,
        opts.scan_topic.as_deref(),
        Known::LaserScan,
        "--scan-topic",
    )?
    .expect("LaserScan choice errs when there is none")
    .clone();
    let odom_topic = match opts.odometry {
        true => choose(
            path,
            &topics,
            opts.odom_topic.as_deref(),
            Known::Odometry,
            "--odom-topic",
        )?
        .cloned(),
        false => None,
    };
    let scan_wire = scan_topic.wire().expect("checked by choose");
    let odom_wire = odom_topic
        .as_ref()
        .and_then(|t| t.wire())
        .unwrap_or(Wire::Cdr);
    let mut wanted = vec![scan_topic.name.as_str()];
    if let Some(t) = &odom_topic {
        wanted.push(t.name.as_str());
    }
    let mut st = BagStats {
        scan_topic: scan_topic.name.clone(),
        odom_topic: odom_topic.as_ref().map(|t| t.name.clone()),
        ..Default::default()
    };
    let mut msg = LaserScan::default();
    let mut odom_messages = 0u64;
    for (file, src) in files.iter().zip(sources.iter_mut()) {
        let before = st.scan_messages;
        let end = src.pass(&wanted, &mut |k, log_ns, data| {
            if k == 0 {
                st.scan_messages += 1;
                msg.decode_into(data, scan_wire).map_err(|e| {
                    Error::bad_input(
                        file,
                        format!(
                            "topic {}, message {}: not a LaserScan: {e}",
                            wanted[0], st.scan_messages
                        ),
                    )
                })?;
                if let Some(item) = take_scan(&msg, log_ns, params, opts.deskew, &mut st) {
                    sink(item)?;
                }
            } else {
                odom_messages += 1;
                let o = OdometryPose::decode(data, odom_wire).map_err(|e| {
                    Error::bad_input(
                        file,
                        format!(
                            "topic {}, message {odom_messages}: not an Odometry: {e}",
                            wanted[1]
                        ),
                    )
                })?;
                sink(BagItem::Odometry {
                    stamp_ns: if o.stamp_ns == 0 { log_ns } else { o.stamp_ns },
                    pose: Pose2::new(o.x, o.y, o.yaw),
                })?;
            }
            Ok(())
        })?;
        if let Some(why) = end.stopped {
            if st.scan_messages == 0 {
                return Err(Error::bad_input(
                    file,
                    format!("{why}; no {} message could be read", wanted[0]),
                ));
            }
            st.stopped.push(format!(
                "{}: {why}; read {} message(s) of {} before that ({} scans)",
                file.display(),
                end.messages,
                wanted.join(", "),
                st.scan_messages - before
            ));
        }
    }
    Ok(st)
}

/// Reads a bag's scans (and odometry) as a [`ScanLog`]; see the module docs.
pub fn read_bag(path: &Path, opts: &BagOptions, params: &ScanParams) -> Result<ScanLog> {
    let mut scans = Vec::new();
    let mut odometry = Vec::new();
    let stats = stream_bag(path, opts, params, &mut |item| {
        match item {
            BagItem::Scan {
                stamp_ns,
                scan,
                beam_dt_s,
            } => scans.push((stamp_ns, scan, beam_dt_s)),
            BagItem::Odometry { stamp_ns, pose } => odometry.push((stamp_ns, pose)),
        }
        Ok(())
    })?;
    let note = deskew_note(opts, &stats, odometry.is_empty());
    odometry.sort_by_key(|o| o.0);
    let scans = scans
        .into_iter()
        .map(|(t, mut s, dt)| {
            deskew(&mut s, t, &dt, &odometry);
            (t, s)
        })
        .collect();
    let (mut log, _) = finish(path, stats, scans, odometry)?;
    log.warnings.extend(note);
    apply_convention(&mut log, params);
    Ok(log)
}

/// Applies the sensor convention (`lidar2d.scan.clockwise`, `upside_down`, `angle_offset_rad`)
/// and a known tilt or range scale (`mount_pitch_rad`, `mount_roll_rad`, `range_scale`) to the scans and odometry of a bag, as [`crate::scan::read_scan_file`] does to files.
pub(super) fn apply_convention(log: &mut ScanLog, params: &ScanParams) {
    let conv = params.convention();
    let tilted = !crate::mount_tilt::is_level(params);
    if conv.is_identity() && !tilted {
        return;
    }
    for s in &mut log.scans {
        for a in &mut s.angles_rad {
            *a = conv.beam_angle(*a);
        }
        s.sweep_start_rad = s.sweep_start_rad.map(|a| conv.beam_angle(a));
        if tilted {
            crate::scan::level_scan(s, params);
        }
    }
    if let Some(o) = log.odometry.take() {
        log.odometry = Some(convert_odometry(params, o));
    }
}

/// Why deskewing, when asked for, cannot be done (`None`: it can, or it was not asked for): no
/// odometry, or no beam times.
pub(super) fn deskew_note(
    opts: &BagOptions,
    stats: &BagStats,
    no_odometry: bool,
) -> Option<String> {
    if !opts.deskew {
        None
    } else if no_odometry {
        Some(
            "--deskew needs odometry, and this run has none: the scans are left as recorded".into(),
        )
    } else if stats.timed_scans == 0 {
        Some("--deskew: every scan has time_increment 0: the scans are left as recorded".into())
    } else {
        None
    }
}

/// Turns one decoded LaserScan into a scan of valid beams (with their times after the stamp
/// when `timed`).
fn take_scan(
    m: &LaserScan,
    log_ns: i64,
    params: &ScanParams,
    timed: bool,
    c: &mut BagStats,
) -> Option<BagItem> {
    let n = m.ranges.len();
    c.beams_read += n;
    c.raw_beams_per_scan = if c.scan_messages <= 1 && c.raw_beams_per_scan == [0, 0] {
        [n, n]
    } else {
        [
            c.raw_beams_per_scan[0].min(n),
            c.raw_beams_per_scan[1].max(n),
        ]
    };
    let (a0, da) = (m.angle_min as f64, m.angle_increment as f64);
    if !(a0.is_finite() && da.is_finite()) || (da == 0.0 && n > 1) {
        c.bad_geometry += 1;
        c.beams_dropped += n;
        return None;
    }
    let lo = params.min_range_m.max(m.range_min as f64);
    let hi = params.max_range_m.min(m.range_max as f64);
    let mut scan = Scan {
        frame: 0,
        t_s: 0.0,
        angles_rad: Vec::with_capacity(n),
        ranges_m: Vec::with_capacity(n),
        sweep_start_rad: Some(a0),
    };
    let dt = m.time_increment as f64;
    let timed = timed && dt != 0.0 && dt.is_finite();
    c.timed_scans += usize::from(timed);
    let mut beam_dt_s = Vec::new();
    for (i, &r) in m.ranges.iter().enumerate() {
        let r = r as f64;
        if r.is_finite() && r >= lo && r <= hi {
            scan.angles_rad.push(a0 + i as f64 * da);
            scan.ranges_m.push(r);
            if timed {
                beam_dt_s.push(i as f64 * dt);
            }
        }
    }
    c.beams_dropped += n - scan.ranges_m.len();
    if scan.ranges_m.is_empty() {
        c.empty += 1;
    }
    scan.angles_rad.shrink_to_fit();
    scan.ranges_m.shrink_to_fit();
    let stamp_ns = if m.stamp_ns == 0 {
        c.no_stamp += 1;
        log_ns
    } else {
        m.stamp_ns
    };
    Some(BagItem::Scan {
        stamp_ns,
        scan,
        beam_dt_s,
    })
}

/// Orders the scans by stamp, numbers them, matches odometry, and says what was odd. Also
/// returns, for each scan of the log, its place in the order `scans` came in (the order a pass
/// over the bag delivers them).
pub(super) fn finish(
    path: &Path,
    c: BagStats,
    scans: Vec<(i64, Scan)>,
    mut odometry: Vec<(i64, Pose2)>,
) -> Result<(ScanLog, Vec<usize>)> {
    let mut scans: Vec<(usize, i64, Scan)> = scans
        .into_iter()
        .enumerate()
        .map(|(j, (t, s))| (j, t, s))
        .collect();
    let topic = c.scan_topic.as_str();
    let mut warnings = c.stopped.clone();
    if scans.is_empty() {
        return Err(Error::bad_input(
            path,
            match c.scan_messages {
                0 => format!("topic {topic} has no message"),
                n => format!("topic {topic}: none of its {n} messages has a usable angle step"),
            },
        ));
    }
    if let (Some(t), true) = (&c.odom_topic, odometry.is_empty()) {
        warnings.push(format!(
            "odometry topic {t} has no message: registering without odometry"
        ));
    }
    // Arrivals against stamp order, and by how much.
    let (mut late, mut worst, mut latest) = (0usize, 0i64, i64::MIN);
    for &(_, t, _) in &scans {
        if t < latest {
            late += 1;
            worst = worst.max(latest - t);
        }
        latest = latest.max(t);
    }
    if late > 0 {
        warnings.push(format!(
            "{late} {topic} message(s) were recorded after a later-stamped one (by up to {:.1} ms); scans are ordered by header stamp",
            worst as f64 / 1e6
        ));
        scans.sort_by_key(|p| p.1);
    }
    if c.no_stamp > 0 {
        warnings.push(format!(
            "{} scan(s) have a zero header stamp; their record time is used",
            c.no_stamp
        ));
    }
    if c.bad_geometry > 0 {
        warnings.push(format!(
            "{} scan(s) with a non-finite or zero angle_increment dropped",
            c.bad_geometry
        ));
    }
    if c.empty > 0 {
        warnings.push(format!("{} scan(s) have no valid return", c.empty));
    }
    let t0 = scans[0].1;
    let stamps: Vec<i64> = scans.iter().map(|p| p.1).collect();
    let arrival: Vec<usize> = scans.iter().map(|p| p.0).collect();
    let log_scans: Vec<Scan> = scans
        .into_iter()
        .enumerate()
        .map(|(k, (_, t, s))| Scan {
            frame: k,
            t_s: stamp_diff(t, t0) / 1e9,
            ..s
        })
        .collect();
    if c.empty == log_scans.len() {
        return Err(Error::bad_input(
            path,
            format!(
                "topic {topic}: no valid return in any scan ({} beams read)",
                c.beams_read
            ),
        ));
    }
    if log_scans.len() == 1 {
        warnings.push("a single scan: registration has nothing to align".to_string());
    }
    let odometry = if odometry.is_empty() {
        None
    } else {
        odometry.sort_by_key(|o| o.0);
        let (poses, outside) = poses_at(&odometry, &stamps);
        if outside > 0 {
            warnings.push(format!(
                "{outside} scan(s) lie outside the odometry's time span; they take the nearest odometry pose"
            ));
        }
        Some(poses)
    };
    let log = ScanLog {
        scans: log_scans,
        odometry,
        beams_read: c.beams_read,
        beams_dropped: c.beams_dropped,
        raw_beams_per_scan: c.raw_beams_per_scan,
        warnings,
    };
    Ok((log, arrival))
}

/// The odometry pose at each stamp (nanoseconds), linear in time between the two samples around
/// it (yaw the short way round); stamps outside the samples take the nearest one and are counted.
/// `samples` are sorted by time.
pub fn poses_at(samples: &[(i64, Pose2)], stamps: &[i64]) -> (Vec<Pose2>, usize) {
    let mut outside = 0;
    let poses = stamps
        .iter()
        .map(|&t| {
            let k = samples.partition_point(|s| s.0 <= t);
            if k == 0 || k == samples.len() {
                let edge = if k == 0 { 0 } else { samples.len() - 1 };
                if samples[edge].0 != t {
                    outside += 1;
                }
                return samples[edge].1;
            }
            let ((t0, p0), (t1, p1)) = (samples[k - 1], samples[k]);
            let w = stamp_diff(t, t0) / stamp_diff(t1, t0);
            Pose2::new(
                p0.x + w * (p1.x - p0.x),
                p0.y + w * (p1.y - p0.y),
                wrap_angle(p0.yaw + w * wrap_angle(p1.yaw - p0.yaw)),
            )
        })
        .collect();
    (poses, outside)
}

/// `b - a` of two nanosecond stamps as f64: exact while the difference fits in i64, in f64
/// when corrupt stamps at both ends of i64 would overflow it.
pub(super) fn stamp_diff(b: i64, a: i64) -> f64 {
    b.checked_sub(a).map_or(b as f64 - a as f64, |d| d as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn odometry_interpolates_by_stamp_not_index() {
        let s = [
            (100, Pose2::new(0.0, 0.0, 3.0)),
            (200, Pose2::new(1.0, 2.0, -3.0)),
            (400, Pose2::new(3.0, 2.0, -3.0)),
        ];
        let (p, outside) = poses_at(&s, &[100, 150, 300, 400, 50, 500]);
        assert_eq!(outside, 2);
        assert_eq!(p[0], s[0].1);
        assert!((p[1].x - 0.5).abs() < 1e-12 && (p[1].y - 1.0).abs() < 1e-12);
        // 3.0 → −3.0 the short way passes through π.
        let mid = wrap_angle(3.0 + 0.5 * wrap_angle(-6.0));
        assert!((p[1].yaw - mid).abs() < 1e-12 && p[1].yaw.abs() > 3.0);
        assert!((p[2].x - 2.0).abs() < 1e-12);
        assert_eq!(p[3], s[2].1);
        assert_eq!(p[4], s[0].1);
        assert_eq!(p[5], s[2].1);
    }

    #[test]
    fn beams_outside_the_message_window_are_dropped() {
        let m = LaserScan {
            stamp_ns: 5,
            angle_min: -1.0,
            angle_increment: 0.5,
            range_min: 0.5,
            range_max: 10.0,
            ranges: vec![0.2, 1.0, f32::INFINITY, f32::NAN, 12.0, 9.0],
            ..Default::default()
        };
        let mut c = BagStats::default();
        let Some(BagItem::Scan { scan: s, .. }) =
            take_scan(&m, 0, &ScanParams::default(), false, &mut c)
        else {
            panic!("a scan with valid beams");
        };
        assert_eq!(s.ranges_m, vec![1.0, 9.0]);
        assert_eq!(s.angles_rad, vec![-0.5, 1.5]);
        assert_eq!((c.beams_read, c.beams_dropped), (6, 4));
    }
}

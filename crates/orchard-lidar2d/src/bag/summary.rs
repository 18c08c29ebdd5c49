//! What a bag holds, for `orchard info`: storage, time span, and every topic with its type,
//! message count and rate; LaserScan topics also with the beam count, angle range and step of
//! their first message. One streaming pass over all messages.

use super::decode::LaserScan;
use super::source::Topic;
use super::types::LASER_SCAN;
use super::{bag_files, open_file, union_topics};
use orchard_core::{Error, Result};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// The first LaserScan message of a topic.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LaserSummary {
    /// Beams per scan.
    pub beams: usize,
    /// First beam's angle, radians.
    pub angle_min_rad: f64,
    /// Last beam's angle, radians.
    pub angle_max_rad: f64,
    /// Angle step, radians.
    pub angle_increment_rad: f64,
    /// Valid range window, metres.
    pub range_min_m: f64,
    /// Valid range window, metres.
    pub range_max_m: f64,
    /// Time between beams, seconds.
    pub time_increment_s: f64,
    /// Sensor frame id.
    pub frame_id: String,
}

/// One topic of a bag.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TopicSummary {
    /// Topic name.
    pub name: String,
    /// Message type (ROS 2 spelling).
    #[serde(rename = "type")]
    pub msg_type: String,
    /// Serialization.
    pub encoding: String,
    /// Messages read.
    pub count: u64,
    /// Messages per second over the topic's own span (record times); `None` below two messages.
    pub rate_hz: Option<f64>,
    /// For LaserScan topics, the first message's geometry.
    pub laser: Option<LaserSummary>,
}

/// What a bag holds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BagSummary {
    /// The bag as given.
    pub path: PathBuf,
    /// Storage of its (first) file: mcap, sqlite3 or ros1.
    pub storage: String,
    /// Its storage files.
    pub files: Vec<PathBuf>,
    /// Messages read.
    pub messages: u64,
    /// First record time, seconds since the epoch.
    pub start_s: Option<f64>,
    /// Last minus first record time, seconds.
    pub duration_s: f64,
    /// Every topic.
    pub topics: Vec<TopicSummary>,
    /// Why reading stopped before a file's end, if it did (truncated or corrupt).
    pub stopped: Vec<String>,
}

/// Per-topic tallies of the pass.
#[derive(Default, Clone)]
struct Tally {
    count: u64,
    first: Option<i64>,
    last: i64,
    laser: Option<LaserSummary>,
    laser_error: Option<String>,
}

/// An `f32` as the `f64` of its shortest decimal form (0.05f32 is 0.05, not 0.0500000007…).
fn short(x: f32) -> f64 {
    x.to_string().parse().unwrap_or(x as f64)
}

/// Describes a bag (folder or file) by reading it once.
pub fn describe(path: &Path) -> Result<BagSummary> {
    let files = bag_files(path)?;
    let mut sources = Vec::new();
    for f in &files {
        sources.push(open_file(f)?);
    }
    let topics: Vec<Topic> = union_topics(&sources);
    let names: Vec<&str> = topics.iter().map(|t| t.name.as_str()).collect();
    let mut tally = vec![Tally::default(); topics.len()];
    let mut stopped = Vec::new();
    let mut messages = 0;
    for (file, src) in files.iter().zip(sources.iter_mut()) {
        let end = src.pass(&names, &mut |k, t, data| {
            let s = &mut tally[k];
            s.count += 1;
            s.first = Some(s.first.map_or(t, |f| f.min(t)));
            s.last = s.last.max(t);
            let tp = &topics[k];
            if tp.msg_type == LASER_SCAN && s.laser.is_none() && s.laser_error.is_none() {
                match tp.wire().map(|w| LaserScan::decode(data, w)) {
                    Some(Ok(m)) => {
                        s.laser = Some(LaserSummary {
                            beams: m.ranges.len(),
                            angle_min_rad: short(m.angle_min),
                            angle_max_rad: short(m.angle_max),
                            angle_increment_rad: short(m.angle_increment),
                            range_min_m: short(m.range_min),
                            range_max_m: short(m.range_max),
                            time_increment_s: short(m.time_increment),
                            frame_id: m.frame_id,
                        })
                    }
                    Some(Err(e)) => s.laser_error = Some(e),
                    None => s.laser_error = Some(format!("serialization `{}`", tp.encoding)),
                }
            }
            Ok(())
        })?;
        messages += end.messages;
        if let Some(why) = end.stopped {
            stopped.push(format!(
                "{}: {why}; {} message(s) read before that",
                file.display(),
                end.messages
            ));
        }
    }
    if let Some((k, e)) = tally
        .iter()
        .enumerate()
        .find_map(|(k, t)| t.laser_error.as_ref().map(|e| (k, e)))
    {
        return Err(Error::bad_input(
            path,
            format!("topic {}: first message is not a LaserScan: {e}", names[k]),
        ));
    }
    let start = tally.iter().filter_map(|t| t.first).min();
    let end = tally
        .iter()
        .filter(|t| t.first.is_some())
        .map(|t| t.last)
        .max();
    let topics = topics
        .iter()
        .zip(tally)
        .map(|(t, s)| TopicSummary {
            name: t.name.clone(),
            msg_type: t.msg_type.clone(),
            encoding: t.encoding.clone(),
            count: s.count,
            rate_hz: match s.first {
                // checked: corrupt stamps at both ends of i64 overflow the span
                Some(f) if s.count > 1 && s.last > f => s
                    .last
                    .checked_sub(f)
                    .map(|span| (s.count - 1) as f64 / (span as f64 / 1e9)),
                _ => None,
            },
            laser: s.laser,
        })
        .collect();
    Ok(BagSummary {
        path: path.to_path_buf(),
        storage: sources[0].storage().to_string(),
        files,
        messages,
        start_s: start.map(|s| s as f64 / 1e9),
        duration_s: match (start, end) {
            (Some(a), Some(b)) => super::read::stamp_diff(b, a) / 1e9,
            _ => 0.0,
        },
        topics,
        stopped,
    })
}

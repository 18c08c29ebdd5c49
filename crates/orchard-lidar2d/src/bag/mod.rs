//! ROS bags as scan input: a rosbag2 folder (with `metadata.yaml`), its `.mcap` or `.db3` file
//! alone, or a ROS 1 `.bag`. The reader takes `sensor_msgs/LaserScan` messages as scans and
//! `nav_msgs/Odometry` messages, matched to the scans by header stamp, as the odometry prior.
//!
//! ```text
//! bag file(s) → storage (mcap.rs | db3.rs | ros1.rs): topics, messages one at a time
//!   → topic choice and type check (types.rs)
//!   → CDR / ROS 1 decoding of LaserScan and Odometry (decode.rs)
//!   → valid beams, scans in stamp order, odometry interpolated at scan stamps (read.rs)
//!   → (with --deskew) each beam moved to the sensor pose at the stamp (deskew.rs)
//!   → a ScanLog, as the CSV readers give
//! ```
//!
//! `summary.rs` describes a bag for `orchard info`. Messages are streamed: memory holds one chunk
//! or record of the file at a time, plus what is kept of the scans: all their valid beams for
//! [`read_bag`], only an index (stamp order, times, odometry) for [`BagScans`], which re-reads
//! the bag for each pass of the registration.
//! `sensor_msgs/PointCloud2` is not read.

mod db3;
pub mod decode;
pub mod deskew;
mod mcap;
mod mcap_fields;
mod read;
mod replay;
mod ros1;
pub mod source;
mod summary;
pub mod types;

pub use read::{read_bag, stream_bag, BagItem, BagOptions, BagStats};
pub use replay::BagScans;
pub use summary::{describe, BagSummary, LaserSummary, TopicSummary};

use orchard_core::{Error, Result};
use source::{MessageSource, Storage, Topic};
use std::io::Read;
use std::path::{Path, PathBuf};

/// The storage a file's first bytes announce, if it is a bag file.
fn sniff(path: &Path) -> Option<Storage> {
    let mut head = [0u8; 16];
    let mut f = std::fs::File::open(path).ok()?;
    let n = f.read(&mut head).ok()?;
    let head = &head[..n];
    if head.starts_with(mcap::MAGIC) {
        Some(Storage::Mcap)
    } else if head.starts_with(ros1::MAGIC) {
        Some(Storage::Ros1)
    } else if head.starts_with(db3::MAGIC) {
        Some(Storage::Sqlite3)
    } else {
        None
    }
}

fn extension(path: &Path) -> String {
    path.extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase()
}

/// Whether `path` is to be read as a bag: a folder, a file with a bag extension (`.mcap`, `.db3`,
/// `.bag`), or a file opening with MCAP, ROS 1 bag or sqlite3 magic bytes.
pub fn is_bag(path: &Path) -> bool {
    path.is_dir()
        || matches!(extension(path).as_str(), "mcap" | "db3" | "bag")
        || sniff(path).is_some()
}

/// The storage files of a bag: the file itself, or a rosbag2 folder's files in the order its
/// `metadata.yaml` lists them (or, without one, its `.mcap`/`.db3` files by name).
pub fn bag_files(path: &Path) -> Result<Vec<PathBuf>> {
    if !path.is_dir() {
        return Ok(vec![path.to_path_buf()]);
    }
    let meta = path.join("metadata.yaml");
    let mut files = Vec::new();
    if let Ok(text) = std::fs::read_to_string(&meta) {
        // The `relative_file_paths:` list of rosbag2's metadata (a block of `- name` lines).
        let mut inside = false;
        for line in text.lines() {
            let t = line.trim();
            if t.starts_with("relative_file_paths:") {
                inside = true;
                continue;
            }
            if inside {
                match t.strip_prefix("- ") {
                    Some(name) => files.push(path.join(name.trim().trim_matches(['"', '\'']))),
                    None => inside = false,
                }
            }
        }
        if let Some(f) = files.iter().find(|f| !f.is_file()) {
            return Err(Error::bad_input(
                &meta,
                format!("lists {}, which is not there", f.display()),
            ));
        }
    }
    if files.is_empty() {
        let dir = std::fs::read_dir(path).map_err(|e| Error::io(path, e))?;
        files = dir
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| matches!(extension(p).as_str(), "mcap" | "db3"))
            .collect();
        files.sort();
    }
    if files.is_empty() {
        return Err(Error::bad_input(
            path,
            "a folder with no bag in it (no metadata.yaml listing files, no .mcap or .db3 file)",
        ));
    }
    Ok(files)
}

/// Opens one bag file by the storage its magic bytes announce.
fn open_file(path: &Path) -> Result<Box<dyn MessageSource>> {
    if !path.exists() {
        return Err(Error::io(
            path,
            std::io::Error::from(std::io::ErrorKind::NotFound),
        ));
    }
    match sniff(path) {
        Some(Storage::Mcap) => Ok(Box::new(mcap::McapSource::open(path)?)),
        Some(Storage::Ros1) => Ok(Box::new(ros1::Ros1Source::open(path)?)),
        Some(Storage::Sqlite3) => Ok(Box::new(db3::Db3Source::open(path)?)),
        None => Err(Error::bad_input(
            path,
            "not a bag: neither MCAP, nor a ROS 1 bag (format 2.0), nor an sqlite3 database",
        )),
    }
}

/// The topics of several files, each name once (first file's record kept).
fn union_topics(sources: &[Box<dyn MessageSource>]) -> Vec<Topic> {
    let mut out: Vec<Topic> = Vec::new();
    for s in sources {
        for t in s.topics() {
            if !out.iter().any(|o| o.name == t.name) {
                out.push(t.clone());
            }
        }
    }
    out
}

//! The scan input of `orchard lidar2d register|run`: a scan file (CSV, BreezySLAM log) or a ROS
//! bag, with the bag's topic choice and `--odometry none`.

use orchard::lidar2d::{bag, input, scan};
use std::path::Path;

/// Whether `--odometry` says `none` (no odometry at all, neither a file's nor the bag's).
pub fn odometry_none(odometry: Option<&Path>) -> bool {
    odometry == Some(Path::new("none"))
}

/// Reads the scans: a bag (by folder, extension or magic bytes) through the bag reader with the
/// topics chosen (indexed, its beams streamed by each pass), anything else through the scan-file
/// readers (held in memory).
pub fn read(
    path: &Path,
    format: scan::ScanFormat,
    scan_topic: Option<&str>,
    odom_topic: Option<&str>,
    odometry: bool,
    deskew: bool,
    params: &scan::ScanParams,
) -> anyhow::Result<input::ScanInput> {
    if format == scan::ScanFormat::Auto && bag::is_bag(path) {
        let opts = bag::BagOptions {
            scan_topic: scan_topic.map(str::to_string),
            odom_topic: odom_topic.map(str::to_string),
            odometry,
            deskew,
        };
        // Streamed: the bag is indexed now and its beams read pass by pass.
        return Ok(input::ScanInput::open_bag(path, &opts, params)?);
    }
    let deskew_flag = deskew.then_some("");
    if let Some(flag) = [
        ("--scan-topic", scan_topic),
        ("--odom-topic", odom_topic),
        ("--deskew", deskew_flag),
    ]
    .iter()
    .find_map(|(f, v)| v.map(|_| *f))
    {
        anyhow::bail!(
            "{flag} applies to ROS bags; {} is read as a scan file",
            path.display()
        );
    }
    Ok(input::ScanInput::from_log(scan::read_scan_file(
        path, format, params,
    )?))
}

//! Any scan source by path: a ROS bag (folder, `.mcap`, `.db3`, `.bag`, or by its magic bytes)
//! or a scan file (CSV, BreezySLAM log).

use crate::bag::{is_bag, read_bag, BagOptions};
use crate::scan::{read_scan_file, ScanFormat, ScanLog, ScanParams};
use orchard_core::Result;
use std::path::Path;

/// Reads the scans at `path`. With [`ScanFormat::Auto`] a ROS bag is read with the default
/// [`BagOptions`] (its one LaserScan topic, its odometry when present); anything else, or an
/// explicit format, goes to [`read_scan_file`]. Both check `params` before reading.
pub fn read_scans(path: &Path, format: ScanFormat, params: &ScanParams) -> Result<ScanLog> {
    if format == ScanFormat::Auto && is_bag(path) {
        return read_bag(path, &BagOptions::default(), params);
    }
    read_scan_file(path, format, params)
}

//! Any scan source by path: a ROS bag (folder, `.mcap`, `.db3`, `.bag`, or by its magic bytes)
//! or a scan file (CSV, BreezySLAM log); and [`ScanSource`], the scans as registration reads
//! them: in order, once per pass, so a bag need never be held in memory.

use crate::bag::{is_bag, read_bag, BagOptions, BagScans};
use crate::scan::{read_scan_file, Scan, ScanFormat, ScanLog, ScanParams};
use crate::Pose2;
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

/// Scans that can be read in order, as often as a pass needs them: a [`ScanLog`] in memory, or
/// a bag re-read from its file(s) each pass ([`BagScans`]).
pub trait ScanSource {
    /// Number of scans.
    fn scan_count(&self) -> usize;
    /// Odometry, one pose per scan, when the source carries it.
    fn odometry(&self) -> Option<&[Pose2]>;
    /// Calls `visit(k, scan)` for every scan, `k` = 0, 1, 2, … (the order of the scan
    /// count); stops at the first error.
    fn each_scan(&self, visit: &mut dyn FnMut(usize, &Scan) -> Result<()>) -> Result<()>;
}

impl ScanSource for ScanLog {
    fn scan_count(&self) -> usize {
        self.scans.len()
    }

    fn odometry(&self) -> Option<&[Pose2]> {
        self.odometry.as_deref()
    }

    fn each_scan(&self, visit: &mut dyn FnMut(usize, &Scan) -> Result<()>) -> Result<()> {
        for (k, s) in self.scans.iter().enumerate() {
            visit(k, s)?;
        }
        Ok(())
    }
}

/// The scans of `register` and `run`: a scan file's log, or a bag's timeline (its
/// [`ScanLog`] holds every scan's frame and time but no beams) with the bag to re-read.
#[derive(Debug, Clone)]
pub struct ScanInput {
    /// The log: every scan of a scan file; for a bag, one beamless scan (frame, `t_s`) per
    /// scan, with the bag's odometry, tallies and warnings.
    pub log: ScanLog,
    /// The bag whose beams each pass reads, when the input is a bag.
    pub bag: Option<BagScans>,
}

impl ScanInput {
    /// A scan file's log, held in memory.
    pub fn from_log(log: ScanLog) -> Self {
        ScanInput { log, bag: None }
    }

    /// A bag, streamed: one indexing pass now (stamps, odometry, tallies), the beams later,
    /// pass by pass.
    pub fn open_bag(path: &Path, opts: &BagOptions, params: &ScanParams) -> Result<Self> {
        let (bag, log) = BagScans::index(path, opts, params)?;
        Ok(ScanInput {
            log,
            bag: Some(bag),
        })
    }
}

impl ScanSource for ScanInput {
    fn scan_count(&self) -> usize {
        self.log.scans.len()
    }

    fn odometry(&self) -> Option<&[Pose2]> {
        self.log.odometry.as_deref()
    }

    fn each_scan(&self, visit: &mut dyn FnMut(usize, &Scan) -> Result<()>) -> Result<()> {
        match &self.bag {
            Some(b) => b.each_scan(visit),
            None => self.log.each_scan(visit),
        }
    }
}

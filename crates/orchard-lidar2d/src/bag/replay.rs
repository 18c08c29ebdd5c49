//! A bag read in passes, never held: one indexing pass gives each scan's stamp, place and time,
//! the odometry at the scans' stamps and the tallies; every later pass streams the beams again
//! and hands the scans over in stamp order. A scan recorded ahead of its turn (out of order by a
//! few milliseconds) waits in a small buffer until the scans stamped before it have come.

use super::deskew::deskew;
use super::read::{apply_convention, deskew_note, finish, stream_bag, BagItem, BagOptions};
use crate::scan::{Scan, ScanLog, ScanParams};
use crate::Pose2;
use orchard_core::{Error, Result};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A bag's LaserScan topic, indexed, to be streamed pass by pass.
#[derive(Debug, Clone)]
pub struct BagScans {
    path: PathBuf,
    /// The options of the beam passes (odometry off: the index holds it).
    opts: BagOptions,
    params: ScanParams,
    /// For each scan in the order a pass delivers them, its place in stamp order.
    rank: Vec<u32>,
    /// Each scan's time (stamp order), seconds after the first.
    t_s: Vec<f64>,
    /// The odometry samples, sorted by time (nanoseconds), when deskewing.
    deskew_odometry: Vec<(i64, Pose2)>,
}

impl BagScans {
    /// Indexes the bag at `path`: returns the stream and the bag's timeline, a [`ScanLog`] with
    /// one beamless scan (frame, `t_s`) per scan, the odometry at the scans' stamps and every
    /// tally and warning [`super::read_bag`] gives.
    pub fn index(path: &Path, opts: &BagOptions, params: &ScanParams) -> Result<(Self, ScanLog)> {
        let mut scans = Vec::new();
        let mut odometry = Vec::new();
        let stats = stream_bag(path, opts, params, &mut |item| {
            match item {
                BagItem::Scan { stamp_ns, scan, .. } => scans.push((
                    stamp_ns,
                    Scan {
                        angles_rad: Vec::new(),
                        ranges_m: Vec::new(),
                        ..scan
                    },
                )),
                BagItem::Odometry { stamp_ns, pose } => odometry.push((stamp_ns, pose)),
            }
            Ok(())
        })?;
        let note = deskew_note(opts, &stats, odometry.is_empty());
        let mut deskew_odometry = match opts.deskew {
            true => odometry.clone(),
            false => Vec::new(),
        };
        deskew_odometry.sort_by_key(|o| o.0);
        let (mut log, arrival) = finish(path, stats, scans, odometry)?;
        log.warnings.extend(note);
        apply_convention(&mut log, params);
        let too_many = || Error::bad_input(path, "more than 4 294 967 295 scans");
        let mut rank = vec![0u32; arrival.len()];
        for (k, &j) in arrival.iter().enumerate() {
            rank[j] = u32::try_from(k).map_err(|_| too_many())?;
        }
        let bag = BagScans {
            path: path.to_path_buf(),
            opts: BagOptions {
                odometry: false,
                ..opts.clone()
            },
            params: *params,
            rank,
            t_s: log.scans.iter().map(|s| s.t_s).collect(),
            deskew_odometry,
        };
        Ok((bag, log))
    }

    /// Number of scans.
    pub fn len(&self) -> usize {
        self.rank.len()
    }

    /// True when the bag has no scan (an indexed bag always has one).
    pub fn is_empty(&self) -> bool {
        self.rank.is_empty()
    }

    /// Streams the bag once more and calls `visit(k, scan)` on every scan in stamp order, each
    /// as [`super::read_bag`] gives it (valid beams, sensor convention applied, `frame` = `k`).
    pub fn each_scan(&self, visit: &mut dyn FnMut(usize, &Scan) -> Result<()>) -> Result<()> {
        let conv = self.params.convention();
        let mut waiting: BTreeMap<usize, Scan> = BTreeMap::new();
        let (mut arrived, mut next) = (0usize, 0usize);
        let changed = || {
            Error::bad_input(
                &self.path,
                "the bag changed while it was read (its scans differ from one pass to the next)",
            )
        };
        stream_bag(&self.path, &self.opts, &self.params, &mut |item| {
            let BagItem::Scan {
                stamp_ns,
                mut scan,
                beam_dt_s,
            } = item
            else {
                return Ok(());
            };
            deskew(&mut scan, stamp_ns, &beam_dt_s, &self.deskew_odometry);
            let k = *self.rank.get(arrived).ok_or_else(changed)? as usize;
            arrived += 1;
            let mut scan = Scan {
                frame: k,
                t_s: self.t_s[k],
                ..scan
            };
            if !conv.is_identity() {
                for a in &mut scan.angles_rad {
                    *a = conv.beam_angle(*a);
                }
                scan.sweep_start_rad = scan.sweep_start_rad.map(|a| conv.beam_angle(a));
            }
            if k != next {
                waiting.insert(k, scan);
                return Ok(());
            }
            visit(k, &scan)?;
            next += 1;
            while let Some(s) = waiting.remove(&next) {
                visit(next, &s)?;
                next += 1;
            }
            Ok(())
        })?;
        if next != self.len() || !waiting.is_empty() {
            return Err(changed());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fixture(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../tests/data/bags")
            .join(name)
    }

    /// Every pass hands over the scans of `read_bag`, in its order, bit for bit; the index is
    /// its log without the beams.
    #[test]
    fn passes_give_the_scans_of_read_bag() {
        let params = ScanParams::default();
        for name in ["paper.mcap", "paper-late.mcap", "paper.bag", "paper_db3"] {
            let path = fixture(name);
            let opts = BagOptions::default();
            let whole = super::super::read_bag(&path, &opts, &params).unwrap();
            let (bag, log) = BagScans::index(&path, &opts, &params).unwrap();
            assert_eq!(log.odometry, whole.odometry, "{name}");
            assert_eq!(log.warnings, whole.warnings, "{name}");
            assert_eq!(log.scans.len(), whole.scans.len(), "{name}");
            assert_eq!(bag.len(), whole.scans.len(), "{name}");
            for (a, b) in log.scans.iter().zip(&whole.scans) {
                assert_eq!((a.frame, a.t_s), (b.frame, b.t_s));
                assert!(a.ranges_m.is_empty() && a.angles_rad.is_empty());
            }
            let mut got = 0;
            bag.each_scan(&mut |k, s| {
                assert_eq!(k, got);
                assert_eq!(s, &whole.scans[k], "{name} scan {k}");
                got += 1;
                Ok(())
            })
            .unwrap();
            assert_eq!(got, whole.scans.len());
        }
        // Deskewed (the fixtures' time_increment is a 0.1 s sweep): the same in both readers,
        // and moved.
        let path = fixture("paper-late.mcap");
        let opts = BagOptions {
            deskew: true,
            ..BagOptions::default()
        };
        let whole = super::super::read_bag(&path, &opts, &params).unwrap();
        let plain = super::super::read_bag(&path, &BagOptions::default(), &params).unwrap();
        let (bag, _) = BagScans::index(&path, &opts, &params).unwrap();
        let mut moved = 0;
        bag.each_scan(&mut |k, s| {
            assert_eq!(s, &whole.scans[k], "deskewed scan {k}");
            moved += usize::from(s != &plain.scans[k]);
            Ok(())
        })
        .unwrap();
        assert!(moved > 200, "{moved} scans deskewed");
    }
}

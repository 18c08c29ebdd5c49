//! Streams a bag's LaserScan topic through the bag reader (decoding every message and keeping
//! its valid beams, as `--scans BAG` does, but holding none of them) and prints messages and
//! beams per second: the reading speed alone, without registration.
//! `cargo run --release --example read_bag -- BAG [repeats]`. Prints the fastest repeat.

use orchard::lidar2d::{bag, scan::ScanParams};
use std::time::Instant;

fn main() -> orchard::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(path) = args.first() else {
        eprintln!("usage: read_bag BAG [repeats]");
        std::process::exit(2);
    };
    let repeats: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(3);
    let opts = bag::BagOptions {
        odometry: false,
        ..Default::default()
    };
    let bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    let mut best = f64::INFINITY;
    let mut stats = bag::BagStats::default();
    let mut valid = 0usize;
    for _ in 0..repeats {
        let t0 = Instant::now();
        valid = 0;
        stats = bag::stream_bag(path.as_ref(), &opts, &ScanParams::default(), &mut |item| {
            if let bag::BagItem::Scan { scan, .. } = item {
                valid += scan.ranges_m.len();
            }
            Ok(())
        })?;
        best = best.min(t0.elapsed().as_secs_f64());
    }
    println!(
        "{path}: {} LaserScan messages, {} beams ({} valid), {:.1} MB, fastest of {repeats}: {:.3} s = {:.0} messages/s, {:.1} M beams/s, {:.0} MB/s",
        stats.scan_messages,
        stats.beams_read,
        valid,
        bytes as f64 / 1e6,
        best,
        stats.scan_messages as f64 / best,
        stats.beams_read as f64 / best / 1e6,
        bytes as f64 / best / 1e6
    );
    for w in &stats.stopped {
        println!("warning: {w}");
    }
    Ok(())
}

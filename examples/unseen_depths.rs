//! Diagnoses the unseen-crop model on an orchard with truth: per block, the empirical share of
//! truth apples with ≥ 25 % of their surface seen, binned by the depth of their front below the
//! canopy surface the model finds, next to the ray-depth survival S(d) of the block's canopy.
//!
//! `cargo run --release --example unseen_depths -- CLOUD BLOCKS TRUTH_APPLES.csv`

use orchard::blocks::BlockColumns;
use orchard::clip::{clip_cloud_with, ClipStages};
use orchard::colour::RedFilter;
use orchard::io::polygons::read_blocks;
use orchard::unseen::canopy::Hedge;
use orchard::unseen::detection::DetectionFunction;
use orchard::unseen::UnseenParams;
use std::collections::HashMap;
use std::path::Path;

/// A detected apple: centre and radius (metres), RANSAC inliers.
type Sphere = ([f64; 3], f64, f64);
/// A truth apple: centre, radius (metres) and visible fraction.
type TruthApple = ([f64; 3], f64, f64);

fn main() -> anyhow::Result<()> {
    let a: Vec<String> = std::env::args().collect();
    anyhow::ensure!(
        a.len() >= 4,
        "usage: unseen_depths CLOUD BLOCKS TRUTH_APPLES.csv [APPLES.csv]"
    );
    let detected = match a.get(4) {
        Some(path) => read_detected(path)?,
        None => HashMap::new(),
    };
    let (blocks, _) = read_blocks(Path::new(&a[2]), &BlockColumns::default())?;
    // ORCHARD_MAX_POINTS overrides unseen.max_points (to see how the sample size moves the
    // model); the clip samples that many points per block, as `process` does
    let mut p = UnseenParams::default();
    if let Some(n) = std::env::var("ORCHARD_MAX_POINTS")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        p.max_points = n;
    }
    let stages = ClipStages {
        canopy_cap: p.max_points,
        ..Default::default()
    };
    let clipped = clip_cloud_with(
        Path::new(&a[1]),
        &blocks,
        &RedFilter::default(),
        &stages,
        None,
        &|_| {},
    )?;
    let truth = read_truth(&a[3])?;
    let edges = [0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.5, 9.0];
    for (k, b) in blocks.blocks.iter().enumerate() {
        let h = match Hedge::from_sample(&clipped.blocks[k].canopy.points(), &p) {
            Ok(h) => h,
            Err(e) => {
                println!("{}: {}", b.id, e.note());
                continue;
            }
        };
        let f = DetectionFunction::new(h.point_depths.clone(), 0.75, 1.0, 1.0);
        let mut sorted = h.point_depths.clone();
        sorted.sort_by(|a, b| a.total_cmp(b));
        let q = |t: f64| sorted[((sorted.len() - 1) as f64 * t) as usize];
        let apples = truth.get(&b.id).cloned().unwrap_or_default();
        let seen = apples.iter().filter(|x| x.2 >= 0.25).count();
        print!(
            "{} hw {:.2} ray {:.3} q {:.3} {:.3} {:.3} seen {:.2} |",
            b.id,
            h.half_width_m,
            f.ray_depth_m(0.5),
            q(0.25),
            q(0.5),
            q(0.75),
            seen as f64 / apples.len().max(1) as f64
        );
        let mut bins = vec![(0usize, 0usize); edges.len() - 1];
        for (c, r, v) in &apples {
            let d = h.front_depth(*c, *r).unwrap_or(-1.0);
            if let Some(i) = edges.windows(2).position(|w| d >= w[0] && d < w[1]) {
                bins[i].0 += 1;
                bins[i].1 += (*v >= 0.25) as usize;
            }
        }
        for (i, (n, s)) in bins.iter().enumerate() {
            let mid = 0.5 * (edges[i] + edges[i + 1].min(0.7));
            print!(
                " {:>3}:{:.2}/S{:.2}",
                n,
                *s as f64 / (*n).max(1) as f64,
                f.survival(mid)
            );
        }
        println!();
        let t: Vec<String> = apples
            .iter()
            .map(|(c, r, v)| {
                format!(
                    "{:.4}:{:.5}:{:.3}",
                    h.front_depth(*c, *r).unwrap_or(-1.0),
                    r,
                    v
                )
            })
            .collect();
        println!("TRU {} {:.4} {}", b.id, h.half_width_m, t.join(" "));
        if let Some(det) = detected.get(&b.id) {
            let d: Vec<String> = det
                .iter()
                .map(|(c, r, n)| {
                    format!("{:.4}:{:.5}:{}", h.front_depth(*c, *r).unwrap_or(0.0), r, n)
                })
                .collect();
            println!("DET {} {}", b.id, d.join(" "));
            let qs: Vec<String> = (1..100)
                .map(|i| format!("{:.4}", q(i as f64 / 100.0)))
                .collect();
            println!("RAY {} {}", b.id, qs.join(" "));
        }
    }
    Ok(())
}

/// Detected apples per block (`apples.csv` of `orchard process`): centre and radius, metres.
fn read_detected(path: &str) -> anyhow::Result<HashMap<String, Vec<Sphere>>> {
    let mut detected: HashMap<String, Vec<Sphere>> = HashMap::new();
    let mut rd = csv::Reader::from_path(path)?;
    for rec in rd.records() {
        let r = rec?;
        let f = |i: usize| r[i].parse::<f64>().unwrap_or(f64::NAN);
        detected
            .entry(r[1].to_string())
            .or_default()
            .push(([f(2), f(3), f(4)], f(5), f(7)));
    }
    Ok(detected)
}

/// Truth apples of the block trees per block: centre, radius (metres) and visible fraction.
fn read_truth(path: &str) -> anyhow::Result<HashMap<String, Vec<TruthApple>>> {
    let mut truth: HashMap<String, Vec<TruthApple>> = HashMap::new();
    let mut rd = csv::Reader::from_path(path)?;
    let hdr = rd.headers()?.clone();
    let col = |n: &str| hdr.iter().position(|h| h == n);
    let need = |n: &str| col(n).ok_or_else(|| anyhow::anyhow!("{path}: no `{n}` column"));
    let (ib, ix, iy, iz, ir, iv) = (
        need("block_id")?,
        need("x")?,
        need("y")?,
        need("z")?,
        need("radius_m")?,
        need("visible_fraction")?,
    );
    let ik = col("tree_kind");
    for rec in rd.records() {
        let r = rec?;
        if ik.is_some_and(|k| &r[k] != "block") {
            continue;
        }
        let f = |i: usize| r[i].parse::<f64>().unwrap_or(f64::NAN);
        truth
            .entry(r[ib].to_string())
            .or_default()
            .push(([f(ix), f(iy), f(iz)], f(ir), f(iv)));
    }
    Ok(truth)
}

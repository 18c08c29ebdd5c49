//! Ground filter speed: pass 1 (raster), the cloth simulation, pass 2 (labels only, and with the
//! labelled LAS written) on the medium synthetic orchard (about 6 M points, seed 1), written once
//! to `target/ground-bench/orchard_medium.las`. Other LAS files can be given as arguments.
//!
//! `cargo bench --bench ground [-- FILE.las [--unit-m U] [--refine M] [--no-write]]`. Each stage
//! runs 3 times; the best wall and the best CPU (user + system) time are reported, with points
//! per second. `--refine` sets `ground.refine_threshold_m`; `--no-write` skips the stage that
//! writes the labelled LAS.

#[path = "../tests/ground_terrain/mod.rs"]
mod ground_terrain;

use orchard::ground::{self, CsfParams};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// CPU time of this process (user + system, all threads), seconds; 0 where /proc is missing.
/// The machine is shared, so wall time alone says little; both are reported.
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // Fields after the command name (which is in parentheses): utime is the 12th, stime 13th.
    let Some(rest) = stat.rsplit(')').next() else {
        return 0.0;
    };
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) / 100.0
}

/// Best wall time and best CPU time of `reps` runs, and the last result.
fn best<T>(reps: usize, mut f: impl FnMut() -> T) -> ((f64, f64), T) {
    let mut out = None;
    let (mut wall, mut cpu) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..reps {
        let (t, c) = (Instant::now(), cpu_seconds());
        let v = f();
        wall = wall.min(t.elapsed().as_secs_f64());
        cpu = cpu.min(cpu_seconds() - c);
        out = Some(v);
    }
    ((wall, cpu), out.expect("at least one repetition"))
}

fn bench_file(path: &Path, params: &CsfParams, write: bool) {
    let n = las::Reader::from_path(path)
        .expect("readable LAS")
        .header()
        .number_of_points() as f64;
    let mps = |s: f64| n / s / 1e6;
    println!("{}: {} points", path.display(), n);
    let ((t1, c1), (raster, _)) = best(3, || {
        ground::raster_las(path, params, &orchard::progress::Silent).expect("pass 1")
    });
    println!(
        "  pass 1 (raster)        wall {t1:7.3} s  cpu {c1:7.2} s  {:7.1} M points/s (wall)",
        mps(t1)
    );
    let ((tc, cc), model) = best(3, || {
        ground::model_from_raster(&raster, params).expect("cloth")
    });
    println!(
        "  cloth                  wall {tc:7.3} s  cpu {cc:7.2} s  ({} x {} particles, {} iterations)",
        model.stats.width, model.stats.height, model.stats.iterations
    );
    let ((t2, c2), counts) = best(3, || {
        ground::label_las(path, &model, &orchard::progress::Silent).expect("pass 2")
    });
    println!(
        "  pass 2 (labels)        wall {t2:7.3} s  cpu {c2:7.2} s  {:7.1} M points/s (wall)",
        mps(t2)
    );
    println!(
        "                                          {:7.1} M points/s (cpu)",
        mps(c2)
    );
    if write {
        let out = std::env::temp_dir().join("orchard-ground-bench.las");
        let ((tw, cw), _) = best(3, || {
            ground::write_labelled_las(path, &out, &model, true, &orchard::progress::Silent)
                .expect("write")
        });
        let _ = std::fs::remove_file(&out);
        println!(
            "  pass 2 + write LAS     wall {tw:7.3} s  cpu {cw:7.2} s  {:7.1} M points/s (wall)",
            mps(tw)
        );
    }
    println!(
        "  both passes + cloth    wall {:7.3} s  cpu {:7.2} s  (labels only)",
        t1 + tc + t2,
        c1 + cc + c2
    );
    println!(
        "  ground {} below {} above {}",
        counts.ground, counts.below_ground, counts.above_ground
    );
}

fn main() {
    let mut files: Vec<PathBuf> = Vec::new();
    let mut params = CsfParams::default();
    let mut write = true;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--bench" => {}
            "--unit-m" => {
                params.unit_m = args
                    .next()
                    .and_then(|v| v.parse().ok())
                    .expect("--unit-m takes a number");
            }
            "--refine" => {
                params.refine_threshold_m = args
                    .next()
                    .and_then(|v| v.parse().ok())
                    .expect("--refine takes a number");
            }
            "--no-write" => write = false,
            f => files.push(PathBuf::from(f)),
        }
    }
    if files.is_empty() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/ground-bench");
        let path = dir.join("orchard_medium.las");
        if !path.exists() {
            std::fs::create_dir_all(&dir).expect("bench folder");
            let t = Instant::now();
            let cloud = ground_terrain::orchard(&ground_terrain::Layout::medium(1));
            ground_terrain::write_las(&cloud, &path, false);
            println!(
                "wrote {} ({} points) in {:.1} s",
                path.display(),
                cloud.len(),
                t.elapsed().as_secs_f64()
            );
        }
        files.push(path);
    }
    for f in &files {
        bench_file(f, &params, write);
    }
}

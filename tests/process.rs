//! `orchard process` end to end on a made-up orchard with known apples: two blocks of generated
//! apple scenes (caps facing ±y, clumps, red leaves, crabapples, plates) inside green canopy,
//! in UTM coordinates, written as LAS with a CRS; a third block with no points at all.

use orchard::cloud::PointChunk;
use orchard::crs::Crs;
use orchard::detect::scene::{generate, score, SceneParams, TruthApple};
use orchard::detect::Apple;
use orchard::io::write::{write_cloud, WriteOptions};
use rand::{Rng, SeedableRng};
use std::path::Path;

mod common;

use common::{run as orchard, stderr, Csv};

const E0: f64 = 512000.0;
const N0: f64 = 5805000.0;

/// Blocks A = [0,10]x[-1,1], B = [12,22]x[-1,1] (local metres, offset by E0, N0), C empty.
fn blocks_geojson(cultivar_b: &str) -> String {
    let sq = |x0: f64, x1: f64, y0: f64, y1: f64| {
        format!(
            "[[[{a},{c}],[{b},{c}],[{b},{d}],[{a},{d}],[{a},{c}]]]",
            a = E0 + x0,
            b = E0 + x1,
            c = N0 + y0,
            d = N0 + y1
        )
    };
    format!(
        r#"{{"type":"FeatureCollection",
 "crs":{{"type":"name","properties":{{"name":"urn:ogc:def:crs:EPSG::32633"}}}},
 "features":[
 {{"type":"Feature","properties":{{"block_id":"A","row":"1","cultivar":"Gala"}},"geometry":{{"type":"Polygon","coordinates":{}}}}},
 {{"type":"Feature","properties":{{"block_id":"B","row":"1","cultivar":"{cultivar_b}"}},"geometry":{{"type":"Polygon","coordinates":{}}}}},
 {{"type":"Feature","properties":{{"block_id":"C","row":"2","cultivar":"gala"}},"geometry":{{"type":"Polygon","coordinates":{}}}}}
 ]}}"#,
        sq(0.0, 10.0, -1.0, 1.0),
        sq(12.0, 22.0, -1.0, 1.0),
        sq(30.0, 32.0, -1.0, 1.0)
    )
}

/// Writes cloud + polygons into `dir`; returns the true apples of blocks A and B.
fn make_orchard(dir: &Path) -> Vec<TruthApple> {
    let mut chunk = PointChunk::default();
    let mut truth = Vec::new();
    let red = [150 * 257, 40 * 257, 20 * 257];
    let green = [40 * 257, 150 * 257, 30 * 257];
    for (k, x_off) in [0.0, 12.0].into_iter().enumerate() {
        let sp = SceneParams {
            clumps: 25,
            offset: [E0 + x_off, N0, 0.0],
            ..Default::default()
        };
        let s = generate(&sp, 100 + k as u64);
        for p in &s.points {
            chunk.push(p[0], p[1], p[2], Some(red));
        }
        truth.extend(s.apples);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(k as u64);
        for _ in 0..30_000 {
            chunk.push(
                E0 + x_off + rng.gen_range(0.0..10.0),
                N0 + rng.gen_range(-0.5..0.5),
                rng.gen_range(0.3..3.2),
                Some(green),
            );
        }
    }
    let opts = WriteOptions {
        crs: Some(Crs::from_epsg(32633)),
        ..Default::default()
    };
    write_cloud(&dir.join("cloud.las"), &chunk, &opts, false).unwrap();
    std::fs::write(dir.join("blocks.geojson"), blocks_geojson("Jonaprince")).unwrap();
    truth
}

fn read_apples(path: &Path) -> Vec<Apple> {
    let csv = Csv::read(path);
    csv.rows
        .iter()
        .map(|r| {
            let f = |name: &str| csv.number(r, name);
            Apple {
                centre: [f("x"), f("y"), f("z")],
                radius: f("radius_m"),
                pass: csv.value(r, "pass"),
                inliers: csv.value(r, "inliers"),
                rms: f("rms_m"),
            }
        })
        .collect()
}

#[test]
fn process_end_to_end() {
    let tmp = tempfile::tempdir().unwrap();
    // ORCHARD_TEST_KEEP=DIR keeps the fixture and outputs there for a look.
    let keep = std::env::var_os("ORCHARD_TEST_KEEP").map(std::path::PathBuf::from);
    if let Some(k) = &keep {
        let _ = std::fs::remove_dir_all(k);
        std::fs::create_dir_all(k).unwrap();
    }
    let dir = keep.as_deref().unwrap_or(tmp.path());
    let truth = make_orchard(dir);
    let f = Fixture {
        cloud: dir.join("cloud.las"),
        blocks: dir.join("blocks.geojson"),
    };
    let out1 = dir.join("out1");
    let o = f.run(&out1, &["--threads", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    for name in orchard::process::write::OUTPUTS {
        assert!(out1.join(name).exists(), "{name} missing");
    }
    let blocks_csv = check_blocks_csv(&out1, &stderr(&o));
    let n_apples = check_apples_against_truth(&out1, &blocks_csv, &truth);
    check_geojson(&out1, n_apples);
    check_manifest(&out1, n_apples);
    check_same_files_with_two_threads(&f, &out1, &dir.join("out2"));
    check_refusal_without_force(&f, &out1);
    check_unknown_cultivar(&f, dir);
}

/// The sample fixture of [`process_end_to_end`]: its cloud and its polygons.
struct Fixture {
    cloud: std::path::PathBuf,
    blocks: std::path::PathBuf,
}

impl Fixture {
    /// `orchard process` on the fixture into `out`, quietly, with `extra` arguments.
    fn run(&self, out: &Path, extra: &[&str]) -> std::process::Output {
        let mut a = vec![
            "process",
            "--cloud",
            self.cloud.to_str().unwrap(),
            "--blocks",
            self.blocks.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ];
        a.extend_from_slice(extra);
        orchard(a)
    }
}

/// blocks.csv: exact leading columns, diagnostics, size classes; C is a row of zeros, and the
/// whole-crop columns follow, with a reason instead of a number for the empty block.
fn check_blocks_csv(out: &Path, err: &str) -> Csv {
    let blocks_csv = Csv::read(out.join("blocks.csv"));
    let header = blocks_csv.header.join(",");
    assert!(header.starts_with(
        "block_id,row,cultivar,points_in_block,red_points,apples,mean_diameter_mm,volume_m3,mass_kg,canopy_points,canopy_density,red_share,explained_share,dia_lt35mm,dia_35_40mm"
    ), "{header}");
    let rows = &blocks_csv.rows;
    assert_eq!(rows.len(), 3);
    assert_eq!(&rows[2][0], "C");
    assert_eq!(&rows[2][3], "0");
    assert_eq!(&rows[2][5], "0");
    assert_eq!(rows[2][8].parse::<f64>().unwrap(), 0.0);
    let at = |name: &str| blocks_csv.col(name);
    assert!(at("mass_total_kg") > at("explained_share"));
    assert_eq!(&rows[2][at("mass_total_kg")], "");
    assert_eq!(&rows[2][at("mass_total_note")], "no canopy points");
    assert!(err.contains("block C: no whole-crop estimate"), "{err}");
    blocks_csv
}

/// Apples agree with the truth; block masses are the sum of their apples. Returns the number
/// of apples.
fn check_apples_against_truth(out: &Path, blocks_csv: &Csv, truth: &[TruthApple]) -> usize {
    let rows = &blocks_csv.rows;
    let apples = read_apples(&out.join("apples.csv"));
    let sc = score(&apples, truth);
    eprintln!("process on generated orchard: {sc:?}");
    assert!(sc.precision >= 0.9 && sc.recall >= 0.85, "{sc:?}");
    assert!(sc.radius_mae <= 0.003, "{sc:?}");
    let n_a: usize = rows[0][5].parse().unwrap();
    let n_b: usize = rows[1][5].parse().unwrap();
    assert_eq!(n_a + n_b, apples.len());
    let vol_a: f64 = apples[..n_a]
        .iter()
        .map(|a| orchard::yields::sphere_volume(a.radius))
        .sum();
    let mass_a: f64 = rows[0][8].parse().unwrap();
    assert!(
        (mass_a - vol_a * 1459.73).abs() < 0.01,
        "{mass_a} vs {}",
        vol_a * 1459.73
    );
    apples.len()
}

/// A JSON output file, parsed.
fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// GeoJSON with the CRS, one feature per block / apple.
fn check_geojson(out: &Path, n_apples: usize) {
    let bj = json(&out.join("blocks.geojson"));
    assert_eq!(bj["features"].as_array().unwrap().len(), 3);
    assert_eq!(
        bj["crs"]["properties"]["name"],
        "urn:ogc:def:crs:EPSG::32633"
    );
    let aj = json(&out.join("apples.geojson"));
    assert_eq!(aj["features"].as_array().unwrap().len(), n_apples);
}

/// Manifest: inputs with their quick fingerprint (size + mtime + ends, no whole-file SHA-256
/// by default), counts, config, ground mode, timings.
fn check_manifest(out: &Path, n_apples: usize) {
    let m = json(&out.join("manifest.json"));
    assert_eq!(m["checksum"]["mode"], "quick");
    assert_eq!(m["inputs"][0]["checksum"], "quick");
    assert!(m["inputs"][0]["sha256"].is_null());
    assert!(m["inputs"][0]["fingerprint"]
        .as_str()
        .unwrap()
        .starts_with("quick:"));
    assert_eq!(m["inputs"][0]["ends_blake3"].as_str().unwrap().len(), 64);
    assert_eq!(m["counts"]["apples"].as_u64().unwrap() as usize, n_apples);
    assert_eq!(m["config"]["detect"]["dbscan"]["min_pts"], 5);
    assert_eq!(m["ground_mode"], "local");
    assert!(m["timings_s"]["clip"].as_f64().is_some());
}

/// Same results with 2 threads: identical files (the manifest holds timings, so not it).
fn check_same_files_with_two_threads(f: &Fixture, out1: &Path, out2: &Path) {
    let o = f.run(out2, &["--threads", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    for name in orchard::process::write::OUTPUTS {
        if name != "manifest.json" {
            assert_eq!(
                std::fs::read(out1.join(name)).unwrap(),
                std::fs::read(out2.join(name)).unwrap(),
                "{name} differs between 1 and 2 threads"
            );
        }
    }
}

/// Refuses to overwrite without --force, leaving the files as they were; --force works.
fn check_refusal_without_force(f: &Fixture, out: &Path) {
    let before = std::fs::read(out.join("blocks.csv")).unwrap();
    let o = f.run(out, &[]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--force"));
    assert_eq!(std::fs::read(out.join("blocks.csv")).unwrap(), before);
    let o = f.run(out, &["--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// An unknown cultivar is an error naming the known ones, before any output is written, unless
/// a default density is configured.
fn check_unknown_cultivar(f: &Fixture, dir: &Path) {
    std::fs::write(&f.blocks, blocks_geojson("Fuji")).unwrap();
    let out3 = dir.join("out3");
    let o = f.run(&out3, &[]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains("Fuji") && err.contains("Gala") && err.contains("Jonaprince"),
        "{err}"
    );
    assert!(!out3.join("blocks.csv").exists());
    let cfg = dir.join("cfg.toml");
    std::fs::write(&cfg, "[yields]\ndefault_density = 1400.0\n").unwrap();
    let o = f.run(&out3, &["--config", cfg.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn bad_parameters_fail_before_work() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = tmp.path().join("bad.toml");
    std::fs::write(&cfg, "[detect.dbscan]\neps = 0.0\n").unwrap();
    std::fs::write(tmp.path().join("blocks.geojson"), blocks_geojson("Gala")).unwrap();
    let o = orchard([
        "process",
        "--cloud",
        tmp.path().join("missing.las").to_str().unwrap(),
        "--blocks",
        tmp.path().join("blocks.geojson").to_str().unwrap(),
        "--out",
        tmp.path().join("out").to_str().unwrap(),
        "--config",
        cfg.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(err.contains("eps"), "{err}");
}

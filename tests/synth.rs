//! Integration tests of `orchard synth` and `orchard evaluate`, running the real binary.

mod common;

use orchard::evaluate::Truth;
use orchard::synth::labels::{self, APPLE_BASE, SHIFTED_BIT};
use std::collections::HashMap;
use std::path::Path;

use common::{arg, orchard, stderr};

/// A small scene: 2 blocks of 3 trees.
fn synth(dir: &Path, extra: &[&str]) -> std::process::Output {
    common::synth_tiny(dir, 2, 3, extra)
}

fn ok(out: &std::process::Output) {
    assert!(out.status.success(), "stderr: {}", stderr(out));
}

fn read_cloud(path: &Path) -> Vec<[f64; 3]> {
    let mut r = las::Reader::from_path(path).unwrap();
    r.read_all()
        .unwrap()
        .points()
        .map(|p| {
            let p = p.unwrap();
            [p.x, p.y, p.z]
        })
        .collect()
}

#[test]
fn same_seed_same_bytes_whatever_the_threads_and_other_seed_differs() {
    let base = tempfile::tempdir().unwrap();
    let a = base.path().join("a");
    let b = base.path().join("b");
    let c = base.path().join("c");
    ok(&synth(&a, &["--threads", "1"]));
    ok(&synth(&b, &["--threads", "2"]));
    ok(&synth(&c, &["--seed", "7"]));
    for name in orchard::synth::output::output_names(orchard::io::write::CloudFileKind::Laz) {
        let x = std::fs::read(a.join(&name)).unwrap();
        let y = std::fs::read(b.join(&name)).unwrap();
        assert!(x == y, "{name} differs between runs");
    }
    assert_ne!(
        std::fs::read(a.join("truth_apples.csv")).unwrap(),
        std::fs::read(c.join("truth_apples.csv")).unwrap()
    );
}

#[test]
fn truth_is_consistent_with_the_cloud_and_the_harvest() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("o");
    ok(&synth(&d, &[]));
    let pts = read_cloud(&d.join("cloud.laz"));
    let lab = labels::read_labels(&d.join("labels.bin")).unwrap();
    assert_eq!(pts.len(), lab.len());
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("meta.json")).unwrap()).unwrap();
    assert_eq!(meta["points"].as_u64().unwrap() as usize, pts.len());
    let sd_max = meta["params"]["noise_sd_m"][1].as_f64().unwrap();
    let truth = Truth::load(&d).unwrap();
    assert!(
        truth.apples.len() > 20,
        "too few apples: {}",
        truth.apples.len()
    );
    check_apple_points(&truth, &pts, &lab, sd_max);
    check_harvest_sums_the_truth(&truth);
    check_blocks_and_their_crs(&d, &truth);
    check_georeferenced_cloud(&d, &lab);
}

/// Every apple's labelled points lie on its sphere (within the noise), no apple label lacks a
/// truth row, and the visible share varies: some apples hidden, some well seen.
fn check_apple_points(truth: &Truth, pts: &[[f64; 3]], lab: &[u32], sd_max: f64) {
    // points per apple label
    let mut per: HashMap<u32, Vec<usize>> = HashMap::new();
    for (i, &l) in lab.iter().enumerate() {
        if let Some(id) = labels::apple_id(l) {
            per.entry(id).or_default().push(i);
        }
    }
    let tol = 4.0 * sd_max + 0.0006 + 0.0002; // truncated noise + LAS 1 mm quantisation + CSV rounding
    let idx = orchard::index::KdIndex::new(pts);
    let mut with_points = 0;
    for a in &truth.apples {
        let mine = per.get(&a.apple_id).map_or(&[][..], |v| v.as_slice());
        assert_eq!(mine.len() as u32, a.n_points, "apple {}", a.apple_id);
        assert!((0.0..=1.0).contains(&a.visible_fraction));
        if a.n_points == 0 {
            continue;
        }
        with_points += 1;
        assert!(
            a.visible_fraction > 0.0,
            "apple {} has points but nothing visible",
            a.apple_id
        );
        let c = [a.x, a.y, a.z];
        for &i in mine {
            let p = pts[i];
            let dist =
                ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt();
            assert!(
                (dist - a.radius_m).abs() <= tol,
                "apple {} point {i} at {dist} vs r {}",
                a.apple_id,
                a.radius_m
            );
        }
        // the cloud has at least that many points within radius + noise of the centre
        assert!(idx.count_within(&c, a.radius_m + tol) >= a.n_points as usize);
    }
    assert!(with_points > 10);
    // no apple label without a truth row
    let ids: std::collections::HashSet<u32> = truth.apples.iter().map(|a| a.apple_id).collect();
    assert!(per.keys().all(|k| ids.contains(k)));
    // visible share actually varies: some hidden, some well seen
    assert!(truth.apples.iter().any(|a| a.n_points == 0));
    assert!(truth.apples.iter().any(|a| a.visible_fraction >= 0.25));
}

/// The harvest of each block is the sum of its truth masses (all apples, and those ≥ 25 % seen).
fn check_harvest_sums_the_truth(truth: &Truth) {
    for h in &truth.harvest {
        let mine: Vec<_> = truth
            .apples
            .iter()
            .filter(|a| a.block_id == h.block_id)
            .collect();
        assert_eq!(h.apples as usize, mine.len());
        let m: f64 = mine.iter().map(|a| a.mass_kg).sum();
        assert!(
            (m - h.mass_kg).abs() < 1e-3,
            "{}: {m} vs {}",
            h.block_id,
            h.mass_kg
        );
        let vis: Vec<_> = mine.iter().filter(|a| a.visible_fraction >= 0.25).collect();
        assert_eq!(h.apples_visible25 as usize, vis.len());
        let mv: f64 = vis.iter().map(|a| a.mass_kg).sum();
        assert!((mv - h.mass_visible25_kg).abs() < 1e-3);
    }
}

/// Blocks as shapefile and GeoJSON with the columns the issue names and the CRS attached;
/// every apple centre lies in its block polygon's bounding box.
fn check_blocks_and_their_crs(d: &Path, truth: &Truth) {
    let shapes =
        shapefile::read_as::<_, shapefile::Polygon, shapefile::dbase::Record>(d.join("blocks.shp"))
            .unwrap();
    assert_eq!(shapes.len(), truth.harvest.len());
    for f in ["block_id", "row", "cultivar", "trees"] {
        assert!(shapes[0].1.get(f).is_some(), "dbf lacks {f}");
    }
    let prj = std::fs::read_to_string(d.join("blocks.prj")).unwrap();
    assert_eq!(orchard::crs::Crs::from_wkt(&prj).unwrap().epsg, Some(25833));
    let gj: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("blocks.geojson")).unwrap()).unwrap();
    assert_eq!(
        gj["crs"]["properties"]["name"],
        "urn:ogc:def:crs:EPSG::25833"
    );
    // every apple centre lies in its block polygon's bounding box
    for a in &truth.apples {
        let k = truth
            .harvest
            .iter()
            .position(|h| h.block_id == a.block_id)
            .unwrap();
        let ring = shapes[k].0.rings()[0].points();
        let (xmin, xmax) = ring
            .iter()
            .fold((f64::MAX, f64::MIN), |m, p| (m.0.min(p.x), m.1.max(p.x)));
        let (ymin, ymax) = ring
            .iter()
            .fold((f64::MAX, f64::MIN), |m, p| (m.0.min(p.y), m.1.max(p.y)));
        assert!(a.x > xmin && a.x < xmax && a.y > ymin && a.y < ymax);
    }
}

/// The cloud is georeferenced (WKT VLR, plausible bounds) and holds every class of the scene.
fn check_georeferenced_cloud(d: &Path, lab: &[u32]) {
    let r = las::Reader::from_path(d.join("cloud.laz")).unwrap();
    let h = r.header();
    assert!(h.vlrs().iter().any(|v| v.record_id == 2112));
    let b = h.bounds();
    assert!(
        b.min.x > 362_000.0
            && b.max.x < 364_500.0
            && b.min.y > 5_814_000.0
            && b.max.y < 5_816_000.0
    );
    assert!(b.min.z > 34.0 && b.max.z < 41.0);
    // every class of the scene is present
    for class in [
        labels::GROUND,
        labels::WOOD,
        labels::LEAF,
        labels::PLATE,
        labels::OUTLIER,
    ] {
        assert!(lab.contains(&class), "no point of class {class}");
    }
}

#[test]
fn evaluate_perfect_and_shifted_detections() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("o");
    ok(&synth(&d, &[]));
    let truth = Truth::load(&d).unwrap();
    let write = |name: &str, dz: f64, dr: f64| {
        let p = dir.path().join(name);
        let mut s = String::from("apple_id,block_id,x,y,z,radius_m,pass,inliers,rms_m\n");
        for a in &truth.apples {
            s.push_str(&format!(
                "{},{},{},{},{},{},1,50,0.002\n",
                a.apple_id,
                a.block_id,
                a.x,
                a.y,
                a.z + dz,
                a.radius_m + dr
            ));
        }
        std::fs::write(&p, s).unwrap();
        p
    };
    let run = |apples: &Path| -> serde_json::Value {
        let out = orchard()
            .args(["evaluate", "--json", "--truth"])
            .arg(&d)
            .arg("--apples")
            .arg(apples)
            .output()
            .unwrap();
        ok(&out);
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let e = run(&write("perfect.csv", 0.0, 0.0));
    assert_eq!(e["all"]["precision"], 1.0);
    assert_eq!(e["all"]["recall"], 1.0);
    assert_eq!(e["visible25"]["recall"], 1.0);
    assert!((e["count_vs_harvest"]["r2_identity"].as_f64().unwrap() - 1.0).abs() < 1e-12);
    // masses from radii use the cultivar's mean density; the truth has a 2 % per-apple scatter
    let r2 = e["mass_vs_harvest"]["r2_identity"].as_f64().unwrap();
    assert!(r2 > 0.99 && r2 <= 1.0, "{r2}");
    assert!(
        e["mass_vs_harvest"]["relative_bias"]
            .as_f64()
            .unwrap()
            .abs()
            < 0.01
    );
    assert!(e["radius_mae_m"].as_f64().unwrap() < 1e-9);
    // 1.5 cm off and 3 mm too small: all still matched, errors show
    let e = run(&write("near.csv", 0.015, -0.003));
    assert_eq!(e["all"]["recall"], 1.0);
    assert!((e["radius_bias_m"].as_f64().unwrap() + 0.003).abs() < 1e-6);
    assert!((e["centre_error_mean_m"].as_f64().unwrap() - 0.015).abs() < 1e-6);
    assert!(e["mass_vs_harvest"]["relative_bias"].as_f64().unwrap() < -0.1);
    // 5 m above the canopy: nothing matches
    let e = run(&write("far.csv", 5.0, 0.0));
    assert_eq!(e["all"]["tp"], 0);
    assert_eq!(e["all"]["precision"], 0.0);
    // the table prints
    let out = orchard()
        .args(["evaluate", "--truth"])
        .arg(&d)
        .arg("--apples")
        .arg(dir.path().join("near.csv"))
        .output()
        .unwrap();
    ok(&out);
    assert!(common::stdout(&out).contains("precision"));
    // blocks.csv as the block estimate source
    let bpath = dir.path().join("blocks.csv");
    let mut s = String::from("block_id,row,cultivar,apples,mass_kg\n");
    for h in &truth.harvest {
        s.push_str(&format!(
            "{},1,{},{},{}\n",
            h.block_id, h.cultivar, h.apples, h.mass_kg
        ));
    }
    std::fs::write(&bpath, s).unwrap();
    let out = orchard()
        .args(["evaluate", "--json", "--truth"])
        .arg(&d)
        .arg("--apples")
        .arg(dir.path().join("far.csv"))
        .arg("--blocks")
        .arg(&bpath)
        .output()
        .unwrap();
    ok(&out);
    let e: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(e["estimate_source"], "blocks.csv");
    assert!((e["mass_vs_harvest"]["r2_identity"].as_f64().unwrap() - 1.0).abs() < 1e-6);
}

#[test]
fn double_shift_superimposes_a_labelled_copy() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("o");
    ok(&synth(
        &d,
        &["--double-shift", "0.04", "--double-shift-fraction", "1"],
    ));
    let lab = labels::read_labels(&d.join("labels.bin")).unwrap();
    let shifted = lab.iter().filter(|l| *l & SHIFTED_BIT != 0).count();
    assert_eq!(shifted * 2, lab.len(), "every tile doubled");
    let pts = read_cloud(&d.join("cloud.laz"));
    // the copy of an apple point is 4 cm away from its original
    let i = lab
        .iter()
        .position(|&l| l >= APPLE_BASE && l & SHIFTED_BIT == 0)
        .unwrap();
    let j = lab.iter().position(|&l| l == lab[i] | SHIFTED_BIT).unwrap();
    let dist = ((pts[i][0] - pts[j][0]).powi(2)
        + (pts[i][1] - pts[j][1]).powi(2)
        + (pts[i][2] - pts[j][2]).powi(2))
    .sqrt();
    assert!((dist - 0.04).abs() < 0.02, "copy {dist} m away");
}

#[test]
fn bad_input_gives_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("o");
    let out = orchard()
        .args(["synth", "--preset", "huge", "--out"])
        .arg(&d)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(stderr(&out).contains("unknown preset"));
    let out = synth(&d, &["--apple-density=-1,2"]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("apple_density"));
    let out = synth(&d, &["--blocks-per-row", "0"]);
    assert!(!out.status.success());
    ok(&synth(&d, &[]));
    let out = synth(&d, &[]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("already exists"));
    ok(&synth(&d, &["--force"]));
    // a truth folder with a broken CSV
    let bad = dir.path().join("bad");
    std::fs::create_dir(&bad).unwrap();
    std::fs::write(
        bad.join("truth_apples.csv"),
        "apple_id,block_id,x,y\n1,a,2,3\n",
    )
    .unwrap();
    std::fs::write(
        bad.join("harvest.csv"),
        "block_id,cultivar,apples,mass_kg,apples_visible25,mass_visible25_kg\n",
    )
    .unwrap();
    let apples = dir.path().join("apples.csv");
    std::fs::write(&apples, "apple_id,block_id,x,y,z,radius_m\n").unwrap();
    let evaluate = |truth: &Path| {
        let args = ["evaluate", "--truth", arg(truth), "--apples", arg(&apples)];
        common::run(args)
    };
    let out = evaluate(&bad);
    assert!(!out.status.success());
    let msg = stderr(&out);
    assert!(
        msg.contains("missing column") && msg.contains("radius_m"),
        "{msg}"
    );
    std::fs::write(&apples, "apple_id,x,y,z\n").unwrap();
    let out = evaluate(&d);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("block_id"));
}

#[test]
fn preview_writes_a_png_side_view_and_leaves_no_temporary_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s");
    ok(&synth(&out, &["--preview", "--preview-block", "1"]));
    let png = std::fs::read(out.join("preview.png")).unwrap();
    assert!(
        png.len() > 10_000 && png.starts_with(b"\x89PNG\r\n\x1a\n"),
        "preview.png is not a drawn PNG ({} bytes)",
        png.len()
    );
    let leftovers: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(".orchard-tmp-"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
    // A block that does not exist is a usage error, and nothing is written.
    let bad = dir.path().join("bad");
    let r = synth(&bad, &["--preview", "--preview-block", "9"]);
    assert!(!r.status.success());
    assert!(stderr(&r).contains("--preview-block 9"));
}

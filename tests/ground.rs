//! `orchard ground` end to end: synthetic orchards with known truth, field preservation in the
//! labelled LAS for both point-record layouts, LAZ output, bad input, and the real Autzen file.

mod ground_terrain;

mod common;

use ground_terrain::{orchard, write_las, Layout, GROUND, LOW_NOISE};
use orchard::ground::{self, CsfParams, PointClass};
use std::path::{Path, PathBuf};

fn shared(rel: &str) -> Option<PathBuf> {
    common::shared_data(&format!("real/{rel}"))
}

/// Runs `orchard ARGS`, which must succeed; returns its stdout and stderr.
fn run_ok(args: &[&str]) -> String {
    common::text(&common::run_ok(args, &format!("orchard {args:?}")))
}

/// `orchard ground --cloud CLOUD [--out OUT]` with `extra` flags, which must succeed; returns
/// its stdout and stderr.
fn ground_ok(cloud: &Path, out: Option<&Path>, extra: &[&str]) -> String {
    let mut args = vec!["ground", "--cloud", common::arg(cloud)];
    if let Some(o) = out {
        args.extend(["--out", common::arg(o)]);
    }
    args.extend_from_slice(extra);
    run_ok(&args)
}

fn classes(path: &Path) -> Vec<u8> {
    let mut r = las::Reader::from_path(path).unwrap();
    r.read_all().unwrap().classification().collect()
}

fn raw_records(path: &Path) -> (Vec<u8>, usize, bool) {
    let mut r = las::Reader::from_path(path).unwrap();
    let ext = r.header().point_format().is_extended;
    let pd = r.read_all().unwrap();
    (pd.raw_bytes().to_vec(), pd.record_len(), ext)
}

#[test]
fn synthetic_orchard_agrees_with_truth_and_keeps_every_other_field() {
    let dir = tempfile::tempdir().unwrap();
    for (seed, extended) in [(1u64, false), (2, true)] {
        let cloud = orchard(&Layout::small(seed));
        let input = dir.path().join(format!("orchard{seed}.las"));
        let output = dir.path().join(format!("ground{seed}.las"));
        let stats = dir.path().join(format!("stats{seed}.json"));
        write_las(&cloud, &input, extended);
        ground_ok(
            &input,
            Some(&output),
            &["--quiet", "--stats", common::arg(&stats)],
        );
        let got = classes(&output);
        assert_eq!(got.len(), cloud.len());
        let n = cloud.len() as f64;
        let agree = got
            .iter()
            .zip(&cloud.truth)
            .filter(|(g, t)| (**g == GROUND) == (**t == GROUND))
            .count() as f64
            / n;
        eprintln!(
            "seed {seed}: {} points, ground agreement {:.4}",
            cloud.len(),
            agree
        );
        assert!(agree >= 0.99, "agreement {agree}");
        let apples_on_ground = got
            .iter()
            .zip(&cloud.apple)
            .filter(|(g, a)| **a && **g == GROUND)
            .count();
        assert_eq!(apples_on_ground, 0);
        // Most below-ground noise is found (class 7).
        let noise: Vec<_> = got
            .iter()
            .zip(&cloud.truth)
            .filter(|(_, t)| **t == LOW_NOISE)
            .collect();
        let found = noise.iter().filter(|(g, _)| **g == LOW_NOISE).count();
        assert!(!noise.is_empty() && found as f64 >= 0.9 * noise.len() as f64);

        // Every byte but the classification is unchanged.
        let (a, len, ext) = raw_records(&input);
        let (b, len_b, ext_b) = raw_records(&output);
        assert_eq!((len, ext), (len_b, ext_b));
        assert_eq!(ext, extended);
        let (at, mask) = if ext { (16, 0xFFu8) } else { (15, 0x1Fu8) };
        for (ra, rb) in a.chunks_exact(len).zip(b.chunks_exact(len)) {
            for k in 0..len {
                if k == at {
                    assert_eq!(ra[k] & !mask, rb[k] & !mask);
                } else {
                    assert_eq!(ra[k], rb[k], "byte {k} changed");
                }
            }
        }
        // The counts in the stats file match the file written.
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
        let n_ground = got.iter().filter(|&&c| c == GROUND).count() as u64;
        assert_eq!(s["counts"]["ground"].as_u64(), Some(n_ground));
        let total: u64 = ["ground", "below_ground", "above_ground"]
            .iter()
            .map(|k| s["counts"][k].as_u64().unwrap())
            .sum();
        assert_eq!(total, cloud.len() as u64);
    }
}

#[test]
fn library_passes_agree_with_the_in_memory_model() {
    let dir = tempfile::tempdir().unwrap();
    let cloud = orchard(&Layout::small(3));
    let input = dir.path().join("o.las");
    write_las(&cloud, &input, false);
    let params = CsfParams::default();
    let streamed = ground::build_ground_model(&input, &params, &orchard::progress::Silent).unwrap();
    // The in-memory model from the same coordinates as stored (LAS keeps millimetres).
    let (mut xs, mut ys, mut zs) = (Vec::new(), Vec::new(), Vec::new());
    ground::stream::for_each_xyz_chunk(&input, |x, y, z| {
        xs.extend_from_slice(x);
        ys.extend_from_slice(y);
        zs.extend_from_slice(z);
        Ok(())
    })
    .unwrap();
    assert_eq!(xs.len(), cloud.len());
    // On the grid pass 1 used (the header's box, equal to the points' box to 1 mm here).
    let mut raster = ground::raster::Raster::for_params(streamed.grid, &params);
    raster.add(&xs, &ys, &zs);
    let memory = ground::model_from_raster(&raster, &params).unwrap();
    let own_box = ground::model_from_points(&xs, &ys, &zs, &params)
        .unwrap()
        .grid;
    assert_eq!(own_box.width, streamed.grid.width);
    assert!((own_box.origin_x - streamed.grid.origin_x).abs() < 0.01);
    let max_diff = streamed
        .ground_z
        .iter()
        .zip(&memory.ground_z)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(max_diff < 1e-9, "{max_diff}");
    let counts = ground::label_las(&input, &streamed, &orchard::progress::Silent).unwrap();
    let mut direct = ground::GroundCounts::default();
    for i in 0..xs.len() {
        direct.add(memory.classify(xs[i], ys[i], zs[i]));
    }
    assert_eq!(
        (counts.ground, counts.below_ground, counts.above_ground),
        (direct.ground, direct.below_ground, direct.above_ground)
    );
    // The ground height follows the true terrain in the open.
    let (x, y) = (2.0, 20.0 + 6.0); // between the sheds and the first row
    let h = streamed.height_at(500_000.0 + x, 5_800_000.0 + y).unwrap();
    assert!((h - ground_terrain::terrain(x, y)).abs() < 0.15, "{h}");
    assert_eq!(streamed.height_at(0.0, 0.0), None);
    assert_eq!(streamed.classify(0.0, 0.0, 0.0), PointClass::AboveGround);
}

#[test]
fn laz_output_and_same_output_twice() {
    let dir = tempfile::tempdir().unwrap();
    let mut layout = Layout::small(4);
    layout.width_m = 25.0;
    let cloud = orchard(&layout);
    let input = dir.path().join("o.las");
    write_las(&cloud, &input, false);
    let laz = dir.path().join("g.laz");
    let las1 = dir.path().join("g1.las");
    let las2 = dir.path().join("g2.las");
    for (out, threads) in [(&laz, "1"), (&las1, "1"), (&las2, "2")] {
        ground_ok(&input, Some(out), &["--quiet", "--threads", threads]);
    }
    assert_eq!(classes(&laz), classes(&las1));
    assert_eq!(std::fs::read(&las1).unwrap(), std::fs::read(&las2).unwrap());
    // A LAZ input is read in order by the decompressor, a LAS input by position in parallel
    // parts: both give the same labels, and the counts do not depend on the thread count.
    // (Both through the las crate's writer, so that their headers' bounds agree.)
    let input_laz = dir.path().join("o.laz");
    recode(&input, &input_laz, true);
    let input_las = dir.path().join("o2.las");
    recode(&input_laz, &input_las, false);
    let from_laz = dir.path().join("from-laz.las");
    let from_las = dir.path().join("from-las.las");
    let mut stats = Vec::new();
    for (cloud, out, threads) in [
        (&input_laz, Some(&from_laz), "1"),
        (&input_las, Some(&from_las), "3"),
        (&input_las, None, "2"),
        (&input_laz, None, "2"),
    ] {
        let st = dir.path().join(format!("stats-{}.json", stats.len()));
        let extra = ["--quiet", "--threads", threads, "--stats", common::arg(&st)];
        ground_ok(cloud, out.map(|o| o.as_path()), &extra);
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&st).unwrap()).unwrap();
        stats.push((v["counts"].clone(), v["cloth"].clone()));
    }
    let (a, b) = (classes(&from_laz), classes(&from_las));
    let differ: Vec<_> = a
        .iter()
        .zip(&b)
        .enumerate()
        .filter(|(_, (p, q))| p != q)
        .collect();
    for s in &stats[1..] {
        assert_eq!(&stats[0], s);
    }
    assert_eq!((a.len(), &differ), (b.len(), &vec![]));
    assert!(
        stats[0].0["ground"].as_u64().unwrap() > 1000,
        "{:?}",
        stats[0]
    );
    // refuses to overwrite without --force, works with it
    let args = [
        "--quiet",
        "ground",
        "--cloud",
        input.to_str().unwrap(),
        "--out",
        las1.to_str().unwrap(),
    ];
    let out = common::run(args);
    assert_eq!(out.status.code(), Some(1));
    assert!(common::stderr(&out).contains("already exists"));
    let mut forced = args.to_vec();
    forced.push("--force");
    run_ok(&forced);
}

/// The same points as LAZ (`compress`) or LAS, through the las crate.
fn recode(from: &Path, to: &Path, compress: bool) {
    let mut reader = las::Reader::from_path(from).unwrap();
    let mut builder = las::Builder::from(reader.header().clone());
    builder.point_format.is_compressed = compress;
    builder.vlrs.retain(|v| !las::laz::is_laszip_vlr(v));
    let mut writer = las::Writer::from_path(to, builder.into_header().unwrap()).unwrap();
    writer.write_points(&reader.read_all().unwrap()).unwrap();
    writer.close().unwrap();
}

fn tiny_las(path: &Path, pts: &[(f64, f64, f64)]) {
    let c = ground_terrain::SynthCloud {
        x: pts.iter().map(|p| p.0).collect(),
        y: pts.iter().map(|p| p.1).collect(),
        z: pts.iter().map(|p| p.2).collect(),
        truth: vec![1; pts.len()],
        apple: vec![false; pts.len()],
        rgb: vec![[0; 3]; pts.len()],
    };
    write_las(&c, path, false);
}

#[test]
fn degenerate_clouds_warn_and_never_panic() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n);
    // A single point: ground, with a warning.
    tiny_las(&p("one.las"), &[(500_010.0, 5_800_010.0, 50.0)]);
    let log = ground_ok(&p("one.las"), Some(&p("one_g.las")), &[]);
    assert!(log.contains("single point"), "{log}");
    assert_eq!(classes(&p("one_g.las")), vec![2]);
    // A flat cloud: all ground, with a warning.
    let flat: Vec<_> = (0..400)
        .map(|i| {
            (
                500_000.0 + (i % 20) as f64,
                5_800_000.0 + (i / 20) as f64,
                12.0,
            )
        })
        .collect();
    tiny_las(&p("flat.las"), &flat);
    let log = ground_ok(&p("flat.las"), Some(&p("flat_g.las")), &[]);
    assert!(log.contains("flat"), "{log}");
    assert!(classes(&p("flat_g.las")).iter().all(|&c| c == 2));
    // A cloth resolution larger than the cloud.
    let log = ground_ok(&p("flat.las"), None, &["--resolution", "50"]);
    assert!(log.contains("larger than the cloud"), "{log}");
    // A cloth with far more particles than points (a sparse cloud over a large area, e.g. feet
    // read as metres) is refused instead of simulated for hours.
    tiny_las(
        &p("sparse.las"),
        &[
            (500_000.0, 5_800_000.0, 1.0),
            (503_000.0, 5_804_000.0, 2.0),
            (501_000.0, 5_801_000.0, 3.0),
        ],
    );
    std::fs::write(p("junk.las"), b"not a las file").unwrap();
    // (case, cloud, extra flags, what the error names): each fails with exit 1.
    let failures: [(&str, PathBuf, &[&str], &str); 5] = [
        (
            "a bad parameter names the key",
            p("flat.las"),
            &["--rigidness", "7"],
            "ground.rigidness",
        ),
        (
            "a cloth resolution far too fine",
            p("flat.las"),
            &["--resolution", "0.000001"],
            "particles",
        ),
        (
            "far more particles than points",
            p("sparse.las"),
            &[],
            "particles for 3 points",
        ),
        ("a missing file", p("missing.las"), &[], "missing.las"),
        ("a file that is not LAS", p("junk.las"), &[], "junk.las"),
    ];
    for (case, cloud, extra, needle) in failures {
        let mut args = vec!["ground", "--cloud", common::arg(&cloud)];
        args.extend_from_slice(extra);
        let out = common::run(args);
        assert_eq!(out.status.code(), Some(1), "{case}");
        let err = common::stderr(&out);
        assert!(err.contains(needle), "{case}: {err}");
    }
}

#[test]
fn nan_heights_in_memory_are_skipped_with_a_warning() {
    let xs: Vec<f64> = (0..100).map(|i| (i % 10) as f64).collect();
    let ys: Vec<f64> = (0..100).map(|i| (i / 10) as f64).collect();
    let mut zs = vec![3.0; 100];
    zs[5] = f64::NAN;
    zs[6] = f64::INFINITY;
    let m = ground::model_from_points(&xs, &ys, &zs, &CsfParams::default()).unwrap();
    assert!(
        m.warnings.iter().any(|w| w.contains("2 points")),
        "{:?}",
        m.warnings
    );
    assert!(m.ground_z.iter().all(|z| z.is_finite()));
    assert_eq!(m.classify(xs[5], ys[5], f64::NAN), PointClass::AboveGround);
    assert_eq!(m.classify(xs[1], ys[1], 3.0), PointClass::Ground);
    assert_eq!(m.classify(xs[1], ys[1], 1.0), PointClass::BelowGround);
    let all_nan = vec![f64::NAN; 100];
    assert!(ground::model_from_points(&xs, &ys, &all_nan, &CsfParams::default()).is_err());
}

#[test]
fn empty_real_files_are_clear_errors() {
    let Some(f) = shared("las_broken/no-points.las") else {
        return;
    };
    let out = common::run(["ground", "--cloud", common::arg(&f)]);
    assert_eq!(out.status.code(), Some(1));
    let err = common::stderr(&out);
    assert!(err.contains("no-points.las"), "{err}");
}

#[test]
fn autzen_las_laz_and_format_7_give_the_same_labels() {
    // Real aerial LiDAR in Oregon Lambert feet: the same 110 000 points as LAS 1.2 format 3,
    // LAZ, and LAS 1.4 format 7 must get the same labels (byte 15 vs byte 16 layouts).
    let (Some(las), Some(laz), Some(las7)) = (
        shared("las/autzen_trim.las"),
        shared("las/autzen_trim.laz"),
        shared("las/autzen_trim_7.las"),
    ) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let mut labels = Vec::new();
    for (i, f) in [las, laz, las7].iter().enumerate() {
        let out = dir.path().join(format!("g{i}.las"));
        ground_ok(f, Some(&out), &["--quiet", "--unit-m", "0.3048"]);
        labels.push(classes(&out));
    }
    assert_eq!(labels[0].len(), 110_000);
    let ground = labels[0].iter().filter(|&&c| c == 2).count() as f64 / 110_000.0;
    assert!(ground > 0.5 && ground < 0.95, "ground fraction {ground}");
    let same = |a: &[u8], b: &[u8]| a.iter().zip(b).all(|(x, y)| (*x == 2) == (*y == 2));
    assert!(same(&labels[0], &labels[1]));
    assert!(same(&labels[0], &labels[2]));
}

#[test]
fn project_synthetic_orchard_meets_the_truth_goal_with_the_refinement() {
    // `orchard synth`'s small orchard and its per-point truth (labels.bin): plain CSF leaves
    // trunk bases within the 0.5 m class threshold as ground (about 98.4 %); the refinement
    // (ground.refine_threshold_m = 0.2) takes agreement past 99 %. No apple point is ground.
    let dir = tempfile::tempdir().unwrap();
    let synth = dir.path().join("synth");
    run_ok(&[
        "--quiet",
        "synth",
        "--preset",
        "small",
        "--seed",
        "1",
        "--format",
        "las",
        "--out",
        synth.to_str().unwrap(),
    ]);
    let truth = orchard::synth::labels::read_labels(&synth.join("labels.bin")).unwrap();
    let mut agreement = Vec::new();
    for refine in ["0", "0.2"] {
        let out = dir.path().join(format!("g{refine}.las"));
        let extra = ["--quiet", "--refine-threshold", refine];
        ground_ok(&synth.join("cloud.las"), Some(&out), &extra);
        let got = classes(&out);
        assert_eq!(got.len(), truth.len());
        let agree = got
            .iter()
            .zip(&truth)
            .filter(|(g, &t)| (**g == GROUND) == orchard::synth::labels::is_on_ground(t))
            .count() as f64
            / got.len() as f64;
        let apples = got
            .iter()
            .zip(&truth)
            .filter(|(g, &t)| **g == GROUND && orchard::synth::labels::apple_id(t).is_some())
            .count();
        eprintln!("refine {refine}: agreement {agree:.4}, apple points on the ground {apples}");
        assert_eq!(apples, 0);
        agreement.push(agree);
    }
    assert!(agreement[0] >= 0.98, "{agreement:?}");
    assert!(agreement[1] >= 0.99, "{agreement:?}");
    assert!(agreement[1] > agreement[0] + 0.005, "{agreement:?}");
}

#[test]
fn ply_clouds_binary_and_ascii_are_filtered_like_their_las() {
    let dir = tempfile::tempdir().unwrap();
    let mut layout = Layout::small(5);
    layout.width_m = 20.0;
    let cloud = orchard(&layout);
    let las = dir.path().join("o.las");
    write_las(&cloud, &las, false);
    // The same points as a binary PLY (the project's writer) and as an ascii PLY.
    let (_, pts) = orchard::io::CloudReader::read_all(&las).unwrap();
    let ply = dir.path().join("o.ply");
    orchard::io::write::write_cloud(&ply, &pts, &Default::default(), false).unwrap();
    let ascii = dir.path().join("o-ascii.ply");
    {
        use std::io::Write;
        let mut f = std::io::BufWriter::new(std::fs::File::create(&ascii).unwrap());
        write!(
            f,
            "ply\nformat ascii 1.0\nelement vertex {}\nproperty double x\nproperty double y\n\
             property double z\nproperty ushort red\nproperty ushort green\nproperty ushort blue\n\
             end_header\n",
            pts.len()
        )
        .unwrap();
        for i in 0..pts.len() {
            let c = pts.rgb[i];
            writeln!(
                f,
                "{:.3} {:.3} {:.3} {} {} {}",
                pts.x[i], pts.y[i], pts.z[i], c[0], c[1], c[2]
            )
            .unwrap();
        }
    }
    let mut counts = Vec::new();
    for (i, input) in [&las, &ply, &ascii].into_iter().enumerate() {
        let st = dir.path().join(format!("s{i}.json"));
        let out = dir.path().join(format!("g{i}.las"));
        ground_ok(input, Some(&out), &["--quiet", "--stats", common::arg(&st)]);
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&st).unwrap()).unwrap();
        let ground = v["counts"]["ground"].as_u64().unwrap();
        let total = v["cloth"]["points"].as_u64().unwrap();
        assert_eq!(total, cloud.len() as u64, "{}", input.display());
        counts.push((ground, classes(&out)));
    }
    // Binary and ascii PLY hold the same millimetre values: the same labels.
    assert_eq!(counts[1].0, counts[2].0);
    let ground_las = counts[0].0 as f64;
    assert!(ground_las > 1000.0);
    for (g, cls) in &counts[1..] {
        // The PLY's grid comes from its points, the LAS's from its header: nearly the same
        // labels, ground = class 2 in the output.
        assert!(
            (*g as f64 - ground_las).abs() <= 0.001 * ground_las,
            "{g} vs {ground_las}"
        );
        assert_eq!(cls.iter().filter(|&&c| c == 2).count() as u64, *g);
    }
}

/// A PLY whose some points have a NaN or infinite coordinate is labelled without them: the
/// warning counts them and the labelled LAS and PLY hold the finite points, with their
/// coordinates (the writer used to refuse the whole output on the first such point).
#[test]
fn ply_points_with_non_finite_coordinates_are_left_out_of_the_labelled_output() {
    let dir = tempfile::tempdir().unwrap();
    let n = 40;
    let mut ply = format!("ply\nformat binary_little_endian 1.0\nelement vertex {n}\nproperty double x\nproperty double y\nproperty double z\nend_header\n").into_bytes();
    let mut finite = Vec::new();
    for i in 0..n {
        let (x, y, z) = ((i % 8) as f64, (i / 8) as f64, 0.1 * (i % 3) as f64);
        let bad = [f64::INFINITY, f64::NAN, f64::NEG_INFINITY];
        let (x, z) = match i % 10 {
            3 => (bad[i / 10 % 3], z),
            7 => (x, f64::NAN),
            _ => {
                finite.push((x, y, z));
                (x, z)
            }
        };
        for v in [x, y, z] {
            ply.extend_from_slice(&v.to_le_bytes());
        }
    }
    let input = dir.path().join("some_inf.ply");
    std::fs::write(&input, ply).unwrap();
    for out in ["labelled.las", "labelled.ply"] {
        let out = dir.path().join(out);
        let log = ground_ok(&input, Some(&out), &["--resolution", "0.5"]);
        let skipped = n - finite.len();
        assert!(
            log.contains(&format!(
                "{skipped} points with a NaN or infinite coordinate"
            )),
            "{log}"
        );
        let (_, pts) = orchard::io::CloudReader::read_all(&out).unwrap();
        let got: Vec<(f64, f64, f64)> = (0..pts.len())
            .map(|i| (pts.x[i], pts.y[i], pts.z[i]))
            .collect();
        assert_eq!(got.len(), finite.len(), "{}", out.display());
        for (g, f) in got.iter().zip(&finite) {
            assert!(
                (g.0 - f.0).abs() < 1e-3 && (g.1 - f.1).abs() < 1e-3 && (g.2 - f.2).abs() < 1e-3,
                "{g:?} vs {f:?}"
            );
        }
    }
}

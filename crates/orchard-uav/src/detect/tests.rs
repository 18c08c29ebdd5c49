use super::scene::{generate, score, SceneParams};
use super::*;

#[test]
fn overlap_fraction_known_values() {
    let c = [0.0; 3];
    assert_eq!(overlap_fraction(&c, 1.0, &[3.0, 0.0, 0.0], 1.0), 0.0);
    assert_eq!(overlap_fraction(&c, 1.0, &[0.1, 0.0, 0.0], 0.5), 1.0);
    // Equal spheres at d = r: lens volume 5πr³/12 over 4πr³/3 = 5/16.
    let f = overlap_fraction(&c, 1.0, &[1.0, 0.0, 0.0], 1.0);
    assert!((f - 5.0 / 16.0).abs() < 1e-12, "{f}");
    // Symmetric in the two spheres.
    let a = overlap_fraction(&c, 0.04, &[0.05, 0.01, 0.0], 0.03);
    let b = overlap_fraction(&[0.05, 0.01, 0.0], 0.03, &c, 0.04);
    assert!((a - b).abs() < 1e-15 && a > 0.0 && a < 1.0);
}

#[test]
fn params_are_checked() {
    let p = DetectParams::default();
    assert!(p.check().is_ok());
    let bad = |q: DetectParams, key: &str| {
        let e = q.check().unwrap_err().to_string();
        assert!(e.contains(key), "{e} should name {key}");
    };
    bad(
        DetectParams {
            passes: 0,
            ..p.clone()
        },
        "detect.passes",
    );
    bad(
        DetectParams {
            radius_min: 0.06,
            ..p.clone()
        },
        "detect.radius_min",
    );
    bad(
        DetectParams {
            max_overlap: 1.5,
            ..p.clone()
        },
        "detect.max_overlap",
    );
    bad(
        DetectParams {
            dbscan: DbscanParams {
                eps: 0.0,
                min_pts: 6,
            },
            ..p.clone()
        },
        "detect.dbscan.eps",
    );
    bad(
        DetectParams {
            ransac: RansacParams {
                threshold: -1.0,
                ..p.ransac
            },
            ..p.clone()
        },
        "detect.ransac.threshold",
    );
    bad(
        DetectParams {
            kmeans: KMeansParams {
                restarts: 0,
                ..p.kmeans
            },
            ..p.clone()
        },
        "detect.kmeans.restarts",
    );
    assert!(detect_block(&[], &DetectParams { passes: 0, ..p }, 0).is_err());
}

#[test]
fn empty_nan_and_tiny_inputs_give_zero_apples() {
    let p = DetectParams::default();
    let d = detect_block(&[], &p, 1).unwrap();
    assert!(d.apples.is_empty() && d.explained_share() == 0.0);
    let d = detect_block(&[[f64::NAN, 0.0, 0.0], [f64::INFINITY, 1.0, 1.0]], &p, 1).unwrap();
    assert_eq!(
        (d.input_points, d.invalid_points, d.apples.len()),
        (2, 2, 0)
    );
    let d = detect_block(&[[1.0, 2.0, 3.0]; 3], &p, 1).unwrap();
    assert!(d.apples.is_empty());
    let d = detect_block(&[[1.0, 2.0, 3.0]; 500], &p, 1).unwrap();
    assert!(d.apples.is_empty());
}

#[test]
fn single_clean_apple_in_utm() {
    let sp = SceneParams {
        clumps: 1,
        max_clump: 1,
        leaves: 0,
        scatter: 0,
        crabapples: 0,
        plates: 0,
        ..Default::default()
    };
    let s = generate(&sp, 5);
    let d = detect_block(&s.points, &DetectParams::default(), 9).unwrap();
    assert_eq!(d.apples.len(), 1);
    let (a, t) = (&d.apples[0], &s.apples[0]);
    assert!(
        (a.radius - t.radius).abs() < 0.004,
        "{} vs {}",
        a.radius,
        t.radius
    );
    let dist = (0..3)
        .map(|k| (a.centre[k] - t.centre[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(dist < 0.006, "centre off by {dist}");
}

#[test]
fn decoys_alone_give_no_apples() {
    // Crabapples, leaves, plates and scattered red noise, no apple: nothing to keep.
    let sp = SceneParams {
        clumps: 0,
        leaves: 60,
        crabapples: 30,
        plates: 6,
        scatter: 5000,
        ..Default::default()
    };
    for seed in 0..3 {
        let s = generate(&sp, seed);
        let d = detect_block(&s.points, &DetectParams::default(), seed).unwrap();
        assert!(
            d.apples.len() <= 1,
            "seed {seed}: {} false apples",
            d.apples.len()
        );
    }
}

#[test]
fn accuracy_on_generated_scenes() {
    let p = DetectParams::default();
    let (mut tp, mut fp, mut fn_, mut err) = (0, 0, 0, 0.0);
    for seed in 0..6u64 {
        let s = generate(&SceneParams::default(), seed);
        let d = detect_block(&s.points, &p, stable_seed(1, "scene", seed)).unwrap();
        let sc = score(&d.apples, &s.apples);
        tp += sc.true_positives;
        fp += sc.false_positives;
        fn_ += sc.false_negatives;
        err += sc.radius_mae * sc.true_positives as f64;
        assert!(
            !d.doubling.suspected,
            "seed {seed}: false doubling {:?}",
            d.doubling
        );
    }
    let precision = tp as f64 / (tp + fp) as f64;
    let recall = tp as f64 / (tp + fn_) as f64;
    let mae = err / tp as f64;
    eprintln!("scenes: tp {tp} fp {fp} fn {fn_} precision {precision:.3} recall {recall:.3} radius MAE {:.2} mm", mae * 1000.0);
    assert!(precision >= 0.9, "precision {precision}");
    assert!(recall >= 0.85, "recall {recall}");
    assert!(mae <= 0.003, "radius MAE {mae}");
}

/// Pooled scores of `params` over seeds of one scene kind.
fn pooled(
    sp: &SceneParams,
    params: &DetectParams,
    seeds: std::ops::Range<u64>,
) -> (f64, f64, f64, f64) {
    let (mut tp, mut fp, mut fn_, mut err) = (0, 0, 0, 0.0);
    for seed in seeds {
        let s = generate(sp, seed);
        let d = detect_block(&s.points, params, stable_seed(7, "scene", seed)).unwrap();
        let sc = score(&d.apples, &s.apples);
        tp += sc.true_positives;
        fp += sc.false_positives;
        fn_ += sc.false_negatives;
        err += sc.radius_mae * sc.true_positives as f64;
    }
    let p = tp as f64 / (tp + fp).max(1) as f64;
    let r = tp as f64 / (tp + fn_).max(1) as f64;
    let f1 = if p + r > 0.0 {
        2.0 * p * r / (p + r)
    } else {
        0.0
    };
    (p, r, f1, err / tp.max(1) as f64)
}

#[test]
fn accuracy_report_hard_scenes() {
    // Run with --nocapture to see the table. "paper-like" switches off our additions
    // (cap test, hypothesis window, inlier floor) to show what they buy.
    let ours = DetectParams::default();
    let paper = DetectParams {
        min_cap_angle: 0.0,
        min_flatness_ratio: 0.0,
        max_interior_share: 1.0,
        hypothesis_slack: 1e6,
        min_inliers: 4,
        ..DetectParams::default()
    };
    // (name, scene, worst acceptable radius MAE in metres)
    let kinds = [
        ("default mix", SceneParams::default(), 0.003),
        (
            "25% visible, 1 pt/cm2, 4 mm",
            SceneParams {
                cap_angle: (1.05, 1.1),
                density: (1.0, 1.2),
                noise: (0.0035, 0.004),
                ..Default::default()
            },
            0.0045,
        ),
        (
            "dense clumps of 4",
            SceneParams {
                clumps: 60,
                max_clump: 4,
                ..Default::default()
            },
            0.003,
        ),
        (
            "many decoys",
            SceneParams {
                leaves: 200,
                crabapples: 60,
                plates: 12,
                scatter: 20000,
                ..Default::default()
            },
            0.003,
        ),
    ];
    for (name, sp, max_mae) in &kinds {
        let (p, r, f1, mae) = pooled(sp, &ours, 0..4);
        let (pp, pr, pf1, pmae) = pooled(sp, &paper, 0..4);
        eprintln!(
            "{name:>28}: ours P {p:.3} R {r:.3} F1 {f1:.3} MAE {:.2} mm | paper-like P {pp:.3} R {pr:.3} F1 {pf1:.3} MAE {:.2} mm",
            mae * 1e3,
            pmae * 1e3
        );
        assert!(
            p >= 0.9 && f1 >= 0.85 && mae <= *max_mae,
            "{name}: P {p} F1 {f1} MAE {mae}"
        );
    }
}

#[test]
fn doubled_cloud_is_flagged() {
    let sp = SceneParams {
        doubling: Some([0.0, 0.03, 0.02]),
        ..Default::default()
    };
    let s = generate(&sp, 11);
    let d = detect_block(&s.points, &DetectParams::default(), 3).unwrap();
    assert!(d.doubling.suspected, "{:?}", d.doubling);
    let shift = d.doubling.shift;
    let err = ((shift[0].abs() - 0.0).powi(2)
        + (shift[1].abs() - 0.03).powi(2)
        + (shift[2].abs() - 0.02).powi(2))
    .sqrt();
    assert!(err < 0.01, "shift {shift:?}");
}

#[test]
fn same_seed_same_result_and_seed_matters_little() {
    let s = generate(&SceneParams::default(), 21);
    let p = DetectParams::default();
    let a = detect_block(&s.points, &p, 1).unwrap();
    let b = detect_block(&s.points, &p, 1).unwrap();
    assert_eq!(a, b);
    let c = detect_block(&s.points, &p, 2).unwrap();
    let diff = a.apples.len().abs_diff(c.apples.len());
    assert!(diff <= 2, "{} vs {} apples", a.apples.len(), c.apples.len());
}

#[test]
fn near_within_finds_every_sphere_a_point_query_can_count() {
    // Spheres and points in and around a few grid cells, some exactly on cell borders: each
    // point's spheres within radius + threshold (the growth's test) and at the surface (the
    // saturation test) are the same whether the grid visits all 27 cells or the few its reach
    // overlaps, and come in the same order.
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(15);
    let (threshold, radius_max) = (0.012, 0.058);
    let cell = 2.0 * radius_max + threshold;
    let spheres: Vec<Apple> = (0..300)
        .map(|i| Apple {
            centre: std::array::from_fn(|k| {
                if i % 10 == 0 && k == 0 {
                    cell * (i / 10) as f64 * 0.5
                } else {
                    rng.gen_range(-0.5..0.5)
                }
            }),
            radius: rng.gen_range(0.018..radius_max),
            pass: 1,
            inliers: 10,
            rms: 0.003,
        })
        .collect();
    let mut grid = CentreGrid::new(cell);
    for (i, a) in spheres.iter().enumerate() {
        grid.insert(&a.centre, i);
    }
    let reach = CentreGrid::point_reach(&spheres, threshold);
    assert!(reach < cell);
    let mut counted = 0;
    for j in 0..4000 {
        let p: [f64; 3] = std::array::from_fn(|k| {
            if j % 7 == 0 && k == 1 {
                cell * ((j % 5) as f64 - 2.0)
            } else {
                rng.gen_range(-0.6..0.6)
            }
        });
        let hits = |all: bool, surface: bool| {
            let mut ids = Vec::new();
            let f = |id: usize| {
                let a = &spheres[id];
                let d = ((p[0] - a.centre[0]).powi(2)
                    + (p[1] - a.centre[1]).powi(2)
                    + (p[2] - a.centre[2]).powi(2))
                .sqrt();
                let hit = if surface {
                    (d - a.radius).abs() <= threshold
                } else {
                    d <= a.radius + threshold
                };
                if hit {
                    ids.push(id);
                }
                false
            };
            if all {
                grid.near(&p, f);
            } else {
                grid.near_within(&p, reach, f);
            }
            ids
        };
        for surface in [false, true] {
            let (a, b) = (hits(true, surface), hits(false, surface));
            assert_eq!(a, b, "point {p:?}");
            counted += a.len();
        }
    }
    assert!(counted > 300, "{counted}");
}

//! Known answers of the detector on small hand-made clusters of red points: what the flights we
//! did not make hold where the evidence is weak.

use super::{detect_block, DetectParams};
use orchard_core::random::standard_normal as gauss;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const C: [f64; 3] = [363_000.0, 5_815_000.0, 37.0];

/// `n` points on the part of a sphere (centre `c`, radius `r`) whose normal has a cosine of at
/// least `min_cos` with `axis` (unit), with Gaussian noise `sd`.
fn cap(
    rng: &mut ChaCha8Rng,
    (c, r): ([f64; 3], f64),
    axis: [f64; 3],
    min_cos: f64,
    n: usize,
    sd: f64,
) -> Vec<[f64; 3]> {
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let g = [gauss(rng), gauss(rng), gauss(rng)];
        let l = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
        let d = [g[0] / l, g[1] / l, g[2] / l];
        if d[0] * axis[0] + d[1] * axis[1] + d[2] * axis[2] < min_cos {
            continue;
        }
        out.push([
            c[0] + r * d[0] + sd * gauss(rng),
            c[1] + r * d[1] + sd * gauss(rng),
            c[2] + r * d[2] + sd * gauss(rng),
        ]);
    }
    out
}

fn near(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2) <= tol * tol
}

#[test]
fn sparse_cap_of_25_points() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    // 25 points on a 40° cap of a 4 cm apple (about 1.4 points/cm²), 1.5 mm noise
    let axis = [0.0, 1.0, 0.0];
    let pts = cap(
        &mut rng,
        (C, 0.04),
        axis,
        40f64.to_radians().cos(),
        25,
        0.0015,
    );
    let d = detect_block(&pts, &DetectParams::default(), 3).unwrap();
    assert_eq!(d.apples.len(), 1, "{:?}", d.apples);
    let a = &d.apples[0];
    assert!(near(a.centre, C, 0.012), "{:?}", a.centre);
    assert!((a.radius - 0.04).abs() < 0.008, "radius {}", a.radius);
}

#[test]
fn half_yellow_apple_keeps_its_size() {
    // only the red (blushed) half passes the colour rule: a hemisphere seen from the side
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let pts = cap(&mut rng, (C, 0.038), [0.0, 1.0, 0.0], 0.0, 300, 0.002);
    let d = detect_block(&pts, &DetectParams::default(), 3).unwrap();
    assert_eq!(d.apples.len(), 1);
    let a = &d.apples[0];
    assert!((a.radius - 0.038).abs() < 0.002, "radius {}", a.radius);
    assert!(near(a.centre, C, 0.004), "{:?}", a.centre);
}

#[test]
fn wind_smeared_apple_is_one_apple() {
    // every point moved by up to ±6 mm along one direction (a 12 mm smear)
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let smear = [0.012, 0.0, 0.003];
    let axis = [0.0, 0.958, 0.287];
    let pts: Vec<[f64; 3]> = cap(&mut rng, (C, 0.04), axis, 0.2, 250, 0.0015)
        .into_iter()
        .map(|p| {
            let u = rng.gen::<f64>() - 0.5;
            [
                p[0] + u * smear[0],
                p[1] + u * smear[1],
                p[2] + u * smear[2],
            ]
        })
        .collect();
    let d = detect_block(&pts, &DetectParams::default(), 3).unwrap();
    assert_eq!(d.apples.len(), 1, "{:?}", d.apples);
    let a = &d.apples[0];
    assert!((a.radius - 0.04).abs() < 0.005, "radius {}", a.radius);
    assert!(near(a.centre, C, 0.008), "{:?}", a.centre);
}

#[test]
fn red_leaf_next_to_an_apple_is_not_an_apple() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut pts = cap(&mut rng, (C, 0.04), [0.0, 1.0, 0.0], 0.1, 250, 0.0015);
    // a flat red leaf (6 cm × 3 cm, slightly curled) 2 cm beside the apple
    let leaf = [C[0] + 0.08, C[1] + 0.02, C[2]];
    let mut n = 0;
    while n < 120 {
        let (u, v) = (rng.gen_range(-1.0..1.0f64), rng.gen_range(-1.0..1.0f64));
        if u * u + v * v > 1.0 {
            continue;
        }
        let (a, b) = (0.03 * u, 0.015 * v);
        let y = leaf[1] + 0.002 * gauss(&mut rng) + 4.0 * a * a;
        pts.push([leaf[0] + a, y, leaf[2] + b]);
        n += 1;
    }
    let d = detect_block(&pts, &DetectParams::default(), 3).unwrap();
    assert_eq!(d.apples.len(), 1, "{:?}", d.apples);
    assert!(
        near(d.apples[0].centre, C, 0.004),
        "{:?}",
        d.apples[0].centre
    );
}

#[test]
fn sparse_noisy_caps_take_the_radius_of_the_well_seen_apples() {
    // One block: 20 well-seen apples (300 points on a hemisphere, 3 mm noise) and 12 sparse,
    // noisy caps (30 points on a 45° cap, 3 mm noise), all of radius 4 cm, 30 cm apart. The
    // sparse caps' own fits scatter; the radius prior pulls them towards the block's 4 cm.
    let r = 0.04;
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut pts = Vec::new();
    let mut centres = Vec::new();
    for i in 0..32 {
        let c = [C[0] + 0.3 * i as f64, C[1], C[2]];
        if i < 20 {
            pts.extend(cap(&mut rng, (c, r), [0.0, 1.0, 0.0], 0.0, 300, 0.003));
        } else {
            pts.extend(cap(
                &mut rng,
                (c, r),
                [0.0, 1.0, 0.0],
                45f64.to_radians().cos(),
                30,
                0.003,
            ));
        }
        centres.push(c);
    }
    let sparse_error = |params: &DetectParams| {
        let d = detect_block(&pts, params, 3).unwrap();
        let errs: Vec<f64> = centres[20..]
            .iter()
            .filter_map(|c| d.apples.iter().find(|a| near(a.centre, *c, 0.03)))
            .map(|a| (a.radius - r).abs())
            .collect();
        let dense: Vec<f64> = centres[..20]
            .iter()
            .filter_map(|c| d.apples.iter().find(|a| near(a.centre, *c, 0.01)))
            .map(|a| (a.radius - r).abs())
            .collect();
        assert_eq!(dense.len(), 20, "{:?}", d.apples);
        assert!(dense.iter().all(|e| *e < 0.002), "{dense:?}");
        (
            errs.iter().sum::<f64>() / errs.len().max(1) as f64,
            errs.len(),
        )
    };
    let off = DetectParams {
        radius_prior: super::RadiusPrior {
            enabled: false,
            ..Default::default()
        },
        ..DetectParams::default()
    };
    let (e_on, n_on) = sparse_error(&DetectParams::default());
    let (e_off, n_off) = sparse_error(&off);
    assert_eq!(n_on, n_off);
    assert!(n_on >= 4, "only {n_on} sparse caps found");
    assert!(
        e_on < e_off && e_on < 0.004,
        "sparse-cap radius MAE {e_on} with the prior, {e_off} without"
    );
}

#[test]
fn red_brown_limb_beside_an_apple() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    // An apple (3.8 cm, 60° cap towards +y, 150 points, 3 mm noise) and 25 cm away the side of
    // a red-brown limb towards +y: a bark cylinder of 2.5 cm radius along x, 5 cm of it, ±75°
    // round, 150 points, 3 mm noise (what a reddish bark can leave after the colour rule).
    let axis = [0.0, 1.0, 0.0];
    let mut pts = cap(&mut rng, (C, 0.038), axis, 0.5, 150, 0.003);
    let limb = [C[0] + 0.25, C[1], C[2]];
    for _ in 0..150 {
        let x: f64 = rng.gen_range(-0.025..0.025);
        let a: f64 = rng.gen_range(-1.3..1.3f64);
        pts.push([
            limb[0] + x + 0.003 * gauss(&mut rng),
            limb[1] + 0.025 * a.cos() + 0.003 * gauss(&mut rng),
            limb[2] + 0.025 * a.sin() + 0.003 * gauss(&mut rng),
        ]);
    }
    let d = detect_block(&pts, &DetectParams::default(), 5).unwrap();
    assert_eq!(d.apples.len(), 1, "{:?}", d.apples);
    assert!(near(d.apples[0].centre, C, 0.01), "{:?}", d.apples[0]);
    assert!(d.rejected.cylinder >= 1, "{:?}", d.rejected);
    // Without the curvature test the limb is taken for an apple.
    let off = DetectParams {
        max_anisotropy: 0.0,
        ..DetectParams::default()
    };
    let d = detect_block(&pts, &off, 5).unwrap();
    assert_eq!(d.apples.len(), 2, "{:?}", d.apples);
}

#[test]
fn orange_apple_with_few_red_points_is_found_by_the_growth() {
    // an immature apple: 8 red points at the reddest spot of its cap, 120 orange (near-red)
    // points over the rest of its visible side
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let axis = [0.0, 1.0, 0.0];
    let red = cap(&mut rng, (C, 0.04), axis, 0.9, 8, 0.002);
    let orange = cap(&mut rng, (C, 0.04), axis, 0.0, 120, 0.002);
    let params = DetectParams {
        grow: super::Grow {
            enabled: true,
            ..Default::default()
        },
        ..Default::default()
    };
    assert!(detect_block(&red, &params, 3).unwrap().apples.is_empty());
    let d = super::detect_block_grown(&red, &orange, &[], &params, 3).unwrap();
    assert_eq!(d.apples.len(), 1, "{:?}", d.apples);
    let a = &d.apples[0];
    assert!(a.pass > params.passes, "pass {}", a.pass);
    assert!(near(a.centre, C, 0.006), "{:?}", a.centre);
    assert!((a.radius - 0.04).abs() < 0.004, "radius {}", a.radius);
    // orange points alone, with no red point beside them (bark, soil): nothing
    let d = super::detect_block_grown(&[], &orange, &[], &params, 3).unwrap();
    assert!(d.apples.is_empty());
    // the paper's detector (no growth) does not use them
    let off = DetectParams {
        grow: super::Grow {
            enabled: false,
            ..params.grow
        },
        ..params.clone()
    };
    assert!(super::detect_block_grown(&red, &orange, &[], &off, 3)
        .unwrap()
        .apples
        .is_empty());
}

use super::*;
use rand::{Rng, SeedableRng};

fn two_rows(seed: u64, spacing: f64, r: f64) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut pts = Vec::new();
    let mut truth = Vec::new();
    for t in 0..7 {
        for side in [1.0, -1.0] {
            let c = [1.0 + t as f64 * spacing, side * 2.0];
            truth.push(c);
            // lane-facing half arc, 60 cells
            for _ in 0..60 {
                let a = -side * std::f64::consts::FRAC_PI_2 + rng.gen_range(-1.5..1.5);
                // porous: hits reach a random depth into the crown
                let depth = (-0.06 * (1.0 - rng.gen::<f64>()).ln()).min(0.25);
                let rr = r + 0.03 - depth;
                pts.push([c[0] + rr * a.cos(), c[1] + rr * a.sin()]);
            }
        }
    }
    (pts, truth)
}

#[test]
fn lapo_dbscan_finds_every_tree_and_baselines_run() {
    let (pts, truth) = two_rows(3, 3.0, 0.6);
    let path: Vec<Pose2> = (0..50)
        .map(|k| Pose2::new(k as f64 * 0.5 - 2.0, 0.0, 0.0))
        .collect();
    for method in [TreeMethod::LapoDbscan, TreeMethod::Dbscan] {
        let p = TreeParams {
            method,
            ..Default::default()
        };
        let r = detect(&pts, &path, &p, 5).unwrap();
        assert_eq!(r.trees.len(), truth.len(), "{method}: {:?}", r.trees);
        for t in &truth {
            let best = r
                .trees
                .iter()
                .map(|d| (d.x - t[0]).hypot(d.y - t[1]))
                .fold(f64::INFINITY, f64::min);
            assert!(best < 0.1, "{method}: tree {t:?} off by {best}");
        }
        assert!(r
            .trees
            .iter()
            .all(|t| (t.side == Side::Left) == (t.y > 0.0)));
    }
    let p = TreeParams {
        method: TreeMethod::Lapo,
        ..Default::default()
    };
    let r = detect(&pts, &path, &p, 5).unwrap();
    assert!(!r.trees.is_empty());
    // same seed, same answer
    let a = detect(&pts, &path, &TreeParams::default(), 9).unwrap();
    let b = detect(&pts, &path, &TreeParams::default(), 9).unwrap();
    assert_eq!(a.trees, b.trees);
    assert!(detect(&[], &path, &TreeParams::default(), 1)
        .unwrap()
        .trees
        .is_empty());
}

#[test]
fn arc_chain_cuts_touching_crowns_and_solid_faces_are_not_trees() {
    // Crowns 1.25 m apart with radius 0.6 (5 cm gaps): one DBSCAN chain per row.
    let (pts, truth) = two_rows(6, 1.25, 0.6);
    let path: Vec<Pose2> = (0..30)
        .map(|k| Pose2::new(k as f64 * 0.5 - 2.0, 0.0, 0.0))
        .collect();
    let found = |p: &TreeParams, pts: &[[f64; 2]]| {
        let r = detect(pts, &path, p, 3).unwrap();
        let hit = truth
            .iter()
            .filter(|t| r.trees.iter().any(|d| (d.x - t[0]).hypot(d.y - t[1]) < 0.2))
            .count();
        (hit, r.trees.len())
    };
    let on = TreeParams::default();
    let (hit, n) = found(&on, &pts);
    assert!(
        hit >= truth.len() - 1 && n <= truth.len() + 1,
        "{hit} of {}, {n} detections",
        truth.len()
    );
    // A solid flat face (a fruit bin seen from the lane, 1.2 m, 1 cm noise) in the right row.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
    let mut with_bin = pts.clone();
    for k in 0..40 {
        let x = 12.0 + k as f64 * 0.03;
        with_bin.push([x, -1.4 + rng.gen_range(-0.01..0.01)]);
    }
    for k in 0..20 {
        for x in [12.0, 13.2] {
            with_bin.push([x + rng.gen_range(-0.01..0.01), -1.4 - k as f64 * 0.05]);
        }
    }
    let at_bin = |p: &TreeParams| {
        detect(&with_bin, &path, p, 3)
            .unwrap()
            .trees
            .iter()
            .filter(|d| (d.x - 12.6).abs() < 0.4 && d.y < 0.0)
            .count()
    };
    assert_eq!(at_bin(&on), 0, "the bin is a tree");
    let (hit2, _) = found(&on, &with_bin);
    assert!(hit2 >= truth.len() - 1);
    assert!(local_thickness(&with_bin[pts.len()..pts.len() + 40], 0.25) < 0.02);
}

#[test]
fn chained_crowns_defeat_plain_dbscan_not_lapo_dbscan() {
    // Crowns 1.3 m apart with radius 0.6: DBSCAN (eps 0.58) chains each row into one cluster.
    let (pts, truth) = two_rows(4, 1.35, 0.6);
    let path: Vec<Pose2> = (0..30)
        .map(|k| Pose2::new(k as f64 * 0.5 - 2.0, 0.0, 0.0))
        .collect();
    let p = TreeParams {
        merge_distance_m: 1.0,
        ..Default::default()
    };
    let lapo = detect(&pts, &path, &p, 2).unwrap();
    let db = detect(
        &pts,
        &path,
        &TreeParams {
            method: TreeMethod::Dbscan,
            ..p
        },
        2,
    )
    .unwrap();
    assert!(db.trees.len() <= 2, "dbscan found {}", db.trees.len());
    assert!(
        lapo.trees.len() >= truth.len() / 2,
        "lapo-dbscan found {}",
        lapo.trees.len()
    );
}

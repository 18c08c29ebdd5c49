use super::*;
use rand::{Rng, SeedableRng};

fn cloud(seed: u64) -> Vec<[f64; 2]> {
    // Two "rows" of arcs, like crowns seen from the lane.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut v = Vec::new();
    for t in 0..8 {
        for side in [-1.0, 1.0] {
            let c = [t as f64 * 3.0, side * 2.0];
            for _ in 0..60 {
                let a: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
                let r = 0.6 + rng.gen_range(-0.02..0.02);
                v.push([c[0] + r * a.cos(), c[1] + r * a.sin()]);
            }
        }
    }
    v
}

#[test]
fn grid_nearest_matches_the_kd_tree() {
    let target = cloud(7);
    let idx = KdIndex::new(&target);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
    let grids = [
        GridIndex::new(&target, 0.1).unwrap(),
        GridIndex::new(&target, 0.03).unwrap(),
    ];
    for k in 0..4000 {
        let grid = &grids[k % 2];
        let q = [rng.gen_range(-2.0..24.0), rng.gen_range(-3.5..3.5)];
        let (j, d2) = idx.nearest(&q).unwrap();
        match grid.nearest_within(&q, 0.3) {
            Some((g, gd2)) => {
                assert!(
                    (gd2 - d2).abs() < 1e-12,
                    "{q:?}: grid {g} {gd2}, kd {j} {d2}"
                );
                assert!(d2 <= 0.09 + 1e-12);
            }
            None => assert!(d2 > 0.09, "{q:?}: kd found {j} at {}", d2.sqrt()),
        }
    }
    let grid = GridIndex::new(&target, 0.05).unwrap();
    assert!(grid.nearest_within(&[1e3, 1e3], 0.3).is_none());
    assert!(GridIndex::new(&[], 0.1).is_none());
    assert!(GridIndex::new(&[[0.0, 0.0], [1e6, 1e6]], 0.1).is_none());
}

#[test]
fn grid_clearance_is_a_true_lower_bound() {
    // Every other point lies at least the clearance away (brute force), so a query moved by
    // less than the slack the clearance leaves keeps its answer.
    let target = cloud(11);
    let grid = GridIndex::new(&target, 0.05).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
    let mut reusable = 0;
    for _ in 0..3000 {
        let q = [rng.gen_range(-2.0..24.0), rng.gen_range(-3.5..3.5)];
        let (nn, clear) = grid.nearest_with_clearance(&q, 0.3);
        for (k, p) in target.iter().enumerate() {
            let d = squared_distance(p, &q).sqrt();
            if nn.map(|(j, _)| j) != Some(k) {
                assert!(
                    d >= clear - 1e-12,
                    "{q:?}: point {k} at {d} < clearance {clear}"
                );
            }
        }
        if nn.is_none() {
            assert!(clear >= 0.3 - 1e-12 || target.iter().all(|p| squared_distance(p, &q) > 0.09));
        }
        // A small move that the reuse test in `align` accepts gives the same answer.
        let a: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
        let m = rng.gen_range(0.0..0.01);
        let q2 = [q[0] + m * a.cos(), q[1] + m * a.sin()];
        let moved = squared_distance(&q2, &q).sqrt();
        if let Some((j, _)) = nn {
            let d2 = squared_distance(&target[j], &q2);
            if d2.sqrt() + moved + CLEARANCE_SLACK_M < clear {
                reusable += 1;
                let fresh = grid.nearest_within(&q2, 1.0).unwrap();
                assert_eq!(fresh, (j, d2), "{q2:?}");
            }
        }
    }
    assert!(
        reusable > 100,
        "only {reusable} reusable answers: the test tests little"
    );
}

#[test]
fn alignment_with_the_grid_equals_the_kd_tree() {
    // The grid path (with its reused answers) pairs exactly as a fresh kd-tree search at
    // every iteration, so both give the same pose.
    let target = cloud(3);
    let truth = Pose2::new(0.08, -0.05, 0.015);
    let inv = truth.inverse();
    let source: Vec<_> = target.iter().step_by(2).map(|p| inv.apply(*p)).collect();
    for point_to_line in [false, true] {
        let p = IcpParams {
            point_to_line,
            ..IcpParams::default()
        };
        let mut grid = Target::new(target.clone(), 0.05);
        let mut tree = Target::with_kd_tree(target.clone());
        assert!(grid.uses_grid() && !tree.uses_grid());
        let a = align(&source, &mut grid, Pose2::identity(), &p).unwrap();
        let b = align(&source, &mut tree, Pose2::identity(), &p).unwrap();
        assert!(a.iterations > 2, "{a:?}");
        assert_eq!(a.iterations, b.iterations);
        assert_eq!(a.pairs, b.pairs);
        assert!((a.pose.x - b.pose.x).abs() < 1e-12, "{a:?} {b:?}");
        assert!((a.pose.y - b.pose.y).abs() < 1e-12, "{a:?} {b:?}");
        assert!((a.pose.yaw - b.pose.yaw).abs() < 1e-12, "{a:?} {b:?}");
    }
}

#[test]
fn grid_k_nearest_match_the_kd_tree() {
    let target = cloud(5);
    let idx = KdIndex::new(&target);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(6);
    for cell in [0.02, 0.05, 0.3] {
        let grid = GridIndex::new(&target, cell).unwrap();
        for n in 0..600 {
            // Map points (as the normals ask) and free queries, inside and outside the box.
            let q = if n % 2 == 0 {
                target[rng.gen_range(0..target.len())]
            } else {
                [rng.gen_range(-4.0..26.0), rng.gen_range(-5.0..5.0)]
            };
            for k in [1, 6, 40] {
                let want = idx.nearest_n(&q, k);
                let got = grid.nearest_n(&q, k);
                assert_eq!(got.len(), want.len());
                for (g, w) in got.iter().zip(&want) {
                    assert!((g.1 - w.1).abs() < 1e-12, "{q:?} k {k}: {got:?} {want:?}");
                }
            }
        }
        assert_eq!(grid.nearest_n(&[0.0, 0.0], 0), Vec::new());
        assert_eq!(grid.nearest_n(&[0.0, 0.0], 5000).len(), target.len());
    }
}

#[test]
fn closed_form_recovers_an_exact_motion() {
    let src = cloud(1);
    let truth = Pose2::new(0.3, -0.2, 0.05);
    let dst: Vec<_> = src.iter().map(|p| truth.apply(*p)).collect();
    let est = solve_pairs(&src, &dst).unwrap();
    assert!((est.x - truth.x).abs() < 1e-9);
    assert!((est.y - truth.y).abs() < 1e-9);
    assert!((est.yaw - truth.yaw).abs() < 1e-12);
    assert!(solve_pairs(&src[..1], &dst[..1]).is_none());
    let same = vec![[1.0, 1.0]; 5];
    assert!(solve_pairs(&same, &same).is_none());
}

#[test]
fn icp_recovers_a_small_motion_with_outliers() {
    let target = cloud(2);
    let truth = Pose2::new(0.12, -0.07, 0.02);
    // source = target seen from the moved pose, plus outliers.
    let inv = truth.inverse();
    let mut source: Vec<_> = target.iter().map(|p| inv.apply(*p)).collect();
    for k in 0..40 {
        source.push([k as f64 * 0.5, 0.0]);
    }
    for mut t in [
        Target::with_kd_tree(target.clone()),
        Target::new(target.clone(), 0.05),
    ] {
        let r = align(&source, &mut t, Pose2::identity(), &IcpParams::default()).unwrap();
        assert!(r.converged, "{r:?}");
        assert!((r.pose.x - truth.x).abs() < 2e-3, "{r:?}");
        assert!((r.pose.y - truth.y).abs() < 2e-3, "{r:?}");
        assert!((r.pose.yaw - truth.yaw).abs() < 1e-3, "{r:?}");
        let far: Vec<[f64; 2]> = vec![[100.0, 100.0]; 30];
        assert!(align(&far, &mut t, Pose2::identity(), &IcpParams::default()).is_err());
    }
}

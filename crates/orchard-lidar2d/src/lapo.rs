//! Lightning Attachment Procedure Optimization (LAPO; Nematollahi, Rao and Vahidinasab, Applied
//! Soft Computing 59 (2017) 596–621), as the authors' reference implementation runs it, and its
//! use as the paper's cluster-centre search (Wang et al. 2022, §2.4, Eq. 8).
//!
//! # LAPO (our reading of the original)
//! A population of `n` *test points* (candidate solutions) is drawn uniformly in the search box.
//! Each iteration `t` of `t_max`:
//! 1. *Average point.* `X_ave` (the population mean) is evaluated; if it is better than the worst
//!    test point it replaces it.
//! 2. *Downward leader.* For each test point `i` a random other point `j ≠ i` is drawn; if `X_ave`
//!    is better than `X_j` the leader moves `X_i + rand·(X_ave − rand·X_j)`, otherwise
//!    `X_i − rand·(X_ave − rand·X_j)` (a fresh `rand` per coordinate), clipped to the box; the move
//!    is kept only if it improves `i` (the leader "attaches" only where the potential is better).
//! 3. *Upward leader.* With `S = 1 − (t/t_max)·exp(−t/t_max)`, each point moves
//!    `X_i + rand·S·(X_best − X_worst)` (again kept only if better), which shrinks the search as
//!    the iterations run out.
//!
//! The paper's garbled equations are replaced by this reading of the original paper and its
//! authors' code, with one choice of ours: LAPO runs in coordinates normalised to the unit box,
//! because its moves use absolute positions (`X_ave − rand·X_j`) and so would otherwise depend on
//! where the map's origin happens to lie.
//!
//! # Cluster centres (Eq. 8)
//! A test point is a *group* of `k` centres (2k coordinates). Its fitness is the within-cluster
//! distance `Σ_i min_j ‖p_i − c_j‖` over the points (a fixed, evenly strided subsample of at most
//! [`MAX_FITNESS_POINTS`] points, for speed). The paper runs 4 groups × 6 centres, 10 iterations;
//! all `n·k` centres of the final population are the candidates that LAPO-DBSCAN then merges and
//! confirms.

use rand::Rng;

/// At most this many points enter the Eq. 8 fitness (an even stride over the input).
pub const MAX_FITNESS_POINTS: usize = 400;

/// Minimises `f` over the box `[lb, ub]` with LAPO; returns the final population (best first)
/// and its fitness values.
pub fn minimize<R: Rng>(
    lb: &[f64],
    ub: &[f64],
    population: usize,
    iterations: usize,
    rng: &mut R,
    mut f: impl FnMut(&[f64]) -> f64,
) -> (Vec<Vec<f64>>, Vec<f64>) {
    let d = lb.len().min(ub.len());
    let n = population.max(1);
    let to_x = |u: &[f64]| -> Vec<f64> { (0..d).map(|i| lb[i] + u[i] * (ub[i] - lb[i])).collect() };
    let mut eval = |u: &[f64]| -> f64 {
        let v = f(&to_x(u));
        if v.is_finite() {
            v
        } else {
            f64::INFINITY
        }
    };
    let mut pop: Vec<Vec<f64>> = (0..n)
        .map(|_| (0..d).map(|_| rng.gen::<f64>()).collect())
        .collect();
    let mut fit: Vec<f64> = pop.iter().map(|u| eval(u)).collect();
    let tmax = iterations.max(1) as f64;
    let clip = |v: f64| v.clamp(0.0, 1.0);
    for t in 1..=iterations {
        // 1. average point replaces the worst if better.
        let ave: Vec<f64> = (0..d)
            .map(|c| pop.iter().map(|u| u[c]).sum::<f64>() / n as f64)
            .collect();
        let fave = eval(&ave);
        let worst = argmax(&fit);
        if fave < fit[worst] {
            pop[worst] = ave.clone();
            fit[worst] = fave;
        }
        let ave: Vec<f64> = (0..d)
            .map(|c| pop.iter().map(|u| u[c]).sum::<f64>() / n as f64)
            .collect();
        let fave = eval(&ave);
        // 2. downward leader.
        for i in 0..n {
            let j = if n > 1 {
                let mut j = rng.gen_range(0..n - 1);
                if j >= i {
                    j += 1;
                }
                j
            } else {
                i
            };
            let sign = if fave < fit[j] { 1.0 } else { -1.0 };
            let cand: Vec<f64> = (0..d)
                .map(|c| {
                    let r1: f64 = rng.gen();
                    let r2: f64 = rng.gen();
                    clip(pop[i][c] + sign * r1 * (ave[c] - r2 * pop[j][c]))
                })
                .collect();
            let fc = eval(&cand);
            if fc < fit[i] {
                pop[i] = cand;
                fit[i] = fc;
            }
        }
        // 3. upward leader.
        let best = argmin(&fit);
        let worst = argmax(&fit);
        let s = 1.0 - (t as f64 / tmax) * (-(t as f64) / tmax).exp();
        let (xb, xw) = (pop[best].clone(), pop[worst].clone());
        for i in 0..n {
            let cand: Vec<f64> = (0..d)
                .map(|c| {
                    let r: f64 = rng.gen();
                    clip(pop[i][c] + r * s * (xb[c] - xw[c]))
                })
                .collect();
            let fc = eval(&cand);
            if fc < fit[i] {
                pop[i] = cand;
                fit[i] = fc;
            }
        }
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| fit[a].total_cmp(&fit[b]));
    (
        order.iter().map(|&i| to_x(&pop[i])).collect(),
        order.iter().map(|&i| fit[i]).collect(),
    )
}

fn argmin(v: &[f64]) -> usize {
    (0..v.len())
        .min_by(|&a, &b| v[a].total_cmp(&v[b]))
        .unwrap_or(0)
}

fn argmax(v: &[f64]) -> usize {
    (0..v.len())
        .max_by(|&a, &b| v[a].total_cmp(&v[b]))
        .unwrap_or(0)
}

/// The within-cluster distance of Eq. 8: `Σ_i min_j ‖p_i − c_j‖`, metres.
pub fn within_cluster_distance(points: &[[f64; 2]], centres: &[[f64; 2]]) -> f64 {
    points
        .iter()
        .map(|p| {
            centres
                .iter()
                .map(|c| (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2))
                .fold(f64::INFINITY, f64::min)
                .sqrt()
        })
        .sum()
}

/// [`within_cluster_distance`] over one point set for many sets of centres, with the same
/// result to the bit: the points are held as separate x and y arrays and each point's nearest
/// squared distance is found centre by centre over all points (a loop the compiler turns into
/// vector instructions), then the square roots are summed in the points' order as before.
struct Eq8 {
    xs: Vec<f64>,
    ys: Vec<f64>,
    /// Per point, the smallest squared distance so far (m²).
    nearest: Vec<f64>,
}

impl Eq8 {
    fn new(points: &[[f64; 2]]) -> Self {
        Eq8 {
            xs: points.iter().map(|p| p[0]).collect(),
            ys: points.iter().map(|p| p[1]).collect(),
            nearest: vec![f64::INFINITY; points.len()],
        }
    }

    /// `Σ_i min_j ‖p_i − c_j‖` for the centres `(x[2j], x[2j + 1])`, metres.
    fn distance(&mut self, x: &[f64]) -> f64 {
        self.nearest.fill(f64::INFINITY);
        for c in x.chunks_exact(2) {
            let (cx, cy) = (c[0], c[1]);
            for ((m, &px), &py) in self.nearest.iter_mut().zip(&self.xs).zip(&self.ys) {
                let d = (px - cx).powi(2) + (py - cy).powi(2);
                *m = m.min(d);
            }
        }
        self.nearest.iter().map(|m| m.sqrt()).sum()
    }
}

/// LAPO over `groups` groups of `k` centres in the points' bounding box; returns all
/// `groups·k` centres of the final population (best group first). Empty input gives no centre.
pub fn search_centres<R: Rng>(
    points: &[[f64; 2]],
    groups: usize,
    k: usize,
    iterations: usize,
    rng: &mut R,
) -> Vec<[f64; 2]> {
    if points.is_empty() || k == 0 || groups == 0 {
        return Vec::new();
    }
    let stride = points.len().div_ceil(MAX_FITNESS_POINTS).max(1);
    let sample: Vec<[f64; 2]> = points.iter().step_by(stride).copied().collect();
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in points {
        for c in 0..2 {
            lo[c] = lo[c].min(p[c]);
            hi[c] = hi[c].max(p[c]);
        }
    }
    let lb: Vec<f64> = (0..2 * k).map(|i| lo[i % 2]).collect();
    let ub: Vec<f64> = (0..2 * k).map(|i| hi[i % 2]).collect();
    let mut eq8 = Eq8::new(&sample);
    let (pop, _) = minimize(&lb, &ub, groups, iterations, rng, |x| {
        eq8.distance(&x[..2 * k])
    });
    pop.iter()
        .flat_map(|x| (0..k).map(move |j| [x[2 * j], x[2 * j + 1]]))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn lapo_minimises_a_sphere_and_never_gets_worse() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let lb = vec![-5.0; 4];
        let ub = vec![10.0; 4];
        let f = |x: &[f64]| x.iter().map(|v| (v - 1.0) * (v - 1.0)).sum::<f64>();
        let (pop0, fit0) = minimize(&lb, &ub, 20, 0, &mut rng, f);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (pop, fit) = minimize(&lb, &ub, 20, 300, &mut rng, f);
        assert!(fit[0] <= fit0[0]);
        assert!(fit[0] < 1e-2, "best {} at {:?}", fit[0], pop[0]);
        assert!(fit.windows(2).all(|w| w[0] <= w[1]));
        assert!(pop.iter().flatten().all(|v| (-5.0..=10.0).contains(v)));
        assert_eq!(pop0.len(), 20);
    }

    #[test]
    fn the_vectorised_eq8_gives_the_same_bits() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let pts: Vec<[f64; 2]> = (0..397)
            .map(|_| [rng.gen::<f64>() * 21.0 - 3.0, rng.gen::<f64>() * 2.5 + 1.0])
            .collect();
        let mut eq8 = Eq8::new(&pts);
        for _ in 0..50 {
            let x: Vec<f64> = (0..12).map(|_| rng.gen::<f64>() * 20.0).collect();
            let centres: Vec<[f64; 2]> = x.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
            let want = within_cluster_distance(&pts, &centres);
            assert_eq!(eq8.distance(&x).to_bits(), want.to_bits());
        }
    }

    #[test]
    fn centre_search_is_seeded_and_improves_eq8() {
        let mut pts = Vec::new();
        for c in [[0.0, 0.0], [3.0, 0.0], [6.0, 0.0]] {
            for k in 0..30 {
                let a = k as f64 * 0.2;
                pts.push([c[0] + 0.5 * a.cos(), c[1] + 0.5 * a.sin()]);
            }
        }
        let run = |seed| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            search_centres(&pts, 4, 3, 30, &mut rng)
        };
        let a = run(1);
        assert_eq!(a, run(1));
        assert_eq!(a.len(), 12);
        let best = within_cluster_distance(&pts, &a[..3]);
        let naive = within_cluster_distance(&pts, &[[3.0, 0.0]]);
        assert!(best < naive, "{best} vs {naive}");
        assert!(search_centres(
            &[],
            4,
            6,
            10,
            &mut rand_chacha::ChaCha8Rng::seed_from_u64(1)
        )
        .is_empty());
    }
}

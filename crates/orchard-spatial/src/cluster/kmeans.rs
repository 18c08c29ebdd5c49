//! k-means clustering: Lloyd's algorithm with k-means++ seeding (Arthur & Vassilvitskii 2007).
//!
//! The apple detector uses it to cut a DBSCAN cluster of several touching apples into `k` parts
//! before each part gets its own sphere fit. We use Lloyd + k-means++ rather than R's default
//! Hartigan–Wong because:
//! - the clusters are small (a few hundred to a few thousand points) and `k` is small (2–8), so
//!   Lloyd converges in a handful of iterations and its O(n·k) step is all the cost;
//! - k-means++ seeding is O(log k)-competitive with the optimum in expectation, which removes the
//!   main weakness of plain Lloyd (bad random starts), and a few seeded restarts (keeping the one
//!   with the smallest inertia) cover the rest;
//! - it is short and easy to make exactly reproducible: every random choice comes from one
//!   `ChaCha8Rng` seeded by the caller, and ties are broken by the lowest index.
//!
//! Degenerate inputs are handled explicitly: `k = 0` or no points give an empty result; when
//! fewer than `k` distinct positions exist, fewer centres are returned (never an empty cluster,
//! never NaN).

use crate::neighbours::dist_sq;
use orchard_core::{Error, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Parameters of k-means.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KMeansParams {
    /// Maximum Lloyd iterations per restart.
    pub max_iterations: usize,
    /// Number of k-means++ restarts; the one with the smallest inertia is kept.
    pub restarts: usize,
}

impl Default for KMeansParams {
    fn default() -> Self {
        KMeansParams {
            max_iterations: 50,
            restarts: 3,
        }
    }
}

impl KMeansParams {
    /// Checks the parameters before any work starts.
    pub fn check(&self) -> Result<()> {
        if self.max_iterations == 0 {
            return Err(Error::param("kmeans.max_iterations", "must be at least 1"));
        }
        if self.restarts == 0 {
            return Err(Error::param("kmeans.restarts", "must be at least 1"));
        }
        Ok(())
    }
}

/// The result of a k-means run.
#[derive(Debug, Clone, PartialEq)]
pub struct KMeans<const K: usize> {
    /// Cluster of each point, `0..centres.len()`.
    pub labels: Vec<u32>,
    /// Cluster centres (means of their members), in the points' coordinates.
    pub centres: Vec<[f64; K]>,
    /// Sum of squared distances of points to their centre (units² of the input).
    pub inertia: f64,
    /// Lloyd iterations of the kept restart.
    pub iterations: usize,
}

/// Clusters `points` into at most `k` groups; deterministic for a given `seed`.
pub fn kmeans<const K: usize>(
    points: &[[f64; K]],
    k: usize,
    params: &KMeansParams,
    seed: u64,
) -> KMeans<K> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut best: Option<KMeans<K>> = None;
    for _ in 0..params.restarts.max(1) {
        let run = lloyd(points, k, params.max_iterations.max(1), &mut rng);
        if best.as_ref().is_none_or(|b| run.inertia < b.inertia) {
            best = Some(run);
        }
    }
    best.unwrap_or(KMeans {
        labels: Vec::new(),
        centres: Vec::new(),
        inertia: 0.0,
        iterations: 0,
    })
}

/// k-means++ seeding: first centre uniform, each next one with probability ∝ D², the squared
/// distance to the nearest chosen centre. Stops early when all remaining D² are zero.
fn seed_centres<const K: usize>(
    points: &[[f64; K]],
    k: usize,
    rng: &mut ChaCha8Rng,
) -> Vec<[f64; K]> {
    let n = points.len();
    let mut centres = Vec::with_capacity(k);
    if n == 0 || k == 0 {
        return centres;
    }
    centres.push(points[rng.gen_range(0..n)]);
    let mut d2: Vec<f64> = points.iter().map(|p| dist_sq(p, &centres[0])).collect();
    while centres.len() < k {
        let total: f64 = d2.iter().sum();
        if !(total > 0.0 && total.is_finite()) {
            break; // fewer distinct positions than k
        }
        let target = rng.gen::<f64>() * total;
        let mut acc = 0.0;
        let mut pick = None;
        for (i, &d) in d2.iter().enumerate() {
            acc += d;
            if acc >= target && d > 0.0 {
                pick = Some(i);
                break;
            }
        }
        // Rounding can leave `target` just above the final sum: take the last positive one.
        let pick = pick.or_else(|| d2.iter().rposition(|&d| d > 0.0));
        let Some(pick) = pick else { break };
        let c = points[pick];
        centres.push(c);
        for (d, p) in d2.iter_mut().zip(points) {
            let nd = dist_sq(p, &c);
            if nd < *d {
                *d = nd;
            }
        }
    }
    centres
}

fn lloyd<const K: usize>(
    points: &[[f64; K]],
    k: usize,
    max_iterations: usize,
    rng: &mut ChaCha8Rng,
) -> KMeans<K> {
    let mut centres = seed_centres(points, k, rng);
    let n = points.len();
    let mut labels = vec![0u32; n];
    let mut iterations = 0;
    if centres.is_empty() {
        return KMeans {
            labels: Vec::new(),
            centres,
            inertia: 0.0,
            iterations,
        };
    }
    let mut sums = vec![[0.0f64; K]; centres.len()];
    let mut counts = vec![0usize; centres.len()];
    loop {
        // Assignment step (ties: lowest centre index).
        let mut changed = iterations == 0;
        for (i, p) in points.iter().enumerate() {
            let mut best = 0u32;
            let mut best_d = f64::INFINITY;
            for (c, centre) in centres.iter().enumerate() {
                let d = dist_sq(p, centre);
                if d < best_d {
                    best_d = d;
                    best = c as u32;
                }
            }
            if labels[i] != best {
                changed = true;
                labels[i] = best;
            }
        }
        iterations += 1;
        if !changed || iterations > max_iterations {
            break;
        }
        // Update step.
        sums.iter_mut().for_each(|s| *s = [0.0; K]);
        counts.iter_mut().for_each(|c| *c = 0);
        for (p, &l) in points.iter().zip(&labels) {
            let s = &mut sums[l as usize];
            for k in 0..K {
                s[k] += p[k];
            }
            counts[l as usize] += 1;
        }
        for c in 0..centres.len() {
            if counts[c] > 0 {
                for k in 0..K {
                    centres[c][k] = sums[c][k] / counts[c] as f64;
                }
            }
            // An empty cluster keeps its centre; it is dropped below if it stays empty.
        }
    }
    // Drop empty clusters and renumber, so every returned centre has members.
    let mut counts = vec![0usize; centres.len()];
    for &l in &labels {
        counts[l as usize] += 1;
    }
    let mut remap = vec![u32::MAX; centres.len()];
    let mut kept = Vec::with_capacity(centres.len());
    for (c, &cnt) in counts.iter().enumerate() {
        if cnt > 0 {
            remap[c] = kept.len() as u32;
            kept.push(centres[c]);
        }
    }
    for l in labels.iter_mut() {
        *l = remap[*l as usize];
    }
    let inertia = points
        .iter()
        .zip(&labels)
        .map(|(p, &l)| dist_sq(p, &kept[l as usize]))
        .sum();
    KMeans {
        labels,
        centres: kept,
        inertia,
        iterations,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn blobs(seed: u64, centres: &[[f64; 3]], per: usize, sd: f64) -> Vec<[f64; 3]> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut out = Vec::new();
        for c in centres {
            for _ in 0..per {
                out.push(std::array::from_fn(|k| c[k] + rng.gen_range(-sd..sd)));
            }
        }
        out
    }

    #[test]
    fn separates_well_separated_blobs() {
        let centres = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ];
        for seed in 0..10 {
            let pts = blobs(seed, &centres, 50, 0.1);
            let r = kmeans(&pts, 4, &KMeansParams::default(), seed);
            assert_eq!(r.centres.len(), 4);
            // each blob's points share one label, and blobs have distinct labels
            let mut seen = std::collections::BTreeSet::new();
            for b in 0..4 {
                let l = r.labels[b * 50];
                assert!(r.labels[b * 50..(b + 1) * 50].iter().all(|&x| x == l));
                seen.insert(l);
            }
            assert_eq!(seen.len(), 4);
            // inertia equals the brute-force sum
            let brute: f64 = pts
                .iter()
                .zip(&r.labels)
                .map(|(p, &l)| dist_sq(p, &r.centres[l as usize]))
                .sum();
            assert!((brute - r.inertia).abs() < 1e-9);
        }
    }

    #[test]
    fn is_a_local_optimum() {
        // After convergence every point is nearest its own centre, and each centre is its mean.
        let pts = blobs(
            7,
            &[[0.0, 0.0, 0.0], [0.3, 0.1, 0.0], [0.1, 0.4, 0.2]],
            80,
            0.2,
        );
        let r = kmeans(
            &pts,
            3,
            &KMeansParams {
                max_iterations: 500,
                restarts: 2,
            },
            3,
        );
        for (p, &l) in pts.iter().zip(&r.labels) {
            let own = dist_sq(p, &r.centres[l as usize]);
            for c in &r.centres {
                assert!(own <= dist_sq(p, c) + 1e-12);
            }
        }
        for (c, centre) in r.centres.iter().enumerate() {
            let m: Vec<_> = pts
                .iter()
                .zip(&r.labels)
                .filter(|(_, &l)| l as usize == c)
                .collect();
            for k in 0..3 {
                let mean = m.iter().map(|(p, _)| p[k]).sum::<f64>() / m.len() as f64;
                assert!((mean - centre[k]).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn deterministic_per_seed() {
        let pts = blobs(1, &[[0.0, 0.0, 0.0], [0.2, 0.0, 0.0]], 100, 0.15);
        let a = kmeans(&pts, 3, &KMeansParams::default(), 9);
        let b = kmeans(&pts, 3, &KMeansParams::default(), 9);
        assert_eq!(a, b);
    }

    #[test]
    fn degenerate_inputs() {
        let p = KMeansParams::default();
        let empty: Vec<[f64; 3]> = vec![];
        let r = kmeans(&empty, 3, &p, 0);
        assert!(r.centres.is_empty() && r.labels.is_empty());
        let pts = vec![[1.0, 2.0, 3.0]; 10];
        let r = kmeans(&pts, 3, &p, 0);
        assert_eq!(r.centres, vec![[1.0, 2.0, 3.0]]);
        assert!(r.labels.iter().all(|&l| l == 0));
        assert_eq!(r.inertia, 0.0);
        let two = vec![[0.0; 3], [0.0; 3], [1.0, 0.0, 0.0]];
        let r = kmeans(&two, 5, &p, 0);
        assert_eq!(r.centres.len(), 2);
        let r = kmeans(&two, 0, &p, 0);
        assert!(r.centres.is_empty());
        assert!(KMeansParams {
            max_iterations: 0,
            restarts: 1
        }
        .check()
        .is_err());
        assert!(KMeansParams {
            max_iterations: 1,
            restarts: 0
        }
        .check()
        .is_err());
    }
}

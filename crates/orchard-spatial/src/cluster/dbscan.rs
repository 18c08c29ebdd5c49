//! DBSCAN (Ester et al. 1996) over any [`RadiusSearch`] index, in O(n) memory.
//!
//! Matches R's `dbscan::dbscan(x, eps, minPts, borderPoints = TRUE)`, which the UAV paper used:
//! a point is *core* when at least `min_pts` points (itself included) lie within `eps`; clusters
//! are the connected components of core points; a border point (not core, but within `eps` of a
//! core point) joins the first cluster that reaches it, scanning points in index order. Neighbour
//! lists are queried on the fly, never stored, so memory is O(n) whatever the density (Open3D's
//! precomputed lists run out of memory at a few million points). The labels do not depend on
//! the order an index returns neighbours in (a cluster is expanded completely before the next
//! starts), so the k-d tree and the grid of [`crate::neighbours`] give identical clusterings.

use super::Labels;
use crate::neighbours::{dist_sq, RadiusGrid, RadiusSearch};
use orchard_core::{Error, Result};

/// DBSCAN parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DbscanParams {
    /// Neighbourhood radius, metres.
    pub eps: f64,
    /// Minimum number of points within `eps` (the point itself included) for a core point.
    pub min_pts: usize,
}

impl Default for DbscanParams {
    fn default() -> Self {
        // Hobart et al. 2025: eps 1.5 cm, minPts 6.
        DbscanParams {
            eps: 0.015,
            min_pts: 6,
        }
    }
}

impl DbscanParams {
    /// Checks the parameters before any work starts.
    pub fn check(&self) -> Result<()> {
        if !(self.eps.is_finite() && self.eps > 0.0) {
            return Err(Error::param(
                "eps",
                format!("must be > 0, got {}", self.eps),
            ));
        }
        if self.min_pts == 0 {
            return Err(Error::param("min_pts", "must be at least 1"));
        }
        Ok(())
    }
}

/// The result of a DBSCAN run.
#[derive(Debug, Clone, PartialEq)]
pub struct Clustering {
    /// One label per input point.
    pub labels: Labels,
    /// Number of clusters; labels run from 0 to `n_clusters - 1`.
    pub n_clusters: u32,
}

impl Clustering {
    /// Point indices of each cluster, in index order.
    pub fn members(&self) -> Vec<Vec<usize>> {
        let mut out = vec![Vec::new(); self.n_clusters as usize];
        for (i, l) in self.labels.iter().enumerate() {
            if let Some(c) = l {
                out[*c as usize].push(i);
            }
        }
        out
    }
}

/// Runs DBSCAN on `points` using an index built over the same points (a
/// [`crate::index::KdIndex`], or a [`crate::neighbours::RadiusGrid`] built for `params.eps`).
pub fn dbscan<const K: usize>(
    points: &[[f64; K]],
    index: &impl RadiusSearch<K>,
    params: &DbscanParams,
) -> Clustering {
    let n = points.len();
    let mut labels: Labels = vec![None; n];
    // visited[i]: the neighbourhood of i has been examined (i is core or known non-core).
    let mut visited = vec![false; n];
    let mut n_clusters = 0u32;
    let mut queue: Vec<usize> = Vec::new();
    let mut neighbours: Vec<usize> = Vec::new();
    for start in 0..n {
        if visited[start] {
            continue;
        }
        visited[start] = true;
        neighbours.clear();
        index.for_each_within(&points[start], params.eps, |j, _| neighbours.push(j));
        if neighbours.len() < params.min_pts {
            continue; // noise for now; may become a border point later
        }
        let cluster = n_clusters;
        n_clusters += 1;
        labels[start] = Some(cluster);
        queue.clear();
        for &j in &neighbours {
            if labels[j].is_none() {
                labels[j] = Some(cluster);
                if !visited[j] {
                    queue.push(j);
                }
            }
        }
        let mut head = 0;
        while head < queue.len() {
            let p = queue[head];
            head += 1;
            if visited[p] {
                continue;
            }
            visited[p] = true;
            neighbours.clear();
            index.for_each_within(&points[p], params.eps, |j, _| neighbours.push(j));
            if neighbours.len() < params.min_pts {
                continue; // border point: keeps its label, does not expand
            }
            for &j in &neighbours {
                if labels[j].is_none() {
                    labels[j] = Some(cluster);
                    if !visited[j] {
                        queue.push(j);
                    }
                }
            }
        }
    }
    Clustering { labels, n_clusters }
}

/// DBSCAN with the same labels as [`dbscan`], computed on a grid of cells of side
/// eps/√K (Gunawan 2013; de Berg, Gunawan & Roeloffzen 2017) instead of one neighbourhood
/// query per point:
/// 1. any two points in one cell are within eps, so a cell with `min_pts` points makes all of
///    them core; a point in a sparser cell counts its neighbours in the cells up to two away
///    and stops at `min_pts`;
/// 2. the core points of a cell are all connected; two neighbouring cells join the same cluster
///    when some pair of their core points is within eps (union–find, stopping at the first
///    pair);
/// 3. clusters are numbered in order of their lowest-index core point, and a border point joins
///    the lowest-numbered cluster with a core point within eps: exactly what the point-by-point
///    expansion of [`dbscan`] produces.
///
/// Most points of a dense photogrammetric cloud never have their full neighbourhood listed,
/// which is where the point-by-point algorithm spends its time.
pub fn dbscan_cells<const K: usize>(points: &[[f64; K]], params: &DbscanParams) -> Clustering {
    let n = points.len();
    let eps_sq = params.eps * params.eps;
    let side = params.eps / (K as f64).sqrt() * (1.0 - 1e-7);
    let grid = RadiusGrid::with_cell(points, side);
    if grid.cell > side || side.is_nan() || side <= 0.0 {
        // The extent forced larger cells (kilometres of points at a tiny eps): same answer,
        // point by point.
        return dbscan(points, &RadiusGrid::new(points, params.eps), params);
    }
    let (nb_start, nb) = grid.neighbour_runs(2);
    let cells = Cells {
        grid: &grid,
        nb_start,
        nb,
        eps_sq,
        min_pts: params.min_pts,
    };
    let core = cells.core_points();
    let has_core: Vec<bool> = (0..grid.runs.len())
        .map(|r| core[cells.range(r)].contains(&true))
        .collect();

    let mut parent = cells.link_core_cells(&core, &has_core);
    let numbering = cells.number_clusters(n, &core, &has_core, &mut parent);
    let labels = cells.labels(&numbering, &core, &has_core);
    Clustering {
        labels,
        n_clusters: numbering.n_clusters,
    }
}

/// The cells of [`dbscan_cells`] with their neighbour lists (cells up to two away) and the
/// parameters every pass reads.
struct Cells<'a, const K: usize> {
    grid: &'a RadiusGrid<K>,
    nb_start: Vec<u32>,
    nb: Vec<u32>,
    eps_sq: f64,
    min_pts: usize,
}

/// Cluster numbers of [`dbscan_cells`]: grid position of each point (`u32::MAX`: not finite),
/// run of each grid position, cluster of each run holding core points.
struct Numbering {
    pos: Vec<u32>,
    run_of: Vec<u32>,
    cluster_of_run: Vec<u32>,
    n_clusters: u32,
}

/// The root of `x` in the union–find forest `parent`, halving the path on the way.
fn find(parent: &mut [u32], mut x: u32) -> u32 {
    while parent[x as usize] != x {
        parent[x as usize] = parent[parent[x as usize] as usize];
        x = parent[x as usize];
    }
    x
}

impl<const K: usize> Cells<'_, K> {
    /// The runs neighbouring run `r`.
    fn neighbours(&self, r: usize) -> &[u32] {
        &self.nb[self.nb_start[r] as usize..self.nb_start[r + 1] as usize]
    }

    /// The grid positions of run `r`'s points.
    fn range(&self, r: usize) -> std::ops::Range<usize> {
        let runs = &self.grid.runs;
        runs[r].start as usize..runs[r].end as usize
    }

    /// Pass 1: the core points, in grid order.
    fn core_points(&self) -> Vec<bool> {
        let (runs, pts) = (&self.grid.runs, &self.grid.points);
        let (eps_sq, min_pts) = (self.eps_sq, self.min_pts);
        let neighbours = |r: usize| self.neighbours(r);
        let range = |r: usize| self.range(r);
        let mut core = vec![false; pts.len()];
        for r in 0..runs.len() {
            let own = range(r);
            if own.len() >= min_pts {
                core[own].fill(true);
                continue;
            }
            for j in own.clone() {
                let mut count = own.len();
                'count: for &q in neighbours(r) {
                    for i in range(q as usize) {
                        if dist_sq(&pts[j], &pts[i]) <= eps_sq {
                            count += 1;
                            if count >= min_pts {
                                break 'count;
                            }
                        }
                    }
                }
                core[j] = count >= min_pts;
            }
        }
        core
    }

    /// Pass 2: links the cells of core points that have a pair within eps; returns the
    /// union–find forest over runs.
    fn link_core_cells(&self, core: &[bool], has_core: &[bool]) -> Vec<u32> {
        let (runs, pts) = (&self.grid.runs, &self.grid.points);
        let eps_sq = self.eps_sq;
        let neighbours = |r: usize| self.neighbours(r);
        let range = |r: usize| self.range(r);
        let mut parent: Vec<u32> = (0..runs.len() as u32).collect();
        for r in 0..runs.len() {
            if !has_core[r] {
                continue;
            }
            for &q in neighbours(r) {
                let q = q as usize;
                if q < r || !has_core[q] {
                    continue;
                }
                let (a, b) = (find(&mut parent, r as u32), find(&mut parent, q as u32));
                if a == b {
                    continue;
                }
                let linked = range(r).filter(|&i| core[i]).any(|i| {
                    range(q)
                        .filter(|&j| core[j])
                        .any(|j| dist_sq(&pts[i], &pts[j]) <= eps_sq)
                });
                if linked {
                    parent[a.max(b) as usize] = a.min(b);
                }
            }
        }
        parent
    }

    /// Pass 3: cluster numbers in order of each cluster's lowest-index core point.
    fn number_clusters(
        &self,
        n: usize,
        core: &[bool],
        has_core: &[bool],
        parent: &mut [u32],
    ) -> Numbering {
        let (runs, pts) = (&self.grid.runs, &self.grid.points);
        let mut pos = vec![u32::MAX; n];
        let mut run_of = vec![0u32; pts.len()];
        for (r, run) in runs.iter().enumerate() {
            for j in run.start as usize..run.end as usize {
                pos[self.grid.order[j] as usize] = j as u32;
                run_of[j] = r as u32;
            }
        }
        let mut cluster_of_root = vec![u32::MAX; runs.len()];
        let mut n_clusters = 0u32;
        for &j in &pos {
            if j != u32::MAX && core[j as usize] {
                let root = find(parent, run_of[j as usize]) as usize;
                if cluster_of_root[root] == u32::MAX {
                    cluster_of_root[root] = n_clusters;
                    n_clusters += 1;
                }
            }
        }
        let mut cluster_of_run = vec![u32::MAX; runs.len()];
        for r in 0..runs.len() {
            if has_core[r] {
                cluster_of_run[r] = cluster_of_root[find(parent, r as u32) as usize];
            }
        }
        Numbering {
            pos,
            run_of,
            cluster_of_run,
            n_clusters,
        }
    }

    /// Pass 4: labels; a border point takes the lowest-numbered cluster with a core point
    /// within eps.
    fn labels(&self, numbering: &Numbering, core: &[bool], has_core: &[bool]) -> Labels {
        let pts = &self.grid.points;
        let eps_sq = self.eps_sq;
        let neighbours = |r: usize| self.neighbours(r);
        let range = |r: usize| self.range(r);
        let (pos, run_of, cluster_of_run) =
            (&numbering.pos, &numbering.run_of, &numbering.cluster_of_run);
        let n = pos.len();
        let mut labels: Labels = vec![None; n];
        let mut candidates: Vec<(u32, u32)> = Vec::new();
        for (i, &j) in pos.iter().enumerate() {
            if j == u32::MAX {
                continue; // not finite: noise
            }
            let j = j as usize;
            let r = run_of[j] as usize;
            if core[j] {
                labels[i] = Some(cluster_of_run[r]);
                continue;
            }
            candidates.clear();
            for q in std::iter::once(r as u32).chain(neighbours(r).iter().copied()) {
                if has_core[q as usize] {
                    candidates.push((cluster_of_run[q as usize], q));
                }
            }
            candidates.sort_unstable();
            labels[i] = candidates
                .iter()
                .find(|&&(_, q)| {
                    range(q as usize).any(|k| core[k] && dist_sq(&pts[j], &pts[k]) <= eps_sq)
                })
                .map(|&(c, _)| c);
        }
        labels
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::index::KdIndex;
    use crate::neighbours::RadiusGrid;
    use rand::{Rng, SeedableRng};

    /// O(n²) reference: core points and the connected components of core points. Border
    /// points may legitimately join any adjacent cluster, so the test checks that they join
    /// one that has a core point within eps.
    fn brute_force(points: &[[f64; 3]], eps: f64, min_pts: usize) -> (Vec<bool>, Vec<usize>) {
        let n = points.len();
        let d = |a: &[f64; 3], b: &[f64; 3]| -> f64 {
            a.iter().zip(b).map(|(p, q)| (p - q) * (p - q)).sum::<f64>()
        };
        let nb: Vec<Vec<usize>> = (0..n)
            .map(|i| {
                (0..n)
                    .filter(|&j| d(&points[i], &points[j]) <= eps * eps)
                    .collect()
            })
            .collect();
        let core: Vec<bool> = nb.iter().map(|v| v.len() >= min_pts).collect();
        // union-find over cores
        let mut parent: Vec<usize> = (0..n).collect();
        fn find(p: &mut [usize], i: usize) -> usize {
            let mut r = i;
            while p[r] != r {
                r = p[r];
            }
            p[i] = r;
            r
        }
        for i in 0..n {
            if !core[i] {
                continue;
            }
            for &j in &nb[i] {
                if core[j] {
                    let (a, b) = (find(&mut parent, i), find(&mut parent, j));
                    parent[a] = b;
                }
            }
        }
        let roots = (0..n).map(|i| find(&mut parent, i)).collect();
        (core, roots)
    }

    #[test]
    fn agrees_with_brute_force_on_random_sets() {
        for seed in 0..20u64 {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let n = rng.gen_range(1..400);
            let mut pts: Vec<[f64; 3]> = Vec::new();
            // a few blobs plus uniform noise
            for _ in 0..n {
                if rng.gen_bool(0.7) {
                    let c = rng.gen_range(0..4) as f64 * 0.1;
                    pts.push([
                        c + rng.gen_range(-0.02..0.02),
                        rng.gen_range(-0.02..0.02),
                        rng.gen_range(-0.02..0.02),
                    ]);
                } else {
                    pts.push([
                        rng.gen_range(-0.1..0.5),
                        rng.gen_range(-0.1..0.1),
                        rng.gen_range(-0.1..0.1),
                    ]);
                }
            }
            let params = DbscanParams {
                eps: rng.gen_range(0.005..0.03),
                min_pts: rng.gen_range(1..10),
            };
            let idx = KdIndex::new(&pts);
            let got = dbscan(&pts, &idx, &params);
            let grid = RadiusGrid::new(&pts, params.eps);
            assert_eq!(dbscan(&pts, &grid, &params), got, "grid and tree disagree");
            assert_eq!(
                dbscan_cells(&pts, &params),
                got,
                "cells and points disagree"
            );
            let (core, roots) = brute_force(&pts, params.eps, params.min_pts);
            let d2 = |a: &[f64; 3], b: &[f64; 3]| -> f64 {
                a.iter().zip(b).map(|(p, q)| (p - q) * (p - q)).sum::<f64>()
            };
            for i in 0..pts.len() {
                for j in 0..pts.len() {
                    if core[i] && core[j] {
                        // same component <=> same label
                        assert_eq!(
                            roots[i] == roots[j],
                            got.labels[i] == got.labels[j],
                            "seed {seed}: cores {i},{j}"
                        );
                    }
                }
                if core[i] {
                    assert!(got.labels[i].is_some());
                } else {
                    // border iff some core within eps; its cluster has such a core
                    let near_cores: Vec<usize> = (0..pts.len())
                        .filter(|&j| core[j] && d2(&pts[i], &pts[j]) <= params.eps * params.eps)
                        .collect();
                    match got.labels[i] {
                        None => assert!(near_cores.is_empty(), "seed {seed}: border {i} lost"),
                        Some(l) => assert!(near_cores.iter().any(|&j| got.labels[j] == Some(l))),
                    }
                }
            }
            // every cluster has at least one core
            let mut has_core = vec![false; got.n_clusters as usize];
            for i in 0..pts.len() {
                if core[i] {
                    has_core[got.labels[i].unwrap() as usize] = true;
                }
            }
            assert!(has_core.iter().all(|&c| c));
        }
    }

    #[test]
    fn cell_dbscan_labels_equal_point_dbscan_in_2d_and_3d() {
        // Dense blobs (many cells with ≥ min_pts points), chains along cell borders, exact
        // duplicates and sparse noise, with border points between touching clusters.
        for seed in 0..12u64 {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(100 + seed);
            let eps = rng.gen_range(0.008..0.03);
            let params = DbscanParams {
                eps,
                min_pts: rng.gen_range(1..12),
            };
            let mut p3: Vec<[f64; 3]> = Vec::new();
            for b in 0..6 {
                let c = [b as f64 * 0.05, (b % 2) as f64 * 0.03, 0.0];
                let spread = rng.gen_range(0.005..0.04);
                for _ in 0..rng.gen_range(50..600) {
                    p3.push(std::array::from_fn(|k| {
                        c[k] + rng.gen_range(-spread..spread)
                    }));
                }
            }
            for i in 0..200 {
                p3.push([i as f64 * eps * 0.9, 0.1, 0.1]);
                p3.push([
                    rng.gen_range(-0.1..0.4),
                    rng.gen_range(-0.1..0.2),
                    rng.gen_range(-0.1..0.1),
                ]);
            }
            for i in 0..100 {
                p3.push(p3[i * 3]);
            }
            let want = dbscan(&p3, &KdIndex::new(&p3), &params);
            assert_eq!(dbscan_cells(&p3, &params), want, "3D seed {seed}");
            let p2: Vec<[f64; 2]> = p3.iter().map(|p| [p[0], p[1] + p[2]]).collect();
            let want = dbscan(&p2, &KdIndex::new(&p2), &params);
            assert_eq!(dbscan_cells(&p2, &params), want, "2D seed {seed}");
        }
    }

    #[test]
    fn cell_dbscan_edge_cases() {
        let p = DbscanParams {
            eps: 0.1,
            min_pts: 2,
        };
        let empty: Vec<[f64; 3]> = vec![];
        assert_eq!(dbscan_cells(&empty, &p).n_clusters, 0);
        let same = vec![[0.0; 3]; 10];
        let c = dbscan_cells(&same, &p);
        assert_eq!(c.n_clusters, 1);
        assert!(c.labels.iter().all(|l| *l == Some(0)));
        // NaN is noise; a huge extent falls back to the point-by-point search
        let odd = vec![
            [0.0; 3],
            [0.05, 0.0, 0.0],
            [f64::NAN, 0.0, 0.0],
            [1e9, 0.0, 0.0],
        ];
        let c = dbscan_cells(&odd, &p);
        assert_eq!(c.labels, vec![Some(0), Some(0), None, None]);
        assert_eq!(c, dbscan(&odd, &KdIndex::new(&odd), &p));
    }

    #[test]
    fn edge_cases() {
        let p = DbscanParams {
            eps: 0.1,
            min_pts: 2,
        };
        let empty: Vec<[f64; 3]> = vec![];
        let c = dbscan(&empty, &KdIndex::new(&empty), &p);
        assert_eq!(c.n_clusters, 0);
        let same = vec![[0.0; 3]; 10];
        let c = dbscan(&same, &KdIndex::new(&same), &p);
        assert_eq!(c.n_clusters, 1);
        assert!(c.labels.iter().all(|l| *l == Some(0)));
        let one = vec![[0.0; 3]];
        let c = dbscan(&one, &KdIndex::new(&one), &p);
        assert_eq!(c.labels, vec![None]);
        assert!(DbscanParams {
            eps: 0.0,
            min_pts: 6
        }
        .check()
        .is_err());
        assert!(DbscanParams {
            eps: 0.01,
            min_pts: 0
        }
        .check()
        .is_err());
    }
}

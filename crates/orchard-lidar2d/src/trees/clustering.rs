//! The window clusterings: LAPO-DBSCAN (steps 1–6 of [`super`]) and the paper's two
//! baselines, plain DBSCAN and LAPO alone. Each returns the member lists of its clusters.

use super::{lapo, mean, TreeParams};
use orchard_spatial::cluster::dbscan::{dbscan_cells, DbscanParams};
use orchard_spatial::index::KdIndex;
use orchard_spatial::neighbours::{RadiusGrid, RadiusSearch};

/// Number of `pts` within `radius` (inclusive) of `q`, from a [`RadiusGrid`] built for that
/// radius: the same points as the k-d tree's radius query (orchard-spatial's `neighbours`
/// guarantees it), in a fraction of its time for the Eps/MinPts test of the candidates.
fn count_within(grid: &RadiusGrid<2>, q: &[f64; 2], radius: f64) -> usize {
    let mut n = 0;
    grid.for_each_within(q, radius, |_, _| n += 1);
    n
}

/// Merges centres closer than `d` to their midpoint, closest pair first.
fn merge_centres(mut c: Vec<[f64; 2]>, d: f64) -> Vec<[f64; 2]> {
    loop {
        let mut best: Option<(f64, usize, usize)> = None;
        for i in 0..c.len() {
            for j in i + 1..c.len() {
                let dd = (c[i][0] - c[j][0]).hypot(c[i][1] - c[j][1]);
                if dd < d && best.is_none_or(|b| dd < b.0) {
                    best = Some((dd, i, j));
                }
            }
        }
        match best {
            Some((_, i, j)) => {
                let m = [(c[i][0] + c[j][0]) / 2.0, (c[i][1] + c[j][1]) / 2.0];
                c[i] = m;
                c.swap_remove(j);
            }
            None => return c,
        }
    }
}

/// Points of `pts` grouped by their nearest centre.
fn assign(pts: &[[f64; 2]], centres: &[[f64; 2]]) -> Vec<Vec<usize>> {
    let idx = KdIndex::new(centres);
    let mut cells = vec![Vec::new(); centres.len()];
    for (i, p) in pts.iter().enumerate() {
        if let Some((c, _)) = idx.nearest(p) {
            cells[c].push(i);
        }
    }
    cells
}

/// LAPO-DBSCAN on one window: member lists of the final clusters.
pub fn lapo_dbscan<R: rand::Rng>(
    pts: &[[f64; 2]],
    params: &TreeParams,
    rng: &mut R,
) -> Vec<Vec<usize>> {
    let index = RadiusGrid::new(pts, params.eps_m);
    let db = DbscanParams {
        eps: params.eps_m,
        min_pts: params.min_pts,
    };
    let mut centres =
        lapo::search_centres(pts, params.groups, params.centres, params.iterations, rng);
    let mut members: Vec<Vec<usize>> = Vec::new();
    for _round in 0..params.max_rounds {
        centres = merge_centres(centres, params.merge_distance_m);
        centres.retain(|c| count_within(&index, c, params.eps_m) >= params.min_pts);
        if centres.is_empty() {
            members.clear();
            break;
        }
        let cells = assign(pts, &centres);
        let mut new_centres = Vec::new();
        let mut new_members = Vec::new();
        for cell in cells {
            if cell.len() < params.min_pts {
                continue;
            }
            let sub: Vec<[f64; 2]> = cell.iter().map(|&i| pts[i]).collect();
            let cl = dbscan_cells(&sub, &db);
            for m in cl.members() {
                if m.len() < params.min_pts {
                    continue;
                }
                let global: Vec<usize> = m.iter().map(|&i| cell[i]).collect();
                let cp: Vec<[f64; 2]> = global.iter().map(|&i| pts[i]).collect();
                new_centres.push(mean(&cp));
                new_members.push(global);
            }
        }
        let stable = new_centres.len() == centres.len()
            && new_centres.iter().all(|c| {
                centres
                    .iter()
                    .any(|o| (o[0] - c[0]).hypot(o[1] - c[1]) < 0.01)
            });
        centres = new_centres;
        members = new_members;
        if stable {
            break;
        }
    }
    // Clusters whose centres ended closer than the merge distance are one tree.
    merge_member_sets(pts, members, params.merge_distance_m)
}

/// Joins member lists whose centres (means) are closer than `d`, first such pair first, until
/// none are.
fn merge_member_sets(pts: &[[f64; 2]], mut members: Vec<Vec<usize>>, d: f64) -> Vec<Vec<usize>> {
    loop {
        let centres: Vec<[f64; 2]> = members
            .iter()
            .map(|m| mean(&m.iter().map(|&i| pts[i]).collect::<Vec<_>>()))
            .collect();
        let mut pair = None;
        'outer: for i in 0..centres.len() {
            for j in i + 1..centres.len() {
                if (centres[i][0] - centres[j][0]).hypot(centres[i][1] - centres[j][1]) < d {
                    pair = Some((i, j));
                    break 'outer;
                }
            }
        }
        match pair {
            Some((i, j)) => {
                let mj = members.swap_remove(j);
                members[i].extend(mj);
                members[i].sort_unstable();
                members[i].dedup();
            }
            None => return members,
        }
    }
}

/// Baseline: DBSCAN clusters of the window.
pub fn plain_dbscan(pts: &[[f64; 2]], params: &TreeParams) -> Vec<Vec<usize>> {
    dbscan_cells(
        pts,
        &DbscanParams {
            eps: params.eps_m,
            min_pts: params.min_pts,
        },
    )
    .members()
}

/// Baseline: LAPO centres, merged and Eps/MinPts-tested; each keeps the points nearest to it
/// within a merge distance.
pub fn lapo_only<R: rand::Rng>(
    pts: &[[f64; 2]],
    params: &TreeParams,
    rng: &mut R,
) -> Vec<Vec<usize>> {
    let index = KdIndex::new(pts);
    let mut centres =
        lapo::search_centres(pts, params.groups, params.centres, params.iterations, rng);
    centres = merge_centres(centres, params.merge_distance_m);
    centres.retain(|c| index.count_within(c, params.eps_m) >= params.min_pts);
    if centres.is_empty() {
        return Vec::new();
    }
    assign(pts, &centres)
        .into_iter()
        .zip(&centres)
        .map(|(cell, c)| {
            cell.into_iter()
                .filter(|&i| (pts[i][0] - c[0]).hypot(pts[i][1] - c[1]) <= params.merge_distance_m)
                .collect::<Vec<usize>>()
        })
        .filter(|m| m.len() >= params.min_pts)
        .collect()
}

//! Trees over a run of several alleys, and the rows numbered across the field.
//!
//! - **Per alley.** Each map point goes to the alley whose path passes nearest
//!   ([`super::super::alleys`]; the turns' positions are left out, so a headland takes no
//!   points of its own), and each alley's points are searched as a one-alley run in that
//!   alley's row frame (x along its direction of travel, origin at its first pose), with its
//!   own seed. Left and right are relative to that alley's travel.
//! - **Each tree once.** A row between two alleys is seen from both, once from each side: two
//!   trees of different alleys whose centres lie closer than half the sum of their radii are one
//!   tree (closest pairs first, one to one; two neighbours of one row stand at least about the sum
//!   of their radii apart). The tree takes the mean of the two centres and radii (the two
//!   one-sided fits err towards opposite alleys) and the sum of their points.
//! - **Rows** ([`number_rows`]). The trees of one alley and side form a row piece; pieces that
//!   share a tree, or lie within [`SAME_ROW_M`] of each other across the first alley's
//!   direction (median offsets), are one row. Rows are numbered from 1 by that offset, from the
//!   first alley's left towards its right.

use super::{AlleyTrees, Side, Tree, TreeParams, TreeResult};
use crate::alleys::Alley;
use crate::direction::thin_path;
use crate::Pose2;
use orchard_core::Result;
use orchard_spatial::index::KdIndex;

/// Row pieces whose median offsets across the rows differ by less than this are one row, metres.
pub const SAME_ROW_M: f64 = 1.0;

/// Detects the trees of a run over `alleys` (at least two) of `path`: map and path in the first
/// scan's frame, trees and objects returned in it.
pub(super) fn detect_alleys(
    map: &[[f64; 2]],
    path: &[Pose2],
    alleys: &[Alley],
    params: &TreeParams,
    seed: u64,
) -> Result<TreeResult> {
    // Every alley's thinned positions, labelled, for the nearest-alley assignment.
    let mut pos = Vec::new();
    let mut label = Vec::new();
    for (a, al) in alleys.iter().enumerate() {
        let (p, _, _) = thin_path(&path[al.first..=al.last]);
        label.extend(std::iter::repeat_n(a, p.len()));
        pos.extend(p);
    }
    let index = KdIndex::new(&pos);
    let mut points: Vec<Vec<[f64; 2]>> = vec![Vec::new(); alleys.len()];
    for p in map {
        if let Some((k, _)) = index.nearest(p) {
            points[label[k]].push(*p);
        }
    }
    let mut result = TreeResult::default();
    // (alley, side, tree) of every alley's trees, first scan's frame.
    let mut found: Vec<(usize, Side, Tree)> = Vec::new();
    for (a, al) in alleys.iter().enumerate() {
        let o = path[al.first];
        let row = Pose2::new(o.x, o.y, al.heading_rad);
        let to_row = row.inverse();
        let map_row: Vec<[f64; 2]> = points[a].iter().map(|p| to_row.apply(*p)).collect();
        let path_row: Vec<Pose2> = path[al.first..=al.last]
            .iter()
            .map(|p| to_row.compose(p))
            .collect();
        let alley_seed = if a == 0 {
            seed
        } else {
            crate::mix_seed(seed, 0xa11e_0000 + a as u64)
        };
        let r = super::detect_in_row_frame(&map_row, &path_row, params, alley_seed)?;
        for t in r.trees {
            let [x, y] = row.apply([t.x, t.y]);
            found.push((a, t.side, Tree { x, y, ..t }));
        }
        for ob in r.objects {
            let [x, y] = row.apply([ob.x, ob.y]);
            result.objects.push(super::RejectedObject { x, y, ..ob });
        }
        result.crown_radii_m.extend(r.crown_radii_m);
    }
    let (trees, members) = merge_across(&found, alleys.len());
    result.trees = trees;
    result.alleys = alleys
        .iter()
        .zip(members)
        .map(|(al, trees)| AlleyTrees { alley: *al, trees })
        .collect();
    let frame = Pose2::new(path[0].x, path[0].y, alleys[0].heading_rad);
    number_rows(&mut result.trees, &result.alleys, &frame);
    sort_by_row(&mut result, &frame);
    for (i, o) in result.objects.iter_mut().enumerate() {
        o.id = i + 1;
    }
    result.rejected = result.objects.len();
    Ok(result)
}

/// One tree per tree: pairs of trees of different alleys closer than half the sum of their
/// radii are joined (closest first). Returns the trees and, per alley, its trees (index, side
/// as that alley sees it).
fn merge_across(
    found: &[(usize, Side, Tree)],
    n_alleys: usize,
) -> (Vec<Tree>, Vec<Vec<(usize, Side)>>) {
    let mut pairs = Vec::new();
    for (i, (ai, _, ti)) in found.iter().enumerate() {
        for (j, (aj, _, tj)) in found.iter().enumerate().skip(i + 1) {
            let d = (ti.x - tj.x).hypot(ti.y - tj.y);
            if ai != aj && d < 0.5 * (ti.radius_m + tj.radius_m) {
                pairs.push((d, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut partner: Vec<Option<usize>> = vec![None; found.len()];
    for (_, i, j) in pairs {
        if partner[i].is_none() && partner[j].is_none() {
            partner[i] = Some(j);
            partner[j] = Some(i);
        }
    }
    let mut trees = Vec::new();
    let mut members = vec![Vec::new(); n_alleys];
    for (i, (a, side, t)) in found.iter().enumerate() {
        match partner[i] {
            Some(j) if j < i => continue,
            Some(j) => {
                let (b, side_b, u) = &found[j];
                let k = trees.len();
                trees.push(Tree {
                    x: 0.5 * (t.x + u.x),
                    y: 0.5 * (t.y + u.y),
                    radius_m: 0.5 * (t.radius_m + u.radius_m),
                    points: t.points + u.points,
                    ..*t
                });
                members[*a].push((k, *side));
                members[*b].push((k, *side_b));
            }
            None => {
                members[*a].push((trees.len(), *side));
                trees.push(*t);
            }
        }
    }
    (trees, members)
}

/// Numbers the rows across the field (see the module doc): `frame` is the first alley's row
/// frame (as a transform into the first scan's frame), whose y grows to the first alley's left.
pub(super) fn number_rows(trees: &mut [Tree], alleys: &[AlleyTrees], frame: &Pose2) {
    let to = frame.inverse();
    let offset = |t: &Tree| to.apply([t.x, t.y])[1];
    // Row pieces: (alley, side) → trees.
    let mut pieces: Vec<Vec<usize>> = Vec::new();
    let mut piece_of_tree: Vec<Vec<usize>> = vec![Vec::new(); trees.len()];
    for at in alleys {
        for side in [Side::Left, Side::Right] {
            let members: Vec<usize> = at
                .trees
                .iter()
                .filter(|(_, s)| *s == side)
                .map(|(k, _)| *k)
                .collect();
            if members.is_empty() {
                continue;
            }
            for &k in &members {
                piece_of_tree[k].push(pieces.len());
            }
            pieces.push(members);
        }
    }
    let median = |ks: &[usize]| {
        let mut v: Vec<f64> = ks.iter().map(|&k| offset(&trees[k])).collect();
        v.sort_by(|a, b| a.total_cmp(b));
        v[v.len() / 2]
    };
    let med: Vec<f64> = pieces.iter().map(|p| median(p)).collect();
    let mut parent: Vec<usize> = (0..pieces.len()).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let join = |parent: &mut Vec<usize>, a: usize, b: usize| {
        let (ra, rb) = (root(parent, a), root(parent, b));
        if ra != rb {
            parent[ra.max(rb)] = ra.min(rb);
        }
    };
    for ps in &piece_of_tree {
        for w in ps.windows(2) {
            join(&mut parent, w[0], w[1]);
        }
    }
    for i in 0..pieces.len() {
        for j in i + 1..pieces.len() {
            if (med[i] - med[j]).abs() < SAME_ROW_M {
                join(&mut parent, i, j);
            }
        }
    }
    // Each row's trees and median offset, numbered from the left.
    let mut rows: Vec<(f64, Vec<usize>)> = Vec::new();
    let mut row_of_root = vec![usize::MAX; pieces.len()];
    for (i, piece) in pieces.iter().enumerate() {
        let r = root(&mut parent, i);
        if row_of_root[r] == usize::MAX {
            row_of_root[r] = rows.len();
            rows.push((0.0, Vec::new()));
        }
        rows[row_of_root[r]].1.extend(piece);
    }
    for r in &mut rows {
        r.1.sort_unstable();
        r.1.dedup();
        r.0 = median(&r.1);
    }
    rows.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (n, (_, ks)) in rows.iter().enumerate() {
        for &k in ks {
            trees[k].row = n + 1;
        }
    }
}

/// Orders the trees by row, then along the first alley's direction, and gives them their ids
/// (the alleys' lists follow).
fn sort_by_row(result: &mut TreeResult, frame: &Pose2) {
    let to = frame.inverse();
    let mut order: Vec<usize> = (0..result.trees.len()).collect();
    let key = |t: &Tree| (t.row, to.apply([t.x, t.y])[0]);
    order.sort_by(|&a, &b| {
        let (ka, kb) = (key(&result.trees[a]), key(&result.trees[b]));
        ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
    });
    let mut new_of = vec![0; order.len()];
    for (n, &k) in order.iter().enumerate() {
        new_of[k] = n;
    }
    let mut trees: Vec<Tree> = order.iter().map(|&k| result.trees[k]).collect();
    for (i, t) in trees.iter_mut().enumerate() {
        t.id = i + 1;
    }
    result.trees = trees;
    for at in &mut result.alleys {
        for m in &mut at.trees {
            m.0 = new_of[m.0];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tree(x: f64, y: f64) -> Tree {
        Tree {
            id: 0,
            side: Side::Left,
            x,
            y,
            radius_m: 0.6,
            points: 10,
            row: 0,
        }
    }

    #[test]
    fn a_row_seen_from_two_alleys_is_one_row_of_single_trees() {
        // Alley 1 along +x at y = 0, alley 2 back along −x at y = −4; rows at y = 2, −2, −6.
        let mut found = Vec::new();
        for k in 0..5 {
            let x = 3.0 * k as f64;
            found.push((0, Side::Left, tree(x, 2.0)));
            found.push((0, Side::Right, tree(x + 0.05, -2.1)));
            found.push((1, Side::Right, tree(x - 0.05, -1.9)));
            found.push((1, Side::Left, tree(x, -6.0)));
        }
        let (mut trees, members) = merge_across(&found, 2);
        assert_eq!(trees.len(), 15, "the middle row once");
        let alleys: Vec<AlleyTrees> = members
            .into_iter()
            .map(|trees| AlleyTrees {
                alley: Alley {
                    first: 0,
                    last: 0,
                    heading_rad: 0.0,
                },
                trees,
            })
            .collect();
        number_rows(&mut trees, &alleys, &Pose2::identity());
        for t in &trees {
            let expect = match t.y {
                y if y > 0.0 => 1,
                y if y > -4.0 => 2,
                _ => 3,
            };
            assert_eq!(t.row, expect, "{t:?}");
            if t.row == 2 {
                assert!((t.y + 2.0).abs() < 1e-9, "the mean of both views: {t:?}");
            }
        }
    }
}

//! The doubled-cloud diagnostic: the most common shift between accepted spheres of similar
//! radius, counted in distinct kept apples.

use super::{Doubling, DoublingParams};
use orchard_spatial::index::KdIndex;

/// An accepted candidate sphere for the doubled-cloud diagnostic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DoublingSphere {
    /// Centre, metres (any common frame).
    pub centre: [f64; 3],
    /// Radius, metres.
    pub radius: f64,
    /// The kept apple it stands for: itself when kept, else the kept apple that deleted it.
    pub owner: usize,
}

/// The doubled-cloud diagnostic over accepted spheres; `kept` is the number of kept apples.
///
/// Agreement is counted in distinct owners (kept apples), not in pairs, so one apple fitted
/// several times (with its remnants deleted by the overlap rule) cannot fake a common shift.
pub fn doubling(spheres: &[DoublingSphere], kept: usize, p: &DoublingParams) -> Doubling {
    let mut res = Doubling {
        spheres: spheres.len(),
        ..Default::default()
    };
    if spheres.len() < 2 || kept == 0 {
        return res;
    }
    let centres: Vec<[f64; 3]> = spheres.iter().map(|s| s.centre).collect();
    let index = KdIndex::new(&centres);
    let mut shifts: Vec<[f64; 3]> = Vec::new();
    let mut owners: Vec<[usize; 2]> = Vec::new();
    let mut near = Vec::new();
    for (i, a) in spheres.iter().enumerate() {
        near.clear();
        index.for_each_within(&a.centre, p.max_shift, |j, d_sq| {
            if j > i && d_sq >= p.min_shift * p.min_shift {
                near.push(j);
            }
        });
        near.sort_unstable();
        for &j in &near {
            let b = &spheres[j];
            if (a.radius - b.radius).abs() <= p.radius_tolerance * a.radius.max(b.radius) {
                shifts.push([
                    b.centre[0] - a.centre[0],
                    b.centre[1] - a.centre[1],
                    b.centre[2] - a.centre[2],
                ]);
                owners.push([a.owner, b.owner]);
            }
        }
    }
    if shifts.is_empty() {
        return res;
    }
    // For each shift, the distinct owners of the pairs whose shift (or its negation) agrees.
    let np = shifts.len();
    let mut both = shifts.clone();
    both.extend(shifts.iter().map(|s| [-s[0], -s[1], -s[2]]));
    let sindex = KdIndex::new(&both);
    let mut best = (0usize, 0usize, 0usize); // (owners, pairs, shift index)
    let mut who: Vec<usize> = Vec::new();
    for (i, s) in shifts.iter().enumerate() {
        who.clear();
        let mut pairs = 0;
        sindex.for_each_within(s, p.tolerance, |j, _| {
            pairs += 1;
            who.extend_from_slice(&owners[j % np]);
        });
        who.sort_unstable();
        who.dedup();
        if who.len() > best.0 {
            best = (who.len(), pairs, i);
        }
    }
    res.pairs = best.1;
    res.shift = shifts[best.2];
    res.paired_share = (best.0 as f64 / kept as f64).min(1.0);
    res.suspected = res.pairs >= p.min_pairs && res.paired_share >= p.warn_share;
    res
}

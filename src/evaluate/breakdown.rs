//! Where the misses and the false positives are: recall by class of true apple (visible
//! fraction, red points, wind smear) and false positives by what lies under them.
//!
//! A false positive (a detection matched to no yield apple) is put down to the first of: an
//! apple already matched by another detection within max(r, 2 cm) + 2 cm (`duplicate`); a
//! non-yield apple within max(r, 2 cm) (its `tree_kind`, e.g. `guard`); a distractor within
//! max(size, 2 cm) + 2 cm (its `kind`, e.g. `fallen_apple`); otherwise `unexplained`.

use super::{DetectedApple, Truth};
use orchard_spatial::index::KdIndex;
use serde::Serialize;
use std::collections::BTreeMap;

/// Recall over one class of true apples.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClassRecall {
    /// What the classes divide by (`visible_fraction`, `n_red_points`, `wind_blurred`).
    pub group: String,
    /// The class, e.g. `0.25-0.40`.
    pub class: String,
    /// True apples in the class.
    pub apples: usize,
    /// Of them, matched by a detection.
    pub found: usize,
    /// found / apples (None for an empty class).
    pub recall: Option<f64>,
}

/// False positives by what lies under them (see the module docs).
pub type FalsePositives = BTreeMap<String, usize>;

fn class_of(edges: &[f64], v: f64) -> usize {
    edges
        .iter()
        .take_while(|&&e| v >= e)
        .count()
        .saturating_sub(1)
}

fn classes(
    group: &str,
    edges: &[f64],
    values: &[(f64, bool)],
    fmt: fn(f64) -> String,
) -> Vec<ClassRecall> {
    let mut n = vec![(0usize, 0usize); edges.len()];
    for &(v, found) in values {
        let c = class_of(edges, v);
        n[c].0 += 1;
        n[c].1 += usize::from(found);
    }
    n.iter()
        .enumerate()
        .map(|(i, &(apples, found))| ClassRecall {
            group: group.to_string(),
            class: match edges.get(i + 1) {
                Some(hi) => format!("{}-{}", fmt(edges[i]), fmt(*hi)),
                None => format!(">={}", fmt(edges[i])),
            },
            apples,
            found,
            recall: (apples > 0).then(|| found as f64 / apples as f64),
        })
        .collect()
}

/// Recall by visible fraction (always), by red points and by wind smear (when the truth has
/// those columns); `found[t]` says whether yield apple `t` was matched.
pub fn recall_by_class(truth: &Truth, found: &[bool]) -> Vec<ClassRecall> {
    let vis: Vec<(f64, bool)> = truth
        .apples
        .iter()
        .zip(found)
        .map(|(a, &f)| (a.visible_fraction, f))
        .collect();
    let mut out = classes("visible_fraction", &[0.0, 0.25, 0.4, 0.6, 0.8], &vis, |v| {
        format!("{v:.2}")
    });
    let seen = |t: usize| truth.apples[t].visible_fraction >= 0.25;
    let red: Vec<(f64, bool)> = (0..truth.apples.len())
        .filter(|&t| seen(t))
        .filter_map(|t| Some((truth.extras.get(t)?.n_red_points? as f64, found[t])))
        .collect();
    if !red.is_empty() {
        out.extend(classes(
            "n_red_points (>= 25 % seen)",
            &[0.0, 20.0, 40.0, 80.0],
            &red,
            |v| format!("{v:.0}"),
        ));
    }
    let wind: Vec<(f64, bool)> = (0..truth.apples.len())
        .filter(|&t| seen(t))
        .filter_map(|t| {
            Some((
                f64::from(u8::from(truth.extras.get(t)?.wind_blurred?)),
                found[t],
            ))
        })
        .collect();
    if !wind.is_empty() {
        let mut w = classes("wind_blurred (>= 25 % seen)", &[0.0, 1.0], &wind, |v| {
            format!("{v:.0}")
        });
        w[0].class = "no".into();
        w[1].class = "yes".into();
        out.extend(w);
    }
    out
}

/// Centres and an index over them, for "the nearest one within its tolerance" queries.
struct Near {
    index: Option<KdIndex<3>>,
    tol: Vec<f64>,
}

impl Near {
    fn new(centres: Vec<[f64; 3]>, tol: Vec<f64>) -> Near {
        let index = (!centres.is_empty()).then(|| KdIndex::new(&centres));
        Near { index, tol }
    }

    /// The nearest centre within its own tolerance of `q`.
    fn find(&self, q: [f64; 3]) -> Option<usize> {
        let index = self.index.as_ref()?;
        let reach = self.tol.iter().copied().fold(0.0, f64::max);
        let mut best: Option<(f64, usize)> = None;
        index.for_each_within(&q, reach, |i, d2| {
            if d2 <= self.tol[i].powi(2) && best.is_none_or(|(b, _)| d2 < b) {
                best = Some((d2, i));
            }
        });
        best.map(|(_, i)| i)
    }
}

/// The false positives among `detected` (those not in `matched`) by what lies under them.
pub fn false_positives(
    truth: &Truth,
    detected: &[DetectedApple],
    matched: &[bool],
) -> FalsePositives {
    let yields = Near::new(
        truth.apples.iter().map(|a| [a.x, a.y, a.z]).collect(),
        truth
            .apples
            .iter()
            .map(|a| a.radius_m.max(0.02) + 0.02)
            .collect(),
    );
    let others = Near::new(
        truth
            .non_yield
            .iter()
            .map(|a| [a.apple.x, a.apple.y, a.apple.z])
            .collect(),
        truth
            .non_yield
            .iter()
            .map(|a| a.apple.radius_m.max(0.02))
            .collect(),
    );
    let distractors = Near::new(
        truth.distractors.iter().map(|d| [d.x, d.y, d.z]).collect(),
        truth
            .distractors
            .iter()
            .map(|d| d.size_m.max(0.02) + 0.02)
            .collect(),
    );
    let mut out = FalsePositives::new();
    for (_, det) in detected.iter().enumerate().filter(|(d, _)| !matched[*d]) {
        let q = [det.x, det.y, det.z];
        let kind = if yields.find(q).is_some() {
            "duplicate".to_string()
        } else if let Some(i) = others.find(q) {
            format!("{} apple", truth.non_yield[i].kind)
        } else if let Some(i) = distractors.find(q) {
            truth.distractors[i].kind.clone()
        } else {
            "unexplained".to_string()
        };
        *out.entry(kind).or_insert(0) += 1;
    }
    out
}

//! Why the block masses disagree with the seen crop: each block's detected mass split into its
//! parts, and the radius error of the matched apples by class.
//!
//! Per block (masses are 4/3·π·r³ × the cultivar's density as the truth implies it, see
//! [`super::evaluate`]):
//! - A, `seen_matched_kg`: detections matched to apples ≥ 25 % seen, at their detected radii;
//! - A*, `seen_matched_true_kg`: the same apples at their true mass;
//! - B, `weak_matched_kg`: detections matched to apples < 25 % seen (they count in the block
//!   mass, not in the seen crop);
//! - C, `false_positive_kg`: detections matched to no yield apple;
//! - D, `seen_missed_kg`: true mass of the apples ≥ 25 % seen that no detection matched.
//!
//! A + B + C is the detections' mass; A* + D is the seen crop (up to the harvest's per-apple
//! density scatter). The R² of the line seen-crop mass ~ x for x rebuilt from some of the parts
//! says which part makes the blocks disagree: e.g. `true_radii` (A* + B + C) far above
//! `detections` (A + B + C) puts it on the radius of the seen apples.

use super::{fit, DetectedApple, Truth};
use serde::Serialize;
use std::collections::HashMap;

/// One block's detected mass in parts, kg (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BlockMassParts {
    /// Block id.
    pub block_id: String,
    /// A: detections matched to apples ≥ 25 % seen, at the detected radii, kg.
    pub seen_matched_kg: f64,
    /// A*: those apples' true mass, kg.
    pub seen_matched_true_kg: f64,
    /// B: detections matched to apples < 25 % seen, kg.
    pub weak_matched_kg: f64,
    /// C: detections matched to no yield apple, kg.
    pub false_positive_kg: f64,
    /// D: true mass of the apples ≥ 25 % seen that were missed, kg.
    pub seen_missed_kg: f64,
}

/// R² (line seen-crop mass ~ x, over blocks) of x rebuilt from parts (None below 3 blocks).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MassPartsR2 {
    /// A + B + C: the detections' mass.
    pub detections: Option<f64>,
    /// A* + B + C: the matched seen apples at their true radii.
    pub true_radii: Option<f64>,
    /// A + B: without the false positives.
    pub no_false_positives: Option<f64>,
    /// A + C: without the detections of apples < 25 % seen.
    pub no_weakly_seen: Option<f64>,
    /// A: the matched seen apples only.
    pub seen_matched_only: Option<f64>,
    /// A + B + C + D: with the missed seen apples added at their true mass.
    pub misses_added: Option<f64>,
}

/// The block-mass breakdown of an evaluation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MassParts {
    /// Per block, in the order of the harvest.
    pub blocks: Vec<BlockMassParts>,
    /// R² of the rebuilt block masses against the seen crop.
    pub r2_vs_visible25: MassPartsR2,
}

/// Radius error of the matched apples over one class of true apple.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClassRadius {
    /// What the classes divide by (`visible_fraction`, `n_red_points`, `wind_blurred`).
    pub group: String,
    /// The class, e.g. `0.25-0.40`.
    pub class: String,
    /// Matched apples in the class.
    pub matched: usize,
    /// Mean (r_detected − r_true), metres (None for an empty class).
    pub bias_m: Option<f64>,
    /// Mean |r_detected − r_true|, metres (None for an empty class).
    pub mae_m: Option<f64>,
}

/// The parts of every harvest block's detected mass; `pairs` are (detection, truth) matches and
/// `density(block)` the block's cultivar density, kg/m³.
pub fn mass_parts(
    truth: &Truth,
    detected: &[DetectedApple],
    pairs: &[(usize, usize)],
    density: &dyn Fn(&str) -> f64,
) -> MassParts {
    let index: HashMap<&str, usize> = truth
        .harvest
        .iter()
        .enumerate()
        .map(|(i, h)| (h.block_id.as_str(), i))
        .collect();
    let mut blocks: Vec<BlockMassParts> = truth
        .harvest
        .iter()
        .map(|h| BlockMassParts {
            block_id: h.block_id.clone(),
            seen_matched_kg: 0.0,
            seen_matched_true_kg: 0.0,
            weak_matched_kg: 0.0,
            false_positive_kg: 0.0,
            seen_missed_kg: 0.0,
        })
        .collect();
    let mass = |d: &DetectedApple| {
        4.0 / 3.0 * std::f64::consts::PI * d.radius_m.powi(3) * density(&d.block_id)
    };
    let mut match_of = vec![None; detected.len()];
    let mut found = vec![false; truth.apples.len()];
    for &(d, t) in pairs {
        match_of[d] = Some(t);
        found[t] = true;
    }
    for (d, det) in detected.iter().enumerate() {
        let Some(&b) = index.get(det.block_id.as_str()) else {
            continue;
        };
        let p = &mut blocks[b];
        match match_of[d] {
            Some(t) if truth.apples[t].visible_fraction >= 0.25 => {
                p.seen_matched_kg += mass(det);
                p.seen_matched_true_kg += truth.apples[t].mass_kg;
            }
            Some(_) => p.weak_matched_kg += mass(det),
            None => p.false_positive_kg += mass(det),
        }
    }
    for (t, a) in truth.apples.iter().enumerate() {
        if !found[t] && a.visible_fraction >= 0.25 {
            if let Some(&b) = index.get(a.block_id.as_str()) {
                blocks[b].seen_missed_kg += a.mass_kg;
            }
        }
    }
    let seen: Vec<f64> = truth.harvest.iter().map(|h| h.mass_visible25_kg).collect();
    let r2 = |f: &dyn Fn(&BlockMassParts) -> f64| {
        fit(&blocks.iter().map(f).collect::<Vec<f64>>(), &seen).r2_linear
    };
    let r2_vs_visible25 = MassPartsR2 {
        detections: r2(&|p| p.seen_matched_kg + p.weak_matched_kg + p.false_positive_kg),
        true_radii: r2(&|p| p.seen_matched_true_kg + p.weak_matched_kg + p.false_positive_kg),
        no_false_positives: r2(&|p| p.seen_matched_kg + p.weak_matched_kg),
        no_weakly_seen: r2(&|p| p.seen_matched_kg + p.false_positive_kg),
        seen_matched_only: r2(&|p| p.seen_matched_kg),
        misses_added: r2(&|p| {
            p.seen_matched_kg + p.weak_matched_kg + p.false_positive_kg + p.seen_missed_kg
        }),
    };
    MassParts {
        blocks,
        r2_vs_visible25,
    }
}

fn class_radius(
    group: &str,
    edges: &[f64],
    values: &[(f64, f64)],
    fmt: fn(f64) -> String,
) -> Vec<ClassRadius> {
    let mut acc = vec![(0usize, 0.0f64, 0.0f64); edges.len()];
    for &(v, err) in values {
        let c = edges
            .iter()
            .take_while(|&&e| v >= e)
            .count()
            .saturating_sub(1);
        acc[c].0 += 1;
        acc[c].1 += err;
        acc[c].2 += err.abs();
    }
    acc.iter()
        .enumerate()
        .map(|(i, &(n, s, a))| ClassRadius {
            group: group.to_string(),
            class: match edges.get(i + 1) {
                Some(hi) => format!("{}-{}", fmt(edges[i]), fmt(*hi)),
                None => format!(">={}", fmt(edges[i])),
            },
            matched: n,
            bias_m: (n > 0).then(|| s / n as f64),
            mae_m: (n > 0).then(|| a / n as f64),
        })
        .collect()
}

/// Radius error of the matched apples by visible fraction (always), and of the matched apples
/// ≥ 25 % seen by red points and by wind smear (when the truth has those columns).
pub fn radius_by_class(
    truth: &Truth,
    detected: &[DetectedApple],
    pairs: &[(usize, usize)],
) -> Vec<ClassRadius> {
    let err = |d: usize, t: usize| detected[d].radius_m - truth.apples[t].radius_m;
    let vis: Vec<(f64, f64)> = pairs
        .iter()
        .map(|&(d, t)| (truth.apples[t].visible_fraction, err(d, t)))
        .collect();
    let mut out = class_radius("visible_fraction", &[0.0, 0.1, 0.25, 0.4, 0.6], &vis, |v| {
        format!("{v:.2}")
    });
    let seen: Vec<(usize, usize)> = pairs
        .iter()
        .copied()
        .filter(|&(_, t)| truth.apples[t].visible_fraction >= 0.25)
        .collect();
    let red: Vec<(f64, f64)> = seen
        .iter()
        .filter_map(|&(d, t)| Some((truth.extras.get(t)?.n_red_points? as f64, err(d, t))))
        .collect();
    if !red.is_empty() {
        out.extend(class_radius(
            "n_red_points (>= 25 % seen)",
            &[0.0, 20.0, 40.0, 80.0, 160.0],
            &red,
            |v| format!("{v:.0}"),
        ));
    }
    let wind: Vec<(f64, f64)> = seen
        .iter()
        .filter_map(|&(d, t)| {
            Some((
                f64::from(u8::from(truth.extras.get(t)?.wind_blurred?)),
                err(d, t),
            ))
        })
        .collect();
    if !wind.is_empty() {
        let mut w = class_radius("wind_blurred (>= 25 % seen)", &[0.0, 1.0], &wind, |v| {
            format!("{v:.0}")
        });
        w[0].class = "no".into();
        w[1].class = "yes".into();
        out.extend(w);
    }
    out
}

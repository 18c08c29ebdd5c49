//! Scoring detected apples against a synthetic orchard's truth (`orchard evaluate`).
//!
//! # Matching
//! One-to-one, distance-sorted greedy: every (detection, true apple) pair whose centre distance
//! is ≤ max(true radius, 2 cm) is a candidate; candidates are taken in increasing distance (ties
//! by detection then truth index) and a pair is kept when neither side is matched yet. Greedy is
//! optimal here in practice: true apples do not overlap, so a detection rarely has two candidates
//! within one apple radius; it is deterministic and O(n log n).
//!
//! # Metrics
//! - All apples: TP = matched pairs, FP = unmatched detections, FN = unmatched true apples;
//!   precision, recall, F1.
//! - Apples with visible_fraction ≥ 0.25: TP = detections matched to such apples; FP = unmatched
//!   detections; detections matched to less visible apples count neither way (finding them is
//!   neither required nor wrong); FN = such apples left unmatched.
//! - Radius MAE and bias (detected − true) and centre error over matched pairs, metres.
//! - Per block: detected count and mass against the harvest (all apples, and the visible ≥ 25 %
//!   part): R² of the least-squares line truth ~ estimate (what the paper reports), R² against the
//!   identity line (1 − SS_res/SS_tot with residual truth − estimate), RMSE and relative bias
//!   (Σ estimate − Σ truth) / Σ truth. Values that cannot be computed (fewer than 3 blocks for the
//!   line, no spread) are `None`, never NaN.
//!
//! Estimates per block come from `blocks.csv` (block_id, apples, mass_kg) when given; otherwise
//! counts are the detections per block_id and masses Σ 4/3·π·r³ × the cultivar's density as the
//! truth implies it (mean of mass / volume over the cultivar's true apples).

use orchard_core::Result;
use orchard_spatial::index::KdIndex;
use orchard_synth::{HarvestRow, TruthApple};
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

mod breakdown;
mod mass_parts;
mod truth;

pub use breakdown::{ClassRecall, FalsePositives};
pub use mass_parts::{BlockMassParts, ClassRadius, MassParts, MassPartsR2};
use truth::Table;
pub use truth::{AppleExtra, Distractor, NonYieldApple};

/// An orchard's truth: its yield apples, per-block harvest, and what else some truths hold.
#[derive(Debug, Clone, PartialEq)]
pub struct Truth {
    /// The folder it was read from.
    pub dir: PathBuf,
    /// Every true apple that is yield (on a block's own trees).
    pub apples: Vec<TruthApple>,
    /// Harvest per block.
    pub harvest: Vec<HarvestRow>,
    /// Extra facts per yield apple (same order as `apples`; may be empty).
    pub extras: Vec<AppleExtra>,
    /// Apples on trees that are not yield (guard trees, pollinators).
    pub non_yield: Vec<NonYieldApple>,
    /// Red things that are not apples on trees (`truth_distractors.csv`), when given.
    pub distractors: Vec<Distractor>,
    /// What was inferred while reading (e.g. masses from volume × density).
    pub notes: Vec<String>,
}

/// A detected apple (a row of the detector's `apples.csv`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DetectedApple {
    /// Detector's id.
    pub apple_id: String,
    /// Block id.
    pub block_id: String,
    /// Centre, world coordinates, metres.
    pub x: f64,
    /// Centre northing.
    pub y: f64,
    /// Centre height.
    pub z: f64,
    /// Radius, metres.
    pub radius_m: f64,
}

/// A block estimate (a row of the detector's `blocks.csv`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BlockEstimate {
    /// Block id.
    pub block_id: String,
    /// Estimated number of apples.
    pub apples: f64,
    /// Estimated mass, kg.
    pub mass_kg: f64,
}

/// Detection scores over one set of true apples.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Scores {
    /// True positives.
    pub tp: usize,
    /// False positives.
    pub fp: usize,
    /// False negatives.
    pub fn_: usize,
    /// TP / (TP + FP); None without detections.
    pub precision: Option<f64>,
    /// TP / (TP + FN); None without true apples.
    pub recall: Option<f64>,
    /// Harmonic mean of precision and recall.
    pub f1: Option<f64>,
}

impl Scores {
    fn new(tp: usize, fp: usize, fn_: usize) -> Self {
        let precision = ratio(tp as f64, (tp + fp) as f64);
        let recall = ratio(tp as f64, (tp + fn_) as f64);
        let f1 = match (precision, recall) {
            (Some(p), Some(r)) if p + r > 0.0 => Some(2.0 * p * r / (p + r)),
            (Some(_), Some(_)) => Some(0.0),
            _ => None,
        };
        Scores {
            tp,
            fp,
            fn_,
            precision,
            recall,
            f1,
        }
    }
}

fn ratio(a: f64, b: f64) -> Option<f64> {
    (b > 0.0).then(|| a / b)
}

/// Agreement of per-block estimates with per-block truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Fit {
    /// Number of blocks.
    pub n: usize,
    /// R² of the least-squares line truth ~ estimate (None below 3 blocks or without spread).
    pub r2_linear: Option<f64>,
    /// Slope of that line.
    pub slope: Option<f64>,
    /// Intercept of that line.
    pub intercept: Option<f64>,
    /// R² against the identity line (None without spread in the truth).
    pub r2_identity: Option<f64>,
    /// Root-mean-square error (estimate − truth).
    pub rmse: Option<f64>,
    /// (Σ estimate − Σ truth) / Σ truth.
    pub relative_bias: Option<f64>,
}

/// Fits estimates `x` against truth `y` (same order).
pub fn fit(x: &[f64], y: &[f64]) -> Fit {
    let n = x.len().min(y.len());
    let (x, y) = (&x[..n], &y[..n]);
    if n == 0 {
        return Fit {
            n,
            r2_linear: None,
            slope: None,
            intercept: None,
            r2_identity: None,
            rmse: None,
            relative_bias: None,
        };
    }
    let nf = n as f64;
    let mx = x.iter().sum::<f64>() / nf;
    let my = y.iter().sum::<f64>() / nf;
    let sxx: f64 = x.iter().map(|v| (v - mx).powi(2)).sum();
    let syy: f64 = y.iter().map(|v| (v - my).powi(2)).sum();
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let tiny = 1e-12 * (1.0 + my.abs()).powi(2) * nf;
    let (r2_linear, slope, intercept) = if n >= 3 && sxx > tiny && syy > tiny {
        let b = sxy / sxx;
        (
            Some((sxy * sxy / (sxx * syy)).clamp(0.0, 1.0)),
            Some(b),
            Some(my - b * mx),
        )
    } else {
        (None, None, None)
    };
    let ss_res: f64 = x.iter().zip(y).map(|(a, b)| (b - a).powi(2)).sum();
    let r2_identity = (syy > tiny).then(|| 1.0 - ss_res / syy);
    let sum_y: f64 = y.iter().sum();
    let sum_x: f64 = x.iter().sum();
    Fit {
        n,
        r2_linear,
        slope,
        intercept,
        r2_identity,
        rmse: Some((ss_res / nf).sqrt()),
        relative_bias: (sum_y.abs() > 0.0).then(|| (sum_x - sum_y) / sum_y),
    }
}

/// One block's line of the evaluation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BlockEval {
    /// Block id.
    pub block_id: String,
    /// True apples (harvest).
    pub truth_apples: u64,
    /// True apples with ≥ 25 % visible.
    pub truth_visible25: u64,
    /// Harvest mass, kg.
    pub truth_mass_kg: f64,
    /// Mass of the visible ≥ 25 % apples, kg.
    pub truth_mass_visible25_kg: f64,
    /// Estimated apples.
    pub est_apples: f64,
    /// Estimated mass, kg.
    pub est_mass_kg: f64,
    /// Detections in this block matched to a true apple.
    pub matched: usize,
}

/// The whole evaluation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Evaluation {
    /// True apples.
    pub truth_apples: usize,
    /// Detections.
    pub detections: usize,
    /// Scores over all apples.
    pub all: Scores,
    /// Scores over apples with visible_fraction ≥ 0.25.
    pub visible25: Scores,
    /// Mean |r_detected − r_true| over matches, metres.
    pub radius_mae_m: Option<f64>,
    /// Mean (r_detected − r_true), metres.
    pub radius_bias_m: Option<f64>,
    /// Mean centre distance over matches, metres.
    pub centre_error_mean_m: Option<f64>,
    /// Median centre distance over matches, metres.
    pub centre_error_median_m: Option<f64>,
    /// Where block estimates came from: "blocks.csv" or "apples.csv".
    pub estimate_source: String,
    /// Per block.
    pub blocks: Vec<BlockEval>,
    /// Estimated counts vs harvest counts.
    pub count_vs_harvest: Fit,
    /// Estimated mass vs harvest mass.
    pub mass_vs_harvest: Fit,
    /// Estimated counts vs visible ≥ 25 % counts.
    pub count_vs_visible25: Fit,
    /// Estimated mass vs visible ≥ 25 % mass.
    pub mass_vs_visible25: Fit,
    /// Recall by class of true apple (visible fraction; red points and wind smear when known).
    pub recall_by_class: Vec<ClassRecall>,
    /// False positives by what lies under them (duplicate, non-yield apple, distractor kind,
    /// unexplained).
    pub false_positives_by_kind: FalsePositives,
    /// Radius error of the matched apples by class of true apple (visible fraction; red points
    /// and wind smear when known).
    pub radius_by_class: Vec<ClassRadius>,
    /// Each block's detected mass in parts (matched seen apples, weakly seen ones, false
    /// positives, misses) and the R² against the seen crop of masses rebuilt from them.
    pub mass_parts: MassParts,
    /// What was inferred while reading the truth.
    pub notes: Vec<String>,
    /// Problems worth a user's attention (e.g. no detection matches any true apple).
    pub warnings: Vec<String>,
}

/// Matches detections to truth (see the module docs); returns (detection, truth) index pairs.
pub fn match_apples(truth: &[TruthApple], detected: &[DetectedApple]) -> Vec<(usize, usize)> {
    if truth.is_empty() || detected.is_empty() {
        return Vec::new();
    }
    let centres: Vec<[f64; 3]> = truth.iter().map(|a| [a.x, a.y, a.z]).collect();
    let r_max = truth.iter().map(|a| a.radius_m).fold(0.02f64, f64::max);
    let index = KdIndex::new(&centres);
    let mut cand: Vec<(f64, usize, usize)> = Vec::new();
    for (di, d) in detected.iter().enumerate() {
        let q = [d.x, d.y, d.z];
        index.for_each_within(&q, r_max, |ti, dist_sq| {
            let tol = truth[ti].radius_m.max(0.02);
            if dist_sq <= tol * tol {
                cand.push((dist_sq.sqrt(), di, ti));
            }
        });
    }
    cand.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut det_used = vec![false; detected.len()];
    let mut tru_used = vec![false; truth.len()];
    let mut pairs = Vec::new();
    for (_, di, ti) in cand {
        if !det_used[di] && !tru_used[ti] {
            det_used[di] = true;
            tru_used[ti] = true;
            pairs.push((di, ti));
        }
    }
    pairs.sort_unstable();
    pairs
}

/// Scores `detected` (and optional block estimates) against `truth`.
pub fn evaluate(
    truth: &Truth,
    detected: &[DetectedApple],
    blocks: Option<&[BlockEstimate]>,
) -> Evaluation {
    let pairs = match_apples(&truth.apples, detected);
    let n_vis = truth
        .apples
        .iter()
        .filter(|a| a.visible_fraction >= 0.25)
        .count();
    let tp = pairs.len();
    let all = Scores::new(tp, detected.len() - tp, truth.apples.len() - tp);
    let tp_v = pairs
        .iter()
        .filter(|&&(_, t)| truth.apples[t].visible_fraction >= 0.25)
        .count();
    let visible25 = Scores::new(tp_v, detected.len() - tp, n_vis - tp_v);
    let mut rad_err = Vec::with_capacity(tp);
    let mut centre = Vec::with_capacity(tp);
    for &(d, t) in &pairs {
        let (a, b) = (&detected[d], &truth.apples[t]);
        rad_err.push(a.radius_m - b.radius_m);
        centre.push(((a.x - b.x).powi(2) + (a.y - b.y).powi(2) + (a.z - b.z).powi(2)).sqrt());
    }
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let abs: Vec<f64> = rad_err.iter().map(|e| e.abs()).collect();
    centre.sort_by(f64::total_cmp);
    let median = (!centre.is_empty()).then(|| {
        let m = centre.len() / 2;
        if centre.len() % 2 == 1 {
            centre[m]
        } else {
            0.5 * (centre[m - 1] + centre[m])
        }
    });

    let (block_rows, source) = block_evaluations(truth, detected, blocks, &pairs);
    let mut found = vec![false; truth.apples.len()];
    let mut matched = vec![false; detected.len()];
    for &(d, t) in &pairs {
        found[t] = true;
        matched[d] = true;
    }
    let warnings = no_match_warning(truth, detected, tp).into_iter().collect();
    let col = |f: &dyn Fn(&BlockEval) -> f64| block_rows.iter().map(f).collect::<Vec<f64>>();
    let est_n = col(&|b| b.est_apples);
    let est_m = col(&|b| b.est_mass_kg);
    Evaluation {
        truth_apples: truth.apples.len(),
        detections: detected.len(),
        all,
        visible25,
        radius_mae_m: mean(&abs),
        radius_bias_m: mean(&rad_err),
        centre_error_mean_m: mean(&centre),
        centre_error_median_m: median,
        estimate_source: source.to_string(),
        count_vs_harvest: fit(&est_n, &col(&|b| b.truth_apples as f64)),
        mass_vs_harvest: fit(&est_m, &col(&|b| b.truth_mass_kg)),
        count_vs_visible25: fit(&est_n, &col(&|b| b.truth_visible25 as f64)),
        mass_vs_visible25: fit(&est_m, &col(&|b| b.truth_mass_visible25_kg)),
        blocks: block_rows,
        recall_by_class: breakdown::recall_by_class(truth, &found),
        false_positives_by_kind: breakdown::false_positives(truth, detected, &matched),
        radius_by_class: mass_parts::radius_by_class(truth, detected, &pairs),
        mass_parts: mass_parts::mass_parts(truth, detected, &pairs, &cultivar_density(truth)),
        notes: truth.notes.clone(),
        warnings,
    }
}

/// The density (kg/m³) of a block's cultivar as the truth implies it: the mean of mass / volume
/// over the cultivar's true apples (1460 for a block or cultivar the truth does not know).
fn cultivar_density(truth: &Truth) -> impl Fn(&str) -> f64 + '_ {
    let mut density: HashMap<&str, (f64, usize)> = HashMap::new();
    for a in &truth.apples {
        let v = 4.0 / 3.0 * std::f64::consts::PI * a.radius_m.powi(3);
        if v > 0.0 {
            let e = density.entry(a.cultivar.as_str()).or_insert((0.0, 0));
            e.0 += a.mass_kg / v;
            e.1 += 1;
        }
    }
    let cultivar_of: HashMap<&str, &str> = truth
        .harvest
        .iter()
        .map(|h| (h.block_id.as_str(), h.cultivar.as_str()))
        .collect();
    move |block: &str| -> f64 {
        cultivar_of
            .get(block)
            .and_then(|c| density.get(c))
            .map(|(s, n)| s / *n as f64)
            .unwrap_or(1460.0)
    }
}

/// Per-block estimates against the harvest truth, from `blocks.csv` when given, else from the
/// detections (volume × the cultivar's mean truth density); returns the rows and the source.
fn block_evaluations(
    truth: &Truth,
    detected: &[DetectedApple],
    blocks: Option<&[BlockEstimate]>,
    pairs: &[(usize, usize)],
) -> (Vec<BlockEval>, &'static str) {
    let dens = cultivar_density(truth);
    let mut est: BTreeMap<String, (f64, f64)> = BTreeMap::new();
    let source = match blocks {
        Some(bs) => {
            for b in bs {
                let e = est.entry(b.block_id.clone()).or_insert((0.0, 0.0));
                e.0 += b.apples;
                e.1 += b.mass_kg;
            }
            "blocks.csv"
        }
        None => {
            for d in detected {
                let e = est.entry(d.block_id.clone()).or_insert((0.0, 0.0));
                e.0 += 1.0;
                e.1 += 4.0 / 3.0 * std::f64::consts::PI * d.radius_m.powi(3) * dens(&d.block_id);
            }
            "apples.csv"
        }
    };
    let mut matched_per_block: HashMap<&str, usize> = HashMap::new();
    for &(_, t) in pairs {
        *matched_per_block
            .entry(truth.apples[t].block_id.as_str())
            .or_insert(0) += 1;
    }
    let block_rows: Vec<BlockEval> = truth
        .harvest
        .iter()
        .map(|h| {
            let (ea, em) = est.get(&h.block_id).copied().unwrap_or((0.0, 0.0));
            BlockEval {
                block_id: h.block_id.clone(),
                truth_apples: h.apples,
                truth_visible25: h.apples_visible25,
                truth_mass_kg: h.mass_kg,
                truth_mass_visible25_kg: h.mass_visible25_kg,
                est_apples: ea,
                est_mass_kg: em,
                matched: matched_per_block
                    .get(h.block_id.as_str())
                    .copied()
                    .unwrap_or(0),
            }
        })
        .collect();
    (block_rows, source)
}

/// A warning when detections and truth exist but not one pair matches: most likely the two are
/// in different coordinate systems or of different orchards; says where each lies.
fn no_match_warning(truth: &Truth, detected: &[DetectedApple], tp: usize) -> Option<String> {
    if tp > 0 || detected.is_empty() || truth.apples.is_empty() {
        return None;
    }
    let span = |v: &mut dyn Iterator<Item = f64>| {
        v.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
            (lo.min(x), hi.max(x))
        })
    };
    let tx = span(&mut truth.apples.iter().map(|a| a.x));
    let ty = span(&mut truth.apples.iter().map(|a| a.y));
    let dx = span(&mut detected.iter().map(|a| a.x));
    let dy = span(&mut detected.iter().map(|a| a.y));
    Some(format!(
        "none of the {} detections matches any of the {} true apples of {}: are they of the same \
         orchard and in the same CRS? (truth x {:.1}..{:.1}, y {:.1}..{:.1}; detections x \
         {:.1}..{:.1}, y {:.1}..{:.1})",
        detected.len(),
        truth.apples.len(),
        truth.dir.display(),
        tx.0,
        tx.1,
        ty.0,
        ty.1,
        dx.0,
        dx.1,
        dy.0,
        dy.1
    ))
}

// ------------------------------------------------------------------------------- reading

/// Reads a detector's `apples.csv` (needs apple_id,block_id,x,y,z,radius_m; other columns such
/// as pass, inliers, rms_m are ignored).
pub fn read_detected(path: &Path) -> Result<Vec<DetectedApple>> {
    let cols = ["apple_id", "block_id", "x", "y", "z", "radius_m"];
    Table::map_rows(path, &cols, |r| {
        let radius_m = r.radius(5)?;
        Ok(DetectedApple {
            apple_id: r.text(0),
            block_id: r.text(1),
            x: r.num(2)?,
            y: r.num(3)?,
            z: r.num(4)?,
            radius_m,
        })
    })
}

/// Reads a detector's `blocks.csv` (needs block_id,apples,mass_kg).
pub fn read_block_estimates(path: &Path) -> Result<Vec<BlockEstimate>> {
    Table::map_rows(path, &["block_id", "apples", "mass_kg"], |r| {
        Ok(BlockEstimate {
            block_id: r.text(0),
            apples: r.num(1)?,
            mass_kg: r.num(2)?,
        })
    })
}

/// The evaluation as a text table for the terminal.
pub fn format_table(e: &Evaluation) -> String {
    use std::fmt::Write;
    let f = |v: Option<f64>, d: usize| v.map_or("–".to_string(), |x| format!("{x:.d$}"));
    let mm = |v: Option<f64>| v.map_or("–".to_string(), |x| format!("{:.2} mm", x * 1000.0));
    let mut s = String::new();
    let _ = writeln!(
        s,
        "truth apples {}, detections {}",
        e.truth_apples, e.detections
    );
    let _ = writeln!(
        s,
        "{:<22} {:>6} {:>6} {:>6} {:>9} {:>7} {:>6}",
        "apples", "TP", "FP", "FN", "precision", "recall", "F1"
    );
    for (name, sc) in [("all", &e.all), ("visible >= 25 %", &e.visible25)] {
        let _ = writeln!(
            s,
            "{:<22} {:>6} {:>6} {:>6} {:>9} {:>7} {:>6}",
            name,
            sc.tp,
            sc.fp,
            sc.fn_,
            f(sc.precision, 3),
            f(sc.recall, 3),
            f(sc.f1, 3)
        );
    }
    let _ = writeln!(
        s,
        "radius MAE {}, bias {}; centre error mean {}, median {}",
        mm(e.radius_mae_m),
        mm(e.radius_bias_m),
        mm(e.centre_error_mean_m),
        mm(e.centre_error_median_m)
    );
    let _ = writeln!(s, "\nper block (estimates from {}):", e.estimate_source);
    let _ = writeln!(
        s,
        "{:<10} {:>7} {:>7} {:>7} {:>8} {:>10} {:>10} {:>10}",
        "block", "true", "vis25", "est", "matched", "mass_kg", "vis25_kg", "est_kg"
    );
    for b in &e.blocks {
        let _ = writeln!(
            s,
            "{:<10} {:>7} {:>7} {:>7.0} {:>8} {:>10.2} {:>10.2} {:>10.2}",
            b.block_id,
            b.truth_apples,
            b.truth_visible25,
            b.est_apples,
            b.matched,
            b.truth_mass_kg,
            b.truth_mass_visible25_kg,
            b.est_mass_kg
        );
    }
    let _ = writeln!(
        s,
        "\n{:<24} {:>8} {:>8} {:>10} {:>9}",
        "estimate vs", "R2 line", "R2 1:1", "RMSE", "rel.bias"
    );
    for (name, fit) in [
        ("count vs harvest", &e.count_vs_harvest),
        ("count vs visible25", &e.count_vs_visible25),
        ("mass vs harvest (kg)", &e.mass_vs_harvest),
        ("mass vs visible25 (kg)", &e.mass_vs_visible25),
    ] {
        let _ = writeln!(
            s,
            "{:<24} {:>8} {:>8} {:>10} {:>9}",
            name,
            f(fit.r2_linear, 3),
            f(fit.r2_identity, 3),
            f(fit.rmse, 2),
            f(fit.relative_bias, 3)
        );
    }
    if !e.recall_by_class.is_empty() {
        let _ = writeln!(
            s,
            "\n{:<30} {:>10} {:>7} {:>7} {:>7}",
            "recall by class", "class", "apples", "found", "recall"
        );
        for c in &e.recall_by_class {
            let _ = writeln!(
                s,
                "{:<30} {:>10} {:>7} {:>7} {:>7}",
                c.group,
                c.class,
                c.apples,
                c.found,
                f(c.recall, 3)
            );
        }
    }
    if !e.false_positives_by_kind.is_empty() {
        let _ = writeln!(s, "\nfalse positives by kind:");
        for (k, n) in &e.false_positives_by_kind {
            let _ = writeln!(s, "  {k:<20} {n:>6}");
        }
    }
    if !e.radius_by_class.is_empty() {
        let _ = writeln!(
            s,
            "\n{:<30} {:>10} {:>7} {:>8} {:>8}",
            "radius error by class", "class", "matched", "bias mm", "MAE mm"
        );
        let mm = |v: Option<f64>| f(v.map(|x| 1000.0 * x), 2);
        for c in &e.radius_by_class {
            let _ = writeln!(
                s,
                "{:<30} {:>10} {:>7} {:>8} {:>8}",
                c.group,
                c.class,
                c.matched,
                mm(c.bias_m),
                mm(c.mae_m)
            );
        }
    }
    let r = &e.mass_parts.r2_vs_visible25;
    let _ = writeln!(
        s,
        "\nblock mass vs visible25 R2, rebuilt from parts (A seen matched, A* at true mass, B \
         matched < 25 % seen, C false positives, D seen missed):"
    );
    for (name, v) in [
        ("A + B + C (detections)", r.detections),
        ("A* + B + C (true radii)", r.true_radii),
        ("A + B (no false positives)", r.no_false_positives),
        ("A + C (no weakly seen)", r.no_weakly_seen),
        ("A (seen matched only)", r.seen_matched_only),
        ("A + B + C + D (misses added)", r.misses_added),
    ] {
        let _ = writeln!(s, "  {name:<30} {:>7}", f(v, 3));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn truth() -> Truth {
        let mut apples = Vec::new();
        let mut harvest = Vec::new();
        for b in 0..4 {
            let id = format!("B{b}");
            let n = 5 + 3 * b;
            let mut mass = 0.0;
            for k in 0..n {
                let r = 0.035 + 0.001 * k as f64;
                let m = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3) * 1460.0;
                mass += m;
                apples.push(TruthApple {
                    apple_id: apples.len() as u32 + 1,
                    block_id: id.clone(),
                    cultivar: "Gala".into(),
                    x: 363_000.0 + b as f64 * 10.0 + k as f64 * 0.2,
                    y: 5_815_000.0,
                    z: 37.0,
                    radius_m: r,
                    visible_fraction: if k % 2 == 0 { 0.5 } else { 0.1 },
                    n_points: 10,
                    mass_kg: m,
                });
            }
            let vis: Vec<&TruthApple> = apples
                .iter()
                .filter(|a| a.block_id == id && a.visible_fraction >= 0.25)
                .collect();
            harvest.push(HarvestRow {
                block_id: id,
                cultivar: "Gala".into(),
                apples: n as u64,
                mass_kg: mass,
                apples_visible25: vis.len() as u64,
                mass_visible25_kg: vis.iter().map(|a| a.mass_kg).sum(),
            });
        }
        Truth {
            dir: PathBuf::new(),
            apples,
            harvest,
            extras: Vec::new(),
            non_yield: Vec::new(),
            distractors: Vec::new(),
            notes: Vec::new(),
        }
    }

    fn perfect(t: &Truth) -> Vec<DetectedApple> {
        t.apples
            .iter()
            .map(|a| DetectedApple {
                apple_id: a.apple_id.to_string(),
                block_id: a.block_id.clone(),
                x: a.x,
                y: a.y,
                z: a.z,
                radius_m: a.radius_m,
            })
            .collect()
    }

    #[test]
    fn perfect_detection_scores_one() {
        let t = truth();
        let e = evaluate(&t, &perfect(&t), None);
        assert_eq!(e.all.precision, Some(1.0));
        assert_eq!(e.all.recall, Some(1.0));
        assert_eq!(e.visible25.precision, Some(1.0));
        assert_eq!(e.visible25.recall, Some(1.0));
        assert!((e.mass_vs_harvest.r2_linear.unwrap() - 1.0).abs() < 1e-9);
        assert!((e.mass_vs_harvest.r2_identity.unwrap() - 1.0).abs() < 1e-9);
        assert!((e.count_vs_harvest.r2_identity.unwrap() - 1.0).abs() < 1e-12);
        assert!(e.radius_mae_m.unwrap() < 1e-12);
        let txt = format_table(&e);
        assert!(txt.contains("visible >= 25 %"));
    }

    #[test]
    fn shifted_and_missing_detections_degrade_as_expected() {
        let t = truth();
        // shift every detection by 1.5 cm (still within max(r, 2 cm)), drop every third, add
        // two far-away false positives, shrink radii by 2 mm
        let mut d: Vec<DetectedApple> = perfect(&t)
            .into_iter()
            .enumerate()
            .filter(|(i, _)| i % 3 != 0)
            .map(|(_, mut a)| {
                a.z += 0.015;
                a.radius_m -= 0.002;
                a
            })
            .collect();
        let kept = d.len();
        for k in 0..2 {
            d.push(DetectedApple {
                apple_id: format!("fp{k}"),
                block_id: "B0".into(),
                x: 0.0,
                y: 0.0,
                z: k as f64,
                radius_m: 0.04,
            });
        }
        let e = evaluate(&t, &d, None);
        assert_eq!(e.all.tp, kept);
        assert_eq!(e.all.fp, 2);
        assert_eq!(e.all.fn_, t.apples.len() - kept);
        assert!((e.radius_bias_m.unwrap() + 0.002).abs() < 1e-9);
        assert!((e.centre_error_mean_m.unwrap() - 0.015).abs() < 1e-9);
        assert!(e.all.recall.unwrap() < 0.7 && e.all.recall.unwrap() > 0.6);
        // shifted beyond tolerance: nothing matches
        let far: Vec<DetectedApple> = perfect(&t)
            .into_iter()
            .map(|mut a| {
                a.z += 0.05;
                a
            })
            .collect();
        let e = evaluate(&t, &far, None);
        assert_eq!(e.all.tp, 0);
        assert_eq!(e.all.precision, Some(0.0));
        assert_eq!(e.all.f1, Some(0.0));
    }

    #[test]
    fn mass_parts_split_the_block_mass_and_name_the_part_that_disagrees() {
        let t = truth();
        // Every apple found; the seen ones (visible 0.5) 3 mm too large in blocks B1 and B3
        // only, one false positive in B1, the first seen apple of B0 missed.
        let mut d: Vec<DetectedApple> = perfect(&t)
            .into_iter()
            .map(|mut a| {
                let seen = t.apples[a.apple_id.parse::<usize>().unwrap() - 1].visible_fraction;
                if seen >= 0.25 && (a.block_id == "B1" || a.block_id == "B3") {
                    a.radius_m += 0.003;
                }
                a
            })
            .collect();
        d.remove(0);
        d.push(DetectedApple {
            apple_id: "fp".into(),
            block_id: "B1".into(),
            x: 0.0,
            y: 0.0,
            z: 0.0,
            radius_m: 0.04,
        });
        let e = evaluate(&t, &d, None);
        let p = &e.mass_parts;
        assert_eq!(p.blocks.len(), 4);
        let vol = |r: f64| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3) * 1460.0;
        assert!((p.blocks[1].false_positive_kg - vol(0.04)).abs() < 1e-9);
        assert_eq!(p.blocks[0].false_positive_kg, 0.0);
        assert!((p.blocks[0].seen_missed_kg - t.apples[0].mass_kg).abs() < 1e-12);
        for (b, h) in p.blocks.iter().zip(&t.harvest) {
            // A* + D is the seen crop; A + B + C is what the detections weigh
            assert!((b.seen_matched_true_kg + b.seen_missed_kg - h.mass_visible25_kg).abs() < 1e-9);
            let est = e.blocks.iter().find(|x| x.block_id == b.block_id).unwrap();
            let parts = b.seen_matched_kg + b.weak_matched_kg + b.false_positive_kg;
            assert!((parts - est.est_mass_kg).abs() < 1e-9);
            assert!(b.weak_matched_kg > 0.0);
        }
        // B1 and B3 are heavier than their seen crop, B0 and B2 are not: the true radii mend
        // the line better than dropping the false positive does
        let r = p.r2_vs_visible25;
        assert!(r.true_radii.unwrap() > r.detections.unwrap());
        assert!(r.true_radii.unwrap() > r.no_false_positives.unwrap());
        // radius error by visible fraction: +3 mm on half the seen apples, 0 on the weak ones
        let c = |class: &str| {
            e.radius_by_class
                .iter()
                .find(|c| c.group == "visible_fraction" && c.class == class)
                .unwrap()
                .clone()
        };
        assert!(c("0.10-0.25").bias_m.unwrap().abs() < 1e-12);
        let seen = c("0.40-0.60");
        assert!(seen.bias_m.unwrap() > 0.001 && seen.bias_m.unwrap() < 0.003);
        assert_eq!(c("0.25-0.40").matched, 0);
        assert!(c("0.25-0.40").bias_m.is_none());
        let txt = format_table(&e);
        assert!(txt.contains("A* + B + C (true radii)") && txt.contains("radius error by class"));
    }

    #[test]
    fn one_to_one_matching_and_fit_edge_cases() {
        let t = truth();
        let mut d = perfect(&t);
        let dup = d[0].clone();
        d.push(dup); // a duplicate detection of apple 1 is a false positive
        let e = evaluate(&t, &d, None);
        assert_eq!(e.all.tp, t.apples.len());
        assert_eq!(e.all.fp, 1);
        let empty = evaluate(&t, &[], None);
        assert_eq!(empty.all.precision, None);
        assert_eq!(empty.all.recall, Some(0.0));
        assert!(empty.radius_mae_m.is_none());
        let f = fit(&[1.0, 2.0], &[1.0, 2.0]);
        assert!(f.r2_linear.is_none());
        let f = fit(&[1.0, 1.0, 1.0], &[2.0, 2.0, 2.0]);
        assert!(f.r2_linear.is_none() && f.r2_identity.is_none());
        assert_eq!(f.relative_bias, Some(-0.5));
        let f = fit(&[1.0, 2.0, 3.0, 4.0], &[2.0, 4.0, 6.0, 8.0]);
        assert!((f.r2_linear.unwrap() - 1.0).abs() < 1e-12);
        assert!(f.r2_identity.unwrap() < 0.5);
        assert!((f.slope.unwrap() - 2.0).abs() < 1e-12);
    }
}

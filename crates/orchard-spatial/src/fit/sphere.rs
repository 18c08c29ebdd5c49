//! Sphere fitting: RANSAC with a 4-point minimal solver, then least-squares refinement.
//!
//! # Method
//! 1. **Centring.** All work happens in coordinates centred on the point set's mean. Apple
//!    clusters come in UTM coordinates (easting ~5e5 m, northing ~6e6 m); squaring those loses
//!    about 12 of the 16 significant digits (pyransac3d fits in raw coordinates and loses precision
//!    this way). The centre is shifted back at the end.
//! 2. **RANSAC** (Fischler & Bolles 1981) with the MSAC score (Torr & Zisserman 2000): each
//!    hypothesis is the sphere through 4 random distinct points (closed form, Cramer's rule); its
//!    cost is Σ min(e², t²) over all points, with e = |‖p − c‖ − r| and t the inlier threshold.
//!    MSAC ranks hypotheses with equal inlier counts by how well the inliers fit, so the search
//!    lands nearer the truth than plain inlier counting. Samples whose tetrahedron is nearly flat
//!    (normalised volume |u·(v×w)| / (‖u‖‖v‖‖w‖) < [`MIN_SAMPLE_SINE`]) are rejected: their
//!    sphere is ill-conditioned. Hypotheses with a radius outside an optional window are skipped
//!    without scoring (cheap, and it keeps the search on apple-sized spheres). The number of
//!    iterations adapts to the best inlier ratio w found so far: N = ln(1 − confidence) /
//!    ln(1 − w⁴), clamped to [`RansacParams::min_iterations`, `RansacParams::max_iterations`].
//! 3. **Refinement** on the inliers of the best hypothesis: an algebraic least-squares fit (Kåsa:
//!    linear in c and r² − ‖c‖²), then a geometric Levenberg–Marquardt fit minimising
//!    Σ (‖p − c‖ − r)², started from whichever of the RANSAC and algebraic spheres has the smaller
//!    geometric cost. The algebraic fit alone is biased towards small radii on partial caps with
//!    noise; the geometric fit is not. Inliers are then recomputed against the refined sphere and
//!    the geometric fit repeated (at most [`REFINE_ROUNDS`] rounds) until the inlier set is stable.
//!
//! Randomness: one `ChaCha8Rng` seeded by the caller, so a fit depends only on the points (in
//! their order) and the seed. Degenerate inputs (fewer than 4 points, all points identical,
//! collinear or coplanar sets, non-finite coordinates) return `None`; a returned sphere always has
//! a finite centre, radius and rms.

use nalgebra::{Matrix4, Vector4};
use orchard_core::{Error, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Minimal samples whose normalised tetrahedron volume |u·(v×w)| / (‖u‖‖v‖‖w‖) falls below this
/// are treated as coplanar and skipped (1 for three orthogonal edges, 0 for a flat sample).
pub const MIN_SAMPLE_SINE: f64 = 0.01;

/// At most this many rounds of (geometric fit → recompute inliers).
pub const REFINE_ROUNDS: usize = 4;

/// RANSAC parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RansacParams {
    /// Inlier threshold on the radial distance |‖p − c‖ − r|, metres.
    pub threshold: f64,
    /// Probability of drawing at least one all-inlier sample, for the adaptive stop (0–1).
    pub confidence: f64,
    /// Cap on the number of hypotheses (the paper's pyransac3d ran a fixed 1000).
    pub max_iterations: usize,
    /// Floor on the number of hypotheses, even when the adaptive rule says fewer suffice.
    pub min_iterations: usize,
}

impl Default for RansacParams {
    fn default() -> Self {
        RansacParams {
            threshold: 0.008,
            confidence: 0.999,
            max_iterations: 1000,
            min_iterations: 30,
        }
    }
}

impl RansacParams {
    /// Checks the parameters before any work starts (names as in `[detect.ransac]`).
    pub fn check(&self) -> Result<()> {
        if !(self.threshold.is_finite() && self.threshold > 0.0) {
            return Err(Error::param(
                "detect.ransac.threshold",
                format!("must be > 0 metres, got {}", self.threshold),
            ));
        }
        if !(self.confidence > 0.0 && self.confidence < 1.0) {
            return Err(Error::param(
                "detect.ransac.confidence",
                format!("must be in (0, 1), got {}", self.confidence),
            ));
        }
        if self.max_iterations == 0 {
            return Err(Error::param(
                "detect.ransac.max_iterations",
                "must be at least 1",
            ));
        }
        if self.min_iterations > self.max_iterations {
            return Err(Error::param(
                "detect.ransac.min_iterations",
                format!(
                    "must not exceed max_iterations ({} > {})",
                    self.min_iterations, self.max_iterations
                ),
            ));
        }
        Ok(())
    }
}

/// A fitted sphere.
#[derive(Debug, Clone, PartialEq)]
pub struct Sphere {
    /// Centre, in the coordinates of the input points (metres).
    pub centre: [f64; 3],
    /// Radius, metres.
    pub radius: f64,
    /// Indices (into the input slice) of the points within the threshold of the surface.
    pub inliers: Vec<usize>,
    /// Root mean square radial residual of the inliers, metres.
    pub rms: f64,
}

type V3 = [f64; 3];

// Plain-array 3-vector helpers rather than nalgebra's `Vector3`: the points arrive as `[f64; 3]`
// (the detector's chunks and `fit_sphere`'s public signature), so `Vector3` would need a
// conversion at each of the ~26 call sites and save only these 15 lines. nalgebra 0.33 evaluates
// `dot`, `cross` and `norm` in the same order as these, so a later switch keeps outputs identical.
fn sub(a: &V3, b: &V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: &V3, b: &V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: &V3, b: &V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn norm(a: &V3) -> f64 {
    dot(a, a).sqrt()
}

/// The sphere through four points as `(centre, radius)`, or `None` when the points are (nearly)
/// coplanar or coincident (see [`MIN_SAMPLE_SINE`]).
pub fn sphere_through(p: &[V3; 4]) -> Option<(V3, f64)> {
    let u = sub(&p[1], &p[0]);
    let v = sub(&p[2], &p[0]);
    let w = sub(&p[3], &p[0]);
    let vw = cross(&v, &w);
    let det = dot(&u, &vw);
    let scale = norm(&u) * norm(&v) * norm(&w);
    let flat = det.abs() < MIN_SAMPLE_SINE * scale || det.is_nan();
    if scale <= 0.0 || scale.is_nan() || flat {
        return None;
    }
    // 2u·c' = |u|², 2v·c' = |v|², 2w·c' = |w|² with c' = c − p0, by Cramer's rule.
    let wu = cross(&w, &u);
    let uv = cross(&u, &v);
    let (uu, vv, ww) = (dot(&u, &u), dot(&v, &v), dot(&w, &w));
    let k = 0.5 / det;
    let cp = [
        k * (uu * vw[0] + vv * wu[0] + ww * uv[0]),
        k * (uu * vw[1] + vv * wu[1] + ww * uv[1]),
        k * (uu * vw[2] + vv * wu[2] + ww * uv[2]),
    ];
    let r = norm(&cp);
    let c = [p[0][0] + cp[0], p[0][1] + cp[1], p[0][2] + cp[2]];
    if r.is_finite() && c.iter().all(|x| x.is_finite()) {
        Some((c, r))
    } else {
        None
    }
}

/// Algebraic (Kåsa) least-squares sphere through the selected points: solves
/// 2c·p + d = ‖p‖² for c and d = r² − ‖c‖². `None` when singular (coplanar points).
pub fn fit_algebraic(points: &[V3], idx: &[usize]) -> Option<(V3, f64)> {
    if idx.len() < 4 {
        return None;
    }
    let mut ata = Matrix4::<f64>::zeros();
    let mut atb = Vector4::<f64>::zeros();
    for &i in idx {
        let p = &points[i];
        let row = Vector4::new(2.0 * p[0], 2.0 * p[1], 2.0 * p[2], 1.0);
        ata += row * row.transpose();
        atb += row * dot(p, p);
    }
    let sol = ata.cholesky()?.solve(&atb);
    let c = [sol[0], sol[1], sol[2]];
    let r_sq = sol[3] + dot(&c, &c);
    if !(r_sq > 0.0 && r_sq.is_finite()) {
        return None;
    }
    Some((c, r_sq.sqrt()))
}

/// Σ (‖p − c‖ − r)² over the selected points (m²).
fn geometric_cost(points: &[V3], idx: &[usize], c: &V3, r: f64) -> f64 {
    idx.iter()
        .map(|&i| {
            let e = norm(&sub(&points[i], c)) - r;
            e * e
        })
        .sum()
}

/// Geometric least-squares sphere (Levenberg–Marquardt on Σ (‖p − c‖ − r)²) over the selected
/// points, from a starting sphere. `None` when no finite improvement path exists.
pub fn refine_geometric(points: &[V3], idx: &[usize], start: (V3, f64)) -> Option<(V3, f64)> {
    if idx.len() < 4 {
        return None;
    }
    let (mut c, mut r) = start;
    let mut cost = geometric_cost(points, idx, &c, r);
    if !cost.is_finite() {
        return None;
    }
    let mut lambda = 1e-3;
    for _ in 0..50 {
        let mut jtj = Matrix4::<f64>::zeros();
        let mut jte = Vector4::<f64>::zeros();
        for &i in idx {
            let d = sub(&points[i], &c);
            let dist = norm(&d);
            if dist < 1e-12 {
                continue;
            }
            let j = Vector4::new(-d[0] / dist, -d[1] / dist, -d[2] / dist, -1.0);
            let e = dist - r;
            jtj += j * j.transpose();
            jte += j * e;
        }
        let mut improved = false;
        while lambda < 1e12 {
            let mut a = jtj;
            for k in 0..4 {
                a[(k, k)] += lambda * jtj[(k, k)].max(1e-12);
            }
            let Some(ch) = a.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let step = ch.solve(&(-jte));
            let nc = [c[0] + step[0], c[1] + step[1], c[2] + step[2]];
            let nr = r + step[3];
            let ncost = geometric_cost(points, idx, &nc, nr);
            if ncost.is_finite() && ncost <= cost && nr > 0.0 {
                let small = step.norm() < 1e-9 * (1.0 + r.abs());
                c = nc;
                r = nr;
                let rel = (cost - ncost) / cost.max(1e-300);
                cost = ncost;
                lambda = (lambda * 0.1).max(1e-12);
                improved = !small && rel > 1e-9;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    if r.is_finite() && r > 0.0 && c.iter().all(|x| x.is_finite()) {
        Some((c, r))
    } else {
        None
    }
}

/// Fits a sphere to `points` by RANSAC + refinement (see the module docs). `radius_window`, when
/// given as `(min, max)` metres, skips hypotheses outside it during the search (the refined
/// sphere may still end outside; callers check). Returns `None` for degenerate input.
pub fn fit_sphere(
    points: &[V3],
    params: &RansacParams,
    radius_window: Option<(f64, f64)>,
    seed: u64,
) -> Option<Sphere> {
    let n = points.len();
    if n < 4 || points.iter().any(|p| !p.iter().all(|x| x.is_finite())) {
        return None;
    }
    // Centre on the mean.
    let mut mean = [0.0; 3];
    for p in points {
        for k in 0..3 {
            mean[k] += p[k];
        }
    }
    for m in &mut mean {
        *m /= n as f64;
    }
    let local: Vec<V3> = points.iter().map(|p| sub(p, &mean)).collect();
    let t = params.threshold;
    let t_sq = t * t;
    let (best, best_inliers) = ransac_search(&local, params, radius_window, seed)?;
    if best_inliers < 4 {
        return None;
    }
    let (c, r, inliers) = refine(&local, best, best_inliers, t_sq);
    if inliers.len() < 4 {
        return None;
    }
    let rms = (geometric_cost(&local, &inliers, &c, r) / inliers.len() as f64).sqrt();
    let centre = [c[0] + mean[0], c[1] + mean[1], c[2] + mean[2]];
    if !(r.is_finite() && r > 0.0 && rms.is_finite() && centre.iter().all(|x| x.is_finite())) {
        return None;
    }
    Some(Sphere {
        centre,
        radius: r,
        inliers,
        rms,
    })
}

/// The RANSAC search on centred points: the sphere through four random points with the
/// lowest truncated cost (MSAC), and its inlier count; the iteration count adapts to the best
/// inlier share so far. `None` when no hypothesis was valid.
fn ransac_search(
    local: &[V3],
    params: &RansacParams,
    radius_window: Option<(f64, f64)>,
    seed: u64,
) -> Option<((V3, f64), usize)> {
    let n = local.len();
    let t = params.threshold;
    let t_sq = t * t;
    let (rmin, rmax) = radius_window.unwrap_or((0.0, f64::INFINITY));

    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut best: Option<(V3, f64)> = None;
    let mut best_cost = f64::INFINITY;
    let mut best_inliers = 0usize;
    let mut needed = params.max_iterations;
    let log_fail = (1.0 - params.confidence).ln();
    let mut it = 0;
    while it < needed.max(params.min_iterations).min(params.max_iterations) {
        it += 1;
        // Four distinct indices.
        let mut s = [0usize; 4];
        let mut k = 0;
        while k < 4 {
            let i = rng.gen_range(0..n);
            if !s[..k].contains(&i) {
                s[k] = i;
                k += 1;
            }
        }
        let Some((c, r)) = sphere_through(&[local[s[0]], local[s[1]], local[s[2]], local[s[3]]])
        else {
            continue;
        };
        if r < rmin || r > rmax {
            continue;
        }
        let mut cost = 0.0;
        let mut inl = 0usize;
        for p in local {
            let e = norm(&sub(p, &c)) - r;
            let e_sq = e * e;
            if e_sq <= t_sq {
                inl += 1;
                cost += e_sq;
            } else {
                cost += t_sq;
            }
            if cost >= best_cost {
                break; // cannot win any more
            }
        }
        if cost < best_cost {
            best_cost = cost;
            best = Some((c, r));
            best_inliers = inl;
            let w = inl as f64 / n as f64;
            let denom = (1.0 - w.powi(4)).ln();
            needed = if denom < 0.0 {
                let est = (log_fail / denom).ceil();
                if est.is_finite() && est >= 0.0 {
                    (est as usize).min(params.max_iterations)
                } else {
                    params.max_iterations
                }
            } else {
                params.max_iterations
            };
        }
    }
    best.map(|b| (b, best_inliers))
}

/// Indices of the points of `local` within `sqrt(t_sq)` of the sphere (`c`, `r`), into `out`.
fn inliers_of(local: &[V3], c: &V3, r: f64, t_sq: f64, out: &mut Vec<usize>) {
    out.clear();
    for (i, p) in local.iter().enumerate() {
        let e = norm(&sub(p, c)) - r;
        if e * e <= t_sq {
            out.push(i);
        }
    }
}

/// Refines the RANSAC sphere: the geometric fit started from the better of it and the
/// algebraic sphere of its inliers, with the inliers re-taken each round until they stop
/// changing. Returns the centre, radius and inliers.
fn refine(
    local: &[V3],
    (mut c, mut r): (V3, f64),
    best_inliers: usize,
    t_sq: f64,
) -> (V3, f64, Vec<usize>) {
    let mut inliers = Vec::with_capacity(best_inliers);
    inliers_of(local, &c, r, t_sq, &mut inliers);
    // Start the geometric fit from the better of the RANSAC and algebraic spheres.
    if let Some((ca, ra)) = fit_algebraic(local, &inliers) {
        if geometric_cost(local, &inliers, &ca, ra) < geometric_cost(local, &inliers, &c, r) {
            c = ca;
            r = ra;
        }
    }
    let mut next = Vec::with_capacity(inliers.len());
    for _ in 0..REFINE_ROUNDS {
        let Some((nc, nr)) = refine_geometric(local, &inliers, (c, r)) else {
            break;
        };
        inliers_of(local, &nc, nr, t_sq, &mut next);
        if next.len() < 4 {
            break; // keep the last sphere that had enough support
        }
        c = nc;
        r = nr;
        let stable = next == inliers;
        std::mem::swap(&mut inliers, &mut next);
        if stable {
            break;
        }
    }
    (c, r, inliers)
}

#[cfg(test)]
mod tests {
    use super::*;
    use orchard_core::random::standard_normal;

    /// A normal draw of standard deviation `sd`.
    fn normal(rng: &mut ChaCha8Rng, sd: f64) -> f64 {
        sd * standard_normal(rng)
    }

    /// Points on the cap of a sphere whose axis is `axis` (unit), half-angle `half_angle` (rad),
    /// uniformly over the area, with radial noise of sd `sd` metres.
    fn cap(
        rng: &mut ChaCha8Rng,
        c: V3,
        r: f64,
        axis: V3,
        half_angle: f64,
        n: usize,
        sd: f64,
    ) -> Vec<V3> {
        let mut out = Vec::with_capacity(n);
        let cos_max = half_angle.cos();
        while out.len() < n {
            // uniform on the sphere by normalising a Gaussian vector
            let g = [normal(rng, 1.0), normal(rng, 1.0), normal(rng, 1.0)];
            let l = norm(&g);
            if l < 1e-9 {
                continue;
            }
            let d = [g[0] / l, g[1] / l, g[2] / l];
            if dot(&d, &axis) < cos_max {
                continue;
            }
            let rr = r + normal(rng, sd);
            out.push([c[0] + rr * d[0], c[1] + rr * d[1], c[2] + rr * d[2]]);
        }
        out
    }

    fn dist(a: &V3, b: &V3) -> f64 {
        norm(&sub(a, b))
    }

    #[test]
    fn minimal_solver_recovers_exact_spheres() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..200 {
            let c = [
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
            ];
            let r = rng.gen_range(0.01..0.2);
            let p = cap(
                &mut rng,
                c,
                r,
                [0.0, 1.0, 0.0],
                std::f64::consts::PI,
                4,
                0.0,
            );
            if let Some((gc, gr)) = sphere_through(&[p[0], p[1], p[2], p[3]]) {
                assert!(
                    dist(&gc, &c) < 1e-8 && (gr - r).abs() < 1e-8,
                    "{gc:?} {gr} vs {c:?} {r}"
                );
            }
        }
    }

    #[test]
    fn minimal_solver_rejects_coplanar_and_coincident() {
        let flat = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 1.0, 1e-5],
        ];
        assert!(sphere_through(&flat).is_none());
        let same = [[1.0, 1.0, 1.0]; 4];
        assert!(sphere_through(&same).is_none());
        let line = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [3.0, 0.0, 0.0],
        ];
        assert!(sphere_through(&line).is_none());
    }

    #[test]
    fn exact_sphere_in_utm_coordinates() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let c = [512_345.678, 5_801_234.567, 123.45];
        let r = 0.0425;
        let pts = cap(&mut rng, c, r, [0.0, 1.0, 0.0], 1.2, 300, 0.0);
        let s = fit_sphere(&pts, &RansacParams::default(), None, 7).unwrap();
        assert!(
            dist(&s.centre, &c) < 1e-7,
            "centre off by {}",
            dist(&s.centre, &c)
        );
        assert!((s.radius - r).abs() < 1e-7);
        assert_eq!(s.inliers.len(), pts.len());
        assert!(s.rms < 1e-7);
    }

    #[test]
    fn noisy_partial_caps_with_outliers() {
        // Caps facing ±y, half-angle 60–90°, 1–4 points/cm², noise sd 2–4 mm, 20 % outliers.
        let mut worst_r: f64 = 0.0;
        let mut worst_c: f64 = 0.0;
        for seed in 0..40u64 {
            let mut rng = ChaCha8Rng::seed_from_u64(100 + seed);
            let r: f64 = rng.gen_range(0.03..0.05);
            let c = [500_000.0 + rng.gen_range(0.0..10.0), 5_800_000.0, 2.0];
            let half = rng.gen_range(1.05..1.57f64);
            let area_cm2 = 2.0 * std::f64::consts::PI * (r * 100.0).powi(2) * (1.0 - half.cos());
            let density = rng.gen_range(1.0..4.0);
            let n = (area_cm2 * density) as usize;
            let sd = rng.gen_range(0.002..0.004);
            let axis = if seed % 2 == 0 {
                [0.0, 1.0, 0.0]
            } else {
                [0.0, -1.0, 0.0]
            };
            let mut pts = cap(&mut rng, c, r, axis, half, n, sd);
            for _ in 0..n / 5 {
                pts.push([
                    c[0] + rng.gen_range(-0.08..0.08),
                    c[1] + rng.gen_range(-0.08..0.08),
                    c[2] + rng.gen_range(-0.08..0.08),
                ]);
            }
            let s = fit_sphere(&pts, &RansacParams::default(), Some((0.01, 0.1)), seed).unwrap();
            worst_r = worst_r.max((s.radius - r).abs());
            worst_c = worst_c.max(dist(&s.centre, &c));
            assert!(
                s.inliers.len() >= n / 2,
                "seed {seed}: {} of {n}",
                s.inliers.len()
            );
            assert!(s.rms <= RansacParams::default().threshold);
        }
        assert!(worst_r < 0.004, "worst radius error {worst_r}");
        assert!(worst_c < 0.006, "worst centre error {worst_c}");
    }

    #[test]
    fn geometric_refinement_beats_algebraic_on_small_noisy_caps() {
        // The Kåsa fit shrinks the radius on a noisy 45° cap; the geometric fit should not.
        let mut alg_err = 0.0;
        let mut geo_err = 0.0;
        for seed in 0..20u64 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let (c, r) = ([0.0, 0.0, 0.0], 0.04);
            let pts = cap(&mut rng, c, r, [0.0, 1.0, 0.0], 0.8, 400, 0.003);
            let idx: Vec<usize> = (0..pts.len()).collect();
            let a = fit_algebraic(&pts, &idx).unwrap();
            let g = refine_geometric(&pts, &idx, a).unwrap();
            alg_err += (a.1 - r).abs();
            geo_err += (g.1 - r).abs();
        }
        assert!(
            geo_err < alg_err,
            "geometric {geo_err} vs algebraic {alg_err}"
        );
    }

    #[test]
    fn degenerate_inputs_never_nan() {
        let p = RansacParams::default();
        assert!(fit_sphere(&[], &p, None, 0).is_none());
        assert!(fit_sphere(&[[0.0; 3]; 3], &p, None, 0).is_none());
        assert!(fit_sphere(&[[1.0, 2.0, 3.0]; 50], &p, None, 0).is_none());
        let line: Vec<V3> = (0..50).map(|i| [i as f64 * 0.001, 0.0, 0.0]).collect();
        assert!(fit_sphere(&line, &p, None, 0).is_none());
        let mut nan = line.clone();
        nan[3] = [f64::NAN, 0.0, 0.0];
        assert!(fit_sphere(&nan, &p, None, 0).is_none());
        // A flat noiseless plate: either no sphere or a finite one.
        let plate: Vec<V3> = (0..400)
            .map(|i| [(i % 20) as f64 * 0.005, 0.0, (i / 20) as f64 * 0.005])
            .collect();
        if let Some(s) = fit_sphere(&plate, &p, None, 0) {
            assert!(s.radius.is_finite() && s.rms.is_finite());
            assert!(s.centre.iter().all(|x| x.is_finite()));
        }
        // Noisy plate: finite if anything.
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let plate: Vec<V3> = (0..400)
            .map(|_| {
                [
                    rng.gen_range(0.0..0.1),
                    normal(&mut rng, 0.003),
                    rng.gen_range(0.0..0.1),
                ]
            })
            .collect();
        if let Some(s) = fit_sphere(&plate, &p, Some((0.018, 0.058)), 0) {
            assert!(s.radius.is_finite() && s.rms.is_finite());
        }
    }

    #[test]
    fn same_seed_same_sphere_and_params_checked() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let pts = cap(
            &mut rng,
            [1.0, 2.0, 3.0],
            0.04,
            [0.0, 1.0, 0.0],
            1.3,
            200,
            0.003,
        );
        let p = RansacParams::default();
        assert_eq!(
            fit_sphere(&pts, &p, None, 11),
            fit_sphere(&pts, &p, None, 11)
        );
        assert!(RansacParams {
            threshold: 0.0,
            ..p
        }
        .check()
        .is_err());
        assert!(RansacParams {
            confidence: 1.0,
            ..p
        }
        .check()
        .is_err());
        assert!(RansacParams {
            max_iterations: 0,
            ..p
        }
        .check()
        .is_err());
        assert!(RansacParams {
            min_iterations: 2000,
            ..p
        }
        .check()
        .is_err());
        assert!(p.check().is_ok());
    }
}

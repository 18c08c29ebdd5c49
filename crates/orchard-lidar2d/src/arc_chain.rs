//! The arc chain (step 11 of [`super::trees`], our addition, [`TreeParams::arc_chain`]): in a
//! row of nearly touching, lobed crowns, the clusters that touch along the path are joined into
//! runs, and each run is re-cut by dynamic programming into the cheapest chain of crown arcs
//! and clutter. See the module docs of [`super::trees`] for why and how the costs were chosen.

use super::path_frame::PathFrame;
use super::principal::mean;
use super::tree_params::TreeParams;
use orchard_spatial::fit::circle::{kasa_solve, Kasa};

/// Prefix sums of the Kåsa circle-fit moments over points sorted along the path.
struct Moments {
    /// Per prefix: n, Σx, Σy, Σxx, Σxy, Σyy, Σxz, Σyz, Σz, Σzz, Σlat (z = x² + y²).
    pre: Vec<[f64; 11]>,
}

impl Moments {
    fn new(pts: &[[f64; 2]], lat: &[f64], origin: [f64; 2]) -> Self {
        let mut pre = Vec::with_capacity(pts.len() + 1);
        let mut acc = [0.0; 11];
        pre.push(acc);
        for (p, l) in pts.iter().zip(lat) {
            let (x, y) = (p[0] - origin[0], p[1] - origin[1]);
            let z = x * x + y * y;
            let v = [1.0, x, y, x * x, x * y, y * y, x * z, y * z, z, z * z, *l];
            for k in 0..11 {
                acc[k] += v[k];
            }
            pre.push(acc);
        }
        Moments { pre }
    }

    /// Kåsa fit of points `a..b`: (centre relative to the origin, radius, approximate geometric
    /// sum of squared residuals (m²), mean lateral offset).
    fn fit(&self, a: usize, b: usize) -> Option<([f64; 2], f64, f64, f64)> {
        let (pa, pb) = (&self.pre[a], &self.pre[b]);
        let m: [f64; 11] = std::array::from_fn(|k| pb[k] - pa[k]);
        let [n, sx, sy, sxx, sxy, syy, sxz, syz, sz, szz, sl] = m;
        if n < 3.0 {
            return None;
        }
        let a3 = nalgebra::Matrix3::new(sxx, sxy, sx, sxy, syy, sy, sx, sy, n);
        let b3 = nalgebra::Vector3::new(-sxz, -syz, -sz);
        let Kasa {
            def: [d, e, f],
            centre: [cx, cy],
            r2,
        } = kasa_solve(&a3, &b3)?;
        let sse = szz
            + 2.0 * (d * sxz + e * syz + f * sz)
            + d * d * sxx
            + e * e * syy
            + f * f * n
            + 2.0 * (d * e * sxy + d * f * sx + e * f * sy);
        Some(([cx, cy], r2.sqrt(), sse.max(0.0) / (4.0 * r2), sl / n))
    }
}

/// Our addition ([`TreeParams::arc_chain`]): the points of a run of clusters that touch along
/// the path are re-cut into a chain of crown arcs by dynamic programming. Points are sorted by
/// arc length and cut at 0.1 m bin edges; a piece is either a crown (its algebraic circle fit
/// has a radius in Dyn_rad, a point count in Dyn_pts and a centre behind the points, within
/// the piece along the path; cost: the sum of squared radial residuals plus
/// [`TreeParams::arc_tree_cost_m2`]) or clutter (cost [`TreeParams::arc_clutter_cost_m2`] per
/// point). The cheapest chain is returned, crowns and clutter pieces alike (the clutter fails
/// the dynamic test later). `sl` holds each point with its arc length and absolute lateral
/// offset in `frame`.
fn arc_chain(
    mut sl: Vec<(f64, f64, [f64; 2])>,
    frame: &PathFrame,
    params: &TreeParams,
) -> Vec<Vec<[f64; 2]>> {
    let bin = 0.1;
    let n = sl.len();
    if n < 2 * params.dyn_pts[0].max(3) {
        return vec![sl.into_iter().map(|v| v.2).collect()];
    }
    sl.sort_by(|a, b| a.0.total_cmp(&b.0));
    let s0 = sl[0].0;
    let nb = ((sl[n - 1].0 - s0) / bin).floor() as usize + 1;
    // start[k]: index of the first point in bin k or later.
    let mut start = vec![n; nb + 1];
    for (i, v) in sl.iter().enumerate().rev() {
        let k = (((v.0 - s0) / bin) as usize).min(nb - 1);
        start[k] = i;
    }
    for k in (0..nb).rev() {
        start[k] = start[k].min(start[k + 1]);
    }
    let pts: Vec<[f64; 2]> = sl.iter().map(|v| v.2).collect();
    let lat: Vec<f64> = sl.iter().map(|v| v.1).collect();
    let origin = mean(&pts);
    let mom = Moments::new(&pts, &lat, origin);
    let (rlo, rhi) = (
        params.dyn_rad_m[0] - params.dyn_rad_tolerance_m,
        params.dyn_rad_m[1] + params.dyn_rad_tolerance_m,
    );
    let min_bins = ((params.arc_length_m[0] / bin).round() as usize).max(1);
    let max_bins = ((params.arc_length_m[1] / bin).round() as usize).max(min_bins);
    let mut best = vec![f64::INFINITY; nb + 1];
    let mut from = vec![(0usize, false); nb + 1];
    best[0] = 0.0;
    for b in 1..=nb {
        // Clutter: one bin.
        let cnt = (start[b] - start[b - 1]) as f64;
        let c = best[b - 1] + cnt * params.arc_clutter_cost_m2;
        if c < best[b] {
            best[b] = c;
            from[b] = (b - 1, false);
        }
        for len in min_bins..=max_bins.min(b) {
            let a = b - len;
            let (i, j) = (start[a], start[b]);
            let np = j - i;
            if np < params.dyn_pts[0] || np > params.dyn_pts[1] || !best[a].is_finite() {
                continue;
            }
            let Some((c0, r, sse, mean_lat)) = mom.fit(i, j) else {
                continue;
            };
            if r < rlo || r > rhi {
                continue;
            }
            let centre = [c0[0] + origin[0], c0[1] + origin[1]];
            let (cs, cl) = frame.project(centre);
            let (sa, sb) = (s0 + a as f64 * bin, s0 + b as f64 * bin);
            if cs < sa || cs > sb || cl.abs() < mean_lat + 0.1 * r {
                continue;
            }
            let c = best[a] + sse + params.arc_tree_cost_m2;
            if c < best[b] {
                best[b] = c;
                from[b] = (a, true);
            }
        }
    }
    // Walk back; consecutive clutter bins form one piece.
    let mut out: Vec<Vec<[f64; 2]>> = Vec::new();
    let mut b = nb;
    let mut clutter_end: Option<usize> = None;
    while b > 0 {
        let (a, tree) = from[b];
        if tree {
            if let Some(e) = clutter_end.take() {
                out.push(pts[start[b]..start[e]].to_vec());
            }
            out.push(pts[start[a]..start[b]].to_vec());
        } else if clutter_end.is_none() {
            clutter_end = Some(b);
        }
        b = a;
    }
    if let Some(e) = clutter_end {
        out.push(pts[start[0]..start[e]].to_vec());
    }
    out.retain(|p| !p.is_empty());
    out
}

/// Groups clusters into runs that touch along the path (the gap between their arc-length
/// ranges below `eps_m`) and re-cuts every run with [`arc_chain`].
pub(super) fn runs(
    clusters: Vec<Vec<[f64; 2]>>,
    frame: &PathFrame,
    params: &TreeParams,
) -> Vec<Vec<[f64; 2]>> {
    // Each point with its arc length and absolute lateral offset, projected once.
    type Projected = Vec<(f64, f64, [f64; 2])>;
    let mut ranged: Vec<(f64, f64, Projected)> = clusters
        .into_iter()
        .filter(|c| !c.is_empty())
        .map(|c| {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            let sl: Projected = c
                .iter()
                .map(|p| {
                    let (s, l) = frame.project(*p);
                    lo = lo.min(s);
                    hi = hi.max(s);
                    (s, l.abs(), *p)
                })
                .collect();
            (lo, hi, sl)
        })
        .collect();
    ranged.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out = Vec::new();
    let mut run: Projected = Vec::new();
    let mut run_hi = f64::NEG_INFINITY;
    for (lo, hi, c) in ranged {
        if !run.is_empty() && lo > run_hi + params.eps_m {
            out.extend(arc_chain(std::mem::take(&mut run), frame, params));
            run_hi = f64::NEG_INFINITY;
        }
        run.extend(c);
        run_hi = run_hi.max(hi);
    }
    if !run.is_empty() {
        out.extend(arc_chain(run, frame, params));
    }
    out
}

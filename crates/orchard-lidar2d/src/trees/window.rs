//! The crown window from the data ([`super::CrownWindow::Data`]): the detector does not keep
//! the paper's crowns (radius 0.42–0.80 m) but settles on the size of the crowns it finds in
//! each detection window.
//!
//! The configured parameters are those of crowns of about 0.6 m radius. A window is searched
//! with them first; when the median radius of the trees it finds lies outside the configured
//! Dyn_rad range (crowns the configured window was not made for), the window is scaled to that
//! median and searched again, and again while the median moves by more than 15 % (at most 3
//! times; a window with fewer than 3 trees keeps what it has). A median inside the configured
//! range keeps the configured window, so that two copies of one scene whose medians differ
//! slightly (a mirrored sensor, say) do not end up with different windows. Scaling to crowns of
//! radius `r` (`f = r / 0.6 m`): Dyn_rad becomes `[0.7, 1.35] × r` (its tolerance shrinks with
//! `f` below 1), and Dyn_pts' lower end, the merge distance, DBSCAN's radius, the arc lengths
//! and the cost of a crown scale by `f` (Dyn_pts' upper end by `f²` above 1). A row of crowns
//! like the paper's stays with the configured window (one search), so its trees do not change.

use super::{Fits, TreeParams};

/// The paper's typical crown radius, metres: the parameters' defaults are for it.
const PAPER_RADIUS_M: f64 = 0.6;

/// The crown window settled on a window's own trees: from the fits of the configured window
/// (`fits`), when the median fitted radius of the trees found (at least 3) lies outside the
/// configured Dyn_rad range, and then while it differs from the radius the window was made for
/// by more than 15 %, the search runs again (`search`) with the
/// window scaled to that median, at most [`ROUNDS`] times. Returns the last fits and the radius
/// their window was made for (`None` when the configured window stayed).
pub(super) fn settle<F>(params: &TreeParams, mut fits: Fits, search: F) -> (Fits, Option<f64>)
where
    F: Fn(&TreeParams) -> Fits,
{
    let mut made_for = PAPER_RADIUS_M;
    let mut used = None;
    for _ in 0..ROUNDS {
        let mut radii: Vec<f64> = fits
            .iter()
            .filter_map(|(v, _)| v.as_ref().ok().map(|c| c.radius))
            .collect();
        if radii.len() < 3 {
            break;
        }
        radii.sort_by(|a, b| a.total_cmp(b));
        let median = radii[radii.len() / 2];
        let fits_configured =
            used.is_none() && median >= params.dyn_rad_m[0] && median <= params.dyn_rad_m[1];
        if fits_configured || (median / made_for - 1.0).abs() <= 0.15 {
            break;
        }
        made_for = median;
        used = Some(median);
        fits = search(&scaled(params, median));
    }
    (fits, used)
}

/// Most re-runs of the search with a settled window.
const ROUNDS: usize = 3;

/// `params` with the crown-size parameters scaled to crowns of `radius_m` (see the module docs).
pub(super) fn scaled(params: &TreeParams, radius_m: f64) -> TreeParams {
    let f = (radius_m / PAPER_RADIUS_M).clamp(0.3, 3.0);
    let mut p = *params;
    p.dyn_rad_m = [0.7 * radius_m, 1.35 * radius_m];
    p.dyn_rad_tolerance_m = params.dyn_rad_tolerance_m * f.min(1.0);
    p.dyn_pts = [
        ((params.dyn_pts[0] as f64 * f).round() as usize).max(5),
        ((params.dyn_pts[1] as f64 * f * f.max(1.0)).round() as usize).max(params.dyn_pts[0]),
    ];
    p.merge_distance_m = params.merge_distance_m * f;
    p.eps_m = params.eps_m * f;
    p.arc_length_m = [params.arc_length_m[0] * f, params.arc_length_m[1] * f];
    p.arc_tree_cost_m2 = params.arc_tree_cost_m2 * f * f;
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scales_the_window() {
        let p = TreeParams::default();
        let s = scaled(&p, 0.3);
        assert!((s.dyn_rad_m[0] - 0.21).abs() < 1e-9 && (s.dyn_rad_m[1] - 0.405).abs() < 1e-9);
        assert!(s.dyn_pts[0] < p.dyn_pts[0] && s.eps_m < p.eps_m);
    }
}

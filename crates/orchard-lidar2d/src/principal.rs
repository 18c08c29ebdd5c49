//! The centroid and principal axis of a 2D point set (metres): the line a row, an alley or a
//! crown's outline spreads along.

/// The centroid of `pts` (the origin for an empty set).
pub(super) fn mean(pts: &[[f64; 2]]) -> [f64; 2] {
    let n = pts.len().max(1) as f64;
    [
        pts.iter().map(|p| p[0]).sum::<f64>() / n,
        pts.iter().map(|p| p[1]).sum::<f64>() / n,
    ]
}

/// Σdx², Σdx·dy, Σdy² of points about their mean (m²): the spread a principal line is found from.
pub(super) fn centred_moments(pts: &[[f64; 2]]) -> [f64; 3] {
    let m = mean(pts);
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in pts {
        let (dx, dy) = (p[0] - m[0], p[1] - m[1]);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    [sxx, sxy, syy]
}

/// Direction (radians, modulo π) of the principal axis of `pts`: the line through their mean
/// along which they spread most.
pub(super) fn principal_angle(pts: &[[f64; 2]]) -> f64 {
    let [sxx, sxy, syy] = centred_moments(pts);
    0.5 * (2.0 * sxy).atan2(sxx - syy)
}

//! Circle fits in the plane (metres): the algebraic Kåsa fit and a robust geometric refinement.
//!
//! The Kåsa fit writes the circle as x² + y² + d·x + e·y + f = 0, which is linear in (d, e, f):
//! least squares over the points gives 3×3 normal equations in the moments Σx, Σy, Σx², Σxy,
//! Σy², Σx·z, Σy·z, Σz (z = x² + y²) and n. [`kasa_solve`] solves them, whoever summed the
//! moments: [`fit_circle`] from one point set, the 2D LiDAR arc chain from prefix sums over many
//! pieces of one. The algebraic fit is biased on short arcs, so [`fit_circle`] refines it by a
//! Huber-weighted Gauss–Newton on the geometric (radial) residuals.

use nalgebra::{Matrix3, Vector3};

/// The solution of the Kåsa normal equations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kasa {
    /// The coefficients (d, e, f) of x² + y² + d·x + e·y + f = 0.
    pub def: [f64; 3],
    /// Centre (−d/2, −e/2), metres, in the frame the moments were summed in.
    pub centre: [f64; 2],
    /// Squared radius, m² (finite and > 0).
    pub r2: f64,
}

/// Solves the Kåsa normal equations `a · (d, e, f) = b`, with `a` = Σ (x, y, 1)(x, y, 1)ᵀ and
/// `b` = −Σ (x, y, 1)·(x² + y²). `None` when `a` is singular (e.g. collinear points) or the
/// squared radius is not a finite number > 0.
pub fn kasa_solve(a: &Matrix3<f64>, b: &Vector3<f64>) -> Option<Kasa> {
    let sol = a.lu().solve(b)?;
    let (cx, cy) = (-sol[0] / 2.0, -sol[1] / 2.0);
    let r2 = cx * cx + cy * cy - sol[2];
    if !(r2.is_finite() && r2 > 0.0) {
        return None;
    }
    Some(Kasa {
        def: [sol[0], sol[1], sol[2]],
        centre: [cx, cy],
        r2,
    })
}

/// A fitted circle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    /// Centre, metres.
    pub centre: [f64; 2],
    /// Radius, metres.
    pub radius: f64,
    /// RMS of the radial residuals, metres.
    pub rms: f64,
}

/// Least-squares circle: the algebraic (Kåsa) fit, refined by a robust (Huber-weighted, 5 cm)
/// geometric Gauss–Newton. `None` for fewer than 3 points or degenerate (collinear) input.
pub fn fit_circle(pts: &[[f64; 2]]) -> Option<Circle> {
    let n = pts.len();
    if n < 3 {
        return None;
    }
    let nf = n as f64;
    let (mx, my) = (
        pts.iter().map(|p| p[0]).sum::<f64>() / nf,
        pts.iter().map(|p| p[1]).sum::<f64>() / nf,
    );
    let mut a = Matrix3::<f64>::zeros();
    let mut b = Vector3::<f64>::zeros();
    for p in pts {
        let (x, y) = (p[0] - mx, p[1] - my);
        let z = x * x + y * y;
        let row = Vector3::new(x, y, 1.0);
        a += row * row.transpose();
        b -= row * z;
    }
    let kasa = kasa_solve(&a, &b)?;
    let (mut cx, mut cy, mut r) = (kasa.centre[0], kasa.centre[1], kasa.r2.sqrt());
    let k = 0.05;
    for _ in 0..15 {
        let mut jtj = Matrix3::<f64>::zeros();
        let mut jtr = Vector3::<f64>::zeros();
        for p in pts {
            let (dx, dy) = (p[0] - mx - cx, p[1] - my - cy);
            let d = dx.hypot(dy);
            if d < 1e-12 {
                continue;
            }
            let res = d - r;
            let w = if res.abs() <= k { 1.0 } else { k / res.abs() };
            let j = Vector3::new(-dx / d, -dy / d, -1.0);
            jtj += w * j * j.transpose();
            jtr += w * j * res;
        }
        let Some(step) = jtj.lu().solve(&(-jtr)) else {
            break;
        };
        cx += step[0];
        cy += step[1];
        r += step[2];
        if step.norm() < 1e-7 {
            break;
        }
    }
    if !(cx.is_finite() && cy.is_finite() && r.is_finite() && r > 0.0) {
        return None;
    }
    let rms = (pts
        .iter()
        .map(|p| ((p[0] - mx - cx).hypot(p[1] - my - cy) - r).powi(2))
        .sum::<f64>()
        / nf)
        .sqrt();
    Some(Circle {
        centre: [cx + mx, cy + my],
        radius: r,
        rms,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn circle_fit_on_exact_and_half_arcs() {
        let arc: Vec<[f64; 2]> = (0..50)
            .map(|k| {
                let a = -1.5 + k as f64 * 3.0 / 49.0;
                [2.0 + 0.6 * a.cos(), -1.0 + 0.6 * a.sin()]
            })
            .collect();
        let c = fit_circle(&arc).unwrap();
        assert!((c.centre[0] - 2.0).abs() < 1e-6 && (c.centre[1] + 1.0).abs() < 1e-6);
        assert!((c.radius - 0.6).abs() < 1e-6 && c.rms < 1e-6);
        assert!(fit_circle(&arc[..2]).is_none());
        let line: Vec<[f64; 2]> = (0..10).map(|k| [k as f64, 0.0]).collect();
        assert!(fit_circle(&line).is_none_or(|c| c.radius > 100.0));
    }
}

//! Row lines and the navigation centre line (the paper's stated next step).
//!
//! Each side's tree centres get a total-least-squares line (principal axis through their mean).
//! The navigation line runs midway between the two: its direction is the mean of the two row
//! directions (both oriented along the direction of travel, which the caller gives, from
//! [`super::direction::Travel`]), its point the midpoint of the
//! two rows' closest points to the origin. `offset_m` is the signed distance of the first scan's
//! sensor from a line (positive when the sensor is to the line's left), `heading_rad` the line's
//! direction in the first scan's frame. A run over several alleys gets these three lines per
//! alley ([`fit_alleys`]): the navigation line of each alley between the two rows it drives.

use super::principal::{mean, principal_angle};
use super::trees::{AlleyTrees, Side, Tree};

/// One fitted line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowLine {
    /// "left", "right" or "centre".
    pub name: &'static str,
    /// Direction, radians, first scan's frame.
    pub heading_rad: f64,
    /// Signed distance of the origin from the line (origin to the line's left is positive), metres.
    pub offset_m: f64,
    /// Start of the drawn segment, metres.
    pub start: [f64; 2],
    /// End of the drawn segment, metres.
    pub end: [f64; 2],
    /// Trees on the line (both sides for the centre line).
    pub trees: usize,
    /// RMS distance of the trees from the line, metres (0 for the centre line).
    pub rms_m: f64,
    /// The alley the line belongs to, from 1 in the order driven.
    pub alley: usize,
    /// The row number of a left or right line (the trees' row, across the field); 0 for the
    /// centre line.
    pub row: usize,
}

impl RowLine {
    /// The line in another frame: `to` maps this line's frame into the new one.
    pub fn transformed(&self, to: &super::Pose2) -> RowLine {
        let start = to.apply(self.start);
        let end = to.apply(self.end);
        let heading_rad = super::wrap_angle(self.heading_rad + to.yaw);
        let d = [heading_rad.cos(), heading_rad.sin()];
        RowLine {
            heading_rad,
            offset_m: offset(start, d),
            start,
            end,
            ..*self
        }
    }
}

fn fit_line(
    name: &'static str,
    pts: &[[f64; 2]],
    travel: [f64; 2],
) -> Option<(RowLine, [f64; 2], [f64; 2])> {
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let m = mean(pts);
    let theta = principal_angle(pts);
    let mut d = [theta.cos(), theta.sin()];
    if d[0] * travel[0] + d[1] * travel[1] < 0.0 {
        d = [-d[0], -d[1]];
    }
    let ts: Vec<f64> = pts
        .iter()
        .map(|p| (p[0] - m[0]) * d[0] + (p[1] - m[1]) * d[1])
        .collect();
    let t0 = ts.iter().cloned().fold(f64::INFINITY, f64::min);
    let t1 = ts.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let rms = (pts
        .iter()
        .map(|p| ((p[0] - m[0]) * -d[1] + (p[1] - m[1]) * d[0]).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    let line = RowLine {
        name,
        heading_rad: d[1].atan2(d[0]),
        offset_m: offset(m, d),
        start: [m[0] + t0 * d[0], m[1] + t0 * d[1]],
        end: [m[0] + t1 * d[0], m[1] + t1 * d[1]],
        trees: pts.len(),
        rms_m: rms,
        alley: 0,
        row: 0,
    };
    Some((line, m, d))
}

/// Signed distance of the origin from the line through `m` with direction `d` (left positive).
fn offset(m: [f64; 2], d: [f64; 2]) -> f64 {
    // cross(d, origin - m)
    d[0] * (-m[1]) - d[1] * (-m[0])
}

/// The left and right row lines (when a side has at least two trees) and the centre line (when
/// both exist), oriented along `travel_heading_rad` (the direction of travel, first scan's
/// frame, radians).
pub fn fit_rows(trees: &[Tree], travel_heading_rad: f64) -> Vec<RowLine> {
    let travel = [travel_heading_rad.cos(), travel_heading_rad.sin()];
    let side = |s: Side| -> Vec<[f64; 2]> {
        trees
            .iter()
            .filter(|t| t.side == s)
            .map(|t| [t.x, t.y])
            .collect()
    };
    let l = fit_line("left", &side(Side::Left), travel);
    let r = fit_line("right", &side(Side::Right), travel);
    let mut out = Vec::new();
    if let Some((ll, _, _)) = &l {
        out.push(*ll);
    }
    if let Some((rl, _, _)) = &r {
        out.push(*rl);
    }
    if let (Some((ll, lm, ld)), Some((rl, rm, rd))) = (l, r) {
        let mut d = [ld[0] + rd[0], ld[1] + rd[1]];
        let norm = d[0].hypot(d[1]).max(1e-12);
        d = [d[0] / norm, d[1] / norm];
        // Closest points of each row line to the origin.
        let foot = |m: [f64; 2], dd: [f64; 2]| {
            let t = -(m[0] * dd[0] + m[1] * dd[1]);
            [m[0] + t * dd[0], m[1] + t * dd[1]]
        };
        let (fl, fr) = (foot(lm, ld), foot(rm, rd));
        let c = [(fl[0] + fr[0]) / 2.0, (fl[1] + fr[1]) / 2.0];
        let proj = |p: [f64; 2]| (p[0] - c[0]) * d[0] + (p[1] - c[1]) * d[1];
        let t0 = proj(ll.start).min(proj(rl.start));
        let t1 = proj(ll.end).max(proj(rl.end));
        out.push(RowLine {
            name: "centre",
            heading_rad: d[1].atan2(d[0]),
            offset_m: offset(c, d),
            start: [c[0] + t0 * d[0], c[1] + t0 * d[1]],
            end: [c[0] + t1 * d[0], c[1] + t1 * d[1]],
            trees: ll.trees + rl.trees,
            rms_m: 0.0,
            alley: 0,
            row: 0,
        });
    }
    out
}

/// The row lines and the navigation line of every alley ([`fit_rows`] on the trees each alley
/// saw, on the side it saw them), with their alley and row numbers.
pub fn fit_alleys(trees: &[Tree], alleys: &[AlleyTrees]) -> Vec<RowLine> {
    let mut out = Vec::new();
    for (a, at) in alleys.iter().enumerate() {
        let seen: Vec<Tree> = at
            .trees
            .iter()
            .map(|&(k, side)| Tree { side, ..trees[k] })
            .collect();
        let row_of = |side: Side| seen.iter().find(|t| t.side == side).map_or(0, |t| t.row);
        for mut line in fit_rows(&seen, at.alley.heading_rad) {
            line.alley = a + 1;
            line.row = match line.name {
                "left" => row_of(Side::Left),
                "right" => row_of(Side::Right),
                _ => 0,
            };
            out.push(line);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tree(side: Side, x: f64, y: f64) -> Tree {
        Tree {
            id: 0,
            side,
            x,
            y,
            radius_m: 0.5,
            points: 10,
            row: 0,
        }
    }

    #[test]
    fn rows_and_centre_line() {
        let mut t = Vec::new();
        for k in 0..6 {
            let x = k as f64 * 3.0;
            t.push(tree(Side::Left, x, 2.5 + 0.05 * x));
            t.push(tree(Side::Right, x, -1.5 + 0.05 * x));
        }
        let rows = fit_rows(&t, 0.0);
        assert_eq!(rows.len(), 3);
        let c = rows[2];
        assert_eq!(c.name, "centre");
        assert!((c.heading_rad - 0.05f64.atan()).abs() < 1e-9);
        // centre line y = 0.5 + 0.05 x: origin is 0.5·cos(atan 0.05) to its right.
        assert!(
            (c.offset_m + 0.5 * (0.05f64.atan()).cos()).abs() < 1e-9,
            "{}",
            c.offset_m
        );
        assert!(rows[0].rms_m < 1e-9 && rows[0].offset_m < 0.0);
        assert!(fit_rows(&t[..1], 0.0).is_empty());
        // Driven the other way, the lines point the other way (and the origin is to their left).
        let back = fit_rows(&t, 3.0);
        assert!((back[2].heading_rad.abs() - (std::f64::consts::PI - 0.05f64.atan())).abs() < 1e-9);
        assert!((back[2].offset_m + c.offset_m).abs() < 1e-9);
        // Moving the frame keeps the line: the offset of the identity's origin is unchanged
        // under a pure rotation about it.
        let turned = c.transformed(&crate::Pose2::new(0.0, 0.0, 0.7));
        assert!((turned.offset_m - c.offset_m).abs() < 1e-9);
        assert!((turned.heading_rad - c.heading_rad - 0.7).abs() < 1e-9);
    }
}

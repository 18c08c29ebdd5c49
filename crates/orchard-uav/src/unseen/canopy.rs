//! The canopy of one block as a hedge: its row axis, centre line and outer surface, found from
//! a sample of the block's points; and depths below that surface.
//!
//! Ground is the lowest point of each 0.5 m cell (the lowest of its 3 × 3 neighbourhood, since
//! the strip under the trees is mostly hidden); canopy points stand more than `min_height_m`
//! above it. The row axis is the principal axis of the canopy points in plan; the centre line is
//! the middle of the 5–95 % range of across-row offsets in 0.25 m steps along the row. Each side of the hedge is cut into
//! cells along the row and in height; a cell's surface is a high quantile of its points' offsets
//! (not the outermost point, which is often an apple sticking out or an outlier). The
//! depth of a point is its cell's surface offset minus its own.

use super::UnseenParams;
use orchard_core::floor::floor;

/// Why a block's canopy cannot be modelled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CanopyProblem {
    /// Too few canopy points in the sample.
    NoCanopy,
    /// The canopy is too thin (narrow hedge) for depths to mean anything.
    TooThin,
    /// The canopy is wider than one hedge row (several rows in one block?).
    NotOneRow,
}

impl CanopyProblem {
    /// Short reason written to `blocks.csv`.
    pub fn note(&self) -> &'static str {
        match self {
            CanopyProblem::NoCanopy => "no canopy points",
            CanopyProblem::TooThin => "canopy too thin to model",
            CanopyProblem::NotOneRow => "canopy is not one hedge row",
        }
    }
}

/// A block's hedge: frame, centre line and outer surface.
#[derive(Debug, Clone)]
pub struct Hedge {
    origin: [f64; 3],
    axis: [f64; 2],
    u0: f64,
    centre: Vec<f64>,
    ground: Grid2,
    cells: SurfaceCells,
    /// Depths below the surface of the canopy points, metres (unsorted).
    pub point_depths: Vec<f64>,
    /// Hedge half-width (95th percentile of the across-row offsets), metres.
    pub half_width_m: f64,
}

#[derive(Debug, Clone)]
struct Grid2 {
    o: [f64; 2],
    n: [usize; 2],
    cell: f64,
    v: Vec<f64>,
}

impl Grid2 {
    fn idx(&self, x: f64, y: f64) -> usize {
        let i = (floor((x - self.o[0]) / self.cell).max(0.0) as usize).min(self.n[0] - 1);
        let j = (floor((y - self.o[1]) / self.cell).max(0.0) as usize).min(self.n[1] - 1);
        i * self.n[1] + j
    }
}

#[derive(Debug, Clone)]
struct SurfaceCells {
    cell_u: f64,
    cell_h: f64,
    nu: usize,
    nh: usize,
    /// Outermost |w| per (side, u, h) cell; NaN where no point fell.
    outer: Vec<f64>,
}

impl SurfaceCells {
    fn idx(&self, side: usize, u: f64, h: f64) -> usize {
        let i = (floor(u / self.cell_u).max(0.0) as usize).min(self.nu - 1);
        let j = (floor(h / self.cell_h).max(0.0) as usize).min(self.nh - 1);
        (side * self.nu + i) * self.nh + j
    }
}

/// Local frame coordinates of a point: along-row u (from the start), across-row offset from the
/// centre line w, height above ground h.
#[derive(Debug, Clone, Copy)]
struct Local {
    u: f64,
    w: f64,
    h: f64,
}

/// Fewest points in a surface cell to place its surface.
const MIN_CELL_POINTS: usize = 5;

/// Middle between the 5 % and 95 % quantiles: the centre of a hedge seen from both sides (its
/// median would sit on one face when the inside holds few points).
fn mid_range(v: &mut [f64]) -> f64 {
    let lo = quantile(v, 0.05);
    let hi = quantile(v, 0.95);
    0.5 * (lo + hi)
}

/// The element of `v` at position round((n − 1)·q) of its ascending order (`f64::total_cmp`),
/// found by selection: `v` is left partly reordered. The value is the one a full sort would put
/// there (the order is total, and elements it calls equal have the same bits).
fn quantile(v: &mut [f64], q: f64) -> f64 {
    let i = ((v.len() - 1) as f64 * q).round() as usize;
    *v.select_nth_unstable_by(i, |a, b| a.total_cmp(b)).1
}

fn ground_grid(xyz: &[[f64; 3]], origin: [f64; 3]) -> Grid2 {
    let cell = 0.5;
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    for p in xyz {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k] - origin[k]);
            hi[k] = hi[k].max(p[k] - origin[k]);
        }
    }
    let n = [
        ((hi[0] - lo[0]) / cell).floor() as usize + 1,
        ((hi[1] - lo[1]) / cell).floor() as usize + 1,
    ];
    let mut g = Grid2 {
        o: lo,
        n,
        cell,
        v: vec![f64::INFINITY; n[0] * n[1]],
    };
    for p in xyz {
        let k = g.idx(p[0] - origin[0], p[1] - origin[1]);
        g.v[k] = g.v[k].min(p[2] - origin[2]);
    }
    let raw = g.v.clone();
    for i in 0..n[0] {
        for j in 0..n[1] {
            let mut m = f64::INFINITY;
            for a in i.saturating_sub(1)..(i + 2).min(n[0]) {
                for b in j.saturating_sub(1)..(j + 2).min(n[1]) {
                    m = m.min(raw[a * n[1] + b]);
                }
            }
            g.v[i * n[1] + j] = m;
        }
    }
    g
}

/// Principal axis (unit vector) of points in plan.
fn principal_axis(xy: &[[f64; 2]]) -> [f64; 2] {
    let n = xy.len() as f64;
    let (mx, my) = xy
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + p[0] / n, a.1 + p[1] / n));
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in xy {
        let (dx, dy) = (p[0] - mx, p[1] - my);
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
    }
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    [theta.cos(), theta.sin()]
}

impl Hedge {
    /// Builds the hedge of a block from its point sample (every k-th point of it when it holds
    /// more than `max_points`); an error says why it cannot be modelled.
    pub fn from_sample(xyz: &[[f64; 3]], p: &UnseenParams) -> Result<Hedge, CanopyProblem> {
        if xyz.len() < p.min_canopy_points {
            return Err(CanopyProblem::NoCanopy);
        }
        let thinned: Vec<[f64; 3]>;
        let xyz = if xyz.len() > p.max_points {
            let step = xyz.len().div_ceil(p.max_points);
            thinned = xyz.iter().step_by(step).copied().collect();
            &thinned[..]
        } else {
            xyz
        };
        let origin = xyz[0];
        let ground = ground_grid(xyz, origin);
        let height = |q: &[f64; 3]| {
            q[2] - origin[2] - ground.v[ground.idx(q[0] - origin[0], q[1] - origin[1])]
        };
        let canopy: Vec<[f64; 3]> = xyz
            .iter()
            .filter(|q| height(q) > p.min_height_m)
            .map(|q| [q[0] - origin[0], q[1] - origin[1], height(q)])
            .collect();
        if canopy.len() < p.min_canopy_points {
            return Err(CanopyProblem::NoCanopy);
        }
        let plan: Vec<[f64; 2]> = canopy.iter().map(|q| [q[0], q[1]]).collect();
        let axis = principal_axis(&plan);
        let along = |q: &[f64; 3]| q[0] * axis[0] + q[1] * axis[1];
        let across = |q: &[f64; 3]| -q[0] * axis[1] + q[1] * axis[0];
        let u0 = canopy.iter().map(along).fold(f64::MAX, f64::min);
        let len_u = canopy.iter().map(along).fold(f64::MIN, f64::max) - u0;
        const STEP: f64 = 0.25;
        let nstep = (len_u / STEP).floor() as usize + 1;
        let mut per_step: Vec<Vec<f64>> = vec![Vec::new(); nstep];
        for q in &canopy {
            let i = (((along(q) - u0) / STEP) as usize).min(nstep - 1);
            per_step[i].push(across(q));
        }
        let mut all_w: Vec<f64> = canopy.iter().map(across).collect();
        let global = mid_range(&mut all_w);
        let centre: Vec<f64> = per_step
            .iter_mut()
            .map(|v| if v.len() >= 20 { mid_range(v) } else { global })
            .collect();
        let mut hedge = Hedge {
            origin,
            axis,
            u0,
            centre,
            ground,
            cells: SurfaceCells {
                cell_u: p.cell_m,
                cell_h: p.cell_m,
                nu: (len_u / p.cell_m).floor() as usize + 1,
                nh: 1,
                outer: Vec::new(),
            },
            point_depths: Vec::new(),
            half_width_m: 0.0,
        };
        let local: Vec<Local> = canopy.iter().map(|q| hedge.local_rel(*q)).collect();
        let mut aw: Vec<f64> = local.iter().map(|l| l.w.abs()).collect();
        hedge.half_width_m = quantile(&mut aw, 0.95);
        if hedge.half_width_m < p.min_half_width_m {
            return Err(CanopyProblem::TooThin);
        }
        if hedge.half_width_m > p.max_half_width_m {
            return Err(CanopyProblem::NotOneRow);
        }
        let top = local.iter().map(|l| l.h).fold(0.0, f64::max);
        hedge.cells.nh = (top / p.cell_m).floor() as usize + 1;
        let c = &mut hedge.cells;
        let mut per_cell: Vec<Vec<f64>> = vec![Vec::new(); 2 * c.nu * c.nh];
        for l in &local {
            per_cell[c.idx((l.w < 0.0) as usize, l.u, l.h)].push(l.w.abs());
        }
        c.outer = per_cell
            .iter_mut()
            .map(|v| {
                if v.len() < MIN_CELL_POINTS {
                    f64::NAN
                } else {
                    quantile(v, p.surface_quantile)
                }
            })
            .collect();
        hedge.point_depths = local
            .iter()
            .filter_map(|l| hedge.depth_local(*l, 0.0))
            .collect();
        Ok(hedge)
    }

    /// Frame coordinates of a point already relative to the origin with height above ground.
    fn local_rel(&self, q: [f64; 3]) -> Local {
        let u = q[0] * self.axis[0] + q[1] * self.axis[1] - self.u0;
        let w = -q[0] * self.axis[1] + q[1] * self.axis[0];
        let i = (floor(u / 0.25).max(0.0) as usize).min(self.centre.len() - 1);
        Local {
            u,
            w: w - self.centre[i],
            h: q[2],
        }
    }

    /// Depth below the surface of a point `r` metres in front of (outward from) a local point;
    /// None where its cell has no surface.
    fn depth_local(&self, l: Local, r: f64) -> Option<f64> {
        let c = &self.cells;
        let s = c.outer[c.idx((l.w < 0.0) as usize, l.u, l.h)];
        if s.is_nan() {
            return None;
        }
        Some((s - l.w.abs() - r).max(0.0))
    }

    /// Depth below the canopy surface of the front of a sphere (world centre, radius), metres;
    /// None when it lies outside the modelled canopy.
    pub fn front_depth(&self, centre: [f64; 3], radius: f64) -> Option<f64> {
        let x = centre[0] - self.origin[0];
        let y = centre[1] - self.origin[1];
        let g = self.ground.v[self.ground.idx(x, y)];
        let l = self.local_rel([x, y, centre[2] - self.origin[2] - g]);
        self.depth_local(l, radius)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A straight hedge along x (half-width 0.5 m, canopy 0.6–3 m above flat ground at z = 10):
    /// leaf points at depths that are the quantiles of Exp(κ) below both faces, ground points in
    /// the alleys.
    fn hedge_scene(kappa: f64) -> Vec<[f64; 3]> {
        let mut pts = Vec::new();
        let n_depth = 40;
        for i in 0..120 {
            let x = i as f64 * 0.05;
            for j in 0..48 {
                let z = 10.6 + j as f64 * 0.05;
                for k in 0..n_depth {
                    let d = -(1.0 - (k as f64 + 0.5) / n_depth as f64).ln() / kappa;
                    let d = d.min(0.5);
                    let jitter = 0.01 * ((i * 7 + j * 3 + k) % 5) as f64 / 5.0;
                    pts.push([x + jitter, 0.5 - d, z + jitter]);
                    pts.push([x + jitter, -(0.5 - d), z + jitter]);
                }
            }
            for g in 0..20 {
                let y = -2.5 + g as f64 * 0.1;
                if y.abs() > 0.6 {
                    pts.push([x, y, 10.0]);
                }
            }
        }
        pts
    }

    #[test]
    fn depths_below_a_known_leaf_layer_are_recovered() {
        let p = UnseenParams::default();
        let kappa = 20.0;
        let h = Hedge::from_sample(&hedge_scene(kappa), &p).expect("a hedge");
        assert!((h.half_width_m - 0.5).abs() < 0.03, "{}", h.half_width_m);
        // the surface is the 90 % quantile of the offsets: the depth of the 10 % leaf quantile
        let offset = -(0.9f64).ln() / kappa;
        let mut d = h.point_depths.clone();
        d.sort_by(|a, b| a.total_cmp(b));
        let q75 = d[(d.len() as f64 * 0.75) as usize];
        let want = 4f64.ln() / kappa - offset;
        assert!((q75 - want).abs() < 0.01, "q75 {q75}, want {want}");
        // an apple of radius 4 cm whose front is 10 cm inside the +y face, at 1.8 m
        let got = h.front_depth([3.0, 0.5 - 0.10 - 0.04, 11.8], 0.04).unwrap();
        assert!((got - (0.10 - offset)).abs() < 0.01, "front depth {got}");
    }

    #[test]
    fn a_thinned_sample_gives_the_same_hedge_and_depths() {
        let scene = hedge_scene(20.0);
        let full_p = UnseenParams {
            max_points: scene.len(),
            ..Default::default()
        };
        let full = Hedge::from_sample(&scene, &full_p).expect("a hedge");
        let thin_p = UnseenParams {
            max_points: scene.len() / 4,
            ..Default::default()
        };
        let thin = Hedge::from_sample(&scene, &thin_p).expect("a thinned hedge");
        assert!(thin.point_depths.len() <= scene.len() / 4);
        assert!(thin.point_depths.len() < full.point_depths.len() / 3);
        assert!((thin.half_width_m - full.half_width_m).abs() < 0.01);
        let q75 = |h: &Hedge| {
            let mut d = h.point_depths.clone();
            d.sort_by(|a, b| a.total_cmp(b));
            d[(d.len() as f64 * 0.75) as usize]
        };
        assert!(
            (q75(&thin) - q75(&full)).abs() < 0.01,
            "{} {}",
            q75(&thin),
            q75(&full)
        );
    }

    #[test]
    fn too_few_points_and_thin_or_wide_canopies_are_refused() {
        let p = UnseenParams::default();
        assert_eq!(
            Hedge::from_sample(&hedge_scene(20.0)[..100], &p).err(),
            Some(CanopyProblem::NoCanopy)
        );
        let across = |k: f64| -> Vec<[f64; 3]> {
            hedge_scene(20.0)
                .into_iter()
                .map(|q| [q[0], q[1] * k, q[2]])
                .collect()
        };
        assert_eq!(
            Hedge::from_sample(&across(0.1), &p).err(),
            Some(CanopyProblem::TooThin)
        );
        assert_eq!(
            Hedge::from_sample(&across(6.0), &p).err(),
            Some(CanopyProblem::NotOneRow)
        );
    }
}

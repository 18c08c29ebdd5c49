//! The detector's passes over one block's centred points: cluster, split, fit, keep by the
//! overlap rule, and carry the remaining points of touched clusters into the next pass.

use super::candidate::{fit_part, Fit, FitContext, PassWork};
use super::{
    overlap_fraction, stable_seed, Apple, BlockDetection, CentreGrid, DetectParams, DoublingSphere,
    PassStats,
};
use orchard_spatial::cluster::dbscan::{dbscan_cells, Clustering};
use orchard_spatial::cluster::kmeans::kmeans;

/// The state the passes of one block share: the fit set-up, the kept apples (centred frame)
/// with their grid, the accepted spheres for the doubling diagnostic, and scratch buffers.
pub(super) struct Detector<'a> {
    ctx: FitContext<'a>,
    seed: u64,
    /// Mean apple diameter, metres.
    diameter: f64,
    /// Bounding-box side above which a cluster is split, metres.
    split_len: f64,
    /// The apples kept so far, in the centred frame.
    pub(super) kept: Vec<Apple>,
    /// The fit information of each kept apple (same order as `kept`), for the radius prior.
    pub(super) kept_information: Vec<super::prior::Information>,
    grid: CentreGrid,
    /// Every accepted candidate (kept or deleted by overlap), for the doubling diagnostic.
    pub(super) accepted: Vec<DoublingSphere>,
    /// Every sphere fitted in any pass (centred frame), for the neighbourhood tests.
    pub(super) fits: Vec<Fit>,
    buf: Vec<[f64; 3]>,
    removed: Vec<bool>,
    /// Which active points are red, in the growth passes (`detect/grow.rs`); empty in the red
    /// passes, where every point is.
    is_red: Vec<bool>,
}

impl<'a> Detector<'a> {
    /// The set-up for a block with its seed.
    pub(super) fn new(params: &'a DetectParams, seed: u64) -> Self {
        let diameter = 2.0 * params.target_radius;
        let split_len = params.split_factor * diameter;
        let min_points = params.min_inliers.max(4);
        let window = (
            params.radius_min / params.hypothesis_slack,
            params.radius_max * params.hypothesis_slack,
        );
        // (1 + cos θ)/2: the largest mean resultant length a cap of half-angle θ may have.
        let max_resultant = if params.min_cap_angle > 0.0 {
            0.5 * (1.0 + params.min_cap_angle.cos())
        } else {
            f64::INFINITY
        };
        Detector {
            ctx: FitContext {
                params,
                window,
                max_resultant,
                min_points,
                min_red: 0,
            },
            seed,
            diameter,
            split_len,
            kept: Vec::new(),
            kept_information: Vec::new(),
            grid: CentreGrid::new(2.0 * params.radius_max),
            accepted: Vec::new(),
            fits: Vec::new(),
            buf: Vec::new(),
            removed: Vec::new(),
            is_red: Vec::new(),
        }
    }

    /// Runs up to `passes` passes over `active` (centred red points), recording each in `out`;
    /// stops early when too few points remain or a pass keeps nothing.
    pub(super) fn run(&mut self, active: Vec<[f64; 3]>, out: &mut BlockDetection) {
        self.run_passes(active, 1..=self.ctx.params.passes, out);
    }

    /// The growth passes (`detect/grow.rs`) over `active`, of which the points flagged in
    /// `is_red` are red: numbered after the red passes, each kept sphere holding at least
    /// `min_red` red inliers. `out.passes` is first padded to one entry per red pass, so
    /// entry k is always pass k + 1.
    pub(super) fn run_grown(
        &mut self,
        active: Vec<[f64; 3]>,
        is_red: Vec<bool>,
        min_red: usize,
        out: &mut BlockDetection,
    ) {
        let passes = self.ctx.params.passes;
        while out.passes.len() < passes as usize {
            let pass = out.passes.len() as u32 + 1;
            out.passes.push(PassStats {
                pass,
                ..Default::default()
            });
        }
        self.is_red = is_red;
        self.ctx.min_red = min_red;
        self.run_passes(active, passes + 1..=2 * passes, out);
        self.is_red = Vec::new();
        self.ctx.min_red = 0;
    }

    fn run_passes(
        &mut self,
        mut active: Vec<[f64; 3]>,
        passes: std::ops::RangeInclusive<u32>,
        out: &mut BlockDetection,
    ) {
        let params = self.ctx.params;
        for pass in passes {
            let mut work = PassWork {
                st: PassStats {
                    pass,
                    points: active.len(),
                    ..Default::default()
                },
                cands: Vec::new(),
                fits: Vec::new(),
            };
            if active.len() < self.ctx.min_points {
                out.passes.push(work.st);
                break;
            }
            let clustering = dbscan_cells(&active, &params.dbscan);
            work.st.clusters = clustering.n_clusters as usize;
            let members = clustering.members();
            for (cid, m) in members.iter().enumerate() {
                self.fit_cluster(&active, pass, cid, m, &mut work);
            }
            self.keep_by_overlap(active.len(), pass, &mut work);
            self.fits.append(&mut work.fits);
            let st = work.st;
            out.explained_points += st.explained_points;
            out.rejected.add(&st.rejected);
            let kept = st.kept;
            out.passes.push(st);
            if kept == 0 {
                break;
            }
            self.retain_touched(&mut active, &clustering);
        }
    }

    /// Fits cluster `cid` (indices `m` into `active`), split into parts when it is long; an
    /// unsplit cluster whose sphere is too big is tried once more in two halves.
    fn fit_cluster(
        &mut self,
        active: &[[f64; 3]],
        pass: u32,
        cid: usize,
        m: &[usize],
        work: &mut PassWork,
    ) {
        let (params, min_points, seed) = (self.ctx.params, self.ctx.min_points, self.seed);
        if m.len() < min_points {
            work.st.rejected.small_cluster += 1;
            return;
        }
        let mut part_members = self.split_parts(active, pass, cid, m, &mut work.st);
        let unsplit = part_members.is_empty();
        if unsplit {
            part_members.push(m.to_vec());
        }
        let mut too_big = false;
        for (sub, pm) in part_members.iter().enumerate() {
            let fit_seed = stable_seed(
                seed,
                "detect.ransac",
                ((pass as u64) << 40) | ((cid as u64) << 8) | (sub as u64 & 0xff),
            );
            let rejected = fit_part(
                &self.ctx,
                active,
                &self.is_red,
                pm,
                fit_seed,
                &mut self.buf,
                work,
            );
            too_big |= rejected.is_some_and(|r| r > params.radius_max);
        }
        // An unsplit cluster whose sphere is too big may be two touching apples that stay
        // under the split size: try it once in two halves.
        if unsplit && too_big && m.len() >= 2 * min_points {
            self.fit_halves(active, pass, cid, m, work);
        }
    }

    /// The k-means parts of a cluster longer than the split length (k from the apple
    /// diameters along its two longest box sides); empty when it stays whole.
    fn split_parts(
        &mut self,
        active: &[[f64; 3]],
        pass: u32,
        cid: usize,
        m: &[usize],
        st: &mut PassStats,
    ) -> Vec<Vec<usize>> {
        let (params, min_points, diameter) = (self.ctx.params, self.ctx.min_points, self.diameter);
        let mut part_members: Vec<Vec<usize>> = Vec::new();
        // Bounding box sides, longest first.
        let mut blo = [f64::INFINITY; 3];
        let mut bhi = [f64::NEG_INFINITY; 3];
        for &i in m {
            for k in 0..3 {
                blo[k] = blo[k].min(active[i][k]);
                bhi[k] = bhi[k].max(active[i][k]);
            }
        }
        let mut sides: [f64; 3] = std::array::from_fn(|k| bhi[k] - blo[k]);
        sides.sort_by(|a, b| b.total_cmp(a));
        if sides[0] > self.split_len {
            let along = |s: f64| ((s / diameter).round() as usize).max(1);
            let k = (along(sides[0]) * along(sides[1]))
                .clamp(2, params.max_split)
                .min(m.len() / min_points);
            if k >= 2 {
                st.split_clusters += 1;
                self.buf.clear();
                self.buf.extend(m.iter().map(|&i| active[i]));
                let km_seed = stable_seed(
                    self.seed,
                    "detect.kmeans",
                    ((pass as u64) << 40) | cid as u64,
                );
                let km = kmeans(&self.buf, k, &params.kmeans, km_seed);
                part_members.resize(km.centres.len(), Vec::new());
                for (j, &l) in km.labels.iter().enumerate() {
                    part_members[l as usize].push(m[j]);
                }
            }
        }
        part_members
    }

    /// Splits cluster `cid` in two by k-means and fits each half.
    fn fit_halves(
        &mut self,
        active: &[[f64; 3]],
        pass: u32,
        cid: usize,
        m: &[usize],
        work: &mut PassWork,
    ) {
        let (params, seed) = (self.ctx.params, self.seed);
        self.buf.clear();
        self.buf.extend(m.iter().map(|&i| active[i]));
        let km_seed = stable_seed(seed, "detect.kmeans2", ((pass as u64) << 40) | cid as u64);
        let km = kmeans(&self.buf, 2, &params.kmeans, km_seed);
        if km.centres.len() == 2 {
            work.st.split_clusters += 1;
            let mut part_members: Vec<Vec<usize>> = vec![Vec::new(); 2];
            for (j, &l) in km.labels.iter().enumerate() {
                part_members[l as usize].push(m[j]);
            }
            for (sub, pm) in part_members.iter().enumerate() {
                let fit_seed = stable_seed(
                    seed,
                    "detect.ransac2",
                    ((pass as u64) << 40) | ((cid as u64) << 8) | sub as u64,
                );
                fit_part(
                    &self.ctx,
                    active,
                    &self.is_red,
                    pm,
                    fit_seed,
                    &mut self.buf,
                    work,
                );
            }
        }
    }

    /// The overlap rule, greedy by closeness to the target radius: keeps each candidate that
    /// overlaps no kept apple and marks its inliers (of `n_active` points) removed.
    fn keep_by_overlap(&mut self, n_active: usize, pass: u32, work: &mut PassWork) {
        let params = self.ctx.params;
        let (cands, st) = (&mut work.cands, &mut work.st);
        cands.sort_by(|a, b| {
            let da = (a.radius - params.target_radius).abs();
            let db = (b.radius - params.target_radius).abs();
            da.total_cmp(&db)
                .then(b.inliers.len().cmp(&a.inliers.len()))
                .then(a.order.cmp(&b.order))
        });
        let (kept_local, grid, removed) = (&mut self.kept, &mut self.grid, &mut self.removed);
        let kept_information = &mut self.kept_information;
        let is_red = &self.is_red;
        removed.clear();
        removed.resize(n_active, false);
        for c in cands.iter() {
            let mut owner = kept_local.len();
            let clash = grid.near(&c.centre, |id| {
                let k = &kept_local[id];
                let hit =
                    overlap_fraction(&c.centre, c.radius, &k.centre, k.radius) > params.max_overlap;
                if hit {
                    owner = id;
                }
                hit
            });
            self.accepted.push(DoublingSphere {
                centre: c.centre,
                radius: c.radius,
                owner,
            });
            if let Some((centre, radius)) = c.twin {
                self.accepted.push(DoublingSphere {
                    centre,
                    radius,
                    owner,
                });
            }
            if clash {
                st.rejected.overlap += 1;
                continue;
            }
            grid.insert(&c.centre, kept_local.len());
            kept_local.push(Apple {
                centre: c.centre,
                radius: c.radius,
                pass,
                inliers: c.inliers.len(),
                rms: c.rms,
            });
            kept_information.push(c.information);
            st.kept += 1;
            for &i in &c.inliers {
                if !removed[i] {
                    removed[i] = true;
                    // explained_points counts red points only
                    if is_red.is_empty() || is_red[i] {
                        st.explained_points += 1;
                    }
                }
            }
        }
    }

    /// Keeps the points not removed of the clusters that lost points.
    ///
    /// Only clusters that lost points can change: noise stays noise when points are removed
    /// (densities only drop), and an untouched cluster would be clustered and fitted again to
    /// the same effect. So the next pass sees the remaining points of touched clusters.
    fn retain_touched(&mut self, active: &mut Vec<[f64; 3]>, clustering: &Clustering) {
        let removed = &self.removed;
        let mut touched = vec![false; clustering.n_clusters as usize];
        for (i, l) in clustering.labels.iter().enumerate() {
            if let (true, Some(c)) = (removed[i], l) {
                touched[*c as usize] = true;
            }
        }
        let keep =
            |j: usize| !removed[j] && clustering.labels[j].is_some_and(|c| touched[c as usize]);
        let mut j = 0;
        active.retain(|_| {
            j += 1;
            keep(j - 1)
        });
        if !self.is_red.is_empty() {
            let mut j = 0;
            self.is_red.retain(|_| {
                j += 1;
                keep(j - 1)
            });
        }
    }
}

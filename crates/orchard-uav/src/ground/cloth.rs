//! The cloth: a grid of particles dropped onto the inverted terrain, as in Zhang et al. (2016)
//! and the authors' C++ code.
//!
//! Everything here is in metres and in the *inverted* frame (height `h = -z`), so the cloth
//! falls (h decreases) onto the inverted cloud from above. One particle per grid node; a
//! particle moves only vertically:
//!
//! 1. **Verlet step** for every movable particle: `h' = h + (h - h_old)·(1 - 0.01) + d`, with the
//!    constant displacement `d = -0.2·Δt²·Δt²` (the reference pre-multiplies gravity by Δt² and
//!    multiplies by Δt² again in the step; we keep that, since it sets how fast the cloth falls
//!    and so how the 600-iteration cap and the early stop behave).
//! 2. **Internal forces**: every particle, in grid order, pulls each of its 16 neighbours
//!    (the 8 immediate ones and the 8 at distance 2 along rows, columns and diagonals) towards
//!    itself; the fraction moved after `rigidness` relaxation rounds is the reference's
//!    precomputed table (0.3, 0.51, 0.657, … when one end is pinned; 0.3, 0.42, 0.468, … shared
//!    when both move). Every pair is handled twice per step, once from each end, as in the
//!    reference. This is Gauss–Seidel in a fixed order (bands of rows, see `constraint_pass`),
//!    so the result does not depend on threads (the reference runs this loop under OpenMP with
//!    data races; it is the same update).
//! 3. **Collision**: a particle that falls below the terrain under it is put on it and pinned.
//! 4. Stop after `max_iterations`, or earlier when the largest vertical move of a movable
//!    particle in one step is non-zero and below 5 mm.
//! 5. **Slope post-processing** (optional): connected groups (4-neighbourhood) of more than 50
//!    still-movable particles are pinned to the terrain outward from pinned particles, wherever
//!    the terrain height changes by less than 0.3 m between neighbours. This keeps the cloth on
//!    steep slopes it would otherwise span.
//!
//! Particles that were not pinned keep the height where the simulation left them.

use std::collections::VecDeque;

/// Fraction of the height difference a movable particle moves towards a pinned neighbour
/// after `rigidness` relaxation rounds (the reference's `singleMove1` table).
const SINGLE_MOVE: [f64; 15] = [
    0.0, 0.3, 0.51, 0.657, 0.7599, 0.83193, 0.88235, 0.91765, 0.94235, 0.95965, 0.97175, 0.98023,
    0.98616, 0.99031, 0.99322,
];
/// Fraction each of two movable neighbours moves towards the other (`doubleMove1`).
const DOUBLE_MOVE: [f64; 15] = [
    0.0, 0.3, 0.42, 0.468, 0.4872, 0.4949, 0.498, 0.4992, 0.4997, 0.4999, 0.4999, 0.5, 0.5, 0.5,
    0.5,
];
/// Gravity of the reference (dimensionless per step², metres in our frame).
const GRAVITY: f64 = 0.2;
/// Velocity damping per step.
const DAMPING: f64 = 0.01;
/// The early stop: largest movement per step (metres) under which the cloth is settled.
const EARLY_STOP_M: f64 = 0.005;
/// Slope post-processing only touches movable groups larger than this (particles).
const MIN_GROUP_FOR_SLOPE: usize = 50;

/// Neighbour offsets (dx, dy) in the reference's per-particle order: the 8 immediate
/// neighbours, then the 8 at distance 2.
pub(crate) const NEIGHBOURS: [(i64, i64); 16] = [
    (-1, -1),
    (-1, 0),
    (-1, 1),
    (0, -1),
    (1, -1),
    (1, 0),
    (0, 1),
    (1, 1),
    (-2, -2),
    (-2, 0),
    (-2, 2),
    (0, -2),
    (2, -2),
    (2, 0),
    (0, 2),
    (2, 2),
];

/// Settings of one simulation (already checked and in metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClothSettings {
    /// Relaxation rounds per step, 1 (steep slopes) to 3 (flat); higher is stiffer.
    pub rigidness: u8,
    /// Verlet time step (dimensionless; 0.65 in the paper).
    pub time_step: f64,
    /// Iteration cap.
    pub max_iterations: u32,
    /// Run the slope post-processing.
    pub slope_smooth: bool,
    /// Largest terrain height step between neighbours (metres) that the slope
    /// post-processing follows (0.3 m in the reference).
    pub slope_step_m: f64,
}

/// What the simulation produced.
#[derive(Debug, Clone)]
pub struct ClothState {
    /// Particles along x.
    pub width: usize,
    /// Particles along y.
    pub height: usize,
    /// Inverted height of each particle (metres, `-z`), row-major (`j * width + i`).
    pub pos: Vec<f64>,
    /// Whether each particle ended pinned to the terrain.
    pub pinned: Vec<bool>,
    /// Iterations run.
    pub iterations: u32,
    /// True when the early stop ended the run before the cap.
    pub converged: bool,
    /// Particles pinned by the slope post-processing.
    pub slope_pinned: usize,
}

/// Drops a cloth of `width × height` particles, starting at inverted height `start`, onto the
/// inverted terrain `terrain` (metres, one finite value per particle, row-major).
///
/// # Panics
/// Never on data: callers pass `terrain.len() == width * height` (checked by a debug assert).
pub fn simulate(
    width: usize,
    height: usize,
    terrain: &[f64],
    start: f64,
    s: &ClothSettings,
) -> ClothState {
    debug_assert_eq!(terrain.len(), width * height);
    let n = width * height;
    let mut pos = vec![start; n];
    let mut old = vec![start; n];
    let mut movable = vec![true; n];
    let dt2 = s.time_step * s.time_step;
    let displacement = -GRAVITY * dt2 * dt2;
    let r = s.rigidness as usize;
    let double = if r > 14 { 0.5 } else { DOUBLE_MOVE[r] };
    let single = if r > 14 { 1.0 } else { SINGLE_MOVE[r] };
    let offsets: Vec<isize> = NEIGHBOURS
        .iter()
        .map(|&(dx, dy)| (dy * width as i64 + dx) as isize)
        .collect();

    // Particles whose constraint pass can still move something: movable, or next to one.
    let mut active: Vec<usize> = (0..n).collect();
    let mut iterations = 0;
    let mut converged = false;
    for it in 0..s.max_iterations {
        iterations = it + 1;
        for k in 0..n {
            if movable[k] {
                let h = pos[k];
                pos[k] = h + (h - old[k]) * (1.0 - DAMPING) + displacement;
                old[k] = h;
            }
        }
        let grid = Grid {
            width,
            height,
            offsets: &offsets,
            double,
            single,
        };
        constraint_pass(&mut pos, &movable, &active, &grid);
        let mut max_diff: f64 = 0.0;
        for k in 0..n {
            if movable[k] {
                max_diff = max_diff.max((old[k] - pos[k]).abs());
            }
        }
        let mut still_movable = 0usize;
        for k in 0..n {
            if pos[k] < terrain[k] {
                if movable[k] {
                    pos[k] = terrain[k];
                }
                movable[k] = false;
            }
            still_movable += movable[k] as usize;
        }
        // The reference keeps iterating a fully pinned cloth (its early stop needs a non-zero
        // move); nothing can change any more, so we stop.
        if still_movable == 0 || (max_diff != 0.0 && max_diff < EARLY_STOP_M) {
            converged = true;
            break;
        }
        if it % 8 == 7 {
            active.retain(|&k| movable[k] || has_movable_neighbour(k, width, height, &movable));
        }
    }

    let slope_pinned = if s.slope_smooth {
        slope_post_process(
            width,
            height,
            terrain,
            &mut pos,
            &mut movable,
            s.slope_step_m,
        )
    } else {
        0
    };
    ClothState {
        width,
        height,
        pos,
        pinned: movable.iter().map(|m| !m).collect(),
        iterations,
        converged,
        slope_pinned,
    }
}

/// What the constraint pass needs to know of the grid.
struct Grid<'a> {
    width: usize,
    height: usize,
    offsets: &'a [isize],
    double: f64,
    single: f64,
}

/// Rows per band of the parallel constraint pass (wide, so that few rows are out of the
/// row-major order), and rows done per phase.
const BAND_ROWS: usize = 64;
const HALF_BAND: usize = BAND_ROWS / 2;

/// The internal-force pass over the active particles. Rows are cut into bands of 64; in phase
/// one the first 32 rows of every band are processed, in phase two the last 32. A particle touches
/// only the rows within 2 of its own, so in each phase the bands touch disjoint rows and run in
/// parallel, each in row-major order. The schedule is fixed, so the result does not depend on
/// the number of threads; it differs from one row-major sweep only in the order of rows.
fn constraint_pass(pos: &mut [f64], movable: &[bool], active: &[usize], g: &Grid) {
    use rayon::prelude::*;
    let w = g.width;
    for phase in 0..2 {
        let mut jobs: Vec<(&mut [f64], usize, &[usize])> = Vec::new();
        let mut rest: &mut [f64] = &mut pos[..];
        let mut rest_row = 0;
        let mut band_start = 0;
        while band_start < g.height {
            let a = band_start + phase * HALF_BAND;
            let e = (a + HALF_BAND).min(g.height);
            band_start += BAND_ROWS;
            if a >= e {
                continue;
            }
            let lo = a.saturating_sub(2);
            let hi = (e + 2).min(g.height);
            let taken = std::mem::take(&mut rest);
            let (_, r) = taken.split_at_mut((lo - rest_row) * w);
            let (window, r) = r.split_at_mut((hi - lo) * w);
            rest = r;
            rest_row = hi;
            let ka = active.partition_point(|&k| k < a * w);
            let kb = active.partition_point(|&k| k < e * w);
            if ka < kb {
                jobs.push((window, lo * w, &active[ka..kb]));
            }
        }
        jobs.into_par_iter()
            .for_each(|(window, base, act)| relax(window, base, movable, act, g));
    }
}

/// The constraint updates of the particles `act` (global indices) on `win`, the rows of `pos`
/// from global index `base` on.
fn relax(win: &mut [f64], base: usize, movable: &[bool], act: &[usize], g: &Grid) {
    let (width, height) = (g.width as i64, g.height as i64);
    for &k in act {
        let (i, j) = ((k as i64) % width, (k as i64) / width);
        let interior = i >= 2 && j >= 2 && i + 2 < width && j + 2 < height;
        // pos[k] lives in a register through its 16 updates (no neighbour is k itself).
        let kl = k - base;
        let mut pk = win[kl];
        let mk = movable[k];
        for (t, &(dx, dy)) in NEIGHBOURS.iter().enumerate() {
            let q = if interior {
                (k as isize + g.offsets[t]) as usize
            } else {
                let (qi, qj) = (i + dx, j + dy);
                if qi < 0 || qj < 0 || qi >= width || qj >= height {
                    continue;
                }
                (qj * width + qi) as usize
            };
            let ql = q - base;
            // Branch-free form of the four (movable k, movable q) cases; a zero factor leaves
            // a height as it is.
            let pq = win[ql];
            let (fk, fq) = match (mk, movable[q]) {
                (true, true) => (g.double, g.double),
                (true, false) => (g.single, 0.0),
                (false, true) => (0.0, g.single),
                (false, false) => (0.0, 0.0),
            };
            // pk + (pq - pk)·fk as (1 - fk)·pk + fk·pq: one multiply-add on the chain through
            // pk instead of three operations.
            win[ql] = pq - (pq - pk) * fq;
            pk = pk * (1.0 - fk) + pq * fk;
        }
        win[kl] = pk;
    }
}

fn has_movable_neighbour(k: usize, width: usize, height: usize, movable: &[bool]) -> bool {
    let (i, j) = ((k % width) as i64, (k / width) as i64);
    NEIGHBOURS.iter().any(|&(dx, dy)| {
        let (qi, qj) = (i + dx, j + dy);
        qi >= 0
            && qj >= 0
            && qi < width as i64
            && qj < height as i64
            && movable[qj as usize * width + qi as usize]
    })
}

/// The 4-neighbours of particle `k` in a `width` × `height` grid that lie inside it, in the
/// reference's order: left, right, below, above.
fn neighbours4(k: usize, width: usize, height: usize) -> impl Iterator<Item = usize> {
    let (cx, cy) = (k % width, k / width);
    [
        (cx > 0).then(|| k - 1),
        (cx + 1 < width).then(|| k + 1),
        (cy > 0).then(|| k - width),
        (cy + 1 < height).then(|| k + width),
    ]
    .into_iter()
    .flatten()
}

/// The reference's `movableFilter`: returns how many particles it pinned.
fn slope_post_process(
    width: usize,
    height: usize,
    terrain: &[f64],
    pos: &mut [f64],
    movable: &mut [bool],
    step: f64,
) -> usize {
    let n = width * height;
    let mut visited = vec![false; n];
    let mut c_pos = vec![0usize; n];
    let mut pinned = 0;
    // The reference scans x outer, y inner.
    for x in 0..width {
        for y in 0..height {
            let start = y * width + x;
            if !movable[start] || visited[start] {
                continue;
            }
            // Breadth-first search of the 4-connected group of movable particles; `links[c]`
            // lists the group-local indices of the movable 4-neighbours of `group[c]`.
            let mut group = vec![start];
            let mut links: Vec<Vec<usize>> = Vec::new();
            visited[start] = true;
            c_pos[start] = 0;
            let mut head = 0;
            while head < group.len() {
                let k = group[head];
                head += 1;
                let mut link = Vec::with_capacity(4);
                for q in neighbours4(k, width, height) {
                    if movable[q] {
                        if !visited[q] {
                            visited[q] = true;
                            c_pos[q] = group.len();
                            link.push(group.len());
                            group.push(q);
                        } else {
                            link.push(c_pos[q]);
                        }
                    }
                }
                links.push(link);
            }
            if group.len() <= MIN_GROUP_FOR_SLOPE {
                continue;
            }
            // Edge particles: next to a pinned particle over a gentle terrain step.
            let mut queue = VecDeque::new();
            let mut seen = vec![false; group.len()];
            for (c, &k) in group.iter().enumerate() {
                for q in neighbours4(k, width, height) {
                    if !movable[q] && (terrain[k] - terrain[q]).abs() < step {
                        if movable[k] {
                            pos[k] = terrain[k];
                            pinned += 1;
                        }
                        movable[k] = false;
                        queue.push_back(c);
                        seen[c] = true;
                        break;
                    }
                }
            }
            // Grow from the edges over gentle terrain steps.
            while let Some(c) = queue.pop_front() {
                let kc = group[c];
                for &d in &links[c] {
                    let kd = group[d];
                    if (terrain[kc] - terrain[kd]).abs() < step {
                        if movable[kd] {
                            pos[kd] = terrain[kd];
                            pinned += 1;
                        }
                        movable[kd] = false;
                        if !seen[d] {
                            seen[d] = true;
                            queue.push_back(d);
                        }
                    }
                }
            }
        }
    }
    pinned
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings(rigidness: u8, slope: bool) -> ClothSettings {
        ClothSettings {
            rigidness,
            time_step: 0.65,
            max_iterations: 600,
            slope_smooth: slope,
            slope_step_m: 0.3,
        }
    }

    #[test]
    fn falls_exactly_as_the_reference_in_free_fall() {
        // One deep terrain particle far below; the others fall freely for one and two steps.
        let (w, h) = (6, 6);
        let terrain = vec![-1000.0; w * h];
        let mut s = settings(1, false);
        s.max_iterations = 1;
        let st = simulate(w, h, &terrain, 0.0, &s);
        let d = 0.2 * 0.65f64.powi(4);
        assert!((st.pos[14] + d).abs() < 1e-12, "{}", st.pos[14]);
        s.max_iterations = 2;
        let st = simulate(w, h, &terrain, 0.0, &s);
        assert!(
            (st.pos[14] + d + d * 0.99 + d).abs() < 1e-12,
            "{}",
            st.pos[14]
        );
    }

    #[test]
    fn flat_terrain_pins_every_particle_on_it() {
        let (w, h) = (20, 15);
        let terrain = vec![-3.0; w * h];
        let st = simulate(w, h, &terrain, 0.05 - 3.0, &settings(2, true));
        assert!(st.pinned.iter().all(|&p| p));
        assert!(st.pos.iter().all(|&p| (p + 3.0).abs() < 1e-12));
        assert!(st.iterations < 600);
    }

    #[test]
    fn cloth_spans_a_narrow_pit_but_follows_a_wide_valley() {
        // Inverted terrain: a narrow deep pit (an object above ground in the real cloud) must be
        // spanned; the ground around stays pinned.
        let (w, h) = (40, 40);
        let mut terrain = vec![0.0; w * h];
        for j in 18..22 {
            for i in 18..22 {
                terrain[j * w + i] = -5.0; // a 2 m x 2 m (at 0.5 m) box, 5 m tall
            }
        }
        let st = simulate(w, h, &terrain, 0.05, &settings(2, true));
        for j in 18..22 {
            for i in 18..22 {
                let k = j * w + i;
                assert!(
                    st.pos[k] > -0.5,
                    "cloth sank into the box at ({i},{j}): {}",
                    st.pos[k]
                );
            }
        }
        assert!(st.pinned[5 * w + 5]);
        assert!((st.pos[5 * w + 5]).abs() < 1e-9);
    }

    #[test]
    fn slope_post_processing_pins_a_gentle_movable_group() {
        // Terrain sloping away in a big region: without post-processing some particles stay
        // movable above it; with it they are pinned to the terrain.
        let (w, h) = (60, 60);
        let mut terrain = vec![0.0; w * h];
        for j in 0..h {
            for i in 0..w {
                // a smooth bowl 6 m deep in inverted space (a mound in the real cloud)
                let (x, y) = (i as f64 - 30.0, j as f64 - 30.0);
                let r2 = x * x + y * y;
                terrain[j * w + i] = -6.0 * (-r2 / 200.0).exp();
            }
        }
        let plain = simulate(w, h, &terrain, 0.05, &settings(3, false));
        let smooth = simulate(w, h, &terrain, 0.05, &settings(3, true));
        let err = |st: &ClothState| {
            st.pos
                .iter()
                .zip(&terrain)
                .map(|(p, t)| (p - t).abs())
                .fold(0.0, f64::max)
        };
        assert!(smooth.slope_pinned > 0);
        assert!(err(&smooth) < err(&plain));
        assert!(err(&smooth) < 0.3, "{}", err(&smooth));
    }

    #[test]
    fn same_cloth_whatever_the_number_of_threads() {
        // A rough terrain on a grid taller than several bands.
        let (w, h) = (37, 75);
        let terrain: Vec<f64> = (0..w * h)
            .map(|k| {
                let (i, j) = ((k % w) as f64, (k / w) as f64);
                -2.0 * ((i / 5.0).sin() * (j / 7.0).cos()).abs()
                    - if (i as usize + j as usize) % 11 == 0 {
                        3.0
                    } else {
                        0.0
                    }
            })
            .collect();
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| simulate(w, h, &terrain, 0.05, &settings(2, true)))
        };
        let (a, b) = (run(1), run(3));
        assert_eq!(a.pos, b.pos);
        assert_eq!(a.iterations, b.iterations);
        assert!(a.pinned.iter().any(|&p| p) && a.pinned.iter().any(|&p| !p));
    }

    #[test]
    fn tiny_cloths_do_not_panic() {
        for (w, h) in [(1, 1), (1, 5), (5, 1), (2, 2), (4, 4)] {
            let terrain = vec![1.0; w * h];
            let st = simulate(w, h, &terrain, 1.05, &settings(2, true));
            assert!(st.pos.iter().all(|p| p.is_finite()));
        }
    }
}

//! A bounded, order-free sample of a block's points, for the canopy structure.
//!
//! The unseen-crop model needs the shape of the canopy (its surface and how deep the camera saw
//! into it), not every point. Each point gets a hash of its coordinates; the sample is the `cap`
//! points with the smallest hashes (a bottom-k sample; ties broken by the coordinates' bits).
//! That set is a function of the offered points alone: the same whatever the order in which they
//! arrive, how the work was split into partial samples, or the thread count. [`points`] gives it
//! in the canonical order of [`orchard_core::point_order`].
//!
//! The sample holds the points whose hash is at most a bound, and at most `cap` + `cap`/4 of
//! them: when more come, it keeps the `cap` smallest and lowers the bound to the largest hash
//! kept (a point above the bound can never be among the `cap` smallest). So memory is bounded
//! by 1.25 × `cap` points per block however many are offered, and after the first few multiples
//! of `cap` nearly every point costs only its hash. A partial sample started with
//! [`CanopySample::empty_like`] inherits the bound of the sample it will be merged into.
//!
//! [`points`]: CanopySample::points

use orchard_core::random::splitmix64;

/// Points kept per block at most unless the caller says otherwise: the unseen-crop model's
/// default `max_points` (≈ 1.4 MB per block, 1.8 MB while filling).
pub const DEFAULT_CAP: usize = 60_000;

/// The tie-break of the sample's order among equal hashes: the coordinates' bits.
#[inline]
fn bits(p: &[f64; 3]) -> [u64; 3] {
    p.map(f64::to_bits)
}

/// Held points, in multiples of the cap, up to which [`CanopySample::merge_all`] gathers
/// before it cuts (the memory of one block's merge for that moment: 2 × 60 000 × 24 bytes =
/// 2.9 MB by default).
pub const MERGE_SLACK: usize = 2;

/// A bottom-k hash sample of points (world coordinates, metres).
#[derive(Debug, Clone)]
pub struct CanopySample {
    /// Every offered point with a hash at most `bound` (not yet cut to `cap`). The hashes are
    /// not stored (24 rather than 32 bytes a point): they are recomputed when the sample is cut.
    held: Vec<[f64; 3]>,
    /// No point with a larger hash can be among the `cap` smallest.
    bound: u64,
    cap: usize,
    /// Points offered (before sampling).
    pub offered: u64,
}

impl Default for CanopySample {
    fn default() -> Self {
        CanopySample::with_cap(DEFAULT_CAP)
    }
}

impl PartialEq for CanopySample {
    fn eq(&self, other: &Self) -> bool {
        self.offered == other.offered && self.cap == other.cap && self.points() == other.points()
    }
}

/// Hash of a point's coordinates (bit patterns; the same point always gets the same hash).
#[inline]
fn point_hash(x: f64, y: f64, z: f64) -> u64 {
    splitmix64(splitmix64(splitmix64(x.to_bits()) ^ y.to_bits()) ^ z.to_bits())
}

impl CanopySample {
    /// An empty sample that keeps at most `cap` points (0: keeps nothing, only counts).
    pub fn with_cap(cap: usize) -> Self {
        CanopySample {
            held: Vec::new(),
            bound: u64::MAX,
            cap,
            offered: 0,
        }
    }

    /// An empty sample with this one's cap and bound, for a later part of the same stream that
    /// will be [`merge`](Self::merge)d into this one: it drops at once the points this one
    /// would refuse.
    pub fn empty_like(&self) -> Self {
        CanopySample {
            held: Vec::new(),
            bound: self.bound,
            cap: self.cap,
            offered: 0,
        }
    }

    /// Share of the offered points that are kept (1 when none was offered).
    pub fn rate(&self) -> f64 {
        if self.offered == 0 {
            1.0
        } else {
            self.len() as f64 / self.offered as f64
        }
    }

    /// Number of kept points.
    pub fn len(&self) -> usize {
        self.held.len().min(self.cap)
    }

    /// True when nothing is kept.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The kept points in the canonical order of [`orchard_core::point_order::compare_points`]
    /// (a sorted copy): a function of the offered point set alone.
    pub fn points(&self) -> Vec<[f64; 3]> {
        let mut held = self.held.clone();
        cut_to_smallest(&mut held, self.cap);
        orchard_core::point_order::sort_points(&mut held);
        held
    }

    /// Offers one point.
    #[inline]
    pub fn offer(&mut self, x: f64, y: f64, z: f64) {
        self.offered += 1;
        if self.cap > 0 {
            let hash = point_hash(x, y, z);
            if hash <= self.bound {
                self.hold([x, y, z]);
            }
        }
    }

    /// Holds `p` (its hash is within the bound), cutting back to the cap when over the limit.
    #[inline]
    fn hold(&mut self, p: [f64; 3]) {
        if self.held.len() == self.held.capacity() {
            // grow by doubling, but never past the limit (a Vec would overshoot it)
            let room = self.limit() + 1 - self.held.len();
            self.held.reserve_exact(self.held.len().max(64).min(room));
        }
        self.held.push(p);
        if self.held.len() > self.limit() {
            self.compact();
        }
    }

    /// Adds another part of the same stream (any part, in any order), keeping the cap.
    pub fn merge(&mut self, other: &CanopySample) {
        self.offered += other.offered;
        if self.cap == 0 {
            return;
        }
        for p in &other.held {
            if point_hash(p[0], p[1], p[2]) <= self.bound {
                self.hold(*p);
            }
        }
    }

    /// [`merge`](Self::merge) of every sample of `others` (parts of the same stream, in any
    /// order): the same sample, but cut back to the cap only when the held points exceed
    /// [`MERGE_SLACK`] times the cap, and once at the end, instead of every quarter of the cap.
    /// A block's first round of the read brings several times the cap at once, and each cut
    /// costs a hash and a selection step per held point.
    pub fn merge_all<'a>(&mut self, others: impl IntoIterator<Item = &'a CanopySample>) {
        let others: Vec<&CanopySample> = others.into_iter().collect();
        self.offered += others.iter().map(|o| o.offered).sum::<u64>();
        if self.cap == 0 {
            return;
        }
        let batch = self.cap.saturating_mul(MERGE_SLACK).max(self.limit());
        // one allocation for what may come (at most the batch)
        let incoming: usize = others.iter().map(|o| o.held.len()).sum();
        let room = (batch + 1).saturating_sub(self.held.len());
        self.held.reserve_exact(incoming.min(room));
        // the hashes of held[known..], so that a cut does not hash those points again
        let mut known = self.held.len();
        let mut hashes: Vec<u64> = Vec::new();
        for other in others {
            for p in &other.held {
                let h = point_hash(p[0], p[1], p[2]);
                if h <= self.bound {
                    self.held.push(*p);
                    hashes.push(h);
                    if self.held.len() > batch {
                        self.cut_hashed(known, &mut hashes);
                        known = 0;
                    }
                }
            }
        }
        if self.held.len() > self.limit() {
            self.cut_hashed(known, &mut hashes);
        }
        // back to the memory of a sample filled point by point
        if self.held.capacity() > self.limit() + 1 {
            self.held.shrink_to(self.limit() + 1);
        }
    }

    /// Cuts to the cap (lowering the bound) when `hashes` are the hashes of `held[known..]`;
    /// afterwards they are the hashes of all the held points.
    fn cut_hashed(&mut self, known: usize, hashes: &mut Vec<u64>) {
        if known > 0 {
            let mut all: Vec<u64> = self.held[..known]
                .iter()
                .map(|p| point_hash(p[0], p[1], p[2]))
                .collect();
            all.extend_from_slice(hashes);
            *hashes = all;
        }
        if let Some(h) = cut_hashed_to_smallest(&mut self.held, hashes, self.cap) {
            self.bound = self.bound.min(h);
        }
    }

    /// Bytes the held points take (their allocation, 24 bytes a point).
    pub fn held_bytes(&self) -> usize {
        self.held.capacity() * std::mem::size_of::<[f64; 3]>()
    }

    /// Moves the held points out (cut to the cap first, lowering the bound), keeping the cap,
    /// the bound and the offered count: the sample goes on refusing what it refused, and
    /// [`restore`](Self::restore) of the taken points (at any later time, in any order) gives
    /// the sample it would have been. For spilling a block's sample to disk during a read.
    pub fn take_held(&mut self) -> Vec<[f64; 3]> {
        self.compact();
        std::mem::take(&mut self.held)
    }

    /// Puts back points taken by [`take_held`](Self::take_held) (the offered count is not
    /// changed: they were counted when first offered).
    pub fn restore(&mut self, points: &[[f64; 3]]) {
        if self.cap == 0 {
            return;
        }
        for p in points {
            if point_hash(p[0], p[1], p[2]) <= self.bound {
                self.hold(*p);
            }
        }
    }

    /// Most points held before cutting back to the cap (each cut costs O(held), so the slack
    /// spreads the cuts out).
    fn limit(&self) -> usize {
        self.cap + (self.cap / 4).max(16)
    }

    /// Keeps the `cap` smallest and lowers the bound to the largest hash kept.
    fn compact(&mut self) {
        if let Some(h) = cut_to_smallest(&mut self.held, self.cap) {
            self.bound = self.bound.min(h);
        }
    }
}

/// Cuts `v` to its `cap` smallest points in the sample's order (in no particular order);
/// returns the largest hash kept when it cut anything.
///
/// The cut hash `t` is the `cap`-th smallest of the hashes (a selection over plain integers):
/// every point below it is kept, and of the points at it (duplicates of one point, but for a
/// 64-bit collision) the smallest by their bits fill the rest.
fn cut_to_smallest(v: &mut Vec<[f64; 3]>, cap: usize) -> Option<u64> {
    if v.len() <= cap {
        return None;
    }
    if cap == 0 {
        v.clear();
        return None;
    }
    // The hashes are computed once per cut (8 bytes a point, only while cutting).
    let mut hashes: Vec<u64> = v.iter().map(|p| point_hash(p[0], p[1], p[2])).collect();
    cut_hashed_to_smallest(v, &mut hashes, cap)
}

/// [`cut_to_smallest`] of `v` whose hashes are `hashes` (one per point, in the same order):
/// both are cut alike.
fn cut_hashed_to_smallest(v: &mut Vec<[f64; 3]>, hashes: &mut Vec<u64>, cap: usize) -> Option<u64> {
    debug_assert_eq!(v.len(), hashes.len());
    if v.len() <= cap {
        return None;
    }
    if cap == 0 {
        v.clear();
        hashes.clear();
        return None;
    }
    let mut scratch = hashes.clone();
    let (_, &mut t, _) = scratch.select_nth_unstable(cap - 1);
    drop(scratch);
    let below = hashes.iter().filter(|&&h| h < t).count();
    // the points at the cut hash, smallest bits first, as many as there is room for
    let mut at: Vec<[u64; 3]> = v
        .iter()
        .zip(hashes.iter())
        .filter(|(_, &h)| h == t)
        .map(|(p, _)| bits(p))
        .collect();
    at.sort_unstable();
    // below < cap, and at least cap - below points sit at the cut: room ≥ 1
    let room = cap - below;
    let last = at[room - 1];
    let mut last_left = at[..room].iter().filter(|&&b| b == last).count();
    // the kept points (and their hashes) moved to the front, in their order
    let mut w = 0;
    for r in 0..v.len() {
        let h = hashes[r];
        let keep = match h.cmp(&t) {
            std::cmp::Ordering::Less => true,
            std::cmp::Ordering::Greater => false,
            std::cmp::Ordering::Equal => {
                let b = bits(&v[r]);
                if b < last {
                    true
                } else if b == last && last_left > 0 {
                    last_left -= 1;
                    true
                } else {
                    false
                }
            }
        };
        if keep {
            v[w] = v[r];
            hashes[w] = h;
            w += 1;
        }
    }
    v.truncate(w);
    hashes.truncate(w);
    Some(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn points(n: usize) -> Vec<[f64; 3]> {
        (0..n)
            .map(|i| {
                let t = i as f64;
                [t * 0.001, (t * 0.37).sin(), (t * 0.11).cos()]
            })
            .collect()
    }

    impl CanopySample {
        /// This sample after offering `pts`.
        fn with_points(mut self, pts: &[[f64; 3]]) -> CanopySample {
            for p in pts {
                self.offer(p[0], p[1], p[2]);
            }
            self
        }
    }

    fn sample_of(pts: &[[f64; 3]], cap: usize) -> CanopySample {
        let mut s = CanopySample::with_cap(cap);
        for p in pts {
            s.offer(p[0], p[1], p[2]);
        }
        s
    }

    #[test]
    fn sample_is_the_same_however_the_stream_is_split_or_ordered() {
        let pts = points(20_000);
        let whole = sample_of(&pts, 1000);
        assert_eq!(whole.len(), 1000, "exactly the cap is kept");
        assert_eq!(whole.offered, 20_000);
        assert!((whole.rate() - 0.05).abs() < 1e-12);
        let reference = whole.points();
        // the kept points are the 1000 smallest hashes of all points
        let mut hashes: Vec<u64> = pts.iter().map(|p| point_hash(p[0], p[1], p[2])).collect();
        hashes.sort_unstable();
        let mut kept: Vec<u64> = reference
            .iter()
            .map(|p| point_hash(p[0], p[1], p[2]))
            .collect();
        kept.sort_unstable();
        assert_eq!(kept, hashes[..1000]);
        for parts in [2usize, 3, 7, 50] {
            // parts merged in file order, through bounded partials, and in reverse order
            let mut merged = CanopySample::with_cap(1000);
            for chunk in pts.chunks(pts.len().div_ceil(parts)) {
                let mut s = merged.empty_like();
                for p in chunk {
                    s.offer(p[0], p[1], p[2]);
                }
                merged.merge(&s);
            }
            assert_eq!(merged.points(), reference, "{parts} parts");
            assert_eq!(merged.offered, 20_000);
            let mut backwards = CanopySample::with_cap(1000);
            for chunk in pts.chunks(pts.len().div_ceil(parts)).rev() {
                backwards.merge(&sample_of(chunk, 1000));
            }
            assert_eq!(backwards, merged, "{parts} parts, reversed");
            // all parts at once (many times the cap before the first cut), in both orders
            let samples: Vec<CanopySample> = pts
                .chunks(pts.len().div_ceil(parts))
                .map(|c| sample_of(c, 1000))
                .collect();
            let mut at_once = CanopySample::with_cap(1000);
            at_once.merge_all(&samples);
            assert_eq!(at_once, merged, "{parts} parts at once");
            assert!(at_once.held.len() <= at_once.limit());
            assert!(at_once.held_bytes() <= (at_once.limit() + 1) * 24);
            let mut at_once_back = CanopySample::with_cap(1000);
            at_once_back.merge_all(samples.iter().rev());
            assert_eq!(at_once_back, merged, "{parts} parts at once, reversed");
            // and onto a sample that already holds a part
            let mut onto = sample_of(&pts[..3000], 1000);
            let rest: Vec<CanopySample> = pts[3000..]
                .chunks(pts.len().div_ceil(parts))
                .map(|c| onto.empty_like().with_points(c))
                .collect();
            onto.merge_all(&rest);
            assert_eq!(onto, merged, "{parts} parts onto a filled sample");
        }
        let mut reversed = pts.clone();
        reversed.reverse();
        assert_eq!(sample_of(&reversed, 1000).points(), reference);
    }

    #[test]
    fn points_taken_out_and_restored_later_give_the_same_sample() {
        let pts = points(20_000);
        let whole = sample_of(&pts, 1000);
        for every in [700usize, 3_000, 9_999] {
            let mut s = CanopySample::with_cap(1000);
            let mut taken = Vec::new();
            for (i, p) in pts.iter().enumerate() {
                s.offer(p[0], p[1], p[2]);
                if i % every == every - 1 {
                    let t = s.take_held();
                    assert!(t.len() <= 1000 && s.held_bytes() == 0);
                    taken.push(t);
                }
            }
            assert_ne!(
                s.points(),
                whole.points(),
                "the sample lacks the taken points"
            );
            for t in taken.iter().rev() {
                s.restore(t);
            }
            assert_eq!(s, whole, "taken every {every} points");
        }
    }

    #[test]
    fn under_the_cap_every_point_is_kept_and_cap_zero_keeps_none() {
        let pts = points(50);
        let small = sample_of(&pts, 100_000);
        assert_eq!(small.len(), 50);
        let mut sorted = pts.clone();
        orchard_core::point_order::sort_points(&mut sorted);
        assert_eq!(small.points(), sorted);
        let none = sample_of(&pts, 0);
        assert!(none.is_empty());
        assert_eq!(none.offered, 50);
        // duplicated points are kept as often as they come, within the cap
        let twice: Vec<[f64; 3]> = pts.iter().chain(&pts).copied().collect();
        assert_eq!(sample_of(&twice, 1000).len(), 100);
        assert_eq!(sample_of(&twice, 30).len(), 30);
        let backwards: Vec<[f64; 3]> = twice.iter().rev().copied().collect();
        assert_eq!(
            sample_of(&twice, 30).points(),
            sample_of(&backwards, 30).points()
        );
    }
}

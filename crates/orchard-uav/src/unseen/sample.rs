//! A bounded, order-free sample of a block's points, for the canopy structure.
//!
//! The unseen-crop model needs the shape of the canopy (its surface and how deep the camera saw
//! into it), not every point. Each point gets a hash of its coordinates; the sample keeps the
//! points whose hash is below a threshold, and halves the threshold whenever more than `cap`
//! points are kept. The kept set is therefore "every point with hash < T" for the largest
//! threshold of the ladder that fits the cap, whatever the order in which the points arrive or
//! how the work was split, and merging partial samples in file order gives the same points in the
//! same order for any thread count. Memory is bounded by `cap` points per block.

use orchard_core::random::splitmix64;

/// Points kept per block at most (≈ 6 MB per block).
pub const DEFAULT_CAP: usize = 250_000;

/// A bottom-threshold hash sample of points (world coordinates, metres).
#[derive(Debug, Clone, PartialEq)]
pub struct CanopySample {
    /// Kept points.
    pub xyz: Vec<[f64; 3]>,
    hashes: Vec<u64>,
    threshold: u64,
    cap: usize,
    /// Points offered (before sampling).
    pub offered: u64,
}

impl Default for CanopySample {
    fn default() -> Self {
        CanopySample::with_cap(DEFAULT_CAP)
    }
}

/// Hash of a point's coordinates (bit patterns; the same point always gets the same hash).
#[inline]
fn point_hash(x: f64, y: f64, z: f64) -> u64 {
    splitmix64(splitmix64(splitmix64(x.to_bits()) ^ y.to_bits()) ^ z.to_bits())
}

impl CanopySample {
    /// An empty sample that keeps at most `cap` points (at least 1).
    pub fn with_cap(cap: usize) -> Self {
        CanopySample {
            xyz: Vec::new(),
            hashes: Vec::new(),
            threshold: u64::MAX,
            cap: cap.max(1),
            offered: 0,
        }
    }

    /// Share of the offered points that were kept by the threshold (1 = all).
    pub fn rate(&self) -> f64 {
        self.threshold as f64 / u64::MAX as f64
    }

    /// Number of kept points.
    pub fn len(&self) -> usize {
        self.xyz.len()
    }

    /// True when nothing is kept.
    pub fn is_empty(&self) -> bool {
        self.xyz.is_empty()
    }

    /// Offers one point.
    #[inline]
    pub fn offer(&mut self, x: f64, y: f64, z: f64) {
        self.offered += 1;
        let h = point_hash(x, y, z);
        if h < self.threshold {
            self.xyz.push([x, y, z]);
            self.hashes.push(h);
            if self.xyz.len() > self.cap {
                self.shrink();
            }
        }
    }

    fn shrink(&mut self) {
        while self.xyz.len() > self.cap {
            self.threshold /= 2;
            self.filter_to_threshold();
        }
    }

    /// Appends a later part of the same stream (file order), keeping the cap.
    pub fn merge(&mut self, other: &CanopySample) {
        self.offered += other.offered;
        if other.threshold < self.threshold {
            self.threshold = other.threshold;
            self.filter_to_threshold();
        }
        let t = self.threshold;
        for (p, &h) in other.xyz.iter().zip(&other.hashes) {
            if h < t {
                self.xyz.push(*p);
                self.hashes.push(h);
            }
        }
        self.shrink();
    }

    fn filter_to_threshold(&mut self) {
        let t = self.threshold;
        let mut k = 0;
        for i in 0..self.xyz.len() {
            if self.hashes[i] < t {
                self.xyz[k] = self.xyz[i];
                self.hashes[k] = self.hashes[i];
                k += 1;
            }
        }
        self.xyz.truncate(k);
        self.hashes.truncate(k);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_is_the_same_however_the_stream_is_split() {
        let pts: Vec<[f64; 3]> = (0..20_000)
            .map(|i| {
                let t = i as f64;
                [t * 0.001, (t * 0.37).sin(), (t * 0.11).cos()]
            })
            .collect();
        let mut whole = CanopySample::with_cap(1000);
        for p in &pts {
            whole.offer(p[0], p[1], p[2]);
        }
        assert!(whole.len() <= 1000 && whole.len() > 400, "{}", whole.len());
        assert_eq!(whole.offered, 20_000);
        for parts in [2usize, 3, 7, 50] {
            let mut merged = CanopySample::with_cap(1000);
            for chunk in pts.chunks(pts.len().div_ceil(parts)) {
                let mut s = CanopySample::with_cap(1000);
                for p in chunk {
                    s.offer(p[0], p[1], p[2]);
                }
                merged.merge(&s);
            }
            assert_eq!(merged.xyz, whole.xyz, "{parts} parts");
            assert_eq!(merged.rate(), whole.rate());
        }
        let mut small = CanopySample::with_cap(100_000);
        for p in &pts[..50] {
            small.offer(p[0], p[1], p[2]);
        }
        assert_eq!(small.len(), 50, "under the cap every point is kept");
    }
}

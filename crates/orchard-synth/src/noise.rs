//! Deterministic value noise (hashed lattice values, smoothstep-trilinear interpolation), used
//! for the leaf density field, soil patches and colour variation. Pure functions of position and
//! seed, so any tile or thread computes the same field.

/// A hashed value in [0, 1) for an integer lattice point and a seed.
#[inline]
pub fn hash3(ix: i64, iy: i64, iz: i64, seed: u64) -> f64 {
    let mut h = seed
        ^ (ix as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (iy as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (iz as u64).wrapping_mul(0x1656_67B1_9E37_79F9);
    h = (h ^ (h >> 33)).wrapping_mul(0xFF51_AFD7_ED55_8CCD);
    h = (h ^ (h >> 33)).wrapping_mul(0xC4CE_B9FE_1A85_EC53);
    h ^= h >> 33;
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// floor() without the libm call (x86-64 without SSE4.1 has no floor instruction); exact for
/// |x| < 2^52.
#[inline]
pub fn fast_floor(x: f64) -> i64 {
    let i = x as i64;
    if (i as f64) > x {
        i - 1
    } else {
        i
    }
}

#[inline]
fn smooth(t: f64) -> f64 {
    t * t * (3.0 - 2.0 * t)
}

#[inline]
fn lerp(a: f64, b: f64, t: f64) -> f64 {
    a + (b - a) * t
}

/// 3D value noise in [0, 1) at `p` (metres) on a lattice of `cell` metres.
pub fn noise3(p: [f64; 3], cell: f64, seed: u64) -> f64 {
    let x = p[0] / cell;
    let y = p[1] / cell;
    let z = p[2] / cell;
    let (ix, iy, iz) = (fast_floor(x), fast_floor(y), fast_floor(z));
    let (tx, ty, tz) = (
        smooth(x - ix as f64),
        smooth(y - iy as f64),
        smooth(z - iz as f64),
    );
    let c = |dx: i64, dy: i64, dz: i64| hash3(ix + dx, iy + dy, iz + dz, seed);
    let x00 = lerp(c(0, 0, 0), c(1, 0, 0), tx);
    let x10 = lerp(c(0, 1, 0), c(1, 1, 0), tx);
    let x01 = lerp(c(0, 0, 1), c(1, 0, 1), tx);
    let x11 = lerp(c(0, 1, 1), c(1, 1, 1), tx);
    lerp(lerp(x00, x10, ty), lerp(x01, x11, ty), tz)
}

/// 2D value noise in [0, 1) at (x, y) metres on a lattice of `cell` metres.
pub fn noise2(x: f64, y: f64, cell: f64, seed: u64) -> f64 {
    let (x, y) = (x / cell, y / cell);
    let (ix, iy) = (fast_floor(x), fast_floor(y));
    let (tx, ty) = (smooth(x - ix as f64), smooth(y - iy as f64));
    let c = |dx: i64, dy: i64| hash3(ix + dx, iy + dy, 0, seed);
    lerp(lerp(c(0, 0), c(1, 0), tx), lerp(c(0, 1), c(1, 1), tx), ty)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_is_bounded_continuous_and_seeded() {
        let mut prev = noise3([0.0, 0.3, 1.2], 0.05, 1);
        let mut sum = 0.0;
        for i in 1..2000 {
            let p = [i as f64 * 0.0005, 0.3, 1.2];
            let v = noise3(p, 0.05, 1);
            assert!((0.0..1.0).contains(&v));
            assert!((v - prev).abs() < 0.05, "jump at {i}");
            prev = v;
            sum += noise3([i as f64 * 0.37, i as f64 * 0.11, 0.0], 0.05, 1);
        }
        let mean = sum / 1999.0;
        assert!((mean - 0.5).abs() < 0.05, "mean {mean}");
        assert_ne!(
            noise3([0.01, 0.02, 0.03], 0.05, 1),
            noise3([0.01, 0.02, 0.03], 0.05, 2)
        );
        assert_eq!(noise2(1.234, 5.678, 0.5, 9), noise2(1.234, 5.678, 0.5, 9));
    }
}

//! `f64::floor` without a library call, for the grid keys of the hot loops.
//!
//! On the baseline x86-64 target (no SSE4.1 `roundsd`) `f64::floor` is a call into the
//! compiler's software `floor`, and the detector's grids take several floors per point and
//! query (cell keys, the cell ranges of a neighbourhood). [`floor`] gives the same bits for
//! every input (NaN, infinities and −0.0 included) with a truncating conversion, a compare and
//! a subtraction, inlined.

/// 2⁵²: every `f64` at least this large in magnitude is an integer.
const INTEGRAL: f64 = 4_503_599_627_370_496.0;

/// The largest integer not above `x`: bit for bit `x.floor()` (NaN stays NaN, ±∞ and
/// integers are returned as they are, −0.0 stays −0.0).
#[inline(always)]
pub fn floor(x: f64) -> f64 {
    // false for NaN: NaN, infinities and the large (integral) values are their own floor
    if x.abs() < INTEGRAL {
        // |x| < 2⁵²: the conversion truncates towards zero, exactly, and back is exact
        let t = x as i64 as f64;
        if t > x {
            t - 1.0
        } else {
            // keeps the sign of a zero (−0.0 and −0.3 + 0.3 rounding to −0.0)
            t.copysign(x)
        }
    } else {
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_gives_the_bits_of_the_library_floor() {
        let mut specials = vec![
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            1.5,
            -1.5,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
            5e-324,
            -5e-324,
            0.999_999_999_999_999_9,
            -0.999_999_999_999_999_9,
            INTEGRAL,
            -INTEGRAL,
            INTEGRAL - 0.5,
            -(INTEGRAL - 0.5),
            INTEGRAL * 2.0 + 2.0,
            9.223_372_036_854_775e18,
            -9.223_372_036_854_775e18,
            1e300,
            -1e300,
            f64::MAX,
            f64::MIN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        // integers and their neighbours on both sides, at many magnitudes
        for e in -60..=60 {
            let v = 2f64.powi(e);
            for w in [v, v * 3.0, v * 1.37, v * 7.9] {
                for s in [1.0, -1.0] {
                    let x = s * w;
                    specials.extend([
                        x,
                        f64::from_bits(x.to_bits() + 1),
                        f64::from_bits(x.to_bits() - 1),
                    ]);
                }
            }
        }
        // a seeded spread of ordinary values (grid keys: metres over a cell size)
        let mut state = 7u64;
        for _ in 0..200_000 {
            state = crate::random::splitmix64(state);
            let u = (state >> 11) as f64 / (1u64 << 53) as f64;
            specials.push((u - 0.5) * 2e4);
            specials.push(f64::from_bits(state));
        }
        for x in specials {
            let (got, want) = (floor(x), x.floor());
            assert!(
                got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()),
                "floor({x:e}) = {got:e}, not {want:e}"
            );
        }
        assert!(floor(f64::NAN).is_nan());
        assert_eq!(floor(-0.0).to_bits(), (-0.0f64).to_bits());
    }
}

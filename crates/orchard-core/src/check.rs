//! Parameter checks shared by every stage's `check()`: one wording for each rule, and the
//! offending value in the message.

use crate::{Error, Result};

/// Fails with a parameter error naming `name` unless `v` is finite and > 0.
pub fn positive(name: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::param(
            name,
            format!("must be a finite number > 0, got {v}"),
        ))
    }
}

/// Fails with a parameter error naming `name` unless `v` is finite and ≥ 0.
pub fn non_negative(name: &str, v: f64) -> Result<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(Error::param(
            name,
            format!("must be a finite number ≥ 0, got {v}"),
        ))
    }
}

/// Fails with a parameter error naming `name` unless `r` is `[low, high]`, both finite, with
/// `low <= high`.
pub fn range(name: &str, r: [f64; 2]) -> Result<()> {
    if r[0].is_finite() && r[1].is_finite() && r[0] <= r[1] {
        Ok(())
    } else {
        Err(Error::param(
            name,
            format!("must be [low, high] with low <= high, got {r:?}"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checks_name_the_parameter_and_the_value() {
        assert!(positive("a", 1e-9).is_ok());
        for v in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = positive("a.b", v).unwrap_err().to_string();
            assert!(
                e.contains("a.b") && e.contains("> 0") && e.contains(&v.to_string()),
                "{e}"
            );
        }
        assert!(non_negative("a", 0.0).is_ok());
        for v in [-1e-9, f64::NAN, f64::NEG_INFINITY] {
            let e = non_negative("a.c", v).unwrap_err().to_string();
            assert!(e.contains("a.c") && e.contains("≥ 0"), "{e}");
        }
        assert!(range("r", [1.0, 1.0]).is_ok());
        for r in [[2.0, 1.0], [f64::NAN, 1.0], [0.0, f64::INFINITY]] {
            let e = range("r.x", r).unwrap_err().to_string();
            assert!(e.contains("r.x") && e.contains("low <= high"), "{e}");
        }
    }
}

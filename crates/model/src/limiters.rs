//! Slope limiters and branch-free min/max shared by the finite-volume schemes (the nonlinear
//! plant, the linear plant and the detectors' observers). They are selects, with no NaN handling
//! (the schemes' state checks catch NaN), so the loops that use them vectorize.

/// `max(a, b)` as a select.
#[inline(always)]
pub fn fmax(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

/// `min(a, b)` as a select.
#[inline(always)]
pub fn fmin(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

/// minmod(a, b): the smaller slope when both have the same sign, else 0.
#[inline(always)]
pub fn minmod(a: f64, b: f64) -> f64 {
    let m = if a.abs() < b.abs() { a } else { b };
    if a * b > 0.0 { m } else { 0.0 }
}

/// Monotonized-central limiter `minmod(2a, 2b, (a + b)/2)` (van Leer's MC): TVD, second order
/// away from extrema, and sharper than minmod at smooth extrema.
#[inline(always)]
pub fn mc(a: f64, b: f64) -> f64 {
    let c = 0.5 * (a + b);
    let mag = fmin(fmin(2.0 * a.abs(), 2.0 * b.abs()), c.abs());
    if a * b > 0.0 { mag.copysign(c) } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limiters_by_hand() {
        assert!((minmod(1.0, 3.0) - 1.0).abs() < 1e-15);
        assert!((minmod(-2.0, -0.5) + 0.5).abs() < 1e-15);
        assert!(minmod(1.0, -1.0).abs() < 1e-15);
        assert!((mc(1.0, 3.0) - 2.0).abs() < 1e-15); // min(2, 6, 2) = 2
        assert!((mc(1.0, 1.2) - 1.1).abs() < 1e-15); // central slope
        assert!(mc(0.0, 1.0).abs() < 1e-15);
        assert!((fmax(1.0, 2.0) - 2.0).abs() < 1e-15 && (fmin(1.0, 2.0) - 1.0).abs() < 1e-15);
    }
}

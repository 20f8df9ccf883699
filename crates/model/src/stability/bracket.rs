//! Illinois false position on a sign-changing bracket, with a bisection safeguard: the one root
//! finder of both critical-gain searches (the frequency refinement of the crossings and the
//! root-tracking reference's gain refinement).
//!
//! Each step takes the secant point `x = hi - f_hi (hi - lo)/(f_hi - f_lo)` (the midpoint when it
//! falls outside `(lo, hi)`), keeps the end on the other side of `x`, and halves the kept end's
//! value when the same end was kept twice in a row (Illinois), which makes the convergence
//! superlinear where plain false position stalls.

/// Where the iteration stopped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Bracketed {
    /// `f(x)` met the caller's `exact` test.
    Exact(f64),
    /// The bracket when `done` held or the iterations ran out, with the (Illinois-scaled)
    /// values at its ends.
    Bracket {
        lo: f64,
        hi: f64,
        f_lo: f64,
        f_hi: f64,
    },
}

/// Illinois false position on `[lo, hi]` with `f(lo) = f_lo`, `f(hi) = f_hi` on opposite sides
/// (`hi_side(f_hi)` true, `hi_side(f_lo)` false): at most `max_iter` steps, stopping when
/// `done(lo, hi)` or at an `x` with `exact(f(x))`. An error of `f` ends the search.
pub(super) fn illinois<E>(
    mut f: impl FnMut(f64) -> Result<f64, E>,
    (mut lo, mut hi): (f64, f64),
    (mut f_lo, mut f_hi): (f64, f64),
    max_iter: usize,
    done: impl Fn(f64, f64) -> bool,
    hi_side: impl Fn(f64) -> bool,
    exact: impl Fn(f64) -> bool,
) -> Result<Bracketed, E> {
    let mut side = 0i8;
    for _ in 0..max_iter {
        if done(lo, hi) {
            break;
        }
        let mut x = hi - f_hi * (hi - lo) / (f_hi - f_lo);
        if !(x > lo && x < hi) {
            x = 0.5 * (lo + hi);
        }
        let fx = f(x)?;
        if exact(fx) {
            return Ok(Bracketed::Exact(x));
        }
        if hi_side(fx) {
            hi = x;
            f_hi = fx;
            if side == 1 {
                f_lo *= 0.5;
            }
            side = 1;
        } else {
            lo = x;
            f_lo = fx;
            if side == -1 {
                f_hi *= 0.5;
            }
            side = -1;
        }
    }
    Ok(Bracketed::Bracket { lo, hi, f_lo, f_hi })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn converges_on_a_root_known_by_hand() {
        // x^3 - 2 on [0, 2]: the cube root of 2
        let f = |x: f64| Ok::<f64, ()>(x * x * x - 2.0);
        let r = illinois(
            f,
            (0.0, 2.0),
            (-2.0, 6.0),
            100,
            |lo, hi| hi - lo <= 1e-14,
            |v| v > 0.0,
            |v| v == 0.0,
        )
        .unwrap();
        let x = match r {
            Bracketed::Exact(x) => x,
            Bracketed::Bracket { lo, hi, .. } => 0.5 * (lo + hi),
        };
        assert!((x - 2f64.cbrt()).abs() < 1e-13, "{x}");
        // an error of f ends the search
        let e = illinois(
            |_| Err::<f64, &str>("stop"),
            (0.0, 1.0),
            (-1.0, 1.0),
            10,
            |_, _| false,
            |v| v > 0.0,
            |_| false,
        );
        assert_eq!(e, Err("stop"));
    }
}

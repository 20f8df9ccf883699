//! Roots of `Delta` and of `N` in a frequency window (Newton from a grid of starts), the
//! rightmost ones, the neutral chain's bound, and the spectral abscissa.

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use super::StabilityError;
use super::characteristic::{characteristic_with_derivative, neutral_with_derivative};
use crate::ModeConstants;
use crate::sign::FeedbackSign;

/// Settings of the Newton root search.
///
/// Newton's method is started at every `sigma + i omega` with `sigma` in `sigma_starts` and
/// `omega = 0, omega_step, ..., omega_max`. Only roots with `0 <= Im s <= omega_max` are kept
/// (the spectrum is symmetric about the real axis); iterates with `Re s < sigma_floor` are
/// abandoned. The default window is `omega_max = 2 pi rad/s` (periods down to 1 s), far beyond
/// the bandwidth of the traffic dynamics; beyond it the roots of `Delta` lie within
/// `O(1/(a omega))` of the neutral chain, which [`neutral_abscissa`] covers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RootSearch {
    /// Upper end of the frequency window [rad/s].
    pub omega_max: f64,
    /// Spacing of the starting frequencies [rad/s]; must be well below the root spacing
    /// `~2 pi / T` (0.025 rad/s for the paper's modes).
    pub omega_step: f64,
    /// Real parts of the starting points [1/s].
    pub sigma_starts: Vec<f64>,
    /// Iterates left of this real part are abandoned [1/s].
    pub sigma_floor: f64,
    /// Maximum Newton iterations per start.
    pub max_iter: usize,
    /// Accepted residual `|Delta(s)|` of a root.
    pub residual_tol: f64,
}

impl Default for RootSearch {
    fn default() -> Self {
        Self {
            omega_max: 2.0 * std::f64::consts::PI,
            omega_step: 0.008,
            sigma_starts: vec![0.005, -0.02],
            sigma_floor: -0.5,
            max_iter: 60,
            residual_tol: 1e-11,
        }
    }
}

/// A root of `Delta` (or of the neutral part `N`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Root {
    /// The root [1/s].
    pub s: Complex64,
    /// `|Delta(s)|` (or `|N(s)|`) at the returned root.
    pub residual: f64,
}

fn newton<F: Fn(Complex64) -> (Complex64, Complex64)>(
    f: &F,
    s0: Complex64,
    search: &RootSearch,
) -> Option<Root> {
    let mut s = s0;
    for _ in 0..search.max_iter {
        let (d, dd) = f(s);
        let nd = dd.norm();
        if nd.is_nan() || nd <= 0.0 {
            return None;
        }
        let step = d / dd;
        // Limit the step to keep the iterate in the window (no jumps to far roots).
        let step = if step.norm() > 0.2 {
            step * (0.2 / step.norm())
        } else {
            step
        };
        s -= step;
        if !(s.re.is_finite() && s.im.is_finite()) || s.re < search.sigma_floor {
            return None;
        }
        if step.norm() < 1e-13 * (1.0 + s.norm()) {
            let r = f(s).0.norm();
            return (r < search.residual_tol).then_some(Root { s, residual: r });
        }
    }
    let r = f(s).0.norm();
    (r < search.residual_tol).then_some(Root { s, residual: r })
}

fn collect_roots<F: Fn(Complex64) -> (Complex64, Complex64)>(
    f: F,
    search: &RootSearch,
    extra_sigma: Option<f64>,
) -> Vec<Root> {
    let mut out: Vec<Root> = Vec::new();
    let steps = (search.omega_max / search.omega_step).ceil() as usize;
    let sigmas: Vec<f64> = search
        .sigma_starts
        .iter()
        .copied()
        .chain(extra_sigma)
        .collect();
    for &sigma in &sigmas {
        for j in 0..=steps {
            let omega = (j as f64 * search.omega_step).min(search.omega_max);
            let Some(mut r) = newton(&f, Complex64::new(sigma, omega), search) else {
                continue;
            };
            if r.s.im < 0.0 {
                r.s = r.s.conj();
            }
            if r.s.im.abs() < 1e-10 {
                r.s.im = 0.0;
            }
            if r.s.im > search.omega_max {
                continue;
            }
            if !out
                .iter()
                .any(|q| (q.s - r.s).norm() < 1e-7 * (1.0 + r.s.norm()))
            {
                out.push(r);
            }
        }
    }
    out.sort_by(|a, b| b.s.re.total_cmp(&a.s.re));
    out
}

/// All roots of `Delta` found in the window `0 <= Im s <= omega_max`, rightmost first.
pub fn roots(consts: &ModeConstants, k: f64, sign: FeedbackSign, search: &RootSearch) -> Vec<Root> {
    collect_roots(
        |s| characteristic_with_derivative(consts, k, sign, s),
        search,
        None,
    )
}

/// The root of `Delta` of largest real part in the window `0 <= Im s <= omega_max`.
pub fn rightmost_root(
    consts: &ModeConstants,
    k: f64,
    sign: FeedbackSign,
    search: &RootSearch,
) -> Result<Root, StabilityError> {
    roots(consts, k, sign, search)
        .first()
        .copied()
        .ok_or(StabilityError::NoRoot {
            k,
            omega_max: search.omega_max,
        })
}

/// The upper bound `sigma*` on the real parts of the roots of the neutral part: the root of
/// `k c e^{-sigma T1} + h l e^{-sigma T} = 1` (the left side decreases in `sigma`). It is the
/// supremum of the neutral chain's real parts when `T1/T` is irrational, and `< 0` iff
/// `k c + h l < 1`.
pub fn neutral_bound(consts: &ModeConstants, k: f64) -> f64 {
    let t1 = consts.length / consts.v_star;
    let t = consts.round_trip_time();
    let a = k.abs() * consts.c;
    let b = consts.h * consts.l;
    let g = |x: f64| a * (-x * t1).exp() + b * (-x * t).exp() - 1.0;
    // Bracket: g decreasing from +inf (x -> -inf) to -1.
    let (mut lo, mut hi) = (-1.0, 1.0);
    while g(lo) < 0.0 {
        lo *= 2.0;
    }
    while g(hi) > 0.0 {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if g(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-15 {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// The rightmost root of the neutral part `N(s) = 1 + s_k k c e^{-s T1} + h l e^{-s T}` in the
/// window `0 <= Im s <= omega_max` (Newton, also started on the line `Re s = neutral_bound`).
/// Since `N` is almost periodic in `Im s`, a window of many periods `2 pi/T1` finds the
/// supremum for commensurate delays (the paper's modes have `T/T1 = 3/2`) and approaches it
/// otherwise; [`neutral_bound`] is a guaranteed upper bound.
pub fn neutral_abscissa(
    consts: &ModeConstants,
    k: f64,
    sign: FeedbackSign,
    search: &RootSearch,
) -> Result<Root, StabilityError> {
    let bound = neutral_bound(consts, k);
    let mut search = search.clone();
    search.sigma_floor = search.sigma_floor.min(bound - 1.0);
    collect_roots(
        |s| neutral_with_derivative(consts, k, sign, s),
        &search,
        Some(bound),
    )
    .first()
    .copied()
    .ok_or(StabilityError::NoRoot {
        k,
        omega_max: search.omega_max,
    })
}

/// `max(Re rightmost root of Delta, Re rightmost root of N)`: the closed loop is exponentially
/// stable iff this is `< 0`.
pub fn spectral_abscissa(
    consts: &ModeConstants,
    k: f64,
    sign: FeedbackSign,
    search: &RootSearch,
) -> Result<f64, StabilityError> {
    let r = rightmost_root(consts, k, sign, search)?;
    let n = neutral_abscissa(consts, k, sign, search)?;
    Ok(r.s.re.max(n.s.re))
}

//! Closed-loop stability of the linear `(W, V)` system of one mode under the ramp law
//! `q_in = q* + U`, `U = -s_k k (y - q*)`, i.e. the boundary condition
//! `W(0,t) = -h V(0,t) - s_k k c W(L,t)` ([`FeedbackSign::Negative`]: `s_k = +1`, the working
//! sign; [`FeedbackSign::Paper`]: `s_k = -1`, the paper's printed `U = +k (y - q*)`).
//!
//! # Characteristic function
//!
//! With modes `e^{st}`, `T1 = L/v*`, `T2 = L/(v* h)`, `T = T1 + T2`, `W(x) = W0 e^{-s x/v*}` and
//! the `V` equation integrated from `x = L` give
//!
//! ```text
//! Delta(s) = 1 + s_k k c e^{-s T1} + h l e^{-s T} - (1 - l e^{-s T}) / (1 + s tau (1+h)/h).
//! ```
//!
//! The last term equals `mu phi(mu (1 + a s))` with `mu = L/(tau v*)`, `a = tau (1+h)/h` (so
//! `mu a = T` and `l = e^{-mu}`) and `phi(w) = (1 - e^{-w})/w`, an entire function: the apparent
//! pole at `s = -1/a` is removable. `phi` and `phi'` are evaluated by their Taylor series for
//! `|w| < 0.1` and by a cancellation-free complex `expm1` otherwise.
//!
//! At `s = 0`: `Delta(0) = l (1+h) (1 + s_k k)` (`c = (1+h) l`, unit DC gain), so with the paper's
//! sign a real root crosses 0 at `k = 1`.
//!
//! # Neutral chain
//!
//! For `|s| -> infinity` the last term decays like `1/(a s)` and the roots approach those of the
//! difference operator `N(s) = 1 + s_k k c e^{-s T1} + h l e^{-s T}`. The real parts of the roots
//! of `N` never exceed [`neutral_bound`], the root `sigma` of `k c e^{-sigma T1} + h l e^{-sigma
//! T} = 1` (triangle inequality); the bound is the supremum when `T1/T` is irrational, and is
//! `< 0` iff `k c + h l < 1`. [`neutral_abscissa`] finds the rightmost root of `N` by Newton
//! iteration. The closed loop is exponentially stable iff the rightmost root of `Delta` and the
//! neutral abscissa are both `< 0` ([`spectral_abscissa`]).
//!
//! # Critical gain
//!
//! `Delta` and `N` are affine in `k`: on `s = i omega`,
//!
//! ```text
//! e^{i omega T1} Delta(i omega) = G_D(omega) + s_k k c,   e^{i omega T1} N(i omega) = G_N(omega) + s_k k c,
//! ```
//!
//! so a root sits on the imaginary axis iff `Im G(omega) = 0`, at the real gain
//! `k = -Re G(omega)/(s_k c)`. The critical gain is the smallest such `k > 0` over the window
//! (the spectrum moves continuously with `k`), provided the loop is stable at `k = 0`, which has
//! a closed form. [`critical_gain`] finds it from a scan of `Im G` in real arithmetic
//! ([`critical_gain_uncached`], about 0.1 ms) and caches it; [`critical_gain_with`] is the older
//! root-tracking search (Newton in the whole window for every `k` tried, ~0.35 s), kept as the
//! test truth.

use std::collections::HashMap;
use std::sync::{Mutex, OnceLock, PoisonError};

use nalgebra::DMatrix;
use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::{ModeConstants, ModelError, Segment, TrafficMode};

pub use crate::sign::FeedbackSign;

/// Errors of the stability analysis.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StabilityError {
    /// Invalid mode or segment.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// Newton found no root of `Delta` in the search window.
    #[error("no root of Delta found for k = {k} in the window 0 <= Im s <= {omega_max} rad/s")]
    NoRoot {
        /// The gain.
        k: f64,
        /// Upper end of the frequency window [rad/s].
        omega_max: f64,
    },
    /// A search parameter out of range.
    #[error("{name} = {value} {rule}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The rule it breaks.
        rule: &'static str,
    },
}

/// `phi(w) = (1 - e^{-w})/w` and `phi'(w)`, accurate for all `w` (entire function).
fn phi_and_derivative(w: Complex64) -> (Complex64, Complex64) {
    if w.norm() < 0.1 {
        // phi = sum_{n>=0} (-w)^n/(n+1)!,  phi' = sum_{n>=1} (-1)^n n w^{n-1}/(n+1)!.
        let mut phi = Complex64::new(0.0, 0.0);
        let mut dphi = Complex64::new(0.0, 0.0);
        let mut wn = Complex64::new(1.0, 0.0); // (-w)^n
        let mut fact = 1.0; // (n+1)!
        for n in 0..16 {
            fact *= (n + 1) as f64;
            phi += wn / fact;
            if n + 1 < 16 {
                // term of phi' with index n+1: (-1)^{n+1} (n+1) w^n/(n+2)! = -(n+1) (-w)^n/(n+2)!
                dphi -= wn * ((n + 1) as f64) / (fact * (n + 2) as f64);
            }
            wn *= -w;
        }
        (phi, dphi)
    } else {
        let e = (-w).exp();
        let one_minus_e = -expm1(-w);
        let phi = one_minus_e / w;
        // phi' = (w e^{-w} - (1 - e^{-w}))/w^2
        let dphi = (w * e - one_minus_e) / (w * w);
        (phi, dphi)
    }
}

/// Complex `e^z - 1` without cancellation for small `|z|`.
fn expm1(z: Complex64) -> Complex64 {
    let (s, c) = z.im.sin_cos();
    let half = (0.5 * z.im).sin();
    let em1 = z.re.exp_m1();
    // e^x (cos y + i sin y) - 1 = (expm1(x) cos y - 2 sin^2(y/2)) + i e^x sin y
    Complex64::new(em1 * c - 2.0 * half * half, (em1 + 1.0) * s)
}

/// `(Delta(s), Delta'(s))` for gain `k` and feedback `sign` (see the module docs).
pub fn characteristic_with_derivative(
    consts: &ModeConstants,
    k: f64,
    sign: FeedbackSign,
    s: Complex64,
) -> (Complex64, Complex64) {
    let t1 = consts.length / consts.v_star;
    let t = consts.round_trip_time();
    let mu = consts.length / (consts.tau * consts.v_star);
    let a = consts.tau * (1.0 + consts.h) / consts.h;
    let gain = sign.s_k() * k * consts.c;
    let hl = consts.h * consts.l;
    let e1 = (-s * t1).exp();
    let et = (-s * t).exp();
    let (phi, dphi) = phi_and_derivative(mu * (1.0 + a * s));
    let d = 1.0 + gain * e1 + hl * et - mu * phi;
    let dd = -gain * t1 * e1 - hl * t * et - mu * mu * a * dphi;
    (d, dd)
}

/// The characteristic function `Delta(s)`.
pub fn characteristic(
    consts: &ModeConstants,
    k: f64,
    sign: FeedbackSign,
    s: Complex64,
) -> Complex64 {
    characteristic_with_derivative(consts, k, sign, s).0
}

/// `Delta'(s)` (analytic).
pub fn characteristic_derivative(
    consts: &ModeConstants,
    k: f64,
    sign: FeedbackSign,
    s: Complex64,
) -> Complex64 {
    characteristic_with_derivative(consts, k, sign, s).1
}

/// `(N(s), N'(s))` of the neutral (difference) part `N(s) = 1 + s_k k c e^{-s T1} + h l e^{-s T}`.
pub fn neutral_with_derivative(
    consts: &ModeConstants,
    k: f64,
    sign: FeedbackSign,
    s: Complex64,
) -> (Complex64, Complex64) {
    let t1 = consts.length / consts.v_star;
    let t = consts.round_trip_time();
    let gain = sign.s_k() * k * consts.c;
    let hl = consts.h * consts.l;
    let e1 = (-s * t1).exp();
    let et = (-s * t).exp();
    (1.0 + gain * e1 + hl * et, -gain * t1 * e1 - hl * t * et)
}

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

/// Settings of the critical-gain search.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GainSearch {
    /// Largest gain examined.
    pub k_max: f64,
    /// Scan step in `k` (a sign change of the spectral abscissa is bracketed on this grid, then
    /// refined by bisection).
    pub k_step: f64,
    /// Bisection tolerance on `k`.
    pub k_tol: f64,
}

impl Default for GainSearch {
    fn default() -> Self {
        Self {
            k_max: 10.0,
            k_step: 0.25,
            k_tol: 1e-9,
        }
    }
}

/// The critical gain: the smallest `k > 0` at which the spectral abscissa
/// ([`spectral_abscissa`], roots in the default window `0 <= Im s <= 2 pi rad/s`) reaches 0,
/// searched up to `k_max = 10` ([`GainSearch::default`]).
///
/// Computed by [`critical_gain_uncached`] (the imaginary-axis crossings, about 0.1 ms for the
/// paper's modes) and kept in a bounded process-wide cache keyed by the bits of the constants the
/// result depends on (`L`, `tau`, `v*`, `h`, `l`, `c`) and the sign, so repeated validation of
/// the same scenario shape costs a hash look-up. It equals the root-tracking search
/// [`critical_gain_reference`] to its tolerance (tested over the paper's modes and random
/// valid constants).
///
/// `Ok(None)`: stable for every `k <= k_max`. `Ok(Some(0.0))`: already unstable at `k = 0`.
pub fn critical_gain(
    consts: &ModeConstants,
    sign: FeedbackSign,
) -> Result<Option<f64>, StabilityError> {
    let key = CacheKey::new(consts, sign);
    if let Some(hit) = cache_get(&key) {
        return Ok(hit);
    }
    let k = critical_gain_uncached(consts, sign)?;
    cache_put(key, k);
    Ok(k)
}

/// The root-tracking critical-gain search with the default settings:
/// [`critical_gain_with`]`(consts, sign, &GainSearch::default(), &RootSearch::default())`.
/// About 0.35 s per call (a root search of the whole window for every `k` tried); it is the
/// test truth for [`critical_gain`].
pub fn critical_gain_reference(
    consts: &ModeConstants,
    sign: FeedbackSign,
) -> Result<Option<f64>, StabilityError> {
    critical_gain_with(consts, sign, &GainSearch::default(), &RootSearch::default())
}

/// The root-tracking search for the smallest `k > 0` at which [`spectral_abscissa`] crosses 0:
/// scan `k = k_step, 2 k_step, ..., k_max`, then Illinois false position (bisection safeguard)
/// on the first bracket `f(lo) < 0 <= f(hi)` to `k_tol`.
///
/// `Ok(None)`: stable for every scanned `k <= k_max`. `Ok(Some(0.0))`: already unstable at
/// `k = 0`. Stability windows narrower than the scan step could be missed. Slow (every `k` costs
/// a Newton search of the whole window); [`critical_gain`] gives the same gain from the
/// imaginary-axis crossings.
pub fn critical_gain_with(
    consts: &ModeConstants,
    sign: FeedbackSign,
    gains: &GainSearch,
    search: &RootSearch,
) -> Result<Option<f64>, StabilityError> {
    if !(gains.k_step > 0.0 && gains.k_max > 0.0 && gains.k_tol > 0.0) {
        return Err(StabilityError::InvalidParameter {
            name: "gains.k_step",
            value: gains.k_step,
            rule: "k_step, k_max, k_tol must all be > 0",
        });
    }
    let f = |k: f64| spectral_abscissa(consts, k, sign, search);
    if f(0.0)? >= 0.0 {
        return Ok(Some(0.0));
    }
    let mut lo = 0.0;
    let mut hi = None;
    let mut k = 0.0;
    while k < gains.k_max {
        k = (k + gains.k_step).min(gains.k_max);
        if f(k)? >= 0.0 {
            hi = Some(k);
            break;
        }
        lo = k;
    }
    let Some(hi) = hi else {
        return Ok(None);
    };
    // Illinois false position on the bracket [lo, hi] (f(lo) < 0 <= f(hi)), falling back to
    // bisection when the secant point is not inside the bracket.
    let (mut a, mut b) = (lo, hi);
    let (mut fa, mut fb) = (f(a)?, f(b)?);
    let mut side = 0i8;
    for _ in 0..200 {
        if b - a <= gains.k_tol {
            break;
        }
        let mut x = b - fb * (b - a) / (fb - fa);
        if !(x > a && x < b) {
            x = 0.5 * (a + b);
        }
        let fx = f(x)?;
        if fx.abs() < 1e-16 {
            return Ok(Some(x));
        }
        if fx >= 0.0 {
            b = x;
            fb = fx;
            if side == 1 {
                fa *= 0.5;
            }
            side = 1;
        } else {
            a = x;
            fa = fx;
            if side == -1 {
                fb *= 0.5;
            }
            side = -1;
        }
    }
    Ok(Some(0.5 * (a + b)))
}

// ---------------------------------------------------------------------------------------------
// Critical gain from the imaginary-axis crossings

/// Scan points per `pi / T` in [`critical_gain_uncached`] (the crossings of one curve are
/// spaced about `pi / T1 > pi / T`).
const SCAN_POINTS_PER_HALF_PERIOD: f64 = 16.0;
/// Fewest scan points.
const MIN_SCAN_POINTS: usize = 64;
/// Most scan points: bounds the work for absurdly long round trips (`T` above ~1.3e5 s is refused).
const MAX_SCAN_POINTS: usize = 1 << 22;
/// The scan's rotations `e^{i omega T1}`, `e^{i omega T2}` are recomputed exactly every this many
/// points (the recurrence drifts by ~1e-16 per step).
const RESYNC_EVERY: usize = 64;
/// Iterations of a zero refinement (Illinois converges in ~10).
const REFINE_ITER: usize = 100;
/// Entries of the critical-gain cache before it is emptied.
const CACHE_CAPACITY: usize = 1024;

/// `Delta` and the neutral part `N` on the imaginary axis, in real arithmetic.
///
/// With `s = i omega`, `T = T1 + T2` and `mu phi(mu (1 + a s)) = (1 - e^{-mu} e^{-s T})/(1 + a s)`:
///
/// ```text
/// e^{i omega T1} N(i omega)     = G_N(omega) + s_k k c,   G_N = e^{i omega T1} + h l e^{-i omega T2},
/// e^{i omega T1} Delta(i omega) = G_D(omega) + s_k k c,   G_D = G_N - (e^{i omega T1} - e^{-mu} e^{-i omega T2}) / (1 + i a omega).
/// ```
///
/// Both are linear in `k`, so a root sits at `i omega` exactly when `Im G(omega) = 0` and
/// `k = -Re G(omega) / (s_k c)`.
#[derive(Debug, Clone, Copy)]
struct AxisForm {
    /// `T1 = L/v*`.
    t1: f64,
    /// `T2 = L/(v* h)`.
    t2: f64,
    /// `h l`.
    hl: f64,
    /// `e^{-mu}`, `mu = L/(tau v*)` (equals `l` for consistent constants).
    l_mu: f64,
    /// `a = tau (1+h)/h`.
    a: f64,
    /// `s_k c`.
    sc: f64,
    /// `1/(s_k c)`.
    inv_sc: f64,
}

/// `G_N` (index 0) and `G_D` (index 1) at one frequency.
#[derive(Debug, Clone, Copy)]
struct AxisValue {
    re: [f64; 2],
    im: [f64; 2],
}

/// A frequency interval `[lo, hi]` where `Im G` of curve `curve` changes sign, and bounds of the
/// gain `-Re G / (s_k c)` over it.
#[derive(Debug, Clone, Copy)]
struct Bracket {
    curve: usize,
    lo: f64,
    hi: f64,
    k_lower: f64,
    k_upper: f64,
}

fn invalid(name: &'static str, value: f64, rule: &'static str) -> StabilityError {
    StabilityError::InvalidParameter { name, value, rule }
}

impl AxisForm {
    /// The axis form of `consts`; refuses non-finite or non-positive `L, tau, v*, h, l, c`
    /// (`h > 0` is the congested regime the boundary law assumes) and non-finite derived times.
    fn new(consts: &ModeConstants, sign: FeedbackSign) -> Result<Self, StabilityError> {
        const RULE: &str = "must be finite and > 0 for the critical-gain search";
        for (name, v) in [
            ("consts.length", consts.length),
            ("consts.tau", consts.tau),
            ("consts.v_star", consts.v_star),
            ("consts.h", consts.h),
            ("consts.l", consts.l),
            ("consts.c", consts.c),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(invalid(name, v, RULE));
            }
        }
        let t1 = consts.length / consts.v_star;
        let t2 = consts.length / consts.upstream_speed();
        let mu = consts.length / (consts.tau * consts.v_star);
        let a = consts.tau * (1.0 + consts.h) / consts.h;
        let hl = consts.h * consts.l;
        for (name, v) in [
            ("L/v*", t1),
            ("L/(v* h)", t2),
            ("tau (1+h)/h", a),
            ("h l", hl),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(invalid(name, v, RULE));
            }
        }
        if !(mu.is_finite() && t1 + t2 < f64::INFINITY) {
            return Err(invalid("L/(tau v*)", mu, RULE));
        }
        Ok(Self {
            t1,
            t2,
            hl,
            l_mu: (-mu).exp(),
            a,
            sc: sign.s_k() * consts.c,
            inv_sc: 1.0 / (sign.s_k() * consts.c),
        })
    }

    /// `G_N`, `G_D` at `omega` from `(cos, sin)` of `omega T1` and of `omega T2`:
    /// `G_N = (C1 + h l C2) + i (S1 - h l S2)`, `P = (C1 - e^{-mu} C2) + i (S1 + e^{-mu} S2)`,
    /// `G_D = G_N - P (1 - i a omega)/(1 + a^2 omega^2)`.
    #[inline]
    fn value(&self, omega: f64, (c1, s1): (f64, f64), (c2, s2): (f64, f64)) -> AxisValue {
        let gn_re = c1 + self.hl * c2;
        let gn_im = s1 - self.hl * s2;
        let p_re = c1 - self.l_mu * c2;
        let p_im = s1 + self.l_mu * s2;
        let aw = self.a * omega;
        let inv = 1.0 / (1.0 + aw * aw);
        let r_re = (p_re + aw * p_im) * inv;
        let r_im = (p_im - aw * p_re) * inv;
        AxisValue {
            re: [gn_re, gn_re - r_re],
            im: [gn_im, gn_im - r_im],
        }
    }

    /// [`Self::value`] with the trigonometric functions evaluated directly.
    fn at(&self, omega: f64) -> AxisValue {
        let (s1, c1) = (omega * self.t1).sin_cos();
        let (s2, c2) = (omega * self.t2).sin_cos();
        self.value(omega, (c1, s1), (c2, s2))
    }

    /// The gain `k = -Re G / (s_k c)` that puts a root of curve `curve` at `i omega` (when
    /// `Im G(omega) = 0`), by a multiplication (the scan's estimates).
    #[inline]
    fn gain(&self, v: &AxisValue, curve: usize) -> f64 {
        -v.re[curve] * self.inv_sc
    }

    /// [`Self::gain`] by the division (correctly rounded: the returned critical gains).
    fn gain_exact(&self, v: &AxisValue, curve: usize) -> f64 {
        -v.re[curve] / self.sc
    }

    /// Bounds `M` of `|d^2 Re G / d omega^2|` on `omega >= 0`: `T1^2 + h l T2^2` for `G_N`;
    /// `G_D` adds the rational term `P q`, `q = 1/(1 + i a omega)`, with `|(P q)''| <= |P''| +
    /// 2 |P'| |q'| + |P| |q''|`, `|q'| <= a`, `|q''| <= 2 a^2`, `|P^(m)| <= T1^m + e^{-mu} T2^m`.
    fn curvature_bound(&self) -> [f64; 2] {
        let (t1, t2, lm, a) = (self.t1, self.t2, self.l_mu, self.a);
        let n = t1 * t1 + self.hl * t2 * t2;
        let r = (t1 * t1 + lm * t2 * t2) + 2.0 * a * (t1 + lm * t2) + 2.0 * a * a * (1.0 + lm);
        [n, n + r]
    }

    /// A bracket of curve `curve` on `[lo, hi]` with the gains `k_lo`, `k_hi` at its ends. By
    /// the linear-interpolation error bound, the gain anywhere inside lies within
    /// `[min(k_lo, k_hi) - e, max(k_lo, k_hi) + e]`, `e = M (hi - lo)^2 / (8 |s_k c|)`, widened by
    /// `1e-12 (1 + |k|)` for the rounding of the scan's rotations.
    fn bracket(&self, curve: usize, (lo, hi): (f64, f64), (k_lo, k_hi): (f64, f64)) -> Bracket {
        let m = self.curvature_bound()[curve] / self.sc.abs();
        let (k_min, k_max) = (k_lo.min(k_hi), k_lo.max(k_hi));
        let e = 0.125 * m * (hi - lo) * (hi - lo);
        Bracket {
            curve,
            lo,
            hi,
            k_lower: k_min - e - 1e-12 * (1.0 + k_min.abs()),
            k_upper: k_max + e + 1e-12 * (1.0 + k_max.abs()),
        }
    }

    /// The zero of `Im G` of curve `curve` in `[lo, hi]` (Illinois false position, bisection
    /// safeguard, at most [`REFINE_ITER`] steps); `None` when the ends have the same sign.
    fn refine_zero(&self, curve: usize, mut lo: f64, mut hi: f64) -> Option<f64> {
        let g = |w: f64| self.at(w).im[curve];
        let (mut g_lo, mut g_hi) = (g(lo), g(hi));
        if g_lo == 0.0 {
            return Some(lo);
        }
        if g_hi == 0.0 {
            return Some(hi);
        }
        if (g_lo > 0.0) == (g_hi > 0.0) || !(g_lo.is_finite() && g_hi.is_finite()) {
            return None;
        }
        let mut side = 0i8;
        for _ in 0..REFINE_ITER {
            if hi - lo <= 4.0 * f64::EPSILON * hi {
                break;
            }
            let mut x = hi - g_hi * (hi - lo) / (g_hi - g_lo);
            if !(x > lo && x < hi) {
                x = 0.5 * (lo + hi);
            }
            let gx = g(x);
            if gx == 0.0 {
                return Some(x);
            }
            if (gx > 0.0) == (g_hi > 0.0) {
                hi = x;
                g_hi = gx;
                if side == 1 {
                    g_lo *= 0.5;
                }
                side = 1;
            } else {
                lo = x;
                g_lo = gx;
                if side == -1 {
                    g_hi *= 0.5;
                }
                side = -1;
            }
        }
        Some(if g_lo.abs() < g_hi.abs() { lo } else { hi })
    }
}

/// The critical gain from the imaginary-axis crossings, without the cache: the smallest
/// `k in (0, k_max]` (`k_max = 10`) at which a root of `Delta` or of the neutral part `N` lies
/// on `s = i omega` with `0 <= omega <= omega_max = 2 pi rad/s` (the window of
/// [`RootSearch::default`]), given that the loop is stable at `k = 0`.
///
/// # Method
///
/// - **`k = 0`.** Stable iff `h l < 1` (the neutral chain of `1 + h l e^{-sT}` sits at
///   `Re s = ln(h l)/T`) and `b < b_crit`: `(1 + a s) e^{sT} Delta(s)|_{k=0} = a s (e^{sT} + h l)
///   + b` with `b = h l + e^{-mu}`; its roots leave the left half-plane as `b` grows from 0 (where
///   they are `s = 0`, which moves left, and `e^{sT} = -h l`) only through `s = i y` with
///   `cos(yT) = -h l`, `b = a y sin(yT)`, first at `y = arccos(-h l)/T`, i.e.
///   `b_crit = a arccos(-h l) sqrt(1 - (h l)^2)/T`. Otherwise the result is `Some(0.0)`.
/// - **Crossings.** `e^{i omega T1} Delta(i omega) = G_D(omega) + s_k k c` (see `AxisForm`):
///   a root crosses at `i omega` iff `Im G_D(omega) = 0`, at `k = -Re G_D(omega)/(s_k c)`; the
///   same for `N` with `G_N`. `omega = 0` always qualifies (`Im G(0) = 0`, the real root
///   `Delta(0) = l (1+h)(1 + s_k k)`: `k = 1` with the paper's sign). As `k` grows from 0 the
///   spectrum moves continuously, so the first `k > 0` with a root on the axis is the critical
///   gain.
/// - **Scan.** `Im G` is sampled at 16 points per `pi/T` on `[0, omega_max]` in real arithmetic
///   (`e^{i omega T1}`, `e^{i omega T2}` by rotation, resynchronized every 64 points); every sign
///   change is a bracket. Two zeros closer than the spacing `pi/(16 T)` (a root that just pokes
///   through the axis and returns: a very narrow instability window in `k`) would be missed, as
///   the reference's `k` scan misses windows narrower than its step. Over 20 000 random valid modes
///   (the test ranges, any `T`) no local minimum of `|Im G|` between samples came near 0.
/// - **Refinement.** With `|d^2 Re G/d omega^2| <= M` (`AxisForm::curvature_bound`), the gain
///   inside a bracket `[w0, w1]` is at least `min(k(w0), k(w1)) - M (w1 - w0)^2/(8 |c|)`;
///   brackets are refined by Illinois false position on `Im G` (to a few ulps of `omega`) in the
///   order of that bound, until the bound reaches the best gain found (usually after one or two).
///
/// About 10^4 evaluations of `G` (0.1 ms) for the paper's modes. Roots outside the window are
/// ignored, as [`critical_gain_with`] does; beyond it the roots of `Delta` are within
/// `O(1/(a omega))` of the neutral chain, which crosses at `k c + h l = 1` only.
///
/// Errors: [`StabilityError::InvalidParameter`] for non-finite or non-positive constants
/// (`L`, `tau`, `v*`, `h`, `l`, `c`) or a round trip `T` too long for the scan (> ~1.3e5 s).
pub fn critical_gain_uncached(
    consts: &ModeConstants,
    sign: FeedbackSign,
) -> Result<Option<f64>, StabilityError> {
    crossing_gain(
        consts,
        sign,
        GainSearch::default().k_max,
        RootSearch::default().omega_max,
    )
}

/// [`critical_gain_uncached`] for a gain cap `k_max` and the window `0 <= omega <= omega_max`.
fn crossing_gain(
    consts: &ModeConstants,
    sign: FeedbackSign,
    k_max: f64,
    omega_max: f64,
) -> Result<Option<f64>, StabilityError> {
    let form = AxisForm::new(consts, sign)?;
    let t = form.t1 + form.t2;
    let n_f = (omega_max * SCAN_POINTS_PER_HALF_PERIOD * t / std::f64::consts::PI).ceil();
    if !(n_f <= MAX_SCAN_POINTS as f64) {
        return Err(invalid(
            "round trip time T [s]",
            t,
            "is too long for the frequency scan of the critical gain (limit ~1.3e5 s)",
        ));
    }
    let n = (n_f as usize).max(MIN_SCAN_POINTS);
    let delta = omega_max / n as f64;

    // k = 0: neutral chain, then the b-homotopy bound.
    if !(form.hl < 1.0) {
        return Ok(Some(0.0));
    }
    let theta0 = (-form.hl).acos();
    let y0 = theta0 / t;
    let b = form.hl + form.l_mu;
    let b_crit = form.a * y0 * (1.0 - form.hl * form.hl).sqrt();
    if y0 <= omega_max && !(b < b_crit) {
        return Ok(Some(0.0));
    }

    // omega = 0: the real crossings.
    let v0 = form.at(0.0);
    let mut best = f64::INFINITY;
    for curve in 0..2 {
        let k = form.gain_exact(&v0, curve);
        if k > 0.0 {
            best = best.min(k);
        }
    }

    // Scan (0, omega_max]: a bracket at every sign change of Im G whose gain can be in
    // (0, min(k_max, best)].
    let mut brackets: Vec<Bracket> = Vec::new();
    let (sr1, cr1) = (delta * form.t1).sin_cos();
    let (sr2, cr2) = (delta * form.t2).sin_cos();
    let (mut e1, mut e2) = ((1.0, 0.0), (1.0, 0.0));
    let mut prev: Option<(f64, AxisValue)> = None;
    for j in 1..=n {
        let omega = if j == n { omega_max } else { j as f64 * delta };
        if j % RESYNC_EVERY == 1 || j == n {
            let (s1, c1) = (omega * form.t1).sin_cos();
            let (s2, c2) = (omega * form.t2).sin_cos();
            e1 = (c1, s1);
            e2 = (c2, s2);
        }
        let v = form.value(omega, e1, e2);
        if let Some((w_p, vp)) = prev {
            for curve in 0..2 {
                if (vp.im[curve] > 0.0) != (v.im[curve] > 0.0) {
                    let ks = (form.gain(&vp, curve), form.gain(&v, curve));
                    let b = form.bracket(curve, (w_p, omega), ks);
                    if b.k_lower <= k_max.min(best) && b.k_upper > 0.0 {
                        brackets.push(b);
                    }
                }
            }
        }
        prev = Some((omega, v));
        e1 = (e1.0 * cr1 - e1.1 * sr1, e1.1 * cr1 + e1.0 * sr1);
        e2 = (e2.0 * cr2 - e2.1 * sr2, e2.1 * cr2 + e2.0 * sr2);
    }

    // Refine in the order of the lower bounds.
    brackets.sort_by(|x, y| x.k_lower.total_cmp(&y.k_lower));
    for br in &brackets {
        if br.k_lower >= best {
            break;
        }
        if let Some(w) = form.refine_zero(br.curve, br.lo, br.hi) {
            let k = form.gain_exact(&form.at(w), br.curve);
            if k > 0.0 && k < best {
                best = k;
            }
        }
    }
    Ok((best <= k_max).then_some(best))
}

/// Cache key: the bits of the constants [`critical_gain_uncached`] reads, and the sign.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
struct CacheKey {
    bits: [u64; 6],
    sign: FeedbackSign,
}

impl CacheKey {
    fn new(c: &ModeConstants, sign: FeedbackSign) -> Self {
        Self {
            bits: [c.length, c.tau, c.v_star, c.h, c.l, c.c].map(f64::to_bits),
            sign,
        }
    }
}

type GainCache = Mutex<HashMap<CacheKey, Option<f64>>>;

fn cache() -> &'static GainCache {
    static CACHE: OnceLock<GainCache> = OnceLock::new();
    CACHE.get_or_init(|| Mutex::new(HashMap::new()))
}

fn cache_get(key: &CacheKey) -> Option<Option<f64>> {
    // A poisoned lock only means another thread panicked mid-insert; the map is still valid.
    let map = cache().lock().unwrap_or_else(PoisonError::into_inner);
    map.get(key).copied()
}

fn cache_put(key: CacheKey, k: Option<f64>) {
    let mut map = cache().lock().unwrap_or_else(PoisonError::into_inner);
    if map.len() >= CACHE_CAPACITY {
        map.clear();
    }
    map.insert(key, k);
}

/// The `2n x 2n` matrix of the semi-discrete first-order upwind closed loop (the scheme of
/// [`crate::LinearPlant`] with [`crate::LinearOrder::First`]), state `[W_0..W_{n-1}, V_0..V_{n-1}]`:
///
/// ```text
/// W_i' = -(v*/dx) (W_i - W_{i-1}),            W_{-1} = -h V_0 - s_k k c W_{n-1},
/// V_i' = (v* h/dx) (V_{i+1} - V_i) + beta(x_i) W_i,   V_n = l W_{n-1}.
/// ```
pub fn closed_loop_matrix(
    consts: &ModeConstants,
    k: f64,
    sign: FeedbackSign,
    n: usize,
) -> DMatrix<f64> {
    let dx = consts.length / n as f64;
    let a = consts.v_star / dx;
    let b = consts.v_star * consts.h / dx;
    let mut m = DMatrix::<f64>::zeros(2 * n, 2 * n);
    for i in 0..n {
        m[(i, i)] -= a;
        if i > 0 {
            m[(i, i - 1)] += a;
        } else {
            m[(0, n)] += -a * consts.h;
            m[(0, n - 1)] += -a * sign.s_k() * k * consts.c;
        }
        let r = n + i;
        m[(r, r)] -= b;
        if i + 1 < n {
            m[(r, r + 1)] += b;
        } else {
            m[(r, n - 1)] += b * consts.l;
        }
        m[(r, i)] += consts.beta((i as f64 + 0.5) * dx);
    }
    m
}

/// Eigenvalues of [`closed_loop_matrix`] (nalgebra real Schur), sorted by decreasing real part.
pub fn discrete_spectrum(
    consts: &ModeConstants,
    k: f64,
    sign: FeedbackSign,
    n: usize,
) -> Vec<Complex64> {
    let m = closed_loop_matrix(consts, k, sign, n);
    let mut ev: Vec<Complex64> = m.complex_eigenvalues().iter().copied().collect();
    ev.sort_by(|a, b| b.re.total_cmp(&a.re));
    ev
}

/// The largest real part of [`discrete_spectrum`].
pub fn discrete_abscissa(consts: &ModeConstants, k: f64, sign: FeedbackSign, n: usize) -> f64 {
    discrete_spectrum(consts, k, sign, n)
        .first()
        .map_or(f64::NEG_INFINITY, |z| z.re)
}

/// A root as plain numbers (serializable).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RootSummary {
    /// `Re s` [1/s].
    pub re: f64,
    /// `Im s` [rad/s] (>= 0).
    pub im: f64,
    /// `|Delta(s)|`.
    pub residual: f64,
}

impl From<Root> for RootSummary {
    fn from(r: Root) -> Self {
        Self {
            re: r.s.re,
            im: r.s.im,
            residual: r.residual,
        }
    }
}

/// Stability summary of one mode at ramp gain `k`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModeStability {
    /// Mode id.
    pub mode_id: u32,
    /// The gain examined.
    pub k: f64,
    /// Critical gain with negative feedback (`None`: none below the search cap).
    pub k_crit_negative: Option<f64>,
    /// Critical gain with the paper's sign.
    pub k_crit_paper: Option<f64>,
    /// Rightmost root of `Delta` at `k`, negative feedback.
    pub rightmost_negative: RootSummary,
    /// Rightmost root of the neutral part at `k`, negative feedback.
    pub neutral_negative: RootSummary,
    /// Rightmost root of `Delta` at `k`, paper's sign.
    pub rightmost_paper: RootSummary,
    /// `k c + h l` (neutral chain strictly stable iff `< 1`).
    pub neutral_gain: f64,
    /// Whether the closed loop is stable at `k` with negative feedback.
    pub stable_negative: bool,
    /// The free-flow speed shift examined [m/s].
    pub dv_f: f64,
    /// Critical gains (negative feedback) about the equilibria of `v_f - dv_f`, `v_f + dv_f`.
    pub k_crit_negative_vf: [Option<f64>; 2],
    /// Critical gains (paper's sign) about the equilibria of `v_f - dv_f`, `v_f + dv_f`.
    pub k_crit_paper_vf: [Option<f64>; 2],
}

/// The [`ModeStability`] of `mode` on `segment` at gain `k`, with the critical gains also about
/// the equilibria of `v_f -+ dv_f` (default searches).
pub fn mode_stability(
    segment: &Segment,
    mode: &TrafficMode,
    k: f64,
    dv_f: f64,
) -> Result<ModeStability, StabilityError> {
    let c0 = mode.constants(segment, 0.0)?;
    let cm = mode.constants(segment, -dv_f)?;
    let cp = mode.constants(segment, dv_f)?;
    let search = RootSearch::default();
    let neg = FeedbackSign::Negative;
    let pap = FeedbackSign::Paper;
    let rn = rightmost_root(&c0, k, neg, &search)?;
    let nn = neutral_abscissa(&c0, k, neg, &search)?;
    Ok(ModeStability {
        mode_id: mode.id,
        k,
        k_crit_negative: critical_gain(&c0, neg)?,
        k_crit_paper: critical_gain(&c0, pap)?,
        rightmost_negative: rn.into(),
        neutral_negative: nn.into(),
        rightmost_paper: rightmost_root(&c0, k, pap, &search)?.into(),
        neutral_gain: k * c0.c + c0.h * c0.l,
        stable_negative: rn.s.re.max(nn.s.re) < 0.0,
        dv_f,
        k_crit_negative_vf: [critical_gain(&cm, neg)?, critical_gain(&cp, neg)?],
        k_crit_paper_vf: [critical_gain(&cm, pap)?, critical_gain(&cp, pap)?],
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::samples::{paper_modes, paper_segment};

    #[test]
    fn cache_is_bounded_and_serves_what_it_stored() {
        let c0 = paper_modes()[0].constants(&paper_segment(), 0.0).unwrap();
        let k = critical_gain(&c0, FeedbackSign::Negative).unwrap();
        assert_eq!(
            k,
            critical_gain_uncached(&c0, FeedbackSign::Negative).unwrap()
        );
        assert_eq!(
            cache_get(&CacheKey::new(&c0, FeedbackSign::Negative)),
            Some(k)
        );
        // The sign is part of the key.
        assert_eq!(cache_get(&CacheKey::new(&c0, FeedbackSign::Paper)), None);
        for i in 0..2 * CACHE_CAPACITY + 7 {
            let mut c = c0;
            c.length = 1000.0 + i as f64;
            cache_put(CacheKey::new(&c, FeedbackSign::Paper), Some(i as f64));
            let len = cache().lock().unwrap().len();
            assert!((1..=CACHE_CAPACITY).contains(&len), "{len} entries");
        }
        // A hit is served from the cache: a planted value comes back instead of the search's.
        let mut c = c0;
        c.length = 1234.5;
        cache_put(CacheKey::new(&c, FeedbackSign::Negative), Some(42.0));
        assert_eq!(
            critical_gain(&c, FeedbackSign::Negative).unwrap(),
            Some(42.0)
        );
        // Another bit pattern of a field is another key.
        c.length = f64::from_bits(c.length.to_bits() + 1);
        assert_ne!(
            critical_gain(&c, FeedbackSign::Negative).unwrap(),
            Some(42.0)
        );
    }
}

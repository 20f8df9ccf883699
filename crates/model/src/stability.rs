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

/// The smallest `k > 0` at which the spectral abscissa ([`spectral_abscissa`]) crosses 0, with
/// the default searches: scan `k = 0.25, 0.5, ..., 10`, then
/// Illinois false position (bisection safeguard) to `1e-9`.
///
/// `Ok(None)`: stable for every scanned `k <= k_max`. `Ok(Some(0.0))`: already unstable at
/// `k = 0`. Stability windows narrower than the scan step could be missed.
pub fn critical_gain(
    consts: &ModeConstants,
    sign: FeedbackSign,
) -> Result<Option<f64>, StabilityError> {
    critical_gain_with(consts, sign, &GainSearch::default(), &RootSearch::default())
}

/// [`critical_gain`] with explicit search settings.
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

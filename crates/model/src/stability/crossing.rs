//! The critical gain from the imaginary-axis crossings of `Delta` and `N` (a frequency scan in
//! real arithmetic, then a refinement of the brackets).

use super::StabilityError;
use super::bracket::{Bracketed, illinois};
use super::gain::GainSearch;
use super::roots::RootSearch;
use crate::ModeConstants;
use crate::sign::FeedbackSign;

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
    #[allow(clippy::float_cmp)] // an exact zero of Im G ends the search
    fn refine_zero(&self, curve: usize, lo: f64, hi: f64) -> Option<f64> {
        let g = |w: f64| self.at(w).im[curve];
        let (g_lo, g_hi) = (g(lo), g(hi));
        if g_lo == 0.0 {
            return Some(lo);
        }
        if g_hi == 0.0 {
            return Some(hi);
        }
        if (g_lo > 0.0) == (g_hi > 0.0) || !(g_lo.is_finite() && g_hi.is_finite()) {
            return None;
        }
        let hi_positive = g_hi > 0.0;
        let r = illinois(
            |w| Ok::<f64, std::convert::Infallible>(g(w)),
            (lo, hi),
            (g_lo, g_hi),
            REFINE_ITER,
            |lo, hi| hi - lo <= 4.0 * f64::EPSILON * hi,
            |v| (v > 0.0) == hi_positive,
            |v| v == 0.0,
        );
        Some(match r {
            Ok(Bracketed::Exact(x)) => x,
            Ok(Bracketed::Bracket { lo, hi, f_lo, f_hi }) => {
                if f_lo.abs() < f_hi.abs() {
                    lo
                } else {
                    hi
                }
            }
            Err(never) => match never {},
        })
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
/// ignored, as [`critical_gain_with`](super::critical_gain_with) does; beyond it the roots of `Delta` are within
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

//! The closed loop's characteristic function `Delta(s)` and its neutral (difference) part
//! `N(s)`, with their analytic derivatives (see [`crate::stability`]).

use num_complex::Complex64;

use crate::ModeConstants;
use crate::sign::FeedbackSign;

/// `phi(w) = (1 - e^{-w})/w` and `phi'(w)`, accurate for all `w` (entire function).
pub(super) fn phi_and_derivative(w: Complex64) -> (Complex64, Complex64) {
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

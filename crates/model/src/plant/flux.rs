//! The numerical flux of the interior interfaces for `F(U) = (rho v, m v)`: HLL.
//!
//! HLL with `S_L = min(lambda1_L, lambda1_M, 0)`, `S_R = max(v_R, lambda1_L, 0)`,
//! `lambda1 = v - rho p'(rho)` (`v - gamma p` for the power law), `M` the middle state of the exact solution (`w_M = w_L`,
//! `v_M = v_R`):
//! ```text
//!   F = (S_R F(U_L) - S_L F(U_R) + S_L S_R (U_R - U_L)) / (S_R - S_L)
//! ```
//! `S_R = v_R` is the exact contact speed, so a contact is upwinded exactly (no downstream
//! numerical precursor at the speed of the fastest wave, as Rusanov would give). The boundary
//! fluxes are in [`super::boundaries`].

use super::pressure::Pressure;
use crate::limiters::{fmax, fmin};

/// HLL flux between `(rho_l, v_l)` and `(rho_r, v_r)`; returns `(f_rho, f_m, max |S|)`.
#[inline(always)]
pub(super) fn hll<P: Pressure>(
    pr: P,
    rho_l: f64,
    v_l: f64,
    rho_r: f64,
    v_r: f64,
) -> (f64, f64, f64) {
    let p_l = pr.p(rho_l);
    let p_r = pr.p(rho_r);
    let w_l = v_l + p_l;
    let w_r = v_r + p_r;
    let m_l = rho_l * w_l;
    let m_r = rho_r * w_r;
    let lam1_l = v_l - pr.dp(p_l);
    // middle state of the exact solution: w = w_L, v = v_R, p_M = w_L - v_R
    let p_m = fmax(w_l - v_r, 0.0);
    let lam1_m = v_r - pr.dp(p_m);
    let s_l = fmin(fmin(lam1_l, lam1_m), 0.0);
    let s_r = fmax(fmax(v_r, lam1_l), 0.0);
    let inv = 1.0 / fmax(s_r - s_l, 1e-300);
    let f_rho = (s_r * rho_l * v_l - s_l * rho_r * v_r + s_l * s_r * (rho_r - rho_l)) * inv;
    let f_m = (s_r * m_l * v_l - s_l * m_r * v_r + s_l * s_r * (m_r - m_l)) * inv;
    (f_rho, f_m, fmax(s_r, -s_l))
}

/// First-order HLL fluxes of the interior interfaces `i + 1/2` (`i = 0..n-2`) between the cell
/// averages, `F_{i+1/2} = HLL(U_i, U_{i+1})`, into `f_rho[i]`, `f_m[i]` and the interface speeds
/// `speed[i]`; true when every `|S| <= limit` (a boolean AND, so the loop vectorizes).
#[inline(always)]
pub(super) fn first_order_fluxes<P: Pressure>(
    pr: P,
    rho: &[f64],
    v: &[f64],
    f_rho: &mut [f64],
    f_m: &mut [f64],
    speed: &mut [f64],
    limit: f64,
) -> bool {
    let n = rho.len();
    let (rl, rr) = (&rho[..n - 1], &rho[1..n]);
    let (vl, vr) = (&v[..n - 1], &v[1..n]);
    let (fr, fm, sp) = (&mut f_rho[..n - 1], &mut f_m[..n - 1], &mut speed[..n - 1]);
    let mut ok = true;
    for i in 0..n - 1 {
        let (a, b, s) = hll(pr, rl[i], vl[i], rr[i], vr[i]);
        fr[i] = a;
        fm[i] = b;
        sp[i] = s;
        ok &= s <= limit;
    }
    ok
}

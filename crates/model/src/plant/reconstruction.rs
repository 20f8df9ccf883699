//! MUSCL reconstruction of the primitive variables `q = rho` and `q = v`: limited slopes
//!
//! ```text
//!   s_i = mc(q_i - q_{i-1}, q_{i+1} - q_i)            interior cells, monotonized central
//!   s_0 = minmod(q_1 - q_0, s_1),  s_{n-1} = minmod(q_{n-1} - q_{n-2}, s_{n-2})
//! ```
//! (a boundary cell borrows its neighbour's slope, which keeps second order for smooth data and
//! the face value between neighbouring averages), and the face traces
//! `q_{i+1/2}^- = q_i + s_i/2`, `q_{i+1/2}^+ = q_{i+1} - s_{i+1}/2`.

use super::flux::hll;
use super::pressure::Pressure;
use crate::limiters::{mc, minmod};

/// The limited slopes `s` of `q` (both of length `n >= 3`).
#[inline(always)]
pub(super) fn limited_slopes(q: &[f64], s: &mut [f64]) {
    let n = q.len();
    {
        let si = &mut s[1..n - 1];
        let (q0, q1, q2) = (&q[..n - 2], &q[1..n - 1], &q[2..n]);
        for i in 0..n - 2 {
            si[i] = mc(q1[i] - q0[i], q2[i] - q1[i]);
        }
    }
    s[0] = minmod(q[1] - q[0], s[1]);
    s[n - 1] = minmod(q[n - 1] - q[n - 2], s[n - 2]);
}

/// The limited slope of cell `i` of `q(0..n)`, as [`limited_slopes`] computes it (one cell, for
/// the readings between steps).
pub(super) fn slope_at(q: impl Fn(usize) -> f64, n: usize, i: usize) -> f64 {
    let inner = |i: usize| mc(q(i) - q(i - 1), q(i + 1) - q(i));
    if i == 0 {
        minmod(q(1) - q(0), inner(1))
    } else if i == n - 1 {
        minmod(q(n - 1) - q(n - 2), inner(n - 2))
    } else {
        inner(i)
    }
}

/// HLL fluxes of the interior interfaces `i + 1/2` (`i = 0..n-2`) between the MUSCL traces,
/// `F_{i+1/2} = HLL(rho_i + s_rho_i/2, v_i + s_v_i/2; rho_{i+1} - s_rho_{i+1}/2,
/// v_{i+1} - s_v_{i+1}/2)`, into `f_rho[i]`, `f_m[i]`, `speed[i]`; true when every
/// `|S| <= limit`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn muscl_fluxes<P: Pressure>(
    pr: P,
    rho: &[f64],
    v: &[f64],
    s_rho: &[f64],
    s_v: &[f64],
    f_rho: &mut [f64],
    f_m: &mut [f64],
    speed: &mut [f64],
    limit: f64,
) -> bool {
    let n = rho.len();
    let (sr_l, sr_r) = (&s_rho[..n - 1], &s_rho[1..n]);
    let (sv_l, sv_r) = (&s_v[..n - 1], &s_v[1..n]);
    let (rl, rr) = (&rho[..n - 1], &rho[1..n]);
    let (vl, vr) = (&v[..n - 1], &v[1..n]);
    let (fr, fm, sp) = (&mut f_rho[..n - 1], &mut f_m[..n - 1], &mut speed[..n - 1]);
    let mut ok = true;
    for i in 0..n - 1 {
        let (a, b, s) = hll(
            pr,
            rl[i] + 0.5 * sr_l[i],
            vl[i] + 0.5 * sv_l[i],
            rr[i] - 0.5 * sr_r[i],
            vr[i] - 0.5 * sv_r[i],
        );
        fr[i] = a;
        fm[i] = b;
        sp[i] = s;
        ok &= s <= limit;
    }
    ok
}

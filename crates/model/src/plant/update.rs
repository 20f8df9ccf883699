//! The state updates and their admissibility test, and the fixed-order lane reductions.
//!
//! ```text
//!   Euler:          U^{n+1} = U^n + dt L(U^n)
//!   SSP-RK2 (Heun): U^(1) = U^n + dt L(U^n),   U^{n+1} = U^n/2 + (U^(1) + dt L(U^(1)))/2
//! ```
//! Every update tests each cell for the admissible set `rho > floor`, `m` finite,
//! `v = m/rho - p(rho) >= 0` (as `m >= rho p(rho)`, no division) with boolean ANDs, so the loops
//! vectorize and have no early exit.

use super::pressure::Pressure;
use crate::limiters::fmax;

/// `sum x_i` in a fixed order with four interleaved partial sums (one vector register, unlike
/// one serial chain of additions, and the same on every machine).
#[inline(always)]
pub(super) fn lane_sum(x: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let chunks = x.chunks_exact(4);
    let rest = chunks.remainder();
    for c in chunks {
        let c: &[f64; 4] = c.try_into().unwrap_or(&[0.0; 4]);
        acc = [acc[0] + c[0], acc[1] + c[1], acc[2] + c[2], acc[3] + c[3]];
    }
    let mut total = (acc[0] + acc[2]) + (acc[1] + acc[3]);
    for &r in rest {
        total += r;
    }
    total
}

/// `max x_i` of non-negative speeds with four interleaved lanes (vectorizable). Called only when
/// every speed passed the CFL test, so none is NaN.
#[inline(always)]
pub(super) fn lane_max(x: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let chunks = x.chunks_exact(4);
    let rest = chunks.remainder();
    for c in chunks {
        for k in 0..4 {
            acc[k] = fmax(acc[k], c[k]);
        }
    }
    let mut m = fmax(fmax(acc[0], acc[1]), fmax(acc[2], acc[3]));
    for &r in rest {
        m = fmax(m, r);
    }
    m
}

/// Velocities down to `-VELOCITY_TOLERANCE` [m/s] count as `v >= 0` (rounding near vacuum).
pub(super) const VELOCITY_TOLERANCE: f64 = 1e-9;

/// The state `(rho, m)` is admissible for an RK2 stage: `rho > floor`, `m` finite and
/// `v = m/rho - p(rho) >= 0` (tested as `m >= rho p(rho)`, no division; a boolean expression,
/// so loops vectorize). A stage that is not falls back to first order.
#[inline(always)]
pub(super) fn admissible<P: Pressure>(pr: P, r: f64, mm: f64, floor: f64) -> bool {
    (r > floor) & (mm.abs() < f64::INFINITY) & (mm >= r * (pr.p(r) - VELOCITY_TOLERANCE))
}

/// The state `(rho, m)` is admissible for a first-order update, where vacuum is valid:
/// `rho >= 0`, `m` finite, and `v >= 0` (as `m >= rho p(rho)`) unless the cell is vacuum
/// (`rho <= rho_vac`, where `v` is not taken from `m`, see [`super::vacuum`]).
#[inline(always)]
pub(super) fn admissible_or_vacuum<P: Pressure>(pr: P, r: f64, mm: f64, rho_vac: f64) -> bool {
    (r >= 0.0)
        & (mm.abs() < f64::INFINITY)
        & ((mm >= r * (pr.p(r) - VELOCITY_TOLERANCE)) | (r <= rho_vac))
}

/// The Euler step `U^(1) = U + dt L(U)` into `(r1, m1)`; true when every cell is
/// [`admissible_or_vacuum`], with boolean ANDs so the loop vectorizes.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn euler_checked<P: Pressure>(
    pr: P,
    rho_vac: f64,
    r0: &[f64],
    m0: &[f64],
    dr: &[f64],
    dm: &[f64],
    r1: &mut [f64],
    m1: &mut [f64],
    dt: f64,
) -> bool {
    let n = r0.len();
    let (m0, dr, dm) = (&m0[..n], &dr[..n], &dm[..n]);
    let (r1, m1) = (&mut r1[..n], &mut m1[..n]);
    let mut ok = true;
    for i in 0..n {
        let r = r0[i] + dt * dr[i];
        let mm = m0[i] + dt * dm[i];
        r1[i] = r;
        m1[i] = mm;
        ok &= admissible_or_vacuum(pr, r, mm, rho_vac);
    }
    ok
}

/// The first RK stage `U^(1) = U^n + dt L(U^n)` into `(r1, m1)`; true when every cell is
/// admissible with density floor `floor`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn rk_predict<P: Pressure>(
    pr: P,
    r0: &[f64],
    m0: &[f64],
    dr: &[f64],
    dm: &[f64],
    r1: &mut [f64],
    m1: &mut [f64],
    dt: f64,
    floor: f64,
) -> bool {
    let n = r0.len();
    let (m0, dr, dm) = (&m0[..n], &dr[..n], &dm[..n]);
    let (r1, m1) = (&mut r1[..n], &mut m1[..n]);
    let mut ok = true;
    for i in 0..n {
        let r = r0[i] + dt * dr[i];
        let mm = m0[i] + dt * dm[i];
        r1[i] = r;
        m1[i] = mm;
        ok &= admissible(pr, r, mm, floor);
    }
    ok
}

/// The Heun average `U^{n+1} = U^n/2 + (U^(1) + dt L(U^(1)))/2`, in place in `(r1, m1)`
/// (`r1[i]` depends only on `r0[i]`, `r1[i]` and `dr[i]`); true when every cell is admissible.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn rk_average<P: Pressure>(
    pr: P,
    r0: &[f64],
    m0: &[f64],
    dr: &[f64],
    dm: &[f64],
    r1: &mut [f64],
    m1: &mut [f64],
    dt: f64,
    floor: f64,
) -> bool {
    let n = r0.len();
    let (m0, dr, dm) = (&m0[..n], &dr[..n], &dm[..n]);
    let (r1, m1) = (&mut r1[..n], &mut m1[..n]);
    let mut ok = true;
    for i in 0..n {
        let r = 0.5 * r0[i] + 0.5 * (r1[i] + dt * dr[i]);
        let mm = 0.5 * m0[i] + 0.5 * (m1[i] + dt * dm[i]);
        r1[i] = r;
        m1[i] = mm;
        ok &= admissible(pr, r, mm, floor);
    }
    ok
}

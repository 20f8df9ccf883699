//! Source terms: the relaxation of `m` towards the equilibrium and the in-domain forcing.
//!
//! ```text
//!   relaxation:  s_m = rho (V+(rho) - v)/tau,  V+(rho) = max(v_f - p(rho), 0)
//!                    = (max(rho v_f, rho p) - m)/tau     [= (rho v_f - m)/tau for rho <= rho_m]
//!   forcing:     s_rho = (eta_q - rho eta_v)/v,     s_m = s_rho (w + rho p'(rho)) + rho eta_v
//! ```
//! The forcing `(eta_q, eta_v)` is the paper's eqs. (flux)-(velocity) uncertainty (perturbations
//! of `q = rho v` and `v`), rewritten for the conservative variables. Both are evaluated on the
//! stage's state, or for MUSCL-Hancock on the half-step state (`super::hancock`).

use super::pressure::Pressure;
use crate::limiters::fmax;

/// In-domain uncertainty `(eta_q, eta_v)` of eqs. (flux)-(velocity), evaluated at cell centres.
pub trait Forcing {
    /// Writes `eta_q(x_i, t)` [veh/s^2] and `eta_v(x_i, t)` [m/s^2] for every centre `x_i`.
    fn eval(&self, t: f64, x: &[f64], eta_q: &mut [f64], eta_v: &mut [f64]);
}

/// The relaxation source of `m` towards the equilibrium speed `V+(rho) = max(v_f - p(rho), 0)`:
/// `s_m = rho (V+ - v)/tau = (max(rho v_f, m - rho v) - m)/tau` (`rho p = m - rho v`, so no
/// pressure evaluation; `inv_tau = 1/tau`, `v` the cell velocity). For `rho <= rho_m` this is
/// the paper's `(rho v_f - m)/tau`. Above `rho_m` (which the characteristic inlet's `w_b > v_f`
/// and the forcing can reach, docs/VALIDATION.md) the paper's `V(rho) = v_f - p(rho)` is
/// negative and would drive a stopped cell backwards (`v < 0`, found by the vacuum proptest);
/// traffic at or above jam density relaxes towards standing still instead.
#[inline(always)]
pub(super) fn relaxation(rho: f64, m: f64, v: f64, v_f: f64, inv_tau: f64) -> f64 {
    (fmax(rho * v_f, m - rho * v) - m) * inv_tau
}

/// Adds the forcing sources `s_rho = (eta_q - rho eta_v)/v`, `s_m = s_rho (v + p + rho p') +
/// rho eta_v` to `d_rho`, `d_m` (which hold `D`, the flux divergence and relaxation), and leaves
/// `s_rho` in `eta_q` (spent) for the vehicle total. `(rho, v)` of `at` is the state the source
/// is evaluated on (the stage's state; the half-step state of MUSCL-Hancock), `(rho, m)` of
/// `base` the state the Euler update starts from. `off[i]` (the a-posteriori limiter of the
/// step driver) drops the forcing in cell `i`.
///
/// Positivity: `eta_q` does not vanish as `rho -> 0`, so the forcing would take vehicles out
/// of an empty cell. With `U* = U + dt D` (the Euler step from `base` without the forcing), the
/// density source is limited so that an Euler step of `dt` removes at most half of `rho*`, and
/// then the vehicles are removed at the cell's `w* = m*/rho*`:
/// ```text
///   s_rho = (eta_q - rho eta_v)/v,  s_m = s_rho (v + p + rho p') + rho eta_v   if s_rho > -rho*/(2 dt)
///   s_rho = -rho*/(2 dt),           s_m = -m*/(2 dt)                            otherwise
/// ```
/// so the limited step gives `U*/2`: `rho >= 0` and `w = w*`, hence `v = w* - p(rho*/2) >= v*`
/// (SSP-RK2 is a convex combination of such Euler steps). The vehicle total counts the `s_rho`
/// applied, so conservation is exact. The limiter acts only in a cell the forcing would more than
/// half empty in one step; `v` is floored at `1e-9` m/s in the division (a stopped cell).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn add_forcing<P: Pressure>(
    pr: P,
    dt: f64,
    off: Option<&[bool]>,
    base: (&[f64], &[f64]),
    at: (&[f64], &[f64]),
    eta_q: &mut [f64],
    eta_v: &[f64],
    d_rho: &mut [f64],
    d_m: &mut [f64],
) {
    match off {
        None => forcing_loop::<P, false>(pr, dt, &[], base, at, eta_q, eta_v, d_rho, d_m),
        Some(off) => forcing_loop::<P, true>(pr, dt, off, base, at, eta_q, eta_v, d_rho, d_m),
    }
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn forcing_loop<P: Pressure, const MASKED: bool>(
    pr: P,
    dt: f64,
    off: &[bool],
    (rho0, m0): (&[f64], &[f64]),
    (rho, v): (&[f64], &[f64]),
    eta_q: &mut [f64],
    eta_v: &[f64],
    d_rho: &mut [f64],
    d_m: &mut [f64],
) {
    let n = rho.len();
    let half_inv_dt = 0.5 / dt;
    let (rho0, m0, vv, eq, ev) = (&rho0[..n], &m0[..n], &v[..n], &mut eta_q[..n], &eta_v[..n]);
    let (d_rho, d_m) = (&mut d_rho[..n], &mut d_m[..n]);
    for i in 0..n {
        let r = rho[i];
        let vi = vv[i];
        let p = pr.p(r);
        let raw = (eq[i] - r * ev[i]) / fmax(vi, 1e-9);
        let limit = -(rho0[i] + dt * d_rho[i]) * half_inv_dt;
        let keep = raw > limit;
        let mut s_rho = if keep { raw } else { limit };
        let mut s_m = if keep {
            raw * (vi + p + pr.dp(p)) + r * ev[i]
        } else {
            -(m0[i] + dt * d_m[i]) * half_inv_dt
        };
        if MASKED && off[i] {
            s_rho = 0.0;
            s_m = 0.0;
        }
        d_rho[i] += s_rho;
        d_m[i] += s_m;
        // eta_q[i] is spent: keep s_rho for the total
        eq[i] = s_rho;
    }
}

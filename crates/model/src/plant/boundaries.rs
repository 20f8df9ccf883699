//! Boundary fluxes (congested regime `lambda1 < 0 < lambda2`: one condition enters at each end).
//!
//! - `x = 0`, the inlet: the demand `q_in >= 0` plus the ramp queue `Q` (`q_total = q_in +
//!   Q/dt`). The branch follows the first cell's 1-characteristic `lambda1 = v_0 - gamma p_0`:
//!   congested (`lambda1 < 0`): `v_b` is the first cell's speed (carried out along `lambda1`),
//!   the admitted mass flux `f = min(q_total, rho_cap v_b)`, `rho_b = f / v_b`; free flow
//!   (`lambda1 >= 0`, both characteristics enter): the demand enters at its free-flow
//!   equilibrium state `rho_b V(rho_b) = f`, `f = min(q_total, q_c)` (above capacity the road
//!   takes its capacity at the critical state). What the road refuses stays in the queue
//!   (the step driver's account: `Q += q_in dt - f dt`); nothing is lost. `F_m = f w_b`,
//!   `w_b = v_b + p(rho_b)`. This is [`super::InletKind::Characteristic`]; the demand-supply
//!   inlet [`demand_supply_inlet`] ([`super::InletKind::Lebacque`]) admits
//!   `min(q_total, Sigma(v_0))` at `w = v_f` instead.
//! - `x = L`, the outlet: `rho(L) = rho_out` (the mode's `rho^alpha`), `w` carried out from the
//!   last cell, `v(L) = w_N - p(rho_out)`; the measurement is `y = q(L) = rho_out v(L)`, taken as
//!   the exact Godunov flux of the last cell's trace against that ghost state.

use super::pressure::Pressure;
use crate::limiters::{fmax, fmin};

/// The inlet's flux and what it tells the step.
#[derive(Clone, Copy)]
pub(super) struct InletFlux {
    /// `F_rho(0) = f` [veh/s].
    pub f_rho: f64,
    /// `F_m(0) = f w_b`.
    pub f_m: f64,
    /// `max(|lambda1(U_b)|, v_b)` [m/s].
    pub speed: f64,
    /// The most the road admits now [veh/s]: `rho_cap v_b` (congested) or `q_c` (free flow).
    pub supply: f64,
}

/// The inlet flux of the module header: `rho_0`, `v_0` the first cell's average (they choose the
/// branch), `v_in` its trace at `x = 0` (the congested branch's `v_b`), `q_total` the demand
/// plus the queue over `dt`, `rho_cap` the density cap.
#[inline(always)]
pub(super) fn characteristic_inlet<P: Pressure>(
    pr: P,
    v_f: f64,
    rho_cap: f64,
    rho_0: f64,
    v_0: f64,
    v_in: f64,
    q_total: f64,
) -> InletFlux {
    let (mut v_b, mut rho_b, f_in, supply);
    if v_0 - pr.dp(pr.p(rho_0)) < 0.0 {
        // congested: v carried out along lambda1 < 0, the admitted flux capped by rho_cap v_b
        v_b = fmax(v_in, 1e-9);
        supply = rho_cap * v_b;
        f_in = fmin(q_total, supply);
        rho_b = f_in / v_b;
    } else {
        // free flow: both characteristics enter; the demand enters at its equilibrium state
        // rho_b V(rho_b) = q on the free branch, and above capacity the road takes its capacity
        // at the critical state (the rest waits in the queue)
        let (rho_c, q_c) = pr.critical(v_f);
        supply = q_c;
        f_in = fmin(q_total, q_c);
        rho_b = pr.free_flow_density(v_f, f_in).unwrap_or(rho_c);
        v_b = v_f - pr.p(rho_b);
        if !(v_b > 0.0) {
            v_b = 1e-9;
        }
    }
    if !(rho_b <= rho_cap) {
        rho_b = rho_cap;
    }
    let w_b = v_b + pr.p(rho_b);
    InletFlux {
        f_rho: f_in,
        f_m: f_in * w_b,
        speed: fmax((v_b - pr.dp(pr.p(rho_b))).abs(), v_b),
        supply,
    }
}

/// The demand-supply inlet of Lebacque, Mammar & Haj-Salem (2007), "Generic second order traffic
/// flow modelling" (Transportation and Traffic Theory 2007) and "The Aw-Rascle and Zhang's
/// model: vacuum problems, existence and regularity of the solutions of the Riemann problem"
/// (Transp. Res. B 41), with the upstream invariant `w_in = v_f` (the equilibrium's `w`):
///
/// ```text
///   v_0 = the first cell's trace at x = 0,   p(rho_M) = max(w_in - v_0, 0)   (w_M = w_in, v_M = v_0)
///   Sigma = q_c          if rho_M <= rho_c   (the supply of the downstream state at the upstream w)
///         = rho_M v_0    otherwise
///   f = min(q_total, Sigma),   F_rho(0) = f,   F_m(0) = f w_in
/// ```
/// `rho -> rho (w_in - p(rho))` is the equilibrium diagram for `w_in = v_f`, so its critical
/// density and capacity are `rho_c`, `q_c`. This is the Godunov flux of the Riemann problem
/// between an upstream state of invariant `w_in` with demand `q_total` and the first cell. The
/// interface state (for the CFL speed) is the free-flow state of flux `f` when the demand
/// limits, else `M` (or the critical state when `rho_M <= rho_c`). No density cap is needed:
/// `rho_M <= rho_m`, with equality only at `v_0 = 0`, where `Sigma = 0`.
#[inline(always)]
pub(super) fn demand_supply_inlet<P: Pressure>(
    pr: P,
    v_f: f64,
    v_0: f64,
    q_total: f64,
) -> InletFlux {
    let (rho_c, q_c) = pr.critical(v_f);
    let rho_mid = pr.density_of_pressure(fmax(v_f - v_0, 0.0));
    let congested = rho_mid > rho_c;
    let supply = if congested { rho_mid * v_0 } else { q_c };
    let f = fmin(q_total, supply);
    let (rho_b, v_b) = if q_total < supply {
        let r = pr.free_flow_density(v_f, f).unwrap_or(rho_c);
        (r, v_f - pr.p(r))
    } else if congested {
        (rho_mid, v_0)
    } else {
        (rho_c, v_f - pr.p(rho_c))
    };
    InletFlux {
        f_rho: f,
        f_m: f * v_f,
        speed: fmax((v_b - pr.dp(pr.p(rho_b))).abs(), v_b),
        supply,
    }
}

/// Exact Godunov flux at the outlet: the Riemann problem between the last cell's trace
/// `(rho_n, v_n)` and the ghost `(rho_out, w_n - p(rho_out))` has the same `w` on both sides, so it
/// is a single 1-wave. Congested (the wave moves upstream): the ghost state, `y = rho_out v_out`.
/// A shock from a lighter interior that moves out, or a fan whose head is out: the interior state
/// (or the sonic state `p = w/(1 + gamma)` inside a transonic fan). Returns `(f_rho, f_m, speed)`.
#[inline(always)]
pub(super) fn outlet_flux<P: Pressure>(
    pr: P,
    rho_n: f64,
    v_n: f64,
    rho_out: f64,
) -> (f64, f64, f64) {
    let p_n = pr.p(rho_n);
    let w = v_n + p_n;
    let p_out = pr.p(rho_out);
    let v_out = fmax(w - p_out, 0.0);
    let lam_n = v_n - pr.dp(p_n);
    let lam_out = v_out - pr.dp(p_out);
    let speed = fmax(lam_n.abs(), lam_out.abs());
    let ghost = (rho_out * v_out, rho_out * v_out * w, speed);
    let inner = (rho_n * v_n, rho_n * v_n * w, speed);
    if rho_n < rho_out {
        // shock
        let s = (rho_out * v_out - rho_n * v_n) / (rho_out - rho_n);
        if s < 0.0 { ghost } else { inner }
    } else if lam_out <= 0.0 {
        ghost
    } else if lam_n >= 0.0 {
        inner
    } else {
        // transonic rarefaction: lambda1 = w - p - rho p'(rho) = 0 (p = w/(1 + gamma) for the
        // power law)
        let (rho_s, p_s) = pr.sonic(w);
        let v_s = w - p_s;
        (rho_s * v_s, rho_s * v_s * w, speed)
    }
}

//! Source terms: the relaxation of `m` towards the equilibrium and the in-domain forcing.
//!
//! ```text
//!   relaxation:  s_m = (rho v_f - m)/tau           [= rho (V(rho) - v)/tau, linear in U]
//!   forcing:     s_rho = (eta_q - rho eta_v)/v,     s_m = s_rho (w + gamma p) + rho eta_v
//! ```
//! The forcing `(eta_q, eta_v)` is the paper's eqs. (flux)-(velocity) uncertainty (perturbations
//! of `q = rho v` and `v`), rewritten for the conservative variables.

use super::pressure::Pressure;

/// In-domain uncertainty `(eta_q, eta_v)` of eqs. (flux)-(velocity), evaluated at cell centres.
pub trait Forcing {
    /// Writes `eta_q(x_i, t)` [veh/s^2] and `eta_v(x_i, t)` [m/s^2] for every centre `x_i`.
    fn eval(&self, t: f64, x: &[f64], eta_q: &mut [f64], eta_v: &mut [f64]);
}

/// The relaxation source of `m`: `(rho v_f - m) / tau` (with `inv_tau = 1/tau`).
#[inline(always)]
pub(super) fn relaxation(rho: f64, m: f64, v_f: f64, inv_tau: f64) -> f64 {
    (rho * v_f - m) * inv_tau
}

/// Adds the forcing sources `s_rho = (eta_q - rho eta_v)/v`, `s_m = s_rho (v + p + gamma p) +
/// rho eta_v` to `d_rho`, `d_m`, and leaves `s_rho` in `eta_q` (spent) for the vehicle total.
#[inline(always)]
pub(super) fn add_forcing<P: Pressure>(
    pr: P,
    rho: &[f64],
    v: &[f64],
    eta_q: &mut [f64],
    eta_v: &[f64],
    d_rho: &mut [f64],
    d_m: &mut [f64],
) {
    let n = rho.len();
    let g = pr.gamma();
    let (vv, eq, ev) = (&v[..n], &mut eta_q[..n], &eta_v[..n]);
    let (d_rho, d_m) = (&mut d_rho[..n], &mut d_m[..n]);
    for i in 0..n {
        let r = rho[i];
        let vi = vv[i];
        let p = pr.p(r);
        let s_rho = (eq[i] - r * ev[i]) / vi;
        let s_m = s_rho * (vi + p + g * p) + r * ev[i];
        d_rho[i] += s_rho;
        d_m[i] += s_m;
        // eta_q[i] is spent: keep s_rho for the total
        eq[i] = s_rho;
    }
}

//! The MUSCL-Hancock predictor, on the primitive variables `W = (rho, v)`.
//!
//! The quasi-linear form of the ARZ system in `W` (with `rho p'(rho) = gamma p(rho)`):
//! ```text
//!   rho_t + v rho_x + rho v_x = 0
//!   v_t + (v - gamma p) v_x   = (V+(rho) - v)/tau,   V+(rho) = max(v_f - p(rho), 0)
//! ```
//! With the limited slopes `s_rho`, `s_v` of the cell averages at `t^n` (MUSCL's, from
//! [`super::reconstruction`]) each cell's centre state advances half a step, `c = dt/(2 dx)`:
//! ```text
//!   rho_i^{n+1/2} = rho_i - c (v_i s_rho_i + rho_i s_v_i)
//!   v_i^{n+1/2}   = v_i - c (v_i - gamma p_i) s_v_i + (dt/2) (V+(rho_i) - v_i)/tau
//!   m_i^{n+1/2}   = rho_i^{n+1/2} (v_i^{n+1/2} + p(rho_i^{n+1/2}))
//! ```
//! and the face traces at `t + dt/2` are `W_i^{n+1/2} -+ s_i/2`. One HLL flux per interface
//! between these traces and the sources at the half-step centre state give the update
//! ```text
//!   U_i^{n+1} = U_i^n - dt/dx (F_{i+1/2} - F_{i-1/2}) + dt S(U_i^{n+1/2}, t + dt/2)
//! ```
//! (van Leer 1984; Toro, "Riemann Solvers and Numerical Methods for Fluid Dynamics", 3rd ed.,
//! sect. 14.4, there on the conservative variables): conservative in `(rho, m)`, second order in
//! space and time for smooth solutions, one flux evaluation and one division per cell for the
//! velocity (SSP-RK2 takes two of each). The predictor needs no division: it works on `W`,
//! which the velocity pass already has. The forcing enters the corrector only, evaluated at
//! `t + dt/2` on the half-step state (leaving it out of the predictor costs `O(dt A^2)` in its
//! amplitude `A`, against a second division per cell).
//!
//! Guard: a predicted trace is not confined between neighbouring averages (MUSCL's are), so
//! near vacuum or at a sharp front it can leave the invariant region. The predictor reports
//! whether every trace has `rho >= 0` and `v >= -1e-9`; a step with one that has not, like a
//! step whose result leaves the admissible set, is redone at first order.

use super::pressure::Pressure;
use super::update::VELOCITY_TOLERANCE;
use crate::limiters::fmax;

/// The half-step centre states `rho_h`, `v_h`, `m_h` of the module header from the averages
/// `rho`, `v` and their slopes (`c = dt/(2 dx)`, `half_dt_over_tau = dt/(2 tau)`); true when
/// every trace `W_h -+ s/2` has `rho >= 0` and `v >= -1e-9` (boolean ANDs, so the loop
/// vectorizes).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn predict<P: Pressure>(
    pr: P,
    c: f64,
    half_dt_over_tau: f64,
    v_f: f64,
    rho: &[f64],
    v: &[f64],
    s_rho: &[f64],
    s_v: &[f64],
    rho_h: &mut [f64],
    v_h: &mut [f64],
    m_h: &mut [f64],
) -> bool {
    let n = rho.len();
    let (v, s_rho, s_v) = (&v[..n], &s_rho[..n], &s_v[..n]);
    let (rho_h, v_h, m_h) = (&mut rho_h[..n], &mut v_h[..n], &mut m_h[..n]);
    let mut ok = true;
    for i in 0..n {
        let (r, vi, sr, sv) = (rho[i], v[i], s_rho[i], s_v[i]);
        let p = pr.p(r);
        let rh = r - c * (vi * sr + r * sv);
        let vh = vi - c * (vi - pr.dp(p)) * sv + half_dt_over_tau * (fmax(v_f - p, 0.0) - vi);
        rho_h[i] = rh;
        v_h[i] = vh;
        m_h[i] = rh * (vh + pr.p(rh));
        ok &= (rh - 0.5 * sr.abs() >= 0.0) & (vh - 0.5 * sv.abs() >= -VELOCITY_TOLERANCE);
    }
    ok
}

#[cfg(test)]
mod tests {
    use super::super::pressure::{Pressure, PressureLaw};
    use super::super::reconstruction::limited_slopes;
    use super::*;
    use crate::samples::{paper_modes, paper_segment};

    fn run<T>(f: impl Fn(super::super::pressure::LinearPressure) -> T) -> T {
        let fd = paper_modes()[1].diagram(&paper_segment(), 0.0);
        match PressureLaw::of(&fd) {
            PressureLaw::Linear(pr) => f(pr),
            PressureLaw::Power(_) | PressureLaw::Triangular(_) => {
                unreachable!("the paper's gamma is 1")
            }
        }
    }

    /// Uniform speed and a linear density, no relaxation: `rho_t + v rho_x = 0` moves the line
    /// by `v dt/2` in half a step, so the predicted centre state is the exact solution
    /// `rho(x_i - v dt/2)`, and `v` stays.
    #[test]
    fn predictor_is_exact_for_a_linear_density_in_uniform_flow() {
        run(|pr| {
            let (n, dx, dt, v0) = (8, 2.5, 0.05, 12.0);
            let rho: Vec<f64> = (0..n).map(|i| 0.05 + 0.001 * i as f64).collect();
            let v = vec![v0; n];
            let (mut s_rho, mut s_v) = (vec![0.0; n], vec![0.0; n]);
            limited_slopes(&rho, &mut s_rho);
            limited_slopes(&v, &mut s_v);
            let (mut rh, mut vh, mut mh) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            let ok = predict(
                pr,
                0.5 * dt / dx,
                0.0,
                28.0,
                &rho,
                &v,
                &s_rho,
                &s_v,
                &mut rh,
                &mut vh,
                &mut mh,
            );
            assert!(ok);
            for i in 0..n {
                // the exact solution at x_i, t + dt/2: the line (0.001 per cell) shifted
                let exact = rho[i] - 0.001 * v0 * 0.5 * dt / dx;
                assert!(
                    (rh[i] - exact).abs() < 1e-15,
                    "cell {i}: {} vs {exact}",
                    rh[i]
                );
                assert!((vh[i] - v0).abs() < 1e-15);
                assert!((mh[i] - rh[i] * (v0 + pr.p(rh[i]))).abs() < 1e-15);
            }
        });
    }

    /// A cell next to vacuum with a steep rise behind it: `rho = (0, 0, r, 3r, 3r)`, `v = 20`.
    /// Only cell 2 has a slope, MC's `min(2 r, 4 r, 1.5 r) = 1.5 r`, so its left trace at
    /// `t + dt/2` is `r - c v 1.5 r - 0.75 r` (`s_v = 0`), negative exactly when `c v > 1/6`:
    /// the guard must refuse it then and accept it below.
    #[test]
    fn predictor_refuses_a_trace_below_vacuum() {
        run(|pr| {
            let r = 1e-3;
            let rho = [0.0, 0.0, r, 3.0 * r, 3.0 * r];
            let v = [20.0; 5];
            let (mut s_rho, mut s_v) = ([0.0; 5], [0.0; 5]);
            limited_slopes(&rho, &mut s_rho);
            limited_slopes(&v, &mut s_v);
            assert!((s_rho[2] - 1.5 * r).abs() < 1e-18);
            assert!(
                s_rho
                    .iter()
                    .enumerate()
                    .all(|(i, &s)| i == 2 || s.abs() < f64::MIN_POSITIVE)
            );
            for (cv, expect) in [(0.2, false), (0.15, true)] {
                let (mut rh, mut vh, mut mh) = ([0.0; 5], [0.0; 5], [0.0; 5]);
                let ok = predict(
                    pr,
                    cv / 20.0,
                    0.0,
                    28.0,
                    &rho,
                    &v,
                    &s_rho,
                    &s_v,
                    &mut rh,
                    &mut vh,
                    &mut mh,
                );
                let trace = rh[2] - 0.5 * s_rho[2];
                let by_hand = r - cv * 1.5 * r - 0.75 * r;
                assert!((trace - by_hand).abs() < 1e-18, "{trace} vs {by_hand}");
                assert_eq!(ok, expect, "c v = {cv}: trace {trace:e}");
            }
        });
    }
}

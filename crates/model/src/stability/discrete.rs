//! The semi-discrete first-order upwind closed loop: its matrix and its spectrum.

use nalgebra::DMatrix;
use num_complex::Complex64;

use crate::ModeConstants;
use crate::sign::FeedbackSign;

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

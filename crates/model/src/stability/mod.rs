//! Closed-loop stability of the linear `(W, V)` system of one mode under the ramp law
//! `q_in = q* + U`, `U = -s_k k (y - q*)`, i.e. the boundary condition
//! `W(0,t) = -h V(0,t) - s_k k c W(L,t)` ([`FeedbackSign::Negative`]: `s_k = +1`, the working
//! sign; [`FeedbackSign::Paper`]: `s_k = -1`, the paper's printed `U = +k (y - q*)`).
//!
//! # Characteristic function
//!
//! With modes `e^{st}`, `T1 = L/v*`, `T2 = L/(v* h)`, `T = T1 + T2`, `W(x) = W0 e^{-s x/v*}` and
//! the `V` equation integrated from `x = L` give
//!
//! ```text
//! Delta(s) = 1 + s_k k c e^{-s T1} + h l e^{-s T} - (1 - l e^{-s T}) / (1 + s tau (1+h)/h).
//! ```
//!
//! The last term equals `mu phi(mu (1 + a s))` with `mu = L/(tau v*)`, `a = tau (1+h)/h` (so
//! `mu a = T` and `l = e^{-mu}`) and `phi(w) = (1 - e^{-w})/w`, an entire function: the apparent
//! pole at `s = -1/a` is removable. `phi` and `phi'` are evaluated by their Taylor series for
//! `|w| < 0.1` and by a cancellation-free complex `expm1` otherwise.
//!
//! At `s = 0`: `Delta(0) = l (1+h) (1 + s_k k)` (`c = (1+h) l`, unit DC gain), so with the paper's
//! sign a real root crosses 0 at `k = 1`.
//!
//! # Neutral chain
//!
//! For `|s| -> infinity` the last term decays like `1/(a s)` and the roots approach those of the
//! difference operator `N(s) = 1 + s_k k c e^{-s T1} + h l e^{-s T}`. The real parts of the roots
//! of `N` never exceed [`neutral_bound`], the root `sigma` of `k c e^{-sigma T1} + h l e^{-sigma
//! T} = 1` (triangle inequality); the bound is the supremum when `T1/T` is irrational, and is
//! `< 0` iff `k c + h l < 1`. [`neutral_abscissa`] finds the rightmost root of `N` by Newton
//! iteration. The closed loop is exponentially stable iff the rightmost root of `Delta` and the
//! neutral abscissa are both `< 0` ([`spectral_abscissa`]).
//!
//! # Critical gain
//!
//! `Delta` and `N` are affine in `k`: on `s = i omega`,
//!
//! ```text
//! e^{i omega T1} Delta(i omega) = G_D(omega) + s_k k c,   e^{i omega T1} N(i omega) = G_N(omega) + s_k k c,
//! ```
//!
//! so a root sits on the imaginary axis iff `Im G(omega) = 0`, at the real gain
//! `k = -Re G(omega)/(s_k c)`. The critical gain is the smallest such `k > 0` over the window
//! (the spectrum moves continuously with `k`), provided the loop is stable at `k = 0`, which has
//! a closed form. [`critical_gain`] finds it from a scan of `Im G` in real arithmetic
//! ([`critical_gain_uncached`], about 0.1 ms) and caches it; [`critical_gain_with`] is the older
//! root-tracking search (Newton in the whole window for every `k` tried, ~0.35 s), kept as the
//! test truth.
//!
//! # Modules
//!
//! - [`characteristic()`]: `Delta(s)`, the neutral part `N(s)` and their derivatives;
//! - [`roots()`]: Newton root search in a window, the rightmost roots, the neutral bound and the
//!   spectral abscissa;
//! - [`gain`]: the critical gain: the cached imaginary-axis search and the root-tracking
//!   reference; `crossing` (the frequency scan) and `cache` behind it;
//! - `bracket`: Illinois false position on a sign-changing bracket, shared by both gain searches;
//! - [`discrete`]: the semi-discrete closed loop's matrix and spectrum;
//! - [`summary`]: [`ModeStability`], one mode's stability summary.

mod bracket;
mod cache;
pub mod characteristic;
mod crossing;
pub mod discrete;
pub mod gain;
pub mod roots;
pub mod summary;

use crate::ModelError;

pub use crate::sign::FeedbackSign;
pub use characteristic::{
    characteristic, characteristic_derivative, characteristic_with_derivative,
    neutral_with_derivative,
};
pub use crossing::critical_gain_uncached;
pub use discrete::{closed_loop_matrix, discrete_abscissa, discrete_spectrum};
pub use gain::{GainSearch, critical_gain, critical_gain_reference, critical_gain_with};
pub use roots::{
    Root, RootSearch, neutral_abscissa, neutral_bound, rightmost_root, roots, spectral_abscissa,
};
pub use summary::{ModeStability, RootSummary, mode_stability};

/// Errors of the stability analysis.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StabilityError {
    /// Invalid mode or segment.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// Newton found no root of `Delta` in the search window.
    #[error("no root of Delta found for k = {k} in the window 0 <= Im s <= {omega_max} rad/s")]
    NoRoot {
        /// The gain.
        k: f64,
        /// Upper end of the frequency window [rad/s].
        omega_max: f64,
    },
    /// A search parameter out of range.
    #[error("{name} = {value} {rule}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The rule it breaks.
        rule: &'static str,
    },
}

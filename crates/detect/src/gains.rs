//! Output-injection gains of the mode observers, from the backstepping kernels.
//!
//! Error system of detector `j` matched to the plant's mode (eqs. omegaErr-yErr, no mismatch):
//! ```text
//!   omega_t = -v omega_x - k1(x) zeta,      theta_t = v h theta_x + beta(x) omega - k2(x) zeta,
//!   omega(0) = -h theta(0) + delta,         theta(L) = l omega(L) - k3 zeta,   zeta = c omega(L).
//! ```
//! With `omega = phi - I_R(phi)`, `theta = psi - I_S(phi)`, `I_A(f)(x) = int_x^L A(x,z) f(z) dz`,
//! the target system `phi_t = -v phi_x`, `psi_t = v h psi_x`, `phi(0) = -h psi(0) + delta`,
//! `psi(L) = lambda phi(L)` holds iff
//! ```text
//!   R_x + R_z = 0,   h S_x - S_z = -beta(x) R(x,z)/v,   S(x,x) = -beta(x)/(v (1 + h)),
//!   R(0,z) = -h S(0,z),   k1(x) = -(v/c) R(x,L),   k2(x) = -(v/c) S(x,L),   lambda = l - c k3.
//! ```
//! Solution (`v (1 + h) = gamma p*`): `R = -h/(tau gamma p*)`, `S(x,z) = e^{-x/(tau v)}/(tau gamma p*)`.
//! The paper's printed kernels (R_def, S_def) and `lambda = l - k3` are kept as
//! [`GainKind::Paper`] for comparison; they do not satisfy these equations
//! (`crates/detect/tests/observer.rs` measures the residuals).

use rampguard_model::ModeConstants;
use serde::{Deserialize, Serialize};

/// Which observer gains to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GainKind {
    /// Kernels derived from the error system (default).
    #[default]
    Derived,
    /// The paper's printed R_def, S_def, k1 = (v/c) R(x,L), k2 = (v/c) S(x,L), lambda = l - k3.
    Paper,
    /// No output injection (`k1 = k2 = k3 = 0`): an open-loop copy of the linear model.
    None,
}

impl GainKind {
    /// `derived`, `paper` or `none`, as in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Derived => "derived",
            Self::Paper => "paper",
            Self::None => "none",
        }
    }
}

/// Backstepping kernels `R(x,z)`, `S(x,z)` of one gain kind for one mode.
#[derive(Debug, Clone, Copy)]
pub struct Kernels {
    kind: GainKind,
    c: ModeConstants,
}

impl Kernels {
    /// The kernels of `kind` for mode constants `c`.
    pub fn new(kind: GainKind, c: ModeConstants) -> Self {
        Self { kind, c }
    }

    fn tgp(&self) -> f64 {
        self.c.tau * self.c.gamma * self.c.p_star
    }

    /// `R(x, z)`.
    pub fn r(&self, x: f64, z: f64) -> f64 {
        let (h, tgp) = (self.c.h, self.tgp());
        match self.kind {
            GainKind::Derived => -h / tgp,
            GainKind::Paper => h / tgp * (h * (x - z) / tgp).exp(),
            GainKind::None => 0.0,
        }
    }

    /// `S(x, z)`.
    pub fn s(&self, x: f64, z: f64) -> f64 {
        let (h, tgp) = (self.c.h, self.tgp());
        match self.kind {
            GainKind::Derived => (-x / (self.c.tau * self.c.v_star)).exp() / tgp,
            GainKind::Paper => -((-x - h * z) / tgp).exp() / tgp,
            GainKind::None => 0.0,
        }
    }
}

/// The injection gains of one observer at its cell centres.
#[derive(Debug, Clone, PartialEq)]
pub struct BacksteppingGains {
    /// Kind of gains.
    pub kind: GainKind,
    /// Target boundary coefficient `lambda` of `psi(L) = lambda phi(L)`.
    pub lambda: f64,
    /// `k1(x_i)` [1/s].
    pub k1: Vec<f64>,
    /// `k2(x_i)` [1/s].
    pub k2: Vec<f64>,
    /// Boundary gain `k3` (a scalar).
    pub k3: f64,
}

impl BacksteppingGains {
    /// Gains at the centres `x` for mode constants `c`:
    /// derived: `k1 = -(v/c) R(x,L)`, `k2 = -(v/c) S(x,L)`, `k3 = (l - lambda)/c`;
    /// paper: `k1 = (v/c) R(x,L)`, `k2 = (v/c) S(x,L)`, `k3 = l - lambda`.
    pub fn new(kind: GainKind, c: &ModeConstants, lambda: f64, x: &[f64]) -> Self {
        let ker = Kernels::new(kind, *c);
        let l_end = c.length;
        let (sign, k3) = match kind {
            GainKind::Derived => (-1.0, (c.l - lambda) / c.c),
            GainKind::Paper => (1.0, c.l - lambda),
            GainKind::None => (0.0, 0.0),
        };
        let g = sign * c.v_star / c.c;
        Self {
            kind,
            lambda,
            k1: x.iter().map(|&x| g * ker.r(x, l_end)).collect(),
            k2: x.iter().map(|&x| g * ker.s(x, l_end)).collect(),
            k3,
        }
    }
}

/// Residuals of the kernel equations at `(x, z)`, by central differences of step `eps`:
/// `[R_x + R_z, h S_x - S_z + beta R / v]`, and of the boundary conditions at `x`:
/// `[S(x,x) + beta(x)/(v (1+h)), R(0,x) + h S(0,x)]`.
pub fn kernel_residuals(k: &Kernels, c: &ModeConstants, x: f64, z: f64, eps: f64) -> [f64; 4] {
    let rx = (k.r(x + eps, z) - k.r(x - eps, z)) / (2.0 * eps);
    let rz = (k.r(x, z + eps) - k.r(x, z - eps)) / (2.0 * eps);
    let sx = (k.s(x + eps, z) - k.s(x - eps, z)) / (2.0 * eps);
    let sz = (k.s(x, z + eps) - k.s(x, z - eps)) / (2.0 * eps);
    let v = c.v_star;
    [
        rx + rz,
        c.h * sx - sz + c.beta(x) * k.r(x, z) / v,
        k.s(x, x) + c.beta(x) / (v * (1.0 + c.h)),
        k.r(0.0, x) + c.h * k.s(0.0, x),
    ]
}

//! The pressure law `p(rho)` of the diagram ([`crate::DiagramShape`]), monomorphized so the
//! `gamma = 1` path has no `powf`:
//!
//! ```text
//!   linear (gamma = 1):  p(rho) = a rho,                       a = v_f / rho_m
//!   power law:           p(rho) = v_f (rho / rho_m)^gamma
//!   triangular:          p(rho) = max(0, v_f + w - w rho_m / rho)
//! ```
//! with the equilibrium speed `V(rho) = v_f - p(rho)`, `rho p'(rho)` as a function of `p` (the
//! 1-characteristic is `lambda1 = v - rho p'`), the free-flow root of `rho V(rho) = q`, the
//! critical density (the maximum of `rho V(rho)`), the inverse `rho = p^{-1}(p)` and the sonic
//! state of a 1-wave.

use crate::limiters::fmax;
use crate::{DiagramShape, FundamentalDiagram};

/// Pressure law `p(rho)`; monomorphized so the `gamma = 1` path has no `powf`.
pub(super) trait Pressure: Copy {
    fn p(self, rho: f64) -> f64;
    /// `rho p'(rho)` at the state whose pressure is `p` (`gamma p` for the power law).
    fn dp(self, p: f64) -> f64;
    /// The sonic state `(rho_s, p_s)` of the 1-wave of invariant `w = v + p`: where
    /// `lambda1 = w - p - rho p'(rho) = 0`.
    fn sonic(self, w: f64) -> (f64, f64);
    /// The free-flow root of `rho (v_f - p(rho)) = q` (`q` below capacity), else `None`.
    fn free_flow_density(self, v_f: f64, q: f64) -> Option<f64>;
    /// The critical density (maximum of `rho V(rho)`) and the capacity `rho_c V(rho_c)`.
    fn critical(self, v_f: f64) -> (f64, f64);
    /// `rho` with `p(rho) = p`.
    fn density_of_pressure(self, p: f64) -> f64;
}

/// The diagram's pressure law, resolved once per call so the kernels are monomorphized.
#[derive(Clone, Copy)]
pub(super) enum PressureLaw {
    Linear(LinearPressure),
    Power(PowerPressure),
    Triangular(TriangularPressure),
}

impl PressureLaw {
    /// `Triangular` for the triangular shape, else `Linear` when `gamma = 1`, else `Power`.
    pub(super) fn of(fd: &FundamentalDiagram) -> Self {
        if let DiagramShape::Triangular { wave_speed: w } = fd.shape {
            let c1 = fd.v_f + w;
            let a = w * fd.rho_max;
            PressureLaw::Triangular(TriangularPressure {
                c1,
                a,
                rho_c: a / c1,
            })
        } else if fd.is_linear() {
            PressureLaw::Linear(LinearPressure {
                a: fd.v_f / fd.rho_max,
            })
        } else {
            PressureLaw::Power(PowerPressure {
                v_f: fd.v_f,
                inv_rho_m: 1.0 / fd.rho_max,
                gamma: fd.gamma,
            })
        }
    }
}

/// `p(rho) = a rho`.
#[derive(Clone, Copy)]
pub(super) struct LinearPressure {
    /// `v_f / rho_m`.
    a: f64,
}
impl Pressure for LinearPressure {
    #[inline(always)]
    fn p(self, rho: f64) -> f64 {
        self.a * rho
    }
    #[inline(always)]
    fn dp(self, p: f64) -> f64 {
        p
    }
    fn sonic(self, w: f64) -> (f64, f64) {
        let p_s = w / 2.0;
        (self.density_of_pressure(p_s), p_s)
    }
    fn free_flow_density(self, v_f: f64, q: f64) -> Option<f64> {
        // a rho^2 - v_f rho + q = 0, smaller root, written without cancellation
        let disc = v_f * v_f - 4.0 * self.a * q;
        (disc >= 0.0).then(|| 2.0 * q / (v_f + disc.sqrt()))
    }
    fn density_of_pressure(self, p: f64) -> f64 {
        fmax(p, 0.0) / self.a
    }
    fn critical(self, v_f: f64) -> (f64, f64) {
        // rho_c = v_f/(2a) = rho_m/2, q_c = v_f^2/(4a)
        let rho_c = 0.5 * v_f / self.a;
        (rho_c, 0.25 * v_f * v_f / self.a)
    }
}

/// `p(rho) = v_f (rho / rho_m)^gamma`.
#[derive(Clone, Copy)]
pub(super) struct PowerPressure {
    v_f: f64,
    inv_rho_m: f64,
    gamma: f64,
}
impl Pressure for PowerPressure {
    #[inline(always)]
    fn p(self, rho: f64) -> f64 {
        self.v_f * (rho * self.inv_rho_m).powf(self.gamma)
    }
    #[inline(always)]
    fn dp(self, p: f64) -> f64 {
        self.gamma * p
    }
    fn sonic(self, w: f64) -> (f64, f64) {
        let p_s = w / (1.0 + self.gamma);
        (self.density_of_pressure(p_s), p_s)
    }
    fn free_flow_density(self, v_f: f64, q: f64) -> Option<f64> {
        // rho V(rho) is concave with its maximum at the critical density
        let rho_m = 1.0 / self.inv_rho_m;
        let rho_c = rho_m * (1.0 + self.gamma).powf(-1.0 / self.gamma);
        let flow = |r: f64| r * (v_f - self.p(r));
        if q > flow(rho_c) {
            return None;
        }
        if q <= 0.0 {
            return Some(0.0);
        }
        let (mut lo, mut hi) = (0.0, rho_c);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if flow(mid) < q { lo = mid } else { hi = mid }
        }
        Some(0.5 * (lo + hi))
    }
    fn density_of_pressure(self, p: f64) -> f64 {
        if p <= 0.0 {
            0.0
        } else {
            (p / self.v_f).powf(1.0 / self.gamma) / self.inv_rho_m
        }
    }
    fn critical(self, v_f: f64) -> (f64, f64) {
        let rho_m = 1.0 / self.inv_rho_m;
        let rho_c = rho_m * (1.0 + self.gamma).powf(-1.0 / self.gamma);
        (rho_c, rho_c * (v_f - self.p(rho_c)))
    }
}

/// `p(rho) = max(0, c1 - a/rho)`, `c1 = v_f + w`, `a = w rho_m`: zero up to the critical density
/// `rho_c = a/c1`, then `rho p'(rho) = a/rho = c1 - p`.
#[derive(Clone, Copy)]
pub(super) struct TriangularPressure {
    c1: f64,
    a: f64,
    rho_c: f64,
}
impl Pressure for TriangularPressure {
    #[inline(always)]
    fn p(self, rho: f64) -> f64 {
        // rho = 0: a/rho = inf, c1 - inf = -inf, and the max is 0
        fmax(self.c1 - self.a / rho, 0.0)
    }
    #[inline(always)]
    fn dp(self, p: f64) -> f64 {
        if p > 0.0 { self.c1 - p } else { 0.0 }
    }
    fn sonic(self, _w: f64) -> (f64, f64) {
        // lambda1 = w - c1 < 0 on the congested part of any 1-wave and v = w > 0 on its free
        // part: a transonic 1-wave is sonic at the kink, (rho_c, p = 0)
        (self.rho_c, 0.0)
    }
    fn free_flow_density(self, v_f: f64, q: f64) -> Option<f64> {
        // V = v_f on the free branch: rho = q/v_f up to capacity v_f rho_c
        if q > v_f * self.rho_c {
            return None;
        }
        Some(fmax(q, 0.0) / v_f)
    }
    fn density_of_pressure(self, p: f64) -> f64 {
        if p <= 0.0 {
            self.rho_c
        } else {
            self.a / fmax(self.c1 - p, 1e-12)
        }
    }
    fn critical(self, v_f: f64) -> (f64, f64) {
        (self.rho_c, self.rho_c * v_f)
    }
}

//! What the monitor knows of each mode at construction: its nominal constants and its ramp law.
//!
//! The ramp law of mode `m` is the meter's proportional law
//! ```text
//!   U_m(y) = clamp(s k_m (y - q*_m), u_min, u_max),   s = -1 (negative feedback) or +1 (paper)
//! ```
//! of the measured outlet flow `y`. Under the hypothesis "the law of mode `m` is applied" the
//! inlet demand of a sample is `max(0, q_s + U_m(y_meas))`, the same clipping as the plant's.
//! The detect crate cannot depend on the control crate (it must not see the attacks), so the law
//! is restated here; the operator's side builds it from the same numbers as the meter (`rampguard-operator`).

use serde::{Deserialize, Serialize};

use crate::DetectError;

/// One mode's proportional ramp law `U(y) = clamp(s k (y - q*), u_min, u_max)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RampLaw {
    /// Gain `k >= 0`.
    pub k: f64,
    /// Set point `q*` [veh/s].
    pub q_star: f64,
    /// `-1` for `U = -k (y - q*)` (the working sign), `+1` for the paper's printed sign.
    pub sign: f64,
    /// Optional lower bound on `U` [veh/s].
    pub u_min: Option<f64>,
    /// Optional upper bound on `U` [veh/s].
    pub u_max: Option<f64>,
}

impl RampLaw {
    /// `U = -k (y - q*)`, unbounded.
    pub fn negative(k: f64, q_star: f64) -> Self {
        Self {
            k,
            q_star,
            sign: -1.0,
            u_min: None,
            u_max: None,
        }
    }

    /// `U(y)`, clamped to the bounds.
    pub fn u(&self, y: f64) -> f64 {
        let mut u = self.sign * self.k * (y - self.q_star);
        if let Some(hi) = self.u_max {
            u = u.min(hi);
        }
        if let Some(lo) = self.u_min {
            u = u.max(lo);
        }
        u
    }

    /// The measurement `y` with `U(y) = u`, when `u` lies strictly inside the bounds and `k > 0`
    /// (the law is then invertible); `None` otherwise.
    pub fn invert(&self, u: f64) -> Option<f64> {
        let inside = self.u_min.is_none_or(|lo| u > lo) && self.u_max.is_none_or(|hi| u < hi);
        (inside && self.k > 0.0).then(|| self.q_star + u / (self.sign * self.k))
    }
}

/// One admissible mode as the monitor knows it: nominal constants (not the plant's drawn
/// offsets) and the ramp law of its meter mode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModeModel {
    /// 1-based mode id.
    pub id: u32,
    /// Nominal free-flow speed `v_f` [m/s].
    pub v_f: f64,
    /// Desired (outlet) density `rho*` [veh/m].
    pub rho_star: f64,
    /// The mode's ramp law.
    pub law: RampLaw,
}

impl ModeModel {
    /// Checks the numbers (finite, positive where they must be).
    pub fn check(&self, rho_max: f64) -> Result<(), DetectError> {
        let bad = |field: &'static str, value: f64, rule: &'static str| {
            Err(DetectError::Setting { field, value, rule })
        };
        if self.id == 0 {
            return bad("modes.id", 0.0, "mode ids are 1-based");
        }
        if !(self.v_f.is_finite() && self.v_f > 0.0) {
            return bad("modes.v_f", self.v_f, "must be finite and > 0");
        }
        if !(self.rho_star > 0.0 && self.rho_star < rho_max) {
            return bad("modes.rho_star", self.rho_star, "must be in (0, rho_max)");
        }
        let l = &self.law;
        if !(l.k.is_finite() && l.k >= 0.0) {
            return bad("modes.law.k", l.k, "must be finite and >= 0");
        }
        if !l.q_star.is_finite() {
            return bad("modes.law.q_star", l.q_star, "must be finite");
        }
        if !((l.sign.abs() - 1.0).abs() <= 0.0) {
            return bad("modes.law.sign", l.sign, "must be -1 or +1");
        }
        for b in [l.u_min, l.u_max].into_iter().flatten() {
            if !b.is_finite() {
                return bad("modes.law bounds", b, "must be finite");
            }
        }
        if let (Some(lo), Some(hi)) = (l.u_min, l.u_max)
            && lo > hi
        {
            return bad("modes.law.u_min", lo, "must be <= u_max");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn law_and_inverse() {
        let l = RampLaw::negative(1.24, 0.96);
        assert!((l.u(1.0) + 1.24 * 0.04).abs() < 1e-15);
        let y = l.invert(l.u(0.9)).unwrap();
        assert!((y - 0.9).abs() < 1e-12);
        let b = RampLaw {
            u_max: Some(0.05),
            ..l
        };
        assert!(b.invert(b.u(0.5)).is_none());
        assert!(RampLaw::negative(0.0, 0.5).invert(0.0).is_none());
    }
}

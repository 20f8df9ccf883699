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

/// The physical meter's release under one mode's law (`control.meter = "physical"`): the meter
/// releases `r = clip(r*_m + U, r_min, r_max)` from the ramp queue, and never more than the
/// ramp holds, `r <= cap` (its queue over the step plus its arrivals, as the operator's ramp
/// loops measure them).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReleaseLaw {
    /// The mode's equilibrium ramp release `r*_m` [veh/s].
    pub r_star: f64,
    /// The meter's lowest release [veh/s].
    pub r_min: f64,
    /// The meter's highest release [veh/s].
    pub r_max: f64,
}

impl ReleaseLaw {
    /// `min(clip(r* + u, r_min, r_max), cap)`, at least 0 (`cap = None`: not measured).
    pub fn release(&self, u: f64, cap: Option<f64>) -> f64 {
        let r = (self.r_star + u).max(self.r_min).min(self.r_max);
        cap.map_or(r, |c| r.min(c)).max(0.0)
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
    /// With the physical meter, the release it gives (`None`: the paper's meter, the inflow is
    /// `q_s + U`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub release: Option<ReleaseLaw>,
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
        if let Some(r) = &self.release {
            for (field, v) in [
                ("modes.release.r_star", r.r_star),
                ("modes.release.r_min", r.r_min),
                ("modes.release.r_max", r.r_max),
            ] {
                if !(v.is_finite() && v >= 0.0) {
                    return bad(field, v, "must be finite and >= 0");
                }
            }
            if r.r_min > r.r_max {
                return bad("modes.release.r_min", r.r_min, "must be <= r_max");
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hand-computed: r* = 0.2, bounds [0.05, 0.25].
    #[test]
    fn release_is_clipped_by_the_bounds_and_the_ramp() {
        let r = ReleaseLaw {
            r_star: 0.2,
            r_min: 0.05,
            r_max: 0.25,
        };
        assert!((r.release(0.03, None) - 0.23).abs() < 1e-15);
        assert!((r.release(1.05, None) - 0.25).abs() < 1e-15);
        assert!((r.release(-1.0, None) - 0.05).abs() < 1e-15);
        // an empty ramp with 0.02 veh/s arriving releases the arrivals, whatever the command
        assert!((r.release(1.05, Some(0.02)) - 0.02).abs() < 1e-15);
        assert!((r.release(-1.0, Some(0.02)) - 0.02).abs() < 1e-15);
        assert!(r.release(0.0, Some(0.0)).abs() < 1e-15);
    }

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

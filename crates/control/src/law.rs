//! The ramp-meter feedback law of one mode.
//!
//! The paper prints `U_sigma = k^sigma (y - q*^sigma)` (Sec. II.A). Vehicles are conserved, so
//! the inflow-to-outflow DC gain is 1 and this sign feeds the outflow back positively: the loop
//! diverges for `k > 1` (erratum 3). The working sign is `U = -k (y - q*)`
//! ([`FeedbackSign::Negative`], the default); the printed one is kept as
//! [`FeedbackSign::Paper`] for reproduction.

use serde::{Deserialize, Serialize};

use rampguard_model::FeedbackSign;
use rampguard_model::field::{Checks, FieldError, num};

/// Proportional ramp-meter law of one mode: `U = s k (y_meas - q*)`, `s = -1` for
/// [`FeedbackSign::Negative`] and `s = +1` for [`FeedbackSign::Paper`], then clamped to
/// `[u_min, u_max]` where those bounds are given.
///
/// `U` [veh/s] modulates the total inflow `q_in = q_s + U`; with no bounds (the default) `U` is
/// unbounded and may be negative.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProportionalLaw {
    /// Gain `k` [-] (finite, >= 0).
    pub k: f64,
    /// Set point `q*` [veh/s] of the mode (finite, >= 0).
    pub q_star: f64,
    /// Sign convention; default [`FeedbackSign::Negative`].
    #[serde(default)]
    pub sign: FeedbackSign,
    /// Optional lower bound on `U` [veh/s]; default `None` (unbounded).
    #[serde(default)]
    pub u_min: Option<f64>,
    /// Optional upper bound on `U` [veh/s]; default `None` (unbounded).
    #[serde(default)]
    pub u_max: Option<f64>,
}

impl ProportionalLaw {
    /// The law `U = -k (y - q*)` with no bounds.
    pub fn new(k: f64, q_star: f64) -> Self {
        Self {
            k,
            q_star,
            sign: FeedbackSign::Negative,
            u_min: None,
            u_max: None,
        }
    }

    /// The same law with the given sign convention.
    pub fn with_sign(mut self, sign: FeedbackSign) -> Self {
        self.sign = sign;
        self
    }

    /// The same law with bounds `u_min <= U <= u_max` (either may be `None`).
    pub fn with_bounds(mut self, u_min: Option<f64>, u_max: Option<f64>) -> Self {
        self.u_min = u_min;
        self.u_max = u_max;
        self
    }

    /// The control `U(y_meas) = s k (y_meas - q*)` (`s = -1` Negative, `+1` Paper), clamped to
    /// the optional bounds.
    pub fn u(&self, y_meas: f64) -> f64 {
        let s = match self.sign {
            FeedbackSign::Negative => -1.0,
            FeedbackSign::Paper => 1.0,
        };
        let mut u = s * self.k * (y_meas - self.q_star);
        if let Some(hi) = self.u_max {
            u = u.min(hi);
        }
        if let Some(lo) = self.u_min {
            u = u.max(lo);
        }
        u
    }

    /// Checks every field, naming them `{prefix}.k`, `{prefix}.q_star`, ...
    ///
    /// Rules: `k` and `q_star` finite and >= 0; bounds finite; `u_min <= u_max`.
    pub fn validate(&self, prefix: &str) -> Vec<FieldError> {
        let mut c = Checks::new(prefix);
        c.non_negative("k", self.k);
        c.non_negative("q_star", self.q_star);
        let lo_ok = self.u_min.is_none_or(|v| c.finite("u_min", v));
        let hi_ok = self.u_max.is_none_or(|v| c.finite("u_max", v));
        if let (Some(lo), Some(hi), true, true) = (self.u_min, self.u_max, lo_ok, hi_ok)
            && lo > hi
        {
            c.err(
                "u_min",
                num(lo),
                format!("must be <= {} = {}", c.path("u_max"), num(hi)),
            );
        }
        c.into_errors()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * (1.0 + b.abs())
    }

    #[test]
    fn negative_sign_opposes_the_error() {
        let law = ProportionalLaw::new(0.5, 0.6);
        // y above the set point: release fewer vehicles.
        assert!(close(law.u(0.8), -0.1));
        assert!(close(law.u(0.4), 0.1));
        assert!(close(law.u(0.6), 0.0));
    }

    #[test]
    fn paper_sign_is_as_printed() {
        let law = ProportionalLaw::new(0.5, 0.6).with_sign(FeedbackSign::Paper);
        assert!(close(law.u(0.8), 0.1));
        assert!(close(law.u(0.4), -0.1));
    }

    #[test]
    fn default_sign_is_negative_and_unbounded() {
        let law: ProportionalLaw = serde_json::from_str(r#"{"k": 2.0, "q_star": 1.0}"#).unwrap();
        assert_eq!(law.sign, FeedbackSign::Negative);
        assert!(law.u_min.is_none() && law.u_max.is_none());
        assert!(close(law.u(11.0), -20.0));
        let paper: ProportionalLaw =
            serde_json::from_str(r#"{"k": 2.0, "q_star": 1.0, "sign": "paper"}"#).unwrap();
        assert_eq!(paper.sign, FeedbackSign::Paper);
    }

    #[test]
    fn bounds_clamp() {
        let law = ProportionalLaw::new(1.0, 0.5).with_bounds(Some(-0.2), Some(0.1));
        assert!(close(law.u(0.0), 0.1));
        assert!(close(law.u(1.0), -0.2));
        assert!(close(law.u(0.45), 0.05));
    }

    #[test]
    fn validation_names_the_field() {
        let e = ProportionalLaw::new(-1.0, 0.5).validate("law");
        assert_eq!(e[0].path, "law.k");
        let e = ProportionalLaw::new(1.0, f64::NAN).validate("modes[1]");
        assert_eq!(e[0].path, "modes[1].q_star");
        let e = ProportionalLaw::new(1.0, 0.5)
            .with_bounds(Some(1.0), Some(0.0))
            .validate("law");
        assert_eq!(e[0].path, "law.u_min");
        assert!(e[0].rule.contains("law.u_max"));
        assert!(ProportionalLaw::new(0.0, 0.0).validate("law").is_empty());
    }
}

//! `[detector.nonlinear]`: the settings of the nonlinear hypothesis bank, with their defaults and
//! one `validate(prefix)`.

use rampguard_model::field::Checks;
use rampguard_model::{FieldError, Order};
use serde::{Deserialize, Serialize};

/// Settings of the nonlinear hypothesis bank ([`crate::nonlinear::NonlinearBank`]).
///
/// Every default was chosen by measurement in a stand-alone lab (development seeds 1000-1099 and
/// 11000-11099; since deleted); the figures of record are the campaigns of docs/VALIDATION.md,
/// on other seeds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NonlinearSettings {
    /// Cell width of the estimators' own grid \[m\] (the closest width dividing the segment).
    /// Default 20 m (10 m and second order detected no better at 2-6 times the cost).
    pub dx: f64,
    /// Scheme order of the estimators (1: Godunov/HLL + Euler, 2: MUSCL + SSP-RK2, as the plant).
    /// Default 1.
    pub order: u8,
    /// CFL number of the estimators' internal step at the largest possible wave speed
    /// `max(1, gamma) (max_m v_f,m + vf_half_width)`. Default 0.9.
    pub cfl: f64,
    /// Assimilation period \[s\]: the samples of one block are averaged into one observation and the
    /// estimators advance over the block with the block-averaged demand; rounded to a whole
    /// number of samples (at least one). Default 0.5 s.
    pub block_s: f64,
    /// The inlet density cap of the estimators as a fraction of `rho_m` (the plant's
    /// `numerics.rho_cap_fraction`), in `[0.5, 1]` as the plant's: the estimators model the
    /// same inlet, and their nudging keeps densities in `[1e-3 rho_m, cap]`, so a cap below
    /// that floor has no state to keep. Default 0.98.
    pub rho_cap_fraction: f64,
    /// Half-width of the `v_f` offset range the grid spans about each mode's nominal `v_f` [m/s]
    /// (the plant draws the offset uniformly in `+-2.5`). Default 2.5.
    pub vf_half_width: f64,
    /// Points of the `v_f` grid (odd, so that the nominal `v_f` is one of them). Default 5.
    pub vf_points: u32,
    /// Forgetting time of the `v_f` fit \[s\]; 0 means no forgetting (the offset is constant per
    /// mode, and the fit restarts at every mode change). Default 0.
    pub vf_memory_s: f64,
    /// Relative standard deviation of the model error of a block-averaged reading (added in
    /// quadrature to the measurement noise of the block mean). Default 0.01.
    pub model_error: f64,
    /// A new "law of mode m since now" hypothesis is forked from the tracker every
    /// `max(fork_every_s, fork_spacing * x_first / v*_min)` \[s\] for every mode `m` other than the
    /// intended one (`x_first` the position of the sensor nearest the inlet, `v*_min` the slowest
    /// mode's equilibrium speed: the change time needs a resolution that is a fraction of the
    /// time its signature takes to reach a sensor). Default 5 s.
    pub fork_every_s: f64,
    /// See `fork_every_s`. Default 0.1.
    pub fork_spacing: f64,
    /// A fork older than this is dropped \[s\]. Default 250 s.
    pub fork_max_age_s: f64,
    /// A fork whose log-likelihood ratio falls below `-refute` is dropped (refuted). Default 50.
    pub refute: f64,
    /// At a supervisor switch, rewind the tracker to `switch - identification_delay` (when the
    /// traffic mode changed), give it the new mode's diagram there and replay the logged inputs
    /// up to the switch. Default true.
    pub replay_at_switch: bool,
    /// Period of the tracker snapshots kept for the replay \[s\]. Default 5 s.
    pub snapshot_every_s: f64,
    /// The estimators' inlet boundary condition (`characteristic` or `lebacque`): the road's
    /// own. Absent (default): the simulation's `numerics.inlet`; a bank built directly without it
    /// uses the characteristic inlet.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub inlet: Option<rampguard_model::InletKind>,
    /// Output-injection gain: the fraction of each block's innovation that corrects the cells
    /// that produce the reading, in every estimator ([`crate::nonlinear::ObservationMap::nudge`]).
    /// 0 leaves the copies open-loop. Default 0.3.
    pub nudge: f64,
    /// Half-width `k` of the Gaussian core of the innovation density, in standard deviations:
    /// `-log f(u) = u^2/2` for `|u| <= k`, `k |u| - k^2/2` beyond (Huber's least favourable
    /// density). Default 2.
    pub huber_k: f64,
    /// Timing error of the model \[s\]: a reading that changes at rate `dz/dt` adds
    /// `(timing_s dz/dt)^2` to the stated variance (the rate from the block means, less three
    /// standard deviations of their noise; the larger of this block's and the previous one's).
    /// Default 1 s.
    pub timing_s: f64,
    /// The `v_f` grid's copies restart from the main filter's state every `vf_window_s` \[s\]
    /// (multiple shooting: each window is an open-loop prediction from a synchronised state).
    /// Default 150 s.
    pub vf_window_s: f64,
    /// Main-filter variants (1..=7): offsets `0, -d, +d, -2d, +2d, ...` from the fitted `v_f`
    /// with `d = variant_dv`. Default 3.
    pub variants: u32,
    /// The offset step of the variants [m/s]. Default 2 (1 m/s: thresholds about 1.3-2 times
    /// higher and interior-sensor FDI delays about 1.5 s longer in the lab).
    pub variant_dv: f64,
    /// Memory of the variants' recent scores \[s\]. Default 30 s.
    pub select_memory_s: f64,
    /// Another variant replaces the selected one when its recent score is lower by this \[nats\].
    /// Default 5.
    pub select_margin: f64,
    /// Every `adopt_every_s` the worst variant restarts from the selected one \[s\]. Default 10 s.
    pub adopt_every_s: f64,
    /// A restarted variant whose first cell is within `flip_lambda` [m/s] of the inlet's branch
    /// switch (`|v - gamma p| < flip_lambda`) starts on the other branch (see
    /// [`crate::nonlinear::tracker`]); 0 disables it. Default 4 m/s.
    pub flip_lambda: f64,
    /// The sensor-health tests and fault hypotheses (`[detector.nonlinear.health]`,
    /// [`crate::health`]).
    pub health: crate::HealthSettings,
}

impl Default for NonlinearSettings {
    fn default() -> Self {
        Self {
            dx: 20.0,
            order: 1,
            cfl: 0.9,
            block_s: 0.5,
            rho_cap_fraction: 0.98,
            vf_half_width: 2.5,
            vf_points: 5,
            vf_memory_s: 0.0,
            model_error: 0.01,
            fork_every_s: 5.0,
            fork_spacing: 0.1,
            fork_max_age_s: 250.0,
            refute: 50.0,
            replay_at_switch: true,
            snapshot_every_s: 5.0,
            inlet: None,
            nudge: 0.3,
            huber_k: 2.0,
            timing_s: 1.0,
            vf_window_s: 150.0,
            variants: 3,
            variant_dv: 2.0,
            select_memory_s: 30.0,
            select_margin: 5.0,
            adopt_every_s: 10.0,
            flip_lambda: 4.0,
            health: crate::HealthSettings::default(),
        }
    }
}

impl NonlinearSettings {
    /// The scheme order.
    pub fn scheme_order(&self) -> Order {
        if self.order == 1 {
            Order::First
        } else {
            Order::Second
        }
    }

    /// Every violated rule, named `{prefix}.dx`, ...
    pub fn validate(&self, prefix: &str) -> Vec<FieldError> {
        let mut c = Checks::new(prefix);
        c.positive("dx", self.dx);
        if !(self.order == 1 || self.order == 2) {
            c.err("order", self.order.to_string(), "must be 1 or 2");
        }
        c.above_within("cfl", self.cfl, 0.0, 1.0);
        c.positive("block_s", self.block_s);
        c.within("rho_cap_fraction", self.rho_cap_fraction, 0.5, 1.0);
        c.non_negative("vf_half_width", self.vf_half_width);
        if self.vf_points == 0 || self.vf_points.is_multiple_of(2) || self.vf_points > 41 {
            c.err(
                "vf_points",
                self.vf_points.to_string(),
                "must be odd and in 1..=41",
            );
        }
        c.non_negative("vf_memory_s", self.vf_memory_s);
        c.positive("model_error", self.model_error);
        c.positive("fork_every_s", self.fork_every_s);
        c.non_negative("fork_spacing", self.fork_spacing);
        c.positive("fork_max_age_s", self.fork_max_age_s);
        c.positive("refute", self.refute);
        c.positive("snapshot_every_s", self.snapshot_every_s);
        c.within("nudge", self.nudge, 0.0, 1.0);
        c.positive("huber_k", self.huber_k);
        c.non_negative("timing_s", self.timing_s);
        c.positive("vf_window_s", self.vf_window_s);
        if !(1..=7).contains(&self.variants) {
            c.err("variants", self.variants.to_string(), "must be in 1..=7");
        }
        c.non_negative("variant_dv", self.variant_dv);
        c.positive("select_memory_s", self.select_memory_s);
        c.non_negative("select_margin", self.select_margin);
        c.positive("adopt_every_s", self.adopt_every_s);
        c.non_negative("flip_lambda", self.flip_lambda);
        c.extend(self.health.validate(&c.path("health")));
        c.into_errors()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_errors_name_the_field() {
        assert!(
            NonlinearSettings::default()
                .validate("detector.nonlinear")
                .is_empty()
        );
        let bad = NonlinearSettings {
            dx: f64::NAN,
            order: 3,
            vf_points: 4,
            ..NonlinearSettings::default()
        };
        let e = bad.validate("detector.nonlinear");
        let paths: Vec<&str> = e.iter().map(|e| e.path.as_str()).collect();
        assert_eq!(
            paths,
            [
                "detector.nonlinear.dx",
                "detector.nonlinear.order",
                "detector.nonlinear.vf_points"
            ]
        );
    }

    #[test]
    fn unknown_keys_are_refused() {
        let e: Result<NonlinearSettings, _> = serde_json::from_str(r#"{"dx": 5.0, "dxx": 1}"#);
        assert!(e.is_err());
        let s: NonlinearSettings = serde_json::from_str(r#"{"dx": 5.0}"#).unwrap();
        assert!((s.dx - 5.0).abs() < 1e-15 && s.vf_points == 5);
    }
}

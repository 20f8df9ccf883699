//! `[detector]`: which residual generator watches the road, and its settings.
//!
//! - `kind = "backstepping"` (default): the paper's bank of observers on the linearized `(W, V)`
//!   system ([`crate::DetectorBank`]), reading the outlet flow; `gains`, `lambda`, `dx` and
//!   `order` are its settings.
//! - `kind = "nonlinear"`: a bank of estimators on the nonlinear ARZ model, one per hypothesis
//!   about the law the meter applies, reading every sensor, with a GLR-CUSUM statistic
//!   ([`crate::NonlinearBank`]); its settings are the `[detector.nonlinear]` table.
//!
//! The observers' grid and order default to the plant's (`numerics.dx`, but at least
//! [`DEFAULT_MIN_OBSERVER_DX`], and `numerics.order`): these settings keep `Option`s that the run
//! builder resolves into a [`crate::ObserverSettings`].

use rampguard_model::field::{Checks, FieldError};
use serde::{Deserialize, Serialize};

use crate::{GainKind, NonlinearSettings};

/// The observers' default cell size floor \[m\]. The observers integrate the linear (W, V) system,
/// whose solutions are smooth between the inlet events: on the linear plant their matched error
/// after 1.1 T is below 1e-4 of its initial size at 10 m, and a 40-seed case-II campaign gives
/// the same AUC within 0.001 at 2.5 and 10 m (docs/VALIDATION.md), for a quarter of the cost.
pub const DEFAULT_MIN_OBSERVER_DX: f64 = 10.0;

/// Which residual generator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DetectorKind {
    /// The paper's bank of backstepping observers (default).
    #[default]
    Backstepping,
    /// Estimators on the nonlinear model per hypothesis, GLR-CUSUM ([`crate::NonlinearBank`]).
    Nonlinear,
}

impl DetectorKind {
    /// The name used in files.
    pub fn name(self) -> &'static str {
        match self {
            DetectorKind::Backstepping => "backstepping",
            DetectorKind::Nonlinear => "nonlinear",
        }
    }

    /// Every kind, in declaration order. The match below stops compiling when a kind is added
    /// until it is listed here, so the tests that run "every kind" (the monitor's replay
    /// equality, the CLI's) cannot miss one.
    pub fn all() -> [DetectorKind; 2] {
        const ALL: [DetectorKind; 2] = [DetectorKind::Backstepping, DetectorKind::Nonlinear];
        for k in ALL {
            match k {
                DetectorKind::Backstepping | DetectorKind::Nonlinear => {}
            }
        }
        ALL
    }
}

/// `[detector]`: the residual generator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DetectorSettings {
    /// Residual generator (default `backstepping`).
    pub kind: DetectorKind,
    /// Gain source (default `derived`).
    pub gains: GainKind,
    /// Observer cell size \[m\]; absent = `numerics.dx`, but at least
    /// [`DEFAULT_MIN_OBSERVER_DX`] (10 m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dx: Option<f64>,
    /// Target boundary coefficient `lambda = l - c k3`, `|lambda| < 1` (default 0: finite-time
    /// convergence of the matched error).
    pub lambda: f64,
    /// The observers' scheme order, 1 (upwind, Euler) or 2 (MUSCL-minmod, SSP-RK2); absent =
    /// `numerics.order`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub order: Option<u32>,
    /// `[detector.nonlinear]`: the nonlinear bank's settings (used when `kind = "nonlinear"`;
    /// left out of printed scenarios while at their defaults).
    #[serde(skip_serializing_if = "is_default")]
    pub nonlinear: NonlinearSettings,
}

impl Default for DetectorSettings {
    fn default() -> Self {
        Self {
            kind: DetectorKind::Backstepping,
            gains: GainKind::Derived,
            dx: None,
            lambda: 0.0,
            order: None,
            nonlinear: NonlinearSettings::default(),
        }
    }
}

fn is_default(s: &NonlinearSettings) -> bool {
    *s == NonlinearSettings::default()
}

impl DetectorSettings {
    /// The observers' cell size: `dx`, else `max(plant_dx, 10 m)`.
    pub fn resolved_dx(&self, plant_dx: f64) -> f64 {
        self.dx.unwrap_or(plant_dx.max(DEFAULT_MIN_OBSERVER_DX))
    }

    /// The observers' order: `order`, else the plant's.
    pub fn resolved_order(&self, plant_order: u32) -> u32 {
        self.order.unwrap_or(plant_order)
    }

    /// Checks the fields, naming them `{prefix}.dx`, ...: `dx` finite and > 0 (the grid is the
    /// scenario's check), `order` 1 or 2, `|lambda| < 1`.
    pub fn validate(&self, prefix: &str) -> Vec<FieldError> {
        let mut c = Checks::new(prefix);
        if let Some(dx) = self.dx {
            c.positive("dx", dx);
        }
        if let Some(o) = self.order
            && o != 1
            && o != 2
        {
            c.err("order", o.to_string(), "must be 1 or 2");
        }
        let l = self.lambda;
        c.require(
            "lambda",
            l,
            l.is_finite() && l.abs() < 1.0,
            "must be finite with |lambda| < 1",
        );
        c.extend(
            self.nonlinear
                .validate(&rampguard_model::field::join(prefix, "nonlinear")),
        );
        c.into_errors()
    }
}

//! # rampguard-operator
//!
//! The operator's side of the road, built from what the operator knows and nothing else.
//!
//! ```text
//!   the road's truth (rampguard-sim, rampguard-attack)     the operator's side (this crate)
//!   ─────────────────────────────────────────────────     ─────────────────────────────────
//!   [plant]: tau, gamma, rho_m, v_f, inlet, diagram        Knowledge: [segment], [[modes]],
//!   draws: v_f offsets, phases, noise streams (seed)          [control], [supervisor],
//!   the attack on the channel                                 [[sensors]] with stated noise,
//!   the sensors' true noise                                   the inlet the model assumes,
//!                                                              [detector], [decision], dt
//!              │ readings, q_s, the true mode α                      │
//!              └──────────► Simulation (the loop) ◄─────────────────┘
//!                           the one place both sides meet
//! ```
//!
//! - [`Knowledge`] ([`knowledge`]): what the operator knows, projected once from a scenario by
//!   the simulation crate (`rampguard-sim`, its `knowledge` module). It holds no attack, no seed, no drawn uncertainty and no
//!   `[plant]`.
//! - [`Operator`] ([`build`]): the one place that builds the operator's side from a
//!   `Knowledge`: the model's mode constants, the sensor layout, the meter, the supervisor, the
//!   residual generator of `detector.kind` and the decision rule. The simulation, calibration,
//!   campaigns, the online monitor and the Python bindings all build their operator side here.
//! - [`calibrate`]: a threshold from nominal residual series under the knowledge's decision rule.
//! - [`feed`]: `inputs.jsonl`, what the operator's side is fed at every loop step (the online
//!   monitor's input; `rampguard_schema::inputs` re-exports it with the output contract).
//!
//! This crate depends on the model, the control laws and the detectors only: it cannot name a
//! scenario, a plant setting, an attack or a random draw (`tests/isolation.rs` checks the
//! manifests and the sources of every operator-side crate).

pub mod build;
pub mod calibrate;
pub mod feed;
pub mod knowledge;

pub use build::Operator;
pub use knowledge::{Knowledge, StatedSensor};

use rampguard_model::FieldError;

/// Why the operator's side could not be built: every violated rule, each naming the scenario
/// path of its field (`modes[2].rho_star`, `detector.dx`, ...).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OperatorError {
    /// Settings that break their rules.
    #[error("{}", .0.iter().map(ToString::to_string).collect::<Vec<_>>().join("; "))]
    Invalid(Vec<FieldError>),
}

impl OperatorError {
    /// One problem at `path`.
    pub(crate) fn field(
        path: impl Into<String>,
        value: impl Into<String>,
        rule: impl Into<String>,
    ) -> Self {
        Self::Invalid(vec![FieldError::new(path, value, rule)])
    }

    /// Every problem.
    pub fn problems(&self) -> &[FieldError] {
        match self {
            Self::Invalid(e) => e,
        }
    }
}

impl From<OperatorError> for Vec<FieldError> {
    fn from(e: OperatorError) -> Self {
        match e {
            OperatorError::Invalid(v) => v,
        }
    }
}

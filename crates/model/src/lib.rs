//! # rampguard-model
//!
//! The physics of the paper "Detecting Switching Attacks On Traffic Flow Regulation For Changing
//! Driving Patterns": a multimodal Aw-Rascle-Zhang (ARZ) freeway segment.
//!
//! - [`mode`]: segment, traffic modes, fundamental diagrams, derived linearization constants.
//! - [`plant`]: the nonlinear ARZ plant, conservative finite volume on `(rho, rho w)`.
//! - [`grid`]: the uniform grid shared by the plant, the sensors and the observers.
//! - [`riemann`]: the exact Riemann solver of the homogeneous ARZ system (reference solutions).
//! - [`linear`]: the `(W, V)` change of variables and the linear hyperbolic plant.
//! - [`stability`]: closed-loop characteristic equation, rightmost roots, critical ramp gains.
//! - [`dispatch`]: run-time choice of the kernels' instruction set (baseline or AVX2).
//! - [`limiters`]: slope limiters shared by the schemes.
//! - [`samples`]: the canonical problems (the paper's modes).
//! - [`sensor`]: sensors along the road ([`SensorLayout`], [`ArzPlant::measure`]).
//! - [`field`]: validation problems ([`FieldError`]) shared by every crate's settings.

pub mod dispatch;
pub mod field;
pub mod grid;
pub mod limiters;
pub mod linear;
pub mod mode;
pub mod plant;
pub mod riemann;
pub mod samples;
pub mod sensor;
pub mod sign;
pub mod stability;
pub mod time;

pub use field::{Checks, FieldError};
pub use grid::Grid;
pub use linear::{LinearError, LinearOrder, LinearPlant, Linearization};
pub use mode::mode_index;
pub use mode::{DiagramShape, FundamentalDiagram, ModeConstants, Segment, TrafficMode};
pub use plant::{
    ArzPlant, Forcing, InletKind, MassBalance, Order, RELAXATION_DT_FRACTION, SecondOrderScheme,
    StepError, StepReport, StepSettings, relaxation_dt_limit,
};
pub use sensor::{FaultKind, Quantity, SensorFault, SensorLayout, SensorSettings};
pub use sign::FeedbackSign;
pub use stability::{GainSearch, ModeStability, Root, RootSearch, RootSummary, StabilityError};
pub use time::{time_eps, time_reached};

/// Invalid model parameters: the violated rule, with the field's path and value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// A parameter outside its admissible range.
    #[error("{0}")]
    Invalid(FieldError),
}

//! # rampguard-control
//!
//! The operator's control side of the paper's framework (Sec. II): the ramp-meter laws and the
//! supervisor that issues the switching command `sigma`. The channel that carries it to the
//! meter, where the adversary acts, is `rampguard-attack`'s (this crate cannot name an attack).
//!
//! ```text
//! alpha(t) ──► Supervisor ──sigma──► (channel) ──sigma~──► RampMeter ──► q_demand
//!            (identification delay,                      (U = law[sigma~](y))
//!             average dwell time)
//! ```
//!
//! - [`law`]: [`ProportionalLaw`] `U = -k (y - q*)` (working sign, see erratum 3) or the
//!   printed `+k (y - q*)`.
//! - [`meter`]: [`RampMeter`], one law per mode; computes the nominal and the applied control.
//! - [`supervisor`]: [`Supervisor`], identification delay plus an average dwell-time token bucket.
//!
//! ```
//! use rampguard_control::{ProportionalLaw, RampMeter, Supervisor, SupervisorSettings};
//!
//! let meter = RampMeter::new(vec![
//!     ProportionalLaw::new(0.5, 0.60),
//!     ProportionalLaw::new(0.5, 0.70),
//! ])?;
//! let mut sup = Supervisor::new(SupervisorSettings::default(), 2)?;
//! let dt = 0.1;
//! for i in 0..3000 {
//!     let t = i as f64 * dt;
//!     let alpha = if t >= 210.0 - 0.5 * dt { 1 } else { 2 };
//!     let sigma = sup.step(t, alpha);
//!     // no attack: the meter applies the command it was sent
//!     let out = meter.command(sigma, sigma, 0.65, 0.6);
//!     assert!((out.q_demand - (0.6 + out.u_applied)).abs() < 1e-12);
//! }
//! assert_eq!(sup.sigma(), 1);
//! # Ok::<(), rampguard_control::ControlError>(())
//! ```
//!
//! Runtime types only: no I/O, no randomness. Time is driven by the caller with a fixed step;
//! times are compared with the tolerance [`time_eps`].

pub mod law;
pub mod meter;
pub mod supervisor;

pub use law::ProportionalLaw;
pub use meter::{ControlSettings, MeterKind, MeterOutput, RampMeter, ramp_release};
pub use rampguard_model::FeedbackSign;
pub use supervisor::{Supervisor, SupervisorSettings, SwitchEvent};

/// A 1-based mode id (the paper's `alpha`, `sigma` in `M = {1, ..., m}`).
pub type ModeId = u32;

rampguard_model::field_errors! {
    /// Invalid control settings: every violated rule, each naming its field's path.
    ControlError
}

pub use rampguard_model::{time_eps, time_reached};

//! # rampguard-control
//!
//! The cyber side of the paper's framework (Sec. II): the ramp-meter laws, the supervisor that
//! issues the switching command `sigma`, and the network channel that carries it to the meter,
//! where the adversary acts (`sigma -> sigma~`).
//!
//! ```text
//! alpha(t) ──► Supervisor ──sigma──► Channel (attacks) ──sigma~──► RampMeter ──► q_demand
//!            (identification delay,                              (U = law[sigma~](y))
//!             average dwell time)
//! ```
//!
//! - [`law`]: [`ProportionalLaw`] `U = -k (y - q*)` (working sign, see erratum 3) or the
//!   printed `+k (y - q*)`.
//! - [`meter`]: [`RampMeter`], one law per mode; computes the nominal and the applied control.
//! - [`supervisor`]: [`Supervisor`], identification delay plus an average dwell-time token bucket.
//! - [`channel`]: [`Channel`] and the attacks (DoS, false mode injection, replay).
//!
//! One step of the loop (Case I: rain at 210 s, DoS from 250 s, the 2 -> 1 switch never
//! arrives):
//!
//! ```
//! use rampguard_control::{AttackSettings, Channel, ProportionalLaw, RampMeter, Supervisor,
//!     SupervisorSettings};
//!
//! let meter = RampMeter::new(vec![
//!     ProportionalLaw::new(0.5, 0.60),
//!     ProportionalLaw::new(0.5, 0.70),
//! ])?;
//! let mut sup = Supervisor::new(SupervisorSettings::default(), 2)?;
//! let mut channel = Channel::new(AttackSettings::dos(250.0, None), meter.n_modes())?;
//! let dt = 0.1;
//! for i in 0..3000 {
//!     let t = i as f64 * dt;
//!     let alpha = if t >= 210.0 - 0.5 * dt { 1 } else { 2 };
//!     let sigma = sup.step(t, alpha);
//!     let sigma_tilde = channel.transmit(t, sigma);
//!     let out = meter.command(sigma, sigma_tilde, 0.65, 0.6);
//!     assert!((out.q_demand - (0.6 + out.u_applied)).abs() < 1e-12);
//! }
//! assert_eq!(sup.sigma(), 1);
//! assert!((channel.effective_time().unwrap() - 250.0).abs() < 0.05);
//! # Ok::<(), rampguard_control::ControlError>(())
//! ```
//!
//! Runtime types only: no I/O, no randomness. Time is driven by the caller with a fixed step;
//! times are compared with the tolerance [`time_eps`].

pub mod channel;
pub mod law;
pub mod meter;
pub mod supervisor;

pub use channel::{AttackKind, AttackSettings, Channel};
pub use law::{FeedbackSign, ProportionalLaw};
pub use meter::{MeterOutput, RampMeter};
pub use supervisor::{Supervisor, SupervisorSettings, SwitchEvent};

/// A 1-based mode id (the paper's `alpha`, `sigma` in `M = {1, ..., m}`).
pub type ModeId = u32;

/// Invalid control settings. Each variant names the field and the rule it breaks.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// A parameter outside its admissible range.
    #[error("{field} = {value} {rule}")]
    Field {
        /// Path of the field, e.g. `attack.target_mode`.
        field: String,
        /// The offending value.
        value: f64,
        /// The rule, e.g. `must be an admissible mode id in 1..=3`.
        rule: String,
    },
    /// A field that the chosen configuration requires but that is absent.
    #[error("{field} is missing: {rule}")]
    Missing {
        /// Path of the field, e.g. `attack.target_mode`.
        field: String,
        /// Why it is required, e.g. `required when attack.kind = "fdi"`.
        rule: String,
    },
}

impl ControlError {
    pub(crate) fn field(field: &str, value: f64, rule: impl Into<String>) -> Self {
        Self::Field {
            field: field.to_owned(),
            value,
            rule: rule.into(),
        }
    }

    pub(crate) fn missing(field: &str, rule: impl Into<String>) -> Self {
        Self::Missing {
            field: field.to_owned(),
            rule: rule.into(),
        }
    }

    /// The path of the offending field.
    pub fn field_name(&self) -> &str {
        match self {
            Self::Field { field, .. } | Self::Missing { field, .. } => field,
        }
    }
}

/// Tolerance used when comparing two times near `t` \[s\]: `1e-9 max(1, |t|)`.
///
/// Times built as `k as f64 * dt` or by repeated `t += dt` differ from the "exact" event times
/// (e.g. `210.0 + 40.0`) by round-off only; this tolerance absorbs that and is far below any
/// sensible step (`dt >= 1e-6 s`).
pub fn time_eps(t: f64) -> f64 {
    1e-9 * t.abs().max(1.0)
}

/// `a >= b` up to [`time_eps`].
pub(crate) fn time_reached(t: f64, event: f64) -> bool {
    t >= event - time_eps(event)
}

pub(crate) fn finite_nonneg(field: &str, value: f64) -> Result<(), ControlError> {
    if !value.is_finite() || value < 0.0 {
        return Err(ControlError::field(field, value, "must be finite and >= 0"));
    }
    Ok(())
}

//! # rampguard-attack
//!
//! The adversary: the network link that carries the supervisor's switching command `sigma` to
//! the ramp meter, where an attacker acts (`sigma -> sigma~`, paper Sec. II.B).
//!
//! ```text
//! Supervisor ──sigma──► Channel (DoS, FDI, replay) ──sigma~──► RampMeter
//! ```
//!
//! - [`channel`]: [`AttackSettings`] (`[attack]`), [`Channel`] on the mode command.
//! - [`agent`]: [`AgentChannel`], the same attacks on an external controller's continuous
//!   command.
//!
//! This crate is the road's truth, like the plant and the random draws: the operator's side
//! (`rampguard-operator`, `rampguard-detect`, `rampguard-monitor`) never depends on it, so
//! nothing there can read what the adversary does (`crates/operator/tests/isolation.rs`).
//!
//! One step of the loop (Case I: rain at 210 s, DoS from 250 s, the 2 -> 1 switch never
//! arrives):
//!
//! ```
//! use rampguard_attack::{AttackSettings, Channel};
//! use rampguard_control::{ProportionalLaw, RampMeter, Supervisor, SupervisorSettings};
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
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Runtime types only: no I/O, no randomness. Times are compared with the tolerance
//! [`rampguard_model::time_eps`].

pub mod agent;
pub mod channel;

pub use agent::AgentChannel;
pub use channel::{AttackKind, AttackSettings, Channel};

rampguard_model::field_errors! {
    /// Invalid attack settings or commands: every violated rule, each naming its field's path.
    AttackError
}

//! # rampguard-monitor
//!
//! The run's detector on a live feed. A [`Monitor`] is built from what the operator knows
//! ([`rampguard_operator::Knowledge`]) exactly as a run builds its detector
//! ([`rampguard_operator::Operator`], so every detector kind, and the knowledge's
//! [`rampguard_detect::Decision`] rule), then fed one record per loop step: the supervisor's
//! intended mode and command, the mainline demand and every sensor's measured value (the
//! records of `inputs.jsonl`, [`rampguard_operator::feed`]). Fed the records a run saved, it
//! raises its alarms at exactly the run's times. It cannot name the road's truth: its crate
//! depends on the operator's side and the output contract only.
//!
//! - [`record`]: reading a line (header or record), the rules of a record, [`Refusal`]s that
//!   name the field at fault;
//! - [`engine`]: [`Monitor`], and what it does with each kind of bad input (hold, reset,
//!   refuse);
//! - [`lines`]: the JSON lines it writes (decisions, errors, the end counts);
//! - [`stream`]: the monitor on a byte stream (`rampguard monitor`), flushing every line.

pub mod engine;
pub mod lines;
pub mod record;
pub mod stream;

pub use engine::{DEFAULT_MAX_GAP_S, Monitor, MonitorError, MonitorSettings};
pub use lines::{DecisionLine, EndLine, ErrorLine, Event, Residuals};
pub use record::{Line, Parser, Ranges, Record, Refusal, RefusalKind, Scalar};

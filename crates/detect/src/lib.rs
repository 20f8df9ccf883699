//! # rampguard-detect
//!
//! The paper's detection scheme (Sec. III): a bank of observers, one per admissible traffic mode,
//! on the linearized `(W, V)` system with backstepping output-injection gains; the residual
//! `r(t) = min_j |zeta_j(t)|`; decision rules; thresholds from a false-alarm rate.
//!
//! This crate depends on `rampguard-model` only: it sees what a detector at the supervisor sees
//! (the measurement, the mainline flow, the command it expects the meter to apply) and can neither
//! see nor import the attacks.

pub mod bank;
pub mod calibrate;
pub mod decision;
pub mod gains;
pub mod generator;
pub mod health;
pub mod hypothesis;
pub mod nonlinear;
pub mod observer;
pub mod poisson;
pub mod settings;

pub use bank::{BankSample, DetectorBank};
pub use calibrate::{
    Calibration, FalseAlarmRates, Rate, RateBasis, ResidualSeries, calibrate, false_alarm_rates,
};
pub use decision::{Decision, DecisionOutput, DecisionSettings, RuleKind};
pub use gains::{BacksteppingGains, GainKind, Kernels, kernel_residuals};
pub use generator::{MonitorSample, ResidualGenerator, Residuals};
pub use health::{Diagnosis, FaultEvidence, HealthSettings, Isolation};
pub use hypothesis::{Hypothesis, ParseHypothesisError};
pub use nonlinear::{NonlinearBank, NonlinearSettings};
pub use observer::{ModeObserver, ObserverInput, ObserverSettings};
pub use poisson::PoissonRate;
pub use settings::{DetectorKind, DetectorSettings};

/// Failures of the detection layer (outcomes such as alarms or misses are data, not errors).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DetectError {
    /// Settings that break their rules (every problem, with its path).
    #[error("{}", .0.iter().map(ToString::to_string).collect::<Vec<_>>().join("; "))]
    Invalid(Vec<rampguard_model::FieldError>),
    /// An invalid setting.
    #[error("{field} = {value}: {rule}")]
    Setting {
        /// Field name.
        field: &'static str,
        /// Value.
        value: f64,
        /// Rule.
        rule: &'static str,
    },
    /// The plant's step is too long for an observer grid.
    #[error(
        "observer of mode {mode}: Courant number {cfl} > 1 (dt = {dt} s > dt_max = {dt_max} s); use a coarser detector.dx"
    )]
    CflViolated {
        /// Mode of the observer.
        mode: u32,
        /// Its Courant number.
        cfl: f64,
        /// The step \[s\].
        dt: f64,
        /// The largest step allowed \[s\].
        dt_max: f64,
    },
    /// An observer produced a non-finite value.
    #[error("observer of mode {mode} produced a non-finite value ({value})")]
    NonFinite {
        /// Mode.
        mode: u32,
        /// Value.
        value: f64,
    },
    /// A monitor input that is not finite (refused: no NaN reaches the decision).
    #[error("non-finite monitor input {field} at t = {t} s: {value}")]
    NonFiniteInput {
        /// Which input.
        field: &'static str,
        /// Time of the sample \[s\] (NaN if the time itself is the bad input).
        t: f64,
        /// The value.
        value: f64,
    },
    /// A monitor input the generator was not built for.
    #[error("monitor input {field} = {value} at t = {t} s {rule}")]
    BadInput {
        /// Which input.
        field: &'static str,
        /// Time of the sample \[s\].
        t: f64,
        /// The value.
        value: f64,
        /// The rule it breaks.
        rule: &'static str,
    },
    /// Invalid nonlinear-bank settings: every violated rule, with its path, value and rule.
    #[error("invalid settings: {}", .errors.iter().map(ToString::to_string).collect::<Vec<_>>().join("; "))]
    InvalidSettings {
        /// The violated rules.
        errors: Vec<rampguard_model::FieldError>,
    },
    /// Every estimator copy broke down numerically at once.
    #[error("estimator breakdown at t = {t} s: {source}")]
    Estimator {
        /// Time \[s\].
        t: f64,
        /// The model's error.
        source: rampguard_model::StepError,
    },
}

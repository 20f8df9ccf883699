//! # rampguard-sim
//!
//! Scenarios and (later) the simulation loop.
//!
//! - [`scenario`]: the TOML schema ([`Scenario`]), parsing, printing, loading and validation
//!   ([`FieldError`], [`Warning`]).
//! - [`overrides`]: `--set path=value` on the TOML tree.
//! - [`presets`]: the embedded preset scenarios (`scenarios/*.toml`).

pub mod overrides;
pub mod presets;
pub mod scenario;

pub use overrides::apply_override;
pub use presets::DEFAULT_PRESET;
pub use scenario::{
    AttackConfig, AttackKind, ControlConfig, ControlSign, DecisionConfig, DecisionRule,
    DetectorConfig, DetectorGains, FieldError, ForcingUncertainty, GainCheck, InitialConfig,
    MainlineUncertainty, ModeChange, ModeConfig, NoiseConfig, NoiseKind, NumericsConfig,
    OutputConfig, PlantKind, Scenario, ScenarioError, ScheduleConfig, SegmentConfig,
    SupervisorConfig, UncertaintyConfig, VfUncertainty, Warning,
};

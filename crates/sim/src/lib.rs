//! # rampguard-sim
//!
//! Scenarios and the simulation loop.
//!
//! - [`simulation`]: the closed-loop time loop ([`run`]), [`validate`] with the stability check.
//! - [`uncertainty`]: the random draws (one `ChaCha8Rng` stream per source) and the forcing.
//! - [`output`]: `summary.json`, `timeseries.csv`, `fields.csv`, `scenario.toml`.
//!
//! - [`scenario`]: the TOML schema ([`Scenario`]), parsing, printing, loading and validation
//!   ([`FieldError`], [`Warning`]).
//! - [`overrides`]: `--set path=value` on the TOML tree.
//! - [`presets`]: the embedded preset scenarios (`scenarios/*.toml`).
//! - [`campaign`]: Monte Carlo campaigns; [`table`]: their typed output tables (CSV, and Parquet
//!   with the `parquet` feature).

pub mod calibrate;
pub mod campaign;
pub mod output;
pub mod overrides;
pub mod presets;
pub mod scenario;
pub mod simulation;
pub mod table;
pub mod uncertainty;

pub use output::write_outputs;
pub use overrides::apply_override;
pub use presets::DEFAULT_PRESET;
pub use scenario::{
    AttackConfig, AttackKind, ControlConfig, ControlSign, DecisionConfig, DecisionRule,
    DetectorConfig, DetectorGains, FieldError, ForcingUncertainty, GainCheck, InitialConfig,
    MainlineUncertainty, ModeChange, ModeConfig, NoiseConfig, NoiseKind, NumericsConfig,
    OutputConfig, PlantKind, Scenario, ScenarioError, ScheduleConfig, SegmentConfig,
    SupervisorConfig, UncertaintyConfig, VfUncertainty, Warning,
};
pub use simulation::{
    Prepared, RecordOptions, RunResult, SimError, Simulation, prepare, run, run_with, validate,
};

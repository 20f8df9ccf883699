//! # rampguard-sim
//!
//! Scenarios and the simulation loop.
//!
//! - [`scenario`]: the TOML document ([`Scenario`]) made of the components' settings, parsing,
//!   printing, loading and validation ([`FieldError`], [`Warning`]).
//! - [`clock`]: the one place that derives the time step, the loop period and the step budget.
//! - [`build`]: the one place that builds a run (plant, meter, supervisor, channel, sensors,
//!   detector) and the design inputs from a scenario.
//! - [`simulation`]: [`Simulation`], the type that owns the closed loop, with its
//!   [`Recorder`]; [`prepare()`] (validation with the stability check); [`run()`] (in [`mod@run`]).
//! - [`uncertainty`]: the uncertainty settings, the random draws (one `ChaCha8Rng` stream per
//!   source) and the processes they drive; [`sensors`]: the sensors and their noise;
//!   [`schedule`]: the true mode over time.
//! - [`output`]: `summary.json`, `timeseries.csv`, `fields.csv`, `scenario.toml`, and the run
//!   directory ([`RunDir`]); [`fsio`]: output directories shared by processes (a lock per
//!   directory, atomic writes, staging).
//! - [`overrides`] (in [`scenario`]): `--set path=value` on the TOML tree; [`presets`]: the
//!   embedded presets.
//! - [`validate`]: every rule of a scenario, one module per section.
//! - [`road`]: the road as it really is ([`scenario::PlantSettings`] applied); [`mod@knowledge`]:
//!   what the operator knows of it; [`mod@run`]: one run above the loop.
//! - [`calibrate`]: thresholds from nominal twins; [`campaign`]: Monte Carlo campaigns;
//!   [`table`]: their typed output tables (CSV, and Parquet with the `parquet` feature).

pub mod build;
pub mod calibrate;
pub mod campaign;
pub mod causal;
pub mod clock;
pub mod demand;
pub mod external_plant;
pub mod fit;
pub mod fsio;
pub mod knowledge;
pub mod output;
pub mod presets;
pub mod road;
pub mod run;
pub mod scenario;
pub mod schedule;
pub mod sensors;
pub mod simulation;
pub mod table;
pub mod uncertainty;
pub mod validate;

pub use clock::Clock;
pub use fsio::{DirLock, LockError};
pub use knowledge::{Knowledge, Operator, knowledge};
pub use output::{RunDir, RunDirError, RunStream, write_outputs};
pub use presets::DEFAULT_PRESET;
pub use rampguard_attack::{AttackKind, AttackSettings};
pub use rampguard_control::{ControlSettings, MeterKind, SupervisorSettings};
pub use rampguard_detect::{DecisionSettings, DetectorKind, DetectorSettings, RuleKind};
pub use rampguard_model::{FeedbackSign, Quantity, SensorSettings, TrafficMode};
pub use rampguard_schema as schema;
pub use run::{
    StreamedRun, StreamedRunError, run, run_recording, run_streamed, run_with, run_with_inputs,
};
pub use scenario::overrides;
pub use scenario::overrides::apply_override;
pub use scenario::{
    FieldError, InitialSettings, ModeChange, NumericsSettings, OutputSettings, PlantKind, Scenario,
    ScenarioError, ScheduleSettings, Segment, Warning,
};
pub use simulation::{
    Prepared, Recorder, ResidualRecorder, RunRecorder, RunResult, SimError, Simulation,
    critical_gains, prepare, prepare_with,
};
pub use uncertainty::{
    ForcingUncertainty, MainlineUncertainty, NoiseKind, NoiseSettings, UncertaintySettings,
    VfUncertainty,
};

//! # rampguard-schema
//!
//! The output contract: every file the simulation writes and the report reads, as typed serde
//! data (`Serialize` and `Deserialize`), so that nothing reads an output by JSON pointer and
//! nothing is derived twice.
//!
//! - [`summary`]: `summary.json` of a run ([`Summary`]).
//! - [`campaign`]: `spec.json`, `cases.jsonl` and `campaign.json` of a campaign.
//! - [`calibration`]: `calibration.json` ([`CalibrationReport`]).
//! - [`inputs`]: `inputs.jsonl`, the detector's inputs at every loop step ([`InputsHeader`],
//!   [`InputRecord`]).
//!
//! It depends on the domain crates (model, control, detect) for the names their types give the
//! outputs, never on the simulation.

pub mod calibration;
pub mod campaign;
/// `inputs.jsonl`, the monitor's feed: the operator's side owns its format.
pub use rampguard_operator::feed as inputs;
pub mod summary;

pub use calibration::CalibrationReport;
pub use campaign::{
    AlarmEpisode, CampaignCalibration, CampaignReport, CaseRecord, Distribution, GroupStats,
    HourlyFalseAlarms, MAX_EPISODES, OnsetRegimeRow, OperatingPoint, RegimeRate, RocPoint,
    SINCE_SWITCH_BINS, SpecFile, Timings, TwinRegime,
};
pub use inputs::{InputRecord, InputsHeader};
pub use rampguard_detect::Diagnosis;
pub use summary::{
    AttackSummary, Conservation, DetectionSummary, Draws, Impact, MeterSummary, ModeSummary,
    NumericsSummary, RampSummary, RoadSummary, SensorSummary, Summary, SwitchSummary,
    UncertaintySummary,
};

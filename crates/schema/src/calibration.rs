//! `calibration.json`: a threshold calibrated on nominal twins, with the rates it achieves, the
//! seeds it used, and what it was calibrated for (detector kind and sensor layout), so that
//! applying it elsewhere can be refused.

use rampguard_detect::{DecisionSettings, DetectorKind, Rate, RateBasis};
use rampguard_model::SensorSettings;
use serde::{Deserialize, Serialize};

/// `calibration.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationReport {
    /// Scenario name.
    pub scenario: String,
    /// The calibrated threshold (`J`; `h` for CUSUM).
    pub threshold: f64,
    /// Rule name.
    pub rule: String,
    /// The rule's parameters, with the calibrated threshold in place.
    pub decision: DecisionSettings,
    /// Warm-up \[s\].
    pub warmup_s: f64,
    /// What `far_target` means: "sample" or "run".
    pub basis: RateBasis,
    /// Target rate.
    pub far_target: f64,
    /// Fraction of output samples after warm-up at which the rule decides "attack".
    pub per_sample_far: Rate,
    /// Fraction of nominal runs with at least one alarm after warm-up.
    pub per_run_far: Rate,
    /// Number of nominal runs.
    pub runs: usize,
    /// Their seeds (`ChaCha8Rng`, one stream per source).
    pub seeds: Vec<u64>,
    /// The detector the threshold is for.
    #[serde(default)]
    pub detector: DetectorKind,
    /// The sensor layout the threshold is for (the sensors in effect: the outlet flow sensor
    /// when the scenario lists none).
    #[serde(default)]
    pub sensors: Vec<SensorSettings>,
    /// Plain-language reading of the rates.
    pub notes: Vec<String>,
}

//! `[[sensors]]` as the scenario writes it: the model's [`SensorSettings`] (where, what, the
//! stated noise, the road's fault) and the aggregation period of the loop detector's readings.
//!
//! `period_s = P` (default: every loop step): the road's sensor suite ([`crate::sensors`])
//! delivers, at the end of each period, the interval average of the noise-free values over the
//! loop steps of `(t - P, t]` with one noise draw (and the sensor's fault) applied to it; the
//! first reading is the instantaneous one at `t = 0`. Between deliveries the channel holds its
//! last reading and is not fresh (`null` in `inputs.jsonl`).

use rampguard_model::{FieldError, Quantity, SensorFault, SensorSettings, field::Checks};
use serde::{Deserialize, Serialize};

/// One `[[sensors]]` entry (the fields of [`SensorSettings`], then `period_s`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSensor {
    /// Position `x` \[m\], `0 < x <= segment.length`.
    pub position_m: f64,
    /// What it reads: a non-empty list of distinct quantities.
    pub measures: Vec<Quantity>,
    /// The stated relative noise level (see [`SensorSettings::noise_level`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_level: Option<f64>,
    /// What goes wrong with it on the road ([`SensorFault`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fault: Option<SensorFault>,
    /// The aggregation period of its readings \[s\] (`0 < period_s <= 3600`); absent: every loop
    /// step.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub period_s: Option<f64>,
}

impl ScenarioSensor {
    /// The model's settings of this sensor.
    pub fn settings(&self) -> SensorSettings {
        SensorSettings {
            position_m: self.position_m,
            measures: self.measures.clone(),
            noise_level: self.noise_level,
            fault: self.fault,
        }
    }

    /// A sensor read every loop step.
    pub fn from_settings(s: SensorSettings) -> Self {
        Self {
            position_m: s.position_m,
            measures: s.measures,
            noise_level: s.noise_level,
            fault: s.fault,
            period_s: None,
        }
    }

    /// The model's rules ([`SensorSettings::validate`]), then `period_s`.
    pub fn validate(&self, prefix: &str, length: f64) -> Vec<FieldError> {
        let mut errors = self.settings().validate(prefix, length);
        if let Some(p) = self.period_s {
            let mut c = Checks::new(prefix);
            c.require(
                "period_s",
                p,
                p.is_finite() && p > 0.0 && p <= 3600.0,
                "must be finite, > 0 and <= 3600 (an aggregation period in seconds)",
            );
            errors.extend(c.into_errors());
        }
        errors
    }
}

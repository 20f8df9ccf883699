//! The lines the monitor writes: one [`DecisionLine`] per decision change (or per sample with
//! `--every`), an [`ErrorLine`] per refused line, and one [`EndLine`] of counts at the end.

use rampguard_detect::Hypothesis;
use std::collections::BTreeMap;

use serde::Serialize;

use crate::record::{Refusal, RefusalKind};

/// Why a decision line was written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Event {
    /// The first sample of the feed (the detector starts).
    Start,
    /// The first sample after a gap longer than the limit: the detector restarted (a raised
    /// alarm is cleared).
    Reset,
    /// The alarm went from false to true.
    Raised,
    /// The alarm went from true to false.
    Cleared,
    /// The most likely hypothesis changed.
    Hypothesis,
    /// The detector isolated a sensor (it no longer trusts it: `faulty_sensors`).
    SensorFault,
    /// Nothing changed (written with `--every` only).
    Sample,
}

impl Event {
    /// True for every event but [`Event::Sample`]: a decision change.
    pub fn is_change(self) -> bool {
        !matches!(self, Event::Sample)
    }
}

/// The decision after one sample.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DecisionLine {
    /// The sample's time \[s\]: the record's `t` (a held sample: the time it stands for).
    pub t: f64,
    /// The decision state after the sample.
    pub alarm: bool,
    /// The most likely hypothesis (`ResidualGenerator::hypothesis` of the component that
    /// decided `r`; backstepping: the mode of the closest observer), written as its id or
    /// `previous`.
    pub hypothesis: Hypothesis,
    /// What the detector concludes at this sample: `attack` while the alarm is raised, else
    /// `sensor_fault` once a sensor is isolated, else `none`.
    pub diagnosis: rampguard_detect::Diagnosis,
    /// The isolated sensors' indices (`[[sensors]]` order), in the order isolated.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub faulty_sensors: Vec<usize>,
    /// The residual statistic `r`.
    pub r: f64,
    /// The statistic the decision rule thresholds.
    pub stat: f64,
    /// What changed.
    pub event: Event,
    /// The input line the sample came from.
    pub line: u64,
    /// True for a sample that holds the previous record over a gap.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub held: bool,
    /// With `Reset`: the gap that caused it \[s\].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gap_s: Option<f64>,
    /// With `--every`: every component (`zeta_1`, ...).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub residuals: Option<Residuals>,
}

/// The generator's components by name, in the generator's order (a JSON object).
#[derive(Debug, Clone, PartialEq)]
pub struct Residuals(pub Vec<(String, f64)>);

impl Serialize for Residuals {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_map(self.0.iter().map(|(k, v)| (k, v)))
    }
}

/// A refused line.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ErrorLine<'a> {
    /// What is wrong.
    pub error: &'a str,
    /// The kind of problem.
    pub kind: RefusalKind,
    /// The input line number (1-based).
    pub line: u64,
    /// The field at fault, if one is.
    pub field: Option<&'a str>,
}

impl<'a> ErrorLine<'a> {
    /// The error line of `refusal` on input line `line`.
    pub fn of(refusal: &'a Refusal, line: u64) -> Self {
        Self {
            error: &refusal.message,
            kind: refusal.kind,
            line,
            field: refusal.field.as_deref(),
        }
    }
}

/// The counts of a feed (the end line; `Monitor::counts`).
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct EndLine {
    /// Always true: marks the end line.
    pub end: bool,
    /// Input lines read (blank lines included).
    pub lines: u64,
    /// Records accepted.
    pub records: u64,
    /// Samples fed to the detector (records and held samples).
    pub samples: u64,
    /// Samples that held the previous record over a gap.
    pub held_samples: u64,
    /// Lines refused.
    pub refused: u64,
    /// Refused lines per kind.
    pub errors: BTreeMap<&'static str, u64>,
    /// Detector restarts after a gap longer than the limit.
    pub resets: u64,
    /// Per sensor channel: records whose value was absent or null, so the last value was held.
    pub held_sensors: BTreeMap<String, u64>,
    /// Alarms raised (false -> true).
    pub alarms: u64,
    /// The decision state at the end.
    pub alarm: bool,
    /// The last sample's time \[s\].
    pub last_t: Option<f64>,
    /// Decision lines written.
    pub decisions: u64,
    /// Set when the monitor stopped before the end of its input: why.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stopped: Option<String>,
}

impl EndLine {
    /// Zero counts, every refusal kind listed.
    pub fn new() -> Self {
        Self {
            end: true,
            errors: RefusalKind::ALL.iter().map(|k| (k.name(), 0)).collect(),
            ..Self::default()
        }
    }
}

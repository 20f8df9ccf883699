//! `inputs.jsonl`: what a run fed its detector at every loop step, one JSON object per line, so
//! that a monitor fed the same stream (`rampguard replay RUN_DIR | rampguard monitor ...`)
//! decides exactly as the run did.
//!
//! - Line 1, the header ([`InputsHeader`]):
//!   `{"rampguard":"inputs","version":1,"scenario":"fdi","seed":1,"dt":0.0652,"channels":["flow_1000m"]}`.
//! - Then one record per loop step ([`InputRecord`]):
//!   `{"t":0.0,"sigma":3,"u_nominal":-0.0123,"q_s":0.96,"flow_1000m":0.95}`: the time `t` \[s\],
//!   the supervisor's intended mode `sigma`, the command it expects the meter to apply
//!   `u_nominal` [veh/s], the mainline demand `q_s` [veh/s], then every sensor channel's measured
//!   value keyed like its `timeseries.csv` column (`flow_1000m`, `speed_500m`, ...).
//!
//! Numbers are written as the shortest text that round-trips (serde_json), so a reader that
//! parses correctly rounded (Rust's `str::parse`, serde_json with `float_roundtrip`, Python's
//! `json`) gets back the very doubles the run used.

use serde::ser::SerializeMap;
use serde::{Deserialize, Serialize, Serializer};

/// The header's `rampguard` value, which marks a header line.
pub const FORMAT: &str = "inputs";
/// The format version this crate writes and reads.
pub const VERSION: u32 = 1;

/// The keys of a record (besides the sensor columns) and the header's marker key.
pub mod key {
    /// Time \[s\].
    pub const T: &str = "t";
    /// The supervisor's intended mode.
    pub const SIGMA: &str = "sigma";
    /// The command the supervisor expects the meter to apply [veh/s].
    pub const U_NOMINAL: &str = "u_nominal";
    /// Mainline demand [veh/s].
    pub const Q_S: &str = "q_s";
    /// With the physical meter: the most the ramp can release over the step [veh/s].
    pub const RAMP_CAP: &str = "ramp_cap";
    /// The key whose presence makes a line a header.
    pub const HEADER: &str = "rampguard";
}

/// The first line of `inputs.jsonl`: what the stream was recorded with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputsHeader {
    /// Always [`FORMAT`].
    pub rampguard: String,
    /// [`VERSION`].
    pub version: u32,
    /// The name of the scenario that was run.
    #[serde(default)]
    pub scenario: String,
    /// The run's master seed, recorded as provenance (the monitor is built from what the
    /// operator knows, so it changes nothing there).
    #[serde(default)]
    pub seed: Option<u64>,
    /// The loop period of the records \[s\].
    pub dt: f64,
    /// The sensor channels, in channel order (the record keys after `q_s`).
    pub channels: Vec<String>,
    /// Each channel's aggregation period \[s\] (`null`: a reading every loop step); absent
    /// when every channel is read every step. A channel with a period carries `null` between
    /// its deliveries.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub periods: Option<Vec<Option<f64>>>,
}

impl InputsHeader {
    /// The header stating each channel's aggregation period (`None` everywhere: no `periods`).
    pub fn with_periods(mut self, periods: Vec<Option<f64>>) -> Self {
        self.periods = periods.iter().any(Option::is_some).then_some(periods);
        self
    }

    /// The header of a stream recorded by scenario `scenario` with `seed`, loop period `dt` and
    /// sensor `channels`.
    pub fn new(scenario: &str, seed: u64, dt: f64, channels: Vec<String>) -> Self {
        Self {
            rampguard: FORMAT.to_string(),
            version: VERSION,
            scenario: scenario.to_string(),
            seed: Some(seed),
            dt,
            channels,
            periods: None,
        }
    }
}

/// One record: what the detector was fed at one loop step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputRecord<'a> {
    /// Time \[s\].
    pub t: f64,
    /// The supervisor's intended mode (1-based).
    pub sigma: u32,
    /// The command the supervisor expects the meter to apply [veh/s].
    pub u_nominal: f64,
    /// Mainline demand [veh/s] (with the physical meter plus the intended mode's `r*`).
    pub q_s: f64,
    /// With the physical meter: the most the ramp can release over the step, from the
    /// operator's ramp loops [veh/s] (written as `ramp_cap` only when present).
    pub ramp_cap: Option<f64>,
    /// The sensor channels' names (keys), in channel order.
    pub channels: &'a [String],
    /// Their measured values, in the same order.
    pub readings: &'a [f64],
    /// Which values were delivered (`None`: all); an undelivered one is written as `null`, which
    /// the monitor holds.
    pub fresh: Option<&'a [bool]>,
}

/// A JSON object `{"t":..,"sigma":..,"u_nominal":..,"q_s":..,<channel>:..}`.
impl Serialize for InputRecord<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(4 + self.readings.len()))?;
        m.serialize_entry(key::T, &self.t)?;
        m.serialize_entry(key::SIGMA, &self.sigma)?;
        m.serialize_entry(key::U_NOMINAL, &self.u_nominal)?;
        m.serialize_entry(key::Q_S, &self.q_s)?;
        if let Some(c) = self.ramp_cap {
            m.serialize_entry(key::RAMP_CAP, &c)?;
        }
        for (c, (name, value)) in self.channels.iter().zip(self.readings).enumerate() {
            if self.fresh.is_none_or(|f| f.get(c).copied().unwrap_or(true)) {
                m.serialize_entry(name, value)?;
            } else {
                m.serialize_entry(name, &None::<f64>)?;
            }
        }
        m.end()
    }
}

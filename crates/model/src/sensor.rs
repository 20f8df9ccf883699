//! Sensors along the road: where they are, what they read, and how a reading is taken from a
//! finite-volume state.
//!
//! A sensor at `0 < x <= L` reads any of three quantities:
//! - **flow** `q` [veh/s]: the numerical flux at the cell interface nearest `x`, interface
//!   `j = round(x/dx)` clamped to `1..=n`. At `j = n` (the outlet) it is the outlet flux
//!   `y = q(L)` ([`crate::ArzPlant::outflow`]); at an interior interface it is the HLL flux of the
//!   two neighbouring traces (cell averages at first order, limited reconstructions at second);
//! - **speed** `v` [m/s] and **density** `rho` [veh/m]: those of the cell containing `x`,
//!   `i = min(floor(x/dx), n - 1)`.
//!
//! Readings are noise-free; measurement noise is the simulation's business (one seeded stream
//! per sensor). A [`SensorLayout`] is the list of sensors resolved on a grid into *channels*,
//! one per (sensor, quantity), in the order the sensors list them.

use serde::{Deserialize, Serialize};

use crate::Grid;
use crate::field::{Checks, FieldError, num};

/// A quantity a sensor reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Quantity {
    /// Flow `q = rho v` [veh/s].
    Flow,
    /// Speed `v` [m/s].
    Speed,
    /// Density `rho` [veh/m].
    Density,
}

impl Quantity {
    /// `flow`, `speed` or `density` (the timeseries column prefix).
    pub fn name(self) -> &'static str {
        match self {
            Quantity::Flow => "flow",
            Quantity::Speed => "speed",
            Quantity::Density => "density",
        }
    }

    /// The unit of a reading.
    pub fn unit(self) -> &'static str {
        match self {
            Quantity::Flow => "veh/s",
            Quantity::Speed => "m/s",
            Quantity::Density => "veh/m",
        }
    }
}

/// `[[sensors]]`: one sensor of the scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSettings {
    /// Position `x` \[m\], `0 < x <= segment.length`.
    pub position_m: f64,
    /// What it reads: a non-empty list of distinct quantities.
    pub measures: Vec<Quantity>,
    /// Relative noise level (half-width of the uniform noise, or sigma of the Gaussian; the kind
    /// is `uncertainty.noise.kind`), `0 <= level < 1`; absent = `uncertainty.noise.level`.
    /// This is the stated level, what the operator's side assumes; `plant.sensors[k]` may give
    /// the true one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_level: Option<f64>,
    /// What goes wrong with the sensor on the road ([`SensorFault`]; default none). The road's
    /// truth: the simulated measurement applies it, the operator's side never sees it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fault: Option<SensorFault>,
}

/// Which way a sensor fails ([`SensorFault`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FaultKind {
    /// Every channel holds the reading of the last sample before the fault (a frozen loop).
    Stuck,
    /// No reading arrives (`null` in the feed; the monitor holds the last value).
    Dropout,
    /// Every channel reads 0.
    Zero,
    /// Readings scaled by `1 + value` (relative bias).
    Bias,
    /// Readings scaled by `1 + value (t - start_s)/3600` (relative drift per hour).
    Drift,
    /// Extra relative noise of level `value` (of `uncertainty.noise.kind`) on top of the sensor's.
    Noise,
}

impl FaultKind {
    /// The name used in files.
    pub fn name(self) -> &'static str {
        match self {
            FaultKind::Stuck => "stuck",
            FaultKind::Dropout => "dropout",
            FaultKind::Zero => "zero",
            FaultKind::Bias => "bias",
            FaultKind::Drift => "drift",
            FaultKind::Noise => "noise",
        }
    }

    /// True for the kinds that take a `value`.
    pub fn takes_value(self) -> bool {
        matches!(self, FaultKind::Bias | FaultKind::Drift | FaultKind::Noise)
    }
}

/// `[[sensors]] fault = { kind = "stuck", start_s = 300.0 }`: a sensor's failure on
/// `start_s <= t < end_s` (`end_s` absent: to the end of the run).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorFault {
    /// How it fails.
    pub kind: FaultKind,
    /// When the failure starts \[s\], finite and `>= 0`.
    pub start_s: f64,
    /// When it ends \[s\] (`> start_s`); absent: never.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end_s: Option<f64>,
    /// The size: bias relative (`> -1`, `|value| <= 10`), drift relative per hour
    /// (`|value| <= 10`), noise level (`0 <= value < 1`); required by those kinds, refused by the
    /// others.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub value: Option<f64>,
}

impl SensorFault {
    /// True while the fault acts at time `t`.
    pub fn active(&self, t: f64) -> bool {
        t >= self.start_s && self.end_s.is_none_or(|e| t < e)
    }

    /// The fault's rules, named `{prefix}.start_s`, ...
    pub fn validate(&self, prefix: &str) -> Vec<FieldError> {
        let mut c = Checks::new(prefix);
        let start_ok = c.require(
            "start_s",
            self.start_s,
            self.start_s.is_finite() && self.start_s >= 0.0,
            "must be finite and >= 0",
        );
        if let Some(e) = self.end_s {
            let ok = e.is_finite() && (!start_ok || e > self.start_s);
            c.require("end_s", e, ok, "must be finite and > start_s");
        }
        match (self.kind.takes_value(), self.value) {
            (true, None) => c.err(
                "value",
                "(absent)",
                format!("is required by kind = \"{}\"", self.kind.name()),
            ),
            (false, Some(v)) => c.err(
                "value",
                num(v),
                format!(
                    "is not taken by kind = \"{}\" (only bias, drift and noise take a value)",
                    self.kind.name()
                ),
            ),
            (true, Some(v)) => match self.kind {
                FaultKind::Bias => {
                    c.require(
                        "value",
                        v,
                        v.is_finite() && v > -1.0 && v <= 10.0,
                        "must be finite, > -1 and <= 10 (a relative bias)",
                    );
                }
                FaultKind::Drift => {
                    c.within("value", v, -10.0, 10.0);
                }
                _ => {
                    c.fraction("value", v);
                }
            },
            (false, None) => {}
        }
        c.into_errors()
    }
}

impl SensorSettings {
    /// The paper's only sensor: the outlet flow `y = q(L)`.
    pub fn outlet(length: f64) -> Self {
        Self::at(length, &[Quantity::Flow])
    }

    /// A healthy sensor at `position_m` reading `measures`, at the default noise level.
    pub fn at(position_m: f64, measures: &[Quantity]) -> Self {
        Self {
            position_m,
            measures: measures.to_vec(),
            noise_level: None,
            fault: None,
        }
    }

    /// Checks the fields against the segment length, naming them `{prefix}.position_m`, ...
    pub fn validate(&self, prefix: &str, length: f64) -> Vec<FieldError> {
        let mut c = Checks::new(prefix);
        let ok = self.position_m.is_finite() && self.position_m > 0.0 && self.position_m <= length;
        c.require(
            "position_m",
            self.position_m,
            ok,
            format!(
                "must be finite, > 0 and <= segment.length = {}",
                num(length)
            ),
        );
        if self.measures.is_empty() {
            c.err(
                "measures",
                "[]",
                "must list at least one of flow, speed, density",
            );
        }
        for (i, q) in self.measures.iter().enumerate() {
            if self.measures[..i].contains(q) {
                c.err(
                    &format!("measures[{i}]"),
                    format!("\"{}\"", q.name()),
                    "is listed twice",
                );
            }
        }
        if let Some(l) = self.noise_level {
            c.fraction("noise_level", l);
        }
        if let Some(f) = &self.fault {
            c.extend(f.validate(&c.path("fault")));
        }
        c.into_errors()
    }
}

/// One channel of a layout: a (sensor, quantity) pair resolved on a grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Channel {
    /// Index of the sensor in the layout's list.
    pub sensor: usize,
    /// Its position \[m\].
    pub position_m: f64,
    /// What it reads.
    pub quantity: Quantity,
    /// Flow: interface index `1..=n` (`n` = the outlet); speed and density: cell index `0..n`.
    pub index: usize,
}

impl Channel {
    /// The timeseries column name `<quantity>_<x>m`, e.g. `flow_75m`, `speed_1000m` (`x` in the
    /// shortest text that round-trips, so `position_m = 62.5` gives `flow_62.5m`).
    pub fn column(&self) -> String {
        format!("{}_{}m", self.quantity.name(), self.position_m)
    }

    /// True for the outlet flow `y = q(L)`.
    pub fn is_outlet_flow(&self, n: usize) -> bool {
        self.quantity == Quantity::Flow && self.index == n
    }
}

/// Sensors resolved on a grid: the channels in the order the sensors list them.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorLayout {
    channels: Vec<Channel>,
    sensors: usize,
    n: usize,
}

impl SensorLayout {
    /// Resolves `sensors` (already validated) on `grid`.
    pub fn new(sensors: &[SensorSettings], grid: Grid) -> Self {
        Self::resolve(
            sensors
                .iter()
                .map(|s| (s.position_m, s.measures.as_slice())),
            grid,
        )
    }

    /// Resolves sensors given as `(position_m, quantities)` (already validated) on `grid`: a
    /// flow channel at interface `round(x/dx)` clamped to `1..=n`, speed and density in cell
    /// `min(floor(x/dx), n - 1)`.
    pub fn resolve<'a>(
        sensors: impl IntoIterator<Item = (f64, &'a [Quantity])>,
        grid: Grid,
    ) -> Self {
        let n = grid.n;
        let mut channels = Vec::new();
        let mut count = 0;
        for (s, (x, measures)) in sensors.into_iter().enumerate() {
            count += 1;
            for &quantity in measures {
                let index = match quantity {
                    Quantity::Flow => ((x / grid.dx).round() as usize).clamp(1, n),
                    Quantity::Speed | Quantity::Density => {
                        ((x / grid.dx).floor() as usize).min(n - 1)
                    }
                };
                channels.push(Channel {
                    sensor: s,
                    position_m: x,
                    quantity,
                    index,
                });
            }
        }
        Self {
            channels,
            sensors: count,
            n,
        }
    }

    /// The paper's layout: the outlet flow only.
    pub fn outlet(length: f64, grid: Grid) -> Self {
        Self::new(&[SensorSettings::outlet(length)], grid)
    }

    /// The channels, in order.
    pub fn channels(&self) -> &[Channel] {
        &self.channels
    }

    /// Number of channels (readings per sample).
    pub fn len(&self) -> usize {
        self.channels.len()
    }

    /// True when there is no channel.
    pub fn is_empty(&self) -> bool {
        self.channels.is_empty()
    }

    /// Number of sensors.
    pub fn sensors(&self) -> usize {
        self.sensors
    }

    /// Cells of the grid it was resolved on.
    pub fn cells(&self) -> usize {
        self.n
    }

    /// The index of the outlet-flow channel, if the layout has one.
    pub fn outlet_flow(&self) -> Option<usize> {
        self.channels.iter().position(|c| c.is_outlet_flow(self.n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn channels_resolve_to_the_nearest_interface_and_the_containing_cell() {
        let grid = Grid::with_cells(1000.0, 100); // dx = 10
        let sensors = vec![
            SensorSettings {
                position_m: 74.0,
                measures: vec![Quantity::Flow, Quantity::Speed, Quantity::Density],
                noise_level: None,
                fault: None,
            },
            SensorSettings::outlet(1000.0),
        ];
        let l = SensorLayout::new(&sensors, grid);
        let c = l.channels();
        assert_eq!(c.len(), 4);
        assert_eq!((c[0].quantity, c[0].index), (Quantity::Flow, 7)); // interface at 70 m
        assert_eq!((c[1].quantity, c[1].index), (Quantity::Speed, 7)); // cell [70, 80)
        assert_eq!(c[3].index, 100);
        assert_eq!(l.outlet_flow(), Some(3));
        assert_eq!(c[0].column(), "flow_74m");
        assert_eq!(c[3].column(), "flow_1000m");
        // the cell containing x = L is the last one
        let end = SensorSettings {
            position_m: 1000.0,
            measures: vec![Quantity::Density],
            noise_level: None,
            fault: None,
        };
        assert_eq!(SensorLayout::new(&[end], grid).channels()[0].index, 99);
    }

    #[test]
    fn validation_names_the_sensor_field() {
        let bad = SensorSettings {
            position_m: 0.0,
            measures: vec![Quantity::Flow, Quantity::Flow],
            noise_level: Some(1.5),
            fault: None,
        };
        let e = bad.validate("sensors[2]", 1000.0);
        let paths: Vec<&str> = e.iter().map(|e| e.path.as_str()).collect();
        assert_eq!(
            paths,
            [
                "sensors[2].position_m",
                "sensors[2].measures[1]",
                "sensors[2].noise_level"
            ]
        );
        let empty = SensorSettings {
            position_m: 1001.0,
            measures: vec![],
            noise_level: None,
            fault: None,
        };
        assert_eq!(empty.validate("sensors[0]", 1000.0).len(), 2);
        assert!(
            SensorSettings::outlet(1000.0)
                .validate("s", 1000.0)
                .is_empty()
        );
    }
}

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
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_level: Option<f64>,
}

impl SensorSettings {
    /// The paper's only sensor: the outlet flow `y = q(L)`.
    pub fn outlet(length: f64) -> Self {
        Self {
            position_m: length,
            measures: vec![Quantity::Flow],
            noise_level: None,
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
        };
        assert_eq!(SensorLayout::new(&[end], grid).channels()[0].index, 99);
    }

    #[test]
    fn validation_names_the_sensor_field() {
        let bad = SensorSettings {
            position_m: 0.0,
            measures: vec![Quantity::Flow, Quantity::Flow],
            noise_level: Some(1.5),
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
        };
        assert_eq!(empty.validate("sensors[0]", 1000.0).len(), 2);
        assert!(
            SensorSettings::outlet(1000.0)
                .validate("s", 1000.0)
                .is_empty()
        );
    }
}

//! The sensors of a run and their noise: the meter's outlet measurement `y` and every
//! `[[sensors]]` channel.
//!
//! - `y = q(L)` is read every loop step and measured as `y_meas = y (1 + e)`, `e` from the
//!   stream [`stream::NOISE`] at `uncertainty.noise.level`: the paper's only sensor, whatever
//!   the layout (the control law uses it).
//! - Every other channel reads the plant ([`rampguard_model::ArzPlant::measure`]) and is measured
//!   as `value (1 + e)`, with one stream per sensor, `stream::SENSOR_BASE + k` for sensor `k`,
//!   at its `noise_level` (default `uncertainty.noise.level`), one draw per channel per step in
//!   channel order. An outlet flow channel *is* the meter's measurement: it reads `y_meas` and
//!   draws nothing.

use rampguard_model::{ArzPlant, Grid, SensorLayout, SensorSettings};

use crate::uncertainty::{Noise, UncertaintySettings, stream};

/// The run's sensors: a layout on the plant's grid, their noise, and the last readings.
#[derive(Debug, Clone)]
pub struct SensorSuite {
    layout: SensorLayout,
    /// The channel that is the meter's outlet measurement, if the layout has one.
    outlet: Option<usize>,
    /// Some channel needs the plant's state (not only the outlet flux).
    needs_measure: bool,
    y_noise: Noise,
    /// One generator per channel's sensor (channels of one sensor share it).
    noises: Vec<Noise>,
    channel_sensor: Vec<usize>,
    clean: Vec<f64>,
    measured: Vec<f64>,
}

impl SensorSuite {
    /// The sensors in effect (already validated) on the plant's `grid`, with their true noise
    /// `levels` (one per sensor; the road's, [`crate::road::Road::noise_levels`]), the
    /// distribution and switches of `u`, and the master `seed`. The meter's `y` draws at the
    /// outlet flow sensor's level, else at `uncertainty.noise.level`.
    pub fn new(
        sensors: &[SensorSettings],
        levels: &[f64],
        grid: Grid,
        u: &UncertaintySettings,
        seed: u64,
    ) -> Self {
        let layout = SensorLayout::new(sensors, grid);
        let n = grid.n;
        let outlet = layout.outlet_flow();
        let needs_measure = layout.channels().iter().any(|c| !c.is_outlet_flow(n));
        let noises = levels
            .iter()
            .enumerate()
            .map(|(k, &level)| Noise::new(u, seed, stream::SENSOR_BASE + k as u64, level))
            .collect();
        let y_level = outlet.map_or(u.noise.level, |c| levels[layout.channels()[c].sensor]);
        let channel_sensor = layout.channels().iter().map(|c| c.sensor).collect();
        let m = layout.len();
        Self {
            layout,
            outlet,
            needs_measure,
            y_noise: Noise::new(u, seed, stream::NOISE, y_level),
            noises,
            channel_sensor,
            clean: vec![0.0; m],
            measured: vec![0.0; m],
        }
    }

    /// Reads every sensor at the plant's current state; returns the meter's `(y, y_meas)`.
    pub fn read(&mut self, plant: &ArzPlant) -> (f64, f64) {
        let y = plant.outflow();
        let y_meas = y * (1.0 + self.y_noise.draw());
        if self.needs_measure {
            plant.measure(&self.layout, &mut self.clean);
        }
        for (i, (c, m)) in self.clean.iter_mut().zip(&mut self.measured).enumerate() {
            if Some(i) == self.outlet {
                *c = y;
                *m = y_meas;
            } else {
                *m = *c * (1.0 + self.noises[self.channel_sensor[i]].draw());
            }
        }
        (y, y_meas)
    }

    /// The measured readings of the last [`SensorSuite::read`], in channel order.
    pub fn measured(&self) -> &[f64] {
        &self.measured
    }

    /// The noise-free readings of the last read.
    pub fn clean(&self) -> &[f64] {
        &self.clean
    }

    /// The layout.
    pub fn layout(&self) -> &SensorLayout {
        &self.layout
    }

    /// The channel of the outlet flow, if any.
    pub fn outlet_channel(&self) -> Option<usize> {
        self.outlet
    }

    /// The timeseries column of each channel (`flow_75m`, ...).
    pub fn columns(&self) -> Vec<String> {
        self.layout.channels().iter().map(|c| c.column()).collect()
    }
}

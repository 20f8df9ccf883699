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
//! - A sensor's `fault` (the road's truth, [`rampguard_model::SensorFault`]) then acts on its
//!   measured channels while active: `stuck` holds the readings of the last sample before the
//!   fault, `dropout` delivers nothing (the channel is not fresh and keeps its last delivered
//!   value, as the monitor holds a `null`), `zero` reads 0, `bias` scales by `1 + value`,
//!   `drift` by `1 + value (t - start_s)/3600`, `noise` adds `value` of relative noise from the
//!   sensor's own fault stream `stream::FAULT_BASE + k`. A fault of the outlet flow sensor is
//!   the meter's too (the meter reads that loop). The noise-free readings (the causal bound)
//!   are the physics and see no fault.
//! - A sensor with an aggregation period `P` (`[[sensors]] period_s`,
//!   [`SensorSuite::with_periods`]) delivers, at the first loop step of each period's end
//!   (`t + dt/2 >= next`, then `next += P`; and at `t = 0`), the interval average
//!   `(1/n) sum value(t_j)` of its noise-free values over the `n` loop steps since its last
//!   delivery, measured as `average (1 + e)` with one draw of its stream (the outlet flow: the
//!   meter's stream, and the meter's `y_meas` is then the held interval average), then its
//!   fault. Between deliveries the channel is not fresh, holds its reading and draws nothing.

use rampguard_model::{ArzPlant, FaultKind, Grid, SensorFault, SensorLayout, SensorSettings};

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
    /// Whether each channel delivered a reading at the last read (false: a dropout).
    fresh: Vec<bool>,
    /// The faulty sensors: `(sensor, fault, its noise stream)`.
    faults: Vec<(usize, SensorFault, Noise)>,
    /// Each channel's last delivered reading (what a stuck sensor holds and a dropout keeps).
    held: Vec<f64>,
    /// Each channel's aggregation: `None` (every step) or its period, next delivery time,
    /// sum of noise-free values and their count since the last delivery.
    aggregation: Vec<Option<Aggregation>>,
    /// Whether each channel delivers at the current read.
    due: Vec<bool>,
    /// The loop period \[s\] (the half-step tolerance of the delivery times).
    dt: f64,
}

/// The interval average of one channel ([`SensorSuite::with_periods`]).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Aggregation {
    period: f64,
    next: f64,
    sum: f64,
    n: u32,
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
        let faults = sensors
            .iter()
            .enumerate()
            .filter_map(|(k, s)| {
                let f = s.fault?;
                let noise = Noise::always(
                    u.noise.kind,
                    seed,
                    stream::FAULT_BASE + k as u64,
                    f.value.unwrap_or(0.0),
                );
                Some((k, f, noise))
            })
            .collect();
        Self {
            layout,
            outlet,
            needs_measure,
            y_noise: Noise::new(u, seed, stream::NOISE, y_level),
            noises,
            channel_sensor,
            clean: vec![0.0; m],
            measured: vec![0.0; m],
            fresh: vec![true; m],
            faults,
            held: vec![0.0; m],
            aggregation: vec![None; m],
            due: vec![true; m],
            dt: 0.0,
        }
    }

    /// The suite with each sensor's aggregation period `periods[k]` \[s\] (`None`: every
    /// step), at loop period `dt` (see the module documentation).
    pub fn with_periods(mut self, periods: &[Option<f64>], dt: f64) -> Self {
        self.dt = dt;
        for (i, s) in self.channel_sensor.iter().enumerate() {
            self.aggregation[i] = periods
                .get(*s)
                .copied()
                .flatten()
                .map(|period| Aggregation {
                    period,
                    next: 0.0,
                    sum: 0.0,
                    n: 0,
                });
        }
        self
    }

    /// Each sensor's aggregation period \[s\] by channel (`None`: every loop step).
    pub fn periods(&self) -> Vec<Option<f64>> {
        self.aggregation
            .iter()
            .map(|a| a.map(|a| a.period))
            .collect()
    }

    /// Accumulates `clean` into the channels' interval sums and marks the channels that deliver
    /// at `t`, replacing each such channel's `clean` by its interval average.
    fn aggregate(&mut self, t: f64) -> Vec<f64> {
        let half = 0.5 * self.dt;
        let mut values = self.clean.clone();
        for (i, a) in self.aggregation.iter_mut().enumerate() {
            let Some(a) = a.as_mut() else { continue };
            a.sum += self.clean[i];
            a.n += 1;
            let due = t + half >= a.next;
            self.due[i] = due;
            if due {
                values[i] = a.sum / f64::from(a.n);
                a.sum = 0.0;
                a.n = 0;
                while a.next <= t + half {
                    a.next += a.period;
                }
            }
        }
        values
    }

    /// Reads every sensor at the plant's current state at time `t`; returns the meter's
    /// `(y, y_meas)`.
    pub fn read(&mut self, plant: &ArzPlant, t: f64) -> (f64, f64) {
        let y = plant.outflow();
        if self.needs_measure {
            plant.measure(&self.layout, &mut self.clean);
        }
        if let Some(o) = self.outlet {
            self.clean[o] = y;
        }
        if self.aggregation.iter().any(Option::is_some) {
            return self.read_aggregated(y, t);
        }
        let mut y_meas = y * (1.0 + self.y_noise.draw());
        for (i, (c, m)) in self.clean.iter_mut().zip(&mut self.measured).enumerate() {
            if Some(i) == self.outlet {
                *c = y;
                *m = y_meas;
            } else {
                *m = *c * (1.0 + self.noises[self.channel_sensor[i]].draw());
            }
        }
        if !self.faults.is_empty() {
            self.apply_faults(t);
            if let Some(o) = self.outlet {
                y_meas = self.measured[o];
            }
        }
        (y, y_meas)
    }

    /// [`SensorSuite::read`] with aggregation periods: a channel draws and is measured only
    /// when it delivers (see the module documentation).
    fn read_aggregated(&mut self, y: f64, t: f64) -> (f64, f64) {
        let values = self.aggregate(t);
        let outlet_due = self.outlet.is_none_or(|o| self.due[o]);
        let mut y_meas = match self.outlet {
            Some(o) if !outlet_due => self.measured[o],
            Some(o) => values[o] * (1.0 + self.y_noise.draw()),
            None => y * (1.0 + self.y_noise.draw()),
        };
        for (i, &value) in values.iter().enumerate() {
            self.fresh[i] = self.due[i];
            if !self.due[i] {
                continue;
            }
            self.measured[i] = if Some(i) == self.outlet {
                y_meas
            } else {
                value * (1.0 + self.noises[self.channel_sensor[i]].draw())
            };
        }
        if !self.faults.is_empty() {
            self.apply_faults(t);
            if let Some(o) = self.outlet {
                y_meas = self.measured[o];
            }
        }
        (y, y_meas)
    }

    /// The module header's fault semantics on the channels of each faulty sensor.
    fn apply_faults(&mut self, t: f64) {
        for (k, f, noise) in &mut self.faults {
            let active = f.active(t);
            for i in 0..self.measured.len() {
                if self.channel_sensor[i] != *k || !self.due[i] {
                    continue;
                }
                let m = &mut self.measured[i];
                self.fresh[i] = true;
                if active {
                    match f.kind {
                        FaultKind::Stuck => *m = self.held[i],
                        FaultKind::Dropout => {
                            *m = self.held[i];
                            self.fresh[i] = false;
                        }
                        FaultKind::Zero => *m = 0.0,
                        FaultKind::Bias => *m *= 1.0 + f.value.unwrap_or(0.0),
                        FaultKind::Drift => {
                            *m *= 1.0 + f.value.unwrap_or(0.0) * (t - f.start_s) / 3600.0;
                        }
                        FaultKind::Noise => *m += self.clean[i] * noise.draw(),
                    }
                }
                if !(active && f.kind == FaultKind::Stuck) {
                    self.held[i] = *m;
                }
            }
        }
    }

    /// Whether each channel delivered a reading at the last read (a dropout delivers none).
    pub fn fresh(&self) -> &[bool] {
        &self.fresh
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

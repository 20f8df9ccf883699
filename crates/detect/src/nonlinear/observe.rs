//! The observation model: what each of the monitor's channels reads on an estimator's grid, and
//! the variance of a block-averaged reading.
//!
//! A plant channel sits at the plant's resolved position: flow at interface `j dx_p`, speed and
//! density at the centre `(i + 1/2) dx_p` of the plant cell. On the estimator's coarser grid the
//! reading is interpolated linearly between the two nearest estimator interfaces (flow) or cell
//! centres (speed, density), each read as [`ArzPlant::measure`] reads it:
//! ```text
//!   h_c(U) = (1 - a) m_{j0}(U) + a m_{j0+1}(U),   a = x_c/dx_e - j0 (flow),
//! ```
//! and likewise for cell values with `x_c/dx_e - 1/2`. The outlet flow channel reads the
//! estimator's own outlet flux.
//!
//! A block of `B` samples is averaged into one observation `z_c`. Its variance (the likelihood's
//! stated variance, the same under every hypothesis) is
//! ```text
//!   s_c^2 = z_c^2 (nu_c^2 / B + e_m^2) + (1e-3 scale_c)^2 + (timing_s zdot_c)^2,
//! ```
//! `nu_c^2` the variance of one sample's relative noise (`level^2/3` uniform, `level^2` Gaussian),
//! `e_m` the relative model error ([`crate::nonlinear::NonlinearSettings::model_error`]),
//! `scale_c` the intended mode's `q*`, `v*` or `rho*` (a floor for readings near zero), and
//! `zdot_c` the rate of change of the block means less three standard deviations of their noise
//! (the larger of this block's and the previous one's): a timing error of the model costs
//! little where the readings change fast.

use rampguard_model::{ArzPlant, Grid, Quantity, SensorLayout, SensorSettings};
use serde::{Deserialize, Serialize};

/// The distribution of one channel's multiplicative measurement noise `z = x (1 + e)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NoiseKind {
    /// `e` uniform in `[-level, level]`.
    Uniform,
    /// `e` Gaussian with standard deviation `level`.
    Gaussian,
}

/// One channel's measurement noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ChannelNoise {
    /// Distribution.
    pub kind: NoiseKind,
    /// Half-width (uniform) or standard deviation (Gaussian) of the relative error.
    pub level: f64,
}

impl ChannelNoise {
    /// Uniform noise of half-width `level`.
    pub fn uniform(level: f64) -> Self {
        Self {
            kind: NoiseKind::Uniform,
            level,
        }
    }

    /// Variance of one sample's relative error.
    pub fn variance(&self) -> f64 {
        match self.kind {
            NoiseKind::Uniform => self.level * self.level / 3.0,
            NoiseKind::Gaussian => self.level * self.level,
        }
    }
}

/// Where a channel's innovation corrects an estimator (see [`ObservationMap::nudge`]).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Target {
    /// flow at the interface between cells `j - 1` and `j`
    Interface(usize),
    /// the outlet flow
    Outlet,
    /// speed of two cells with weights
    Speed([(usize, f64); 2]),
    /// density of two cells with weights
    Density([(usize, f64); 2]),
}

/// The monitor's channels read on an estimator grid.
#[derive(Debug, Clone)]
pub struct ObservationMap {
    layout: SensorLayout,
    /// per monitor channel: two taps `(estimator channel, weight)`
    taps: Vec<[(usize, f64); 2]>,
    targets: Vec<Target>,
    quantities: Vec<Quantity>,
    outlet: Option<usize>,
    scratch: Vec<f64>,
    /// the channels [`ObservationMap::nudge`] corrects with (all, unless
    /// [`ObservationMap::set_active`] says otherwise)
    active: Vec<bool>,
}

impl ObservationMap {
    /// Maps the channels of `plant_layout` (resolved on the plant's grid of a segment of length
    /// `length`) onto `grid`.
    pub fn new(plant_layout: &SensorLayout, length: f64, grid: Grid) -> Self {
        let dx_p = length / plant_layout.cells() as f64;
        let n = grid.n;
        let dx = grid.dx;
        let mut sensors: Vec<SensorSettings> = Vec::new();
        let mut taps = Vec::new();
        let mut targets = Vec::new();
        let mut quantities = Vec::new();
        let add = |sensors: &mut Vec<SensorSettings>, x: f64, q: Quantity| {
            sensors.push(SensorSettings {
                position_m: x,
                measures: vec![q],
                noise_level: None,
                fault: None,
            });
            sensors.len() - 1
        };
        for c in plant_layout.channels() {
            quantities.push(c.quantity);
            let tap = match c.quantity {
                Quantity::Flow if c.index >= plant_layout.cells() => {
                    let e = add(&mut sensors, length, Quantity::Flow);
                    targets.push(Target::Outlet);
                    [(e, 1.0), (e, 0.0)]
                }
                Quantity::Flow => {
                    let s = (c.index as f64 * dx_p / dx).clamp(1.0, n as f64);
                    let j0 = (s.floor() as usize).min(n - 1).max(1);
                    let a = (s - j0 as f64).clamp(0.0, 1.0);
                    let e0 = add(&mut sensors, j0 as f64 * dx, Quantity::Flow);
                    let x1 = if j0 + 1 >= n {
                        length
                    } else {
                        (j0 + 1) as f64 * dx
                    };
                    let e1 = add(&mut sensors, x1, Quantity::Flow);
                    let j = if a > 0.5 { j0 + 1 } else { j0 };
                    targets.push(if j >= n {
                        Target::Outlet
                    } else {
                        Target::Interface(j)
                    });
                    [(e0, 1.0 - a), (e1, a)]
                }
                q => {
                    let s = ((c.index as f64 + 0.5) * dx_p / dx - 0.5).clamp(0.0, (n - 1) as f64);
                    let i0 = (s.floor() as usize).min(n - 2);
                    let a = (s - i0 as f64).clamp(0.0, 1.0);
                    let e0 = add(&mut sensors, (i0 as f64 + 0.5) * dx, q);
                    let e1 = add(&mut sensors, (i0 as f64 + 1.5) * dx, q);
                    let cells = [(i0, 1.0 - a), (i0 + 1, a)];
                    targets.push(if q == Quantity::Speed {
                        Target::Speed(cells)
                    } else {
                        Target::Density(cells)
                    });
                    [(e0, 1.0 - a), (e1, a)]
                }
            };
            taps.push(tap);
        }
        let layout = SensorLayout::new(&sensors, grid);
        let scratch = vec![0.0; layout.len()];
        Self {
            layout,
            active: vec![true; taps.len()],
            taps,
            targets,
            quantities,
            outlet: plant_layout.outlet_flow(),
            scratch,
        }
    }

    /// The channels the next [`ObservationMap::nudge`]s correct with (`active[c]`); a channel
    /// not listed counts as active.
    pub fn set_active(&mut self, active: &[bool]) {
        for (c, a) in self.active.iter_mut().enumerate() {
            *a = active.get(c).copied().unwrap_or(true);
        }
    }

    /// Number of monitor channels.
    pub fn len(&self) -> usize {
        self.taps.len()
    }

    /// True when there is no channel.
    pub fn is_empty(&self) -> bool {
        self.taps.is_empty()
    }

    /// The quantity of each monitor channel.
    pub fn quantities(&self) -> &[Quantity] {
        &self.quantities
    }

    /// The monitor channel of the outlet flow, if any.
    pub fn outlet(&self) -> Option<usize> {
        self.outlet
    }

    /// Adds `weight * h(U)` of every channel to `out` (an estimator's predicted readings).
    pub fn accumulate(&mut self, plant: &ArzPlant, weight: f64, out: &mut [f64]) {
        plant.measure(&self.layout, &mut self.scratch);
        for (o, tap) in out.iter_mut().zip(&self.taps) {
            *o += weight * (tap[0].1 * self.scratch[tap[0].0] + tap[1].1 * self.scratch[tap[1].0]);
        }
    }

    /// Output injection (nudging) of one copy: with the copy's own block prediction `pred` and the
    /// block readings `z`, every channel's innovation `e = z - yhat` corrects the cells that
    /// produce the reading, by the fraction `gain` of what would cancel it to first order:
    /// - interior flow at interface `j`: the densities of cells `j - 1` and `j` at fixed speed,
    ///   `d rho_i = gain e / (2 v_i)` (so `d(rho v)` of the pair is `gain e`);
    /// - outlet flow `y = rho* (w_N - p(rho*))`: the last cell's density at fixed speed,
    ///   `d rho_N = gain e / (rho* p'(rho_N))`;
    /// - speed (density) of a cell pair: each cell's speed (density) by `gain e` times its
    ///   interpolation weight, at fixed density (speed).
    ///
    /// Densities stay in `[1e-3 rho_m, rho_cap]`, speeds `>= 0`.
    pub fn nudge(&self, plant: &mut ArzPlant, pred: &[f64], z: &[f64], gain: f64, rho_cap: f64) {
        if !(gain > 0.0) {
            return;
        }
        let fd = plant.diagram();
        let rho_min = 1e-3 * fd.rho_max;
        let rho_out = plant.outlet_density();
        let n = plant.grid().n;
        let set = |plant: &mut ArzPlant, i: usize, r: f64, v: f64| {
            let r = r.clamp(rho_min, rho_cap);
            let v = if v > 0.0 { v } else { 0.0 };
            if r.is_finite() && v.is_finite() {
                let _ = plant.set_cell(i, r, v);
            }
        };
        for (c, t) in self.targets.iter().enumerate() {
            if !self.active[c] {
                continue;
            }
            let e = gain * (z[c] - pred[c]);
            if !e.is_finite() {
                continue;
            }
            match *t {
                Target::Interface(j) => {
                    for i in [j - 1, j.min(n - 1)] {
                        if let Some((r, v)) = plant.cell(i) {
                            set(plant, i, r + 0.5 * e / v.max(0.5), v);
                        }
                    }
                }
                Target::Outlet => {
                    if let Some((r, v)) = plant.cell(n - 1) {
                        let dp = fd.gamma * fd.pressure(r) / r;
                        set(plant, n - 1, r + e / (rho_out * dp).max(1e-6), v);
                    }
                }
                Target::Speed(cells) => {
                    for (i, w) in cells {
                        if let Some((r, v)) = plant.cell(i) {
                            set(plant, i, r, v + w * e);
                        }
                    }
                }
                Target::Density(cells) => {
                    for (i, w) in cells {
                        if let Some((r, v)) = plant.cell(i) {
                            set(plant, i, r + w * e, v);
                        }
                    }
                }
            }
        }
    }
}

//! The work a run asks for, estimated from its scenario and its [`Clock`] before any work
//! starts, and checked against documented limits (`[limits]`, raised with `--set`):
//!
//! - **cell updates** `W = N_plant S_plant + sum_e N_e S_e`, where `N_plant = ceil(L/dx)` cells
//!   advance `S_plant = steps * m` plant steps (`m` the substeps a sample needs with
//!   `numerics.sample_dt`, else 1), and every estimator `e` of the detector advances its own
//!   `N_e` cells over `S_e` internal steps:
//!   - backstepping: one observer per mode on `ceil(L/detector.dx)` cells, each taking
//!     `ceil(Courant / 0.9)` internal steps per loop step at its speed `v* max(1, h)`;
//!   - nonlinear: `vf_points + variants + modes * ceil(fork_max_age_s / fork_every_s)` copies
//!     (the `v_f` grid, the main filter's variants and an upper bound on the live forks of
//!     every law) on `ceil(L/nonlinear.dx)` cells, at the bank's CFL step of the fastest
//!     speed `max(1, gamma)(max v_f + vf_half_width)`;
//! - **samples**: the time-series rows asked for, `t_end / output.dt + 1` (the recorder takes
//!   at most one per loop step, but a request beyond the limit is refused as nonsense);
//! - **field values**: rows of fields.csv, `(t_end / output.fields_dt + 1) * ceil(N_plant / s)`
//!   with the recorder's stride `s = max(1, round(fields_dx / dx))` over the plant's cells;
//! - **window samples**: the samples a decision window holds, `window_s / dt`.
//!
//! Every count is a float, so that a nonsense request (`output.dt = 1e-300`) is a large number,
//! never an overflow. The limits are what a workstation does in about a minute and a few GB;
//! they are refused with exit 2, naming the field that drives the count and the limit to raise.

use rampguard_detect::DetectorKind;
use rampguard_model::field::{Checks, FieldError, num};
use serde::{Deserialize, Serialize};

use super::Clock;
use crate::Scenario;

/// `[limits]`: the largest work a run may ask for.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LimitsSettings {
    /// Largest number of cell updates (plant and estimators). Default 2e10, about a minute of
    /// one core.
    pub cell_updates: f64,
    /// Largest number of time-series rows asked for. Default 2e6.
    pub samples: f64,
    /// Largest number of field values (rows of fields.csv). Default 5e7.
    pub field_values: f64,
    /// Largest number of samples a decision window holds. Default 1e7.
    pub window_samples: f64,
}

/// Upper end of every limit (what `--set limits.X=...` may raise it to).
pub const MAX_LIMIT: f64 = 1e15;

impl Default for LimitsSettings {
    fn default() -> Self {
        Self {
            cell_updates: 2e10,
            samples: 2e6,
            field_values: 5e7,
            window_samples: 1e7,
        }
    }
}

impl LimitsSettings {
    /// True at the defaults (the table is then left out of written scenarios).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// Every limit finite and in `[1, 1e15]`, named `{prefix}.cell_updates`, ...
    pub fn validate(&self, prefix: &str) -> Vec<FieldError> {
        let mut c = Checks::new(prefix);
        c.within("cell_updates", self.cell_updates, 1.0, MAX_LIMIT);
        c.within("samples", self.samples, 1.0, MAX_LIMIT);
        c.within("field_values", self.field_values, 1.0, MAX_LIMIT);
        c.within("window_samples", self.window_samples, 1.0, MAX_LIMIT);
        c.into_errors()
    }
}

/// The work of a run (see the module header).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Work {
    /// Plant cell updates `N_plant S_plant`.
    pub plant_cell_updates: f64,
    /// The detector's cell updates `sum_e N_e S_e` (0 without a detector).
    pub detector_cell_updates: f64,
    /// Time-series rows asked for.
    pub samples: f64,
    /// Field values asked for.
    pub field_values: f64,
    /// Samples of the decision window.
    pub window_samples: f64,
    /// The loop's sample period \[s\].
    pub loop_dt: f64,
}

impl Work {
    /// The work of `scenario` with `clock`, the detector included (`run`, campaigns).
    pub fn of(scenario: &Scenario, clock: &Clock) -> Work {
        let seg = &scenario.segment;
        let n = &scenario.numerics;
        let t_end = n.t_end;
        let plant_cells = (seg.length / n.dx).ceil();
        let plant_steps = clock.steps as f64 * clock.substeps_needed.unwrap_or(1) as f64;
        let hw = scenario.uncertainty.v_f_half_width();
        let v_max = scenario.modes.iter().map(|m| m.v_f).fold(0.0, f64::max);
        let detector_cell_updates = match scenario.detector.kind {
            DetectorKind::Backstepping => {
                let dx = scenario.detector.resolved_dx(n.dx);
                let cells = (seg.length / dx).ceil();
                scenario
                    .modes
                    .iter()
                    .filter_map(|m| m.constants(seg, 0.0).ok())
                    .map(|c| {
                        let speed = c.v_star.max(c.v_star * c.h);
                        let sub = (speed * clock.loop_dt / dx / 0.9).ceil().max(1.0);
                        cells * clock.steps as f64 * sub
                    })
                    .sum()
            }
            DetectorKind::Nonlinear => {
                let s = &scenario.detector.nonlinear;
                let cells = (seg.length / s.dx).ceil();
                let forks = (s.fork_max_age_s / s.fork_every_s).ceil();
                let copies = f64::from(s.vf_points)
                    + f64::from(s.variants)
                    + scenario.modes.len() as f64 * forks;
                let speed = seg.gamma.max(1.0) * (v_max + s.vf_half_width.max(hw));
                let steps = (t_end * speed / (s.cfl * s.dx)).ceil().max(1.0);
                copies * cells * steps
            }
        };
        let o = &scenario.output;
        let window_samples = match scenario.decision.rule {
            rampguard_detect::RuleKind::MovingAverage | rampguard_detect::RuleKind::Persistence => {
                scenario.decision.window_s / clock.loop_dt
            }
            _ => 0.0,
        };
        Work {
            plant_cell_updates: plant_cells * plant_steps,
            detector_cell_updates,
            samples: t_end / o.dt + 1.0,
            // the recorder keeps every `stride`-th plant cell, `stride = max(1, round(fields_dx/dx))`
            field_values: (t_end / o.fields_dt + 1.0)
                * (plant_cells / (o.fields_dx / n.dx).round().max(1.0)).ceil(),
            window_samples,
            loop_dt: clock.loop_dt,
        }
    }

    /// All cell updates, plant and detector.
    pub fn cell_updates(&self) -> f64 {
        self.plant_cell_updates + self.detector_cell_updates
    }

    /// The counts above `limits`, each naming the field that drives it and the limit to raise.
    pub fn check(&self, scenario: &Scenario, limits: &LimitsSettings) -> Vec<FieldError> {
        let mut errors = Vec::new();
        if !(self.cell_updates() <= limits.cell_updates) {
            let (path, value) = if self.detector_cell_updates > self.plant_cell_updates {
                match scenario.detector.kind {
                    DetectorKind::Backstepping => (
                        "detector.dx",
                        scenario.detector.resolved_dx(scenario.numerics.dx),
                    ),
                    DetectorKind::Nonlinear => {
                        ("detector.nonlinear.dx", scenario.detector.nonlinear.dx)
                    }
                }
            } else {
                ("numerics.dx", scenario.numerics.dx)
            };
            errors.push(FieldError::new(
                path,
                num(value),
                format!(
                    "asks for {:.3e} cell updates over numerics.t_end = {} s ({:.3e} plant, \
                     {:.3e} detector), more than limits.cell_updates = {:e}; coarsen the grid, \
                     shorten the run or raise the limit",
                    self.cell_updates(),
                    num(scenario.numerics.t_end),
                    self.plant_cell_updates,
                    self.detector_cell_updates,
                    limits.cell_updates
                ),
            ));
        }
        if !(self.samples <= limits.samples) {
            errors.push(FieldError::new(
                "output.dt",
                num(scenario.output.dt),
                format!(
                    "asks for {:.3e} time-series rows over numerics.t_end = {} s, more than \
                     limits.samples = {:e}",
                    self.samples,
                    num(scenario.numerics.t_end),
                    limits.samples
                ),
            ));
        }
        if !(self.field_values <= limits.field_values) {
            errors.push(FieldError::new(
                "output.fields_dt",
                num(scenario.output.fields_dt),
                format!(
                    "with output.fields_dx = {} m asks for {:.3e} field values, more than \
                     limits.field_values = {:e}",
                    num(scenario.output.fields_dx),
                    self.field_values,
                    limits.field_values
                ),
            ));
        }
        if !(self.window_samples <= limits.window_samples) {
            errors.push(FieldError::new(
                "decision.window_s",
                num(scenario.decision.window_s),
                format!(
                    "holds {:.3e} samples of {} s, more than limits.window_samples = {:e}",
                    self.window_samples,
                    num(self.loop_dt),
                    limits.window_samples
                ),
            ));
        }
        errors
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn work(sets: &[&str]) -> (Scenario, Work) {
        let sets: Vec<String> = sets.iter().map(ToString::to_string).collect();
        let sc = Scenario::load_with_overrides("fdi", &sets).unwrap();
        let clock = Clock::of(&sc).unwrap();
        let w = Work::of(&sc, &clock);
        (sc, w)
    }

    #[test]
    fn plant_work_is_cells_times_steps() {
        // dx = 10 m on 1000 m: 100 cells; the clock's steps, no substeps
        let (sc, w) = work(&["numerics.dx=10"]);
        let clock = Clock::of(&sc).unwrap();
        assert_eq!(
            w.plant_cell_updates.to_bits(),
            (100.0 * clock.steps as f64).to_bits()
        );
        // 600 s every 1 s: 601 rows; every 5 s on 100 columns of 10 m: 121 x 100 values
        assert_eq!(w.samples.to_bits(), 601.0f64.to_bits());
        assert_eq!(w.field_values.to_bits(), (121.0f64 * 100.0).to_bits());
        assert!(w.check(&sc, &LimitsSettings::default()).is_empty());
    }

    #[test]
    fn a_detector_grid_too_fine_is_named() {
        let (sc, w) = work(&["detector.dx=0.01"]);
        let e = w.check(&sc, &LimitsSettings::default());
        assert_eq!(e.len(), 1, "{e:?}");
        assert_eq!(e[0].path, "detector.dx");
        assert!(e[0].rule.contains("limits.cell_updates"), "{}", e[0].rule);
    }
}

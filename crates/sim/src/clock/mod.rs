//! The one place that derives a run's clock from its scenario: the plant's fixed step, the
//! loop's sample period, the number of loop steps, and the substeps a sample period needs.
//!
//! - **Plant step** (`numerics.dt`, else the smaller of two CFL steps):
//!   `dt_eq = cfl dx / (1.25 max_j |lambda|_j)` over the modes' equilibrium wave speeds
//!   (`lambda1 = v* - gamma p*`, `lambda2 = v*`, margin 1.25), and
//!   `dt_bound = cfl dx / (max(1, gamma) (max_j v_f,j + half_width))`, a bound on every ARZ wave
//!   speed of the modes' diagrams (`|lambda| <= max(1, gamma) w`, `w <= v_f`). The equilibrium
//!   speeds alone do not do: a meter that holds traffic back leaves free flow upstream, measured
//!   at 28 m/s in case II (`v_f = 32 + 2.5`), so a step from the equilibria needed substeps on
//!   half the steps (docs/DEVIATIONS.md, 10). Should the state still outrun it, the plant redoes
//!   the step as substeps (`numerics.max_substeps`). Both are capped at
//!   `dt_relax = segment.tau / 2`, the explicit relaxation's limit
//!   ([`rampguard_model::relaxation_dt_limit`]); an explicit `numerics.dt` above it is refused.
//! - **Loop period**: `numerics.sample_dt`, else the plant step.
//! - **Steps**: `ceil(t_end/dt - 1e-9)`, at least 1; the loop samples `t_k = k dt` for
//!   `k = 0..=steps`.
//! - **Substeps a sample needs** (with `sample_dt`): `ceil(1.05 sample_dt / dt_plant)`, the
//!   plant's 5 % margin at the worst wave speed.

mod work;

pub use work::{LimitsSettings, MAX_LIMIT, Work};

use rampguard_model::field::{FieldError, num};
use rampguard_model::{ModeConstants, TrafficMode, relaxation_dt_limit};

use crate::Scenario;

/// Safety factor on the equilibrium wave speeds when estimating the time step.
pub const WAVE_SPEED_MARGIN: f64 = 1.25;
/// Largest number of grid cells `segment.length / dx` accepted (plant and detectors).
pub const MAX_CELLS: f64 = 1e5;
/// Largest number of time steps `t_end / dt` accepted.
pub const MAX_STEPS: f64 = 1e7;

/// A run's clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clock {
    /// The plant's CFL step `dt` \[s\] (what the plant is built with).
    pub plant_dt: f64,
    /// The loop's sample period \[s\] (`sample_dt`, else `plant_dt`).
    pub loop_dt: f64,
    /// Loop steps of the run: samples at `k loop_dt`, `k = 0..=steps`.
    pub steps: usize,
    /// With `sample_dt`: the plant substeps a sample needs at the worst wave speed.
    pub substeps_needed: Option<u64>,
}

/// The largest equilibrium wave speed `max(|lambda1|, |lambda2|)` of a mode.
pub fn max_wave_speed(c: &ModeConstants) -> f64 {
    c.lambda1.abs().max(c.lambda2.abs())
}

impl Clock {
    /// The clock of `scenario`, whose segment, modes and numerics have passed their own
    /// checks; errors name `numerics.dt`, `numerics.t_end` or `numerics.max_substeps`.
    pub fn of(scenario: &Scenario) -> Result<Clock, Vec<FieldError>> {
        let n = &scenario.numerics;
        let seg = &scenario.segment;
        let consts: Vec<ModeConstants> = scenario
            .modes
            .iter()
            .map(|m: &TrafficMode| m.constants(seg, 0.0))
            .collect::<Result<_, _>>()
            .map_err(|e| match e {
                rampguard_model::ModelError::Invalid(f) => vec![f],
            })?;
        let speed = consts.iter().map(max_wave_speed).fold(0.0, f64::max);
        let dt_cfl = n.cfl * n.dx / speed;
        let mut errors = Vec::new();
        let dt_relax = relaxation_dt_limit(seg.tau);
        let plant_dt = match n.dt {
            Some(dt) if dt > dt_cfl => {
                errors.push(FieldError::new(
                    "numerics.dt",
                    num(dt),
                    format!(
                        "exceeds the CFL limit cfl*dx/max|lambda| = {} s at the modes' equilibria",
                        num(dt_cfl)
                    ),
                ));
                dt
            }
            Some(dt) if dt > dt_relax => {
                errors.push(FieldError::new(
                    "numerics.dt",
                    num(dt),
                    format!(
                        "exceeds segment.tau/2 = {} s, the explicit relaxation's step limit",
                        num(dt_relax)
                    ),
                ));
                dt
            }
            Some(dt) => dt,
            None => {
                let est = dt_cfl / WAVE_SPEED_MARGIN;
                let hw = scenario.uncertainty.v_f_half_width();
                let v_max = scenario
                    .modes
                    .iter()
                    .map(|m| m.v_f + hw)
                    .fold(0.0, f64::max);
                let bound = n.cfl * n.dx / (seg.gamma.max(1.0) * v_max);
                let cfl = if bound.is_finite() && bound > 0.0 {
                    est.min(bound)
                } else {
                    est
                };
                cfl.min(dt_relax)
            }
        };
        if !(plant_dt.is_finite() && plant_dt > 0.0) {
            errors.push(FieldError::new(
                "numerics.cfl",
                num(n.cfl),
                format!("with numerics.dx = {} gives no finite time step", num(n.dx)),
            ));
            return Err(errors);
        }
        let loop_dt = n.sample_dt.unwrap_or(plant_dt);
        let steps_f = n.t_end / loop_dt;
        if !(steps_f <= MAX_STEPS) {
            errors.push(FieldError::new(
                "numerics.t_end",
                num(n.t_end),
                format!(
                    "needs {steps_f:.3e} time steps of {} s (numerics.sample_dt, numerics.dt or \
                     cfl*dx/(1.25 max|lambda|)), more than {MAX_STEPS:e}",
                    num(loop_dt)
                ),
            ));
        }
        let substeps_needed = n
            .sample_dt
            .map(|ts| (1.05 * ts / plant_dt).ceil().max(1.0) as u64);
        if let Some(m) = substeps_needed
            && m > u64::from(n.max_substeps)
        {
            errors.push(FieldError::new(
                "numerics.max_substeps",
                n.max_substeps.to_string(),
                format!(
                    "must be >= {m}: numerics.sample_dt = {} s needs up to {m} plant steps at the \
                     worst wave speed (dx = {} m)",
                    num(loop_dt),
                    n.dx
                ),
            ));
        }
        if !errors.is_empty() {
            return Err(errors);
        }
        Ok(Clock {
            plant_dt,
            loop_dt,
            steps: (steps_f - 1e-9).ceil().max(1.0) as usize,
            substeps_needed,
        })
    }

    /// The time of loop step `k` \[s\].
    pub fn time(&self, k: usize) -> f64 {
        k as f64 * self.loop_dt
    }
}

//! The settings that belong to the simulation itself: the true traffic mode over time
//! (`[schedule]`), the initial state (`[initial]`), grid and time stepping (`[numerics]`) and the
//! sampling of the outputs (`[output]`). Each has its defaults and one `validate(prefix)`; the
//! rules that relate two sections (a change before `t_end`, a cell size against the segment) are
//! in [`super::validate`].

use rampguard_model::field::{Checks, FieldError, num};
use rampguard_model::{Order, StepSettings};
use serde::{Deserialize, Serialize};

/// `[schedule]`: the true traffic mode over time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScheduleSettings {
    /// 1-based id of the mode the run starts in; `q_s` and the initial state follow it
    /// (default 1).
    pub initial_mode: u32,
    /// Mode changes, strictly increasing in time, all before `numerics.t_end` (default none).
    pub changes: Vec<ModeChange>,
}

impl Default for ScheduleSettings {
    fn default() -> Self {
        Self {
            initial_mode: 1,
            changes: Vec::new(),
        }
    }
}

impl ScheduleSettings {
    /// The mode id active at time `t` (the last change at or before `t`).
    pub fn mode_at(&self, t: f64) -> u32 {
        self.changes
            .iter()
            .take_while(|c| c.t <= t)
            .last()
            .map_or(self.initial_mode, |c| c.mode)
    }
}

/// One entry of `schedule.changes`: at time `t` the traffic switches to `mode`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModeChange {
    /// Time of the change \[s\].
    pub t: f64,
    /// 1-based id of the new mode.
    pub mode: u32,
}

/// `[initial]`: `q = q*(1 + a sin(2 pi x/L))`, `v = v*(1 + a cos(2 pi x/L))` about the initial
/// mode's equilibrium.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InitialSettings {
    /// Relative amplitude `a`, `0 <= a < 1` (default 0.02); the initial density
    /// `q/v <= rho* (1 + a)/(1 - a)` must stay below the inlet cap.
    pub perturbation: f64,
}

impl Default for InitialSettings {
    fn default() -> Self {
        Self { perturbation: 0.02 }
    }
}

impl InitialSettings {
    /// `0 <= perturbation < 1`, named `{prefix}.perturbation`.
    pub fn validate(&self, prefix: &str) -> Vec<FieldError> {
        let mut c = Checks::new(prefix);
        c.fraction("perturbation", self.perturbation);
        c.into_errors()
    }
}

/// Which plant model the run integrates: the nonlinear ARZ finite-volume plant, the only one the
/// loop runs (the linearized `(W, V)` plant of `rampguard_model::linear` is a test truth for
/// the detectors and the stability analysis, not a simulator of the closed loop with queue,
/// cap and sensors, so the schema does not offer it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlantKind {
    /// The nonlinear ARZ finite-volume plant (default).
    #[default]
    Arz,
}

/// Longest run accepted \[s\] (a day).
pub const MAX_T_END: f64 = 86_400.0;

/// `[numerics]`: grid, time step and scheme of the run. This is not a twin of the plant's
/// [`StepSettings`]: it also carries the run's length, grid and clock, from which
/// [`crate::clock`] derives the steps ([`NumericsSettings::step_settings`] gives the plant's part).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NumericsSettings {
    /// Final time \[s\] (default 600), at most a day.
    pub t_end: f64,
    /// Cell size \[m\] (default 2.5).
    pub dx: f64,
    /// Spatial order, 1 or 2 (default 2: MUSCL, advanced in time by `scheme`).
    pub order: u32,
    /// Time integration of the second-order scheme: `hancock` (MUSCL-Hancock, one flux
    /// evaluation per step; default) or `rk2` (SSP-RK2); ignored at order 1.
    pub scheme: rampguard_model::SecondOrderScheme,
    /// CFL number in `(0, 1]` (default 0.9).
    pub cfl: f64,
    /// Fixed time step \[s\]; absent = from `cfl` (default: absent).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dt: Option<f64>,
    /// Sample period of the loop \[s\]: the sensor, the supervisor, the meter (zero-order hold) and
    /// the detectors act every `sample_dt`, whatever the grid; the plant takes as many CFL steps
    /// as its current wave speeds need in between (`max_substeps`). Absent (default): the loop
    /// runs at the plant's CFL step, which depends on `dx`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sample_dt: Option<f64>,
    /// Inlet density cap as a fraction of `rho_max`, in `(0, 1]` (default 0.98).
    pub rho_cap_fraction: f64,
    /// Plant model (default `arz`).
    pub plant: PlantKind,
    /// Most plant substeps per loop step when the traffic outruns the CFL limit of `dt` (an
    /// emptying road), in `[1, 1024]`; 1 makes that a numerical breakdown (default 32).
    pub max_substeps: u32,
    /// Inlet boundary condition: `characteristic` (default) or `lebacque` (demand-supply).
    pub inlet: rampguard_model::InletKind,
}

impl Default for NumericsSettings {
    fn default() -> Self {
        Self {
            t_end: 600.0,
            dx: 2.5,
            order: 2,
            scheme: rampguard_model::SecondOrderScheme::Hancock,
            cfl: 0.9,
            dt: None,
            sample_dt: None,
            rho_cap_fraction: 0.98,
            plant: PlantKind::Arz,
            max_substeps: 32,
            inlet: rampguard_model::InletKind::Characteristic,
        }
    }
}

impl NumericsSettings {
    /// The scheme order.
    pub fn scheme_order(&self) -> Order {
        if self.order == 1 {
            Order::First
        } else {
            Order::Second
        }
    }

    /// The plant's step settings.
    pub fn step_settings(&self) -> StepSettings {
        StepSettings {
            order: self.scheme_order(),
            scheme: self.scheme,
            cfl: self.cfl,
            rho_cap_fraction: self.rho_cap_fraction,
            max_substeps: self.max_substeps,
            inlet: self.inlet,
        }
    }

    /// The section's own rules, named `{prefix}.t_end`, ...: `0 < t_end <= 86400 s`, `dx > 0`,
    /// order 1 or 2, `0.05 <= cfl <= 1`, `dt > 0`, `sample_dt > 0` and not with `dt`,
    /// `0.5 <= rho_cap_fraction <= 1`, `1 <= max_substeps <= 1024`. The grid against the segment
    /// and the clock are [`super::validate`]'s and [`crate::clock`]'s.
    pub fn validate(&self, prefix: &str) -> Vec<FieldError> {
        let mut c = Checks::new(prefix);
        c.above_within("t_end", self.t_end, 0.0, MAX_T_END);
        c.positive("dx", self.dx);
        if self.order != 1 && self.order != 2 {
            c.err("order", self.order.to_string(), "must be 1 or 2");
        }
        if c.positive("cfl", self.cfl) {
            if self.cfl > 1.0 {
                c.err("cfl", num(self.cfl), "must be <= 1");
            } else if self.cfl < 0.05 {
                c.err(
                    "cfl",
                    num(self.cfl),
                    "must be >= 0.05 (smaller steps buy nothing)",
                );
            }
        }
        if let Some(dt) = self.dt {
            c.positive("dt", dt);
        }
        if let Some(ts) = self.sample_dt
            && c.positive("sample_dt", ts)
            && self.dt.is_some()
        {
            c.err(
                "sample_dt",
                num(ts),
                format!(
                    "cannot be combined with {}: give the loop's sample period or the plant's \
                     fixed step, not both",
                    c.path("dt")
                ),
            );
        }
        c.within("rho_cap_fraction", self.rho_cap_fraction, 0.5, 1.0);
        if !(1..=1024).contains(&self.max_substeps) {
            c.err(
                "max_substeps",
                self.max_substeps.to_string(),
                "must be in [1, 1024]",
            );
        }
        c.into_errors()
    }
}

/// `[output]`: sampling of the recorded signals and fields.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OutputSettings {
    /// Time-series sampling interval \[s\] (default 1).
    pub dt: f64,
    /// Space-time field sampling interval \[s\] (default 5).
    pub fields_dt: f64,
    /// Space-time field spacing \[m\] (default 10).
    pub fields_dx: f64,
}

impl Default for OutputSettings {
    fn default() -> Self {
        Self {
            dt: 1.0,
            fields_dt: 5.0,
            fields_dx: 10.0,
        }
    }
}

impl OutputSettings {
    /// Every interval finite and `> 0`, named `{prefix}.dt`, ... (how many samples that makes is
    /// bounded by [`crate::clock`]'s work estimate).
    pub fn validate(&self, prefix: &str) -> Vec<FieldError> {
        let mut c = Checks::new(prefix);
        c.positive("dt", self.dt);
        c.positive("fields_dt", self.fields_dt);
        c.positive("fields_dx", self.fields_dx);
        c.into_errors()
    }
}

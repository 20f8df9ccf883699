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
use rampguard_model::field::{FieldError, num};

use super::Clock;
use crate::Scenario;
use crate::scenario::LimitsSettings;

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

    /// The counts above `limits`, each naming the field that drives it (`blame`) and the
    /// limit to raise.
    pub fn check(&self, scenario: &Scenario, limits: &LimitsSettings) -> Vec<FieldError> {
        let mut errors = Vec::new();
        if !(self.cell_updates() <= limits.cell_updates) {
            let (path, value) = blame(scenario, Work::cell_updates, &cell_update_fields(scenario));
            errors.push(FieldError::new(
                path,
                value,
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
            let (path, value) = blame(scenario, |w| w.samples, &[OUTPUT_DT, T_END]);
            errors.push(FieldError::new(
                path,
                value,
                format!(
                    "asks for {:.3e} time-series rows (numerics.t_end = {} s every output.dt = \
                     {} s), more than limits.samples = {:e}",
                    self.samples,
                    num(scenario.numerics.t_end),
                    num(scenario.output.dt),
                    limits.samples
                ),
            ));
        }
        if !(self.field_values <= limits.field_values) {
            let (path, value) = blame(
                scenario,
                |w| w.field_values,
                &[FIELDS_DT, FIELDS_DX, NUMERICS_DX, T_END],
            );
            errors.push(FieldError::new(
                path,
                value,
                format!(
                    "asks for {:.3e} field values (output.fields_dt = {} s, output.fields_dx = \
                     {} m), more than limits.field_values = {:e}",
                    self.field_values,
                    num(scenario.output.fields_dt),
                    num(scenario.output.fields_dx),
                    limits.field_values
                ),
            ));
        }
        if !(self.window_samples <= limits.window_samples) {
            let (path, value) = blame(
                scenario,
                |w| w.window_samples,
                &[WINDOW_S, NUMERICS_DX, NUMERICS_DT, SAMPLE_DT],
            );
            errors.push(FieldError::new(
                path,
                value,
                format!(
                    "holds {:.3e} samples of {} s (decision.window_s = {} s), more than \
                     limits.window_samples = {:e}",
                    self.window_samples,
                    num(self.loop_dt),
                    num(scenario.decision.window_s),
                    limits.window_samples
                ),
            ));
        }
        errors
    }
}

/// A field a work count depends on: its path, its value as text, and how to put it back to
/// its default.
#[derive(Clone, Copy)]
pub struct Driver {
    path: &'static str,
    value: fn(&Scenario) -> String,
    reset: fn(&mut Scenario),
}

/// A value as error text: a float as its shortest round-trip text (`1e-300`), an integer as
/// it is, an absent option as `(absent)`.
trait Text {
    fn text(&self) -> String;
}

impl Text for f64 {
    fn text(&self) -> String {
        num(*self)
    }
}

impl Text for u32 {
    fn text(&self) -> String {
        self.to_string()
    }
}

impl Text for Option<f64> {
    fn text(&self) -> String {
        self.map_or_else(|| "(absent)".to_string(), num)
    }
}

/// The [`Driver`] of the scenario field at `path` (`$($f).+` its Rust path), reset to the
/// default scenario's value.
macro_rules! driver {
    ($path:expr, $($f:ident).+) => {
        Driver {
            path: $path,
            value: |s| Text::text(&s.$($f).+),
            reset: |s| s.$($f).+ = Scenario::default().$($f).+,
        }
    };
}

const T_END: Driver = driver!("numerics.t_end", numerics.t_end);
const NUMERICS_DX: Driver = driver!("numerics.dx", numerics.dx);
const NUMERICS_CFL: Driver = driver!("numerics.cfl", numerics.cfl);
const NUMERICS_DT: Driver = driver!("numerics.dt", numerics.dt);
const SAMPLE_DT: Driver = driver!("numerics.sample_dt", numerics.sample_dt);
const OUTPUT_DT: Driver = driver!("output.dt", output.dt);
const FIELDS_DT: Driver = driver!("output.fields_dt", output.fields_dt);
const FIELDS_DX: Driver = driver!("output.fields_dx", output.fields_dx);
const WINDOW_S: Driver = driver!("decision.window_s", decision.window_s);

/// A `[detector.nonlinear]` field that the bank's work depends on.
macro_rules! nonlinear {
    ($field:ident) => {
        driver!(
            concat!("detector.nonlinear.", stringify!($field)),
            detector.nonlinear.$field
        )
    };
}

/// The fields the cell updates of `scenario` depend on: the plant's clock and grid, then the
/// detector's own grid and, for the nonlinear bank, its copies and step.
fn cell_update_fields(scenario: &Scenario) -> Vec<Driver> {
    let mut v = vec![NUMERICS_DX, T_END, NUMERICS_CFL, NUMERICS_DT, SAMPLE_DT];
    match scenario.detector.kind {
        DetectorKind::Backstepping => v.push(driver!("detector.dx", detector.dx)),
        DetectorKind::Nonlinear => v.extend([
            nonlinear!(dx),
            nonlinear!(cfl),
            nonlinear!(vf_half_width),
            nonlinear!(vf_points),
            nonlinear!(variants),
            nonlinear!(fork_every_s),
            nonlinear!(fork_max_age_s),
        ]),
    }
    v
}

/// The field among `fields` that drives `count` of `scenario` the most: the one whose return to
/// its default lowers the count by the largest factor (the first listed on a tie). When none
/// lowers it (the limit was set below what the defaults need), the first listed.
pub fn blame(
    scenario: &Scenario,
    count: fn(&Work) -> f64,
    fields: &[Driver],
) -> (&'static str, String) {
    let of = |s: &Scenario| Clock::of(s).ok().map(|c| count(&Work::of(s, &c)));
    let Some(now) = of(scenario) else {
        return (fields[0].path, (fields[0].value)(scenario));
    };
    let mut best: Option<(f64, &Driver)> = None;
    for f in fields {
        let mut s = scenario.clone();
        (f.reset)(&mut s);
        let Some(w) = of(&s) else { continue };
        let factor = now / w;
        if factor > 1.0 && best.is_none_or(|(b, _)| factor > b) {
            best = Some((factor, f));
        }
    }
    match best {
        Some((_, f)) => (f.path, (f.value)(scenario)),
        None => (fields[0].path, (fields[0].value)(scenario)),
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
    fn the_field_that_drives_the_work_is_named() {
        for (set, path) in [
            ("detector.nonlinear.cfl=1e-300", "detector.nonlinear.cfl"),
            ("detector.nonlinear.dx=1e-3", "detector.nonlinear.dx"),
            (
                "detector.nonlinear.fork_every_s=1e-9",
                "detector.nonlinear.fork_every_s",
            ),
            (
                "detector.nonlinear.fork_max_age_s=1e12",
                "detector.nonlinear.fork_max_age_s",
            ),
            (
                "detector.nonlinear.vf_half_width=1e12",
                "detector.nonlinear.vf_half_width",
            ),
            ("numerics.t_end=86400", "numerics.t_end"),
        ] {
            let sets = vec!["detector.kind=\"nonlinear\"".to_string(), set.to_string()];
            let sc = Scenario::load_with_overrides("fdi", &sets).unwrap();
            let clock = Clock::of(&sc).unwrap();
            let limits = LimitsSettings {
                cell_updates: 1e9,
                ..LimitsSettings::default()
            };
            let e = Work::of(&sc, &clock).check(&sc, &limits);
            assert_eq!(e.len(), 1, "{set}: {e:?}");
            assert_eq!(e[0].path, path, "{set}: {}", e[0]);
        }
        // output rows: output.dt, not the run's length
        let (sc, w) = work(&["output.dt=1e-6"]);
        let e = w.check(&sc, &LimitsSettings::default());
        assert_eq!(e[0].path, "output.dt", "{e:?}");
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

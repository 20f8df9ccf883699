//! Validation of a whole scenario: each component's own `validate(prefix)`, then the rules that
//! relate two sections (one module per section, in the order [`Scenario::validate_with`] lists),
//! then the clock ([`crate::clock::Clock::of`]). Every problem is reported
//! at once; a field whose own check fails is not used in the rules that depend on it, so one bad
//! value yields one error wherever possible. The stability of the ramp gains (an expensive root
//! search) is checked after these cheap rules pass ([`crate::prepare()`]).

mod attack;
mod control;
mod decision;
mod demand;
mod detector;
mod initial;
mod modes;
mod numerics;
mod output;
mod plant;
mod schedule;
mod sensors;
mod uncertainty;

use rampguard_model::field::{FieldError, num};
use rampguard_model::{Grid, ModeConstants};

use crate::clock::{Clock, MAX_CELLS, Work};
use crate::scenario::{Scenario, Warning};

/// Tolerance on `|V(rho*) - v*|` below which a mode counts as an equilibrium [m/s].
pub const EQUILIBRIUM_TOLERANCE: f64 = 1e-9;

/// Fewest cells of an ARZ grid: `rampguard_model::ArzPlant::new` refuses fewer.
pub(crate) const ARZ_MIN_CELLS: usize = 4;

/// Largest mainline demand accepted, as a multiple of the mode's capacity.
pub const MAX_DEMAND_OVER_CAPACITY: f64 = 1.5;

#[derive(Default)]
struct Problems {
    errors: Vec<FieldError>,
    warnings: Vec<Warning>,
}

impl Problems {
    /// Adds a component's problems; true when there were none.
    fn add(&mut self, errors: Vec<FieldError>) -> bool {
        let ok = errors.is_empty();
        self.errors.extend(errors);
        ok
    }

    fn err(&mut self, path: impl Into<String>, value: impl Into<String>, rule: impl Into<String>) {
        self.errors.push(FieldError::new(path, value, rule));
    }

    fn warn(&mut self, path: impl Into<String>, message: impl Into<String>) {
        self.warnings.push(Warning {
            path: path.into(),
            message: message.into(),
        });
    }
}

/// The capacity `max_rho rho V(rho)` of a mode's diagram with `gamma`:
/// `rho_c = rho_m (1 + gamma)^(-1/gamma)`, `q_c = rho_c v_f (1 - (rho_c/rho_m)^gamma)`.
fn capacity(v_f: f64, rho_max: f64, gamma: f64) -> f64 {
    let rho_c = rho_max * (1.0 + gamma).powf(-1.0 / gamma);
    rho_c * v_f * (1.0 - (rho_c / rho_max).powf(gamma))
}

/// What the rules of one section established for those of the next (a field whose own check
/// failed is not used by the rules that depend on it, so one bad value yields one error).
#[derive(Default)]
struct Facts {
    length_ok: bool,
    rho_max_ok: bool,
    seg_ok: bool,
    /// Each mode's constants at its nominal `v_f` (`None` where the mode is invalid).
    constants: Vec<Option<ModeConstants>>,
    /// `numerics.t_end` when valid.
    t_end: Option<f64>,
    dx_ok: bool,
    numerics_ok: bool,
    hw_in_range: bool,
    mainline_ok: bool,
    /// `[plant]` resolves into a road (the clock reads it).
    plant_ok: bool,
    /// The clock, once everything it reads is valid.
    clock: Option<Clock>,
}

impl Facts {
    fn modes_ok(&self) -> bool {
        !self.constants.is_empty() && self.constants.iter().all(Option::is_some)
    }
    fn is_mode_id(&self, id: u32) -> bool {
        (1..=self.constants.len() as u32).contains(&id)
    }
    fn id_rule(&self) -> String {
        format!("must be a mode id (1..={})", self.constants.len())
    }
}

impl Scenario {
    /// Checks every rule but the gains' stability; returns all violations at once, or the
    /// warnings.
    pub fn validate(&self) -> Result<Vec<Warning>, Vec<FieldError>> {
        self.validate_with(None)
    }

    /// [`Scenario::validate`], and with `k_crit` (each mode's critical gain at its worst `v_f`,
    /// [`crate::critical_gains`]) the gains against it: `k >= k_crit` is an error on
    /// `control.gains[i]`, or a warning when `control.allow_unstable` is set.
    ///
    /// The sections in order, each with its own rules and those that relate it to the sections
    /// before it (one file each): the segment and the modes, numerics, the schedule, control and
    /// the supervisor, uncertainty, `[plant]`, the clock (the road's), the demand against
    /// capacity, `[demand]`, the initial state, output, the attack, the sensors, the detector, the decision
    /// rule, then the work asked for against `[limits]`.
    pub fn validate_with(
        &self,
        k_crit: Option<&[Option<f64>]>,
    ) -> Result<Vec<Warning>, Vec<FieldError>> {
        let mut p = Problems::default();
        let mut f = Facts::default();
        modes::check(self, &mut p, &mut f);
        numerics::check(self, &mut p, &mut f);
        schedule::check(self, &mut p, &f);
        control::check(self, &mut p, &f, k_crit);
        uncertainty::check(self, &mut p, &mut f);
        plant::check(self, &mut p, &mut f);
        if f.numerics_ok && f.dx_ok && f.modes_ok() && f.seg_ok && f.hw_in_range && f.plant_ok {
            match Clock::of(self) {
                Ok(c) => f.clock = Some(c),
                Err(e) => p.errors.extend(e),
            }
        }
        uncertainty::check_demand(self, &mut p, &f);
        demand::check(self, &mut p, &f);
        initial::check(self, &mut p, &f);
        output::check(self, &mut p, &f);
        attack::check(self, &mut p, &f);
        sensors::check(self, &mut p, &f);
        detector::check(self, &mut p, &f);
        decision::check(self, &mut p, &f);

        // the work asked for, bounded before any work starts (once everything it reads is valid)
        let limits_ok = p.add(self.limits.validate("limits"));
        if limits_ok
            && p.errors.is_empty()
            && let Some(c) = &f.clock
        {
            p.errors.extend(Work::of(self, c).check(self, &self.limits));
        }

        if p.errors.is_empty() {
            Ok(p.warnings)
        } else {
            Err(p.errors)
        }
    }
}

/// Cell size `dx` (already finite > 0) against the segment: `dx <= L`, `L/dx <= 1e5`, and at
/// least `min_cells` cells of the grid it gives ([`Grid::with_dx`]: `round(L/dx)`; an ARZ
/// grid, the plant's or the nonlinear bank's, needs 4).
fn check_grid(p: &mut Problems, path: &str, dx: f64, length: f64, min_cells: usize) -> bool {
    if dx > length {
        p.err(
            path,
            num(dx),
            format!("must be <= segment.length = {}", num(length)),
        );
        return false;
    }
    let cells = length / dx;
    if !(cells <= MAX_CELLS) {
        p.err(
            path,
            num(dx),
            format!("gives {cells:.3e} cells (segment.length / dx), more than {MAX_CELLS:e}"),
        );
        return false;
    }
    let n = Grid::with_dx(length, dx).n;
    if n < min_cells {
        p.err(
            path,
            num(dx),
            format!(
                "gives {n} cells (round(segment.length / dx)), fewer than the {min_cells} the \
                 model needs: at most {} m",
                num(length / (min_cells as f64 - 0.5))
            ),
        );
        return false;
    }
    true
}

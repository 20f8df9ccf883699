//! Validation of a whole scenario: each component's own `validate(prefix)`, then the rules that
//! relate two sections, then the clock ([`crate::clock::Clock::of`]). Every problem is reported
//! at once; a field whose own check fails is not used in the rules that depend on it, so one bad
//! value yields one error wherever possible. The stability of the ramp gains (an expensive root
//! search) is checked after these cheap rules pass ([`crate::prepare`]).

use rampguard_control::AttackKind;
use rampguard_detect::DetectorKind;
use rampguard_model::field::{FieldError, join, num};
use rampguard_model::{Grid, ModeConstants, ModelError, Quantity};

use super::{Scenario, Warning};
use crate::clock::{Clock, MAX_CELLS, Work};

/// Tolerance on `|V(rho*) - v*|` below which a mode counts as an equilibrium [m/s].
pub const EQUILIBRIUM_TOLERANCE: f64 = 1e-9;

/// Fewest cells of an ARZ grid: `rampguard_model::ArzPlant::new` refuses fewer.
const ARZ_MIN_CELLS: usize = 4;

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

impl Scenario {
    /// Checks every rule but the gains' stability; returns all violations at once, or the
    /// warnings.
    pub fn validate(&self) -> Result<Vec<Warning>, Vec<FieldError>> {
        self.validate_with(None)
    }

    /// [`Scenario::validate`], and with `k_crit` (each mode's critical gain at its worst `v_f`,
    /// [`crate::critical_gains`]) the gains against it: `k >= k_crit` is an error on
    /// `control.gains[i]`, or a warning when `control.allow_unstable` is set.
    pub fn validate_with(
        &self,
        k_crit: Option<&[Option<f64>]>,
    ) -> Result<Vec<Warning>, Vec<FieldError>> {
        let mut p = Problems::default();
        p.errors.extend(super::plain_name_error("name", &self.name));
        let seg_errors = self.segment.validate("segment");
        let length_ok = !seg_errors.iter().any(|e| e.path == "segment.length");
        let rho_max_ok = !seg_errors.iter().any(|e| e.path == "segment.rho_max");
        let seg_ok = p.add(seg_errors);
        let length = self.segment.length;

        // --- modes
        let m = self.modes.len();
        if m == 0 {
            p.err("modes", "[]", "must list at least one mode");
        }
        let mut constants: Vec<Option<ModeConstants>> = vec![None; m];
        for (i, mode) in self.modes.iter().enumerate() {
            let prefix = format!("modes[{i}]");
            let expected = i as u32 + 1;
            if mode.id != expected {
                let rule = match self.modes[..i].iter().position(|o| o.id == mode.id) {
                    Some(j) => format!("duplicates modes[{j}].id (mode ids must be unique)"),
                    None => format!(
                        "must be {expected}: modes are listed sorted by id, with ids exactly 1..={m}"
                    ),
                };
                p.err(join(&prefix, "id"), mode.id.to_string(), rule);
            }
            // the mode's own rules need only rho_max of the segment
            let mut seg = self.segment;
            if !rho_max_ok {
                seg.rho_max = f64::INFINITY;
            }
            if !p.add(mode.validate(&prefix, &seg)) || !seg_ok {
                continue;
            }
            let mut model_mode = mode.clone();
            model_mode.id = expected; // names errors by position
            match model_mode.constants(&self.segment, 0.0) {
                Ok(k) => {
                    if k.equilibrium_gap.abs() > EQUILIBRIUM_TOLERANCE {
                        p.warn(
                            join(&prefix, "v_star"),
                            format!(
                                "v_star = {} is not the equilibrium V(rho_star) = {} (gap {:.3e} m/s): \
                                 the uniform state (rho_star, v_star) is not a steady state of the plant",
                                num(k.v_star),
                                num(k.v_star + k.equilibrium_gap),
                                k.equilibrium_gap
                            ),
                        );
                    }
                    if !k.is_congested() {
                        p.warn(
                            prefix.clone(),
                            format!(
                                "not congested (lambda1 = {} >= 0): the detector design assumes \
                                 lambda1 < 0 < lambda2",
                                num(k.lambda1)
                            ),
                        );
                    }
                    let finite = [k.v_star, k.p_star, k.h, k.l, k.c, k.lambda1]
                        .iter()
                        .all(|x| x.is_finite());
                    let cap = capacity(k.v_f, self.segment.rho_max, self.segment.gamma);
                    if finite && k.q_star > cap {
                        p.err(
                            join(&prefix, "v_f"),
                            num(mode.v_f),
                            format!(
                                "gives a capacity of {} veh/s, below the mode's q* = rho* v* = {} veh/s",
                                num(cap),
                                num(k.q_star)
                            ),
                        );
                    } else if finite {
                        constants[i] = Some(k);
                    } else {
                        p.err(
                            join(&prefix, "v_f"),
                            num(mode.v_f),
                            "gives non-finite linearization constants",
                        );
                    }
                }
                Err(ModelError::Invalid(e)) => p.errors.push(e),
            }
        }
        let modes_ok = m > 0 && constants.iter().all(Option::is_some);
        let id_ok = |id: u32| (1..=m as u32).contains(&id);
        let id_rule = format!("must be a mode id (1..={m})");

        // --- numerics (t_end first: the schedule and the attack refer to it)
        let n = &self.numerics;
        let num_errors = n.validate("numerics");
        let bad = |key: &str| num_errors.iter().any(|e| e.path == join("numerics", key));
        let t_end = (!bad("t_end")).then_some(n.t_end);
        let mut dx_ok = !bad("dx");
        let numerics_ok = p.add(num_errors.clone());
        if dx_ok && length_ok {
            dx_ok = check_grid(&mut p, "numerics.dx", n.dx, length, ARZ_MIN_CELLS);
        }
        // --- schedule
        let s = &self.schedule;
        if !id_ok(s.initial_mode) {
            p.err(
                "schedule.initial_mode",
                s.initial_mode.to_string(),
                id_rule.clone(),
            );
        }
        let mut prev_t: Option<f64> = None;
        let mut prev_mode = s.initial_mode;
        for (i, ch) in s.changes.iter().enumerate() {
            let path = format!("schedule.changes[{i}].t");
            if ch.t.is_finite() && ch.t >= 0.0 {
                if let Some(pt) = prev_t
                    && ch.t <= pt
                {
                    p.err(
                        &path,
                        num(ch.t),
                        format!(
                            "must be > schedule.changes[{}].t = {} (strictly increasing)",
                            i - 1,
                            num(pt)
                        ),
                    );
                }
                if let Some(te) = t_end
                    && ch.t >= te
                {
                    p.err(
                        &path,
                        num(ch.t),
                        format!("must be < numerics.t_end = {}", num(te)),
                    );
                }
                prev_t = Some(ch.t);
            } else {
                p.err(&path, num(ch.t), "must be finite and >= 0");
            }
            let mpath = format!("schedule.changes[{i}].mode");
            if !id_ok(ch.mode) {
                p.err(&mpath, ch.mode.to_string(), id_rule.clone());
            } else if ch.mode == prev_mode {
                p.warn(
                    &mpath,
                    format!("mode {} is already active: no change", ch.mode),
                );
            }
            prev_mode = ch.mode;
        }

        // --- control and supervisor
        let ctl = &self.control;
        let ctl_errors = ctl.validate("control", m);
        for (i, &k) in ctl.gains.iter().enumerate() {
            let path = format!("control.gains[{i}]");
            if ctl_errors.iter().any(|e| e.path == path)
                || constants.get(i).is_none_or(Option::is_none)
            {
                continue;
            }
            let Some(kc) = k_crit.and_then(|kc| kc.get(i).copied().flatten()) else {
                continue;
            };
            if k >= kc {
                let reason = format!("k >= k_crit = {kc:.4} at the worst v_f");
                if ctl.allow_unstable {
                    p.warn(
                        &path,
                        format!(
                            "k = {} is unstable ({reason}); allowed by control.allow_unstable",
                            num(k)
                        ),
                    );
                } else {
                    p.err(
                        &path,
                        num(k),
                        format!(
                            "is unstable: {reason} (set control.allow_unstable = true to run anyway)"
                        ),
                    );
                }
            }
        }
        p.add(ctl_errors);
        if self.control.sign == rampguard_model::FeedbackSign::Paper {
            p.warn(
                "control.sign",
                "paper: U = +k (y - q*) feeds the outflow back positively; the loop diverges for k > 1",
            );
        }
        p.add(self.supervisor.validate("supervisor"));

        // --- uncertainty
        let u = &self.uncertainty;
        let u_errors = u.validate("uncertainty");
        let hw_ok = !u_errors
            .iter()
            .any(|e| e.path == "uncertainty.v_f.half_width");
        let mainline_ok = !u_errors
            .iter()
            .any(|e| e.path.starts_with("uncertainty.mainline."));
        p.add(u_errors);
        let mut hw_in_range = hw_ok;
        if hw_ok {
            let min_vf = self
                .modes
                .iter()
                .map(|m| m.v_f)
                .filter(|v| v.is_finite() && *v > 0.0)
                .fold(f64::INFINITY, f64::min);
            if min_vf.is_finite() && u.v_f.half_width >= min_vf {
                hw_in_range = false;
                p.err(
                    "uncertainty.v_f.half_width",
                    num(u.v_f.half_width),
                    format!(
                        "must be < the smallest modes[i].v_f = {} (v_f must stay positive)",
                        num(min_vf)
                    ),
                );
            }
        }
        let mut clock = None;
        if numerics_ok && dx_ok && modes_ok && seg_ok && hw_in_range {
            match Clock::of(self) {
                Ok(c) => clock = Some(c),
                Err(e) => p.errors.extend(e),
            }
        }

        if mainline_ok && seg_ok {
            let peak = if u.enabled && u.mainline.enabled {
                u.mainline.peak()
            } else {
                1.0
            };
            for (i, k) in constants.iter().enumerate() {
                let Some(k) = k else { continue };
                let cap = capacity(k.v_f, self.segment.rho_max, self.segment.gamma);
                let demand = k.q_star * peak;
                if demand > MAX_DEMAND_OVER_CAPACITY * cap {
                    p.err(
                        "uncertainty.mainline.offset",
                        num(u.mainline.offset),
                        format!(
                            "with amplitude {} gives a demand of {} veh/s in mode {}, more than \
                             {MAX_DEMAND_OVER_CAPACITY} x its capacity {} veh/s",
                            num(u.mainline.amplitude),
                            num(demand),
                            i + 1,
                            num(cap)
                        ),
                    );
                    break;
                }
            }
        }

        // --- initial: the perturbed state must lie below the jam density
        let init_ok = p.add(self.initial.validate("initial"));
        if init_ok
            && dx_ok
            && let Some(Some(k)) = self
                .schedule
                .initial_mode
                .checked_sub(1)
                .and_then(|i| constants.get(i as usize))
        {
            let a = self.initial.perturbation;
            let grid = Grid::with_dx(length, n.dx);
            let jam = self.segment.rho_max;
            let rho_max0 = grid
                .centres()
                .iter()
                .map(|x| {
                    let th = std::f64::consts::TAU * x / length;
                    k.q_star * (1.0 + a * th.sin()) / (k.v_star * (1.0 + a * th.cos()))
                })
                .fold(0.0, f64::max);
            if !(rho_max0 < jam) {
                p.err(
                    "initial.perturbation",
                    num(a),
                    format!(
                        "puts the initial density q/v up to {} veh/m, not below the jam density \
                         segment.rho_max = {} veh/m (mode {} has rho* = {})",
                        num(rho_max0),
                        num(jam),
                        self.schedule.initial_mode,
                        num(k.rho_star)
                    ),
                );
            }
        }

        // --- output
        let o = &self.output;
        let o_errors = o.validate("output");
        let o_dt_ok = !o_errors.iter().any(|e| e.path == "output.dt");
        let o_fdx_ok = !o_errors.iter().any(|e| e.path == "output.fields_dx");
        p.add(o_errors);
        if o_dt_ok
            && let Some(c) = clock
            && o.dt < c.loop_dt
        {
            p.warn(
                "output.dt",
                format!(
                    "{} s is shorter than the time step {} s: every step is recorded",
                    num(o.dt),
                    num(c.loop_dt)
                ),
            );
        }
        if o_fdx_ok && dx_ok && o.fields_dx < n.dx {
            p.warn(
                "output.fields_dx",
                format!(
                    "{} m is finer than numerics.dx = {} m: every cell is recorded",
                    num(o.fields_dx),
                    num(n.dx)
                ),
            );
        }

        // --- attack
        self.check_attack(&mut p, t_end, m as u32);

        // --- sensors (their positions against a valid segment length only)
        for (i, sensor) in self.sensors.iter().enumerate().filter(|_| length_ok) {
            let prefix = format!("sensors[{i}]");
            if !p.add(sensor.validate(&prefix, length)) {
                continue;
            }
            let outlet_flow = sensor.measures.contains(&Quantity::Flow)
                && (sensor.position_m - length).abs() <= 1e-9 * length;
            if outlet_flow
                && let Some(l) = sensor.noise_level
                && l.to_bits() != u.noise.level.to_bits()
            {
                p.err(
                    join(&prefix, "noise_level"),
                    num(l),
                    format!(
                        "must be left out (or equal uncertainty.noise.level = {}): the outlet flow \
                         is the meter's own measurement y",
                        num(u.noise.level)
                    ),
                );
            }
        }

        // --- detector
        let d = &self.detector;
        let d_errors = d.validate("detector");
        let ddx_ok = !d_errors.iter().any(|e| e.path == "detector.dx");
        p.add(d_errors);
        if let Some(ddx) = d.dx
            && ddx_ok
            && length_ok
        {
            check_grid(&mut p, "detector.dx", ddx, length, 1);
        }
        let nl_dx = d.nonlinear.dx;
        if length_ok && nl_dx.is_finite() && nl_dx > 0.0 {
            check_grid(
                &mut p,
                "detector.nonlinear.dx",
                nl_dx,
                length,
                ARZ_MIN_CELLS,
            );
        }
        if d.kind == DetectorKind::Backstepping
            && !self.sensors.is_empty()
            && !self.sensors.iter().any(|s| {
                s.measures.contains(&Quantity::Flow)
                    && s.position_m.is_finite()
                    && (s.position_m - length).abs() <= 1e-9 * length
            })
        {
            p.err(
                "sensors",
                format!("{} sensors", self.sensors.len()),
                "must include an outlet flow sensor (position_m = segment.length, measures \
                 \"flow\") for detector.kind = \"backstepping\", which reads y",
            );
        }

        // --- decision
        let dc = &self.decision;
        let dc_errors = dc.validate("decision");
        let warm_ok = !dc_errors.iter().any(|e| e.path == "decision.warmup_s");
        p.add(dc_errors);
        if warm_ok
            && let Some(te) = t_end
            && dc.warmup_s >= te
        {
            p.warn(
                "decision.warmup_s",
                format!(
                    "{} s is not before numerics.t_end = {} s: no alarm can be raised",
                    num(dc.warmup_s),
                    num(te)
                ),
            );
        }

        // --- the work asked for, bounded before any work starts (once everything it reads is
        // valid)
        let limits_ok = p.add(self.limits.validate("limits"));
        if limits_ok
            && p.errors.is_empty()
            && let Some(c) = &clock
        {
            p.errors.extend(Work::of(self, c).check(self, &self.limits));
        }

        if p.errors.is_empty() {
            Ok(p.warnings)
        } else {
            Err(p.errors)
        }
    }

    fn check_attack(&self, p: &mut Problems, t_end: Option<f64>, n_modes: u32) {
        let a = &self.attack;
        // every key given is checked (its own rules), whether the kind uses it or not
        let errors = a.validate("attack", n_modes);
        let onset_ok = !errors.iter().any(|e| e.path == "attack.onset_s");
        p.add(errors);
        if a.kind == AttackKind::None {
            return; // the rules against the run's clock and schedule concern an attack only
        }
        let onset = a.onset_s.filter(|_| onset_ok);
        if let (Some(on), Some(te)) = (onset, t_end)
            && on >= te
        {
            p.err(
                "attack.onset_s",
                num(on),
                format!("must be < numerics.t_end = {}", num(te)),
            );
        }
        match a.kind {
            AttackKind::Fdi => {
                if let (Some(j), Some(on)) = (a.target_mode, onset)
                    && (1..=n_modes).contains(&j)
                    && self.schedule.mode_at(on) == j
                {
                    p.warn(
                        "attack.target_mode",
                        format!(
                            "mode {j} is the traffic mode at the onset ({} s): the injection only \
                             matters if the supervisor would switch away from it",
                            num(on)
                        ),
                    );
                }
            }
            AttackKind::Replay => {
                if a.target_mode.is_some() {
                    p.warn("attack.target_mode", "ignored unless attack.kind = fdi");
                }
            }
            AttackKind::Dos => {
                for (key, set) in [
                    ("attack.target_mode", a.target_mode.is_some()),
                    ("attack.record_start_s", a.record_start_s.is_some()),
                    ("attack.record_end_s", a.record_end_s.is_some()),
                ] {
                    if set {
                        p.warn(key, "ignored when attack.kind = dos");
                    }
                }
            }
            AttackKind::None => {}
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

//! The closed-loop time loop: schedule -> supervisor -> channel -> meter -> plant.
//!
//! One fixed step `dt` ([`Scenario::estimated_dt`]). Each step at `t = k dt`:
//! `alpha` = the schedule's mode (a change sets the plant's diagram, with the mode's drawn `v_f`
//! offset, and outlet density `rho*`); `sigma = supervisor.step(t, alpha)`;
//! `sigma~ = channel.transmit(t, sigma)`; `y = q(L)`, `y_meas = y (1 + e)`;
//! `q_s = q*_alpha (1 + offset + a sin(2 pi t/P + phi))`; the meter gives `q_in = q_s + U`; the
//! plant advances one step with `q_in` and the forcing.

use std::f64::consts::TAU;

use rampguard_control::{
    AttackSettings, Channel, ProportionalLaw, RampMeter, Supervisor, SupervisorSettings,
};
use rampguard_model::{
    ArzPlant, Forcing, Grid, ModeConstants, Order, StepError, StepSettings, stability,
};
use serde::Serialize;

use crate::scenario::{
    AttackKind, ControlSign, FieldError, PlantKind, Scenario, ScenarioError, Warning,
};
use crate::uncertainty::{Draws, Noise, SinusoidalForcing};

/// Why a run could not be done.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The scenario is invalid (every violated rule).
    #[error("{}", ScenarioError::Invalid(.0.clone()))]
    Invalid(Vec<FieldError>),
    /// The plant broke down numerically.
    #[error("numerical breakdown: {0}")]
    Step(#[from] StepError),
}

/// One time-series sample (the values the loop used at time `t`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sample {
    /// Time [s].
    pub t: f64,
    /// True traffic mode.
    pub alpha: u32,
    /// Supervisor's command.
    pub sigma: u32,
    /// Command the meter received.
    pub sigma_applied: u32,
    /// Mainline flow [veh/s].
    pub q_s: f64,
    /// Ramp control of the nominal command [veh/s].
    pub u_nominal: f64,
    /// Ramp control applied [veh/s].
    pub u_applied: f64,
    /// Inlet demand `q_s + u_applied` [veh/s].
    pub q_in: f64,
    /// Outflow `q(L)` [veh/s].
    pub y: f64,
    /// Measured outflow [veh/s].
    pub y_meas: f64,
    /// Ramp queue [veh].
    pub queue: f64,
}

/// One sampled cell of the space-time fields.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FieldSample {
    /// Time [s].
    pub t: f64,
    /// Cell centre [m].
    pub x: f64,
    /// Density [veh/m].
    pub rho: f64,
    /// Flux [veh/s].
    pub q: f64,
    /// Velocity [m/s].
    pub v: f64,
}

/// Numerics of the run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NumericsSummary {
    /// Cell size actually used [m].
    pub dx: f64,
    /// Time step [s].
    pub dt: f64,
    /// Spatial order.
    pub order: u32,
    /// CFL number.
    pub cfl: f64,
    /// Number of steps.
    pub steps: usize,
}

/// One mode's constants, gain and critical gain.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModeSummary {
    /// Mode id.
    pub id: u32,
    /// Nominal free-flow speed [m/s].
    pub v_f: f64,
    /// Equilibrium density [veh/m].
    pub rho_star: f64,
    /// Equilibrium speed [m/s].
    pub v_star: f64,
    /// Equilibrium flux [veh/s].
    pub q_star: f64,
    /// Equilibrium pressure [m/s].
    pub p_star: f64,
    /// Linearization constants.
    pub h: f64,
    /// Linearization constant `l`.
    pub l: f64,
    /// Linearization constant `c`.
    pub c: f64,
    /// Characteristic speed 1 [m/s].
    pub lambda1: f64,
    /// Characteristic speed 2 [m/s].
    pub lambda2: f64,
    /// `V(rho*) - v*` [m/s].
    pub equilibrium_gap: f64,
    /// Ramp gain.
    pub k: f64,
    /// Critical gain at the worst `v_f` (`None`: none found up to the search bound).
    pub k_crit: Option<f64>,
}

/// Vehicle accounting over the run [veh].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Conservation {
    /// On the road at the start.
    pub vehicles_start: f64,
    /// On the road at the end.
    pub vehicles_end: f64,
    /// Admitted at the inlet.
    pub inflow: f64,
    /// Demanded at the inlet.
    pub demanded: f64,
    /// Left at the outlet.
    pub outflow: f64,
    /// Queue at the start.
    pub queue_start: f64,
    /// Queue at the end.
    pub queue_end: f64,
    /// Net in-domain source (forcing).
    pub source: f64,
    /// Relative balance error.
    pub relative_error: f64,
}

/// The attack and when it first changed the command.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AttackSummary {
    /// Attack kind.
    pub kind: AttackKind,
    /// Onset [s].
    pub onset_s: Option<f64>,
    /// First time the delivered command differed from the nominal one [s].
    pub effective_s: Option<f64>,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Master seed.
    pub seed: u64,
    /// Numerics.
    pub numerics: NumericsSummary,
    /// Modes in id order.
    pub modes: Vec<ModeSummary>,
    /// Random draws.
    pub uncertainty: UncertaintySummary,
    /// Vehicle accounting.
    pub conservation: Conservation,
    /// The attack.
    pub attack: AttackSummary,
    /// Second-order steps redone at first order.
    pub fallback_steps: u64,
    /// Validation warnings.
    pub warnings: Vec<String>,
}

/// `summary.uncertainty`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct UncertaintySummary {
    /// Master switch.
    pub enabled: bool,
    /// The draws.
    pub draws: Draws,
}

/// Everything a run produced.
#[derive(Debug, Clone, PartialEq)]
pub struct RunResult {
    /// The resolved scenario.
    pub scenario: Scenario,
    /// Summary.
    pub summary: Summary,
    /// Time series.
    pub timeseries: Vec<Sample>,
    /// Sampled fields.
    pub fields: Vec<FieldSample>,
}

fn model_sign(s: ControlSign) -> stability::FeedbackSign {
    match s {
        ControlSign::Negative => stability::FeedbackSign::Negative,
        ControlSign::Paper => stability::FeedbackSign::Paper,
    }
}

fn control_sign(s: ControlSign) -> rampguard_control::FeedbackSign {
    match s {
        ControlSign::Negative => rampguard_control::FeedbackSign::Negative,
        ControlSign::Paper => rampguard_control::FeedbackSign::Paper,
    }
}

/// The `v_f` offsets the stability check covers: `+-half_width` when that source is on (the
/// worst case is at an end of the range), else 0.
fn worst_offsets(scenario: &Scenario) -> Vec<f64> {
    let u = &scenario.uncertainty;
    if u.enabled && u.v_f.enabled && u.v_f.half_width > 0.0 {
        vec![-u.v_f.half_width, u.v_f.half_width]
    } else {
        vec![0.0]
    }
}

/// Critical gain of each mode at its worst `v_f` (`None` where none is found or the mode is
/// invalid). The root searches run on scoped threads, one per (mode, offset).
pub fn critical_gains(scenario: &Scenario) -> Vec<Option<f64>> {
    let seg = scenario.segment();
    let sign = model_sign(scenario.control.sign);
    let offsets = worst_offsets(scenario);
    let modes = scenario.traffic_modes();
    // Outer None: invalid mode; inner None: no critical gain found.
    let per_pair: Vec<Vec<Option<Option<f64>>>> = std::thread::scope(|scope| {
        let handles: Vec<Vec<_>> = modes
            .iter()
            .map(|mode| {
                offsets
                    .iter()
                    .map(|&dv| {
                        let seg = &seg;
                        scope.spawn(move || {
                            let c = mode.constants(seg, dv).ok()?;
                            Some(stability::critical_gain(&c, sign).ok().flatten())
                        })
                    })
                    .collect()
            })
            .collect();
        handles
            .into_iter()
            .map(|hs| hs.into_iter().map(|h| h.join().ok().flatten()).collect())
            .collect()
    });
    per_pair
        .into_iter()
        .map(|pairs| {
            let mut worst: Option<f64> = None;
            for p in pairs {
                if let Some(k) = p? {
                    worst = Some(worst.map_or(k, |w: f64| w.min(k)));
                }
            }
            worst
        })
        .collect()
}

/// Validates `scenario` with the closed-loop stability check (gains `>= k_crit` at the worst
/// `v_f` are refused unless `control.allow_unstable`) and refuses the not yet wired linear plant.
pub fn validate(scenario: &Scenario) -> Result<Vec<Warning>, Vec<FieldError>> {
    validate_against(scenario, &critical_gains(scenario))
}

/// [`validate`] with the critical gains already computed ([`critical_gains`]).
pub fn validate_against(
    scenario: &Scenario,
    k_crit: &[Option<f64>],
) -> Result<Vec<Warning>, Vec<FieldError>> {
    let modes = &scenario.modes;
    let check = |consts: &ModeConstants, k: f64, _sign: ControlSign| -> Option<String> {
        let i = modes.iter().position(|m| {
            (m.v_f - consts.v_f).abs() <= 1e-12 * m.v_f.abs()
                && (m.rho_star - consts.rho_star).abs() <= 1e-15
        })?;
        let kc = k_crit.get(i).copied().flatten()?;
        (k >= kc).then(|| format!("k >= k_crit = {kc:.4} at the worst v_f"))
    };
    let mut result = scenario.validate_with(&check);
    if scenario.numerics.plant == PlantKind::Linear {
        let e = FieldError {
            path: "numerics.plant".into(),
            value: "\"linear\"".into(),
            rule: "is not supported by the simulator yet: use \"arz\"".into(),
        };
        match &mut result {
            Ok(_) => result = Err(vec![e]),
            Err(errors) => errors.push(e),
        }
    }
    result
}

/// The run's fixed step: `numerics.dt` if given, else the smaller of
/// [`Scenario::estimated_dt`] (equilibrium wave speeds, margin 1.25) and
/// `cfl dx / (max(1, gamma) (v_f + half_width))`, a bound on every ARZ wave speed of the
/// modes' diagrams (`|lambda| <= max(1, gamma) w`, `w <= v_f`): the run may leave the
/// equilibria (emptying road, `v -> v_f`), and a `+` offset draw raises `v_f`.
pub fn run_dt(scenario: &Scenario) -> Option<f64> {
    let est = scenario.estimated_dt()?;
    if scenario.numerics.dt.is_some() {
        return Some(est);
    }
    let u = &scenario.uncertainty;
    let hw = if u.enabled && u.v_f.enabled {
        u.v_f.half_width
    } else {
        0.0
    };
    let v_max = scenario
        .modes
        .iter()
        .map(|m| m.v_f + hw)
        .fold(0.0, f64::max);
    let s = scenario.segment.gamma.max(1.0) * v_max;
    let bound = scenario.numerics.cfl * scenario.numerics.dx / s;
    Some(if bound.is_finite() && bound > 0.0 {
        est.min(bound)
    } else {
        est
    })
}

/// Runs `scenario` after [`validate`]; `progress(step, steps)` is called now and then.
pub fn run(
    scenario: &Scenario,
    progress: Option<&mut dyn FnMut(usize, usize)>,
) -> Result<RunResult, SimError> {
    let k_crit = critical_gains(scenario);
    let warnings = validate_against(scenario, &k_crit).map_err(SimError::Invalid)?;
    let invalid = |path: &str, msg: String| {
        SimError::Invalid(vec![FieldError {
            path: path.into(),
            value: String::new(),
            rule: msg,
        }])
    };

    let seg = scenario.segment();
    let modes = scenario.traffic_modes();
    let consts: Vec<ModeConstants> = modes
        .iter()
        .map(|m| m.constants(&seg, 0.0))
        .collect::<Result<_, _>>()
        .map_err(|e| invalid("modes", e.to_string()))?;
    let n_modes = modes.len() as u32;
    let draws = Draws::draw(scenario);
    let n = &scenario.numerics;
    let dt = run_dt(scenario)
        .ok_or_else(|| invalid("numerics.dt", "no time step can be estimated".into()))?;
    let grid = Grid::with_dx(seg.length, n.dx);
    let settings = StepSettings {
        order: if n.order == 1 {
            Order::First
        } else {
            Order::Second
        },
        cfl: n.cfl,
        rho_cap_fraction: n.rho_cap_fraction,
    };

    // Plant at the initial mode, perturbed about its equilibrium.
    let mut alpha = scenario.schedule.initial_mode;
    let ia = (alpha - 1) as usize;
    let mut plant = ArzPlant::new(
        &seg,
        modes[ia].diagram(&seg, draws.v_f_offsets[ia]),
        consts[ia].rho_star,
        grid,
        settings,
        dt,
    )?;
    let a = scenario.initial.perturbation;
    let x: Vec<f64> = plant.centres().to_vec();
    let q0: Vec<f64> = x
        .iter()
        .map(|x| consts[ia].q_star * (1.0 + a * (TAU * x / seg.length).sin()))
        .collect();
    let v0: Vec<f64> = x
        .iter()
        .map(|x| consts[ia].v_star * (1.0 + a * (TAU * x / seg.length).cos()))
        .collect();
    plant.set_flux_velocity(&q0, &v0)?;

    // Control side.
    let ctl = &scenario.control;
    let laws = consts
        .iter()
        .zip(&ctl.gains)
        .map(|(c, &k)| {
            ProportionalLaw::new(k, c.q_star)
                .with_sign(control_sign(ctl.sign))
                .with_bounds(ctl.u_min, ctl.u_max)
        })
        .collect();
    let meter = RampMeter::new(laws).map_err(|e| invalid(e.field_name(), e.to_string()))?;
    let sup = &scenario.supervisor;
    let mut supervisor = Supervisor::new(
        SupervisorSettings {
            identification_delay_s: sup.identification_delay_s,
            dwell_n0: sup.dwell_n0,
            dwell_tau_a_s: sup.dwell_tau_a_s,
        },
        alpha,
    )
    .map_err(|e| invalid(e.field_name(), e.to_string()))?;
    let at = &scenario.attack;
    let attack = match at.kind {
        AttackKind::None => AttackSettings::none(),
        AttackKind::Dos => AttackSettings::dos(at.onset_s.unwrap_or(0.0), at.end_s),
        AttackKind::Fdi => AttackSettings::fdi(
            at.onset_s.unwrap_or(0.0),
            at.end_s,
            at.target_mode.unwrap_or(1),
        ),
        AttackKind::Replay => AttackSettings::replay(
            at.record_start_s.unwrap_or(0.0),
            at.record_end_s.unwrap_or(0.0),
            at.onset_s.unwrap_or(0.0),
            at.end_s,
        ),
    };
    let mut channel =
        Channel::new(attack, n_modes).map_err(|e| invalid(e.field_name(), e.to_string()))?;

    // Uncertainty.
    let u = &scenario.uncertainty;
    let mut noise = Noise::new(scenario);
    let mainline = draws.mainline_phase.map(|phi| (u.mainline, phi));
    let mut forcing = draws.forcing_phase.map(|phi| {
        SinusoidalForcing::new(&x, seg.length, u.forcing.amplitude, u.forcing.period_s, phi)
    });
    if let Some(f) = forcing.as_mut() {
        f.set_equilibrium(consts[ia].q_star, consts[ia].v_star);
    }

    // Sampling.
    let o = &scenario.output;
    let stride = ((o.fields_dx / grid.dx).round() as usize).max(1);
    let steps = ((n.t_end / dt) - 1e-9).ceil().max(1.0) as usize;
    let mut timeseries = Vec::with_capacity((n.t_end / o.dt) as usize + 2);
    let mut fields = Vec::new();
    let (mut next_ts, mut next_fields) = (0.0_f64, 0.0_f64);
    let mut progress = progress;
    let report_every = (steps / 200).max(1);

    for k in 0..=steps {
        let t = k as f64 * dt;
        let mode = scenario.schedule.mode_at(t);
        if mode != alpha {
            alpha = mode;
            let i = (alpha - 1) as usize;
            plant.set_diagram(
                modes[i].diagram(&seg, draws.v_f_offsets[i]),
                consts[i].rho_star,
            );
            if let Some(f) = forcing.as_mut() {
                f.set_equilibrium(consts[i].q_star, consts[i].v_star);
            }
        }
        let i = (alpha - 1) as usize;
        let sigma = supervisor.step(t, alpha);
        let sigma_applied = channel.transmit(t, sigma);
        let y = plant.outflow();
        let y_meas = y * (1.0 + noise.next());
        let q_s = match mainline {
            Some((m, phi)) => {
                consts[i].q_star
                    * (1.0 + m.offset + m.amplitude * (TAU * t / m.period_s + phi).sin())
            }
            None => consts[i].q_star,
        };
        let out = meter.command(sigma, sigma_applied, y_meas, q_s);
        let half = 0.5 * dt;
        if t + half >= next_ts || k == steps {
            timeseries.push(Sample {
                t,
                alpha,
                sigma,
                sigma_applied,
                q_s,
                u_nominal: out.u_nominal,
                u_applied: out.u_applied,
                q_in: out.q_demand,
                y,
                y_meas,
                queue: plant.queue(),
            });
            while next_ts <= t + half {
                next_ts += o.dt;
            }
        }
        if t + half >= next_fields || k == steps {
            let rho = plant.rho();
            let v = plant.velocity();
            for j in (0..grid.n).step_by(stride) {
                fields.push(FieldSample {
                    t,
                    x: x[j],
                    rho: rho[j],
                    q: rho[j] * v[j],
                    v: v[j],
                });
            }
            while next_fields <= t + half {
                next_fields += o.fields_dt;
            }
        }
        if k == steps {
            break;
        }
        if let Some(p) = progress.as_mut()
            && k % report_every == 0
        {
            p(k, steps);
        }
        plant.step(out.q_demand, forcing.as_ref().map(|f| f as &dyn Forcing))?;
    }

    let b = *plant.balance();
    let conservation = Conservation {
        vehicles_start: b.vehicles_start,
        vehicles_end: plant.vehicles(),
        inflow: b.admitted,
        demanded: b.demanded,
        outflow: b.outflow,
        queue_start: b.queue_start,
        queue_end: plant.queue(),
        source: b.source,
        relative_error: b.relative_error(plant.vehicles(), plant.queue()),
    };
    let mut warning_text: Vec<String> = warnings.iter().map(ToString::to_string).collect();
    let mut mode_summaries = Vec::with_capacity(consts.len());
    for (i, c) in consts.iter().enumerate() {
        let kc = k_crit[i];
        if kc.is_none() {
            warning_text.push(format!(
                "modes[{i}]: no critical gain found up to the search bound (k_crit = null)"
            ));
        }
        mode_summaries.push(ModeSummary {
            id: i as u32 + 1,
            v_f: c.v_f,
            rho_star: c.rho_star,
            v_star: c.v_star,
            q_star: c.q_star,
            p_star: c.p_star,
            h: c.h,
            l: c.l,
            c: c.c,
            lambda1: c.lambda1,
            lambda2: c.lambda2,
            equilibrium_gap: c.equilibrium_gap,
            k: ctl.gains[i],
            k_crit: kc,
        });
    }
    let summary = Summary {
        scenario: scenario.name.clone(),
        seed: scenario.seed,
        numerics: NumericsSummary {
            dx: grid.dx,
            dt,
            order: n.order,
            cfl: n.cfl,
            steps,
        },
        modes: mode_summaries,
        uncertainty: UncertaintySummary {
            enabled: u.enabled,
            draws,
        },
        conservation,
        attack: AttackSummary {
            kind: at.kind,
            onset_s: (at.kind != AttackKind::None)
                .then_some(at.onset_s)
                .flatten(),
            effective_s: channel.effective_time(),
        },
        fallback_steps: plant.fallback_steps(),
        warnings: warning_text,
    };
    Ok(RunResult {
        scenario: scenario.clone(),
        summary,
        timeseries,
        fields,
    })
}

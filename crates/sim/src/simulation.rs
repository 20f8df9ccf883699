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

use rampguard_detect::{
    BankSettings, Decision, DecisionSettings, DetectError, DetectorBank, GainKind, ObserverInput,
    RuleKind,
};

use crate::scenario::{
    AttackKind, ControlSign, DecisionRule, DetectorGains, FieldError, PlantKind, Scenario,
    ScenarioError, Warning,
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
    /// An observer broke down numerically.
    #[error("detector breakdown: {0}")]
    Detect(DetectError),
}

/// The detector part of a sample.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DetectionSample {
    /// `r = min_j |zeta_j|` [veh/s].
    pub r: f64,
    /// The statistic the decision rule thresholds.
    pub r_stat: f64,
    /// `zeta_j` per observer, mode order [veh/s].
    pub zeta: Vec<f64>,
    /// Mode of the minimizing observer.
    pub best_detector: u32,
    /// The rule's decision (1 while it says "attack").
    pub alarm: bool,
}

/// One time-series sample (the values the loop used at time `t`).
#[derive(Debug, Clone, PartialEq, Serialize)]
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
    /// Detector outputs (runs with detection).
    pub detection: Option<DetectionSample>,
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
    /// Loop steps the plant redid as substeps (the traffic outran the CFL limit of `dt`).
    pub substepped_steps: u64,
    /// Plant substeps taken by those steps in all.
    pub substeps: u64,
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
    /// Detection metrics (runs with detection).
    pub detection: Option<DetectionSummary>,
    /// Traffic impact.
    pub impact: Impact,
    /// The supervisor's switches.
    pub supervisor_switches: Vec<SwitchSummary>,
    /// Second-order steps redone at first order.
    pub fallback_steps: u64,
    /// Validation warnings.
    pub warnings: Vec<String>,
}

/// `summary.detection`: the decision rule and its outcome.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DetectionSummary {
    /// Rule name.
    pub rule: String,
    /// Threshold the rule used (`J`, or `h` for CUSUM).
    pub threshold: f64,
    /// Warm-up [s].
    pub warmup_s: f64,
    /// First alarm at or after the attack's effective time [s].
    pub first_alarm_s: Option<f64>,
    /// `first_alarm_s - effective_s` [s].
    pub delay_s: Option<f64>,
    /// An alarm at or after the effective time exists.
    pub detected: bool,
    /// Alarms in `[warmup_s, effective_s)` (every alarm after warm-up when no attack took
    /// effect): false alarms.
    pub alarms_before_effective: usize,
    /// Every alarm time after the warm-up [s].
    pub alarms: Vec<f64>,
    /// Effective time + `L/v*`: no causal detector can see an inlet change at the outlet earlier.
    pub earliest_visible_s: Option<f64>,
    /// First alarm at or after `earliest_visible_s` (an alarm between the effective time and
    /// this one cannot have been caused by the attack: the outlet had not seen it yet).
    pub first_causal_alarm_s: Option<f64>,
}

/// `summary.impact`: the traffic outcome.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Impact {
    /// Vehicle-hours travelled on the segment.
    pub vehicle_hours_road: f64,
    /// Vehicle-hours waited in the ramp queue.
    pub vehicle_hours_queue: f64,
    /// Their sum.
    pub vehicle_hours_total: f64,
    /// Largest ramp queue [veh].
    pub max_queue_veh: f64,
    /// Smallest spacing `1/rho` in the last cell before the outlet [m].
    pub min_spacing_last_cell_m: f64,
    /// Vehicles that left the segment.
    pub vehicles_out: f64,
}

/// One supervisor switch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SwitchSummary {
    /// Time [s].
    pub t: f64,
    /// From mode.
    pub from: u32,
    /// To mode.
    pub to: u32,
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
    if let Some(m) = substeps_needed(scenario)
        && m > u64::from(scenario.numerics.max_substeps)
    {
        let e = FieldError {
            path: "numerics.max_substeps".into(),
            value: scenario.numerics.max_substeps.to_string(),
            rule: format!(
                "must be >= {m}: numerics.sample_dt = {} s needs up to {m} plant steps at the \
                 worst wave speed (dx = {} m)",
                scenario.numerics.sample_dt.unwrap_or(0.0),
                scenario.numerics.dx
            ),
        };
        match &mut result {
            Ok(_) => result = Err(vec![e]),
            Err(errors) => errors.push(e),
        }
    }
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
/// modes' diagrams (`|lambda| <= max(1, gamma) w`, `w <= v_f`). The equilibrium speeds alone do
/// not do: a meter that holds traffic back (an attack) leaves free flow upstream, measured at
/// 28 m/s in case II (`v_f = 32 + 2.5`), so a step from the equilibria (0.11 s at dx 2.5 m) needed
/// substeps on half the steps. Should the state still outrun this bound, the plant redoes the
/// step as substeps (`numerics.max_substeps`); the meter, the sensor and the detectors keep the
/// loop's step.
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

/// The loop's step: `numerics.sample_dt` if given, else [`run_dt`].
pub fn loop_dt(scenario: &Scenario) -> Option<f64> {
    match scenario.numerics.sample_dt {
        Some(ts) => Some(ts),
        None => run_dt(scenario),
    }
}

/// With `numerics.sample_dt`, the plant substeps a loop step needs at the worst wave speed (the
/// bound of [`run_dt`]), with the plant's 5 % margin.
fn substeps_needed(scenario: &Scenario) -> Option<u64> {
    let ts = scenario.numerics.sample_dt?;
    let dt = run_dt(scenario)?;
    Some((1.05 * ts / dt).ceil().max(1.0) as u64)
}

/// What a run records.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecordOptions {
    /// Run the detector bank and the decision rule (`run`), or not (`simulate`). Default true.
    pub detect: bool,
    /// Keep the time series (every `output.dt`). Default true.
    pub timeseries: bool,
    /// Keep the space-time fields. Default true.
    pub fields: bool,
    /// Keep `r` at every plant step (threshold calibration). Default false.
    pub residual_steps: bool,
}

impl Default for RecordOptions {
    fn default() -> Self {
        Self {
            detect: true,
            timeseries: true,
            fields: true,
            residual_steps: false,
        }
    }
}

impl RecordOptions {
    /// Summaries only (campaigns): no time series, no fields.
    pub fn summary_only() -> Self {
        Self {
            timeseries: false,
            fields: false,
            ..Self::default()
        }
    }
}

/// A validated scenario: the stability check (critical gains) done once, reusable for every
/// seed of the same scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Prepared {
    /// Critical gain of each mode at its worst `v_f`.
    pub k_crit: Vec<Option<f64>>,
    /// Validation warnings.
    pub warnings: Vec<Warning>,
}

/// Validates `scenario` (with the stability check); the result serves every seed.
pub fn prepare(scenario: &Scenario) -> Result<Prepared, SimError> {
    let k_crit = critical_gains(scenario);
    let warnings = validate_against(scenario, &k_crit).map_err(SimError::Invalid)?;
    Ok(Prepared { k_crit, warnings })
}

/// Runs `scenario` after [`validate`]; `progress(step, steps)` is called now and then.
pub fn run(
    scenario: &Scenario,
    progress: Option<&mut dyn FnMut(usize, usize)>,
) -> Result<RunResult, SimError> {
    run_with(scenario, RecordOptions::default(), progress)
}

/// [`run`] with explicit recording options.
pub fn run_with(
    scenario: &Scenario,
    record: RecordOptions,
    progress: Option<&mut dyn FnMut(usize, usize)>,
) -> Result<RunResult, SimError> {
    let prepared = prepare(scenario)?;
    let mut sim = Simulation::new(scenario, &prepared, record)?;
    sim.run_to_end(progress)?;
    Ok(sim.finish())
}

fn invalid(path: &str, msg: String) -> SimError {
    SimError::Invalid(vec![FieldError {
        path: path.into(),
        value: String::new(),
        rule: msg,
    }])
}

/// The decision settings of the scenario.
pub fn decision_settings(d: &crate::scenario::DecisionConfig) -> DecisionSettings {
    DecisionSettings {
        rule: match d.rule {
            DecisionRule::Threshold => RuleKind::Threshold,
            DecisionRule::MovingAverage => RuleKind::MovingAverage,
            DecisionRule::Persistence => RuleKind::Persistence,
            DecisionRule::Cusum => RuleKind::Cusum,
        },
        threshold: d.threshold,
        warmup_s: d.warmup_s,
        window_s: d.window_s,
        k: d.k,
        n: d.n,
        drift: d.drift,
        h: d.h,
    }
}

/// The detection part of a run.
#[derive(Debug, Clone)]
struct Detection {
    bank: DetectorBank,
    decision: Decision,
    alarms: Vec<f64>,
}

/// The closed loop of one scenario and seed. One type owns the time loop; [`Simulation::step`]
/// advances one fixed `dt`. It is `Clone`, so a run can be forked (e.g. an attacked case and its
/// nominal twin share everything before the attack's onset).
#[derive(Debug, Clone)]
pub struct Simulation {
    scenario: Scenario,
    k_crit: Vec<Option<f64>>,
    warnings: Vec<Warning>,
    record: RecordOptions,
    consts: Vec<ModeConstants>,
    modes: Vec<rampguard_model::TrafficMode>,
    seg: rampguard_model::Segment,
    draws: Draws,
    dt: f64,
    grid: Grid,
    steps: usize,
    k: usize,
    alpha: u32,
    plant: ArzPlant,
    meter: RampMeter,
    supervisor: Supervisor,
    channel: Channel,
    noise: Noise,
    forcing: Option<SinusoidalForcing>,
    detection: Option<Detection>,
    timeseries: Vec<Sample>,
    fields: Vec<FieldSample>,
    residual_steps: Vec<f64>,
    next_ts: f64,
    next_fields: f64,
    stride: usize,
    impact: ImpactAccumulator,
}

/// Running sums of the traffic impact.
#[derive(Debug, Clone, Copy, Default)]
struct ImpactAccumulator {
    road_veh_s: f64,
    queue_veh_s: f64,
    max_queue: f64,
    max_rho_last: f64,
    outflow_veh: f64,
    time: f64,
}

impl Simulation {
    /// Builds the loop of `scenario` (validated by [`prepare`]).
    pub fn new(
        scenario: &Scenario,
        prepared: &Prepared,
        record: RecordOptions,
    ) -> Result<Self, SimError> {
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
        let dt = loop_dt(scenario)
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
            max_substeps: n.max_substeps,
            inlet: n.inlet,
        };

        // Plant at the initial mode, perturbed about its equilibrium.
        let alpha = scenario.schedule.initial_mode;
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
        let supervisor = Supervisor::new(
            SupervisorSettings {
                identification_delay_s: sup.identification_delay_s,
                dwell_n0: sup.dwell_n0,
                dwell_tau_a_s: sup.dwell_tau_a_s,
            },
            alpha,
        )
        .map_err(|e| invalid(e.field_name(), e.to_string()))?;
        let channel = Channel::new(attack_settings(scenario), n_modes)
            .map_err(|e| invalid(e.field_name(), e.to_string()))?;

        // Uncertainty.
        let u = &scenario.uncertainty;
        let noise = Noise::new(scenario);
        let mut forcing = draws.forcing_phase.map(|phi| {
            SinusoidalForcing::new(&x, seg.length, u.forcing.amplitude, u.forcing.period_s, phi)
        });
        if let Some(f) = forcing.as_mut() {
            f.set_equilibrium(consts[ia].q_star, consts[ia].v_star);
        }

        // Detection: one observer per admissible mode, at the nominal v_f (the detector does not
        // know the drawn offsets), fed what the supervisor has.
        let detection = if record.detect {
            let d = &scenario.detector;
            let bank_modes: Vec<(u32, ModeConstants)> = consts
                .iter()
                .enumerate()
                .map(|(i, c)| (i as u32 + 1, *c))
                .collect();
            let bank = DetectorBank::new(
                &bank_modes,
                BankSettings {
                    gains: match d.gains {
                        DetectorGains::Derived => GainKind::Derived,
                        DetectorGains::Paper => GainKind::Paper,
                        DetectorGains::None => GainKind::None,
                    },
                    lambda: d.lambda,
                    dx: scenario.detector_dx(),
                    order: if scenario.detector_order() == 1 {
                        Order::First
                    } else {
                        Order::Second
                    },
                },
                dt,
            )
            .map_err(|e| invalid("detector.dx", e.to_string()))?;
            let decision = Decision::new(
                decision_settings(&scenario.decision),
                dt,
                scenario.output.dt,
            )
            .map_err(|e| invalid("decision", e.to_string()))?;
            Some(Detection {
                bank,
                decision,
                alarms: Vec::new(),
            })
        } else {
            None
        };

        let o = &scenario.output;
        let stride = ((o.fields_dx / grid.dx).round() as usize).max(1);
        let steps = ((n.t_end / dt) - 1e-9).ceil().max(1.0) as usize;
        Ok(Self {
            scenario: scenario.clone(),
            k_crit: prepared.k_crit.clone(),
            warnings: prepared.warnings.clone(),
            record,
            consts,
            modes,
            seg,
            draws,
            dt,
            grid,
            steps,
            k: 0,
            alpha,
            plant,
            meter,
            supervisor,
            channel,
            noise,
            forcing,
            detection,
            timeseries: Vec::with_capacity(if record.timeseries {
                (n.t_end / o.dt) as usize + 2
            } else {
                0
            }),
            fields: Vec::new(),
            residual_steps: Vec::new(),
            next_ts: 0.0,
            next_fields: 0.0,
            stride,
            impact: ImpactAccumulator::default(),
        })
    }

    /// Current time `k dt` [s].
    pub fn time(&self) -> f64 {
        self.k as f64 * self.dt
    }

    /// The fixed step [s].
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Number of steps of the run.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// True when the run has reached `t_end`.
    pub fn done(&self) -> bool {
        self.k > self.steps
    }

    /// Replaces the channel's attack (to fork a run into attacked cases before the onset).
    pub fn set_attack(&mut self, attack: &crate::scenario::AttackConfig) -> Result<(), SimError> {
        let mut sc = self.scenario.clone();
        sc.attack = *attack;
        self.channel = Channel::new(attack_settings(&sc), self.modes.len() as u32)
            .map_err(|e| invalid(e.field_name(), e.to_string()))?;
        self.scenario = sc;
        Ok(())
    }

    /// Advances one step (records the sample at the current time first).
    pub fn step(&mut self) -> Result<(), SimError> {
        if self.done() {
            return Ok(());
        }
        let dt = self.dt;
        let k = self.k;
        let t = k as f64 * dt;
        let mode = self.scenario.schedule.mode_at(t);
        if mode != self.alpha {
            self.alpha = mode;
            let i = (mode - 1) as usize;
            self.plant.set_diagram(
                self.modes[i].diagram(&self.seg, self.draws.v_f_offsets[i]),
                self.consts[i].rho_star,
            );
            if let Some(f) = self.forcing.as_mut() {
                f.set_equilibrium(self.consts[i].q_star, self.consts[i].v_star);
            }
        }
        let alpha = self.alpha;
        let i = (alpha - 1) as usize;
        let sigma = self.supervisor.step(t, alpha);
        let sigma_applied = self.channel.transmit(t, sigma);
        let y = self.plant.outflow();
        let y_meas = y * (1.0 + self.noise.draw());
        let u = &self.scenario.uncertainty;
        let q_s = match self.draws.mainline_phase {
            Some(phi) => {
                let m = u.mainline;
                self.consts[i].q_star
                    * (1.0 + m.offset + m.amplitude * (TAU * t / m.period_s + phi).sin())
            }
            None => self.consts[i].q_star,
        };
        let out = self.meter.command(sigma, sigma_applied, y_meas, q_s);
        // detection: y_meas, q_s and the command the supervisor expects, nothing else
        let det = match self.detection.as_mut() {
            Some(d) => {
                let s = d
                    .bank
                    .step(&ObserverInput {
                        y_meas,
                        q_s,
                        u_nominal: out.u_nominal,
                    })
                    .map_err(SimError::Detect)?;
                let (r, best) = (s.r, s.best);
                let o = d.decision.update(t, r);
                if o.alarm {
                    d.alarms.push(t);
                }
                if self.record.residual_steps {
                    self.residual_steps.push(r);
                }
                Some((r, o.stat, best, o.decision))
            }
            None => None,
        };
        // impact
        let im = &mut self.impact;
        let n = self.grid.n;
        // the running account, not a sum over the cells (a serial reduction per step)
        im.road_veh_s += self.plant.vehicles_accounted() * dt;
        im.queue_veh_s += self.plant.queue() * dt;
        im.max_queue = im.max_queue.max(self.plant.queue());
        im.max_rho_last = im.max_rho_last.max(self.plant.rho()[n - 1]);
        let half = 0.5 * dt;
        let last = k == self.steps;
        if self.record.timeseries && (t + half >= self.next_ts || last) {
            let zeta = self
                .detection
                .as_ref()
                .map(|d| d.bank.last().zeta.clone())
                .unwrap_or_default();
            self.timeseries.push(Sample {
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
                queue: self.plant.queue(),
                detection: det.map(|(r, r_stat, best, alarm)| DetectionSample {
                    r,
                    r_stat,
                    zeta,
                    best_detector: best,
                    alarm,
                }),
            });
            while self.next_ts <= t + half {
                self.next_ts += self.scenario.output.dt;
            }
        }
        if self.record.fields && (t + half >= self.next_fields || last) {
            let rho = self.plant.rho();
            let v = self.plant.velocity();
            let x = self.plant.centres();
            for j in (0..n).step_by(self.stride) {
                self.fields.push(FieldSample {
                    t,
                    x: x[j],
                    rho: rho[j],
                    q: rho[j] * v[j],
                    v: v[j],
                });
            }
            while self.next_fields <= t + half {
                self.next_fields += self.scenario.output.fields_dt;
            }
        }
        self.k += 1;
        if last {
            self.impact.time = t;
            return Ok(());
        }
        let forcing = self.forcing.as_ref().map(|f| f as &dyn Forcing);
        let report = self.plant.step(out.q_demand, forcing)?;
        self.impact.outflow_veh += report.outflow;
        Ok(())
    }

    /// Runs to `t_end`; `progress(step, steps)` is called now and then.
    pub fn run_to_end(
        &mut self,
        progress: Option<&mut dyn FnMut(usize, usize)>,
    ) -> Result<(), SimError> {
        let mut progress = progress;
        let report_every = (self.steps / 200).max(1);
        while !self.done() {
            self.step()?;
            if let Some(p) = progress.as_mut()
                && self.k.is_multiple_of(report_every)
            {
                p(self.k, self.steps);
            }
        }
        Ok(())
    }

    /// Runs until the time reaches `t` (a fork point) or the end.
    pub fn run_until(&mut self, t: f64) -> Result<(), SimError> {
        while !self.done() && self.time() + 0.5 * self.dt < t {
            self.step()?;
        }
        Ok(())
    }

    /// The residual at every plant step (when recorded).
    pub fn residual_steps(&self) -> &[f64] {
        &self.residual_steps
    }

    /// The summary and the recorded series.
    pub fn finish(self) -> RunResult {
        let plant = &self.plant;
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
        let mut warning_text: Vec<String> = self.warnings.iter().map(ToString::to_string).collect();
        let mut mode_summaries = Vec::with_capacity(self.consts.len());
        for (i, c) in self.consts.iter().enumerate() {
            let kc = self.k_crit.get(i).copied().flatten();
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
                k: self.scenario.control.gains[i],
                k_crit: kc,
            });
        }
        if plant.fallback_steps() > 0 {
            warning_text.push(format!(
                "{} second-order steps were redone at first order to keep the density positive",
                plant.fallback_steps()
            ));
        }
        let at = &self.scenario.attack;
        let effective_s = self.channel.effective_time();
        // the earliest time the outlet sensor can see an inlet change: effective + L / v*
        let earliest_visible_s = effective_s.map(|te| {
            let m = self.scenario.schedule.mode_at(te);
            te + self.seg.length / self.consts[(m - 1) as usize].v_star
        });
        let detection = self.detection.as_ref().map(|d| {
            let s = d.decision.settings();
            let warm = s.warmup_s;
            let after_warm: Vec<f64> = d.alarms.iter().copied().filter(|&t| t >= warm).collect();
            let (first_alarm_s, before) = match effective_s {
                Some(te) => (
                    after_warm.iter().copied().find(|&t| t + 1e-9 >= te),
                    after_warm.iter().filter(|&&t| t + 1e-9 < te).count(),
                ),
                None => (None, after_warm.len()),
            };
            DetectionSummary {
                rule: s.rule.name().to_string(),
                threshold: s.active_threshold(),
                warmup_s: warm,
                first_alarm_s,
                delay_s: first_alarm_s.zip(effective_s).map(|(a, e)| a - e),
                detected: first_alarm_s.is_some(),
                alarms_before_effective: before,
                first_causal_alarm_s: earliest_visible_s
                    .and_then(|tv| after_warm.iter().copied().find(|&t| t + 1e-9 >= tv)),
                alarms: after_warm,
                earliest_visible_s,
            }
        });
        let im = self.impact;
        let impact = Impact {
            vehicle_hours_road: im.road_veh_s / 3600.0,
            vehicle_hours_queue: im.queue_veh_s / 3600.0,
            vehicle_hours_total: (im.road_veh_s + im.queue_veh_s) / 3600.0,
            max_queue_veh: im.max_queue,
            min_spacing_last_cell_m: if im.max_rho_last > 0.0 {
                1.0 / im.max_rho_last
            } else {
                0.0
            },
            vehicles_out: im.outflow_veh,
        };
        let n = &self.scenario.numerics;
        let summary = Summary {
            scenario: self.scenario.name.clone(),
            seed: self.scenario.seed,
            numerics: NumericsSummary {
                dx: self.grid.dx,
                dt: self.dt,
                order: n.order,
                cfl: n.cfl,
                steps: self.steps,
                substepped_steps: plant.substepped_steps(),
                substeps: plant.substeps(),
            },
            modes: mode_summaries,
            uncertainty: UncertaintySummary {
                enabled: self.scenario.uncertainty.enabled,
                draws: self.draws.clone(),
            },
            conservation,
            attack: AttackSummary {
                kind: at.kind,
                onset_s: (at.kind != AttackKind::None)
                    .then_some(at.onset_s)
                    .flatten(),
                effective_s,
            },
            detection,
            impact,
            supervisor_switches: self
                .supervisor
                .switches()
                .iter()
                .map(|s| SwitchSummary {
                    t: s.t,
                    from: s.from,
                    to: s.to,
                })
                .collect(),
            fallback_steps: plant.fallback_steps(),
            warnings: warning_text,
        };
        RunResult {
            scenario: self.scenario,
            summary,
            timeseries: self.timeseries,
            fields: self.fields,
        }
    }
}

/// The channel's attack settings from the scenario.
fn attack_settings(scenario: &Scenario) -> AttackSettings {
    let at = &scenario.attack;
    match at.kind {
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
    }
}

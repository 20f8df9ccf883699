//! The one place that builds a run from a scenario: the plant, the meter, the supervisor, the
//! channel, the sensors, the uncertainty processes, the residual generator and the decision rule
//! (all for [`Simulation`]), and the inputs of the design report ([`design_inputs`]). The CLI,
//! calibration, campaigns and the bindings all go through it.

use std::f64::consts::TAU;
use std::sync::Arc;

use rampguard_control::{Channel, RampMeter, Supervisor};
use rampguard_design::DesignInputs;
use rampguard_detect::nonlinear::{ChannelNoise, ModeModel, NoiseKind, RampLaw};
use rampguard_detect::{
    Decision, DetectorBank, DetectorKind, NonlinearBank, ObserverSettings, ResidualGenerator,
};
use rampguard_model::{ArzPlant, Grid, ModeConstants, ModelError, SensorLayout, mode_index};

use crate::clock::Clock;
use crate::scenario::{FieldError, Scenario};
use crate::schedule::ModeSchedule;
use crate::sensors::SensorSuite;
use crate::simulation::{Detection, ImpactAccumulator, Prepared, Recorder, SimError, Simulation};
use crate::uncertainty::{self, MainlineDemand, SinusoidalForcing};

fn invalid(errors: Vec<FieldError>) -> SimError {
    SimError::Invalid(errors)
}

/// The modes' constants at their nominal `v_f`, in mode order.
pub fn mode_constants(scenario: &Scenario) -> Result<Vec<ModeConstants>, SimError> {
    scenario
        .modes
        .iter()
        .map(|m| m.constants(&scenario.segment, 0.0))
        .collect::<Result<_, _>>()
        .map_err(|ModelError::Invalid(e)| invalid(vec![e]))
}

/// The plant's grid: the cell size closest to `numerics.dx` that divides the segment.
pub fn plant_grid(scenario: &Scenario) -> Grid {
    Grid::with_dx(scenario.segment.length, scenario.numerics.dx)
}

/// The residual generator of `[detector]`, reading `layout` (resolved on the plant's grid),
/// sampled every `dt`.
pub fn generator(
    scenario: &Scenario,
    consts: &[ModeConstants],
    layout: &SensorLayout,
    dt: f64,
) -> Result<Box<dyn ResidualGenerator>, SimError> {
    let d = &scenario.detector;
    match d.kind {
        DetectorKind::Backstepping => {
            // the observers' V travels upstream at v* h: a free-flow mode (h <= 0) has none
            let free: Vec<FieldError> = consts
                .iter()
                .enumerate()
                .filter(|(_, k)| !(k.h > 0.0))
                .map(|(i, k)| {
                    FieldError::new(
                        format!("modes[{i}].rho_star"),
                        rampguard_model::field::num(k.rho_star),
                        format!(
                            "gives h = (gamma p* - v*)/v* = {:.3} <= 0 (free flow): the observers \
                             of detector.kind = \"backstepping\" need congested modes (simulate \
                             runs it without detectors)",
                            k.h
                        ),
                    )
                })
                .collect();
            if !free.is_empty() {
                return Err(invalid(free));
            }
            // one observer per admissible mode, at the nominal v_f (the detector does not know
            // the drawn offsets), reading the outlet flow
            let modes: Vec<(u32, ModeConstants)> = consts
                .iter()
                .enumerate()
                .map(|(i, c)| (i as u32 + 1, *c))
                .collect();
            let settings = ObserverSettings {
                gains: d.gains,
                lambda: d.lambda,
                dx: scenario.detector_dx(),
                order: if scenario.detector_order() == 1 {
                    rampguard_model::Order::First
                } else {
                    rampguard_model::Order::Second
                },
            };
            let outlet = layout.outlet_flow().ok_or_else(|| {
                invalid(vec![FieldError::new(
                    "sensors",
                    "(no outlet flow)",
                    "detector.kind = \"backstepping\" reads the outlet flow y",
                )])
            })?;
            let bank = DetectorBank::new(&modes, settings, dt)
                .map_err(|e| invalid(vec![FieldError::new("detector.dx", "", e.to_string())]))?;
            Ok(Box::new(bank.reading_outlet(outlet)))
        }
        DetectorKind::Nonlinear => {
            // what the monitor knows of its own system: the nominal modes, every mode's law,
            // the sensors and their noise, the supervisor's delay (never the drawn offsets)
            let ctl = &scenario.control;
            let sign = match ctl.sign {
                rampguard_model::FeedbackSign::Negative => -1.0,
                rampguard_model::FeedbackSign::Paper => 1.0,
            };
            let models: Vec<ModeModel> = scenario
                .modes
                .iter()
                .zip(consts)
                .zip(&ctl.gains)
                .map(|((m, c), &k)| ModeModel {
                    id: m.id,
                    v_f: m.v_f,
                    rho_star: c.rho_star,
                    law: RampLaw {
                        k,
                        q_star: c.q_star,
                        sign,
                        u_min: ctl.u_min,
                        u_max: ctl.u_max,
                    },
                })
                .collect();
            let u = &scenario.uncertainty;
            let kind = match u.noise.kind {
                crate::uncertainty::NoiseKind::Uniform => NoiseKind::Uniform,
                crate::uncertainty::NoiseKind::Gaussian => NoiseKind::Gaussian,
            };
            let sensors = scenario.sensor_list();
            let on = u.enabled && u.noise.enabled;
            let noise: Vec<ChannelNoise> = layout
                .channels()
                .iter()
                .map(|c| ChannelNoise {
                    kind,
                    level: if on {
                        sensors[c.sensor].noise_level.unwrap_or(u.noise.level)
                    } else {
                        0.0
                    },
                })
                .collect();
            let mut settings = d.nonlinear;
            settings.inlet = Some(settings.inlet.unwrap_or(scenario.numerics.inlet));
            let bank = NonlinearBank::new(
                scenario.segment,
                &models,
                layout,
                &noise,
                scenario.supervisor.identification_delay_s,
                dt,
                settings,
            )
            .map_err(|e| match e {
                rampguard_detect::DetectError::InvalidSettings { errors } => invalid(errors),
                e => invalid(vec![FieldError::new("detector", "", e.to_string())]),
            })?;
            Ok(Box::new(bank))
        }
    }
}

/// The loop of `scenario` (validated by [`crate::prepare`]), with the detectors on or off.
pub fn simulation<R: Recorder>(
    scenario: &Scenario,
    prepared: &Prepared,
    detect: bool,
    recorder: R,
) -> Result<Simulation<R>, SimError> {
    let seg = scenario.segment;
    let consts = mode_constants(scenario)?;
    let n_modes = consts.len();
    let clock = Clock::of(scenario).map_err(invalid)?;
    let dt = clock.loop_dt;
    let draws = uncertainty::draw(&scenario.uncertainty, n_modes, scenario.seed);
    let diagrams: Vec<_> = scenario
        .modes
        .iter()
        .zip(&draws.v_f_offsets)
        .map(|(m, &dv)| m.diagram(&seg, dv))
        .collect();
    let grid = plant_grid(scenario);
    let n = &scenario.numerics;

    // plant at the initial mode, perturbed about its equilibrium
    let alpha = scenario.schedule.initial_mode;
    let ia = mode_index(alpha);
    let mut plant = ArzPlant::new(
        &seg,
        diagrams[ia],
        consts[ia].rho_star,
        grid,
        n.step_settings(),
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

    // control side
    let q_stars: Vec<f64> = consts.iter().map(|c| c.q_star).collect();
    let meter = RampMeter::new(scenario.control.laws(&q_stars))?;
    let supervisor = Supervisor::new(scenario.supervisor, alpha)?;
    let channel = Channel::new(scenario.attack, n_modes as u32)?;

    // uncertainty
    let u = &scenario.uncertainty;
    let sensors = SensorSuite::new(&scenario.sensor_list(), grid, u, scenario.seed);
    let mut forcing = draws.forcing_phase.map(|phi| {
        SinusoidalForcing::new(&x, seg.length, u.forcing.amplitude, u.forcing.period_s, phi)
    });
    if let Some(f) = forcing.as_mut() {
        f.set_equilibrium(consts[ia].q_star, consts[ia].v_star);
    }
    let mainline = MainlineDemand::new(&u.mainline, draws.mainline_phase);

    // detection: what the monitor knows
    let detection = if detect {
        let generator = generator(scenario, &consts, sensors.layout(), dt)?;
        let decision = Decision::new(scenario.decision, dt, scenario.output.dt)
            .map_err(|e| invalid(vec![FieldError::new("decision", "", e.to_string())]))?;
        Some(Detection {
            generator,
            decision,
            alarms: Vec::new(),
            alarm_hypotheses: Vec::new(),
            best_named: None,
            best_name: String::new(),
            best: 0,
        })
    } else {
        None
    };

    Ok(Simulation {
        scenario: Arc::new(scenario.clone()),
        prepared: Arc::new(prepared.clone()),
        clock,
        k: 0,
        alpha,
        consts: Arc::new(consts),
        diagrams: Arc::new(diagrams),
        draws,
        schedule: ModeSchedule::new(&scenario.schedule),
        mainline,
        plant,
        meter,
        supervisor,
        channel,
        sensors,
        forcing,
        detection,
        impact: ImpactAccumulator::default(),
        recorder,
        agent: None,
        sensed: None,
    })
}

/// The inputs of the design report (`rampguard design`): the segment, modes, gains and sign,
/// the `v_f` half-width in effect, and the detector as the run would build it (its gains,
/// `lambda` and cell size `detector.dx`, else `max(numerics.dx, 10 m)`).
pub fn design_inputs(scenario: &Scenario) -> DesignInputs {
    DesignInputs {
        segment: scenario.segment,
        modes: scenario.modes.clone(),
        gains: scenario.control.gains.clone(),
        sign: scenario.control.sign,
        vf_half_width: scenario.uncertainty.v_f_half_width(),
        detector_dx: scenario.detector_dx(),
        kind: scenario.detector.gains,
        lambda: scenario.detector.lambda,
        search: Default::default(),
    }
}

//! The one place that builds a run from a scenario: the plant, the meter, the supervisor, the
//! channel, the sensors, the uncertainty processes, the residual generator and the decision rule
//! (all for [`Simulation`]), and the inputs of the design report ([`design_inputs`]). The CLI,
//! calibration, campaigns and the bindings all go through it.

use std::f64::consts::TAU;
use std::sync::Arc;

use rampguard_attack::Channel;
use rampguard_control::MeterKind;
use rampguard_design::DesignInputs;
use rampguard_model::{ArzPlant, Grid, ModeConstants, ModelError, mode_index};

use crate::clock::Clock;
use crate::knowledge;
use crate::road::Road;
use crate::scenario::{FieldError, Scenario};
use crate::schedule::ModeSchedule;
use crate::sensors::SensorSuite;
use crate::simulation::ramp::RampQueue;
use crate::simulation::{Detection, ImpactAccumulator, Prepared, Recorder, SimError, Simulation};
use crate::uncertainty::{self, MainlineDemand, SinusoidalForcing};

fn invalid(errors: Vec<FieldError>) -> SimError {
    SimError::Invalid(errors)
}

/// The model's mode constants at their nominal `v_f`, in mode order (what the operator's side
/// uses: the set points `q*`, `v*`).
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

impl<R: Recorder> Simulation<R> {
    /// Builds the loop of `scenario` (validated by [`crate::prepare()`]) with the detectors on or off.
    pub fn new(
        scenario: &Scenario,
        prepared: &Prepared,
        detect: bool,
        recorder: R,
    ) -> Result<Self, SimError> {
        simulation(scenario, prepared, detect, recorder)
    }
}

/// The loop of `scenario` (validated by [`crate::prepare()`]), with the detectors on or off.
pub fn simulation<R: Recorder>(
    scenario: &Scenario,
    prepared: &Prepared,
    detect: bool,
    recorder: R,
) -> Result<Simulation<R>, SimError> {
    let clock = Clock::of(scenario).map_err(invalid)?;
    let dt = clock.loop_dt;
    // the operator's side, from what the operator knows
    let operator = knowledge::operator(scenario, &clock)?;
    let consts = operator.constants().to_vec();
    let n_modes = consts.len();
    // the road's side: [plant] applied, and the run's draws
    let road = Road::of(scenario);
    let seg = road.segment;
    let road_consts: Vec<ModeConstants> = (0..n_modes)
        .map(|i| road.constants(i, 0.0))
        .collect::<Result<_, _>>()
        .map_err(|ModelError::Invalid(e)| invalid(vec![e]))?;
    let draws = uncertainty::draw(&scenario.uncertainty, n_modes, scenario.seed);
    let diagrams: Vec<_> = draws
        .v_f_offsets
        .iter()
        .enumerate()
        .map(|(i, &dv)| road.diagram(i, dv))
        .collect();
    let grid = plant_grid(scenario);
    let n = &scenario.numerics;

    // plant at the initial mode, perturbed about the road's equilibrium
    let alpha = scenario.schedule.initial_mode;
    let ia = mode_index(alpha);
    let eq = road_consts[ia];
    let mut step_settings = n.step_settings();
    step_settings.inlet = road.inlet;
    let mut plant = ArzPlant::new(&seg, diagrams[ia], eq.rho_star, grid, step_settings, dt)?;
    let a = scenario.initial.perturbation;
    let x: Vec<f64> = plant.centres().to_vec();
    let q0: Vec<f64> = x
        .iter()
        .map(|x| eq.q_star * (1.0 + a * (TAU * x / seg.length).sin()))
        .collect();
    let v0: Vec<f64> = x
        .iter()
        .map(|x| eq.v_star * (1.0 + a * (TAU * x / seg.length).cos()))
        .collect();
    plant.set_flux_velocity(&q0, &v0)?;

    // control side: the operator's; the channel carries the road's attack
    let meter = operator.meter().map_err(|e| invalid(e.into()))?;
    let supervisor = operator.supervisor(alpha).map_err(|e| invalid(e.into()))?;
    let channel = Channel::new(scenario.attack, n_modes as u32)?;

    // uncertainty
    let u = &scenario.uncertainty;
    let sensors = SensorSuite::new(
        &scenario.sensor_list(),
        &road.noise_levels,
        grid,
        u,
        scenario.seed,
    )
    .with_periods(&scenario.sensor_periods(), dt);
    let mut forcing = draws.forcing_phase.map(|phi| {
        SinusoidalForcing::new(&x, seg.length, u.forcing.amplitude, u.forcing.period_s, phi)
    });
    if let Some(f) = forcing.as_mut() {
        f.set_equilibrium(eq.q_star, eq.v_star);
    }
    let mainline = MainlineDemand::new(&u.mainline, draws.mainline_phase).with_profile(
        scenario
            .demand
            .as_ref()
            .map(crate::demand::DemandSettings::mainline_profile),
    );

    let ramp = (scenario.control.meter == MeterKind::Physical).then(|| {
        let q_stars: Vec<f64> = consts.iter().map(|c| c.q_star).collect();
        let d = scenario.demand.as_ref();
        RampQueue::new(
            &scenario.control,
            &q_stars,
            d.is_some(),
            d.and_then(crate::demand::DemandSettings::ramp_profile),
        )
    });

    // detection: built from what the operator knows
    let detection = if detect {
        let generator = operator.generator().map_err(|e| invalid(e.into()))?;
        let decision = operator.decision().map_err(|e| invalid(e.into()))?;
        Some(Detection {
            generator,
            decision,
            alarms: Vec::new(),
            alarm_hypotheses: Vec::new(),
            hypothesis: None,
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
        road_consts: Arc::new(road_consts),
        diagrams: Arc::new(diagrams),
        draws,
        schedule: ModeSchedule::new(&scenario.schedule),
        mainline,
        ramp,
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

/// Each sensor channel's aggregation period \[s\] (`[[sensors]] period_s` of its sensor;
/// `None`: every loop step), in channel order.
pub fn channel_periods(scenario: &Scenario) -> Vec<Option<f64>> {
    let periods = scenario.sensor_periods();
    rampguard_model::SensorLayout::new(&scenario.sensor_list(), plant_grid(scenario))
        .channels()
        .iter()
        .map(|c| periods.get(c.sensor).copied().flatten())
        .collect()
}

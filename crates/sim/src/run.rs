//! One run of a scenario, above the loop: the attacked (or nominal) run, its nominal twin and
//! the measured causal bound ([`crate::causal`]), and the outputs its recorders keep. The CLI's
//! `run` and `simulate`, the Python bindings and the tests call it; the loop itself
//! ([`crate::simulation`]) knows nothing of twins or bounds.

use crate::causal::{CleanRecorder, first_departure};
use crate::scenario::Scenario;
use crate::schema::InputsHeader;
use crate::simulation::{
    InputsLog, InputsRecorder, Recorder, RunRecorder, RunResult, SimError, Simulation, prepare,
};

/// Runs `scenario` with detection after [`prepare()`]; `progress(step, steps)` is called now and
/// then. With an attack, the nominal twin (same seed, attack off) is simulated too, and the
/// causal bound is measured against it ([`crate::causal`]).
pub fn run(
    scenario: &Scenario,
    progress: Option<&mut dyn FnMut(usize, usize)>,
) -> Result<RunResult, SimError> {
    run_with(scenario, true, progress)
}

/// [`run`] with the detectors on or off (`simulate`: off, and no twin).
pub fn run_with(
    scenario: &Scenario,
    detect: bool,
    progress: Option<&mut dyn FnMut(usize, usize)>,
) -> Result<RunResult, SimError> {
    run_recording(scenario, detect, (), progress).map(|(r, ())| r)
}

/// [`run_with`] with `extra` recording beside the run's recorder; returns it filled. With
/// detection and an attack, the nominal twin is simulated and the causal bound measured.
pub fn run_recording<X: Recorder>(
    scenario: &Scenario,
    detect: bool,
    extra: X,
    progress: Option<&mut dyn FnMut(usize, usize)>,
) -> Result<(RunResult, X), SimError> {
    let prepared = prepare(scenario)?;
    let attacked = scenario.attack.kind != rampguard_attack::AttackKind::None;
    if !(detect && attacked) {
        let rec = (RunRecorder::new(scenario), extra);
        let mut sim = Simulation::new(scenario, &prepared, detect, rec)?;
        sim.run_to_end(progress)?;
        return Ok(sim.into_result_with(None, |r| r));
    }
    let (twin_clean, dt) = crate::causal::twin_readings(scenario, &prepared)?;
    let rec = (
        (RunRecorder::new(scenario), extra),
        CleanRecorder::default(),
    );
    let mut sim = Simulation::new(scenario, &prepared, detect, rec)?;
    sim.run_to_end(progress)?;
    let bound = first_departure(&twin_clean, &sim.recorder().1, dt);
    Ok(sim.into_result_with(Some(bound), |(pair, _)| pair))
}

/// [`crate::run_with`] that also records the detector's inputs of every loop step.
pub fn run_with_inputs(
    scenario: &Scenario,
    detect: bool,
    progress: Option<&mut dyn FnMut(usize, usize)>,
) -> Result<(RunResult, InputsLog), SimError> {
    let (result, inputs) = run_recording(scenario, detect, InputsRecorder::default(), progress)?;
    // the loop's dt (the clock of a scenario that just ran)
    let dt = crate::Clock::of(scenario)
        .map_err(SimError::Invalid)?
        .loop_dt;
    let header = InputsHeader::new(&scenario.name, scenario.seed, dt, result.channels.clone())
        .with_periods(crate::build::channel_periods(scenario));
    Ok((result, InputsLog { header, inputs }))
}

//! One run of a scenario, above the loop: the attacked (or nominal) run, its nominal twin and
//! the measured causal bound ([`crate::causal`]), and the outputs its recorders keep. The CLI's
//! `run` and `simulate`, the Python bindings and the tests call it; the loop itself
//! ([`crate::simulation`]) knows nothing of twins or bounds.

use crate::causal::{CleanRecorder, LastClean, TwinFollower, first_departure};
use crate::output::{RunStream, StreamError, StreamStats};
use crate::scenario::Scenario;
use crate::schema::InputsHeader;
use crate::simulation::{
    InputsLog, InputsRecorder, Prepared, Recorder, RunRecorder, RunResult, SimError, Simulation,
    prepare,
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

/// Loop steps between two drains of a streamed run's recorders into its files.
const DRAIN_EVERY: usize = 512;

/// A run whose rows were streamed to disk ([`run_streamed`]): everything of a [`RunResult`] but
/// the rows.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamedRun {
    /// The resolved scenario.
    pub scenario: Scenario,
    /// Summary.
    pub summary: crate::schema::Summary,
    /// The residual generator's component names (timeseries columns), empty without detection.
    pub components: Vec<String>,
    /// The sensor channels' column names (`flow_1000m`, ...).
    pub channels: Vec<String>,
    /// What the written rows showed.
    pub stats: StreamStats,
}

/// Why a streamed run failed.
#[derive(Debug, thiserror::Error)]
pub enum StreamedRunError {
    /// The run itself failed.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// A file could not be written.
    #[error(transparent)]
    Io(#[from] StreamError),
}

/// [`run_with_inputs`] in memory bounded whatever `t_end`: `timeseries.csv`, `fields.csv` and
/// `inputs.jsonl` are written into `dir` as the run goes ([`RunStream`]), with the bytes
/// [`crate::write_outputs`] and [`InputsLog::write_file`] would write; with detection and an
/// attack, the nominal twin is stepped along ([`TwinFollower`]) for the measured causal bound.
/// `summary.json` and `scenario.toml` are left to the caller ([`crate::output::write_summary`],
/// [`crate::output::write_scenario`]), who may add to the summary. `prepared` is
/// [`prepare()`]`(scenario)` (the CLI prepares before it opens the directory).
pub fn run_streamed(
    scenario: &Scenario,
    prepared: &Prepared,
    detect: bool,
    dir: &std::path::Path,
    progress: Option<&mut dyn FnMut(usize, usize)>,
) -> Result<StreamedRun, StreamedRunError> {
    let attacked = scenario.attack.kind != rampguard_attack::AttackKind::None;
    let mut twin = if detect && attacked {
        Some(TwinFollower::new(scenario, prepared)?)
    } else {
        None
    };
    let rec = (
        RunRecorder::streaming(scenario),
        (InputsRecorder::default(), LastClean::default()),
    );
    let mut sim = Simulation::new(scenario, prepared, detect, rec)?;
    let dt = sim.dt();
    let header = InputsHeader::new(&scenario.name, scenario.seed, dt, sim.sensor_columns())
        .with_periods(crate::build::channel_periods(scenario));
    let components = sim.component_labels();
    let channels = sim.sensor_columns();
    let mut stream = RunStream::create(dir, components.clone(), channels.clone(), Some(&header))?;
    let mut progress = progress;
    let report_every = (sim.steps() / 200).max(1);
    let mut k = 0usize;
    while !sim.done() {
        sim.step()?;
        k += 1;
        let (run_rec, (inputs, clean)) = sim.recorder_mut();
        if let Some(t) = twin.as_mut() {
            t.follow(clean)?;
        }
        if k.is_multiple_of(DRAIN_EVERY) {
            stream.drain(run_rec, Some(inputs))?;
        }
        if let Some(p) = progress.as_mut()
            && k.is_multiple_of(report_every)
        {
            p(k, sim.steps());
        }
    }
    let (run_rec, (inputs, _)) = sim.recorder_mut();
    stream.drain(run_rec, Some(inputs))?;
    let stats = stream.finish()?;
    let bound = twin.map(|t| t.bound());
    let (summary, _, scenario) = sim.finish_with_bound(bound);
    Ok(StreamedRun {
        scenario,
        summary,
        components,
        channels,
        stats,
    })
}

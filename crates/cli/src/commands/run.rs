//! `rampguard run` (the main job: detection, plots, report) and `rampguard simulate` (the closed
//! loop alone).

use std::io::IsTerminal;
use std::path::Path;
use std::time::Instant;

use rampguard_sim::output::{write_scenario, write_summary};
use rampguard_sim::run_streamed;
use rampguard_sim::{Clock, RunDir, RunDirError, Scenario, StreamedRun, StreamedRunError};

use crate::args::{RunArgs, SimulateArgs};
use crate::commands::{Loaded, load, load_decided, out_dir};
use crate::failure::Failure;
use crate::print::{self, Out, say};

pub fn run(a: RunArgs) -> Result<(), Failure> {
    let loaded = load_decided(&a.scenario, a.calibration.as_deref())?;
    let scenario = &loaded.scenario;
    let out = out_dir(a.out.as_deref(), scenario, &a.scenario.scenario, "")?;
    let (mut dir, prepared) = ready(&out, scenario, a.force)?;
    let (result, wall) = simulate_to(&loaded, &prepared, true, &dir)?;
    if !a.no_plots
        && let Err(e) = rampguard_report::render_run(dir.staging())
    {
        print::warn(&format!("warning: plots not drawn: {e}"));
    }
    let written = commit(&mut dir)?;
    let mut o = Out::stdout();
    print::run_summary(&mut o, &result, &out, &written, wall);
    o.finish()
}

pub fn simulate(a: SimulateArgs) -> Result<(), Failure> {
    let loaded = load(&a.scenario)?;
    let scenario = &loaded.scenario;
    let out = out_dir(a.out.as_deref(), scenario, &a.scenario.scenario, "")?;
    let (mut dir, prepared) = ready(&out, scenario, a.force)?;
    let (result, wall) = simulate_to(&loaded, &prepared, false, &dir)?;
    let written = commit(&mut dir)?;
    let s = &result.summary;
    let mut o = Out::stdout();
    say!(
        o,
        "{}: {} steps of {:.4} s in {wall:.2} s wall; outputs in {} ({})",
        scenario.name,
        s.numerics.steps,
        s.numerics.dt,
        out.display(),
        written.join(", ")
    );
    o.finish()
}

fn dir_failure(e: RunDirError) -> Failure {
    match e {
        e @ RunDirError::Other { .. } => Failure::input(e.to_string()),
        RunDirError::Locked(e) => e.into(),
        e @ RunDirError::Io { .. } => Failure::io(e.to_string()),
    }
}

/// `out` readied (and the scenario prepared) before any simulation (validation comes first: the scenario was loaded):
/// locked (a second writer is exit 2), another scenario's outputs refused without `force`
/// (exit 2), an unwritable directory exit 3; an earlier run of the same scenario name is
/// replaced, and a note says how it differed.
fn ready(
    out: &Path,
    scenario: &Scenario,
    force: bool,
) -> Result<(RunDir, rampguard_sim::Prepared), Failure> {
    // every check of the scenario, the gains' stability included (milliseconds), comes first
    let prepared = rampguard_sim::prepare(scenario)?;
    let dir = RunDir::open(out, scenario, force).map_err(dir_failure)?;
    if let Some(how) = dir.replaces() {
        print::warn(&format!(
            "note: {} held an earlier run of `{}` ({how}): its outputs are replaced",
            out.display(),
            scenario.name
        ));
    }
    Ok((dir, prepared))
}

/// Moves the staged outputs into place; the names written.
fn commit(dir: &mut RunDir) -> Result<Vec<String>, Failure> {
    dir.commit().map_err(dir_failure)
}

/// Runs the scenario (detection on or off) with a progress bar on terminals, its rows streamed
/// into the staging directory of `dir` as it goes (memory bounded whatever `t_end`), then
/// writes `summary.json` and `scenario.toml` there; returns the result and the wall time.
fn simulate_to(
    loaded: &Loaded,
    prepared: &rampguard_sim::Prepared,
    detect: bool,
    dir: &RunDir,
) -> Result<(StreamedRun, f64), Failure> {
    let scenario = &loaded.scenario;
    let start = Instant::now();
    let bar = progress_bar(scenario);
    let mut tick = |k: usize, n: usize| {
        if let Some(b) = &bar {
            b.set_length(n as u64);
            b.set_position(k as u64);
        }
    };
    let staging = dir.staging();
    let io_failure = |e: &dyn std::fmt::Display| {
        Failure::io(format!(
            "cannot write the outputs into {}: {e} (the directory is left as it was)",
            dir.dir().display()
        ))
    };
    let result = run_streamed(scenario, prepared, detect, staging, Some(&mut tick));
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let mut result = match result {
        Ok(r) => r,
        Err(StreamedRunError::Sim(e)) => return Err(e.into()),
        Err(StreamedRunError::Io(e)) => return Err(io_failure(&e)),
    };
    result
        .summary
        .defaulted_sections
        .clone_from(&loaded.defaulted);
    let wall = start.elapsed().as_secs_f64();
    write_summary(staging, &result.summary)
        .and_then(|()| write_scenario(staging, &result.scenario))
        .map_err(|e| io_failure(&e))?;
    for w in &result.summary.warnings {
        print::warn(&format!("warning: {w}"));
    }
    Ok((result, wall))
}

/// A bar on stderr, only for a terminal and a run long enough to need one.
fn progress_bar(scenario: &Scenario) -> Option<indicatif::ProgressBar> {
    if !std::io::stderr().is_terminal() {
        return None;
    }
    let cells = scenario.segment.length / scenario.numerics.dx;
    let steps = Clock::of(scenario).ok()?.steps as f64;
    if cells * steps < 2e6 {
        return None;
    }
    let bar = indicatif::ProgressBar::new(steps as u64);
    bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
    Some(bar)
}

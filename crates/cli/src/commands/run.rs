//! `rampguard run` (the main job: detection, plots, report) and `rampguard simulate` (the closed
//! loop alone).

use std::io::IsTerminal;
use std::time::Instant;

use rampguard_sim::run_with_inputs;
use rampguard_sim::{Clock, RunDirError, Scenario, prepare_run_dir, write_outputs};

use crate::args::{RunArgs, SimulateArgs};
use crate::commands::{load, load_decided, out_dir};
use crate::failure::Failure;
use crate::print;

pub fn run(a: RunArgs) -> Result<(), Failure> {
    let scenario = load_decided(&a.scenario, a.calibration.as_deref())?;
    let out = out_dir(a.out.as_deref(), &scenario, &a.scenario.scenario, "");
    ready(&out, &scenario, a.force)?;
    let (result, wall) = simulate_to(&scenario, true, &out)?;
    if !a.no_plots
        && let Err(e) = rampguard_report::render_run(&out)
    {
        eprintln!("warning: plots not drawn: {e}");
    }
    print::run_summary(&result, &out, wall);
    Ok(())
}

pub fn simulate(a: SimulateArgs) -> Result<(), Failure> {
    let scenario = load(&a.scenario)?;
    let out = out_dir(a.out.as_deref(), &scenario, &a.scenario.scenario, "");
    ready(&out, &scenario, a.force)?;
    let (result, wall) = simulate_to(&scenario, false, &out)?;
    let s = &result.summary;
    println!(
        "{}: {} steps of {:.4} s in {wall:.2} s wall; outputs in {}",
        scenario.name,
        s.numerics.steps,
        s.numerics.dt,
        out.display()
    );
    Ok(())
}

/// `out` readied before any simulation (validation comes first: the scenario was loaded):
/// another scenario's outputs refused without `force` (exit 2), an unwritable directory exit 3.
fn ready(out: &std::path::Path, scenario: &Scenario, force: bool) -> Result<(), Failure> {
    // every check of the scenario, the gains' stability included (milliseconds), comes first
    rampguard_sim::prepare(scenario)?;
    match prepare_run_dir(out, scenario, force) {
        Ok(()) => Ok(()),
        Err(e @ RunDirError::Other { .. }) => Err(Failure::input(e.to_string())),
        Err(e @ RunDirError::Io { .. }) => Err(Failure::io(e.to_string())),
    }
}

/// Runs `scenario` (detection on or off) with a progress bar on terminals and writes its
/// outputs into `out`; returns the result and the wall time.
fn simulate_to(
    scenario: &Scenario,
    detect: bool,
    out: &std::path::Path,
) -> Result<(rampguard_sim::RunResult, f64), Failure> {
    let start = Instant::now();
    let bar = progress_bar(scenario);
    let mut tick = |k: usize, n: usize| {
        if let Some(b) = &bar {
            b.set_length(n as u64);
            b.set_position(k as u64);
        }
    };
    let result = run_with_inputs(scenario, detect, Some(&mut tick));
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let (result, inputs) = result?;
    let wall = start.elapsed().as_secs_f64();
    write_outputs(out, &result)
        .and_then(|()| inputs.write_file(&out.join("inputs.jsonl")))
        .map_err(|e| {
            Failure::io(format!(
                "cannot write the outputs into {}: {e}",
                out.display()
            ))
        })?;
    for w in &result.summary.warnings {
        eprintln!("warning: {w}");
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

//! `rampguard`: run ramp-metering scenarios under switching attacks.
//!
//! Exit codes: 0 ran, 1 numerical breakdown, 2 bad input.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use rampguard_sim::{DEFAULT_PRESET, RunResult, Scenario, SimError, presets, run, write_outputs};

#[derive(Parser)]
#[command(
    name = "rampguard",
    version,
    about = "Freeway ramp metering under switching attacks"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario (preset name or TOML file) and write its outputs.
    Simulate(RunArgs),
    /// As `simulate`, with the attack of the scenario, and a summary (default preset `fdi`).
    Run(RunArgs),
    /// List the presets, or print one as TOML.
    Presets {
        /// Preset to print.
        name: Option<String>,
    },
}

#[derive(Args)]
struct RunArgs {
    /// Preset name or scenario file.
    #[arg(default_value = DEFAULT_PRESET)]
    scenario: String,
    /// Output directory (default `out/<scenario name>`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Master seed (overrides `seed`).
    #[arg(long)]
    seed: Option<u64>,
    /// `path=value` override, e.g. `--set numerics.t_end=60` (repeatable).
    #[arg(long = "set", value_name = "PATH=VALUE")]
    sets: Vec<String>,
}

/// A failure with its exit code.
struct Failure {
    code: u8,
    lines: Vec<String>,
}

impl Failure {
    fn input(lines: Vec<String>) -> Self {
        Self { code: 2, lines }
    }
}

impl From<anyhow::Error> for Failure {
    fn from(e: anyhow::Error) -> Self {
        Self {
            code: 2,
            lines: vec![format!("error: {e:#}")],
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Simulate(a) => simulate(a, false),
        Command::Run(a) => simulate(a, true),
        Command::Presets { name } => list_presets(name),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            for l in f.lines {
                eprintln!("{l}");
            }
            ExitCode::from(f.code)
        }
    }
}

fn list_presets(name: Option<String>) -> Result<(), Failure> {
    match name {
        Some(n) => {
            let text = presets::get(&n).ok_or_else(|| {
                Failure::input(vec![format!(
                    "error: unknown preset `{n}`; presets: {}",
                    presets::names().join(", ")
                )])
            })?;
            print!("{text}");
        }
        None => {
            for n in presets::names() {
                let s = Scenario::load(n).map_err(|e| Failure::input(vec![e.to_string()]))?;
                let default = if n == DEFAULT_PRESET {
                    " (default)"
                } else {
                    ""
                };
                println!("{n:<12} {}{default}", s.description);
            }
        }
    }
    Ok(())
}

fn simulate(args: RunArgs, summary: bool) -> Result<(), Failure> {
    let mut sets = args.sets.clone();
    if let Some(seed) = args.seed {
        sets.push(format!("seed={seed}"));
    }
    let scenario = Scenario::load_with_overrides(&args.scenario, &sets)
        .map_err(|e| Failure::input(vec![format!("error: {e}")]))?;
    let name = if scenario.name.is_empty() {
        std::path::Path::new(&args.scenario)
            .file_stem()
            .map_or_else(|| "run".to_string(), |s| s.to_string_lossy().into_owned())
    } else {
        scenario.name.clone()
    };
    let out = args.out.unwrap_or_else(|| PathBuf::from("out").join(&name));

    let start = Instant::now();
    let bar = progress_bar(&scenario);
    let mut tick = |k: usize, n: usize| {
        if let Some(b) = &bar {
            b.set_length(n as u64);
            b.set_position(k as u64);
        }
    };
    let result = run(&scenario, Some(&mut tick));
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let result = match result {
        Ok(r) => r,
        Err(SimError::Invalid(errors)) => {
            let mut lines = vec!["error: invalid scenario:".to_string()];
            lines.extend(errors.iter().map(|e| format!("  {e}")));
            return Err(Failure::input(lines));
        }
        Err(e @ SimError::Step(_)) => {
            return Err(Failure {
                code: 1,
                lines: vec![format!("error: {e}")],
            });
        }
    };
    let wall = start.elapsed().as_secs_f64();
    write_outputs(&out, &result)
        .with_context(|| format!("cannot write the outputs into {}", out.display()))
        .map_err(|e| Failure {
            code: 1,
            lines: vec![format!("error: {e:#}")],
        })?;
    for w in &result.summary.warnings {
        eprintln!("warning: {w}");
    }
    if summary {
        print_summary(&result, &out, wall);
    } else {
        println!(
            "{}: {} steps of {:.4} s in {wall:.2} s wall; outputs in {}",
            name,
            result.summary.numerics.steps,
            result.summary.numerics.dt,
            out.display()
        );
    }
    Ok(())
}

/// A bar on stderr, only for a terminal and a run long enough to need one.
fn progress_bar(scenario: &Scenario) -> Option<indicatif::ProgressBar> {
    if !std::io::stderr().is_terminal() {
        return None;
    }
    let cells = scenario.segment.length / scenario.numerics.dx;
    let steps = scenario.numerics.t_end / rampguard_sim::simulation::run_dt(scenario)?;
    if cells * steps < 2e6 {
        return None;
    }
    let bar = indicatif::ProgressBar::new(steps as u64);
    bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
    Some(bar)
}

fn print_summary(r: &RunResult, out: &std::path::Path, wall: f64) {
    let s = &r.summary;
    let (ymin, ymax) = r
        .timeseries
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
            (lo.min(x.y), hi.max(x.y))
        });
    println!("scenario      {} (seed {})", s.scenario, s.seed);
    println!(
        "numerics      dx = {} m, dt = {:.4} s, order {}, {} steps",
        s.numerics.dx, s.numerics.dt, s.numerics.order, s.numerics.steps
    );
    println!(
        "conservation  relative error {:.3e} (in {:.2}, out {:.2}, queue {:.2} veh)",
        s.conservation.relative_error,
        s.conservation.inflow,
        s.conservation.outflow,
        s.conservation.queue_end
    );
    let eff = s
        .attack
        .effective_s
        .map_or_else(|| "never".to_string(), |t| format!("{t:.2} s"));
    println!("attack        {}, effective at {eff}", s.attack.kind);
    println!("outflow y     [{ymin:.4}, {ymax:.4}] veh/s");
    println!("detectors     not yet implemented");
    println!("fallbacks     {} first-order steps", s.fallback_steps);
    println!("wall time     {wall:.2} s");
    println!("outputs       {}", out.display());
}

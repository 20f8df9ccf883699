//! `rampguard`: run ramp-metering scenarios under switching attacks.
//!
//! The binary parses ([`args`]), wires ([`commands`]) and prints ([`print`](mod@print)); the
//! libraries do the work. Exit codes ([`failure`]): 0 ran, 1 numerical breakdown, 2 bad input.

mod args;
mod commands;
mod failure;
mod print;

use std::process::ExitCode;

use clap::Parser;

use crate::args::{Cli, Command};

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Simulate(a) => commands::run::simulate(a),
        Command::Run(a) => commands::run::run(a),
        Command::Presets { name } => commands::presets::presets(name),
        Command::Calibrate(a) => commands::calibrate::calibrate(a),
        Command::Design(a) => commands::design::design(a),
        Command::Report { dir } => commands::report::report(&dir),
        Command::Campaign(a) => commands::campaign::campaign(a),
        Command::Merge {
            dirs,
            out,
            partial,
            force,
        } => commands::campaign::merge(&dirs, &out, partial, force),
        Command::Monitor(a) => commands::monitor::monitor(a),
        Command::Replay(a) => commands::monitor::replay(a),
        Command::Completions { shell } => {
            let mut cmd = <Cli as clap::CommandFactory>::command();
            clap_complete::generate(shell, &mut cmd, "rampguard", &mut std::io::stdout());
            Ok(())
        }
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

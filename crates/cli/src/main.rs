//! `rampguard`: run ramp-metering scenarios under switching attacks.
//!
//! The binary parses ([`args`]), wires ([`commands`]) and prints ([`print`](mod@print)); the
//! libraries do the work. Exit codes: the table of [`failure`] (README.md, "Exit codes"),
//! applied by [`failure::exit`] alone.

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
        Command::Check(a) => commands::check::check(a),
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
        Command::Fit(a) => commands::fit::fit(a),
        Command::Completions { shell } => {
            let mut cmd = <Cli as clap::CommandFactory>::command();
            clap_complete::generate(shell, &mut cmd, "rampguard", &mut std::io::stdout());
            Ok(())
        }
    };
    failure::exit(result)
}

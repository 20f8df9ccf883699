//! `rampguard check`: validate a scenario and print it resolved, without running it.

use crate::args::CheckArgs;
use crate::commands::load_decided;
use crate::failure::Failure;
use crate::print::{self, Out, say};

/// Validates the scenario as `run` would (every rule, the gains' stability included) and
/// prints it resolved on stdout: every section and key with its value, the defaults in place,
/// so that the output runs unchanged. Warnings go to stderr; an invalid scenario is exit 2.
pub fn check(a: CheckArgs) -> Result<(), Failure> {
    let loaded = load_decided(&a.scenario, a.calibration.as_deref())?;
    let scenario = &loaded.scenario;
    let prepared = rampguard_sim::prepare(scenario)?;
    for w in &prepared.warnings {
        print::warn(&format!("warning: {w}"));
    }
    let text = scenario.to_full_toml_string()?;
    let mut o = Out::stdout();
    say!(
        o,
        "# The resolved scenario of {} (valid{}): every key with its value, the defaults in \
         place.",
        a.scenario.scenario,
        match prepared.warnings.len() {
            0 => String::new(),
            n => format!(", {n} warning(s) on stderr"),
        }
    );
    if !loaded.defaulted.is_empty() {
        say!(
            o,
            "# Sections the file leaves out (their defaults are written here): {}.",
            loaded.defaulted.join(", ")
        );
    }
    o.text(format_args!("{text}"));
    o.finish()
}

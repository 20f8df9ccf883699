//! Rust errors as the Python exceptions of `rampguard._errors` (`ScenarioError` with its
//! `problems`, `SimulationError`, `RecordError`), built with the numbers of the Rust error.

use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;

use rampguard_monitor::Refusal;
use rampguard_sim::campaign::CampaignError;
use rampguard_sim::{FieldError, ScenarioError, SimError};

/// An instance of `rampguard._errors.<class>(*args)` as a raisable error.
fn raise<'py>(py: Python<'py>, class: &str, args: impl pyo3::call::PyCallArgs<'py>) -> PyErr {
    let made = py
        .import("rampguard._errors")
        .and_then(|m| m.getattr(class))
        .and_then(|c| c.call1(args));
    match made {
        Ok(e) => PyErr::from_value(e),
        Err(e) => e,
    }
}

/// `ScenarioError(message, problems)` with one `(path, value, rule)` per field error.
pub fn scenario_problems(py: Python<'_>, message: &str, errors: &[FieldError]) -> PyErr {
    let problems: Vec<(String, String, String)> = errors
        .iter()
        .map(|e| (e.path.clone(), e.value.clone(), e.rule.clone()))
        .collect();
    raise(py, "ScenarioError", (message.to_string(), problems))
}

/// The command line's words in a message, in Python's: the options become the keyword
/// arguments of `rampguard.campaign` (`--force` is `force=True`, ...).
fn pythonic(message: &str) -> String {
    [
        ("--force", "force=True"),
        ("--resume", "resume=True"),
        ("another --out", "another out"),
    ]
    .iter()
    .fold(message.to_string(), |m, (cli, py)| m.replace(cli, py))
}

/// A scenario that cannot be obtained or is invalid.
pub fn scenario(py: Python<'_>, e: ScenarioError) -> PyErr {
    match &e {
        ScenarioError::Invalid(errors) => scenario_problems(py, &e.to_string(), errors),
        ScenarioError::Override {
            assignment,
            path,
            message,
        } => {
            // `Scenario.set(path, value)` (or a campaign's `sets`), in Python's words: no
            // `--set`, the path once.
            let value = assignment
                .trim_start()
                .strip_prefix(path.as_str())
                .and_then(|rest| rest.trim_start().strip_prefix('='))
                .map_or("", str::trim);
            let reason = message
                .strip_prefix(&format!("{path}: "))
                .unwrap_or(message);
            let text = format!("cannot set {path} = {value}: {reason}");
            let problems = vec![(path.clone(), value.to_string(), reason.to_string())];
            raise(py, "ScenarioError", (text, problems))
        }
        _ => {
            let problems = vec![(String::new(), String::new(), e.to_string())];
            raise(py, "ScenarioError", (e.to_string(), problems))
        }
    }
}

/// An invalid scenario (`ScenarioError`) or a numerical breakdown (`SimulationError`).
pub fn sim(py: Python<'_>, e: SimError) -> PyErr {
    match &e {
        SimError::Invalid(errors) => scenario_problems(
            py,
            &ScenarioError::Invalid(errors.clone()).to_string(),
            errors,
        ),
        _ => raise(py, "SimulationError", (e.to_string(),)),
    }
}

/// A campaign that cannot run: its scenario (`ScenarioError`), I/O (`OSError`), or a bad
/// option or spec (`ValueError`).
pub fn campaign(py: Python<'_>, e: CampaignError) -> PyErr {
    match e {
        CampaignError::Scenario(e) => scenario(py, e),
        CampaignError::Sim(e) => sim(py, e),
        CampaignError::Io { .. } => PyOSError::new_err(pythonic(&e.to_string())),
        e => PyValueError::new_err(pythonic(&e.to_string())),
    }
}

/// A monitor record refused on input line `line`.
pub fn record(py: Python<'_>, r: &Refusal, line: u64) -> PyErr {
    raise(
        py,
        "RecordError",
        (r.message.clone(), r.kind.name(), r.field.clone(), line),
    )
}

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

/// A scenario that cannot be obtained or is invalid.
pub fn scenario(py: Python<'_>, e: ScenarioError) -> PyErr {
    match &e {
        ScenarioError::Invalid(errors) => scenario_problems(py, &e.to_string(), errors),
        ScenarioError::Override {
            assignment,
            path,
            message,
        } => {
            let value = assignment.split_once('=').map_or("", |(_, v)| v.trim());
            let problems = vec![(path.clone(), value.to_string(), message.clone())];
            raise(py, "ScenarioError", (e.to_string(), problems))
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
        CampaignError::Io { .. } => PyOSError::new_err(e.to_string()),
        e => PyValueError::new_err(e.to_string()),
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

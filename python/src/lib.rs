//! # rampguard-python
//!
//! The Python bindings of rampguard (module `rampguard._core`; the package `rampguard` wraps
//! it): [`scenario`] (`Scenario`, `presets`), [`run`] (`run`, `calibrate`, `campaign`),
//! [`stepping`] (`Simulation`), [`env`] (`EnvCore`, the Gymnasium environment's core),
//! [`monitor`] (`Monitor`), [`fit`] (`fit_fragment`: `rampguard fit`). Long calls release the GIL; errors become the exceptions of
//! `rampguard._errors` with the numbers of the Rust error ([`errors`]).

use pyo3::prelude::*;

pub mod convert;
pub mod env;
pub mod errors;
pub mod external;
pub mod fit;
pub mod monitor;
pub mod run;
pub mod scenario;
pub mod stepping;

/// The extension module `rampguard._core`.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<scenario::PyScenario>()?;
    m.add_class::<stepping::PySimulation>()?;
    m.add_class::<env::EnvCore>()?;
    m.add_class::<monitor::PyMonitor>()?;
    m.add_class::<external::PyExternalPlantLoop>()?;
    m.add_function(wrap_pyfunction!(scenario::presets, m)?)?;
    m.add_function(wrap_pyfunction!(run::run, m)?)?;
    m.add_function(wrap_pyfunction!(run::calibrate, m)?)?;
    m.add_function(wrap_pyfunction!(run::apply_calibration, m)?)?;
    m.add_function(wrap_pyfunction!(run::campaign, m)?)?;
    m.add_function(wrap_pyfunction!(fit::fit_fragment, m)?)?;
    m.add("DEFAULT_U_BOUND", env::DEFAULT_U_BOUND)?;
    // The command line's default scenario (`rampguard run` with no preset).
    m.add("DEFAULT_PRESET", rampguard_sim::DEFAULT_PRESET)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // The crate version and the commit the engines were built from (`rampguard --version`).
    m.add("CODE_VERSION", rampguard_sim::campaign::code_version())?;
    Ok(())
}

//! `rampguard.Scenario`: a scenario from a preset, TOML text or a file, edited with the paths of
//! `--set` (`scenario.set("numerics.dx", 10)`), and `rampguard.presets()`.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use rampguard_sim::overrides::{get_path, parse_path};
use rampguard_sim::presets as preset_list;
use rampguard_sim::{Scenario, prepare};

use crate::convert::json_to_py;
use crate::errors;

/// A complete run description (the TOML document of `rampguard presets NAME`).
#[pyclass(name = "Scenario", module = "rampguard")]
#[derive(Clone)]
pub struct PyScenario {
    /// The scenario.
    pub inner: Scenario,
}

/// A Python value as a TOML value: bool, int, float, str, list/tuple, dict (of str keys).
fn to_toml(v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        return Ok(toml::Value::Integer(v.extract()?));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if let Ok(s) = v.cast::<PyString>() {
        return Ok(toml::Value::String(s.extract::<String>()?));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        return v
            .try_iter()?
            .map(|x| to_toml(&x?))
            .collect::<PyResult<Vec<_>>>()
            .map(toml::Value::Array);
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, x) in d.iter() {
            t.insert(k.extract::<String>()?, to_toml(&x)?);
        }
        return Ok(toml::Value::Table(t));
    }
    // numpy scalars and other numbers
    if let Ok(x) = v.extract::<f64>() {
        return Ok(toml::Value::Float(x));
    }
    Err(PyValueError::new_err(format!(
        "cannot set a value of type {}: use a bool, int, float, str, list or dict",
        v.get_type().name()?
    )))
}

impl PyScenario {
    /// Applies `path=value` (the `--set` machinery) to a copy of the scenario.
    pub fn with_set(&self, py: Python<'_>, path: &str, value: toml::Value) -> PyResult<Scenario> {
        let text = self
            .inner
            .to_toml_string()
            .map_err(|e| errors::scenario(py, e))?;
        let inline = match &value {
            toml::Value::Table(t) => toml::Value::Table(t.clone()).to_string(),
            v => v.to_string(),
        };
        let assignment = format!("{path}={inline}");
        Scenario::parse_with_overrides(&text, "scenario", &[assignment])
            .map_err(|e| errors::scenario(py, e))
    }
}

#[pymethods]
impl PyScenario {
    /// The preset `name` (`rampguard.presets()` lists them).
    #[staticmethod]
    fn preset(py: Python<'_>, name: &str) -> PyResult<Self> {
        let text = preset_list::get(name).ok_or_else(|| {
            errors::scenario(py, rampguard_sim::ScenarioError::unknown_preset(name))
        })?;
        Scenario::parse_with_overrides(text, &format!("preset `{name}`"), &[])
            .map(|inner| Self { inner })
            .map_err(|e| errors::scenario(py, e))
    }

    /// A scenario from TOML text (errors carry the line and column).
    #[staticmethod]
    fn from_toml(py: Python<'_>, text: &str) -> PyResult<Self> {
        Scenario::from_toml_str(text)
            .map(|inner| Self { inner })
            .map_err(|e| errors::scenario(py, e))
    }

    /// A scenario file (or, like the command line, a preset name).
    #[staticmethod]
    fn load(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Self> {
        Scenario::load(&path.to_string_lossy())
            .map(|inner| Self { inner })
            .map_err(|e| errors::scenario(py, e))
    }

    /// Sets `path` (the paths of `--set`: `numerics.dx`, `modes[1].v_f` or `modes[id=2].v_f`,
    /// `control.gains`) to `value`; a path or value the schema refuses raises `ScenarioError`
    /// naming the path.
    fn set(&mut self, py: Python<'_>, path: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let v = to_toml(value)?;
        self.inner = self.with_set(py, path, v)?;
        Ok(())
    }

    /// The value at `path` (a table as a dict, an array as a list).
    fn get(&self, py: Python<'_>, path: &str) -> PyResult<Py<PyAny>> {
        let tree = toml::Value::try_from(&self.inner)
            .map_err(|e| PyValueError::new_err(format!("cannot read the scenario: {e}")))?;
        let segments = parse_path(path).map_err(PyValueError::new_err)?;
        let cur = get_path(&tree, &segments).ok_or_else(|| {
            pyo3::exceptions::PyKeyError::new_err(format!("`{path}` is not set in this scenario"))
        })?;
        let json = serde_json::to_value(cur)
            .map_err(|e| PyValueError::new_err(format!("`{path}`: {e}")))?;
        json_to_py(py, &json)
    }

    /// Validates the scenario as a run would (the rules, then the critical gains); returns the
    /// warnings, raises `ScenarioError` with every problem.
    fn validate(&self, py: Python<'_>) -> PyResult<Vec<String>> {
        let sc = self.inner.clone();
        let r = py.detach(move || prepare(&sc));
        r.map(|p| p.warnings.iter().map(ToString::to_string).collect())
            .map_err(|e| errors::sim(py, e))
    }

    /// The scenario as TOML text (`Scenario.from_toml` gives it back).
    fn to_toml(&self, py: Python<'_>) -> PyResult<String> {
        self.inner
            .to_toml_string()
            .map_err(|e| errors::scenario(py, e))
    }

    /// A copy.
    fn copy(&self) -> Self {
        self.clone()
    }

    /// Pickling (and `copy.deepcopy`): rebuilt from its TOML text.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let text = self.to_toml(py)?;
        Ok((py.get_type::<Self>().getattr("from_toml")?, (text,)))
    }

    /// The name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// The description.
    #[getter]
    fn description(&self) -> String {
        self.inner.description.clone()
    }

    /// The master seed (every random draw of a run derives from it).
    #[getter]
    fn seed(&self) -> u64 {
        self.inner.seed
    }

    #[setter]
    fn set_seed(&mut self, seed: u64) {
        self.inner.seed = seed;
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.inner == other.inner
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario(name={:?}, seed={})",
            self.inner.name, self.inner.seed
        )
    }
}

/// The preset names, the default (`fdi`) first.
#[pyfunction]
pub fn presets() -> Vec<&'static str> {
    preset_list::names()
}

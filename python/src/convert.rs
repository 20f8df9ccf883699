//! Conversions between Rust data and Python objects.

use pyo3::prelude::*;
use serde::Serialize;

/// `json.loads` of serde_json's text of `value`: the same numbers (shortest round-trip text,
/// parsed correctly rounded) and the same nesting as the files the command line writes.
pub fn to_py<T: Serialize>(py: Python<'_>, value: &T) -> PyResult<Py<PyAny>> {
    let text = serde_json::to_string(value)
        .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
    json_text_to_py(py, &text)
}

/// A JSON value as Python objects.
pub fn json_to_py(py: Python<'_>, value: &serde_json::Value) -> PyResult<Py<PyAny>> {
    to_py(py, value)
}

/// `json.loads(text)`.
pub fn json_text_to_py(py: Python<'_>, text: &str) -> PyResult<Py<PyAny>> {
    Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
}

//! `rampguard.Monitor`: the online monitor ([`rampguard_monitor::Monitor`]) fed from Python one
//! record at a time (a dict or a JSON line).

use std::sync::Mutex;

use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyString};

use rampguard_monitor::{Monitor, MonitorSettings, Scalar};

use crate::convert::to_py;
use crate::errors;
use crate::scenario::PyScenario;

/// The monitor of one scenario.
#[pyclass(name = "Monitor", module = "rampguard")]
pub struct PyMonitor {
    // Mutex: the detector is Send, not Sync; `&mut self` methods use `get_mut` (no lock).
    monitor: Mutex<Monitor>,
    line: u64,
}

/// A Python value as a record field.
fn scalar(v: &Bound<'_, PyAny>) -> Scalar {
    if v.is_none() {
        Scalar::Null
    } else if v.is_instance_of::<PyBool>() {
        Scalar::Other("a boolean")
    } else if v.is_instance_of::<PyFloat>() || v.is_instance_of::<PyInt>() {
        v.extract()
            .map_or(Scalar::Other("a number out of range"), Scalar::Number)
    } else if v.is_instance_of::<PyString>() {
        Scalar::Other("a string")
    } else {
        // numpy scalars and other numbers
        v.extract()
            .map_or(Scalar::Other("not a number"), Scalar::Number)
    }
}

impl PyMonitor {
    fn m(&mut self) -> &mut Monitor {
        self.monitor.get_mut().unwrap_or_else(|p| p.into_inner())
    }
    fn m_ref(&self) -> std::sync::MutexGuard<'_, Monitor> {
        self.monitor.lock().unwrap_or_else(|p| p.into_inner())
    }
}

#[pymethods]
impl PyMonitor {
    /// The monitor of `scenario`'s road, built from what its operator knows (its detector and
    /// decision rule; never the run's seed, draws, plant or attack); gaps up to `max_gap_s` are
    /// held, longer ones reset the detector.
    #[new]
    #[pyo3(signature = (scenario, max_gap_s=rampguard_monitor::DEFAULT_MAX_GAP_S, residuals=false))]
    fn new(
        py: Python<'_>,
        scenario: &PyScenario,
        max_gap_s: f64,
        residuals: bool,
    ) -> PyResult<Self> {
        let settings = MonitorSettings {
            max_gap_s,
            residuals,
        };
        let knowledge =
            rampguard_sim::knowledge(&scenario.inner).map_err(|e| errors::sim(py, e))?;
        let monitor = Monitor::new(knowledge, settings).map_err(|e| match e {
            rampguard_monitor::MonitorError::Operator(e) => {
                errors::sim(py, rampguard_sim::SimError::Invalid(e.into()))
            }
            e => pyo3::exceptions::PyValueError::new_err(e.to_string()),
        })?;
        Ok(Self {
            monitor: Mutex::new(monitor),
            line: 0,
        })
    }

    /// Takes one record (a dict `{"t", "sigma", "u_nominal", "q_s", <channel>: value}` or its
    /// JSON text; a header dict or line is taken too) and returns the decision after it: a
    /// dict with `t`, `alarm`, `hypothesis`, `r`, `stat`, `event`, ... (`None` for a header).
    /// A refused record raises `RecordError` (kind, field, line); the monitor goes on.
    fn push(&mut self, py: Python<'_>, record: &Bound<'_, PyAny>) -> PyResult<Option<Py<PyAny>>> {
        self.line += 1;
        let line = self.line;
        let result = if let Ok(text) = record.cast::<PyString>() {
            let text: String = text.extract()?;
            self.m().push_line(line, &text)
        } else if let Ok(d) = record.cast::<PyDict>() {
            if d.contains("rampguard")? {
                let text: String = py.import("json")?.call_method1("dumps", (d,))?.extract()?;
                self.m().push_line(line, &text)
            } else {
                let m = self.m();
                let p = m.parser();
                p.begin();
                let mut refused = None;
                for (k, v) in d.iter() {
                    let Ok(key) = k.extract::<String>() else {
                        continue; // non-string keys are not record keys
                    };
                    if let Err(r) = p.field(&key, scalar(&v)) {
                        refused = Some(r);
                        break;
                    }
                }
                match refused {
                    Some(r) => Err(m.refuse(r)),
                    None => m.push_built(line),
                }
            }
        } else {
            return Err(pyo3::exceptions::PyTypeError::new_err(
                "a record is a dict or a JSON line (str)",
            ));
        };
        match result {
            Ok(lines) => match lines.last() {
                Some(last) => {
                    let d = to_py(py, last)?;
                    if lines.len() > 1 {
                        d.bind(py).set_item("filled", lines.len() - 1)?;
                    }
                    Ok(Some(d))
                }
                None => Ok(None),
            },
            Err(r) => Err(errors::record(py, &r, line)),
        }
    }

    /// The decision state.
    #[getter]
    fn alarm(&self) -> bool {
        self.m_ref().alarm()
    }

    /// Every alarm raised so far [s].
    #[getter]
    fn alarms(&self) -> Vec<f64> {
        self.m_ref().alarms().to_vec()
    }

    /// The counts so far (the end line of `rampguard monitor`).
    #[getter]
    fn counts(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        to_py(py, self.m_ref().counts())
    }

    /// The loop period the records must come at [s].
    #[getter]
    fn dt(&self) -> f64 {
        self.m_ref().dt()
    }

    /// The sensor channels a record carries.
    #[getter]
    fn channels(&self) -> Vec<String> {
        self.m_ref().channels().to_vec()
    }
}

//! `rampguard.ExternalPlantLoop`: the operator's loop around a road another program simulates
//! (SUMO, a test bench): [`rampguard_sim::external_plant::ExternalPlantLoop`] stepped from
//! Python.

use std::path::PathBuf;
use std::sync::Mutex;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use rampguard_sim::external_plant::{ExternalPlantLoop, Measurements};

use crate::convert::to_py;
use crate::errors;
use crate::scenario::PyScenario;

/// The operator's loop of one scenario around an external road.
#[pyclass(name = "ExternalPlantLoop", module = "rampguard")]
pub struct PyExternalPlantLoop {
    // Mutex: the detector is Send, not Sync; `&mut self` methods use `get_mut` (no lock).
    inner: Mutex<Option<ExternalPlantLoop>>,
}

impl PyExternalPlantLoop {
    fn get(&mut self) -> PyResult<&mut ExternalPlantLoop> {
        self.inner
            .get_mut()
            .unwrap_or_else(|p| p.into_inner())
            .as_mut()
            .ok_or_else(|| {
                pyo3::exceptions::PyRuntimeError::new_err("the loop was finished (finish())")
            })
    }
}

/// The readings of a step: a list (channel order, `None` = not delivered) or a dict keyed by
/// channel (a missing key = not delivered; an unknown key is refused).
fn readings(value: &Bound<'_, PyAny>, channels: &[String]) -> PyResult<Vec<Option<f64>>> {
    if let Ok(d) = value.cast::<PyDict>() {
        let mut out = vec![None; channels.len()];
        for (k, v) in d.iter() {
            let key: String = k.extract()?;
            let Some(i) = channels.iter().position(|c| *c == key) else {
                return Err(pyo3::exceptions::PyKeyError::new_err(format!(
                    "readings: {key} is not a channel (the channels: {})",
                    channels.join(", ")
                )));
            };
            out[i] = v.extract::<Option<f64>>()?;
        }
        Ok(out)
    } else if let Ok(l) = value.cast::<PyList>() {
        l.iter().map(|v| v.extract::<Option<f64>>()).collect()
    } else {
        value.extract::<Vec<Option<f64>>>()
    }
}

#[pymethods]
impl PyExternalPlantLoop {
    /// The operator's side of `scenario` (supervisor, the command channel with the scenario's
    /// attack, the meter law, the detector when `detect`, the decision rule), built from what the
    /// operator knows.
    #[new]
    #[pyo3(signature = (scenario, detect=true))]
    fn new(py: Python<'_>, scenario: &PyScenario, detect: bool) -> PyResult<Self> {
        let inner =
            ExternalPlantLoop::new(&scenario.inner, detect).map_err(|e| errors::sim(py, e))?;
        Ok(Self {
            inner: Mutex::new(Some(inner)),
        })
    }

    /// One loop step at `time`: `y` the outlet flow the meter reads [veh/s], `q_s` the
    /// estimated mainline demand [veh/s], `readings` the sensor channels (list in `channels`
    /// order or dict by channel; `None` = not delivered), `mode` the true traffic mode. Returns
    /// a dict: `t`, `sigma`, `sigma_applied`, `u_nominal`, `u_applied` (the ramp command the
    /// meter applies [veh/s]), `q_in` (`q_s + u_applied`), `r`, `alarm`. Bad input raises
    /// `ScenarioError` naming the field.
    #[pyo3(signature = (y, q_s, readings, mode))]
    fn step(
        &mut self,
        py: Python<'_>,
        y: Option<f64>,
        q_s: Option<f64>,
        readings: &Bound<'_, PyAny>,
        mode: u32,
    ) -> PyResult<Py<PyAny>> {
        let l = self.get()?;
        let readings = self::readings(readings, l.channels())?;
        let s = l
            .step(&Measurements {
                y,
                q_s,
                readings: &readings,
                mode,
            })
            .map_err(|e| errors::sim(py, e))?;
        let d = PyDict::new(py);
        d.set_item("t", s.t)?;
        d.set_item("sigma", s.sigma)?;
        d.set_item("sigma_applied", s.sigma_applied)?;
        d.set_item("u_nominal", s.u_nominal)?;
        d.set_item("u_applied", s.u_applied)?;
        d.set_item("q_in", s.q_in)?;
        d.set_item("r", s.r)?;
        d.set_item("alarm", s.alarm)?;
        Ok(d.into_any().unbind())
    }

    /// Writes the run directory `out_dir` (summary.json, timeseries.csv, scenario.toml,
    /// inputs.jsonl) and returns the summary as a dict. `causal_bound`: the first
    /// time [s] a sensor's reading departed from the caller's nominal twin (`float("inf")`:
    /// never departed; `None`: not measured, the transport estimate is used). The loop cannot
    /// be stepped after.
    #[pyo3(signature = (out_dir, causal_bound=None, force=false))]
    fn finish(
        &mut self,
        py: Python<'_>,
        out_dir: PathBuf,
        causal_bound: Option<f64>,
        force: bool,
    ) -> PyResult<Py<PyAny>> {
        let l = self
            .inner
            .get_mut()
            .unwrap_or_else(|p| p.into_inner())
            .take()
            .ok_or_else(|| {
                pyo3::exceptions::PyRuntimeError::new_err("the loop was already finished")
            })?;
        let bound = causal_bound.map(|b| b.is_finite().then_some(b));
        let summary = py
            .detach(|| l.finish(&out_dir, bound, force))
            .map_err(|e| pyo3::exceptions::PyOSError::new_err(e.to_string()))?;
        to_py(py, &summary)
    }

    /// The loop period [s]: the road advances by `dt` between steps.
    #[getter]
    fn dt(&mut self) -> PyResult<f64> {
        Ok(self.get()?.dt())
    }

    /// The time of the next step [s].
    #[getter]
    fn time(&mut self) -> PyResult<f64> {
        Ok(self.get()?.time())
    }

    /// The number of loop steps (`steps + 1` calls to `step` reach `t_end`).
    #[getter]
    fn steps(&mut self) -> PyResult<usize> {
        Ok(self.get()?.steps())
    }

    /// True once the step at `t_end` was taken.
    #[getter]
    fn done(&mut self) -> PyResult<bool> {
        Ok(self.get()?.done())
    }

    /// The sensor channels (`flow_100m`, ...), the order of `readings`.
    #[getter]
    fn channels(&mut self) -> PyResult<Vec<String>> {
        Ok(self.get()?.channels().to_vec())
    }

    /// The meter's bounds on the ramp command `(u_min, u_max)` [veh/s].
    #[getter]
    fn ramp_bounds(&mut self) -> PyResult<(Option<f64>, Option<f64>)> {
        Ok(self.get()?.ramp_bounds())
    }

    /// The first time the meter applied another law than the supervisor's (`None`: never).
    #[getter]
    fn effective_time(&mut self) -> PyResult<Option<f64>> {
        Ok(self.get()?.effective_time())
    }

    /// Every alarm so far [s].
    #[getter]
    fn alarms(&mut self) -> PyResult<Vec<f64>> {
        Ok(self.get()?.alarms().to_vec())
    }
}

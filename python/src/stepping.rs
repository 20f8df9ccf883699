//! `rampguard.Simulation`: the closed loop one step at a time, with the state, the detector's
//! residuals and alarm at each step, and an external controller (`set_ramp_rate`).

use std::sync::Mutex;

use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use rampguard_sim::causal::{CleanRecorder, first_departure, twin_readings};
use rampguard_sim::simulation::{Signals, StepView};
use rampguard_sim::{Recorder, Simulation, prepare};

use crate::convert::to_py;
use crate::errors;
use crate::scenario::PyScenario;

/// The detector part of the last step.
#[derive(Debug, Clone, Default)]
pub struct LastDetection {
    /// `r`.
    pub r: f64,
    /// The rule's statistic.
    pub stat: f64,
    /// The components (`zeta_j`).
    pub components: Vec<f64>,
    /// Index of the deciding component.
    pub best: usize,
    /// Its name (the most likely hypothesis).
    pub best_name: String,
    /// The rule's decision.
    pub decision: bool,
}

/// Keeps the last step (no allocation once warm) and counts the alarms raised.
#[derive(Debug, Clone, Default)]
pub struct LastStep {
    /// Loop step index of the last step.
    pub k: usize,
    /// Its signals (`None` before the first step).
    pub signals: Option<Signals>,
    /// The ramp queue [veh].
    pub queue: f64,
    /// The measured readings.
    pub readings: Vec<f64>,
    /// The detector outputs (runs with detection).
    pub detection: Option<LastDetection>,
    /// Rising edges of the decision so far.
    pub raised: u64,
}

impl Recorder for LastStep {
    #[inline]
    fn record(&mut self, s: &StepView<'_>) {
        self.k = s.k;
        self.signals = Some(s.signals);
        self.queue = s.plant.queue();
        self.readings.clear();
        self.readings.extend_from_slice(s.readings);
        if let Some(d) = s.detection {
            let last = self.detection.get_or_insert_with(LastDetection::default);
            if d.decision && !last.decision {
                self.raised += 1;
            }
            last.r = d.r;
            last.stat = d.stat;
            last.components.clear();
            last.components.extend_from_slice(d.components);
            if last.best != d.best || last.best_name.is_empty() {
                last.best = d.best;
                last.best_name.clear();
                last.best_name.push_str(d.best_name);
            }
            last.decision = d.decision;
        }
    }
}

/// A stepped loop's recorders: the last step (for `step()`), and the noise-free readings that
/// measure the causal bound against the nominal twin once the run is over.
pub type Stepped = (LastStep, CleanRecorder);

/// Builds the loop of `scenario` with `seed` (validated first).
pub fn build(
    py: Python<'_>,
    scenario: &PyScenario,
    seed: Option<u64>,
    detect: bool,
) -> PyResult<Simulation<Stepped>> {
    let mut sc = scenario.inner.clone();
    if let Some(s) = seed {
        sc.seed = s;
    }
    let prepared = prepare(&sc).map_err(|e| errors::sim(py, e))?;
    Simulation::new(&sc, &prepared, detect, Stepped::default()).map_err(|e| errors::sim(py, e))
}

/// The last step as a dict: the loop's signals, the queue, the readings by column, and with
/// detection `r`, `stat`, `residuals` (by component), `hypothesis`, `alarm`.
fn sample<'py>(
    py: Python<'py>,
    rec: &LastStep,
    columns: &[String],
    labels: &[String],
) -> PyResult<Option<Bound<'py, PyDict>>> {
    let Some(g) = rec.signals else {
        return Ok(None);
    };
    let d = PyDict::new(py);
    d.set_item("t", g.t)?;
    d.set_item("alpha", g.alpha)?;
    d.set_item("sigma", g.sigma)?;
    d.set_item("sigma_applied", g.sigma_applied)?;
    d.set_item("q_s", g.q_s)?;
    d.set_item("u_nominal", g.u_nominal)?;
    d.set_item("u_applied", g.u_applied)?;
    d.set_item("q_in", g.q_in)?;
    d.set_item("y", g.y)?;
    d.set_item("y_meas", g.y_meas)?;
    d.set_item("queue", rec.queue)?;
    let readings = PyDict::new(py);
    for (c, v) in columns.iter().zip(&rec.readings) {
        readings.set_item(c, v)?;
    }
    d.set_item("readings", readings)?;
    if let Some(det) = &rec.detection {
        d.set_item("r", det.r)?;
        d.set_item("stat", det.stat)?;
        let res = PyDict::new(py);
        for (c, v) in labels.iter().zip(&det.components) {
            res.set_item(c, v)?;
        }
        d.set_item("residuals", res)?;
        d.set_item("hypothesis", &det.best_name)?;
        d.set_item("alarm", det.decision)?;
    }
    Ok(Some(d))
}

/// The closed loop of one scenario and seed, stepped from Python.
#[pyclass(name = "Simulation", module = "rampguard")]
pub struct PySimulation {
    // Mutex: the generator is Send, not Sync; `&mut self` methods use `get_mut` (no lock).
    sim: Mutex<Simulation<Stepped>>,
    columns: Vec<String>,
    labels: Vec<String>,
}

impl PySimulation {
    fn sim(&mut self) -> &mut Simulation<Stepped> {
        self.sim.get_mut().unwrap_or_else(|p| p.into_inner())
    }
    fn sim_ref(&self) -> std::sync::MutexGuard<'_, Simulation<Stepped>> {
        self.sim.lock().unwrap_or_else(|p| p.into_inner())
    }
}

#[pymethods]
impl PySimulation {
    /// The loop of `scenario` at `seed` (default: the scenario's), detectors on or off.
    #[new]
    #[pyo3(signature = (scenario, seed=None, detect=true))]
    fn new(
        py: Python<'_>,
        scenario: &PyScenario,
        seed: Option<u64>,
        detect: bool,
    ) -> PyResult<Self> {
        let sim = build(py, scenario, seed, detect)?;
        Ok(Self {
            columns: sim.sensor_columns(),
            labels: sim.component_labels(),
            sim: Mutex::new(sim),
        })
    }

    /// Advances one loop step and returns its sample (the values the loop used at the step's
    /// time `t`, with the detector's residuals and alarm); `None` once the run is over.
    fn step<'py>(&mut self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let (columns, labels) = (self.columns.clone(), self.labels.clone());
        let sim = self.sim();
        if sim.done() {
            return Ok(None);
        }
        sim.step().map_err(|e| errors::sim(py, e))?;
        sample(py, &sim.recorder().0, &columns, &labels)
    }

    /// Runs until the time reaches `t` [s] (default: the end), the GIL released.
    #[pyo3(signature = (until=None))]
    fn run(&mut self, py: Python<'_>, until: Option<f64>) -> PyResult<()> {
        let sim = self.sim();
        let r = py.detach(|| match until {
            Some(t) => sim.run_until(t),
            None => sim.run_to_end(None),
        });
        r.map_err(|e| errors::sim(py, e))
    }

    /// The state now: `(rho, v)` per cell [veh/m], [m/s], as numpy arrays.
    fn state<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let sim = self.sim_ref();
        let p = sim.plant();
        (
            PyArray1::from_slice(py, p.rho()),
            PyArray1::from_vec(py, p.velocity()),
        )
    }

    /// The cell centres [m].
    fn x<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.sim_ref().plant().centres())
    }

    /// Reads the sensors now, ahead of the next step (which then uses this very reading);
    /// returns the measured readings by column.
    fn sense<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let columns = self.columns.clone();
        let r = self.sim().sense().to_vec();
        let d = PyDict::new(py);
        for (c, v) in columns.iter().zip(r) {
            d.set_item(c, v)?;
        }
        Ok(d)
    }

    /// From the next step the meter applies the ramp command `u` [veh/s] (signed: q_in = q_s
    /// + u, clipped at 0; clamped to control.u_min/u_max) instead of the proportional law; the
    /// scenario's attack then acts on this controller's channel.
    fn set_ramp_rate(&mut self, py: Python<'_>, u: f64) -> PyResult<()> {
        if !u.is_finite() {
            return Err(PyValueError::new_err(format!(
                "u = {u}: must be a finite ramp command [veh/s]"
            )));
        }
        self.sim().set_ramp_rate(u).map_err(|e| errors::sim(py, e))
    }

    /// The external controller's command [veh/s], `None` while the proportional law drives.
    #[getter]
    fn ramp_rate(&self) -> Option<f64> {
        self.sim_ref().ramp_rate()
    }

    /// summary.json of the run so far, as a dict. Once the run is over, an attacked run's causal
    /// bound is measured against its nominal twin (as `rampguard.run` does). With an external
    /// controller it stays the transport reference (`causal_bound = "transport"`): the twin
    /// would need the controller's commands without the attack, which a reactive controller
    /// cannot replay.
    fn summary(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        let sim = self.sim_ref();
        let attacked = sim.scenario().attack.kind != rampguard_sim::AttackKind::None;
        let bound = if sim.done() && attacked && sim.ramp_rate().is_none() {
            let sc = sim.scenario().clone();
            let prepared = prepare(&sc).map_err(|e| errors::sim(py, e))?;
            let (twin, dt) = twin_readings(&sc, &prepared).map_err(|e| errors::sim(py, e))?;
            Some(first_departure(&twin, &sim.recorder().1, dt))
        } else {
            None
        };
        let s = rampguard_sim::simulation::summary::summary(&*sim, bound);
        to_py(py, &s)
    }

    /// The time of the next step [s].
    #[getter]
    fn t(&self) -> f64 {
        self.sim_ref().time()
    }

    /// The loop period [s].
    #[getter]
    fn dt(&self) -> f64 {
        self.sim_ref().dt()
    }

    /// The loop steps of the run (samples at k dt, k = 0..=steps).
    #[getter]
    fn steps(&self) -> usize {
        self.sim_ref().steps()
    }

    /// True once the run reached its end.
    #[getter]
    fn done(&self) -> bool {
        self.sim_ref().done()
    }

    /// Every alarm raised so far [s].
    #[getter]
    fn alarms(&self) -> Vec<f64> {
        self.sim_ref().alarms().to_vec()
    }

    /// The sensor channels (reading columns).
    #[getter]
    fn channels(&self) -> Vec<String> {
        self.columns.clone()
    }

    /// The detector's components (`zeta_1`, ...).
    #[getter]
    fn components(&self) -> Vec<String> {
        self.labels.clone()
    }
}

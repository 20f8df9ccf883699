//! The core of the Gymnasium environment `rampguard/RampMetering-v0` (the Python class in
//! `rampguard/env.py` only declares the spaces): one `step` is one control period of whole
//! loop steps, all in Rust.
//!
//! - **Clock**: with `numerics.sample_dt` or `numerics.dt` set, `control_period_s` must be a
//!   whole number `n` of loop periods; otherwise the loop period is `control_period_s / n` for
//!   the smallest `n >= 1` the plant can cover (its CFL substeps within `numerics.max_substeps`).
//! - **Action**: the ramp command `U` [veh/s], clipped to `[u_min, u_max]` (the meter's bounds,
//!   else [`DEFAULT_U_BOUND`]), held over the period, carried by the agent channel on which the
//!   scenario's attack acts ([`rampguard_attack::AgentChannel`]).
//! - **Observation**: the sensors' measured readings after the period (the reading the next
//!   period's first step uses), clipped to the stated bounds; with `full_state`, also `rho` and
//!   `v` per cell.
//! - **Meter**: `meter = "physical"` (default): `U` sets the ramp release
//!   `r = clip(r* + U, r_min, r_max)` from a ramp queue, the mainline is never metered;
//!   `"paper"` keeps the paper's `q_in = q_s + U`.
//! - **Reward**: `-(road_weight * road + queue_weight * queue)`, the vehicle-seconds spent on the
//!   road and in the queues (upstream and ramp) during the period (the summary's vehicle-hours
//!   accounts), so holding vehicles off the road costs their waiting time.
//! - **Episode**: `truncated` when the time reaches `t_end`; `terminated` only on a numerical
//!   breakdown (`info["error"]` says why).

use std::sync::Mutex;

use numpy::PyArray1;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyFloat, PyInt};

use rampguard_model::Quantity;
use rampguard_sim::{Clock, MeterKind, Prepared, Scenario, Simulation, build, prepare};

use crate::errors;
use crate::scenario::PyScenario;
use crate::stepping::LastStep;

/// The action bound `|U| <= 1 veh/s` when the meter states none (a ramp lane carries at most
/// about 1 veh/s).
pub const DEFAULT_U_BOUND: f64 = 1.0;

/// The plant's state `(rho, v)` per cell, as numpy arrays.
type State<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// The environment's loop and its accounts.
#[pyclass(name = "EnvCore", module = "rampguard._core")]
pub struct EnvCore {
    scenario: Scenario,
    prepared: Prepared,
    sim: Mutex<Option<Simulation<LastStep>>>,
    /// loop steps per env step
    n: usize,
    period: f64,
    u_bounds: (f64, f64),
    obs_low: Vec<f64>,
    obs_high: Vec<f64>,
    state_high: (f64, f64),
    full_state: bool,
    weights: (f64, f64),
    columns: Vec<String>,
    /// alarms raised before the current step
    raised: u64,
}

/// The loop period and steps per period for a control period of `period` seconds.
fn clock_for(scenario: &mut Scenario, period: f64) -> Result<usize, String> {
    let n = &scenario.numerics;
    if n.sample_dt.is_some() || n.dt.is_some() {
        let dt = Clock::of(scenario)
            .map_err(|e| {
                e.iter()
                    .map(ToString::to_string)
                    .collect::<Vec<_>>()
                    .join("; ")
            })?
            .loop_dt;
        let steps = (period / dt).round();
        if !(steps >= 1.0 && (steps * dt - period).abs() <= 1e-9 * period) {
            return Err(format!(
                "control_period_s = {period} s is not a whole number of loop periods of {dt} s \
                 (numerics.sample_dt / numerics.dt)"
            ));
        }
        return Ok(steps as usize);
    }
    for steps in 1..=100_000usize {
        scenario.numerics.sample_dt = Some(period / steps as f64);
        if Clock::of(scenario).is_ok() {
            return Ok(steps);
        }
    }
    Err(format!(
        "control_period_s = {period} s: no loop period divides it"
    ))
}

/// The stated upper bound of a reading of `q` (twice the physical bound, which covers any
/// sensor noise level below 1).
fn reading_high(q: Quantity, rho_max: f64, v_max: f64) -> f64 {
    match q {
        Quantity::Flow => 2.0 * rho_max * v_max,
        Quantity::Speed => 2.0 * v_max,
        Quantity::Density => 2.0 * rho_max,
    }
}

/// `v` as an f64 action: a float, an int, or the first item of a one-element array.
fn action_value(v: &Bound<'_, PyAny>) -> PyResult<f64> {
    if let Ok(f) = v.cast::<PyFloat>() {
        return Ok(f.value());
    }
    if v.is_instance_of::<PyInt>() {
        return v.extract();
    }
    match v.len() {
        Ok(1) => v.get_item(0)?.extract(),
        Ok(n) => Err(PyValueError::new_err(format!(
            "the action holds {n} values: the ramp command is one number [veh/s]"
        ))),
        Err(_) => v.extract(),
    }
}

impl EnvCore {
    fn sim(&mut self) -> PyResult<&mut Simulation<LastStep>> {
        self.sim
            .get_mut()
            .unwrap_or_else(|p| p.into_inner())
            .as_mut()
            .ok_or_else(|| PyRuntimeError::new_err("call reset() before step()"))
    }

    /// The observation of the current time.
    fn observe<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (rho_hi, v_hi) = self.state_high;
        let full = self.full_state;
        let Self {
            sim,
            obs_low,
            obs_high,
            ..
        } = self;
        let sim = sim
            .get_mut()
            .unwrap_or_else(|p| p.into_inner())
            .as_mut()
            .ok_or_else(|| PyRuntimeError::new_err("call reset() before step()"))?;
        let r: Vec<f64> = sim
            .sense()
            .iter()
            .zip(obs_low.iter().zip(obs_high.iter()))
            .map(|(v, (l, h))| v.max(*l).min(*h))
            .collect();
        let sensors = PyArray1::from_vec(py, r);
        if !full {
            return Ok(sensors.into_any());
        }
        let p = sim.plant();
        let rho: Vec<f64> = p.rho().iter().map(|v| v.max(0.0).min(rho_hi)).collect();
        let v: Vec<f64> = p.velocity().iter().map(|v| v.max(0.0).min(v_hi)).collect();
        let d = PyDict::new(py);
        d.set_item(intern!(py, "sensors"), sensors)?;
        d.set_item(intern!(py, "rho"), PyArray1::from_vec(py, rho))?;
        d.set_item(intern!(py, "v"), PyArray1::from_vec(py, v))?;
        Ok(d.into_any())
    }

    /// The info dict after a step (or a reset).
    fn info<'py>(
        &mut self,
        py: Python<'py>,
        road: f64,
        queue: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let before = self.raised;
        let sim = self.sim()?;
        let d = PyDict::new(py);
        d.set_item(intern!(py, "t"), sim.time())?;
        let rec = sim.recorder();
        let raised = rec.raised;
        if let Some(det) = &rec.detection {
            d.set_item(intern!(py, "r"), det.r)?;
            d.set_item(intern!(py, "stat"), det.stat)?;
            d.set_item(intern!(py, "alarm"), det.decision)?;
            d.set_item(intern!(py, "hypothesis"), det.best_name.as_str())?;
        } else {
            d.set_item(intern!(py, "r"), 0.0)?;
            d.set_item(intern!(py, "stat"), 0.0)?;
            d.set_item(intern!(py, "alarm"), false)?;
            d.set_item(intern!(py, "hypothesis"), "")?;
        }
        d.set_item(intern!(py, "alarm_raised"), raised > before)?;
        let g = rec.signals;
        d.set_item(intern!(py, "u_applied"), g.map_or(0.0, |g| g.u_applied))?;
        d.set_item(intern!(py, "q_s"), g.map_or(0.0, |g| g.q_s))?;
        d.set_item(intern!(py, "queue"), sim.plant().queue())?;
        d.set_item(intern!(py, "ramp_queue"), sim.ramp_queue())?;
        d.set_item(intern!(py, "vehicle_seconds_road"), road)?;
        d.set_item(intern!(py, "vehicle_seconds_queue"), queue)?;
        self.raised = raised;
        Ok(d)
    }
}

#[pymethods]
impl EnvCore {
    /// The core of an environment on `scenario` with one step per `control_period_s` seconds.
    #[new]
    #[pyo3(signature = (scenario, control_period_s=1.0, full_state=false, road_weight=1.0, queue_weight=1.0, meter="physical"))]
    fn new(
        py: Python<'_>,
        scenario: &PyScenario,
        control_period_s: f64,
        full_state: bool,
        road_weight: f64,
        queue_weight: f64,
        meter: &str,
    ) -> PyResult<Self> {
        let meter = match meter {
            "physical" => MeterKind::Physical,
            "paper" => MeterKind::Paper,
            other => {
                return Err(PyValueError::new_err(format!(
                    "meter = {other:?}: must be \"physical\" or \"paper\""
                )));
            }
        };
        if !(control_period_s.is_finite() && control_period_s > 0.0) {
            return Err(PyValueError::new_err(format!(
                "control_period_s = {control_period_s}: must be finite and > 0"
            )));
        }
        for (name, w) in [("road_weight", road_weight), ("queue_weight", queue_weight)] {
            if !w.is_finite() {
                return Err(PyValueError::new_err(format!(
                    "{name} = {w}: must be finite"
                )));
            }
        }
        let mut sc = scenario.inner.clone();
        sc.control.meter = meter;
        // the scenario must pass its own rules before its clock is chosen
        sc.validate()
            .map_err(|e| errors::scenario(py, rampguard_sim::ScenarioError::Invalid(e)))?;
        let n = clock_for(&mut sc, control_period_s).map_err(PyValueError::new_err)?;
        let prepared = prepare(&sc).map_err(|e| errors::sim(py, e))?;
        let c = &sc.control;
        let lo = c.u_min.unwrap_or(-DEFAULT_U_BOUND);
        let hi = c.u_max.unwrap_or(DEFAULT_U_BOUND).max(lo);
        let rho_max = sc.segment.rho_max;
        let hw = sc.uncertainty.v_f_half_width();
        let v_max = sc.modes.iter().map(|m| m.v_f + hw).fold(0.0, f64::max);
        let layout = rampguard_model::SensorLayout::new(&sc.sensor_list(), build::plant_grid(&sc));
        let obs_high: Vec<f64> = layout
            .channels()
            .iter()
            .map(|ch| reading_high(ch.quantity, rho_max, v_max))
            .collect();
        Ok(Self {
            obs_low: vec![0.0; obs_high.len()],
            obs_high,
            state_high: (rho_max, 2.0 * v_max),
            columns: layout.channels().iter().map(|c| c.column()).collect(),
            scenario: sc,
            prepared,
            sim: Mutex::new(None),
            n,
            period: control_period_s,
            u_bounds: (lo, hi),
            full_state,
            weights: (road_weight, queue_weight),
            raised: 0,
        })
    }

    /// Starts an episode: the scenario at `seed` (the draws of `rampguard run --seed`), the
    /// agent's command at 0 until the first step; returns `(observation, info)`.
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: u64,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyDict>)> {
        let mut sc = self.scenario.clone();
        sc.seed = seed;
        let mut sim = Simulation::new(&sc, &self.prepared, true, LastStep::default())
            .map_err(|e| errors::sim(py, e))?;
        sim.set_ramp_rate(0.0).map_err(|e| errors::sim(py, e))?;
        *self.sim.get_mut().unwrap_or_else(|p| p.into_inner()) = Some(sim);
        self.raised = 0;
        let obs = self.observe(py)?;
        let info = self.info(py, 0.0, 0.0)?;
        Ok((obs, info))
    }

    /// One control period with ramp command `action` [veh/s] (clipped to the action bounds):
    /// `(observation, reward, terminated, truncated, info)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyAny>, f64, bool, bool, Bound<'py, PyDict>)> {
        let u = action_value(action)?;
        if u.is_nan() {
            return Err(PyValueError::new_err("the action is NaN"));
        }
        let (lo, hi) = self.u_bounds;
        let (n, (w_road, w_queue)) = (self.n, self.weights);
        let sim = self.sim()?;
        let steps = sim.steps();
        if sim.step_index() >= steps {
            return Err(PyRuntimeError::new_err(
                "the episode is over (truncated at t_end): call reset()",
            ));
        }
        sim.set_ramp_rate(u.max(lo).min(hi))
            .map_err(|e| errors::sim(py, e))?;
        let (road0, queue0) = (sim.impact().road_veh_s, sim.impact().queue_veh_s);
        let mut error = None;
        for _ in 0..n {
            if sim.step_index() >= steps {
                break;
            }
            if let Err(e) = sim.step() {
                error = Some(e.to_string());
                break;
            }
        }
        let road = sim.impact().road_veh_s - road0;
        let queue = sim.impact().queue_veh_s - queue0;
        let truncated = error.is_none() && sim.step_index() >= steps;
        let reward = -(w_road * road + w_queue * queue);
        let obs = self.observe(py)?;
        let info = self.info(py, road, queue)?;
        let terminated = match error {
            Some(e) => {
                info.set_item(intern!(py, "error"), e)?;
                true
            }
            None => false,
        };
        Ok((obs, reward, terminated, truncated, info))
    }

    /// The action bounds `(u_min, u_max)` [veh/s].
    #[getter]
    fn action_bounds(&self) -> (f64, f64) {
        self.u_bounds
    }

    /// The observation bounds of the sensors `(low, high)`, per channel.
    #[getter]
    fn observation_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (self.obs_low.clone(), self.obs_high.clone())
    }

    /// The bounds of the full state `(rho_max, v_max)` (lows are 0).
    #[getter]
    fn state_bounds(&self) -> (f64, f64) {
        self.state_high
    }

    /// The sensor channels (observation order).
    #[getter]
    fn channels(&self) -> Vec<String> {
        self.columns.clone()
    }

    /// Cells of the plant's grid.
    #[getter]
    fn cells(&self) -> usize {
        build::plant_grid(&self.scenario).n
    }

    /// Loop steps per env step.
    #[getter]
    fn loop_steps(&self) -> usize {
        self.n
    }

    /// The control period [s].
    #[getter]
    fn control_period_s(&self) -> f64 {
        self.period
    }

    /// The episode length `t_end` [s].
    #[getter]
    fn t_end(&self) -> f64 {
        self.scenario.numerics.t_end
    }

    /// The scenario as the environment runs it (its `numerics.sample_dt` in place).
    #[getter]
    fn scenario(&self) -> PyScenario {
        PyScenario {
            inner: self.scenario.clone(),
        }
    }

    /// The current state `(rho, v)` per cell.
    fn state<'py>(&mut self, py: Python<'py>) -> PyResult<State<'py>> {
        let sim = self.sim()?;
        let p = sim.plant();
        Ok((
            PyArray1::from_slice(py, p.rho()),
            PyArray1::from_vec(py, p.velocity()),
        ))
    }
}

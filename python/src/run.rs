//! `rampguard.run`, `rampguard.calibrate`, `rampguard.campaign`: the command line's engines
//! (`sim::run_with`, `calibrate_scenario`, `run_campaign` + `finalize`), the GIL released while
//! they run.

use std::path::PathBuf;

use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use rampguard_detect::{RateBasis, RuleKind};
use rampguard_sim::calibrate::calibrate_scenario;
use rampguard_sim::campaign::{CampaignSpec, RunOptions, finalize_run, run_campaign};
use rampguard_sim::schema::CalibrationReport;
use rampguard_sim::{RunResult, run_with};

use crate::convert::to_py;
use crate::errors;
use crate::scenario::PyScenario;

/// The timeseries.csv columns of `r` as numpy arrays (strings for `best_detector`).
fn timeseries<'py>(py: Python<'py>, r: &RunResult) -> PyResult<Bound<'py, PyDict>> {
    let ts = &r.timeseries;
    let d = PyDict::new(py);
    let col = |f: &dyn Fn(&rampguard_sim::simulation::Sample) -> f64| -> Vec<f64> {
        ts.iter().map(f).collect()
    };
    let int = |f: &dyn Fn(&rampguard_sim::simulation::Sample) -> u32| -> Vec<i64> {
        ts.iter().map(|s| i64::from(f(s))).collect()
    };
    d.set_item("t", PyArray1::from_vec(py, col(&|s| s.signals.t)))?;
    d.set_item("alpha", PyArray1::from_vec(py, int(&|s| s.signals.alpha)))?;
    d.set_item("sigma", PyArray1::from_vec(py, int(&|s| s.signals.sigma)))?;
    d.set_item(
        "sigma_applied",
        PyArray1::from_vec(py, int(&|s| s.signals.sigma_applied)),
    )?;
    d.set_item("q_s", PyArray1::from_vec(py, col(&|s| s.signals.q_s)))?;
    d.set_item(
        "u_nominal",
        PyArray1::from_vec(py, col(&|s| s.signals.u_nominal)),
    )?;
    d.set_item(
        "u_applied",
        PyArray1::from_vec(py, col(&|s| s.signals.u_applied)),
    )?;
    d.set_item("q_in", PyArray1::from_vec(py, col(&|s| s.signals.q_in)))?;
    d.set_item("y", PyArray1::from_vec(py, col(&|s| s.signals.y)))?;
    d.set_item("y_meas", PyArray1::from_vec(py, col(&|s| s.signals.y_meas)))?;
    d.set_item("queue", PyArray1::from_vec(py, col(&|s| s.queue)))?;
    if ts.iter().any(|s| s.detection.is_some()) {
        let det = |f: &dyn Fn(&rampguard_sim::simulation::DetectionSample) -> f64| -> Vec<f64> {
            ts.iter()
                .map(|s| s.detection.as_ref().map_or(f64::NAN, f))
                .collect()
        };
        d.set_item("r", PyArray1::from_vec(py, det(&|x| x.r)))?;
        d.set_item("r_stat", PyArray1::from_vec(py, det(&|x| x.r_stat)))?;
        for (j, name) in r.components.iter().enumerate() {
            let v = det(&|x| x.zeta.get(j).copied().unwrap_or(f64::NAN));
            d.set_item(name, PyArray1::from_vec(py, v))?;
        }
        let best: Vec<String> = ts
            .iter()
            .map(|s| {
                s.detection
                    .as_ref()
                    .map(|x| x.best_detector.to_string())
                    .unwrap_or_default()
            })
            .collect();
        let np = py.import("numpy")?;
        d.set_item("best_detector", np.call_method1("array", (best,))?)?;
        let alarm: Vec<bool> = ts
            .iter()
            .map(|s| s.detection.as_ref().is_some_and(|x| x.alarm))
            .collect();
        d.set_item("alarm", PyArray1::from_vec(py, alarm))?;
    }
    for (j, name) in r.channels.iter().enumerate() {
        let v = col(&|s| s.readings.get(j).copied().unwrap_or(f64::NAN));
        d.set_item(name, PyArray1::from_vec(py, v))?;
    }
    Ok(d)
}

/// The sampled fields as `t` (n_t), `x` (n_x) and `rho`, `q`, `v` (n_t x n_x).
fn fields<'py>(py: Python<'py>, r: &RunResult) -> PyResult<Bound<'py, PyDict>> {
    let f = &r.fields;
    let mut ts: Vec<f64> = Vec::new();
    for s in f {
        if ts.last().is_none_or(|&t| t.to_bits() != s.t.to_bits()) {
            ts.push(s.t);
        }
    }
    let nt = ts.len();
    let nx = f.len().checked_div(nt).unwrap_or(0);
    let xs: Vec<f64> = f.iter().take(nx).map(|s| s.x).collect();
    let d = PyDict::new(py);
    d.set_item("t", PyArray1::from_vec(py, ts))?;
    d.set_item("x", PyArray1::from_vec(py, xs))?;
    for (name, get) in [
        (
            "rho",
            (|s| s.rho) as fn(&rampguard_sim::simulation::FieldSample) -> f64,
        ),
        ("q", |s| s.q),
        ("v", |s| s.v),
    ] {
        let v: Vec<f64> = f.iter().map(get).collect();
        let a = PyArray1::from_vec(py, v).reshape([nt, nx])?;
        d.set_item(name, a)?;
    }
    Ok(d)
}

/// What `run` returns: summary, timeseries, fields, resolved scenario.
type RunParts<'py> = (
    Py<PyAny>,
    Bound<'py, PyDict>,
    Bound<'py, PyDict>,
    PyScenario,
);

/// Runs `scenario` with its seed replaced by `seed` (when given), detection on or off; returns
/// `(summary, timeseries, fields, scenario)`: summary.json as a dict, the timeseries.csv columns
/// and the fields as numpy arrays, and the resolved scenario.
#[pyfunction]
#[pyo3(signature = (scenario, seed=None, detect=true))]
pub fn run<'py>(
    py: Python<'py>,
    scenario: &PyScenario,
    seed: Option<u64>,
    detect: bool,
) -> PyResult<RunParts<'py>> {
    let mut sc = scenario.inner.clone();
    if let Some(s) = seed {
        sc.seed = s;
    }
    let result = py
        .detach(move || run_with(&sc, detect, None))
        .map_err(|e| errors::sim(py, e))?;
    let summary = to_py(py, &result.summary)?;
    let ts = timeseries(py, &result)?;
    let fl = fields(py, &result)?;
    Ok((
        summary,
        ts,
        fl,
        PyScenario {
            inner: result.scenario,
        },
    ))
}

fn parse_basis(basis: &str) -> PyResult<RateBasis> {
    match basis {
        "sample" => Ok(RateBasis::Sample),
        "run" => Ok(RateBasis::Run),
        b => Err(PyValueError::new_err(format!(
            "basis = {b:?}: must be \"sample\" or \"run\""
        ))),
    }
}

fn parse_rule(rule: &str) -> PyResult<RuleKind> {
    serde_json::from_value(serde_json::Value::String(rule.to_string())).map_err(|_| {
        PyValueError::new_err(format!(
            "rule = {rule:?}: must be \"threshold\", \"moving-average\", \"persistence\" or \
             \"cusum\""
        ))
    })
}

/// Calibrates the threshold of `scenario`'s rule (or `rule`) on `runs` nominal twins for a
/// false-alarm rate `far` per `basis` ("sample" or "run"), as `rampguard calibrate`; returns
/// calibration.json as a dict.
#[pyfunction]
#[pyo3(signature = (scenario, far=0.15, runs=40, basis="sample", rule=None, seed=None))]
pub fn calibrate(
    py: Python<'_>,
    scenario: &PyScenario,
    far: f64,
    runs: usize,
    basis: &str,
    rule: Option<&str>,
    seed: Option<u64>,
) -> PyResult<Py<PyAny>> {
    let mut sc = scenario.inner.clone();
    if let Some(r) = rule {
        sc.decision.rule = parse_rule(r)?;
    }
    if let Some(s) = seed {
        sc.seed = s;
    }
    if runs == 0 {
        return Err(PyValueError::new_err("runs = 0: must be >= 1"));
    }
    if !(0.0..1.0).contains(&far) {
        return Err(PyValueError::new_err(format!(
            "far = {far}: must be in [0, 1)"
        )));
    }
    let basis = parse_basis(basis)?;
    let report = py
        .detach(move || calibrate_scenario(&sc, runs, far, basis))
        .map_err(|e| errors::sim(py, e))?;
    to_py(py, &report)
}

/// Reads a calibration: a path to calibration.json or its dict.
fn read_calibration(
    py: Python<'_>,
    cal: &Bound<'_, PyAny>,
) -> PyResult<(CalibrationReport, String)> {
    if let Ok(path) = cal.extract::<PathBuf>() {
        let text = std::fs::read_to_string(&path).map_err(|e| {
            pyo3::exceptions::PyOSError::new_err(format!("cannot read {}: {e}", path.display()))
        })?;
        let report = serde_json::from_str(&text).map_err(|e| {
            PyValueError::new_err(format!("{}: not a calibration.json: {e}", path.display()))
        })?;
        return Ok((report, path.display().to_string()));
    }
    let text: String = py
        .import("json")?
        .call_method1("dumps", (cal,))?
        .extract()?;
    let report = serde_json::from_str(&text)
        .map_err(|e| PyValueError::new_err(format!("calibration: not a calibration.json: {e}")))?;
    Ok((report, "calibration".into()))
}

/// Applies a calibration (path or dict) to `scenario`, as `--calibration` does.
#[pyfunction]
pub fn apply_calibration(
    py: Python<'_>,
    scenario: &PyScenario,
    calibration: &Bound<'_, PyAny>,
) -> PyResult<PyScenario> {
    let (report, origin) = read_calibration(py, calibration)?;
    let mut sc = scenario.inner.clone();
    sc.apply_calibration(&report, &origin)
        .map_err(|e| errors::scenario(py, e))?;
    Ok(PyScenario { inner: sc })
}

/// Runs a campaign (a campaign file, a preset or a scenario file, as `rampguard campaign`) into
/// `out`; returns campaign.json as a dict. The calibration twins are cached in `out` and in
/// `calibration_cache` (default: the CLI's shared cache; `no_calibration_cache=True`: none).
#[pyfunction]
#[pyo3(signature = (spec, out, runs=None, sets=Vec::new(), calibration=None, threads=None, shard=None, resume=false, limit=None, force=false, calibration_cache=None, no_calibration_cache=false))]
#[allow(clippy::too_many_arguments)]
pub fn campaign(
    py: Python<'_>,
    spec: &str,
    out: PathBuf,
    runs: Option<u64>,
    sets: Vec<String>,
    calibration: Option<&Bound<'_, PyAny>>,
    threads: Option<usize>,
    shard: Option<(usize, usize)>,
    resume: bool,
    limit: Option<usize>,
    force: bool,
    calibration_cache: Option<PathBuf>,
    no_calibration_cache: bool,
) -> PyResult<Py<PyAny>> {
    if runs == Some(0) {
        return Err(PyValueError::new_err("runs = 0: must be >= 1"));
    }
    let mut spec = CampaignSpec::load(spec, runs, &sets).map_err(|e| errors::campaign(py, e))?;
    if let Some(cal) = calibration {
        let (report, origin) = read_calibration(py, cal)?;
        spec.apply_calibration(&report, &origin)
            .map_err(|e| errors::campaign(py, e))?;
    }
    let opts = RunOptions {
        threads,
        shard,
        resume,
        force,
        limit,
        no_fork: false,
        // as the CLI: the shared cache unless refused (see rampguard_sim::campaign::calcache)
        calibration_cache: if no_calibration_cache {
            None
        } else {
            calibration_cache.or_else(rampguard_sim::campaign::calcache::default_user_cache)
        },
    };
    let report = py
        .detach(move || {
            let run = run_campaign(&spec, &out, &opts, None)?;
            finalize_run(&out, &run)
        })
        .map_err(|e| errors::campaign(py, e))?;
    to_py(py, &report)
}

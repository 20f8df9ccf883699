//! `rampguard._core.fit_fragment`: `rampguard fit` ([`rampguard_sim::fit`]) from Python, so
//! that `rampguard.sumo` fits its model without the command line. The fragment is the one
//! `rampguard fit CSV [--sensor NAME] --mode ID` prints, byte for byte.

use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;

use rampguard_sim::fit::{FitError, fit, fragment, read_csv};

/// The `[segment]` / `[[modes]]` fragment of the loop-data CSV at `path` for mode `mode`
/// (only `sensor`'s rows when given), as `rampguard fit` prints it. A bad file or a fit that
/// fails raises `ValueError` naming the file, line and column (or the reason); an unreadable
/// file `OSError`.
#[pyfunction]
#[pyo3(signature = (path, mode=1, sensor=None))]
pub fn fit_fragment(
    py: Python<'_>,
    path: &str,
    mode: u32,
    sensor: Option<&str>,
) -> PyResult<String> {
    let text =
        std::fs::read_to_string(path).map_err(|e| PyOSError::new_err(format!("{path}: {e}")))?;
    let input = |e: FitError| PyValueError::new_err(format!("{path}: {e}"));
    py.detach(|| {
        let (points, skipped, sensors) = read_csv(&text, sensor).map_err(input)?;
        if let Some(s) = sensor
            && !sensors.iter().any(|x| x == s)
        {
            return Err(PyValueError::new_err(format!(
                "{path}: sensor {s}: no such sensor (the file has: {})",
                sensors.join(", ")
            )));
        }
        let f = fit(&points).map_err(|e| match e {
            FitError::TooFew { points, min, .. } => input(FitError::TooFew {
                points,
                min,
                filter: sensor.map_or_else(String::new, |s| format!(" of sensor {s}")),
            }),
            e => input(e),
        })?;
        let source = format!(
            "{path}, {} ({skipped} rows without vehicles skipped)",
            sensor.map_or_else(
                || format!("sensors {}", sensors.join(", ")),
                |s| format!("sensor {s}")
            ),
        );
        Ok(fragment(&f, mode, &source))
    })
}

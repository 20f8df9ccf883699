//! One module per command; each parses nothing and prints through [`crate::print`].

pub mod calibrate;
pub mod campaign;
pub mod design;
pub mod monitor;
pub mod presets;
pub mod report;
pub mod run;

use std::path::Path;

use rampguard_sim::Scenario;
use rampguard_sim::schema::CalibrationReport;

use crate::args::ScenarioArgs;
use crate::failure::Failure;

/// The scenario of `a`: loaded, overridden, with the seed in place.
pub fn load(a: &ScenarioArgs) -> Result<Scenario, Failure> {
    let mut s = Scenario::load_with_overrides(&a.scenario, &a.sets)?;
    if let Some(seed) = a.seed {
        s.seed = seed;
    }
    Ok(s)
}

/// Reads a `calibration.json`.
pub fn read_calibration(path: &Path) -> Result<CalibrationReport, Failure> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Failure::input(format!("cannot read {}: {e}", path.display())))?;
    serde_json::from_str(&text).map_err(|e| {
        Failure::input(format!(
            "{}: not a calibration.json of this version: {e}",
            path.display()
        ))
    })
}

/// The output directory: `out`, else `out/<scenario name, else the file stem><suffix>`.
pub fn out_dir(
    out: Option<&Path>,
    scenario: &Scenario,
    spec: &str,
    suffix: &str,
) -> std::path::PathBuf {
    if let Some(o) = out {
        return o.to_path_buf();
    }
    let name = if scenario.name.is_empty() {
        Path::new(spec)
            .file_stem()
            .map_or_else(|| "run".to_string(), |s| s.to_string_lossy().into_owned())
    } else {
        scenario.name.clone()
    };
    Path::new("out").join(format!("{name}{suffix}"))
}

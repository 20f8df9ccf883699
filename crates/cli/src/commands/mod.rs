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

/// The scenario of `a` with its decision taken from `calibration` (a `calibration.json`, checked
/// against the scenario's detector and sensors). Without one, a warning when `--set` changed
/// what the file's calibrated threshold depends on ([`Scenario::calibration_outdated_by`]): its
/// false-alarm rate is then unknown.
pub fn load_decided(a: &ScenarioArgs, calibration: Option<&Path>) -> Result<Scenario, Failure> {
    let mut scenario = load(a)?;
    if let Some(path) = calibration {
        let cal = read_calibration(path)?;
        scenario.apply_calibration(&cal, &path.display().to_string())?;
    } else if !a.sets.is_empty()
        && let Ok(base) = Scenario::load_with_overrides(&a.scenario, &[])
        && let Some(section) = scenario.calibration_outdated_by(&base)
    {
        eprintln!(
            "warning: decision.threshold = {} comes from {} as written, and --set changed its \
             {section}: its false-alarm rate is not known for this scenario; `rampguard \
             calibrate` with the same --set gives a threshold for it (then --calibration)",
            scenario.decision.threshold, a.scenario
        );
    }
    Ok(scenario)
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

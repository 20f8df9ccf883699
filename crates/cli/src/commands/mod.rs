//! One module per command; each parses nothing and prints through [`crate::print`].

pub mod calibrate;
pub mod campaign;
pub mod check;
pub mod design;
pub mod fit;
pub mod monitor;
pub mod presets;
pub mod report;
pub mod run;

use std::path::{Path, PathBuf};

use rampguard_sim::Scenario;
use rampguard_sim::schema::CalibrationReport;

use crate::args::ScenarioArgs;
use crate::failure::Failure;
use crate::print;

/// A scenario as loaded, with the sections its file left out (they took their defaults).
pub struct Loaded {
    pub scenario: Scenario,
    pub defaulted: Vec<String>,
}

/// The scenario of `a`: loaded, overridden, with the seed in place. A file that leaves out
/// sections of a scenario gets one line on stderr naming them (they took their defaults).
pub fn load(a: &ScenarioArgs) -> Result<Loaded, Failure> {
    let (mut scenario, defaulted) = Scenario::load_with_defaults(&a.scenario, &a.sets)?;
    if let Some(seed) = a.seed {
        scenario.seed = seed;
    }
    if !defaulted.is_empty() {
        print::warn(&format!(
            "note: {} gives no [{}]: {} took the defaults (`rampguard check {}` prints the \
             resolved scenario)",
            a.scenario,
            defaulted.join("], ["),
            if defaulted.len() == 1 { "it" } else { "they" },
            a.scenario
        ));
    }
    Ok(Loaded {
        scenario,
        defaulted,
    })
}

/// The scenario of `a` with its decision taken from `calibration` (a `calibration.json`, checked
/// against the scenario's detector and sensors). Without one, a warning when `--set` changed
/// what the file's calibrated threshold depends on ([`Scenario::calibration_outdated_by`]): its
/// false-alarm rate is then unknown. An invalid scenario is refused before any warning.
pub fn load_decided(a: &ScenarioArgs, calibration: Option<&Path>) -> Result<Loaded, Failure> {
    let mut loaded = load(a)?;
    let scenario = &mut loaded.scenario;
    if let Some(path) = calibration {
        let cal = read_calibration(path)?;
        scenario.apply_calibration(&cal, &path.display().to_string())?;
    }
    // every check first (the gains' stability included): a refusal comes before any warning
    rampguard_sim::prepare(scenario)?;
    if calibration.is_none()
        && !a.sets.is_empty()
        && let Ok(base) = Scenario::load_with_overrides(&a.scenario, &[])
        && let Some(section) = scenario.calibration_outdated_by(&base)
    {
        print::warn(&format!(
            "warning: decision.threshold = {} comes from {} as written, and --set changed its \
             {section}: its false-alarm rate is not known for this scenario; `rampguard \
             calibrate` with the same --set gives a threshold for it (then --calibration)",
            scenario.decision.threshold, a.scenario
        ));
    }
    Ok(loaded)
}

/// Reads a `calibration.json`: a file that cannot be read (missing, a directory) is exit 3,
/// one that is not a calibration exit 2.
pub fn read_calibration(path: &Path) -> Result<CalibrationReport, Failure> {
    let text =
        std::fs::read_to_string(path).map_err(|e| Failure::file("read --calibration", path, &e))?;
    serde_json::from_str(&text).map_err(|e| {
        Failure::input(format!(
            "{}: not a calibration.json of this version: {e}",
            path.display()
        ))
    })
}

/// The output directory: `out`, else `out/<scenario name, else the file stem><suffix>`; a
/// name that is not a plain file name is refused (it would write elsewhere).
pub fn out_dir(
    out: Option<&Path>,
    scenario: &Scenario,
    spec: &str,
    suffix: &str,
) -> Result<PathBuf, Failure> {
    if let Some(o) = out {
        return Ok(o.to_path_buf());
    }
    let (path, name) = if scenario.name.is_empty() {
        let stem = Path::new(spec)
            .file_stem()
            .map_or_else(|| "run".to_string(), |s| s.to_string_lossy().into_owned());
        ("the scenario file's name", stem)
    } else {
        ("name", scenario.name.clone())
    };
    if let Some(e) = rampguard_sim::scenario::plain_name_error(path, &name) {
        return Err(Failure::input(format!("{e}; or give --out")));
    }
    Ok(Path::new("out").join(format!("{name}{suffix}")))
}

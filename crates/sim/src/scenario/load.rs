//! Parsing, printing and loading scenarios: TOML text, preset names, files, `--set path=value`
//! overrides and calibration files.
//!
//! - [`Scenario::from_toml_str`], [`Scenario::to_toml_string`] (round-trips);
//! - [`Scenario::load`] (preset name or file), [`Scenario::load_with_overrides`] (`--set`);
//! - [`Scenario::apply_calibration`]: the decision settings of a `calibration.json`.

use std::borrow::Cow;
use std::path::{Path, PathBuf};

use rampguard_schema::CalibrationReport;

use super::{Scenario, ScenarioError, overrides};
use crate::presets;

impl Scenario {
    /// Parses a TOML document. Errors carry toml's message (line, column, key).
    pub fn from_toml_str(text: &str) -> Result<Scenario, ScenarioError> {
        parse_from(text, "scenario")?.with_demand_file(Path::new("."))
    }

    /// Reads `demand.file` (relative to `base`) into the demand's points
    /// ([`crate::demand::DemandSettings::read_file`]); a bad file is
    /// [`ScenarioError::Invalid`] naming `demand.file`, the line and the column.
    pub fn with_demand_file(mut self, base: &Path) -> Result<Scenario, ScenarioError> {
        if let Some(d) = self.demand.as_mut() {
            d.read_file(base)
                .map_err(|e| ScenarioError::Invalid(vec![e]))?;
        }
        Ok(self)
    }

    /// Prints the scenario as TOML; parsing the text gives back an equal scenario.
    pub fn to_toml_string(&self) -> Result<String, ScenarioError> {
        toml::to_string(self).map_err(|e| ScenarioError::Serialize(e.to_string()))
    }

    /// [`Scenario::to_toml_string`] with every section written out, those left out while at
    /// their defaults (`[detector.nonlinear]`, `[limits]`) included: what `rampguard check`
    /// prints. Optional keys that are absent stay absent. Parses back to an equal scenario.
    pub fn to_full_toml_string(&self) -> Result<String, ScenarioError> {
        let ser = |e: toml::ser::Error| ScenarioError::Serialize(e.to_string());
        // a section under its own path, its sub-tables (`[detector.nonlinear.health]`) too
        let under = |path: &[&str], value: toml::Value| -> Result<String, ScenarioError> {
            let mut v = value;
            for key in path.iter().rev() {
                let mut t = toml::map::Map::new();
                t.insert((*key).to_string(), v);
                v = toml::Value::Table(t);
            }
            toml::to_string(&v).map_err(ser)
        };
        let value = |x: &dyn erased::Ser| x.value().map_err(ser);
        let mut text = self.to_toml_string()?;
        if self.detector.nonlinear == rampguard_detect::NonlinearSettings::default() {
            let t = under(&["detector", "nonlinear"], value(&self.detector.nonlinear)?)?;
            text.push_str(&format!("\n{t}"));
        }
        if self.limits.is_default() {
            let t = under(&["limits"], value(&self.limits)?)?;
            text.push_str(&format!("\n{t}"));
        }
        Ok(text)
    }

    /// Loads a preset by name or a scenario file by path.
    ///
    /// A spec ending in `.toml` or containing a path separator is a file (one that cannot be
    /// read is [`ScenarioError::Io`]); otherwise a preset of that name wins over a file of that
    /// name. Neither: [`ScenarioError::UnknownSpec`] lists the presets.
    pub fn load(spec: &str) -> Result<Scenario, ScenarioError> {
        let (origin, text) = resolve(spec)?;
        parse_from(&text, &origin)?.with_demand_file(&base_of(spec))
    }

    /// [`Scenario::load`], then applies `--set path=value` overrides in order (see
    /// [`overrides`]). An override that breaks the schema fails naming its path.
    pub fn load_with_overrides(
        spec: &str,
        assignments: &[String],
    ) -> Result<Scenario, ScenarioError> {
        let (origin, text) = resolve(spec)?;
        Self::parse_with_overrides(&text, &origin, assignments)?.with_demand_file(&base_of(spec))
    }

    /// [`Scenario::load_with_overrides`], and the sections of a printed scenario
    /// ([`printed_sections`]) that neither the file nor an override gives: they took their
    /// defaults (a truncated file runs as something else than it says).
    pub fn load_with_defaults(
        spec: &str,
        assignments: &[String],
    ) -> Result<(Scenario, Vec<String>), ScenarioError> {
        let (origin, text) = resolve(spec)?;
        let scenario = Self::parse_with_overrides(&text, &origin, assignments)?
            .with_demand_file(&base_of(spec))?;
        let mut tree =
            toml::Value::Table(toml::from_str(&text).map_err(|e| ScenarioError::Parse {
                origin: origin.clone(),
                message: e.to_string().trim_end().to_string(),
            })?);
        for a in assignments {
            overrides::apply_override(&mut tree, a)?;
        }
        Ok((scenario, missing_sections(&tree)))
    }

    /// Parses `text` (named `origin` in errors) and applies `assignments` to it.
    pub fn parse_with_overrides(
        text: &str,
        origin: &str,
        assignments: &[String],
    ) -> Result<Scenario, ScenarioError> {
        // The text itself first, for errors with line and column.
        let mut scenario = parse_from(text, origin)?;
        if assignments.is_empty() {
            return Ok(scenario);
        }
        let table: toml::Table = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            origin: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        let mut tree = toml::Value::Table(table);
        for assignment in assignments {
            let path = overrides::apply_override(&mut tree, assignment)?;
            // Deserialize after each override so that a failure is blamed on its path.
            scenario =
                tree.clone()
                    .try_into()
                    .map_err(|e: toml::de::Error| ScenarioError::Override {
                        assignment: assignment.clone(),
                        path: path.clone(),
                        message: format!("{path}: {}", e.message().trim_end()),
                    })?;
        }
        Ok(scenario)
    }

    /// Applies a calibration: the decision rule, threshold and parameters of `report`, which
    /// must have been calibrated for this scenario's detector kind and sensor layout (`origin`
    /// names the file in the error).
    pub fn apply_calibration(
        &mut self,
        report: &CalibrationReport,
        origin: &str,
    ) -> Result<(), ScenarioError> {
        let mismatch = |message: String| ScenarioError::Calibration {
            path: origin.to_string(),
            message,
        };
        if report.detector != self.detector.kind {
            return Err(mismatch(format!(
                "calibrated for detector.kind = {}, but the scenario has {}",
                report.detector.name(),
                self.detector.kind.name()
            )));
        }
        let layout = self.sensor_list();
        // a calibration that names no sensors (an older file) was made with the outlet flow
        let calibrated = if report.sensors.is_empty() {
            vec![rampguard_model::SensorSettings::outlet(self.segment.length)]
        } else {
            report.sensors.clone()
        };
        if calibrated != layout {
            let show = |s: &[rampguard_model::SensorSettings]| {
                s.iter()
                    .map(|s| {
                        let q: Vec<&str> = s.measures.iter().map(|q| q.name()).collect();
                        format!("{} m ({})", s.position_m, q.join(", "))
                    })
                    .collect::<Vec<_>>()
                    .join("; ")
            };
            return Err(mismatch(format!(
                "calibrated for the sensors [{}], but the scenario has [{}]",
                show(&calibrated),
                show(&layout)
            )));
        }
        self.decision = report.decision;
        Ok(())
    }

    /// The first top-level section (`sensors`, `detector`, `numerics`, ...) in which `self`
    /// differs from `base` while keeping `base`'s decision settings, among those the nominal
    /// distribution of the detector's statistic depends on: everything but the name, the
    /// description, the seed, the attack, the outputs and the limits. A threshold calibrated on
    /// `base`'s nominal twins has an unknown false-alarm rate on such a scenario (`None`: it
    /// still applies, or the decision was changed too).
    pub fn calibration_outdated_by(&self, base: &Scenario) -> Option<&'static str> {
        if self.decision != base.decision {
            return None;
        }
        let sections: [(&'static str, bool); 10] = [
            ("segment", self.segment != base.segment),
            ("modes", self.modes != base.modes),
            ("schedule", self.schedule != base.schedule),
            ("control", self.control != base.control),
            ("supervisor", self.supervisor != base.supervisor),
            ("uncertainty", self.uncertainty != base.uncertainty),
            ("initial", self.initial != base.initial),
            ("numerics", self.numerics != base.numerics),
            ("sensors", self.sensor_list() != base.sensor_list()),
            ("detector", self.detector != base.detector),
        ];
        sections
            .iter()
            .find(|(_, changed)| *changed)
            .map(|(s, _)| *s)
    }
}

/// The sections a printed scenario always has: the tables (and arrays of tables) of
/// [`Scenario::default`] printed as TOML, and their sub-tables (`uncertainty.noise`), in
/// alphabetical order. Sections printed only when they differ from their defaults (`sensors`,
/// `limits`, `detector.nonlinear`) are not among them.
pub fn printed_sections() -> Vec<String> {
    let mut out = Vec::new();
    let Ok(toml::Value::Table(t)) = toml::Value::try_from(Scenario::default()) else {
        return out;
    };
    for (k, v) in &t {
        match v {
            toml::Value::Table(sub) => {
                out.push(k.clone());
                out.extend(
                    sub.iter()
                        .filter(|(_, v)| v.is_table())
                        .map(|(s, _)| format!("{k}.{s}")),
                );
            }
            toml::Value::Array(a) if a.iter().all(toml::Value::is_table) && !a.is_empty() => {
                out.push(k.clone());
            }
            _ => {}
        }
    }
    out
}

/// The [`printed_sections`] that `tree` lacks (a missing table's sub-tables are not listed
/// again).
fn missing_sections(tree: &toml::Value) -> Vec<String> {
    printed_sections()
        .into_iter()
        .filter(|s| match s.split_once('.') {
            None => tree.get(s).is_none(),
            Some((top, sub)) => tree.get(top).is_some_and(|t| t.get(sub).is_none()),
        })
        .collect()
}

fn parse_from(text: &str, origin: &str) -> Result<Scenario, ScenarioError> {
    toml::from_str(text).map_err(|e| ScenarioError::Parse {
        origin: origin.to_string(),
        message: e.to_string().trim_end().to_string(),
    })
}

/// The directory a scenario's relative paths (`demand.file`) start from: the scenario file's
/// own directory, the working directory for a preset.
fn base_of(spec: &str) -> PathBuf {
    let looks_like_file = spec.ends_with(".toml") || spec.contains(['/', '\\']);
    if !looks_like_file && presets::get(spec).is_some() {
        return PathBuf::from(".");
    }
    match Path::new(spec).parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// The origin (for messages) and text of a preset name or a file path.
pub fn resolve(spec: &str) -> Result<(String, Cow<'static, str>), ScenarioError> {
    let looks_like_file = spec.ends_with(".toml") || spec.contains(['/', '\\']);
    if !looks_like_file && let Some(text) = presets::get(spec) {
        return Ok((format!("preset `{spec}`"), text.into()));
    }
    let path = std::path::Path::new(spec);
    if path.is_file() || looks_like_file {
        // a path that cannot be read (missing, a directory) is an I/O failure, not a bad name
        return std::fs::read_to_string(path)
            .map(|t| (spec.to_string(), t.into()))
            .map_err(|e| ScenarioError::Io {
                path: spec.to_string(),
                message: e.to_string(),
            });
    }
    Err(ScenarioError::unknown_spec(spec))
}

/// A serializable value as a TOML value (object-safe, for a list of sections).
mod erased {
    pub trait Ser {
        fn value(&self) -> Result<toml::Value, toml::ser::Error>;
    }
    impl<T: serde::Serialize> Ser for T {
        fn value(&self) -> Result<toml::Value, toml::ser::Error> {
            toml::Value::try_from(self)
        }
    }
}

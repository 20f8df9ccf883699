//! Parsing, printing and loading scenarios: TOML text, preset names, files, `--set path=value`
//! overrides and calibration files.
//!
//! - [`Scenario::from_toml_str`], [`Scenario::to_toml_string`] (round-trips);
//! - [`Scenario::load`] (preset name or file), [`Scenario::load_with_overrides`] (`--set`);
//! - [`Scenario::apply_calibration`]: the decision settings of a `calibration.json`.

use std::borrow::Cow;

use rampguard_schema::CalibrationReport;

use super::{Scenario, ScenarioError};
use crate::{overrides, presets};

impl Scenario {
    /// Parses a TOML document. Errors carry toml's message (line, column, key).
    pub fn from_toml_str(text: &str) -> Result<Scenario, ScenarioError> {
        parse_from(text, "scenario")
    }

    /// Prints the scenario as TOML; parsing the text gives back an equal scenario.
    pub fn to_toml_string(&self) -> Result<String, ScenarioError> {
        toml::to_string(self).map_err(|e| ScenarioError::Serialize(e.to_string()))
    }

    /// Loads a preset by name or a scenario file by path.
    ///
    /// A spec ending in `.toml` or containing a path separator is a file; otherwise a preset of
    /// that name wins over a file of that name. Neither: [`ScenarioError::UnknownSpec`] lists
    /// the presets.
    pub fn load(spec: &str) -> Result<Scenario, ScenarioError> {
        let (origin, text) = resolve(spec)?;
        parse_from(&text, &origin)
    }

    /// [`Scenario::load`], then applies `--set path=value` overrides in order (see
    /// [`overrides`]). An override that breaks the schema fails naming its path.
    pub fn load_with_overrides(
        spec: &str,
        assignments: &[String],
    ) -> Result<Scenario, ScenarioError> {
        let (origin, text) = resolve(spec)?;
        Self::parse_with_overrides(&text, &origin, assignments)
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

fn parse_from(text: &str, origin: &str) -> Result<Scenario, ScenarioError> {
    toml::from_str(text).map_err(|e| ScenarioError::Parse {
        origin: origin.to_string(),
        message: e.to_string().trim_end().to_string(),
    })
}

/// The origin (for messages) and text of a preset name or a file path.
pub fn resolve(spec: &str) -> Result<(String, Cow<'static, str>), ScenarioError> {
    let looks_like_file = spec.ends_with(".toml") || spec.contains(['/', '\\']);
    if !looks_like_file && let Some(text) = presets::get(spec) {
        return Ok((format!("preset `{spec}`"), text.into()));
    }
    let path = std::path::Path::new(spec);
    if path.is_file() {
        return std::fs::read_to_string(path)
            .map(|t| (spec.to_string(), t.into()))
            .map_err(|e| ScenarioError::Io {
                path: spec.to_string(),
                message: e.to_string(),
            });
    }
    Err(ScenarioError::unknown_spec(spec))
}

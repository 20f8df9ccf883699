//! The scenario: one TOML document describing a run.
//!
//! The document is made of the components' own settings types, each with
//! `#[serde(deny_unknown_fields)]` (a misspelt key is an error naming the key), `#[serde(default)]`
//! (a missing key takes the documented default, mostly the paper's value) and one
//! `validate(prefix)`:
//!
//! | table | type | crate |
//! |---|---|---|
//! | `[segment]` | [`Segment`] | model |
//! | `[[modes]]` | [`TrafficMode`] | model |
//! | `[[sensors]]` | [`SensorSettings`] | model |
//! | `[control]` | [`ControlSettings`] | control |
//! | `[supervisor]` | [`SupervisorSettings`] | control |
//! | `[attack]` | [`AttackSettings`] | control |
//! | `[detector]` | [`DetectorSettings`] | detect |
//! | `[decision]` | [`DecisionSettings`] | detect |
//! | `[uncertainty]` | [`UncertaintySettings`] | sim ([`crate::uncertainty`]) |
//! | `[demand]` | [`DemandSettings`] (the demand over time; left out when absent) | sim ([`crate::demand`]) |
//! | `[plant]` | [`PlantSettings`] (the road's truth where it differs from the model) | sim ([`plant`]) |
//! | `[schedule]`, `[initial]`, `[numerics]`, `[output]` | [`schema`] | sim |
//!
//! - [`load`]: parsing, printing, loading (preset name or file), `--set` overrides, calibration;
//! - [`crate::validate`]: every problem at once, as [`FieldError`]s naming the TOML path, the value
//!   and the rule, plus [`Warning`]s.

pub mod limits;
pub mod load;
pub mod overrides;
pub mod plant;
pub mod schema;
pub mod sensor;

use std::fmt;

use rampguard_attack::AttackSettings;
use rampguard_control::{ControlSettings, SupervisorSettings};
use rampguard_detect::{DecisionSettings, DetectorSettings};
use rampguard_model::{SensorSettings, TrafficMode, samples};
use serde::{Deserialize, Serialize};

pub use limits::LimitsSettings;
pub use plant::{PlantMode, PlantSensor, PlantSettings};
pub use rampguard_model::{FieldError, Segment};
pub use schema::{
    InitialSettings, ModeChange, NumericsSettings, OutputSettings, PlantKind, ScheduleSettings,
};
pub use sensor::ScenarioSensor;

use crate::demand::DemandSettings;
use crate::uncertainty::UncertaintySettings;

/// Something legal but probably unintended (a non-equilibrium mode, the paper's control sign).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Warning {
    /// TOML path the warning is about.
    pub path: String,
    /// What is odd and what it implies.
    pub message: String,
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path, self.message)
    }
}

/// Failures to obtain a scenario: parse, override, I/O, unknown spec, or invalid fields.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// The TOML text does not parse or does not fit the schema; `message` is toml's, with the
    /// line and column (and the key for an unknown or mistyped one).
    #[error("{origin}: {message}")]
    Parse {
        /// Where the text came from (`preset \`fdi\``, a file path, `scenario`).
        origin: String,
        /// toml's message.
        message: String,
    },
    /// A `--set path=value` override failed; `message` names the path.
    #[error("--set {assignment}: {message}")]
    Override {
        /// The assignment as given, e.g. `modes[1].v_f=30`.
        assignment: String,
        /// The path part, e.g. `modes[1].v_f`.
        path: String,
        /// What went wrong, naming the path.
        message: String,
    },
    /// A scenario file could not be read.
    #[error("cannot read scenario file {path}: {message}")]
    Io {
        /// The file path.
        path: String,
        /// The I/O error.
        message: String,
    },
    /// `spec` is neither a preset name nor an existing file.
    #[error("`{spec}` is neither a preset nor a scenario file{}; presets: {}", did_you_mean(suggestions), presets.join(", "))]
    UnknownSpec {
        /// What was asked for.
        spec: String,
        /// The preset names.
        presets: Vec<String>,
        /// The presets `spec` is probably a misspelling of ([`crate::presets::suggest`]).
        suggestions: Vec<String>,
    },
    /// `name` is not a preset (where only a preset will do: `rampguard presets NAME`,
    /// `Scenario.preset` in Python).
    #[error("unknown preset `{name}`{}; presets: {}", did_you_mean(suggestions), presets.join(", "))]
    UnknownPreset {
        /// What was asked for.
        name: String,
        /// The preset names.
        presets: Vec<String>,
        /// The presets `name` is probably a misspelling of ([`crate::presets::suggest`]).
        suggestions: Vec<String>,
    },
    /// The scenario could not be printed as TOML.
    #[error("cannot print the scenario as TOML: {0}")]
    Serialize(String),
    /// A calibration file does not apply to this scenario.
    #[error("calibration {path}: {message}")]
    Calibration {
        /// The file.
        path: String,
        /// Why it does not apply.
        message: String,
    },
    /// Validation failed; every violated rule (a problem in `modes[i]` also says which mode
    /// id that is, [`crate::overrides::mode_index_note`]).
    #[error("invalid scenario:\n  {}", .0.iter().map(problem_line).collect::<Vec<_>>().join("\n  "))]
    Invalid(Vec<FieldError>),
}

/// One validation problem as a line: the field error, and for a path into `modes[i]` which mode
/// id that is ([`crate::overrides::mode_index_note`]).
pub fn problem_line(e: &FieldError) -> String {
    match crate::overrides::mode_index_note(&e.path) {
        Some(note) => format!("{e} ({note})"),
        None => e.to_string(),
    }
}

/// ` (did you mean `fdi`?)` (or `` `mode1`, `mode2` or `mode3` ``), empty without suggestions.
fn did_you_mean(suggestions: &[String]) -> String {
    match suggestions {
        [] => String::new(),
        [one] => format!(" (did you mean `{one}`?)"),
        [rest @ .., last] => format!(
            " (did you mean {} or `{last}`?)",
            rest.iter()
                .map(|s| format!("`{s}`"))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

impl ScenarioError {
    /// [`ScenarioError::UnknownSpec`] for `spec`: the preset names and the near misses.
    pub fn unknown_spec(spec: &str) -> Self {
        let (presets, suggestions) = names_and_suggestions(spec);
        ScenarioError::UnknownSpec {
            spec: spec.to_string(),
            presets,
            suggestions,
        }
    }

    /// [`ScenarioError::UnknownPreset`] for `name`: the preset names and the near misses.
    pub fn unknown_preset(name: &str) -> Self {
        let (presets, suggestions) = names_and_suggestions(name);
        ScenarioError::UnknownPreset {
            name: name.to_string(),
            presets,
            suggestions,
        }
    }
}

/// The preset names and those `name` is probably a misspelling of.
fn names_and_suggestions(name: &str) -> (Vec<String>, Vec<String>) {
    let owned = |v: Vec<&str>| v.into_iter().map(String::from).collect();
    (
        owned(crate::presets::names()),
        owned(crate::presets::suggest(name)),
    )
}

impl From<Vec<FieldError>> for ScenarioError {
    fn from(errors: Vec<FieldError>) -> Self {
        ScenarioError::Invalid(errors)
    }
}

/// A complete run description. Defaults: the paper's segment and (equilibrium) modes, mode 1
/// throughout, paper gains with the negative sign, all uncertainties on, no attack, the outlet
/// flow sensor only.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scenario {
    /// Preset name or free text (default `""`).
    pub name: String,
    /// What the scenario is about (default `""`).
    pub description: String,
    /// Master seed: every random draw of a run derives from it (default 1). Any `u64`: TOML
    /// integers stop at `2^63 - 1`, so larger seeds are written (and read) as strings.
    #[serde(with = "seed_text")]
    pub seed: u64,
    /// The road segment.
    pub segment: Segment,
    /// The admissible traffic modes, sorted by id, ids exactly `1..=m` (default: the paper's
    /// three modes with `v_f = 24/28/32 m/s`, `rho* = 0.12`).
    pub modes: Vec<TrafficMode>,
    /// The true traffic mode over time.
    pub schedule: ScheduleSettings,
    /// The ramp-metering law.
    pub control: ControlSettings,
    /// The supervisor that identifies the mode and sends the switching command.
    pub supervisor: SupervisorSettings,
    /// Uncertainties: mainline flow, free-flow speed, in-domain forcing, sensor noise.
    pub uncertainty: UncertaintySettings,
    /// The initial state.
    pub initial: InitialSettings,
    /// Grid, time stepping, plant model.
    pub numerics: NumericsSettings,
    /// Sampling of the recorded outputs.
    pub output: OutputSettings,
    /// The attack on the switching command.
    pub attack: AttackSettings,
    /// The sensors the detectors read (`[[sensors]]`); empty (default): the outlet flow only,
    /// the paper's `y`.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub sensors: Vec<ScenarioSensor>,
    /// The residual generator.
    pub detector: DetectorSettings,
    /// The decision rule on the residual.
    pub decision: DecisionSettings,
    /// The road as it really is, where it differs from the model (`[plant]`; left out when
    /// empty): only the simulated road reads it.
    #[serde(skip_serializing_if = "PlantSettings::is_default")]
    pub plant: PlantSettings,
    /// The largest work a run may ask for ([`crate::clock::Work`]); left out when default.
    #[serde(skip_serializing_if = "LimitsSettings::is_default")]
    pub limits: LimitsSettings,
    /// The demand over time (`[demand]`; absent: the modes' constant `q*`, as in the paper).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub demand: Option<DemandSettings>,
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            name: String::new(),
            description: String::new(),
            seed: 1,
            segment: Segment::default(),
            modes: samples::paper_modes(),
            schedule: ScheduleSettings::default(),
            control: ControlSettings::default(),
            supervisor: SupervisorSettings::default(),
            uncertainty: UncertaintySettings::default(),
            initial: InitialSettings::default(),
            numerics: NumericsSettings::default(),
            output: OutputSettings::default(),
            attack: AttackSettings::default(),
            sensors: Vec::new(),
            detector: DetectorSettings::default(),
            decision: DecisionSettings::default(),
            plant: PlantSettings::default(),
            limits: LimitsSettings::default(),
            demand: None,
        }
    }
}

/// Longest scenario name, in bytes: it names a directory (`out/<name>-calibration`), whose name
/// may be at most 255 bytes on common file systems.
pub const MAX_NAME_BYTES: usize = 200;

/// The rule of a name that becomes a file name (`name`: the default output directory
/// `out/<name>`): empty, or a plain file name, i.e. no `/`, `\`, NUL or other control
/// character, not `.` or `..`, at most [`MAX_NAME_BYTES`] bytes. `None` when `name` keeps it.
pub fn plain_name_error(path: &str, name: &str) -> Option<FieldError> {
    let bad = name.contains(['/', '\\'])
        || name.chars().any(char::is_control)
        || name == "."
        || name == ".."
        || name.len() > MAX_NAME_BYTES;
    bad.then(|| {
        FieldError::new(
            path,
            format!("{name:?}"),
            format!(
                "must be a plain file name (no /, \\ or control characters, not . or .., at \
                 most {MAX_NAME_BYTES} bytes): it names the default output directory out/<name>"
            ),
        )
    })
}

impl Scenario {
    /// The sensors in effect: `[[sensors]]`, or the outlet flow sensor when none is listed.
    pub fn sensor_list(&self) -> Vec<SensorSettings> {
        if self.sensors.is_empty() {
            vec![SensorSettings::outlet(self.segment.length)]
        } else {
            self.sensors.iter().map(ScenarioSensor::settings).collect()
        }
    }

    /// Each sensor's aggregation period \[s\] (`[[sensors]] period_s`; `None`: every loop step),
    /// in [`Scenario::sensor_list`] order.
    pub fn sensor_periods(&self) -> Vec<Option<f64>> {
        if self.sensors.is_empty() {
            vec![None]
        } else {
            self.sensors.iter().map(|s| s.period_s).collect()
        }
    }

    /// The observers' scheme order: `detector.order`, else `numerics.order`.
    pub fn detector_order(&self) -> u32 {
        self.detector.resolved_order(self.numerics.order)
    }

    /// Observer cell size: `detector.dx`, else `max(numerics.dx, 10 m)`.
    pub fn detector_dx(&self) -> f64 {
        self.detector.resolved_dx(self.numerics.dx)
    }
}

/// A `u64` seed in TOML: an integer up to `i64::MAX`, a decimal string beyond (TOML integers are
/// 64-bit signed). Reading accepts both.
pub mod seed_text {
    use serde::{Deserializer, Serializer, de};

    /// Writes `seed` as an integer when TOML can hold it, else as its decimal string.
    pub fn serialize<S: Serializer>(seed: &u64, s: S) -> Result<S::Ok, S::Error> {
        match i64::try_from(*seed) {
            Ok(v) => s.serialize_i64(v),
            Err(_) => s.serialize_str(&seed.to_string()),
        }
    }

    /// Reads a non-negative integer or a decimal string of a `u64`.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
        struct Seed;
        impl de::Visitor<'_> for Seed {
            type Value = u64;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(
                    "a seed: an integer in 0..=18446744073709551615 (as a string above 2^63 - 1)",
                )
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<u64, E> {
                Ok(v)
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<u64, E> {
                u64::try_from(v).map_err(|_| E::custom(format!("seed {v} must be >= 0")))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<u64, E> {
                v.trim().parse().map_err(|_| {
                    E::custom(format!("seed \"{v}\" is not an integer in 0..=2^64 - 1"))
                })
            }
        }
        d.deserialize_any(Seed)
    }
}

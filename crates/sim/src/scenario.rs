//! The scenario: one TOML document describing a run, as plain serde data.
//!
//! Every table carries `#[serde(deny_unknown_fields)]` (a misspelt key is an error naming the key)
//! and `#[serde(default)]` (a missing key takes the documented default, mostly the paper's
//! value). Runtime objects (plant, supervisor, detectors, ...) are built from a validated
//! [`Scenario`] elsewhere; this module only parses, prints and checks.
//!
//! - [`Scenario::from_toml_str`], [`Scenario::to_toml_string`] (round-trips),
//! - [`Scenario::load`] (preset name or file), [`Scenario::load_with_overrides`] (`--set`),
//! - [`Scenario::validate`] / [`Scenario::validate_with`]: every problem at once, as
//!   [`FieldError`]s naming the TOML path, the value and the rule, plus [`Warning`]s.

use std::fmt;

use rampguard_model::{ModeConstants, Segment, TrafficMode, samples};
use serde::{Deserialize, Serialize};

use crate::{overrides, presets};

/// Largest number of grid cells `segment.length / dx` accepted (plant and detectors).
pub const MAX_CELLS: f64 = 1e5;
/// Largest number of time steps `t_end / dt` accepted (with `dt` estimated when not given).
pub const MAX_STEPS: f64 = 1e7;
/// Safety factor on the equilibrium wave speeds when estimating the time step.
pub const WAVE_SPEED_MARGIN: f64 = 1.25;
/// Tolerance on `|V(rho*) - v*|` below which a mode counts as an equilibrium [m/s].
pub const EQUILIBRIUM_TOLERANCE: f64 = 1e-9;

// ---------------------------------------------------------------------------------------------
// Errors and warnings
// ---------------------------------------------------------------------------------------------

/// One violated rule: the TOML path (0-based array positions), the value as text and the rule.
///
/// Displays as `modes[1].rho_star = 0.2 must be < segment.rho_max = 0.16`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FieldError {
    /// TOML path of the offending key, e.g. `schedule.changes[0].mode`.
    pub path: String,
    /// The offending value as text (`NaN`, `inf`, `1e300`, `(missing)`, `[1.8, 2.4]`).
    pub value: String,
    /// The rule it breaks, e.g. `must be finite and > 0`.
    pub rule: String,
}

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} = {} {}", self.path, self.value, self.rule)
    }
}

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
    #[error("`{spec}` is neither a preset nor a scenario file; presets: {}", presets.join(", "))]
    UnknownSpec {
        /// What was asked for.
        spec: String,
        /// The preset names.
        presets: Vec<String>,
    },
    /// The scenario could not be printed as TOML.
    #[error("cannot print the scenario as TOML: {0}")]
    Serialize(String),
    /// Validation failed; every violated rule.
    #[error("invalid scenario:\n  {}", .0.iter().map(ToString::to_string).collect::<Vec<_>>().join("\n  "))]
    Invalid(Vec<FieldError>),
}

impl From<Vec<FieldError>> for ScenarioError {
    fn from(errors: Vec<FieldError>) -> Self {
        ScenarioError::Invalid(errors)
    }
}

// ---------------------------------------------------------------------------------------------
// Schema
// ---------------------------------------------------------------------------------------------

/// A complete run description. Defaults: the paper's segment and (equilibrium) modes, mode 1
/// throughout, paper gains with the negative sign, all uncertainties on, no attack.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scenario {
    /// Preset name or free text (default `""`).
    pub name: String,
    /// What the scenario is about (default `""`).
    pub description: String,
    /// Master seed: every random draw of a run derives from it (default 1).
    pub seed: u64,
    /// The road segment.
    pub segment: SegmentConfig,
    /// The admissible traffic modes, sorted by id, ids exactly `1..=m` (default: the paper's
    /// three modes with `v_f = 24/28/32 m/s`, `rho* = 0.12`).
    pub modes: Vec<ModeConfig>,
    /// The true traffic mode over time.
    pub schedule: ScheduleConfig,
    /// The ramp-metering law.
    pub control: ControlConfig,
    /// The supervisor that identifies the mode and sends the switching command.
    pub supervisor: SupervisorConfig,
    /// Uncertainties: mainline flow, free-flow speed, in-domain forcing, sensor noise.
    pub uncertainty: UncertaintyConfig,
    /// The initial state.
    pub initial: InitialConfig,
    /// Grid, time stepping, plant model.
    pub numerics: NumericsConfig,
    /// Sampling of the recorded outputs.
    pub output: OutputConfig,
    /// The attack on the switching command.
    pub attack: AttackConfig,
    /// The detector bank.
    pub detector: DetectorConfig,
    /// The decision rule on the residual.
    pub decision: DecisionConfig,
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            name: String::new(),
            description: String::new(),
            seed: 1,
            segment: SegmentConfig::default(),
            modes: samples::paper_modes()
                .into_iter()
                .map(ModeConfig::from)
                .collect(),
            schedule: ScheduleConfig::default(),
            control: ControlConfig::default(),
            supervisor: SupervisorConfig::default(),
            uncertainty: UncertaintyConfig::default(),
            initial: InitialConfig::default(),
            numerics: NumericsConfig::default(),
            output: OutputConfig::default(),
            attack: AttackConfig::default(),
            detector: DetectorConfig::default(),
            decision: DecisionConfig::default(),
        }
    }
}

/// `[segment]`: the road. Defaults are the paper's (`L = 1000 m`, `rho_m = 0.16 veh/m`,
/// `gamma = 1`, `tau = 60 s`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SegmentConfig {
    /// Length `L` [m] (default 1000).
    pub length: f64,
    /// Jam density `rho_m` [veh/m] (default 0.16).
    pub rho_max: f64,
    /// Pressure exponent `gamma` (default 1).
    pub gamma: f64,
    /// Relaxation time `tau` [s] (default 60).
    pub tau: f64,
}

impl Default for SegmentConfig {
    fn default() -> Self {
        samples::paper_segment().into()
    }
}

impl From<Segment> for SegmentConfig {
    fn from(s: Segment) -> Self {
        Self {
            length: s.length,
            rho_max: s.rho_max,
            gamma: s.gamma,
            tau: s.tau,
        }
    }
}

impl SegmentConfig {
    /// The model's segment.
    pub fn to_segment(&self) -> Segment {
        Segment {
            length: self.length,
            rho_max: self.rho_max,
            gamma: self.gamma,
            tau: self.tau,
        }
    }
}

/// `[[modes]]`: one traffic mode. `id`, `v_f` and `rho_star` are required.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModeConfig {
    /// 1-based id; modes are listed sorted by id, ids exactly `1..=m`.
    pub id: u32,
    /// Name ("rainy", "light", "heavy"); default `""`.
    #[serde(default)]
    pub name: String,
    /// Free-flow speed `v_f` [m/s].
    pub v_f: f64,
    /// Desired (outlet) density `rho*` [veh/m], `< segment.rho_max`.
    pub rho_star: f64,
    /// Linearization speed `v*` [m/s]; absent = the equilibrium `V(rho*)` (recommended).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub v_star: Option<f64>,
}

impl From<TrafficMode> for ModeConfig {
    fn from(m: TrafficMode) -> Self {
        Self {
            id: m.id,
            name: m.name,
            v_f: m.v_f,
            rho_star: m.rho_star,
            v_star: m.v_star,
        }
    }
}

impl ModeConfig {
    /// The model's traffic mode.
    pub fn to_mode(&self) -> TrafficMode {
        TrafficMode {
            id: self.id,
            name: self.name.clone(),
            v_f: self.v_f,
            rho_star: self.rho_star,
            v_star: self.v_star,
        }
    }
}

/// `[schedule]`: the true traffic mode over time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScheduleConfig {
    /// 1-based id of the mode the run starts in; `q_s` and the initial state follow it
    /// (default 1).
    pub initial_mode: u32,
    /// Mode changes, strictly increasing in time, all before `numerics.t_end` (default none).
    pub changes: Vec<ModeChange>,
}

impl Default for ScheduleConfig {
    fn default() -> Self {
        Self {
            initial_mode: 1,
            changes: Vec::new(),
        }
    }
}

impl ScheduleConfig {
    /// The mode id active at time `t` (the last change at or before `t`).
    pub fn mode_at(&self, t: f64) -> u32 {
        self.changes
            .iter()
            .take_while(|c| c.t <= t)
            .last()
            .map_or(self.initial_mode, |c| c.mode)
    }
}

/// One entry of `schedule.changes`: at time `t` the traffic switches to `mode`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModeChange {
    /// Time of the change [s].
    pub t: f64,
    /// 1-based id of the new mode.
    pub mode: u32,
}

/// Sign convention of the ramp law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControlSign {
    /// `U = -k (y - q*)`: negative feedback of the outflow (default; see errata 3).
    #[default]
    Negative,
    /// `U = +k (y - q*)` as printed in the paper: positive feedback, diverges for `k > 1`.
    Paper,
}

/// `[control]`: the proportional ramp-metering law, one gain per mode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControlConfig {
    /// `k^sigma` per mode (default Table II's `[1.8, 2.4, 3.5]`).
    pub gains: Vec<f64>,
    /// Sign convention (default `negative`).
    pub sign: ControlSign,
    /// Accept gains the stability analysis flags as unstable (then only a warning).
    pub allow_unstable: bool,
    /// Lower bound on the ramp control `U` [veh/s] (default: none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub u_min: Option<f64>,
    /// Upper bound on the ramp control `U` [veh/s] (default: none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub u_max: Option<f64>,
}

impl Default for ControlConfig {
    fn default() -> Self {
        Self {
            gains: samples::PAPER_GAINS.to_vec(),
            sign: ControlSign::Negative,
            allow_unstable: false,
            u_min: None,
            u_max: None,
        }
    }
}

/// `[supervisor]`: delayed mode identification and the average dwell-time rule
/// `N(t0, t) <= n0 + (t - t0)/tau_a`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SupervisorConfig {
    /// Delay between a traffic mode change and its identification [s] (default 40).
    pub identification_delay_s: f64,
    /// Chatter bound `N0` of the dwell-time rule (default 1).
    pub dwell_n0: u32,
    /// Average dwell time `tau_a` [s] (default 60).
    pub dwell_tau_a_s: f64,
}

impl Default for SupervisorConfig {
    fn default() -> Self {
        Self {
            identification_delay_s: 40.0,
            dwell_n0: 1,
            dwell_tau_a_s: 60.0,
        }
    }
}

/// `[uncertainty]`: the four sources of Sec. IV. `enabled = false` switches all off; each source
/// also has its own switch. Levels are validated even when a source is off.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct UncertaintyConfig {
    /// Master switch (default true).
    pub enabled: bool,
    /// Mainline flow `q_s` variation.
    pub mainline: MainlineUncertainty,
    /// Free-flow speed offset.
    pub v_f: VfUncertainty,
    /// In-domain forcing `eta_q`, `eta_v`.
    pub forcing: ForcingUncertainty,
    /// Measurement noise on `y`.
    pub noise: NoiseConfig,
}

impl Default for UncertaintyConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            mainline: MainlineUncertainty::default(),
            v_f: VfUncertainty::default(),
            forcing: ForcingUncertainty::default(),
            noise: NoiseConfig::default(),
        }
    }
}

/// `[uncertainty.mainline]`: `q_s(t) = q*(1 + offset + amplitude sin(2 pi t/period + phi))`,
/// `phi` uniform in `[0, 2 pi)` per run. Paper: `+-10 %`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MainlineUncertainty {
    /// Switch (default true).
    pub enabled: bool,
    /// Relative amplitude (default 0.10); `amplitude + |offset| < 1`.
    pub amplitude: f64,
    /// Period [s] (default 300).
    pub period_s: f64,
    /// Relative constant offset (default 0).
    pub offset: f64,
}

impl Default for MainlineUncertainty {
    fn default() -> Self {
        Self {
            enabled: true,
            amplitude: 0.10,
            period_s: 300.0,
            offset: 0.0,
        }
    }
}

/// `[uncertainty.v_f]`: a uniform offset in `[-half_width, half_width]` on `v_f`, drawn per run
/// and per mode. Paper: `+-2.5 m/s`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VfUncertainty {
    /// Switch (default true).
    pub enabled: bool,
    /// Half-width [m/s] (default 2.5); must be below every mode's `v_f`.
    pub half_width: f64,
}

impl Default for VfUncertainty {
    fn default() -> Self {
        Self {
            enabled: true,
            half_width: samples::PAPER_VF_UNCERTAINTY,
        }
    }
}

/// `[uncertainty.forcing]`: sinusoidal in-domain source terms `eta_q`, `eta_v`, as a relative
/// rate (`0.0012` = the paper's `0.12 %`, read per second) with the given period.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ForcingUncertainty {
    /// Switch (default true).
    pub enabled: bool,
    /// Relative amplitude [1/s] (default 0.0012).
    pub amplitude: f64,
    /// Period [s] (default 60).
    pub period_s: f64,
}

impl Default for ForcingUncertainty {
    fn default() -> Self {
        Self {
            enabled: true,
            amplitude: 0.0012,
            period_s: 60.0,
        }
    }
}

/// Distribution of the measurement noise.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NoiseKind {
    /// Uniform in `[-level, level]` (default; the paper's "+-2 %").
    #[default]
    Uniform,
    /// Gaussian with standard deviation `level`.
    Gaussian,
}

/// `[uncertainty.noise]`: multiplicative sensor noise `y = q(L)(1 + e)`, drawn every step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NoiseConfig {
    /// Switch (default true).
    pub enabled: bool,
    /// Distribution (default `uniform`).
    pub kind: NoiseKind,
    /// Half-width (uniform) or sigma (gaussian), relative; `< 1` (default 0.02).
    pub level: f64,
}

impl Default for NoiseConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            kind: NoiseKind::Uniform,
            level: 0.02,
        }
    }
}

/// `[initial]`: `q = q*(1 + a sin(2 pi x/L))`, `v = v*(1 + a cos(2 pi x/L))` about the initial
/// mode's equilibrium.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InitialConfig {
    /// Relative amplitude `a`, `0 <= a < 1` (default 0.02).
    pub perturbation: f64,
}

impl Default for InitialConfig {
    fn default() -> Self {
        Self { perturbation: 0.02 }
    }
}

/// Which plant model the run integrates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlantKind {
    /// The nonlinear ARZ finite-volume plant (default).
    #[default]
    Arz,
    /// The linearized `(W, V)` transport model.
    Linear,
}

/// The observers' default cell size floor [m]. The observers integrate the linear (W, V) system,
/// whose solutions are smooth between the inlet events: on the linear plant their matched error
/// after 1.1 T is below 1e-4 of its initial size at 10 m, and a 40-seed case-II campaign gives
/// the same AUC within 0.001 at 2.5 and 10 m (docs/VALIDATION.md), for a quarter of the cost.
pub const DEFAULT_MIN_OBSERVER_DX: f64 = 10.0;

/// `[numerics]`: grid, time step and scheme.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NumericsConfig {
    /// Final time [s] (default 600).
    pub t_end: f64,
    /// Cell size [m] (default 2.5).
    pub dx: f64,
    /// Spatial order, 1 or 2 (default 2: MUSCL + SSP-RK2).
    pub order: u32,
    /// CFL number in `(0, 1]` (default 0.9).
    pub cfl: f64,
    /// Fixed time step [s]; absent = from `cfl` (default: absent).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dt: Option<f64>,
    /// Sample period of the loop [s]: the sensor, the supervisor, the meter (zero-order hold) and
    /// the detectors act every `sample_dt`, whatever the grid; the plant takes as many CFL steps
    /// as its current wave speeds need in between (`max_substeps`). Absent (default): the loop
    /// runs at the plant's CFL step, which depends on `dx`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sample_dt: Option<f64>,
    /// Inlet density cap as a fraction of `rho_max`, in `(0, 1]` (default 0.98).
    pub rho_cap_fraction: f64,
    /// Plant model (default `arz`).
    pub plant: PlantKind,
    /// Most plant substeps per loop step when the traffic outruns the CFL limit of `dt` (an
    /// emptying road), in `[1, 1024]`; 1 makes that a numerical breakdown (default 32).
    pub max_substeps: u32,
    /// Inlet boundary condition: `characteristic` (default) or `lebacque` (demand-supply).
    pub inlet: rampguard_model::InletKind,
}

impl Default for NumericsConfig {
    fn default() -> Self {
        Self {
            t_end: 600.0,
            dx: 2.5,
            order: 2,
            cfl: 0.9,
            dt: None,
            sample_dt: None,
            rho_cap_fraction: 0.98,
            plant: PlantKind::Arz,
            max_substeps: 32,
            inlet: rampguard_model::InletKind::Characteristic,
        }
    }
}

/// `[output]`: sampling of the recorded signals and fields.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OutputConfig {
    /// Time-series sampling interval [s] (default 1).
    pub dt: f64,
    /// Space-time field sampling interval [s] (default 5).
    pub fields_dt: f64,
    /// Space-time field spacing [m] (default 10).
    pub fields_dx: f64,
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            dt: 1.0,
            fields_dt: 5.0,
            fields_dx: 10.0,
        }
    }
}

/// The attack on the switching command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AttackKind {
    /// No attack (default); every other `[attack]` key is ignored.
    #[default]
    None,
    /// Denial of switching: the meter keeps the last command received before `onset_s`.
    Dos,
    /// False mode injection: the meter receives `target_mode` from `onset_s`.
    Fdi,
    /// Replay of the commands recorded in `[record_start_s, record_end_s)`.
    Replay,
}

impl fmt::Display for AttackKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            AttackKind::None => "none",
            AttackKind::Dos => "dos",
            AttackKind::Fdi => "fdi",
            AttackKind::Replay => "replay",
        })
    }
}

/// `[attack]`: all keys but `kind` are optional; which are required depends on `kind`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AttackConfig {
    /// Attack kind (default `none`).
    pub kind: AttackKind,
    /// Start [s]; required unless `kind = none`; `0 <= onset_s < t_end`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub onset_s: Option<f64>,
    /// End [s]; absent = until the end of the run; `> onset_s`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub end_s: Option<f64>,
    /// Injected mode id (FDI only, required there).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target_mode: Option<u32>,
    /// Start of the recording window (replay only, required there) [s].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub record_start_s: Option<f64>,
    /// End of the recording window (replay only, required there), `<= onset_s` [s].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub record_end_s: Option<f64>,
}

/// Where the detectors' output-injection gains come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DetectorGains {
    /// Kernels derived from the error system (default; errata 5).
    #[default]
    Derived,
    /// The kernels as printed in the paper.
    Paper,
    /// No output injection (open-loop copies of the model).
    None,
}

/// `[detector]`: the bank of mode observers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DetectorConfig {
    /// Gain source (default `derived`).
    pub gains: DetectorGains,
    /// Observer cell size [m]; absent = `numerics.dx`, but at least
    /// [`DEFAULT_MIN_OBSERVER_DX`] (10 m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dx: Option<f64>,
    /// Target boundary coefficient `lambda = l - c k3`, `|lambda| < 1` (default 0: finite-time
    /// convergence of the matched error).
    pub lambda: f64,
    /// The observers' scheme order, 1 (upwind, Euler) or 2 (MUSCL-minmod, SSP-RK2); absent =
    /// `numerics.order`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub order: Option<u32>,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        Self {
            gains: DetectorGains::Derived,
            dx: None,
            lambda: 0.0,
            order: None,
        }
    }
}

/// The decision rule applied to the residual `r(t)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DecisionRule {
    /// Alarm when `r > threshold` (default; the paper's rule).
    #[default]
    Threshold,
    /// Alarm when the mean of `r` over `window_s` exceeds `threshold`.
    MovingAverage,
    /// Alarm when `k` of the last `n` samples exceed `threshold`.
    Persistence,
    /// CUSUM `g = max(0, g + r - threshold - drift)`, alarm when `g > h`.
    Cusum,
}

/// `[decision]`: the parameters of all rules (only those of `rule` are used; all are checked).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DecisionConfig {
    /// Rule (default `threshold`).
    pub rule: DecisionRule,
    /// Threshold `J` on the residual (default 0.02, the paper's).
    pub threshold: f64,
    /// No alarm before this time [s] (default 200): the detectors' transient.
    pub warmup_s: f64,
    /// Moving-average window [s] (default 10).
    pub window_s: f64,
    /// Persistence: alarms needed (default 3).
    pub k: u32,
    /// Persistence: samples looked at (default 5).
    pub n: u32,
    /// CUSUM drift (default 0).
    pub drift: f64,
    /// CUSUM alarm level (default 0.1).
    pub h: f64,
}

impl Default for DecisionConfig {
    fn default() -> Self {
        Self {
            rule: DecisionRule::Threshold,
            threshold: 0.02,
            warmup_s: 200.0,
            window_s: 10.0,
            k: 3,
            n: 5,
            drift: 0.0,
            h: 0.1,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Parsing, printing, loading
// ---------------------------------------------------------------------------------------------

impl Scenario {
    /// Parses a TOML document. Errors carry toml's message (line, column, key).
    pub fn from_toml_str(text: &str) -> Result<Scenario, ScenarioError> {
        Self::parse_from(text, "scenario")
    }

    fn parse_from(text: &str, origin: &str) -> Result<Scenario, ScenarioError> {
        toml::from_str(text).map_err(|e| ScenarioError::Parse {
            origin: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        })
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
        Self::parse_from(&text, &origin)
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
        let mut scenario = Self::parse_from(text, origin)?;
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

    /// The model's segment.
    pub fn segment(&self) -> Segment {
        self.segment.to_segment()
    }

    /// The model's traffic modes, in id order.
    pub fn traffic_modes(&self) -> Vec<TrafficMode> {
        self.modes.iter().map(ModeConfig::to_mode).collect()
    }

    /// The observers' scheme order: `detector.order`, else `numerics.order`.
    pub fn detector_order(&self) -> u32 {
        self.detector.order.unwrap_or(self.numerics.order)
    }

    /// Observer cell size: `detector.dx`, else `max(numerics.dx, 10 m)`.
    pub fn detector_dx(&self) -> f64 {
        self.detector
            .dx
            .unwrap_or(self.numerics.dx.max(DEFAULT_MIN_OBSERVER_DX))
    }

    /// The time step the run will use: `numerics.dt`, else `cfl dx / (1.25 max |lambda|)` over
    /// the modes' equilibria. `None` when the modes are invalid.
    pub fn estimated_dt(&self) -> Option<f64> {
        if let Some(dt) = self.numerics.dt {
            return Some(dt);
        }
        let seg = self.segment();
        let s = self
            .modes
            .iter()
            .map(|m| m.to_mode().constants(&seg, 0.0).ok())
            .collect::<Option<Vec<_>>>()?
            .iter()
            .map(max_wave_speed)
            .fold(0.0, f64::max);
        let dt = self.numerics.cfl * self.numerics.dx / (WAVE_SPEED_MARGIN * s);
        (dt.is_finite() && dt > 0.0).then_some(dt)
    }
}

fn resolve(spec: &str) -> Result<(String, std::borrow::Cow<'static, str>), ScenarioError> {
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
    Err(ScenarioError::UnknownSpec {
        spec: spec.to_string(),
        presets: presets::names().iter().map(ToString::to_string).collect(),
    })
}

fn max_wave_speed(c: &ModeConstants) -> f64 {
    c.lambda1.abs().max(c.lambda2.abs())
}

// ---------------------------------------------------------------------------------------------
// Validation
// ---------------------------------------------------------------------------------------------

/// Formats a number for messages: shortest round-trip text, exponent for huge/tiny values.
pub(crate) fn num(v: f64) -> String {
    format!("{v:?}")
}

fn list(v: &[f64]) -> String {
    format!(
        "[{}]",
        v.iter().map(|x| num(*x)).collect::<Vec<_>>().join(", ")
    )
}

#[derive(Default)]
struct Checker {
    errors: Vec<FieldError>,
    warnings: Vec<Warning>,
}

impl Checker {
    fn err(&mut self, path: impl Into<String>, value: impl Into<String>, rule: impl Into<String>) {
        self.errors.push(FieldError {
            path: path.into(),
            value: value.into(),
            rule: rule.into(),
        });
    }

    fn warn(&mut self, path: impl Into<String>, message: impl Into<String>) {
        self.warnings.push(Warning {
            path: path.into(),
            message: message.into(),
        });
    }

    /// finite and > 0
    fn positive(&mut self, path: &str, v: f64) -> bool {
        let ok = v.is_finite() && v > 0.0;
        if !ok {
            self.err(path, num(v), "must be finite and > 0");
        }
        ok
    }

    /// finite and >= 0
    fn non_negative(&mut self, path: &str, v: f64) -> bool {
        let ok = v.is_finite() && v >= 0.0;
        if !ok {
            self.err(path, num(v), "must be finite and >= 0");
        }
        ok
    }

    fn finite(&mut self, path: &str, v: f64) -> bool {
        let ok = v.is_finite();
        if !ok {
            self.err(path, num(v), "must be finite");
        }
        ok
    }

    /// finite, >= 0 and < 1
    fn fraction(&mut self, path: &str, v: f64) -> bool {
        let ok = v.is_finite() && (0.0..1.0).contains(&v);
        if !ok {
            self.err(path, num(v), "must be finite, >= 0 and < 1");
        }
        ok
    }
}

/// The ramp-gain stability check plugged into [`Scenario::validate_with`]: given a mode's
/// constants, its gain and the sign convention, `Some(reason)` when the closed loop is unstable.
pub type GainCheck<'a> = &'a dyn Fn(&ModeConstants, f64, ControlSign) -> Option<String>;

impl Scenario {
    /// Checks every rule; returns all violations at once, or the warnings.
    /// Equivalent to [`Scenario::validate_with`] with a gain check that accepts every gain.
    pub fn validate(&self) -> Result<Vec<Warning>, Vec<FieldError>> {
        self.validate_with(&|_, _, _| None)
    }

    /// Checks every rule, consulting `gain_check` for each mode's ramp gain: its `Some(reason)`
    /// becomes a [`FieldError`] on `control.gains[i]`, or a [`Warning`] when
    /// `control.allow_unstable` is set.
    ///
    /// Errors on one field may entail errors on fields that depend on it (e.g. a smaller
    /// `segment.rho_max` fails `modes[i].rho_star`); a field whose own check fails is not used
    /// in dependent checks, so one bad value yields one error wherever possible.
    pub fn validate_with(
        &self,
        gain_check: GainCheck<'_>,
    ) -> Result<Vec<Warning>, Vec<FieldError>> {
        let mut c = Checker::default();
        let seg = &self.segment;

        // --- segment
        let length_ok = c.positive("segment.length", seg.length);
        let rho_max_ok = c.positive("segment.rho_max", seg.rho_max);
        let gamma_ok = c.positive("segment.gamma", seg.gamma);
        let tau_ok = c.positive("segment.tau", seg.tau);
        let seg_ok = length_ok && rho_max_ok && gamma_ok && tau_ok;

        // --- modes
        let m = self.modes.len();
        if m == 0 {
            c.err("modes", "[]", "must list at least one mode");
        }
        let mut constants: Vec<Option<ModeConstants>> = vec![None; m];
        for (i, mode) in self.modes.iter().enumerate() {
            let p = |f: &str| format!("modes[{i}].{f}");
            let expected = i as u32 + 1;
            if mode.id != expected {
                let rule = match self.modes[..i].iter().position(|o| o.id == mode.id) {
                    Some(j) => format!("duplicates modes[{j}].id (mode ids must be unique)"),
                    None => format!(
                        "must be {expected}: modes are listed sorted by id, with ids exactly 1..={m}"
                    ),
                };
                c.err(p("id"), mode.id.to_string(), rule);
            }
            let v_f_ok = c.positive(&p("v_f"), mode.v_f);
            let mut rho_ok = c.positive(&p("rho_star"), mode.rho_star);
            if rho_ok && rho_max_ok && mode.rho_star >= seg.rho_max {
                rho_ok = false;
                c.err(
                    p("rho_star"),
                    num(mode.rho_star),
                    format!("must be < segment.rho_max = {}", num(seg.rho_max)),
                );
            }
            let v_star_ok = mode.v_star.is_none_or(|v| c.positive(&p("v_star"), v));
            if !(seg_ok && v_f_ok && rho_ok && v_star_ok) {
                continue;
            }
            let mut model_mode = mode.to_mode();
            model_mode.id = expected; // names errors by position
            match model_mode.constants(&self.segment(), 0.0) {
                Ok(k) => {
                    if k.equilibrium_gap.abs() > EQUILIBRIUM_TOLERANCE {
                        c.warn(
                            p("v_star"),
                            format!(
                                "v_star = {} is not the equilibrium V(rho_star) = {} (gap {:.3e} m/s): \
                                 the uniform state (rho_star, v_star) is not a steady state of the plant",
                                num(k.v_star),
                                num(k.v_star + k.equilibrium_gap),
                                k.equilibrium_gap
                            ),
                        );
                    }
                    if !k.is_congested() {
                        c.warn(
                            format!("modes[{i}]"),
                            format!(
                                "not congested (lambda1 = {} >= 0): the detector design assumes \
                                 lambda1 < 0 < lambda2",
                                num(k.lambda1)
                            ),
                        );
                    }
                    let finite = [k.v_star, k.p_star, k.h, k.l, k.c, k.lambda1]
                        .iter()
                        .all(|x| x.is_finite());
                    if finite {
                        constants[i] = Some(k);
                    } else {
                        c.err(
                            p("v_f"),
                            num(mode.v_f),
                            "gives non-finite linearization constants",
                        );
                    }
                }
                Err(rampguard_model::ModelError::Field { field, value, rule }) => {
                    c.err(field, num(value), rule)
                }
            }
        }
        let id_ok = |id: u32| (1..=m as u32).contains(&id);
        let id_rule = format!("must be a mode id (1..={m})");

        // --- numerics (t_end first: the schedule and the attack refer to it)
        let n = &self.numerics;
        let t_end_ok = c.positive("numerics.t_end", n.t_end);
        let t_end = t_end_ok.then_some(n.t_end);
        let mut dx_ok = c.positive("numerics.dx", n.dx);
        if dx_ok && length_ok {
            dx_ok = self.check_grid(&mut c, "numerics.dx", n.dx);
        }
        if n.order != 1 && n.order != 2 {
            c.err("numerics.order", n.order.to_string(), "must be 1 or 2");
        }
        let mut cfl_ok = c.positive("numerics.cfl", n.cfl);
        if cfl_ok && n.cfl > 1.0 {
            cfl_ok = false;
            c.err("numerics.cfl", num(n.cfl), "must be <= 1");
        }
        let dt_ok = n.dt.is_none_or(|dt| c.positive("numerics.dt", dt));
        if let Some(ts) = n.sample_dt
            && c.positive("numerics.sample_dt", ts)
            && n.dt.is_some()
        {
            c.err(
                "numerics.sample_dt",
                num(ts),
                "cannot be combined with numerics.dt: give the loop's sample period or the \
                 plant's fixed step, not both",
            );
        }
        if !(1..=1024).contains(&n.max_substeps) {
            c.err(
                "numerics.max_substeps",
                n.max_substeps.to_string(),
                "must be in [1, 1024]",
            );
        }
        if !(n.rho_cap_fraction.is_finite()
            && n.rho_cap_fraction > 0.0
            && n.rho_cap_fraction <= 1.0)
        {
            c.err(
                "numerics.rho_cap_fraction",
                num(n.rho_cap_fraction),
                "must be finite, > 0 and <= 1",
            );
        }
        // Wave speeds over the valid modes (all of them, or no estimate).
        let speed = (m > 0 && constants.iter().all(Option::is_some)).then(|| {
            constants
                .iter()
                .flatten()
                .map(max_wave_speed)
                .fold(0.0, f64::max)
        });
        let mut dt_est = None;
        if let (Some(s), true, true, true) = (speed, dx_ok, cfl_ok, dt_ok) {
            let dt_cfl = n.cfl * n.dx / s;
            match n.dt {
                Some(dt) if dt > dt_cfl => c.err(
                    "numerics.dt",
                    num(dt),
                    format!(
                        "exceeds the CFL limit cfl*dx/max|lambda| = {} s at the modes' equilibria",
                        num(dt_cfl)
                    ),
                ),
                Some(dt) => dt_est = Some(dt),
                None => dt_est = Some(dt_cfl / WAVE_SPEED_MARGIN),
            }
        }
        if let (Some(dt), Some(t_end)) = (dt_est, t_end) {
            let steps = t_end / dt;
            if !(steps <= MAX_STEPS) {
                c.err(
                    "numerics.t_end",
                    num(t_end),
                    format!(
                        "needs {steps:.3e} time steps of {} s (numerics.dt or cfl*dx/(1.25 max|lambda|)), \
                         more than {MAX_STEPS:e}",
                        num(dt)
                    ),
                );
            }
        }

        // --- schedule
        let s = &self.schedule;
        if !id_ok(s.initial_mode) {
            c.err(
                "schedule.initial_mode",
                s.initial_mode.to_string(),
                id_rule.clone(),
            );
        }
        let mut prev_t: Option<f64> = None;
        let mut prev_mode = s.initial_mode;
        for (i, ch) in s.changes.iter().enumerate() {
            let path = format!("schedule.changes[{i}].t");
            if c.non_negative(&path, ch.t) {
                if let Some(pt) = prev_t
                    && ch.t <= pt
                {
                    c.err(
                        &path,
                        num(ch.t),
                        format!(
                            "must be > schedule.changes[{}].t = {} (strictly increasing)",
                            i - 1,
                            num(pt)
                        ),
                    );
                }
                if let Some(te) = t_end
                    && ch.t >= te
                {
                    c.err(
                        &path,
                        num(ch.t),
                        format!("must be < numerics.t_end = {}", num(te)),
                    );
                }
                prev_t = Some(ch.t);
            }
            let mpath = format!("schedule.changes[{i}].mode");
            if !id_ok(ch.mode) {
                c.err(&mpath, ch.mode.to_string(), id_rule.clone());
            } else if ch.mode == prev_mode {
                c.warn(
                    &mpath,
                    format!("mode {} is already active: no change", ch.mode),
                );
            }
            prev_mode = ch.mode;
        }

        // --- control
        let ctl = &self.control;
        if ctl.gains.len() != m {
            c.err(
                "control.gains",
                list(&ctl.gains),
                format!("must have one gain per mode ({m}), has {}", ctl.gains.len()),
            );
        }
        for (i, &k) in ctl.gains.iter().enumerate() {
            let path = format!("control.gains[{i}]");
            if !c.non_negative(&path, k) {
                continue;
            }
            if let Some(Some(consts)) = constants.get(i)
                && let Some(reason) = gain_check(consts, k, ctl.sign)
            {
                if ctl.allow_unstable {
                    c.warn(
                        &path,
                        format!(
                            "k = {} is unstable ({reason}); allowed by control.allow_unstable",
                            num(k)
                        ),
                    );
                } else {
                    c.err(
                        &path,
                        num(k),
                        format!("is unstable: {reason} (set control.allow_unstable = true to run anyway)"),
                    );
                }
            }
        }
        if ctl.sign == ControlSign::Paper {
            c.warn(
                "control.sign",
                "paper: U = +k (y - q*) feeds the outflow back positively; the loop diverges for k > 1",
            );
        }
        let u_min_ok = ctl.u_min.is_none_or(|u| c.finite("control.u_min", u));
        let u_max_ok = ctl.u_max.is_none_or(|u| c.finite("control.u_max", u));
        if let (Some(lo), Some(hi), true, true) = (ctl.u_min, ctl.u_max, u_min_ok, u_max_ok)
            && lo > hi
        {
            c.err(
                "control.u_max",
                num(hi),
                format!("must be >= control.u_min = {}", num(lo)),
            );
        }

        // --- supervisor
        let sup = &self.supervisor;
        c.non_negative(
            "supervisor.identification_delay_s",
            sup.identification_delay_s,
        );
        c.positive("supervisor.dwell_tau_a_s", sup.dwell_tau_a_s);

        // --- uncertainty
        let u = &self.uncertainty;
        let amp_ok = c.non_negative("uncertainty.mainline.amplitude", u.mainline.amplitude);
        let off_ok = c.finite("uncertainty.mainline.offset", u.mainline.offset);
        if amp_ok && off_ok && u.mainline.amplitude + u.mainline.offset.abs() >= 1.0 {
            c.err(
                "uncertainty.mainline.amplitude",
                num(u.mainline.amplitude),
                format!(
                    "plus |uncertainty.mainline.offset| = {} must be < 1 (q_s must stay positive)",
                    num(u.mainline.offset.abs())
                ),
            );
        }
        c.positive("uncertainty.mainline.period_s", u.mainline.period_s);
        if c.non_negative("uncertainty.v_f.half_width", u.v_f.half_width) {
            let min_vf = self
                .modes
                .iter()
                .map(|m| m.v_f)
                .filter(|v| v.is_finite() && *v > 0.0)
                .fold(f64::INFINITY, f64::min);
            if min_vf.is_finite() && u.v_f.half_width >= min_vf {
                c.err(
                    "uncertainty.v_f.half_width",
                    num(u.v_f.half_width),
                    format!(
                        "must be < the smallest modes[i].v_f = {} (v_f must stay positive)",
                        num(min_vf)
                    ),
                );
            }
        }
        c.non_negative("uncertainty.forcing.amplitude", u.forcing.amplitude);
        c.positive("uncertainty.forcing.period_s", u.forcing.period_s);
        c.fraction("uncertainty.noise.level", u.noise.level);

        // --- initial
        c.fraction("initial.perturbation", self.initial.perturbation);

        // --- output
        let o = &self.output;
        if c.positive("output.dt", o.dt)
            && let Some(dt) = dt_est
            && o.dt < dt
        {
            c.warn(
                "output.dt",
                format!(
                    "{} s is shorter than the time step {} s: every step is recorded",
                    num(o.dt),
                    num(dt)
                ),
            );
        }
        c.positive("output.fields_dt", o.fields_dt);
        if c.positive("output.fields_dx", o.fields_dx) && dx_ok && o.fields_dx < n.dx {
            c.warn(
                "output.fields_dx",
                format!(
                    "{} m is finer than numerics.dx = {} m: every cell is recorded",
                    num(o.fields_dx),
                    num(n.dx)
                ),
            );
        }

        // --- attack
        self.check_attack(&mut c, t_end, &id_ok, &id_rule);

        // --- detector
        let d = &self.detector;
        if let Some(ddx) = d.dx
            && c.positive("detector.dx", ddx)
            && length_ok
        {
            self.check_grid(&mut c, "detector.dx", ddx);
        }
        if let Some(o) = d.order
            && o != 1
            && o != 2
        {
            c.err("detector.order", o.to_string(), "must be 1 or 2");
        }
        if !(d.lambda.is_finite() && d.lambda.abs() < 1.0) {
            c.err(
                "detector.lambda",
                num(d.lambda),
                "must be finite with |lambda| < 1",
            );
        }

        // --- decision
        let dc = &self.decision;
        c.positive("decision.threshold", dc.threshold);
        if c.non_negative("decision.warmup_s", dc.warmup_s)
            && let Some(te) = t_end
            && dc.warmup_s >= te
        {
            c.warn(
                "decision.warmup_s",
                format!(
                    "{} s is not before numerics.t_end = {} s: no alarm can be raised",
                    num(dc.warmup_s),
                    num(te)
                ),
            );
        }
        c.positive("decision.window_s", dc.window_s);
        if dc.n < 1 {
            c.err("decision.n", dc.n.to_string(), "must be >= 1");
        }
        if dc.k < 1 {
            c.err("decision.k", dc.k.to_string(), "must be >= 1");
        } else if dc.n >= 1 && dc.k > dc.n {
            c.err(
                "decision.k",
                dc.k.to_string(),
                format!("must be <= decision.n = {}", dc.n),
            );
        }
        c.non_negative("decision.drift", dc.drift);
        c.positive("decision.h", dc.h);

        if c.errors.is_empty() {
            Ok(c.warnings)
        } else {
            Err(c.errors)
        }
    }

    /// Cell size `dx` (already finite > 0) against the segment: `dx <= L`, `L/dx <= 1e5`.
    fn check_grid(&self, c: &mut Checker, path: &str, dx: f64) -> bool {
        let length = self.segment.length;
        if dx > length {
            c.err(
                path,
                num(dx),
                format!("must be <= segment.length = {}", num(length)),
            );
            return false;
        }
        let cells = length / dx;
        if !(cells <= MAX_CELLS) {
            c.err(
                path,
                num(dx),
                format!("gives {cells:.3e} cells (segment.length / dx), more than {MAX_CELLS:e}"),
            );
            return false;
        }
        true
    }

    fn check_attack(
        &self,
        c: &mut Checker,
        t_end: Option<f64>,
        id_ok: &dyn Fn(u32) -> bool,
        id_rule: &str,
    ) {
        let a = &self.attack;
        if a.kind == AttackKind::None {
            return; // every other key is ignored
        }
        let kind = a.kind;
        let required = |c: &mut Checker, path: &str| {
            c.err(
                path,
                "(missing)",
                format!("is required when attack.kind = {kind}"),
            );
        };
        let onset = match a.onset_s {
            None => {
                required(c, "attack.onset_s");
                None
            }
            Some(t) if c.non_negative("attack.onset_s", t) => match t_end {
                Some(te) if t >= te => {
                    c.err(
                        "attack.onset_s",
                        num(t),
                        format!("must be < numerics.t_end = {}", num(te)),
                    );
                    None
                }
                _ => Some(t),
            },
            Some(_) => None,
        };
        if let Some(end) = a.end_s
            && c.finite("attack.end_s", end)
            && let Some(on) = onset
            && end <= on
        {
            c.err(
                "attack.end_s",
                num(end),
                format!("must be > attack.onset_s = {}", num(on)),
            );
        }
        match kind {
            AttackKind::Fdi => match a.target_mode {
                None => required(c, "attack.target_mode"),
                Some(j) if !id_ok(j) => c.err("attack.target_mode", j.to_string(), id_rule),
                Some(j) => {
                    if let Some(on) = onset {
                        let active = self.schedule.mode_at(on);
                        if active == j {
                            c.warn(
                                "attack.target_mode",
                                format!(
                                    "mode {j} is the traffic mode at the onset ({} s): the injection \
                                     only matters if the supervisor would switch away from it",
                                    num(on)
                                ),
                            );
                        }
                    }
                }
            },
            AttackKind::Replay => {
                let start = match a.record_start_s {
                    None => {
                        required(c, "attack.record_start_s");
                        None
                    }
                    Some(t) => c.non_negative("attack.record_start_s", t).then_some(t),
                };
                match a.record_end_s {
                    None => required(c, "attack.record_end_s"),
                    Some(t) if c.finite("attack.record_end_s", t) => {
                        if let Some(s0) = start
                            && t <= s0
                        {
                            c.err(
                                "attack.record_end_s",
                                num(t),
                                format!("must be > attack.record_start_s = {}", num(s0)),
                            );
                        } else if let Some(on) = onset
                            && t > on
                        {
                            c.err(
                                "attack.record_end_s",
                                num(t),
                                format!("must be <= attack.onset_s = {}", num(on)),
                            );
                        }
                    }
                    Some(_) => {}
                }
                if a.target_mode.is_some() {
                    c.warn("attack.target_mode", "ignored unless attack.kind = fdi");
                }
            }
            AttackKind::Dos => {
                for (key, set) in [
                    ("attack.target_mode", a.target_mode.is_some()),
                    ("attack.record_start_s", a.record_start_s.is_some()),
                    ("attack.record_end_s", a.record_end_s.is_some()),
                ] {
                    if set {
                        c.warn(key, "ignored when attack.kind = dos");
                    }
                }
            }
            AttackKind::None => unreachable!(),
        }
    }
}

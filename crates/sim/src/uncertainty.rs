//! The uncertainties of Sec. IV and the random draws of a run.
//!
//! - `[uncertainty]` settings: mainline flow, free-flow speed offsets, in-domain forcing, sensor
//!   noise ([`UncertaintySettings`]), each with its defaults and `validate(prefix)`.
//! - The draws: one `ChaCha8Rng` per source, seeded from the scenario seed and put on the
//!   source's own stream, so switching one source off never shifts another's draws
//!   ([`Draws`], [`Noise`]).
//! - The processes they drive: the mainline demand [`MainlineDemand`] and the forcing
//!   [`SinusoidalForcing`].

use std::f64::consts::TAU;
use std::sync::Arc;

use rampguard_model::Forcing;

use crate::demand::Profile;
use rampguard_model::field::{Checks, FieldError};
use rampguard_schema::Draws;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// `[uncertainty]`: the four sources of Sec. IV. `enabled = false` switches all off; each source
/// also has its own switch. Levels are validated even when a source is off.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct UncertaintySettings {
    /// Master switch (default true).
    pub enabled: bool,
    /// Mainline flow `q_s` variation.
    pub mainline: MainlineUncertainty,
    /// Free-flow speed offset.
    pub v_f: VfUncertainty,
    /// In-domain forcing `eta_q`, `eta_v`.
    pub forcing: ForcingUncertainty,
    /// Measurement noise of the sensors.
    pub noise: NoiseSettings,
}

impl Default for UncertaintySettings {
    fn default() -> Self {
        Self::paper()
    }
}

impl UncertaintySettings {
    /// The paper's four sources, all on.
    pub fn paper() -> Self {
        Self {
            enabled: true,
            mainline: MainlineUncertainty::default(),
            v_f: VfUncertainty::default(),
            forcing: ForcingUncertainty::default(),
            noise: NoiseSettings::default(),
        }
    }

    /// The `v_f` half-width in effect (0 when the source is off).
    pub fn v_f_half_width(&self) -> f64 {
        if self.enabled && self.v_f.enabled {
            self.v_f.half_width
        } else {
            0.0
        }
    }

    /// Each source's own rules, named `{prefix}.mainline.amplitude`, ...; the rules against the
    /// modes (`v_f` half-width, demand against capacity) are the scenario's.
    pub fn validate(&self, prefix: &str) -> Vec<FieldError> {
        let p = |k: &str| rampguard_model::field::join(prefix, k);
        let mut e = self.mainline.validate(&p("mainline"));
        e.extend(self.v_f.validate(&p("v_f")));
        e.extend(self.forcing.validate(&p("forcing")));
        e.extend(self.noise.validate(&p("noise")));
        e
    }
}

/// `[uncertainty.mainline]`: `q_s(t) = q*(1 + offset + amplitude sin(2 pi t/period + phi))`,
/// `phi` uniform in `[0, 2 pi)` per run. Paper: `+-10 %`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MainlineUncertainty {
    /// Switch (default true).
    pub enabled: bool,
    /// Relative amplitude (default 0.10), in `[0, 1]`.
    pub amplitude: f64,
    /// Period \[s\] (default 300), in `[1, 86400]`.
    pub period_s: f64,
    /// Relative constant offset (default 0), in `[-1, 1]`; `offset - amplitude >= -1` (the demand
    /// never goes negative), and the largest demand stays within 150 % of capacity.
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

impl MainlineUncertainty {
    /// The section's rules, named `{prefix}.amplitude`, ...
    pub fn validate(&self, prefix: &str) -> Vec<FieldError> {
        let mut c = Checks::new(prefix);
        let amp_ok = c.within("amplitude", self.amplitude, 0.0, 1.0);
        let off_ok = c.within("offset", self.offset, -1.0, 1.0);
        if amp_ok && off_ok && self.offset - self.amplitude < -1.0 {
            c.err(
                "amplitude",
                rampguard_model::field::num(self.amplitude),
                format!(
                    "with {} = {} lets the demand q*(1 + offset - amplitude) go below 0",
                    c.path("offset"),
                    rampguard_model::field::num(self.offset)
                ),
            );
        }
        c.within("period_s", self.period_s, 1.0, 86_400.0);
        c.into_errors()
    }

    /// The largest relative demand `1 + offset + amplitude` (of `q*`) when the source is on.
    pub fn peak(&self) -> f64 {
        1.0 + self.offset + self.amplitude
    }
}

/// `[uncertainty.v_f]`: a uniform offset in `[-half_width, half_width]` on `v_f`, drawn per run
/// and per mode. Paper: `+-2.5 m/s`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VfUncertainty {
    /// Switch (default true).
    pub enabled: bool,
    /// Half-width [m/s] (default 2.5), in `[0, 20]`; must be below every mode's `v_f`.
    pub half_width: f64,
}

impl Default for VfUncertainty {
    fn default() -> Self {
        Self {
            enabled: true,
            half_width: rampguard_model::samples::PAPER_VF_UNCERTAINTY,
        }
    }
}

impl VfUncertainty {
    /// `0 <= half_width <= 20`, named `{prefix}.half_width`.
    pub fn validate(&self, prefix: &str) -> Vec<FieldError> {
        let mut c = Checks::new(prefix);
        c.within("half_width", self.half_width, 0.0, 20.0);
        c.into_errors()
    }
}

/// `[uncertainty.forcing]`: sinusoidal in-domain source terms `eta_q`, `eta_v`, as a relative
/// rate (`0.0012` = the paper's `0.12 %`, read per second) with the given period.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ForcingUncertainty {
    /// Switch (default true).
    pub enabled: bool,
    /// Relative amplitude `A` (default 0.0012), in `[0, 0.2]`: the forcing moves the flux by
    /// about `A q*` (eta_q = A q* omega ...), so 0.2 is already a 20 % disturbance.
    pub amplitude: f64,
    /// Period \[s\] (default 60), in `[1, 86400]`.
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

impl ForcingUncertainty {
    /// The section's rules, named `{prefix}.amplitude`, ...
    pub fn validate(&self, prefix: &str) -> Vec<FieldError> {
        let mut c = Checks::new(prefix);
        c.within("amplitude", self.amplitude, 0.0, 0.2);
        c.within("period_s", self.period_s, 1.0, 86_400.0);
        c.into_errors()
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

/// `[uncertainty.noise]`: multiplicative sensor noise `reading = value (1 + e)`, drawn every
/// loop step (the meter's outlet measurement `y` and every sensor).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NoiseSettings {
    /// Switch (default true).
    pub enabled: bool,
    /// Distribution (default `uniform`).
    pub kind: NoiseKind,
    /// Half-width (uniform) or sigma (gaussian), relative; `0 <= level < 1` (default 0.02).
    pub level: f64,
}

impl Default for NoiseSettings {
    fn default() -> Self {
        Self {
            enabled: true,
            kind: NoiseKind::Uniform,
            level: 0.02,
        }
    }
}

impl NoiseSettings {
    /// `0 <= level < 1`, named `{prefix}.level`.
    pub fn validate(&self, prefix: &str) -> Vec<FieldError> {
        let mut c = Checks::new(prefix);
        c.fraction("level", self.level);
        c.into_errors()
    }
}

/// Name of the generator, as reported in `summary.json`.
pub const RNG_NAME: &str = "ChaCha8Rng";

/// Stream index of each source.
pub mod stream {
    /// Mainline phase `phi`.
    pub const MAINLINE: u64 = 0;
    /// Free-flow speed offsets, one per mode.
    pub const V_F: u64 = 1;
    /// Forcing phase `phi_eta`.
    pub const FORCING: u64 = 2;
    /// The meter's outlet measurement noise, one draw per step.
    pub const NOISE: u64 = 3;
    /// Sensor `k` of `[[sensors]]` draws on stream `SENSOR_BASE + k`.
    pub const SENSOR_BASE: u64 = 16;
    /// The extra noise of sensor `k`'s `noise` fault draws on stream `FAULT_BASE + k`.
    pub const FAULT_BASE: u64 = 1 << 20;
}

/// The generator of source `stream` for master seed `seed`.
pub fn source_rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// The per-run draws (the noise is drawn per step, see [`Noise`]) of the sources `u` for
/// `n_modes` modes and master seed `seed`: the mainline phase (stream [`stream::MAINLINE`]), one
/// `v_f` offset per mode (stream [`stream::V_F`]), the forcing phase (stream [`stream::FORCING`]).
/// A source that is off still draws (so switching it off shifts nothing else) and reports none.
pub fn draw(u: &UncertaintySettings, n_modes: usize, seed: u64) -> Draws {
    let phase = |stream: u64, on: bool| {
        let x: f64 = source_rng(seed, stream).random_range(0.0..TAU);
        (u.enabled && on).then_some(x)
    };
    let mut vf_rng = source_rng(seed, stream::V_F);
    let hw = u.v_f.half_width;
    let v_f_offsets = (0..n_modes)
        .map(|_| {
            let x = if hw > 0.0 {
                vf_rng.random_range(-hw..=hw)
            } else {
                0.0
            };
            if u.enabled && u.v_f.enabled { x } else { 0.0 }
        })
        .collect();
    Draws {
        rng: RNG_NAME.to_string(),
        seed,
        mainline_phase: phase(stream::MAINLINE, u.mainline.enabled),
        v_f_offsets,
        forcing_phase: phase(stream::FORCING, u.forcing.enabled),
    }
}

/// Multiplicative measurement noise `y_meas = y (1 + e)`, one draw per step.
#[derive(Debug, Clone)]
pub struct Noise {
    rng: ChaCha8Rng,
    kind: NoiseKind,
    level: f64,
    on: bool,
}

impl Noise {
    /// The noise of source `stream` at relative `level` (off when `uncertainty.enabled` or
    /// `noise.enabled` is false, or the level is 0).
    pub fn new(u: &UncertaintySettings, seed: u64, stream: u64, level: f64) -> Self {
        Self {
            rng: source_rng(seed, stream),
            kind: u.noise.kind,
            level,
            on: u.enabled && u.noise.enabled && level > 0.0,
        }
    }

    /// Noise of `kind` at `level` on source `stream`, on whatever the `uncertainty` switches say
    /// (a sensor fault's extra noise: the fault acts on its own).
    pub fn always(kind: NoiseKind, seed: u64, stream: u64, level: f64) -> Self {
        Self {
            rng: source_rng(seed, stream),
            kind,
            level,
            on: level > 0.0,
        }
    }

    /// The next relative error `e` (0 when off).
    pub fn draw(&mut self) -> f64 {
        if !self.on {
            return 0.0;
        }
        match self.kind {
            NoiseKind::Uniform => self.rng.random_range(-self.level..=self.level),
            NoiseKind::Gaussian => Normal::new(0.0, self.level)
                .map(|d| d.sample(&mut self.rng))
                .unwrap_or(0.0),
        }
    }
}

/// The mainline demand `q_s(t) = b (1 + offset + a sin(2 pi t/P + phi))` about the base `b`:
/// the current mode's `q*_alpha`, or `[demand]`'s profile `D(t)`; `q_s = b` when the source is
/// off (no phase drawn).
#[derive(Debug, Clone, PartialEq)]
pub struct MainlineDemand {
    phase: Option<f64>,
    offset: f64,
    amplitude: f64,
    period_s: f64,
    /// `[demand]`'s mainline profile `D(t)`, the base in place of the mode's `q*`
    profile: Option<Arc<Profile>>,
}

impl MainlineDemand {
    /// The demand process of the settings and the run's drawn phase.
    pub fn new(m: &MainlineUncertainty, phase: Option<f64>) -> Self {
        Self {
            phase,
            offset: m.offset,
            amplitude: m.amplitude,
            period_s: m.period_s,
            profile: None,
        }
    }

    /// The same process about the profile `D(t)` instead of the mode's set point.
    pub fn with_profile(mut self, profile: Option<Profile>) -> Self {
        self.profile = profile.map(Arc::new);
        self
    }

    /// `q_s(t) = b (1 + offset + a sin(2 pi t/P + phi))` [veh/s] (`q_s = b` with the source off),
    /// `b` the profile's `D(t)` where `[demand]` gives one, else the active mode's `q_star`.
    #[inline]
    pub fn at(&self, t: f64, q_star: f64) -> f64 {
        let base = match &self.profile {
            Some(p) => p.at(t),
            None => q_star,
        };
        match self.phase {
            Some(phi) => {
                base * (1.0 + self.offset + self.amplitude * (TAU * t / self.period_s + phi).sin())
            }
            None => base,
        }
    }
}

/// In-domain forcing `eta_q = A q* omega sin(2 pi x/L) cos(omega t + phi)`,
/// `eta_v = A v* omega cos(2 pi x/L) cos(omega t + phi)`, about the current mode's `(q*, v*)`.
#[derive(Debug, Clone)]
pub struct SinusoidalForcing {
    sin_shape: Vec<f64>,
    cos_shape: Vec<f64>,
    amplitude: f64,
    omega: f64,
    phase: f64,
    q_star: f64,
    v_star: f64,
}

impl SinusoidalForcing {
    /// Forcing on the cell centres `x` of a segment of length `length`.
    pub fn new(x: &[f64], length: f64, amplitude: f64, period_s: f64, phase: f64) -> Self {
        Self {
            sin_shape: x.iter().map(|x| (TAU * x / length).sin()).collect(),
            cos_shape: x.iter().map(|x| (TAU * x / length).cos()).collect(),
            amplitude,
            omega: TAU / period_s,
            phase,
            q_star: 0.0,
            v_star: 0.0,
        }
    }

    /// Sets the equilibrium the forcing scales with (on a traffic mode change).
    pub fn set_equilibrium(&mut self, q_star: f64, v_star: f64) {
        self.q_star = q_star;
        self.v_star = v_star;
    }
}

impl Forcing for SinusoidalForcing {
    fn eval(&self, t: f64, _x: &[f64], eta_q: &mut [f64], eta_v: &mut [f64]) {
        let a = self.amplitude * self.omega * (self.omega * t + self.phase).cos();
        let (aq, av) = (a * self.q_star, a * self.v_star);
        for (e, s) in eta_q.iter_mut().zip(&self.sin_shape) {
            *e = aq * s;
        }
        for (e, c) in eta_v.iter_mut().zip(&self.cos_shape) {
            *e = av * c;
        }
    }
}

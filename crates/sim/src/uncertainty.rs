//! The random draws of a run: one `ChaCha8Rng` per source, seeded from the scenario seed and
//! put on the source's own stream, so switching one source off never shifts another's draws.

use std::f64::consts::TAU;

use rampguard_model::Forcing;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::Serialize;

use crate::scenario::{NoiseKind, Scenario};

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
    /// Measurement noise, one draw per step.
    pub const NOISE: u64 = 3;
}

/// The generator of source `stream` for master seed `seed`.
pub fn source_rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// The per-run draws (the noise is drawn per step, see [`Noise`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Draws {
    /// Generator name.
    pub rng: &'static str,
    /// Master seed.
    pub seed: u64,
    /// Mainline phase `phi` in `[0, 2 pi)`; `None` when the source is off.
    pub mainline_phase: Option<f64>,
    /// `v_f` offset per mode (id order) [m/s]; zeros when the source is off.
    pub v_f_offsets: Vec<f64>,
    /// Forcing phase `phi_eta` in `[0, 2 pi)`; `None` when the source is off.
    pub forcing_phase: Option<f64>,
}

impl Draws {
    /// Draws every per-run quantity of `scenario`.
    pub fn draw(scenario: &Scenario) -> Self {
        let u = &scenario.uncertainty;
        let seed = scenario.seed;
        let phase = |stream: u64, on: bool| {
            let x: f64 = source_rng(seed, stream).random_range(0.0..TAU);
            (u.enabled && on).then_some(x)
        };
        let mut vf_rng = source_rng(seed, stream::V_F);
        let hw = u.v_f.half_width;
        let v_f_offsets = scenario
            .modes
            .iter()
            .map(|_| {
                let x = if hw > 0.0 {
                    vf_rng.random_range(-hw..=hw)
                } else {
                    0.0
                };
                if u.enabled && u.v_f.enabled { x } else { 0.0 }
            })
            .collect();
        Self {
            rng: RNG_NAME,
            seed,
            mainline_phase: phase(stream::MAINLINE, u.mainline.enabled),
            v_f_offsets,
            forcing_phase: phase(stream::FORCING, u.forcing.enabled),
        }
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
    /// The noise of `scenario` (off when `uncertainty.enabled` or `noise.enabled` is false).
    pub fn new(scenario: &Scenario) -> Self {
        let u = &scenario.uncertainty;
        Self {
            rng: source_rng(scenario.seed, stream::NOISE),
            kind: u.noise.kind,
            level: u.noise.level,
            on: u.enabled && u.noise.enabled && u.noise.level > 0.0,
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

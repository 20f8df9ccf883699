//! The canonical problem of the nonlinear bank's tests: the paper's 1 km segment with its three
//! modes and their proportional laws, flow loops, and a bank told each reading's noise.
#![allow(dead_code)] // each test binary uses its part

use rampguard_detect::NonlinearBank;
use rampguard_detect::nonlinear::{ChannelNoise, ModeModel, NonlinearSettings, RampLaw};
use rampguard_model::{Grid, Quantity, Segment, SensorLayout, SensorSettings};

pub const L: f64 = 1000.0;
pub const RHO_M: f64 = 0.16;
pub const RHO_STAR: f64 = 0.12;
pub const V_F: [f64; 3] = [24.0, 28.0, 32.0];
pub const GAINS: [f64; 3] = [1.8, 1.64, 1.24];
pub const DELAY: f64 = 40.0;

pub fn segment() -> Segment {
    Segment {
        length: L,
        rho_max: RHO_M,
        gamma: 1.0,
        tau: 60.0,
    }
}
pub fn q_star(m: usize) -> f64 {
    RHO_STAR * V_F[m] * (1.0 - RHO_STAR / RHO_M)
}
pub fn law(m: usize, y: f64) -> f64 {
    -GAINS[m] * (y - q_star(m))
}
pub fn modes() -> Vec<ModeModel> {
    (0..3)
        .map(|m| ModeModel {
            id: m as u32 + 1,
            v_f: V_F[m],
            rho_star: RHO_STAR,
            law: RampLaw::negative(GAINS[m], q_star(m)),
            release: None,
        })
        .collect()
}
pub fn flow(x: f64) -> SensorSettings {
    SensorSettings {
        position_m: x,
        measures: vec![Quantity::Flow],
        noise_level: None,
        fault: None,
    }
}
pub fn plant_grid() -> Grid {
    Grid::with_dx(L, 5.0)
}
pub fn layout(sensors: &[SensorSettings]) -> SensorLayout {
    SensorLayout::new(sensors, plant_grid())
}
/// A bank told the readings' noise is `level` (0 for the noise-free runs: a noise-free reading
/// that a bank was told is noisy repeats exactly, which its health tests call stuck).
pub fn bank_stating(lay: &SensorLayout, dt: f64, level: f64) -> NonlinearBank {
    let noise = vec![ChannelNoise::uniform(level); lay.len()];
    NonlinearBank::new(
        segment(),
        &modes(),
        lay,
        &noise,
        DELAY,
        dt,
        NonlinearSettings::default(),
    )
    .expect("bank")
}

//! The measured causal bound of an attacked run: the first loop step at which any sensor's
//! noise-free reading departs from its nominal twin's (same scenario and seed, attack off) by
//! more than [`DEPARTURE`] of the twin's reading,
//! ```text
//!   t_bound = min { t_k : exists c, |x_c(t_k) - x^twin_c(t_k)| > 0.001 |x^twin_c(t_k)| }.
//! ```
//! Before `t_bound` no causal detector can tell the runs apart from what the sensors saw (up to
//! 0.1 %): an alarm before it is a false alarm, whatever the rule says. `x_s / v*` is only a
//! reference (near the ramp, where the inlet is in free flow, a change reaches a sensor at 75 m
//! within seconds).
//!
//! [`CleanRecorder`] keeps every loop step's noise-free readings (channels x steps); the bound is
//! [`first_departure`] of the attacked run's record against the twin's. In bounded memory,
//! [`TwinFollower`] steps the twin in lockstep with the attacked run and compares the last step's
//! readings ([`LastClean`]): the same bound, and the twin stops once it is found.

use crate::Scenario;
use crate::simulation::{Prepared, Recorder, SimError, Simulation, StepView};
use rampguard_attack::AttackSettings;

/// The noise-free readings of `scenario`'s nominal twin (attack off, no detection) and the
/// loop's dt, to measure an attacked run's bound against with [`first_departure`].
pub fn twin_readings(
    scenario: &Scenario,
    prepared: &Prepared,
) -> Result<(CleanRecorder, f64), SimError> {
    let mut twin_sc = scenario.clone();
    twin_sc.attack = AttackSettings::default();
    let mut twin = Simulation::new(&twin_sc, prepared, false, CleanRecorder::default())?;
    twin.run_to_end(None)?;
    let dt = twin.dt();
    let (_, clean, _) = twin.finish();
    Ok((clean, dt))
}

/// The relative departure that counts as "differs" (0.1 %).
pub const DEPARTURE: f64 = 1e-3;

/// The noise-free sensor readings of every loop step, flattened `[k * channels + c]`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CleanRecorder {
    /// Channels per step.
    pub channels: usize,
    /// The readings.
    pub clean: Vec<f64>,
}

impl Recorder for CleanRecorder {
    #[inline]
    fn record(&mut self, s: &StepView<'_>) {
        self.channels = s.clean.len();
        self.clean.extend_from_slice(s.clean);
    }
}

/// Whether the readings `a` of a step depart from the twin's `b` (a NaN on one side only counts).
#[inline]
fn departs(b: &[f64], a: &[f64]) -> bool {
    b.iter()
        .zip(a)
        .any(|(&b, &a)| (a - b).abs() > DEPARTURE * b.abs() || a.is_nan() != b.is_nan())
}

/// The noise-free sensor readings of the last loop step only.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LastClean {
    /// The step they were read at (`None` before the first).
    pub k: Option<usize>,
    /// The readings.
    pub clean: Vec<f64>,
}

impl Recorder for LastClean {
    #[inline]
    fn record(&mut self, s: &StepView<'_>) {
        self.k = Some(s.k);
        self.clean.clear();
        self.clean.extend_from_slice(s.clean);
    }
}

/// The nominal twin of an attacked run, stepped along with it: after each step of the run,
/// [`TwinFollower::follow`] steps the twin and compares their readings. The bound it finds is
/// [`first_departure`]'s of the two full records (same steps, same test), in the memory of one
/// step; once found, the twin is not stepped any further.
#[derive(Debug, Clone)]
pub struct TwinFollower {
    twin: Simulation<LastClean>,
    dt: f64,
    bound: Option<f64>,
}

impl TwinFollower {
    /// The twin of `scenario` (attack off, no detection), before its first step.
    pub fn new(scenario: &Scenario, prepared: &Prepared) -> Result<Self, SimError> {
        let mut twin_sc = scenario.clone();
        twin_sc.attack = AttackSettings::default();
        let twin = Simulation::new(&twin_sc, prepared, false, LastClean::default())?;
        let dt = twin.dt();
        Ok(TwinFollower {
            twin,
            dt,
            bound: None,
        })
    }

    /// Steps the twin to the attacked run's last recorded step (`attacked`) and compares.
    pub fn follow(&mut self, attacked: &LastClean) -> Result<(), SimError> {
        let Some(k) = attacked.k else {
            return Ok(());
        };
        while self.bound.is_none()
            && !self.twin.done()
            && self.twin.recorder().k.is_none_or(|t| t < k)
        {
            self.twin.step()?;
            let twin = self.twin.recorder();
            if twin.k == Some(k)
                && twin.clean.len() == attacked.clean.len()
                && departs(&twin.clean, &attacked.clean)
            {
                self.bound = Some(k as f64 * self.dt);
            }
        }
        Ok(())
    }

    /// The bound found so far (`None`: the sensors never departed from the twin's).
    pub fn bound(&self) -> Option<f64> {
        self.bound
    }
}

/// The first step `k` at which `attacked` departs from `twin` (both recorded on the same clock),
/// as the time `k dt`; `None` if it never does.
pub fn first_departure(twin: &CleanRecorder, attacked: &CleanRecorder, dt: f64) -> Option<f64> {
    let c = twin.channels.max(1);
    if twin.channels != attacked.channels {
        return None;
    }
    twin.clean
        .chunks(c)
        .zip(attacked.clean.chunks(c))
        .position(|(b, a)| departs(b, a))
        .map(|k| k as f64 * dt)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(rows: &[[f64; 2]]) -> CleanRecorder {
        CleanRecorder {
            channels: 2,
            clean: rows.iter().flatten().copied().collect(),
        }
    }

    #[test]
    fn the_bound_is_the_first_step_past_a_tenth_of_a_percent() {
        let twin = rec(&[[1.0, 2.0], [1.0, 2.0], [1.0, 2.0], [1.0, 2.0]]);
        // step 1: 0.05 % off (not a departure); step 2: 0.2 % off on channel 1
        let attacked = rec(&[[1.0, 2.0], [1.0005, 2.0], [1.0, 2.004], [1.1, 2.0]]);
        assert_eq!(first_departure(&twin, &attacked, 0.5), Some(1.0));
        assert_eq!(first_departure(&twin, &twin, 0.5), None);
        // from zero (an empty road) any change departs
        let zero = rec(&[[0.0, 2.0]]);
        let some = rec(&[[1e-9, 2.0]]);
        assert_eq!(first_departure(&zero, &some, 1.0), Some(0.0));
    }
}

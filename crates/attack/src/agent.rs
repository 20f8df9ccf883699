//! The channel between an external controller (an agent: a reinforcement-learning policy, a
//! Python controller) and the ramp meter. The agent sends a continuous ramp command `U` [veh/s]
//! (`q_in = q_s + U`, clipped at 0 by the plant) instead of a mode; the scenario's attack acts on
//! this channel with the semantics of [`crate::channel`], carried over to a continuous command:
//!
//! - **DoS**: from `t_a` the meter keeps the last command it received before `t_a` (the agent's
//!   first command when the attack starts at the first step);
//! - **FDI**: the meter applies the proportional law of `target_mode` to its measurement,
//!   `U = law[target](y_meas)`, whatever the agent sends;
//! - **Replay**: the commands issued in `[record_start, record_end)` are recorded (the first one
//!   and every change) and played back from `t_a`, time-shifted and looped, held between
//!   recorded steps ([`AttackSettings::playback_time`]); with nothing recorded, the last command
//!   received is held, like a DoS.
//!
//! Outside `[t_a, t_b)` the meter applies the agent's command. The meter's bounds `u_min`,
//! `u_max` clamp every command it applies. The channel records its effective time: the first
//! `t` at which the applied command differs (bitwise) from the agent's.

use crate::channel::playback;
use rampguard_control::{MeterOutput, RampMeter};

use crate::{AttackError, AttackKind, AttackSettings};

/// The agent-to-meter channel with its (optional) attack.
#[derive(Debug, Clone)]
pub struct AgentChannel {
    settings: AttackSettings,
    /// The agent's current command `U` [veh/s] (held until the agent sends another).
    command: f64,
    /// The meter's bounds on `U`.
    bounds: (Option<f64>, Option<f64>),
    /// The last command the meter received, `None` before the first step.
    last_delivered: Option<f64>,
    /// Replay recording: `(t, U)` at the first recorded step and wherever `U` changed.
    recording: Vec<(f64, f64)>,
    effective: Option<f64>,
}

impl AgentChannel {
    /// A channel carrying `attack` (validated against the meter's modes) to `meter`, whose
    /// bounds clamp every command; the agent's command starts at `initial` [veh/s].
    pub fn new(
        attack: AttackSettings,
        meter: &RampMeter,
        initial: f64,
    ) -> Result<Self, AttackError> {
        AttackError::check(attack.validate("attack", meter.n_modes()))?;
        let law = meter.laws().first();
        let mut ch = Self {
            settings: attack,
            command: 0.0,
            bounds: (law.and_then(|l| l.u_min), law.and_then(|l| l.u_max)),
            last_delivered: None,
            recording: Vec::new(),
            effective: None,
        };
        ch.set_command(initial)?;
        Ok(ch)
    }

    /// Sets the agent's command `u` [veh/s], clamped to the meter's bounds; it holds until the
    /// next call. A non-finite `u` is refused (error naming `u`).
    pub fn set_command(&mut self, u: f64) -> Result<(), AttackError> {
        if !u.is_finite() {
            return Err(AttackError::field(
                "u",
                u,
                "must be a finite ramp command [veh/s]",
            ));
        }
        self.command = self.clamp(u);
        Ok(())
    }

    /// The agent's current command [veh/s] (after the meter's clamp).
    pub fn command(&self) -> f64 {
        self.command
    }

    /// The meter's bounds on `U` `(u_min, u_max)` [veh/s].
    pub fn bounds(&self) -> (Option<f64>, Option<f64>) {
        self.bounds
    }

    fn clamp(&self, mut u: f64) -> f64 {
        if let Some(hi) = self.bounds.1 {
            u = u.min(hi);
        }
        if let Some(lo) = self.bounds.0 {
            u = u.max(lo);
        }
        u
    }

    /// Carries the agent's command at time `t` (non-decreasing between calls) to `meter`, which
    /// measures `y_meas` with mainline demand `q_s`. Returns what the meter does:
    /// `u_nominal` = the agent's command (what the controller intends, and what the detectors
    /// are told), `u_applied` = the command after the attack, `q_demand = q_s + u_applied`.
    pub fn transmit(&mut self, t: f64, meter: &RampMeter, y_meas: f64, q_s: f64) -> MeterOutput {
        let u = self.command;
        if self.settings.records_at(t)
            && self
                .recording
                .last()
                .is_none_or(|&(_, r)| r.to_bits() != u.to_bits())
        {
            self.recording.push((t, u));
        }
        let applied = if self.settings.active_at(t) {
            match self.settings.kind {
                AttackKind::None => u,
                AttackKind::Dos => self.last_delivered.unwrap_or(u),
                AttackKind::Fdi => self
                    .settings
                    .target_mode
                    .and_then(|m| meter.law(m))
                    .map_or(u, |law| law.u(y_meas)),
                AttackKind::Replay => self
                    .settings
                    .playback_time(t)
                    .and_then(|tr| playback(&self.recording, tr))
                    .or(self.last_delivered)
                    .unwrap_or(u),
            }
        } else {
            u
        };
        let applied = self.clamp(applied);
        self.last_delivered = Some(applied);
        if applied.to_bits() != u.to_bits() && self.effective.is_none() {
            self.effective = Some(t);
        }
        MeterOutput {
            u_nominal: u,
            u_applied: applied,
            q_demand: q_s + applied,
        }
    }

    /// The first time at which the applied command differed from the agent's; `None` while that
    /// has not happened.
    pub fn effective_time(&self) -> Option<f64> {
        self.effective
    }

    /// The attack settings.
    pub fn settings(&self) -> &AttackSettings {
        &self.settings
    }

    /// The replay recording so far (empty unless the attack is a replay).
    pub fn recording(&self) -> &[(f64, f64)] {
        &self.recording
    }
}

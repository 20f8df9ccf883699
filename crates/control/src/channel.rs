//! The network link from the supervisor to the ramp meter, where the adversary acts:
//! `sigma -> sigma~` (paper, Sec. II.B: `sigma~ = sigma + Delta_sigma`).
//!
//! An attack is active on `t_a <= t < t_b` (`t_b = end_s`, `None` = forever). It intercepts
//! every command issued at `t >= t_a`, including the one issued in that very step; from `t_b`
//! on the channel passes `sigma` again. Times are compared up to [`crate::time_eps`].
//!
//! - **DoS** (denial of switching): the meter stops receiving commands and keeps the last command
//!   it received before `t_a`. If no command was transmitted before `t_a` (onset at the first
//!   step), the meter keeps its boot configuration, taken to be the first command issued (the
//!   supervisor's initial mode).
//! - **FDI** (false mode injection): the meter receives `target_mode`.
//! - **Replay**: the adversary records the commands issued in `[record_start, record_end)` and,
//!   while active, plays them back time-shifted and looped:
//!   `sigma~(t) = sigma_rec(record_start + ((t - t_a) mod (record_end - record_start)))`, where
//!   `sigma_rec` is the recorded command held constant between recorded steps (zero-order hold;
//!   before the first recorded step, the first recorded command). So the recording starts
//!   playing at `t_a`, from its beginning, and restarts every `record_end - record_start`
//!   seconds. If nothing was recorded (the channel was first used after `record_end`), the
//!   replay degenerates to holding the last command received, like a DoS.
//!
//! The channel records its **effective time**: the first `t` at which `sigma~ != sigma`.

use serde::{Deserialize, Serialize};

use crate::{ControlError, ModeId, time_eps, time_reached};

/// Which attack acts on the channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AttackKind {
    /// No attack: `sigma~ = sigma`.
    #[default]
    None,
    /// Denial of switching: hold the last command received before the onset.
    Dos,
    /// False mode injection: deliver `target_mode`.
    Fdi,
    /// Replay of the commands recorded in `[record_start_s, record_end_s)`, looped.
    Replay,
}

/// Settings of the attack on the command channel.
///
/// Only the keys the chosen `kind` uses are checked; with `kind = "none"` all others are
/// ignored, and `target_mode` / `record_*` are ignored by the kinds that do not use them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AttackSettings {
    /// Attack kind; default `none`.
    pub kind: AttackKind,
    /// Onset `t_a` \[s\]; default 0. Finite, >= 0.
    pub onset_s: f64,
    /// End `t_b` \[s\] (the channel passes `sigma` from `t_b` on); default `None` (never ends).
    /// Finite and > `onset_s`.
    pub end_s: Option<f64>,
    /// Injected mode (FDI only, required there): an admissible id in `1..=m`. Default `None`.
    pub target_mode: Option<ModeId>,
    /// Start of the recorded window \[s\] (replay only, required there). Default `None`.
    pub record_start_s: Option<f64>,
    /// End of the recorded window \[s\] (replay only, required there): `record_start_s <
    /// record_end_s <= onset_s`. Default `None`.
    pub record_end_s: Option<f64>,
}

impl Default for AttackSettings {
    fn default() -> Self {
        Self {
            kind: AttackKind::None,
            onset_s: 0.0,
            end_s: None,
            target_mode: None,
            record_start_s: None,
            record_end_s: None,
        }
    }
}

impl AttackSettings {
    /// No attack.
    pub fn none() -> Self {
        Self::default()
    }

    /// Denial of switching from `onset_s` (until `end_s`).
    pub fn dos(onset_s: f64, end_s: Option<f64>) -> Self {
        Self {
            kind: AttackKind::Dos,
            onset_s,
            end_s,
            ..Self::default()
        }
    }

    /// False mode injection of `target_mode` from `onset_s` (until `end_s`).
    pub fn fdi(onset_s: f64, end_s: Option<f64>, target_mode: ModeId) -> Self {
        Self {
            kind: AttackKind::Fdi,
            onset_s,
            end_s,
            target_mode: Some(target_mode),
            ..Self::default()
        }
    }

    /// Replay of `[record_start_s, record_end_s)` from `onset_s` (until `end_s`).
    pub fn replay(
        record_start_s: f64,
        record_end_s: f64,
        onset_s: f64,
        end_s: Option<f64>,
    ) -> Self {
        Self {
            kind: AttackKind::Replay,
            onset_s,
            end_s,
            record_start_s: Some(record_start_s),
            record_end_s: Some(record_end_s),
            ..Self::default()
        }
    }

    /// Checks the keys `kind` uses, naming them `attack.onset_s`, `attack.target_mode`, ...
    ///
    /// Rules: `n_modes >= 1`; times finite and >= 0; `end_s > onset_s`; FDI needs
    /// `target_mode` in `1..=n_modes`; replay needs `record_start_s < record_end_s <= onset_s`.
    pub fn validate(&self, n_modes: u32) -> Result<(), ControlError> {
        if self.kind == AttackKind::None {
            return Ok(());
        }
        if n_modes < 1 {
            return Err(ControlError::field(
                "attack.n_modes",
                f64::from(n_modes),
                "must be >= 1",
            ));
        }
        time("attack.onset_s", self.onset_s)?;
        if let Some(end) = self.end_s {
            time("attack.end_s", end)?;
            if end <= self.onset_s {
                return Err(ControlError::field(
                    "attack.end_s",
                    end,
                    format!("must be > attack.onset_s = {}", self.onset_s),
                ));
            }
        }
        match self.kind {
            AttackKind::None | AttackKind::Dos => {}
            AttackKind::Fdi => {
                let target = self.target_mode.ok_or_else(|| {
                    ControlError::missing(
                        "attack.target_mode",
                        "required when attack.kind = \"fdi\"",
                    )
                })?;
                if target < 1 || target > n_modes {
                    return Err(ControlError::field(
                        "attack.target_mode",
                        f64::from(target),
                        format!("must be an admissible mode id in 1..={n_modes}"),
                    ));
                }
            }
            AttackKind::Replay => {
                let rule = "required when attack.kind = \"replay\"";
                let start = self
                    .record_start_s
                    .ok_or_else(|| ControlError::missing("attack.record_start_s", rule))?;
                let end = self
                    .record_end_s
                    .ok_or_else(|| ControlError::missing("attack.record_end_s", rule))?;
                time("attack.record_start_s", start)?;
                time("attack.record_end_s", end)?;
                if end <= start {
                    return Err(ControlError::field(
                        "attack.record_end_s",
                        end,
                        format!("must be > attack.record_start_s = {start}"),
                    ));
                }
                if end > self.onset_s {
                    return Err(ControlError::field(
                        "attack.record_end_s",
                        end,
                        format!("must be <= attack.onset_s = {}", self.onset_s),
                    ));
                }
            }
        }
        Ok(())
    }
}

fn time(field: &str, value: f64) -> Result<(), ControlError> {
    crate::finite_nonneg(field, value)
}

/// The command channel from the supervisor to the meter, with its (optional) attack.
#[derive(Debug, Clone)]
pub struct Channel {
    settings: AttackSettings,
    /// The last command the meter received (its output `sigma~`), or `None` before any step.
    last_delivered: Option<ModeId>,
    /// Replay recording: the recorded steps where the command changed (and the first one).
    recording: Vec<(f64, ModeId)>,
    effective: Option<f64>,
}

impl Channel {
    /// A channel with the given attack, validated against `n_modes` admissible modes.
    pub fn new(settings: AttackSettings, n_modes: u32) -> Result<Self, ControlError> {
        settings.validate(n_modes)?;
        Ok(Self {
            settings,
            last_delivered: None,
            recording: Vec::new(),
            effective: None,
        })
    }

    /// A channel without attack.
    pub fn passthrough() -> Self {
        Self {
            settings: AttackSettings::none(),
            last_delivered: None,
            recording: Vec::new(),
            effective: None,
        }
    }

    /// Whether the attack intercepts a command issued at `t`: `kind != none` and
    /// `t_a <= t < t_b` (up to round-off).
    pub fn is_active(&self, t: f64) -> bool {
        let s = &self.settings;
        s.kind != AttackKind::None
            && time_reached(t, s.onset_s)
            && s.end_s.is_none_or(|end| !time_reached(t, end))
    }

    /// Carries the command `sigma` issued at `t` (non-decreasing between calls); returns the
    /// command `sigma~` the meter applies.
    pub fn transmit(&mut self, t: f64, sigma: ModeId) -> ModeId {
        self.record(t, sigma);
        let out = if self.is_active(t) {
            match self.settings.kind {
                AttackKind::None => sigma,
                AttackKind::Dos => self.last_delivered.unwrap_or(sigma),
                AttackKind::Fdi => self.settings.target_mode.unwrap_or(sigma),
                AttackKind::Replay => self.replayed(t).or(self.last_delivered).unwrap_or(sigma),
            }
        } else {
            sigma
        };
        self.last_delivered = Some(out);
        if out != sigma && self.effective.is_none() {
            self.effective = Some(t);
        }
        out
    }

    /// The first time at which `sigma~ != sigma`; `None` while that has not happened.
    pub fn effective_time(&self) -> Option<f64> {
        self.effective
    }

    /// The attack settings.
    pub fn settings(&self) -> &AttackSettings {
        &self.settings
    }

    /// The replay recording so far: `(time, command)` at the first recorded step and wherever
    /// the command changed (empty unless the attack is a replay).
    pub fn recording(&self) -> &[(f64, ModeId)] {
        &self.recording
    }

    fn record(&mut self, t: f64, sigma: ModeId) {
        let s = &self.settings;
        let (AttackKind::Replay, Some(start), Some(end)) =
            (s.kind, s.record_start_s, s.record_end_s)
        else {
            return;
        };
        if time_reached(t, start) && !time_reached(t, end) {
            let changed = self.recording.last().is_none_or(|&(_, m)| m != sigma);
            if changed {
                self.recording.push((t, sigma));
            }
        }
    }

    /// The recorded command at playback time `record_start + ((t - t_a) mod P)`.
    fn replayed(&self, t: f64) -> Option<ModeId> {
        let s = &self.settings;
        let (start, end) = (s.record_start_s?, s.record_end_s?);
        let first = self.recording.first()?;
        let period = end - start;
        let mut phase = (t - s.onset_s).max(0.0).rem_euclid(period);
        if period - phase <= time_eps(t) {
            phase = 0.0;
        }
        let tr = start + phase;
        // Last recorded change at or before tr (zero-order hold).
        let n = self
            .recording
            .partition_point(|&(tc, _)| time_reached(tr, tc));
        Some(if n == 0 {
            first.1
        } else {
            self.recording[n - 1].1
        })
    }
}

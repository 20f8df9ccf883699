//! The network link from the supervisor to the ramp meter, where the adversary acts:
//! `sigma -> sigma~` (paper, Sec. II.B: `sigma~ = sigma + Delta_sigma`).
//!
//! An attack is active on `t_a <= t < t_b` (`t_b = end_s`, `None` = forever). It intercepts
//! every command issued at `t >= t_a`, including the one issued in that very step; from `t_b`
//! on the channel passes `sigma` again. Times are compared up to [`rampguard_model::time_eps`].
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

use rampguard_model::field::{Checks, FieldError};

use rampguard_control::ModeId;
use rampguard_model::{time_eps, time_reached};

use crate::AttackError;

/// Which attack acts on the channel (`"none"`, `"dos"`, `"fdi"`, `"replay"` in files).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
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

impl AttackKind {
    /// The name used in files.
    pub fn name(self) -> &'static str {
        match self {
            AttackKind::None => "none",
            AttackKind::Dos => "dos",
            AttackKind::Fdi => "fdi",
            AttackKind::Replay => "replay",
        }
    }
}

impl std::fmt::Display for AttackKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// `[attack]`: the attack on the command channel. All keys but `kind` are optional; which are
/// required depends on `kind`. Every key given is checked, used by `kind` or not.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AttackSettings {
    /// Attack kind; default `none`.
    pub kind: AttackKind,
    /// Onset `t_a` \[s\]; required unless `kind = none`. Finite, >= 0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub onset_s: Option<f64>,
    /// End `t_b` \[s\] (the channel passes `sigma` from `t_b` on); default `None` (never ends).
    /// Finite and > `onset_s`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub end_s: Option<f64>,
    /// Injected mode (FDI only, required there): an admissible id in `1..=m`. Default `None`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target_mode: Option<ModeId>,
    /// Start of the recorded window \[s\] (replay only, required there). Default `None`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub record_start_s: Option<f64>,
    /// End of the recorded window \[s\] (replay only, required there): `record_start_s <
    /// record_end_s <= onset_s`. Default `None`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub record_end_s: Option<f64>,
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
            onset_s: Some(onset_s),
            end_s,
            ..Self::default()
        }
    }

    /// False mode injection of `target_mode` from `onset_s` (until `end_s`).
    pub fn fdi(onset_s: f64, end_s: Option<f64>, target_mode: ModeId) -> Self {
        Self {
            kind: AttackKind::Fdi,
            onset_s: Some(onset_s),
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
            onset_s: Some(onset_s),
            end_s,
            record_start_s: Some(record_start_s),
            record_end_s: Some(record_end_s),
            ..Self::default()
        }
    }

    /// The onset `t_a` \[s\] (0 when absent, which validation refuses unless `kind = none`).
    pub fn onset(&self) -> f64 {
        self.onset_s.unwrap_or(0.0)
    }

    /// Whether the attack intercepts a command issued at `t`: `kind != none` and
    /// `t_a <= t < t_b` (up to round-off).
    pub fn active_at(&self, t: f64) -> bool {
        self.kind != AttackKind::None
            && time_reached(t, self.onset())
            && self.end_s.is_none_or(|end| !time_reached(t, end))
    }

    /// Whether a replay records the command issued at `t`: `record_start <= t < record_end` (up
    /// to round-off); false for every other kind.
    pub fn records_at(&self, t: f64) -> bool {
        match (self.kind, self.record_start_s, self.record_end_s) {
            (AttackKind::Replay, Some(start), Some(end)) => {
                time_reached(t, start) && !time_reached(t, end)
            }
            _ => false,
        }
    }

    /// The time of the recording a replay plays back at `t`:
    /// `record_start + ((t - t_a) mod (record_end - record_start))`, a phase within round-off of
    /// the period counting as 0; `None` without a recording window.
    pub fn playback_time(&self, t: f64) -> Option<f64> {
        let (start, end) = (self.record_start_s?, self.record_end_s?);
        let period = end - start;
        let mut phase = (t - self.onset()).max(0.0).rem_euclid(period);
        if period - phase <= time_eps(t) {
            phase = 0.0;
        }
        Some(start + phase)
    }

    /// Checks every key given, whether `kind` uses it or not (an inactive key is still part of
    /// the scenario: a campaign axis or a later `--set attack.kind` makes it active), naming
    /// them `{prefix}.onset_s`, `{prefix}.target_mode`, ...
    ///
    /// Rules of a key given: every time finite and >= 0; `end_s > onset_s` and
    /// `record_end_s > record_start_s` when both are given; `target_mode` in `1..=n_modes`.
    /// Rules of the `kind`: it needs `onset_s`
    /// (unless `none`); FDI needs `target_mode`; replay needs `record_start_s` and
    /// `record_end_s <= onset_s`. Every problem is reported; a key that fails is not used in the
    /// rules that depend on it.
    pub fn validate(&self, prefix: &str, n_modes: u32) -> Vec<FieldError> {
        use rampguard_model::field::num;
        let mut c = Checks::new(prefix);
        let kind = self.kind;
        let required = |c: &mut Checks<'_>, key: &str| {
            c.err(
                key,
                "(missing)",
                format!("is required when {} = {kind}", c.path("kind")),
            );
        };
        let onset = match self.onset_s {
            None if kind != AttackKind::None => {
                required(&mut c, "onset_s");
                None
            }
            None => None,
            Some(t) => c.non_negative("onset_s", t).then_some(t),
        };
        if let Some(end) = self.end_s
            && c.non_negative("end_s", end)
            && let Some(on) = onset
            && end <= on
        {
            c.err(
                "end_s",
                num(end),
                format!("must be > {} = {}", c.path("onset_s"), num(on)),
            );
        }
        match self.target_mode {
            None if kind == AttackKind::Fdi => required(&mut c, "target_mode"),
            Some(j) if !(1..=n_modes).contains(&j) => c.err(
                "target_mode",
                j.to_string(),
                format!("must be a mode id (1..={n_modes})"),
            ),
            _ => {}
        }
        let replay = kind == AttackKind::Replay;
        let start = match self.record_start_s {
            None if replay => {
                required(&mut c, "record_start_s");
                None
            }
            None => None,
            Some(t) => c.non_negative("record_start_s", t).then_some(t),
        };
        match self.record_end_s {
            None if replay => required(&mut c, "record_end_s"),
            None => {}
            Some(t) if c.non_negative("record_end_s", t) => {
                if let Some(s0) = start
                    && t <= s0
                {
                    c.err(
                        "record_end_s",
                        num(t),
                        format!("must be > {} = {}", c.path("record_start_s"), num(s0)),
                    );
                } else if replay
                    && let Some(on) = onset
                    && t > on
                {
                    c.err(
                        "record_end_s",
                        num(t),
                        format!("must be <= {} = {}", c.path("onset_s"), num(on)),
                    );
                }
            }
            Some(_) => {}
        }
        c.into_errors()
    }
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
    pub fn new(settings: AttackSettings, n_modes: u32) -> Result<Self, AttackError> {
        AttackError::check(settings.validate("attack", n_modes))?;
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

    /// Whether the attack intercepts a command issued at `t` ([`AttackSettings::active_at`]).
    pub fn is_active(&self, t: f64) -> bool {
        self.settings.active_at(t)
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
        if self.settings.records_at(t) {
            let changed = self.recording.last().is_none_or(|&(_, m)| m != sigma);
            if changed {
                self.recording.push((t, sigma));
            }
        }
    }

    /// The recorded command at playback time [`AttackSettings::playback_time`].
    fn replayed(&self, t: f64) -> Option<ModeId> {
        playback(&self.recording, self.settings.playback_time(t)?)
    }
}

/// The command of a `recording` (the first step and every change, in time order) held at time
/// `tr` (zero-order hold; before the first recorded step, the first command); `None` when
/// nothing was recorded.
pub(crate) fn playback<C: Copy>(recording: &[(f64, C)], tr: f64) -> Option<C> {
    let first = recording.first()?;
    // Last recorded change at or before tr.
    let n = recording.partition_point(|&(tc, _)| time_reached(tr, tc));
    Some(if n == 0 { first.1 } else { recording[n - 1].1 })
}

//! The supervisory controller: identifies the traffic mode late and issues the switching
//! command `sigma` under an average dwell-time rule.
//!
//! **Identification.** The supervisor is told the true mode `alpha(t)` at each step and
//! identifies it after a fixed delay `D` (paper, Sec. II.B: "within 40 s"): the identified mode
//! at time `t` is `alpha(t - D)`; before `t = D` (more precisely, until the first change of
//! `alpha` is `D` old) it is the initial mode.
//!
//! **Average dwell time** (Hespanha, Liberzon & Morse 2003). The number of switches
//! `N(t1, t2)` of `sigma` in any interval `[t1, t2]` satisfies `N <= N0 + (t2 - t1)/tau_a`.
//! It is enforced by a token bucket: capacity `N0`, full at the start, refilled at rate
//! `1/tau_a` (never above `N0`); a switch needs a whole token and consumes it. Whenever
//! `sigma` differs from the identified mode and a token is available, `sigma` jumps straight to
//! the currently identified mode; a switch that is not allowed waits, and if the identified mode
//! returns to `sigma` meanwhile there is no switch at all. Since tokens never go negative, the
//! switches in `[t1, t2]` are at most the tokens held just before `t1` (`<= N0`) plus the refill
//! `(t2 - t1)/tau_a`: the bound holds for every interval.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use rampguard_model::field::{Checks, FieldError};

use crate::{ControlError, ModeId, time_reached};

/// Tokens are compared with this tolerance (round-off of the accumulated refill).
const TOKEN_EPS: f64 = 1e-9;

/// Settings of the [`Supervisor`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SupervisorSettings {
    /// Identification delay `D` \[s\]; default 40 s (paper, Sec. II.B). Finite, >= 0.
    pub identification_delay_s: f64,
    /// Chatter bound `N0` of the average dwell-time rule (bucket capacity); default 1. >= 1.
    pub dwell_n0: u32,
    /// Average dwell time `tau_a` \[s\] (one token per `tau_a`); default 60 s. Finite, > 0.
    pub dwell_tau_a_s: f64,
}

impl Default for SupervisorSettings {
    fn default() -> Self {
        Self {
            identification_delay_s: 40.0,
            dwell_n0: 1,
            dwell_tau_a_s: 60.0,
        }
    }
}

impl SupervisorSettings {
    /// Checks every field, naming them `{prefix}.identification_delay_s`, ...: the delay in
    /// `[0, 3600] s`, `N0 >= 1`, `tau_a` in `(0, 86400] s`.
    pub fn validate(&self, prefix: &str) -> Vec<FieldError> {
        let mut c = Checks::new(prefix);
        c.within(
            "identification_delay_s",
            self.identification_delay_s,
            0.0,
            3600.0,
        );
        if self.dwell_n0 < 1 {
            c.err("dwell_n0", self.dwell_n0.to_string(), "must be >= 1");
        }
        c.above_within("dwell_tau_a_s", self.dwell_tau_a_s, 0.0, 86400.0);
        c.into_errors()
    }
}

/// One switch of the command `sigma`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SwitchEvent {
    /// Time of the switch \[s\] (the step at which the new command is first issued).
    pub t: f64,
    /// Command before the switch.
    pub from: ModeId,
    /// Command from `t` on.
    pub to: ModeId,
}

/// Supervisory controller: delayed mode identification plus an average dwell-time token bucket.
#[derive(Debug, Clone)]
pub struct Supervisor {
    settings: SupervisorSettings,
    /// The mode identified so far, `alpha(t - D)`.
    identified: ModeId,
    /// Changes of `alpha` not yet identified: `(time of the change, new alpha)`, oldest first.
    pending: VecDeque<(f64, ModeId)>,
    /// The last `alpha` seen (the latest pending one, or `identified`).
    last_alpha: ModeId,
    sigma: ModeId,
    tokens: f64,
    t_last: Option<f64>,
    log: Vec<SwitchEvent>,
}

impl Supervisor {
    /// A supervisor that starts with `sigma = alpha = initial_mode` and a full bucket.
    /// Validates `settings` and `initial_mode >= 1`.
    pub fn new(settings: SupervisorSettings, initial_mode: ModeId) -> Result<Self, ControlError> {
        ControlError::check(settings.validate("supervisor"))?;
        if initial_mode < 1 {
            return Err(ControlError::field(
                "supervisor.initial_mode",
                f64::from(initial_mode),
                "must be a 1-based mode id (>= 1)",
            ));
        }
        Ok(Self {
            settings,
            identified: initial_mode,
            pending: VecDeque::new(),
            last_alpha: initial_mode,
            sigma: initial_mode,
            tokens: f64::from(settings.dwell_n0),
            t_last: None,
            log: Vec::new(),
        })
    }

    /// One step at time `t` (non-decreasing between calls) with the true mode `alpha(t)`;
    /// returns the command `sigma(t)`.
    ///
    /// In order: record a change of `alpha`; identify every change at least `D` old
    /// (`t_change <= t - D`, up to round-off); refill the bucket by `(t - t_prev)/tau_a` (capped
    /// at `N0`); if `sigma != identified` and a whole token is available, switch to the
    /// identified mode and consume the token.
    pub fn step(&mut self, t: f64, alpha: ModeId) -> ModeId {
        debug_assert!(t.is_finite(), "Supervisor::step: t = {t}");
        if alpha != self.last_alpha {
            self.pending.push_back((t, alpha));
            self.last_alpha = alpha;
        }
        let delay = self.settings.identification_delay_s;
        while let Some(&(tc, a)) = self.pending.front() {
            if time_reached(t, tc + delay) {
                self.identified = a;
                self.pending.pop_front();
            } else {
                break;
            }
        }
        if let Some(t0) = self.t_last {
            debug_assert!(t >= t0, "Supervisor::step: time went back from {t0} to {t}");
            let elapsed = (t - t0).max(0.0);
            self.tokens = (self.tokens + elapsed / self.settings.dwell_tau_a_s)
                .min(f64::from(self.settings.dwell_n0));
        }
        self.t_last = Some(t);
        if self.identified != self.sigma && self.tokens >= 1.0 - TOKEN_EPS {
            self.tokens = (self.tokens - 1.0).max(0.0);
            self.log.push(SwitchEvent {
                t,
                from: self.sigma,
                to: self.identified,
            });
            self.sigma = self.identified;
        }
        self.sigma
    }

    /// The current command `sigma`.
    pub fn sigma(&self) -> ModeId {
        self.sigma
    }

    /// The currently identified mode `alpha(t - D)`.
    pub fn identified(&self) -> ModeId {
        self.identified
    }

    /// Tokens in the dwell-time bucket (in `[0, N0]`).
    pub fn tokens(&self) -> f64 {
        self.tokens
    }

    /// Every switch so far, in time order.
    pub fn switches(&self) -> &[SwitchEvent] {
        &self.log
    }

    /// The settings in use.
    pub fn settings(&self) -> &SupervisorSettings {
        &self.settings
    }
}

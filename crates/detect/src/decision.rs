//! Decision rules on the residual `r(t)`, updated every plant step. An alarm is a rising edge of
//! the rule's decision after the warm-up.
//!
//! - `threshold` (the paper's): statistic `r`, decide `r > J`.
//! - `moving-average`: statistic `mean of r over the last window_s`, decide `> J`.
//! - `persistence` (k of n): on the output-sample clock, the statistic is how many of the last `n`
//!   samples had `r > J`; decide `>= k`.
//! - `cusum`: `g <- max(0, g + (r - drift) dt)` from the end of the warm-up \[veh\]; decide `g > h`.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use rampguard_model::field::{Checks, FieldError};
use rampguard_model::time_reached;

use crate::DetectError;

/// Longest moving-average window accepted \[s\] (an hour of samples).
pub const MAX_WINDOW_S: f64 = 3600.0;

/// The rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RuleKind {
    /// `r > J`.
    #[default]
    Threshold,
    /// Moving average of `r` over `window_s` above `J`.
    MovingAverage,
    /// At least `k` of the last `n` output samples above `J`.
    Persistence,
    /// CUSUM of `r - drift` above `h`.
    Cusum,
}

impl RuleKind {
    /// The name used in files.
    pub fn name(self) -> &'static str {
        match self {
            RuleKind::Threshold => "threshold",
            RuleKind::MovingAverage => "moving-average",
            RuleKind::Persistence => "persistence",
            RuleKind::Cusum => "cusum",
        }
    }
}

/// `[decision]`: the rule applied to the residual statistic `r(t)` and the parameters of all
/// rules (only those of `rule` are used; all are checked). Defaults: the paper's threshold rule,
/// `J = 0.02`, after a 200 s warm-up.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DecisionSettings {
    /// Rule.
    pub rule: RuleKind,
    /// Threshold `J` on the statistic [veh/s] (threshold, moving-average, persistence).
    pub threshold: f64,
    /// No decision before this time \[s\]. Default 200 s.
    pub warmup_s: f64,
    /// Moving-average window \[s\]. Default 10 s.
    pub window_s: f64,
    /// Persistence: exceedances needed. Default 3.
    pub k: u32,
    /// Persistence: samples considered. Default 5.
    pub n: u32,
    /// CUSUM drift [veh/s]. Default 0.
    pub drift: f64,
    /// CUSUM threshold \[veh\]. Default 0.1.
    pub h: f64,
}

impl Default for DecisionSettings {
    fn default() -> Self {
        Self {
            rule: RuleKind::Threshold,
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

impl DecisionSettings {
    /// The threshold the rule compares its statistic with (`h` for CUSUM, `J` otherwise).
    pub fn active_threshold(&self) -> f64 {
        match self.rule {
            RuleKind::Cusum => self.h,
            _ => self.threshold,
        }
    }
    /// A copy with the active threshold replaced.
    pub fn with_threshold(mut self, value: f64) -> Self {
        match self.rule {
            RuleKind::Cusum => self.h = value,
            _ => self.threshold = value,
        }
        self
    }
    /// Checks every field, naming them `{prefix}.threshold`, ...: `J >= 0` (the rule is
    /// `stat > J`, so `J = 0` alarms on any positive statistic), warm-up `>= 0`, window in
    /// `(0, 3600] s`, `1 <= k <= n <= 10^4`, `drift >= 0`, `h > 0`; all finite.
    pub fn validate(&self, prefix: &str) -> Vec<FieldError> {
        let mut c = Checks::new(prefix);
        c.non_negative("threshold", self.threshold);
        c.non_negative("warmup_s", self.warmup_s);
        c.above_within("window_s", self.window_s, 0.0, MAX_WINDOW_S);
        if !(1..=10_000).contains(&self.n) {
            c.err("n", self.n.to_string(), "must be in 1..=10000");
        }
        if self.k < 1 {
            c.err("k", self.k.to_string(), "must be >= 1");
        } else if self.n >= 1 && self.k > self.n {
            c.err(
                "k",
                self.k.to_string(),
                format!("must be <= {} = {}", c.path("n"), self.n),
            );
        }
        c.non_negative("drift", self.drift);
        c.positive("h", self.h);
        c.into_errors()
    }
}

/// One update of the rule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecisionOutput {
    /// The statistic the rule thresholds.
    pub stat: f64,
    /// The decision now (false during warm-up).
    pub decision: bool,
    /// True on a rising edge of the decision: an alarm.
    pub alarm: bool,
}

/// The running state of one rule.
#[derive(Debug, Clone)]
pub struct Decision {
    s: DecisionSettings,
    dt: f64,
    sample_dt: f64,
    window: VecDeque<f64>,
    window_len: usize,
    window_sum: f64,
    hits: VecDeque<bool>,
    hit_count: u32,
    next_sample: f64,
    g: f64,
    state: bool,
    last_stat: f64,
}

impl Decision {
    /// A rule updated every `dt` seconds, with the persistence samples every `sample_dt`.
    pub fn new(s: DecisionSettings, dt: f64, sample_dt: f64) -> Result<Self, DetectError> {
        let errors = s.validate("decision");
        if !errors.is_empty() {
            return Err(DetectError::Invalid(errors));
        }
        if !(dt > 0.0 && sample_dt > 0.0 && dt.is_finite() && sample_dt.is_finite()) {
            return Err(DetectError::Setting {
                field: "output.dt",
                value: sample_dt,
                rule: "the decision needs dt > 0 and a sample period > 0",
            });
        }
        let window_len = ((s.window_s / dt).round() as usize).max(1);
        Ok(Self {
            s,
            dt,
            sample_dt,
            // grows as samples arrive: the window is bounded by the run, not allocated up front
            window: VecDeque::new(),
            window_len,
            window_sum: 0.0,
            hits: VecDeque::with_capacity(s.n as usize + 1),
            hit_count: 0,
            next_sample: 0.0,
            g: 0.0,
            state: false,
            last_stat: 0.0,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &DecisionSettings {
        &self.s
    }

    /// Feeds `r(t)`.
    pub fn update(&mut self, t: f64, r: f64) -> DecisionOutput {
        let j = self.s.threshold;
        let warm = time_reached(t, self.s.warmup_s);
        let (stat, decide) = match self.s.rule {
            RuleKind::Threshold => (r, r > j),
            RuleKind::MovingAverage => {
                self.window.push_back(r);
                self.window_sum += r;
                if self.window.len() > self.window_len {
                    self.window_sum -= self.window.pop_front().unwrap_or(0.0);
                }
                let m = self.window_sum / self.window.len() as f64;
                (m, m > j)
            }
            RuleKind::Persistence => {
                if time_reached(t, self.next_sample) {
                    self.next_sample += self.sample_dt;
                    let hit = r > j;
                    self.hits.push_back(hit);
                    self.hit_count += hit as u32;
                    if self.hits.len() > self.s.n as usize {
                        let old = self.hits.pop_front().unwrap_or(false);
                        self.hit_count -= old as u32;
                    }
                }
                let c = self.hit_count as f64;
                (c, self.hit_count >= self.s.k)
            }
            RuleKind::Cusum => {
                if warm {
                    self.g = (self.g + (r - self.s.drift) * self.dt).max(0.0);
                }
                (self.g, self.g > self.s.h)
            }
        };
        let decision = warm && decide;
        let alarm = decision && !self.state;
        self.state = decision;
        self.last_stat = stat;
        DecisionOutput {
            stat,
            decision,
            alarm,
        }
    }
}

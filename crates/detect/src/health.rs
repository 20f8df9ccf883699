//! Sensor health: the tests that tell a failed sensor from traffic, and their settings
//! (`[detector.nonlinear.health]`).
//!
//! A sensor is *isolated* (its channels no longer assimilated, scored or fitted) when one of
//! these holds, each from what the operator knows (the model's diagrams and the sensors' stated
//! noise), never from the road's truth:
//! - **implausible**: a reading outside what the model's road can produce: a flow above
//!   `flow_factor` times the largest capacity of the model's modes, a speed above
//!   `speed_factor` times their largest `v_f`, a density above `rho_m`, or any negative value;
//! - **stuck**: `stuck_samples` consecutive delivered readings of a channel, over at least
//!   `stuck_s`, bit-identical and non-zero, where the stated noise is not zero (a reading
//!   `x (1 + e)` with continuous noise `e` repeats with probability zero; the duration keeps
//!   count data, whose small integers repeat, from passing for stuck);
//! - **zero**: the same run of readings exactly 0 while the intended-law
//!   filter predicts more than `zero_fraction` of the mode's equilibrium value there (an empty
//!   road reads 0 too: the prediction tells them apart);
//! - **dropout**: no reading delivered for `max(dropout_s, 3 T)`, `T` the shortest interval
//!   between two delivered readings seen so far (a loop that reports 30 s averages is not
//!   dropped out between its reports; before its second report, `10 dropout_s`);
//! - **fault hypothesis** (bias, drift, raised noise: what the tests above cannot see; off by
//!   default, `fault_hypothesis = true` turns it on, see below): the
//!   CUSUM of the log-likelihood ratio of "sensor `s` reads nothing that the model explains"
//!   against the intended law `H0`,
//!   ```text
//!     F_s(b) = max(0, F_s(b-1) + sum_c rho_k(u_c^0) - sum_{c not in s} rho_k(u_c^{-s})
//!                    - penalty |s|),
//!   ```
//!   `u^0` the intended-law filter's standardized innovations on every active channel, `u^{-s}`
//!   those of a filter that assimilates every active channel but `s`'s, and `penalty` the
//!   negative log-density of a reading the fault hypothesis leaves unexplained (a flat density
//!   per channel and block; `rho_k` averages 1/2 on a healthy channel, so under `H0` the
//!   increment drifts by about `(1/2 - penalty)` per channel and block). The sensor is isolated
//!   when `F_s > fault_threshold` and `F_s` is at least the attack statistic `r` (the fault
//!   explains the data at least as well as every attack law: a failed loop is more likely than
//!   an attacker) at every block over `confirm_s` (an attack's fork needs some blocks to
//!   synchronise, while its signature reaches one sensor first);
//! - **flow balance** (on by default, `balance = true`): between two consecutive flow loops the
//!   vehicles counted in and out must match the change of the vehicles stored between them
//!   (estimated from the `H0` filter's densities), whatever law the meter applies and whatever
//!   the road's diagram; a two-sided CUSUM of the imbalance with an allowance of
//!   `balance_allowance` of the flow breaks a pair above `balance_threshold` vehicles, and the
//!   loop of the pair whose inlet balance against the intended law moved more is isolated
//!   ([`crate::nonlinear`]'s `balance` module). This is what sees a flow bias or drift.
//!
//! The fault hypothesis is off by default because it cannot tell a failed sensor from an
//! attack's or a wrong model's first signature at that sensor, measured: with it on, FDI at
//! 100 m + outlet on the model's own road fell from 97/100 to 76/100 detected (the 100 m loop
//! was isolated before the attack's fork caught up), and a plant whose `gamma` is 20 % below
//! the model's had both sensors isolated within 60 s in every run (docs/VALIDATION.md, "Off the
//! model").
//!
//! Until a test decides, a channel whose last readings are suspect (the same reading three times
//! running, or a 0 where traffic is predicted, under stated noise) is left out of the block it
//! ends: no estimator assimilates or scores it, so a failing sensor cannot raise the attack
//! statistic while its test counts (the channel is then *suspect*).
//!
//! Isolation is for the rest of the run: a sensor that failed once is not trusted again without
//! the operator (documented in docs/USER_GUIDE.md).

use rampguard_model::FieldError;
use rampguard_model::field::Checks;
use serde::{Deserialize, Serialize};

/// Settings of the sensor-health tests (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HealthSettings {
    /// Run the tests. Default true.
    pub enabled: bool,
    /// Also run the fault hypotheses (one leave-one-out filter per sensor). Default false (see
    /// the module documentation).
    pub fault_hypothesis: bool,
    /// A flow is implausible above this multiple of the model's largest capacity. Default 1.5.
    pub flow_factor: f64,
    /// A speed is implausible above this multiple of the model's largest `v_f`. Default 1.5.
    pub speed_factor: f64,
    /// Consecutive identical delivered readings that make a channel stuck (or zero). Default 20.
    pub stuck_samples: u32,
    /// ... over at least this long \[s\]. Default 5 s.
    pub stuck_s: f64,
    /// A zero run counts only where the filter predicts more than this fraction of the mode's
    /// equilibrium value. Default 0.05.
    pub zero_fraction: f64,
    /// A sensor that delivers nothing for this long has dropped out \[s\]. Default 10 s.
    pub dropout_s: f64,
    /// The negative log-density of a reading the fault hypothesis leaves unexplained, per
    /// channel and block \[nats\]. Default 4.
    pub penalty: f64,
    /// The fault CUSUM isolates a sensor above this \[nats\]. Default 100.
    pub fault_threshold: f64,
    /// ... when it has stayed above it and above the attack statistic this long \[s\].
    /// Default 20 s.
    pub confirm_s: f64,
    /// Run the flow-balance test between consecutive flow loops (conservation of vehicles; see
    /// the module documentation). Default true.
    pub balance: bool,
    /// Its allowance, relative to the loops' mean flow: a loop's calibration tolerance.
    /// Default 0.04.
    pub balance_allowance: f64,
    /// A pair is broken when its CUSUM passes this many vehicles. Default 15.
    pub balance_threshold: f64,
    /// The balance counts from this long after the first sample \[s\]: while the filters
    /// converge from their initial state their storage changes without a vehicle counted.
    /// Default 200 s (the decision's default warm-up).
    pub balance_start_s: f64,
}

impl Default for HealthSettings {
    fn default() -> Self {
        Self {
            enabled: true,
            fault_hypothesis: false,
            flow_factor: 1.5,
            speed_factor: 1.5,
            stuck_samples: 20,
            stuck_s: 5.0,
            zero_fraction: 0.05,
            dropout_s: 10.0,
            penalty: 4.0,
            fault_threshold: 100.0,
            confirm_s: 20.0,
            balance: true,
            balance_allowance: 0.04,
            balance_threshold: 15.0,
            balance_start_s: 200.0,
        }
    }
}

impl HealthSettings {
    /// Every violated rule, named `{prefix}.flow_factor`, ...
    pub fn validate(&self, prefix: &str) -> Vec<FieldError> {
        let mut c = Checks::new(prefix);
        let f = self.flow_factor;
        c.require(
            "flow_factor",
            f,
            f.is_finite() && f >= 1.0,
            "must be finite and >= 1",
        );
        let v = self.speed_factor;
        c.require(
            "speed_factor",
            v,
            v.is_finite() && v >= 1.0,
            "must be finite and >= 1",
        );
        if !(2..=100_000).contains(&self.stuck_samples) {
            c.err(
                "stuck_samples",
                self.stuck_samples.to_string(),
                "must be in 2..=100000",
            );
        }
        c.non_negative("stuck_s", self.stuck_s);
        c.within("zero_fraction", self.zero_fraction, 0.0, 1.0);
        c.positive("dropout_s", self.dropout_s);
        c.positive("penalty", self.penalty);
        c.positive("fault_threshold", self.fault_threshold);
        c.non_negative("confirm_s", self.confirm_s);
        c.within("balance_allowance", self.balance_allowance, 0.0, 1.0);
        c.positive("balance_threshold", self.balance_threshold);
        c.non_negative("balance_start_s", self.balance_start_s);
        c.into_errors()
    }
}

/// Why a sensor was isolated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultEvidence {
    /// A reading outside the model's physical range.
    Implausible,
    /// Identical readings under stated noise.
    Stuck,
    /// Zero readings where traffic is predicted.
    Zero,
    /// No reading delivered.
    Dropout,
    /// The fault hypothesis explained the data better than the intended law and every attack law.
    Hypothesis,
    /// The loop's flow counts broke the conservation of vehicles with its neighbour loop.
    Balance,
}

/// The detector's diagnosis of a run (`summary.detection.diagnosis`, the monitor's
/// decision lines).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Diagnosis {
    /// No alarm, no sensor isolated.
    #[default]
    None,
    /// An alarm after the warm-up: an attack, with the law the detector names.
    Attack,
    /// No alarm, but a sensor the detector no longer trusts.
    SensorFault,
}

impl Diagnosis {
    /// The name in `summary.json`.
    pub fn name(self) -> &'static str {
        match self {
            Diagnosis::None => "none",
            Diagnosis::Attack => "attack",
            Diagnosis::SensorFault => "sensor_fault",
        }
    }

    /// The diagnosis of a run whose alarms after the warm-up are `alarms` \[s\], with the
    /// sensors `faults` isolated: an attack when some alarm is not explained by a fault (raised
    /// between a fault's estimated start `since_s` and its isolation: a failed loop is more
    /// likely than an attacker), else a sensor fault when one is isolated, else none. The
    /// alarms stand as raised; only the diagnosis of the run changes.
    pub fn of_alarms(alarms: &[f64], faults: &[Isolation]) -> Self {
        let unexplained = alarms
            .iter()
            .filter(|&&t| {
                !faults
                    .iter()
                    .any(|f| f.since_s.is_some_and(|s0| t >= s0 && t <= f.t))
            })
            .count();
        Self::of(unexplained, faults.len())
    }

    /// The diagnosis of a run with `alarms` after the warm-up and `faults` isolated sensors.
    pub fn of(alarms: usize, faults: usize) -> Self {
        if alarms > 0 {
            Diagnosis::Attack
        } else if faults > 0 {
            Diagnosis::SensorFault
        } else {
            Diagnosis::None
        }
    }
}

/// One isolated sensor: which (its index in the layout's sensor order), when, and why.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Isolation {
    /// The sensor's index (the order of `[[sensors]]`).
    pub sensor: usize,
    /// When it was isolated \[s\].
    pub t: f64,
    /// The evidence.
    pub evidence: FaultEvidence,
    /// The test's estimate of when the fault began \[s\], where it has one: the flow balance's
    /// CUSUM last at 0, the fault hypothesis' first crossing. Alarms raised from then to `t`
    /// are explained by the fault ([`Diagnosis::of_alarms`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub since_s: Option<f64>,
}

/// The per-channel state of the stuck, zero and dropout tests.
#[derive(Debug, Clone)]
pub(crate) struct ChannelHealth {
    last_bits: u64,
    repeats: u32,
    repeat_since: f64,
    last_fresh_t: f64,
    /// the shortest interval between two delivered readings seen \[s\]
    min_interval: f64,
    delivered: bool,
    suspect: bool,
}

impl ChannelHealth {
    pub fn new(t: f64) -> Self {
        Self {
            last_bits: u64::MAX,
            repeats: 0,
            repeat_since: t,
            last_fresh_t: t,
            min_interval: f64::INFINITY,
            delivered: false,
            suspect: false,
        }
    }

    /// The last delivered reading is suspect: under stated noise, the third identical reading
    /// running, or a 0 where the filter predicts traffic.
    pub fn suspect(&self) -> bool {
        self.suspect
    }

    /// Takes one sample of the channel (`fresh`: delivered); returns the evidence of a failure,
    /// if any, given the channel's stated noise `level`, its plausible range `[0, max]` and the
    /// filter's prediction there relative to the mode's equilibrium value (`predicted_share`).
    #[allow(clippy::too_many_arguments)]
    pub fn sample(
        &mut self,
        s: &HealthSettings,
        t: f64,
        value: f64,
        fresh: bool,
        level: f64,
        max: f64,
        predicted_share: f64,
    ) -> Option<FaultEvidence> {
        if !fresh {
            // before two deliveries the period is unknown: 10 dropout_s (a loop reporting up
            // to 30 s averages has reported twice by then)
            let limit = if self.min_interval.is_finite() {
                s.dropout_s.max(3.0 * self.min_interval)
            } else {
                10.0 * s.dropout_s
            };
            return (t - self.last_fresh_t >= limit).then_some(FaultEvidence::Dropout);
        }
        if self.delivered && t > self.last_fresh_t {
            self.min_interval = self.min_interval.min(t - self.last_fresh_t);
        }
        self.delivered = true;
        self.last_fresh_t = t;
        if !(value >= 0.0 && value <= max) {
            return Some(FaultEvidence::Implausible);
        }
        let bits = value.to_bits();
        if bits == self.last_bits {
            self.repeats = self.repeats.saturating_add(1);
        } else {
            self.last_bits = bits;
            self.repeats = 1;
            self.repeat_since = t;
        }
        self.suspect = level > 0.0
            && (self.repeats >= 3 || (value == 0.0 && predicted_share > s.zero_fraction));
        if level > 0.0 && self.repeats >= s.stuck_samples && t - self.repeat_since >= s.stuck_s {
            if value != 0.0 {
                return Some(FaultEvidence::Stuck);
            }
            if predicted_share > s.zero_fraction {
                return Some(FaultEvidence::Zero);
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_errors_name_the_field() {
        assert!(HealthSettings::default().validate("h").is_empty());
        let bad = HealthSettings {
            flow_factor: 0.5,
            stuck_samples: 1,
            ..HealthSettings::default()
        };
        let paths: Vec<String> = bad.validate("h").into_iter().map(|e| e.path).collect();
        assert_eq!(paths, ["h.flow_factor", "h.stuck_samples"]);
    }

    #[test]
    fn alarms_inside_a_faults_window_are_explained_by_it() {
        let f = Isolation {
            sensor: 0,
            t: 400.0,
            evidence: FaultEvidence::Balance,
            since_s: Some(300.0),
        };
        assert_eq!(Diagnosis::of_alarms(&[350.0], &[f]), Diagnosis::SensorFault);
        assert_eq!(
            Diagnosis::of_alarms(&[350.0, 450.0], &[f]),
            Diagnosis::Attack
        );
        assert_eq!(Diagnosis::of_alarms(&[250.0], &[f]), Diagnosis::Attack);
        let stuck = Isolation {
            since_s: None,
            evidence: FaultEvidence::Stuck,
            ..f
        };
        assert_eq!(Diagnosis::of_alarms(&[350.0], &[stuck]), Diagnosis::Attack);
        assert_eq!(Diagnosis::of_alarms(&[], &[stuck]), Diagnosis::SensorFault);
        assert_eq!(Diagnosis::of_alarms(&[], &[]), Diagnosis::None);
    }

    #[test]
    fn the_tests_fire_on_their_evidence_only() {
        let s = HealthSettings::default();
        let mut h = ChannelHealth::new(0.0);
        // distinct noisy readings: healthy
        for k in 0..100 {
            let v = 0.9 + 1e-3 * ((k * 7919) % 13) as f64 + 1e-9 * k as f64;
            assert_eq!(h.sample(&s, k as f64 * 0.1, v, true, 0.02, 2.0, 1.0), None);
        }
        // stuck: the 20th identical reading
        let mut first = None;
        for k in 0..60 {
            if let Some(e) = h.sample(&s, 10.0 + k as f64 * 0.1, 0.95, true, 0.02, 2.0, 1.0) {
                first.get_or_insert((k, e));
            }
        }
        // the 20th identical reading, 5 s after the first of them (0.1 s apart)
        assert_eq!(first, Some((50, FaultEvidence::Stuck)));
        // the same repeats without stated noise: no evidence
        let mut quiet = ChannelHealth::new(0.0);
        for k in 0..30 {
            assert_eq!(quiet.sample(&s, k as f64, 0.95, true, 0.0, 2.0, 1.0), None);
        }
        // zeros: a fault only where traffic is predicted
        let mut z = ChannelHealth::new(0.0);
        let mut empty = ChannelHealth::new(0.0);
        let (mut zf, mut ef) = (None, None);
        for k in 0..30 {
            zf = zf.or(z.sample(&s, k as f64, 0.0, true, 0.02, 2.0, 0.8));
            ef = ef.or(empty.sample(&s, k as f64, 0.0, true, 0.02, 2.0, 0.01));
        }
        assert_eq!((zf, ef), (Some(FaultEvidence::Zero), None));
        // implausible and negative readings
        assert_eq!(
            ChannelHealth::new(0.0).sample(&s, 0.0, 2.5, true, 0.02, 2.0, 1.0),
            Some(FaultEvidence::Implausible)
        );
        assert_eq!(
            ChannelHealth::new(0.0).sample(&s, 0.0, -0.1, true, 0.02, 2.0, 1.0),
            Some(FaultEvidence::Implausible)
        );
        // dropout: 10 s without a delivered reading
        let mut d = ChannelHealth::new(0.0);
        assert_eq!(d.sample(&s, 4.9, 0.91, true, 0.02, 2.0, 1.0), None);
        assert_eq!(d.sample(&s, 5.0, 0.9, true, 0.02, 2.0, 1.0), None);
        assert_eq!(d.sample(&s, 14.9, 0.9, false, 0.02, 2.0, 1.0), None);
        assert_eq!(
            d.sample(&s, 15.0, 0.9, false, 0.02, 2.0, 1.0),
            Some(FaultEvidence::Dropout)
        );
        // a loop that reports every 30 s: silent for 3 periods before it counts
        let mut p = ChannelHealth::new(0.0);
        for k in 0..4 {
            assert_eq!(
                p.sample(
                    &s,
                    30.0 * k as f64,
                    0.9 + 0.01 * k as f64,
                    true,
                    0.02,
                    2.0,
                    1.0
                ),
                None
            );
            assert_eq!(
                p.sample(&s, 30.0 * k as f64 + 29.0, 0.9, false, 0.02, 2.0, 1.0),
                None
            );
        }
        assert_eq!(p.sample(&s, 90.0 + 89.0, 0.9, false, 0.02, 2.0, 1.0), None);
        assert_eq!(
            p.sample(&s, 90.0 + 90.0, 0.9, false, 0.02, 2.0, 1.0),
            Some(FaultEvidence::Dropout)
        );
    }
}

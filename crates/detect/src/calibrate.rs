//! Threshold from a false-alarm rate, eq. (threshold): `P(r > J | delta = 0) < P_D`, read two ways.
//!
//! - per sample (the paper's reading): the fraction of output samples after the warm-up at which
//!   the rule decides "attack" in nominal runs;
//! - per run: the fraction of nominal runs that raise at least one alarm after the warm-up.
//!
//! Both rates are non-increasing in the threshold for every rule, so the smallest threshold that
//! meets the target is found by bisection on replays of the recorded nominal residuals.

use serde::{Deserialize, Serialize};

use crate::{Decision, DecisionSettings, DetectError};

/// Which rate a target false-alarm rate means.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RateBasis {
    /// Per output sample (the paper's `P(r > J | delta = 0)`).
    #[default]
    Sample,
    /// Per run (any alarm after the warm-up).
    Run,
}

/// A proportion with its Wilson 95 % interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rate {
    /// Point estimate `x/n`.
    pub value: f64,
    /// Lower end of the Wilson score interval.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
    /// Successes `x`.
    pub count: u64,
    /// Trials `n`.
    pub trials: u64,
}

impl Rate {
    /// `x/n` with the Wilson score interval at `z = 1.96`:
    /// `(p + z^2/2n +- z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)`.
    pub fn wilson(count: u64, trials: u64) -> Self {
        if trials == 0 {
            return Self {
                value: 0.0,
                lo: 0.0,
                hi: 1.0,
                count,
                trials,
            };
        }
        let n = trials as f64;
        let p = count as f64 / n;
        let z = 1.96f64;
        let d = 1.0 + z * z / n;
        let centre = (p + z * z / (2.0 * n)) / d;
        let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / d;
        Self {
            value: p,
            lo: (centre - half).max(0.0),
            hi: (centre + half).min(1.0),
            count,
            trials,
        }
    }
}

/// The residual of one nominal run, one value per plant step `t_i = i dt`.
#[derive(Debug, Clone, PartialEq)]
pub struct ResidualSeries {
    /// `r(t_i)`.
    pub r: Vec<f64>,
}

/// False-alarm rates of a rule on nominal series.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FalseAlarmRates {
    /// Per output sample.
    pub per_sample: Rate,
    /// Per run.
    pub per_run: Rate,
}

/// Replays `settings` on every series (step `dt`, output samples every `sample_dt`).
pub fn false_alarm_rates(
    series: &[ResidualSeries],
    settings: &DecisionSettings,
    dt: f64,
    sample_dt: f64,
) -> Result<FalseAlarmRates, DetectError> {
    let (mut hits, mut samples, mut runs_alarmed) = (0u64, 0u64, 0u64);
    for s in series {
        let mut d = Decision::new(*settings, dt, sample_dt)?;
        let mut next_sample = 0.0;
        let mut alarmed = false;
        for (i, &r) in s.r.iter().enumerate() {
            let t = i as f64 * dt;
            let out = d.update(t, r);
            alarmed |= out.alarm;
            if rampguard_model::time_reached(t, next_sample) {
                next_sample += sample_dt;
                if rampguard_model::time_reached(t, settings.warmup_s) {
                    samples += 1;
                    hits += out.decision as u64;
                }
            }
        }
        runs_alarmed += alarmed as u64;
    }
    Ok(FalseAlarmRates {
        per_sample: Rate::wilson(hits, samples),
        per_run: Rate::wilson(runs_alarmed, series.len() as u64),
    })
}

/// The calibrated threshold and the rates it gives.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// The threshold (`J`, or `h` for CUSUM).
    pub threshold: f64,
    /// What the target meant.
    pub basis: RateBasis,
    /// The target rate.
    pub far_target: f64,
    /// The rates at the threshold.
    pub rates: FalseAlarmRates,
}

/// The smallest threshold whose false-alarm rate (on `basis`) is at most `far`.
pub fn calibrate(
    series: &[ResidualSeries],
    settings: &DecisionSettings,
    dt: f64,
    sample_dt: f64,
    basis: RateBasis,
    far: f64,
) -> Result<Calibration, DetectError> {
    if !(0.0..1.0).contains(&far) {
        return Err(DetectError::Setting {
            field: "far",
            value: far,
            rule: "must be in [0, 1)",
        });
    }
    if series.is_empty() {
        return Err(DetectError::Setting {
            field: "runs",
            value: 0.0,
            rule: "calibration needs at least one nominal run",
        });
    }
    let rate_at = |j: f64| -> Result<f64, DetectError> {
        let r = false_alarm_rates(series, &settings.with_threshold(j), dt, sample_dt)?;
        Ok(match basis {
            RateBasis::Sample => r.per_sample.value,
            RateBasis::Run => r.per_run.value,
        })
    };
    // an upper bracket: above every statistic the rule can produce
    let r_max = series
        .iter()
        .flat_map(|s| s.r.iter())
        .fold(0.0f64, |a, &b| a.max(b));
    let t_end = series.iter().map(|s| s.r.len()).max().unwrap_or(0) as f64 * dt;
    let mut hi = match settings.rule {
        crate::RuleKind::Cusum => r_max * t_end + 1.0,
        _ => r_max * 2.0 + 1e-12,
    };
    let mut lo = 0.0;
    if rate_at(lo)? <= far {
        hi = lo;
    }
    for _ in 0..60 {
        if hi - lo <= 1e-12 * hi.max(1e-12) {
            break;
        }
        let mid = 0.5 * (lo + hi);
        if rate_at(mid)? <= far {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let rates = false_alarm_rates(series, &settings.with_threshold(hi), dt, sample_dt)?;
    Ok(Calibration {
        threshold: hi,
        basis,
        far_target: far,
        rates,
    })
}

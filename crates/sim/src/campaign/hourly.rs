//! False alarms per hour of armed operation, and detection by the regime at the onset: pure
//! over the records (see [`super::regime`] for what a twin records).
//!
//! - Rate: alarm episodes of the group's distinct nominal twins over their armed hours, with
//!   the exact Poisson 95 % interval ([`PoissonRate`]); the same per supervisor mode and per
//!   time since the last switch, an episode counted in the regime of its first alarm and divided
//!   by the hours spent in that regime.
//! - Onset rows: the effective attacks grouped by the regime at their effective time, each
//!   with its causal detection and delay after the measured bound.

use std::collections::BTreeMap;

use rampguard_detect::{PoissonRate, Rate};
use rampguard_schema::{
    AlarmEpisode, CaseRecord, Distribution, HourlyFalseAlarms, OnsetRegimeRow, RegimeRate,
    SINCE_SWITCH_BINS, TwinRegime,
};

/// Which episodes of a twin to count.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Counted {
    /// The scenario's rule.
    Rule,
    /// The threshold rule at the operating point's `J`.
    OperatingPoint,
}

/// The index of the [`SINCE_SWITCH_BINS`] bin holding `since`.
fn bin_of(since: f64) -> usize {
    SINCE_SWITCH_BINS
        .iter()
        .position(|&(_, lo, hi)| since >= lo && since < hi)
        .unwrap_or(SINCE_SWITCH_BINS.len() - 1)
}

/// False alarms per hour of the distinct twins `twins` (their [`TwinRegime`]s), counting
/// `which` episodes. `None` when no twin recorded a regime (or, for the operating point, none
/// was judged at one).
pub fn hourly(twins: &[&TwinRegime], which: Counted, rule: &str) -> Option<HourlyFalseAlarms> {
    let lists: Vec<(&TwinRegime, &[AlarmEpisode], u64)> = twins
        .iter()
        .filter_map(|t| match which {
            Counted::Rule => Some((*t, t.episodes.as_slice(), t.episodes_unlisted.0)),
            Counted::OperatingPoint => t
                .op_episodes
                .as_deref()
                .map(|e| (*t, e, t.episodes_unlisted.1)),
        })
        .collect();
    if lists.is_empty() {
        return None;
    }
    let mut hours = 0.0;
    let mut count = 0u64;
    let mut mode_h: BTreeMap<u32, f64> = BTreeMap::new();
    let mut mode_n: BTreeMap<u32, u64> = BTreeMap::new();
    let mut bin_h = vec![0.0; SINCE_SWITCH_BINS.len()];
    let mut bin_n = vec![0u64; SINCE_SWITCH_BINS.len()];
    for (t, eps, unlisted) in &lists {
        hours += t.armed_s / 3600.0;
        // an unlisted episode has no regime: it counts in the total only
        count += eps.len() as u64 + unlisted;
        for &(m, s) in &t.mode_s {
            *mode_h.entry(m).or_default() += s / 3600.0;
        }
        for (h, s) in bin_h.iter_mut().zip(&t.since_switch_s) {
            *h += s / 3600.0;
        }
        for e in eps.iter() {
            *mode_n.entry(e.mode).or_default() += 1;
            bin_n[bin_of(e.since_switch_s)] += 1;
        }
    }
    if !(hours > 0.0) {
        return None;
    }
    let episode_gap_s = lists[0].0.episode_gap_s;
    Some(HourlyFalseAlarms {
        rule: rule.to_string(),
        twins: lists.len() as u64,
        episode_gap_s,
        all: PoissonRate::garwood(count, hours),
        // a regime never visited has no rate (and an infinite interval JSON cannot carry)
        by_mode: mode_h
            .iter()
            .filter(|(_, h)| **h > 0.0)
            .map(|(&m, &h)| RegimeRate {
                regime: format!("mode={m}"),
                rate: PoissonRate::garwood(mode_n.get(&m).copied().unwrap_or(0), h),
            })
            .collect(),
        by_since_switch: SINCE_SWITCH_BINS
            .iter()
            .zip(bin_h.iter().zip(&bin_n))
            .filter(|(_, (h, _))| **h > 0.0)
            .map(|(&(name, _, _), (&h, &n))| RegimeRate {
                regime: name.to_string(),
                rate: PoissonRate::garwood(n, h),
            })
            .collect(),
    })
}

/// The effective attacks `eff` grouped by the regime at their onset: one row per supervisor
/// mode, then one per time-since-switch bin (a case is in one row of each kind).
pub fn onset_rows(eff: &[&CaseRecord]) -> Vec<OnsetRegimeRow> {
    let with: Vec<&CaseRecord> = eff
        .iter()
        .copied()
        .filter(|r| r.onset_mode.is_some() && r.onset_since_switch_s.is_some())
        .collect();
    if with.is_empty() {
        return Vec::new();
    }
    let mut keyed: BTreeMap<(u8, usize), (String, Vec<&CaseRecord>)> = BTreeMap::new();
    for r in &with {
        let m = r.onset_mode.unwrap_or_default();
        keyed
            .entry((0, m as usize))
            .or_insert_with(|| (format!("mode={m}"), Vec::new()))
            .1
            .push(r);
        let b = bin_of(r.onset_since_switch_s.unwrap_or_default());
        keyed
            .entry((1, b))
            .or_insert_with(|| (SINCE_SWITCH_BINS[b].0.to_string(), Vec::new()))
            .1
            .push(r);
    }
    keyed
        .into_values()
        .map(|(regime, rs)| row(regime, &rs))
        .collect()
}

fn row(regime: String, rs: &[&CaseRecord]) -> OnsetRegimeRow {
    let n = rs.len() as u64;
    let causal = rs.iter().filter(|r| r.causal_detected).count() as u64;
    let after: Vec<f64> = rs
        .iter()
        .filter(|r| r.causal_detected)
        .filter_map(|r| Some(r.first_causal_alarm_s? - r.earliest_visible_s?))
        .collect();
    let judged = rs.iter().any(|r| r.op_detected.is_some());
    let op_det = rs.iter().filter(|r| r.op_detected == Some(true)).count() as u64;
    let op_after: Vec<f64> = rs.iter().filter_map(|r| r.op_delay_after_bound_s).collect();
    OnsetRegimeRow {
        regime,
        cases: n,
        causal_detection: Rate::wilson(causal, n),
        delay_after_bound_s: Distribution::of(&after),
        op_detection: judged.then(|| Rate::wilson(op_det, n)),
        op_delay_after_bound_s: if judged {
            Distribution::of(&op_after)
        } else {
            None
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn twin(armed_h: f64, modes: &[(u32, f64)], bins: [f64; 3], eps: &[(u32, f64)]) -> TwinRegime {
        TwinRegime {
            rule: "threshold J = 1".into(),
            armed_s: armed_h * 3600.0,
            mode_s: modes.iter().map(|&(m, h)| (m, h * 3600.0)).collect(),
            since_switch_s: bins.iter().map(|h| h * 3600.0).collect(),
            episode_gap_s: 60.0,
            episodes: eps
                .iter()
                .map(|&(mode, since)| AlarmEpisode {
                    t_s: 0.0,
                    last_s: 0.0,
                    alarms: 1,
                    mode,
                    since_switch_s: since,
                })
                .collect(),
            op_episodes: None,
            episodes_unlisted: (0, 0),
        }
    }

    /// Hand-computed: two twins, 3 h and 1 h armed; 3 episodes, 2 in mode 1 (1.5 h in it), 1
    /// in mode 3 (2.5 h), 2 shortly after a switch (0.2 h there).
    #[test]
    fn rates_per_regime_are_episodes_over_hours_in_it() {
        let a = twin(
            3.0,
            &[(1, 1.0), (3, 2.0)],
            [0.1, 0.4, 2.5],
            &[(1, 30.0), (3, 1000.0)],
        );
        let b = twin(1.0, &[(1, 0.5), (3, 0.5)], [0.1, 0.2, 0.7], &[(1, 10.0)]);
        let h = hourly(&[&a, &b], Counted::Rule, "threshold").unwrap();
        assert_eq!((h.all.count, h.twins), (3, 2));
        assert!((h.all.per_hour - 0.75).abs() < 1e-12 && (h.all.per_day - 18.0).abs() < 1e-9);
        let m1 = &h.by_mode[0];
        assert_eq!((m1.regime.as_str(), m1.rate.count), ("mode=1", 2));
        assert!((m1.rate.per_hour - 2.0 / 1.5).abs() < 1e-12);
        let s0 = &h.by_since_switch[0];
        assert_eq!(s0.rate.count, 2);
        assert!((s0.rate.per_hour - 10.0).abs() < 1e-9);
        assert_eq!(h.by_since_switch[2].rate.count, 1);
        // no operating point recorded: no figure
        assert!(hourly(&[&a, &b], Counted::OperatingPoint, "op").is_none());
    }
}

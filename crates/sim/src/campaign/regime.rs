//! The regime a run is in, and its alarm episodes: the pieces of false alarms per hour.
//!
//! - The regime at time `t` is the supervisor's mode `sigma(t)` and the time since its last
//!   switch, `t - t_s` (the start of the run counts as a switch: the estimators converge from
//!   it as they do from a switch).
//! - A run's armed operation is `[warm-up, t_end]`; its exposure per regime is the time spent in
//!   each mode and in each time-since-switch bin ([`SINCE_SWITCH_BINS`]).
//! - An alarm episode is a chain of alarm onsets, each within [`EPISODE_GAP_S`] of the previous
//!   one: an operator who acknowledges an alarm does not count its repeats as new incidents, so
//!   a rule that flickers on and off counts once. It belongs to the regime at its first onset.

use rampguard_model::time_reached;
use rampguard_schema::{AlarmEpisode, MAX_EPISODES, SINCE_SWITCH_BINS, TwinRegime};

use crate::simulation::{Recorder, StepView};

/// Alarm onsets closer than this (s) join one episode.
pub const EPISODE_GAP_S: f64 = 60.0;

/// The supervisor's mode changes of a run: `(t, sigma)` at the first step and at every step
/// where `sigma` differs from the step before.
#[derive(Debug, Clone, Default)]
pub struct ModeRecorder {
    /// `(t, sigma)` at each change, in time order.
    pub switches: Vec<(f64, u32)>,
}

impl Recorder for ModeRecorder {
    #[inline]
    fn record(&mut self, s: &StepView<'_>) {
        let m = s.signals.sigma;
        if self.switches.last().map(|x| x.1) != Some(m) {
            self.switches.push((s.signals.t, m));
        }
    }
}

impl ModeRecorder {
    /// `(sigma(t), t - t_s)`: the mode at `t` and the time since the last change at or before
    /// `t` (`None` before the first step).
    pub fn regime_at(&self, t: f64) -> Option<(u32, f64)> {
        let i = self.switches.partition_point(|x| x.0 <= t);
        let (ts, m) = *self.switches.get(i.checked_sub(1)?)?;
        Some((m, t - ts))
    }

    /// The time spent in `[from, to]` per mode (mode order) and per [`SINCE_SWITCH_BINS`] bin.
    /// Both sum to `to - from` (from the first step on).
    pub fn exposure(&self, from: f64, to: f64) -> (Vec<(u32, f64)>, Vec<f64>) {
        let mut modes: Vec<(u32, f64)> = Vec::new();
        let mut bins = vec![0.0; SINCE_SWITCH_BINS.len()];
        for (i, &(ts, m)) in self.switches.iter().enumerate() {
            let end = self.switches.get(i + 1).map_or(to, |x| x.0).min(to);
            let start = ts.max(from);
            if end <= start {
                continue;
            }
            match modes.iter_mut().find(|x| x.0 == m) {
                Some(x) => x.1 += end - start,
                None => modes.push((m, end - start)),
            }
            // since-switch s = t - ts runs over [start - ts, end - ts]
            for (b, &(_, lo, hi)) in bins.iter_mut().zip(SINCE_SWITCH_BINS.iter()) {
                let a = (start - ts).max(lo);
                let z = (end - ts).min(hi);
                if z > a {
                    *b += z - a;
                }
            }
        }
        modes.sort_by_key(|x| x.0);
        (modes, bins)
    }

    /// The episodes of the alarm `onsets` (time order; those before `warm` are ignored): the
    /// listed ones (at most [`MAX_EPISODES`]) and how many more there were.
    pub fn episodes(&self, onsets: &[f64], warm: f64) -> (Vec<AlarmEpisode>, u64) {
        let mut out: Vec<AlarmEpisode> = Vec::new();
        let mut unlisted = 0u64;
        let mut last: Option<f64> = None;
        for &t in onsets.iter().filter(|&&t| time_reached(t, warm)) {
            let joins = last.is_some_and(|l| t - l < EPISODE_GAP_S);
            last = Some(t);
            if joins {
                if unlisted == 0
                    && let Some(e) = out.last_mut()
                {
                    e.last_s = t;
                    e.alarms += 1;
                }
                continue;
            }
            if out.len() == MAX_EPISODES {
                unlisted += 1;
                continue;
            }
            let (mode, since) = self.regime_at(t).unwrap_or((0, t));
            out.push(AlarmEpisode {
                t_s: t,
                last_s: t,
                alarms: 1,
                mode,
                since_switch_s: since,
            });
        }
        (out, unlisted)
    }

    /// The twin's regime record: its exposure over `[warm, t_end]`, the episodes of the
    /// scenario's rule (`rule_onsets`), and those of `r > J` when an operating point is given.
    pub fn twin_regime(
        &self,
        rule: String,
        warm: f64,
        t_end: f64,
        rule_onsets: &[f64],
        op: Option<(&[f64], f64, f64)>,
    ) -> TwinRegime {
        let (mode_s, since_switch_s) = self.exposure(warm, t_end);
        let (episodes, un_rule) = self.episodes(rule_onsets, warm);
        let (op_episodes, un_op) = match op {
            Some((r, dt, j)) => {
                let (e, u) = self.episodes(&threshold_onsets(r, dt, warm, j), warm);
                (Some(e), u)
            }
            None => (None, 0),
        };
        TwinRegime {
            rule,
            armed_s: (t_end - warm).max(0.0),
            mode_s,
            since_switch_s,
            episode_gap_s: EPISODE_GAP_S,
            episodes,
            op_episodes,
            episodes_unlisted: (un_rule, un_op),
        }
    }
}

/// The onsets of the threshold rule `r > J` armed at `warm`: the times `t_k = k dt >= warm` with
/// `r_k > J` and not `r_{k-1} > J` (or `t_{k-1}` before `warm`).
pub fn threshold_onsets(r: &[f64], dt: f64, warm: f64, j: f64) -> Vec<f64> {
    let mut out = Vec::new();
    let mut above = false;
    for (k, &x) in r.iter().enumerate() {
        let t = k as f64 * dt;
        if !time_reached(t, warm) {
            continue;
        }
        let now = x > j;
        if now && !above {
            out.push(t);
        }
        above = now;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(sw: &[(f64, u32)]) -> ModeRecorder {
        ModeRecorder {
            switches: sw.to_vec(),
        }
    }

    /// Hand-computed: modes 2 on [0, 100), 3 on [100, 500), 1 on [500, 1000]; armed from 200.
    #[test]
    fn exposure_by_mode_and_since_switch() {
        let m = rec(&[(0.0, 2), (100.0, 3), (500.0, 1)]);
        let (modes, bins) = m.exposure(200.0, 1000.0);
        assert_eq!(modes, vec![(1, 500.0), (3, 300.0)]);
        // mode 3 from 200 to 500: since 100..400 -> 60-300: 200 s, >300: 100 s;
        // mode 1 from 500 to 1000: since 0..500 -> <60: 60, 60-300: 240, >300: 200
        assert_eq!(bins, vec![60.0, 440.0, 300.0]);
        assert!((bins.iter().sum::<f64>() - 800.0).abs() < 1e-12);
        assert_eq!(m.regime_at(520.0), Some((1, 20.0)));
        assert_eq!(m.regime_at(499.0), Some((3, 399.0)));
    }

    #[test]
    fn onsets_chain_into_episodes() {
        let m = rec(&[(0.0, 2), (300.0, 3)]);
        // 250 and 290 join (40 s apart); 320 joins 290 (30 s); 400 starts a new one; 100 is
        // before the warm-up
        let (e, un) = m.episodes(&[100.0, 250.0, 290.0, 320.0, 400.0], 200.0);
        assert_eq!(un, 0);
        assert_eq!(e.len(), 2);
        assert_eq!(
            (e[0].t_s, e[0].last_s, e[0].alarms, e[0].mode),
            (250.0, 320.0, 3, 2)
        );
        assert_eq!(
            (e[1].t_s, e[1].mode, e[1].since_switch_s),
            (400.0, 3, 100.0)
        );
    }

    #[test]
    fn threshold_onsets_are_rising_edges_after_warmup() {
        let r = [5.0, 5.0, 0.0, 2.0, 2.0, 0.0, 3.0];
        // dt = 10: armed from t = 10 (k = 1, r above: an onset at arming)
        assert_eq!(
            threshold_onsets(&r, 10.0, 10.0, 1.0),
            vec![10.0, 30.0, 60.0]
        );
    }

    #[test]
    fn episodes_beyond_the_cap_are_counted() {
        let m = rec(&[(0.0, 1)]);
        let onsets: Vec<f64> = (0..(MAX_EPISODES + 7)).map(|i| 100.0 * i as f64).collect();
        let (e, un) = m.episodes(&onsets, 0.0);
        assert_eq!((e.len(), un), (MAX_EPISODES, 7));
    }
}

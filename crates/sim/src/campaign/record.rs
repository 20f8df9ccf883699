//! One case's record (a line of `cases.jsonl`): what the attacked run and its twin gave.

use std::path::Path;

use rampguard_attack::AttackKind;
use rampguard_detect::{ResidualSeries, false_alarm_rates};
use rampguard_model::time_reached;
use rampguard_schema::{CaseRecord, DetectionSummary};

use super::CampaignError;
use super::regime::ModeRecorder;
use super::spec::{CampaignSpec, Case, display_value};
use crate::causal::{CleanRecorder, first_departure};
use crate::scenario::Scenario;
use crate::simulation::{Recorder, ResidualRecorder, Simulation, StepView};
use rampguard_schema::TwinRegime;

pub(crate) fn fin(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// The largest `r(t_k)` with `t_k = k dt >= t0` (`None` when there is none or it is not finite).
fn max_from(r: &[f64], dt: f64, t0: f64) -> Option<f64> {
    max_between(r, dt, t0, f64::INFINITY)
}

/// The largest `r(t_k)` with `t0 <= t_k < t1`.
fn max_between(r: &[f64], dt: f64, t0: f64, t1: f64) -> Option<f64> {
    let m = r
        .iter()
        .enumerate()
        .filter(|(i, _)| {
            let t = *i as f64 * dt;
            time_reached(t, t0) && !time_reached(t, t1)
        })
        .map(|(_, &x)| x)
        .fold(f64::NEG_INFINITY, f64::max);
    fin(m)
}

/// The first `t_k >= t0` with `r(t_k) > j` (the threshold rule's first alarm after the warm-up).
fn first_above(r: &[f64], dt: f64, t0: f64, j: f64) -> Option<(usize, f64)> {
    r.iter()
        .enumerate()
        .map(|(i, &x)| (i, i as f64 * dt, x))
        .find(|&(_, t, x)| time_reached(t, t0) && x > j)
        .map(|(i, t, _)| (i, t))
}

/// What a case's runs record: the residual of every step, the noise-free readings (the
/// causal bound is measured from them) and the supervisor's mode changes (the regime).
#[derive(Debug, Clone, Default)]
pub(crate) struct CaseRecorder {
    pub(crate) residual: ResidualRecorder,
    pub(crate) clean: CleanRecorder,
    pub(crate) modes: ModeRecorder,
}

impl Recorder for CaseRecorder {
    #[inline]
    fn record(&mut self, s: &StepView<'_>) {
        self.residual.record(s);
        self.clean.record(s);
        self.modes.record(s);
    }
}

/// What one finished run gives the records.
#[derive(Debug, Clone)]
pub(crate) struct RunOut {
    pub(crate) vh: f64,
    pub(crate) max_queue: f64,
    pub(crate) cons: f64,
    pub(crate) effective: Option<f64>,
    pub(crate) det: Option<DetectionSummary>,
    pub(crate) max_warm: Option<f64>,
    pub(crate) max_eff: Option<f64>,
    pub(crate) max_causal: Option<f64>,
    pub(crate) samples: u64,
    pub(crate) samples_alarmed: u64,
    /// max r over [warm-up, causal bound)
    pub(crate) max_pre_bound: Option<f64>,
    /// whether the hypothesis at the first causal alarm names the applied law
    pub(crate) hypothesis_correct: Option<bool>,
    /// at the operating point's threshold: the first alarm after the warm-up
    pub(crate) op_first_alarm: Option<f64>,
    /// whether the hypothesis named at that alarm is the law applied then
    pub(crate) op_isolated: Option<bool>,
    /// A run without an effective attack: its armed exposure per regime and alarm episodes.
    pub(crate) regime: Option<TwinRegime>,
    /// An attacked run: the supervisor's mode and the time since its last switch at the
    /// effective time.
    pub(crate) onset: Option<(u32, f64)>,
    /// `r` per loop step (kept for twins: their attacked runs' windows are known later)
    r: Vec<f64>,
    dt: f64,
}

impl RunOut {
    /// The largest `r` from `t0` on.
    pub(crate) fn max_from(&self, t0: f64) -> Option<f64> {
        max_from(&self.r, self.dt, t0)
    }
}

/// The record-relevant outcome of a finished run of `scenario`: its summary's impact and
/// detection, the maxima of `r` after the warm-up, the effective time and the causal bound
/// (measured against `twin`'s noise-free readings when given), the first alarm at the
/// operating point's threshold `op`, and (for a twin) its per-sample false alarms.
pub(crate) fn finish_run(
    sim: Simulation<CaseRecorder>,
    scenario: &Scenario,
    twin: Option<&CleanRecorder>,
    op: Option<f64>,
) -> RunOut {
    let dt = sim.dt();
    let alarms = sim
        .detection
        .as_ref()
        .map(|d| (d.alarms.clone(), d.alarm_hypotheses.clone()));
    let bound = twin.map(|tw| first_departure(tw, &sim.recorder().clean, dt));
    let (s, rec, _) = sim.finish_with_bound(bound);
    let modes = rec.modes;
    let r = rec.residual.r;
    let isolated = rec.residual.isolated;
    let warm = scenario.decision.warmup_s;
    let effective = s.attack.effective_s;
    let det = s.detection.clone();
    let (samples, samples_alarmed) = if effective.is_none() && !r.is_empty() {
        false_alarm_rates(
            &[ResidualSeries { r: r.clone() }],
            &scenario.decision,
            dt,
            scenario.output.dt,
        )
        .map(|f| (f.per_sample.trials, f.per_sample.count))
        .unwrap_or((0, 0))
    } else {
        (0, 0)
    };
    let bound = det.as_ref().and_then(|d| d.earliest_visible_s);
    let hypothesis_correct = det
        .as_ref()
        .and_then(|d| d.first_causal_alarm_s)
        .zip(alarms)
        .and_then(|(tc, (times, hyps))| {
            let i = times.iter().position(|t| t.to_bits() == tc.to_bits())?;
            hyps.get(i).map(|h| h.1)
        });
    let op_first = op.and_then(|j| first_above(&r, dt, warm, j));
    let regime = (effective.is_none() && det.is_some()).then(|| {
        let onsets = det.as_ref().map_or(&[][..], |d| d.alarms.as_slice());
        let d = &scenario.decision;
        modes.twin_regime(
            format!(
                "{} {} = {}",
                d.rule.name(),
                if d.rule == rampguard_detect::RuleKind::Cusum {
                    "h"
                } else {
                    "J"
                },
                d.active_threshold()
            ),
            warm,
            scenario.numerics.t_end,
            onsets,
            op.map(|j| (r.as_slice(), dt, j)),
        )
    });
    RunOut {
        regime,
        onset: effective.and_then(|te| modes.regime_at(te)),
        op_first_alarm: op_first.map(|(_, t)| t),
        op_isolated: op_first.and_then(|(k, _)| isolated.get(k).copied()),
        max_pre_bound: bound.and_then(|tv| max_between(&r, dt, warm, tv)),
        hypothesis_correct,
        vh: s.impact.vehicle_hours_total,
        max_queue: s.impact.max_queue_veh,
        cons: s.conservation.relative_error,
        effective,
        max_warm: max_from(&r, dt, warm),
        max_eff: effective.and_then(|te| max_from(&r, dt, te.max(warm))),
        max_causal: det
            .as_ref()
            .and_then(|d| d.earliest_visible_s)
            .and_then(|tv| max_from(&r, dt, tv.max(warm))),
        det,
        samples,
        samples_alarmed,
        r: if effective.is_none() { r } else { Vec::new() },
        dt,
    }
}

/// `text` on one line: its trimmed lines joined with "; " (after a heading that ends in ':',
/// a space): "invalid scenario: a = 1 ...; b = 2 ...".
fn one_line(text: &str) -> String {
    let lines: Vec<&str> = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect();
    match lines.split_first() {
        Some((head, rest)) if head.ends_with(':') && !rest.is_empty() => {
            format!("{head} {}", rest.join("; "))
        }
        _ => lines.join("; "),
    }
}

pub(crate) fn base_record(
    spec: &CampaignSpec,
    c: &Case,
    attack: AttackKind,
    error: Option<String>,
) -> CaseRecord {
    let vals = spec.combo_values(c.combo);
    CaseRecord {
        index: c.index,
        axes: spec
            .axes
            .iter()
            .zip(vals)
            .map(|((k, _), v)| (k.clone(), display_value(v)))
            .collect(),
        seed_index: c.seed_index,
        seed: c.seed,
        twin: format!("{}#{}", spec.twin_combo_key(c.combo), c.seed_index),
        // one line per case: a multi-line message (an invalid scenario lists its problems
        // one per line) is joined with "; ", so that cases.csv has one row per case
        error: error.map(|e| one_line(&e)),
        attack: attack.to_string(),
        effective_s: None,
        detected: false,
        first_alarm_s: None,
        delay_s: None,
        first_causal_alarm_s: None,
        causal_delay_s: None,
        false_alarms: 0,
        twin_alarms: 0,
        twin_samples: 0,
        twin_samples_alarmed: 0,
        twin_max_r: None,
        twin_max_r_window: None,
        attacked_max_r: None,
        attacked_max_r_causal: None,
        extra_vehicle_hours: None,
        max_queue_veh: None,
        twin_max_queue_veh: None,
        ..CaseRecord::default()
    }
}

/// The records of the good lines of `dir/cases.jsonl` (none when it is absent). Bad lines are
/// left out here; [`super::jsonl::read_lines`] counts them, and the engine cuts them away
/// before resuming, so a finished directory has none.
pub fn read_records(dir: &Path) -> Result<Vec<CaseRecord>, CampaignError> {
    Ok(super::jsonl::read_lines(&dir.join("cases.jsonl"))?.records)
}

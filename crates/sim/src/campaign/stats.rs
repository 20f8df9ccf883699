//! Statistics of a campaign, pure over its records: per group, detection with Wilson intervals,
//! delays, false-alarm rates; the ROC of the threshold rule on `r` and its area.

use std::collections::BTreeMap;

use rampguard_detect::Rate;
use rampguard_schema::{
    CampaignCalibration, CampaignReport, CaseRecord, Distribution, GroupStats, OperatingPoint,
    RocPoint, SpecFile, Timings, TwinRegime,
};

use super::hourly::{Counted, hourly, onset_rows};

/// `axis=value, ...` (or `all`).
pub fn group_name(group: &[(String, String)]) -> String {
    if group.is_empty() {
        "all".into()
    } else {
        group
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Statistics of `records` (any order).
pub fn group_stats(group: Vec<(String, String)>, records: &[&CaseRecord]) -> GroupStats {
    let ok: Vec<&CaseRecord> = records
        .iter()
        .copied()
        .filter(|r| r.error.is_none())
        .collect();
    let eff: Vec<&CaseRecord> = ok
        .iter()
        .copied()
        .filter(|r| r.effective_s.is_some())
        .collect();
    let detected = eff.iter().filter(|r| r.detected).count() as u64;
    let delays: Vec<f64> = eff.iter().filter_map(|r| r.delay_s).collect();
    let cdelays: Vec<f64> = eff.iter().filter_map(|r| r.causal_delay_s).collect();
    let mut twins: BTreeMap<&str, &CaseRecord> = BTreeMap::new();
    for r in &ok {
        twins.entry(r.twin.as_str()).or_insert(r);
    }
    let twin_alarmed = twins.values().filter(|r| r.twin_alarms > 0).count() as u64;
    let (samples, hits) = twins.values().fold((0, 0), |(s, h), r| {
        (s + r.twin_samples, h + r.twin_samples_alarmed)
    });
    let early = ok.iter().filter(|r| r.false_alarms > 0).count() as u64;
    let extra: Vec<f64> = ok.iter().filter_map(|r| r.extra_vehicle_hours).collect();
    let queue: Vec<f64> = ok.iter().filter_map(|r| r.max_queue_veh).collect();
    let (_, auc) = roc_of(records);
    let mut transport: Vec<f64> = eff.iter().filter_map(|r| r.nominal_transport_s).collect();
    transport.sort_by(f64::total_cmp);
    transport.dedup_by(|a, b| (*a - *b).abs() <= 1e-9 * b.abs().max(1.0));
    let bounds: Vec<f64> = eff
        .iter()
        .filter_map(|r| Some(r.earliest_visible_s? - r.effective_s?))
        .collect();
    let causal: Vec<&CaseRecord> = eff.iter().copied().filter(|r| r.causal_detected).collect();
    let isolated = causal
        .iter()
        .filter(|r| r.hypothesis_correct == Some(true))
        .count() as u64;
    let regimes: Vec<&TwinRegime> = twins
        .values()
        .filter_map(|r| r.twin_regime.as_ref())
        .collect();
    let rule = regimes.first().map(|r| r.rule.clone()).unwrap_or_default();
    GroupStats {
        false_alarms_per_hour: hourly(&regimes, Counted::Rule, &rule),
        detection_by_onset_regime: onset_rows(&eff),
        transport_time_s: transport,
        causal_bound_s: Distribution::of(&bounds),
        causal_detection: Some(Rate::wilson(causal.len() as u64, eff.len() as u64)),
        isolation: Some(Rate::wilson(isolated, causal.len() as u64)),
        operating_point: operating_point(&eff, &twins),
        name: group_name(&group),
        group,
        cases: records.len(),
        failed: records.len() - ok.len(),
        not_effective: ok.len() - eff.len(),
        detection: Rate::wilson(detected, eff.len() as u64),
        misses: eff.len() as u64 - detected,
        delay_s: Distribution::of(&delays),
        causal_delay_s: Distribution::of(&cdelays),
        false_alarm_per_run: Rate::wilson(twin_alarmed, twins.len() as u64),
        false_alarm_per_sample: Rate::wilson(hits, samples),
        attacked_early_alarm: Rate::wilson(early, ok.len() as u64),
        extra_vehicle_hours: Distribution::of(&extra),
        max_queue_veh: Distribution::of(&queue),
        auc,
    }
}

/// The group at the operating point: the twins' per-run false alarms and the causal detections
/// at the threshold each case was judged at (`op_*` fields of the records).
fn operating_point(
    eff: &[&CaseRecord],
    twins: &BTreeMap<&str, &CaseRecord>,
) -> Option<OperatingPoint> {
    let j = eff
        .iter()
        .chain(twins.values())
        .find_map(|r| r.op_threshold)?;
    let twin_alarms = twins
        .values()
        .filter(|r| r.op_twin_alarm == Some(true))
        .count() as u64;
    let judged = twins.values().filter(|r| r.op_twin_alarm.is_some()).count() as u64;
    let detected = eff.iter().filter(|r| r.op_detected == Some(true)).count() as u64;
    let delays: Vec<f64> = eff.iter().filter_map(|r| r.op_delay_s).collect();
    let after: Vec<f64> = eff
        .iter()
        .filter_map(|r| r.op_delay_after_bound_s)
        .collect();
    let isolated = eff.iter().filter(|r| r.op_isolated == Some(true)).count() as u64;
    Some(OperatingPoint {
        far_target: f64::NAN,
        threshold: j,
        false_alarm_per_run: Rate::wilson(twin_alarms, judged),
        detection: Rate::wilson(detected, eff.len() as u64),
        isolation: Some(Rate::wilson(isolated, detected)),
        delay_s: Distribution::of(&delays),
        delay_after_bound_s: Distribution::of(&after),
        false_alarms_per_hour: {
            let regimes: Vec<&TwinRegime> = twins
                .values()
                .filter_map(|r| r.twin_regime.as_ref())
                .collect();
            hourly(
                &regimes,
                Counted::OperatingPoint,
                "threshold rule r > J at the operating point",
            )
        },
    })
}

/// Area under `(fpr, tpr)` points by trapezoids, from (0, 0) to (1, 1).
pub fn auc(points: &[(f64, f64)]) -> f64 {
    let mut p: Vec<(f64, f64)> = points.to_vec();
    p.push((0.0, 0.0));
    p.push((1.0, 1.0));
    p.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    p.windows(2)
        .map(|w| (w[1].0 - w[0].0) * 0.5 * (w[0].1 + w[1].1))
        .sum()
}

/// The ROC of the threshold rule on `r` as `J` moves over every twin maximum and attacked
/// maximum. Returns the points (decreasing `J`; each also carries the causal operating
/// characteristic's rates, [`RocPoint`]) and the AUC.
pub fn roc_of(records: &[&CaseRecord]) -> (Vec<RocPoint>, Option<f64>) {
    roc_kind(records, RocKind::Plain)
}

/// Which ROC (the causal operating characteristic is not one, and has no area).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RocKind {
    /// Twins after warm-up vs attacked runs after the effective time.
    Plain,
    /// Twins over the same window as their attacked runs (equal-length windows).
    Window,
}

/// [`roc_of`] for any [`RocKind`] (the points carry every rate; the AUC is `kind`'s).
pub fn roc_kind(records: &[&CaseRecord], kind: RocKind) -> (Vec<RocPoint>, Option<f64>) {
    let mut twins: BTreeMap<&str, f64> = BTreeMap::new();
    let mut att = Vec::new();
    let mut attc = Vec::new();
    let mut pre = Vec::new();
    let mut tww = Vec::new();
    for r in records.iter().filter(|r| r.error.is_none()) {
        if let Some(m) = r.twin_max_r {
            twins.insert(r.twin.as_str(), m);
        }
        if r.effective_s.is_some() {
            att.push(r.attacked_max_r.unwrap_or(f64::NEG_INFINITY));
            attc.push(r.attacked_max_r_causal.unwrap_or(f64::NEG_INFINITY));
            pre.push(r.attacked_max_r_pre_bound.unwrap_or(f64::NEG_INFINITY));
            tww.push(r.twin_max_r_window.unwrap_or(f64::NEG_INFINITY));
        }
    }
    let tw: Vec<f64> = twins.into_values().collect();
    if tw.is_empty() || att.is_empty() {
        return (Vec::new(), None);
    }
    // every value at which a rate steps (the pre-bound maxima too: the causal detection and the
    // early alarms step there)
    let mut js: Vec<f64> = tw
        .iter()
        .chain(&att)
        .chain(&attc)
        .chain(&pre)
        .chain(&tww)
        .copied()
        .filter(|x| x.is_finite())
        .collect();
    js.sort_by(|a, b| b.total_cmp(a));
    js.dedup();
    let above = |v: &[f64], j: f64| v.iter().filter(|&&x| x > j).count() as f64 / v.len() as f64;
    // a causal detection at J: above J after the bound and never above it before (an alarm
    // before the bound is a false alarm, and the run then counts as not detected)
    let early = |j: f64| pre.iter().filter(|&&pre| pre > j).count() as f64 / pre.len() as f64;
    let causal = |j: f64| {
        attc.iter()
            .zip(&pre)
            .filter(|&(&post, &pre)| post > j && !(pre > j))
            .count() as f64
            / attc.len() as f64
    };
    let pts: Vec<RocPoint> = js
        .iter()
        .map(|&j| RocPoint {
            threshold: j,
            fpr: above(&tw, j),
            tpr: above(&att, j),
            causal_detection: causal(j),
            early_alarm: early(j),
            fpr_window: above(&tww, j),
        })
        .collect();
    let xy: Vec<(f64, f64)> = pts
        .iter()
        .map(|p| match kind {
            RocKind::Plain => (p.fpr, p.tpr),
            RocKind::Window => (p.fpr_window, p.tpr),
        })
        .collect();
    (pts, Some(auc(&xy)))
}

/// Statistics of the records (sorted by index) of a campaign.
pub fn statistics(
    sf: &SpecFile,
    records: &[CaseRecord],
    timings: Timings,
    calibration: Vec<CampaignCalibration>,
) -> CampaignReport {
    let all: Vec<&CaseRecord> = records.iter().collect();
    let mut groups: BTreeMap<Vec<(String, String)>, Vec<&CaseRecord>> = BTreeMap::new();
    for r in records {
        let key: Vec<(String, String)> = r
            .axes
            .iter()
            .filter(|(k, _)| sf.group_by.contains(k))
            .cloned()
            .collect();
        groups.entry(key).or_default().push(r);
    }
    let (roc, auc_v) = roc_of(&all);
    let (_, auc_w) = roc_kind(&all, RocKind::Window);
    CampaignReport {
        groups: groups
            .into_iter()
            .map(|(k, v)| {
                let mut g = group_stats(k, &v);
                if let (Some(op), Some(c)) = (g.operating_point.as_mut(), calibration.first()) {
                    op.far_target = c.far_target;
                }
                g
            })
            .collect(),
        calibration,
        detector: sf.detector.clone(),
        name: sf.name.clone(),
        base: sf.base.clone(),
        seed: sf.seed,
        cases_total: sf.cases,
        cases: records.len(),
        failed: records.iter().filter(|r| r.error.is_some()).count(),
        failures: records
            .iter()
            .filter_map(|r| r.error.clone().map(|e| (r.index, e)))
            .collect(),
        group_by: sf.group_by.clone(),
        roc_rule: "threshold rule on r for every campaign: a twin alarms at J when max r > J \
                   after the warm-up; an attacked run detects when max r > J over \
                   [max(effective, warm-up), t_end]; causal operating characteristic (not a \
                   ROC): detected when max r > J from earliest_visible_s and never before it \
                   (an early alarm counts as a miss)"
            .into(),
        roc,
        auc: auc_v,
        auc_window: auc_w,
        timings,
        spec_hash: sf.spec_hash.clone(),
        version: sf.version.clone(),
        partial: false,
        bad_lines: 0,
    }
}

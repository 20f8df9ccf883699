//! A campaign's files: `spec.json` (what was run), `cases.jsonl` (one [`CaseRecord`] per line)
//! and `campaign.json` ([`CampaignReport`]: statistics per group, ROC, timings).

use rampguard_detect::{Hypothesis, PoissonRate, Rate};
use serde::{Deserialize, Serialize};

/// One case's result (a line of `cases.jsonl`, a row of `cases.csv`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CaseRecord {
    /// Case index.
    pub index: usize,
    /// Axis values (TOML text), in axis order.
    pub axes: Vec<(String, String)>,
    /// Seeds-axis index.
    pub seed_index: usize,
    /// Run seed.
    pub seed: u64,
    /// Identifies the nominal twin (seed and non-attack axes).
    pub twin: String,
    /// The error of a failed case.
    pub error: Option<String>,
    /// Attack kind of the attacked run.
    pub attack: String,
    /// First time the delivered command differed \[s\].
    pub effective_s: Option<f64>,
    /// The scenario's rule detected the attack.
    pub detected: bool,
    /// First alarm at or after the effective time \[s\].
    pub first_alarm_s: Option<f64>,
    /// Its delay \[s\].
    pub delay_s: Option<f64>,
    /// First alarm after `earliest_visible_s` \[s\].
    pub first_causal_alarm_s: Option<f64>,
    /// `first_causal_alarm_s - effective_s` \[s\].
    pub causal_delay_s: Option<f64>,
    /// Alarms of the attacked run after warm-up and before the effective time.
    pub false_alarms: usize,
    /// Alarms of the twin after warm-up.
    pub twin_alarms: usize,
    /// Output samples of the twin after warm-up.
    pub twin_samples: u64,
    /// Of those, samples at which the rule decided "attack".
    pub twin_samples_alarmed: u64,
    /// Max of `r` after warm-up in the twin (ROC).
    pub twin_max_r: Option<f64>,
    /// Max of `r` over the attacked run's window `[max(effective, warm-up), t_end]` in the
    /// twin (window-matched ROC).
    pub twin_max_r_window: Option<f64>,
    /// Max of `r` over `[max(effective, warm-up), t_end]` in the attacked run (ROC).
    pub attacked_max_r: Option<f64>,
    /// Max of `r` over `[max(earliest_visible, warm-up), t_end]` (the causal operating
    /// characteristic).
    pub attacked_max_r_causal: Option<f64>,
    /// Attacked minus twin total vehicle-hours.
    pub extra_vehicle_hours: Option<f64>,
    /// Largest ramp queue of the attacked run \[veh\].
    pub max_queue_veh: Option<f64>,
    /// Largest ramp queue of the twin \[veh\].
    pub twin_max_queue_veh: Option<f64>,
    /// Larger relative conservation error of the two runs.
    pub conservation_error: Option<f64>,
    /// The causal bound: the first time a sensor's noise-free reading departed from the twin's by
    /// more than 0.1 % \[s\].
    #[serde(default)]
    pub earliest_visible_s: Option<f64>,
    /// `x_s/v*` of the scheduled mode at the effective time (a reference) \[s\].
    #[serde(default)]
    pub nominal_transport_s: Option<f64>,
    /// Max of `r` over `[warm-up, earliest_visible_s)` in the attacked run: at a threshold below
    /// it, the attacked run alarms before the attack could be seen (a false alarm).
    #[serde(default)]
    pub attacked_max_r_pre_bound: Option<f64>,
    /// Alarms of the attacked run (scenario's rule) after warm-up and before the bound.
    #[serde(default)]
    pub alarms_before_bound: usize,
    /// The scenario's rule detected the attack causally: a first alarm at or after the bound and
    /// none after warm-up before it.
    #[serde(default)]
    pub causal_detected: bool,
    /// The generator's most likely component at the first causal alarm.
    #[serde(default)]
    pub hypothesis: Option<Hypothesis>,
    /// Whether that names the law the meter applied then.
    #[serde(default)]
    pub hypothesis_correct: Option<bool>,
    /// The attacked run's diagnosis (`attack` / `sensor_fault` / `none`; a run counts as
    /// detected only with `attack`, which every alarm is).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diagnosis: Option<rampguard_detect::Diagnosis>,
    /// The sensors the attacked run's detector isolated.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub faulty_sensors: Vec<usize>,
    /// The nominal twin's diagnosis.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub twin_diagnosis: Option<rampguard_detect::Diagnosis>,
    /// The operating point's threshold `J` on `r` (its twin shape's).
    #[serde(default)]
    pub op_threshold: Option<f64>,
    /// At the campaign's calibrated operating point: detected causally.
    #[serde(default)]
    pub op_detected: Option<bool>,
    /// At the operating point: the first alarm minus the effective time \[s\].
    #[serde(default)]
    pub op_delay_s: Option<f64>,
    /// At the operating point: the first alarm minus the causal bound \[s\].
    #[serde(default)]
    pub op_delay_after_bound_s: Option<f64>,
    /// At the operating point, whether the hypothesis named at the first causal alarm is the
    /// law the meter applied then (isolation; `None` when not detected there).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub op_isolated: Option<bool>,
    /// At the operating point: the twin alarmed after warm-up.
    #[serde(default)]
    pub op_twin_alarm: Option<bool>,
    /// The twin's armed operation by regime and its alarm episodes (false alarms per hour).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub twin_regime: Option<TwinRegime>,
    /// The supervisor's mode at the attack's effective time (the regime at the onset).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub onset_mode: Option<u32>,
    /// Time since the supervisor's last switch (or the start) at the effective time \[s\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub onset_since_switch_s: Option<f64>,
    /// Wall time of the case (not deterministic) \[s\].
    pub wall_s: f64,
    /// The spec hash of the campaign that wrote the line (see [`SpecFile::spec_hash`]; absent
    /// in lines of older versions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spec_hash: Option<String>,
    /// The code version that wrote the line (crate version `+` git commit, or `+unknown`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub version: Option<String>,
}

/// One alarm episode of a nominal twin: alarms (onsets) each within
/// [`TwinRegime::episode_gap_s`] of the previous one form one episode, counted once.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AlarmEpisode {
    /// Its first alarm \[s\].
    pub t_s: f64,
    /// Its last alarm onset \[s\].
    pub last_s: f64,
    /// Alarm onsets in it.
    pub alarms: u32,
    /// The supervisor's mode at its first alarm.
    pub mode: u32,
    /// Time since the supervisor's last switch (or the start) at its first alarm \[s\].
    pub since_switch_s: f64,
}

/// A nominal twin's armed operation (after the warm-up, to `t_end`) split by regime, and its
/// alarm episodes: the exposure and the events of false alarms per hour.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TwinRegime {
    /// The scenario's rule and threshold (`threshold J = 276.06`).
    #[serde(default)]
    pub rule: String,
    /// Armed time, `t_end - warm-up` \[s\].
    pub armed_s: f64,
    /// Armed time per supervisor mode `(mode, seconds)`, in mode order.
    pub mode_s: Vec<(u32, f64)>,
    /// Armed time per time-since-switch bin ([`SINCE_SWITCH_BINS`]) \[s\].
    pub since_switch_s: Vec<f64>,
    /// Onsets closer than this join one episode \[s\].
    pub episode_gap_s: f64,
    /// Episodes of the scenario's rule (its alarms after the warm-up).
    pub episodes: Vec<AlarmEpisode>,
    /// Episodes of the threshold rule `r > J` at the operating point's `J` (absent without
    /// one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub op_episodes: Option<Vec<AlarmEpisode>>,
    /// Episodes beyond the first [`MAX_EPISODES`] of each list are counted here, not listed:
    /// `(rule, operating point)`.
    #[serde(default)]
    pub episodes_unlisted: (u64, u64),
}

/// Most episodes listed per twin and rule (the rest are counted in
/// [`TwinRegime::episodes_unlisted`], so a pathological twin cannot grow `cases.jsonl` without
/// bound).
pub const MAX_EPISODES: usize = 500;

/// The time-since-switch bins of the regime split: `(name, from, to)` \[s\].
pub const SINCE_SWITCH_BINS: [(&str, f64, f64); 3] = [
    ("since_switch<60s", 0.0, 60.0),
    ("since_switch 60-300s", 60.0, 300.0),
    ("since_switch>300s", 300.0, f64::INFINITY),
];

/// False alarms per hour of armed operation in one regime.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RegimeRate {
    /// The regime: `mode=ID` or a [`SINCE_SWITCH_BINS`] name.
    pub regime: String,
    /// Episodes per hour spent in that regime, exact Poisson 95 %.
    pub rate: PoissonRate,
}

/// False alarms per hour of armed operation of a group's distinct nominal twins: alarm episodes
/// (not samples) over the armed hours, overall and per regime (an episode belongs to the regime
/// at its first alarm; the exposure is the time spent in the regime).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HourlyFalseAlarms {
    /// The rule counted: the scenario's (`rule`) or the operating point's threshold on `r`.
    pub rule: String,
    /// Distinct twins.
    pub twins: u64,
    /// Onsets closer than this join one episode \[s\].
    pub episode_gap_s: f64,
    /// Every regime.
    pub all: PoissonRate,
    /// Per supervisor mode.
    pub by_mode: Vec<RegimeRate>,
    /// Per time since the last switch.
    pub by_since_switch: Vec<RegimeRate>,
}

/// Detection of the attacks whose onset fell in one regime.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OnsetRegimeRow {
    /// `mode=ID` or a [`SINCE_SWITCH_BINS`] name.
    pub regime: String,
    /// Effective attacks with their onset in it.
    pub cases: u64,
    /// Causal detection by the scenario's rule (Wilson 95 %).
    pub causal_detection: Rate,
    /// First causal alarm minus the causal bound (scenario's rule) \[s\].
    pub delay_after_bound_s: Option<Distribution>,
    /// Causal detection at the operating point (absent without one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub op_detection: Option<Rate>,
    /// At the operating point: first alarm minus the causal bound \[s\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub op_delay_after_bound_s: Option<Distribution>,
}

/// Timings of one invocation.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Timings {
    /// Cases run (each with its twin).
    pub cases: usize,
    /// Simulations built (twins + attacked runs; a fork counts as one).
    pub simulations: usize,
    /// Wall time of running the cases \[s\].
    pub wall_s: f64,
    /// `cases / wall_s`.
    pub cases_per_second: f64,
    /// Threads.
    pub threads: usize,
    /// Calibration twins simulated by this invocation.
    #[serde(default)]
    pub calibration_simulated: usize,
    /// Calibration twins whose result came from the calibration cache instead.
    #[serde(default)]
    pub calibration_cached: usize,
}

/// The `spec.json` written next to the cases (what `merge` needs).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SpecFile {
    /// Campaign name.
    pub name: String,
    /// Base.
    pub base: String,
    /// Campaign seed.
    pub seed: u64,
    /// Cases in the whole campaign.
    pub cases: usize,
    /// Axis names.
    pub axes: Vec<String>,
    /// Group-by axes.
    pub group_by: Vec<String>,
    /// The base scenario's residual generator.
    #[serde(default)]
    pub detector: String,
    /// Hash (FNV-1a 64, hex) of [`SpecFile::resolved`] and [`SpecFile::version`]: equal hashes,
    /// same cases with the same code (absent in directories of older versions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spec_hash: Option<String>,
    /// The code version (crate version `+` git commit, or `+unknown`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub version: Option<String>,
    /// Everything the cases depend on, as canonical JSON: the base scenario with every override
    /// and calibration applied (its `seed` and `name` the campaign's), `runs` or `seeds`, the
    /// axes with their values, `sample`, `group_by`, `calibration_runs`, `far`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resolved: Option<serde_json::Value>,
    /// The shard `(i, n)` of the directory (absent: the whole campaign). Not in the hash.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<(usize, usize)>,
    /// The last invocation stopped at `--limit` before the shard's last case. Not in the hash.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub limited: bool,
}

/// Min, quantiles (linear interpolation between order statistics), max and mean.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Distribution {
    /// Number of values.
    pub n: usize,
    /// Smallest.
    pub min: f64,
    /// 10 % quantile.
    pub p10: f64,
    /// Median.
    pub p50: f64,
    /// 90 % quantile.
    pub p90: f64,
    /// Largest.
    pub max: f64,
    /// Mean.
    pub mean: f64,
}

/// The `q` quantile of sorted `v` (`(n - 1) q` interpolated, R type 7).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * q;
    let lo = h.floor() as usize;
    let hi = h.ceil() as usize;
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

impl Distribution {
    /// The distribution of `values` (None when empty).
    pub fn of(values: &[f64]) -> Option<Self> {
        if values.is_empty() {
            return None;
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        Some(Self {
            n: v.len(),
            min: v[0],
            p10: quantile(&v, 0.1),
            p50: quantile(&v, 0.5),
            p90: quantile(&v, 0.9),
            max: v[v.len() - 1],
            mean: v.iter().sum::<f64>() / v.len() as f64,
        })
    }
}

/// Statistics of one group of cases: the causal figures first (an alarm before the causal bound
/// is a false alarm, the run then not detected), then the false alarms and the operating point,
/// then the paper's view, kept for comparison (the first alarm at or after the effective time,
/// earlier alarms ignored), then the traffic impact.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroupStats {
    /// The group's name: `axis=value` pairs joined by ", " (`all` without `group_by`); the same
    /// text as the `group` column of `cases.csv`.
    pub name: String,
    /// The group's axis values.
    pub group: Vec<(String, String)>,
    /// Cases.
    pub cases: usize,
    /// Failed cases (excluded from everything below).
    pub failed: usize,
    /// Cases whose attack never changed the command (excluded from detection).
    pub not_effective: usize,
    /// Causal detections (scenario's rule) among the effective attacks: a first alarm at or
    /// after the causal bound and none after the warm-up before it.
    #[serde(default)]
    pub causal_detection: Option<Rate>,
    /// Delays of the first causal alarm after the effective time \[s\].
    pub causal_delay_s: Option<Distribution>,
    /// The measured causal bound after the effective time, `earliest_visible_s - effective_s`
    /// \[s\].
    #[serde(default)]
    pub causal_bound_s: Option<Distribution>,
    /// Causally detected runs whose hypothesis names the applied law.
    #[serde(default)]
    pub isolation: Option<Rate>,
    /// Distinct `x_s/v*` references of the group's cases \[s\] (the L/v* column for outlet-only
    /// sensing).
    #[serde(default)]
    pub transport_time_s: Vec<f64>,
    /// Per run: distinct twins with any alarm after warm-up.
    pub false_alarm_per_run: Rate,
    /// Per output sample after warm-up in the twins (samples autocorrelated: the interval is
    /// optimistic).
    pub false_alarm_per_sample: Rate,
    /// The group at the campaign's calibrated operating point.
    #[serde(default)]
    pub operating_point: Option<OperatingPoint>,
    /// The paper's view: detected attacks (scenario's rule) among the effective ones, Wilson
    /// 95 %, counting the first alarm at or after the effective time (an alarm before the causal
    /// bound counts as a detection here).
    pub detection: Rate,
    /// The paper's view: missed attacks.
    pub misses: u64,
    /// The paper's view: detection delays after the effective time \[s\].
    pub delay_s: Option<Distribution>,
    /// Attacked runs with an alarm before the effective time.
    pub attacked_early_alarm: Rate,
    /// The paper's view: AUC of this group's ROC (threshold rule on r, any alarm after the
    /// effective time a detection).
    pub auc: Option<f64>,
    /// False alarms per hour of the scenario's rule (absent when no twin recorded its regime).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub false_alarms_per_hour: Option<HourlyFalseAlarms>,
    /// Detection grouped by the regime at the attack's onset (supervisor's mode, and time
    /// since its last switch).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub detection_by_onset_regime: Vec<OnsetRegimeRow>,
    /// Extra vehicle-hours of the attack over the twin.
    pub extra_vehicle_hours: Option<Distribution>,
    /// Largest ramp queue of the attacked runs \[veh\].
    pub max_queue_veh: Option<Distribution>,
}

/// Detection at a threshold calibrated on held-out nominal twins for a per-run false-alarm
/// rate (threshold rule on `r`; an alarm before the causal bound counts as a false alarm and the
/// run as not detected).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OperatingPoint {
    /// The target per-run false-alarm rate.
    pub far_target: f64,
    /// The threshold `J` on `r`.
    pub threshold: f64,
    /// Per-run false-alarm rate of the evaluated twins at `J` (Wilson 95 %).
    pub false_alarm_per_run: Rate,
    /// Causal detections among the effective attacks at `J` (Wilson 95 %).
    pub detection: Rate,
    /// Among those detections, the share whose hypothesis at the first causal alarm names the
    /// law the meter applied (Wilson 95 %).
    #[serde(default)]
    pub isolation: Option<Rate>,
    /// First alarm minus the effective time \[s\].
    pub delay_s: Option<Distribution>,
    /// First alarm minus the causal bound \[s\].
    pub delay_after_bound_s: Option<Distribution>,
    /// False alarms per hour of the evaluated twins at `J` (threshold rule on `r`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub false_alarms_per_hour: Option<HourlyFalseAlarms>,
}

/// The held-out calibration of a campaign's operating point, for one twin shape (the
/// non-attack axis values).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignCalibration {
    /// The twin shape (`axis=value;...` of the non-attack axes; empty without axes).
    pub shape: String,
    /// Nominal twins used (seeds disjoint from the evaluated ones).
    pub runs: usize,
    /// The first few of their seeds (the rest follow from the campaign seed).
    pub seeds: Vec<u64>,
    /// Target per-run false-alarm rate.
    pub far_target: f64,
    /// The threshold `J` on `r`: the smallest whose per-run rate on the calibration twins is at
    /// most the target.
    pub threshold: f64,
    /// The calibration twins' per-run rate at `J` (Wilson 95 %).
    pub false_alarm_per_run: Rate,
}

/// The rates at one threshold `J` of the threshold rule on `r`: a point of the ROC
/// (`fpr`, `tpr`), of the window-matched ROC (`fpr_window`, `tpr`) and of the causal operating
/// characteristic (`fpr`, `causal_detection`).
///
/// The causal operating characteristic is not a ROC: an attacked run counts as detected only
/// when `r` crosses `J` after the causal bound and never before it, so an alarm before the bound
/// (`early_alarm`) is counted as a miss. As `J` falls, more attacked runs alarm early and
/// `causal_detection` falls while `fpr` rises; the curve need not be monotone and its area is
/// no AUC (none is computed).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RocPoint {
    /// Threshold `J` on `r` (alarm: `r > J`).
    pub threshold: f64,
    /// Per-run false-alarm rate of the twins.
    pub fpr: f64,
    /// Detection rate of the attacked runs (an alarm after the effective time).
    pub tpr: f64,
    /// Share of the attacked runs detected causally: `r > J` after `earliest_visible_s`, never
    /// before it (`tpr_causal` in files written before the rename; read as this).
    #[serde(alias = "tpr_causal")]
    pub causal_detection: f64,
    /// Share of the attacked runs with `r > J` after the warm-up and before
    /// `earliest_visible_s`: alarms no sensor could have caused, counted as misses by
    /// `causal_detection`.
    #[serde(default)]
    pub early_alarm: f64,
    /// False-alarm rate of the twins over their attacked runs' windows (window-matched ROC).
    pub fpr_window: f64,
}

/// `campaign.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignReport {
    /// Campaign name.
    pub name: String,
    /// Base scenario.
    pub base: String,
    /// Campaign seed.
    pub seed: u64,
    /// Cases in the campaign.
    pub cases_total: usize,
    /// Cases with a record.
    pub cases: usize,
    /// Failed cases.
    pub failed: usize,
    /// The errors of the failed cases (index, message).
    pub failures: Vec<(usize, String)>,
    /// Group-by axes.
    pub group_by: Vec<String>,
    /// Statistics per group.
    pub groups: Vec<GroupStats>,
    /// What the ROC and the causal operating characteristic mean.
    pub roc_rule: String,
    /// Area of the window-matched ROC (each twin over its attacked run's window: equal-length
    /// windows, so a detector that does not react scores 0.5).
    pub auc_window: Option<f64>,
    /// The paper's view: the area of the ROC that counts any alarm after the effective time.
    pub auc: Option<f64>,
    /// ROC points over the whole campaign.
    pub roc: Vec<RocPoint>,
    /// The held-out calibration of the operating point, per twin shape.
    #[serde(default)]
    pub calibration: Vec<CampaignCalibration>,
    /// The residual generator of the base scenario.
    #[serde(default)]
    pub detector: String,
    /// Timings (of the invocations that ran the cases).
    pub timings: Timings,
    /// The campaign's spec hash (provenance: changes with the code version).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spec_hash: Option<String>,
    /// The code version (provenance).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub version: Option<String>,
    /// A merge of some of the shards only (`merge --partial`): not every case has a record.
    #[serde(default)]
    pub partial: bool,
    /// Unreadable lines of `cases.jsonl` (truncated, corrupt, invalid UTF-8) cut away by this
    /// invocation.
    #[serde(default)]
    pub bad_lines: usize,
}

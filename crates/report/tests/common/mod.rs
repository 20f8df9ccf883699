//! Shared helpers for the report tests: synthetic run, campaign and design directories built
//! from the output contract's own types (`rampguard_schema`, `rampguard_design`) and
//! serialized as the simulation writes them, so the fixtures cannot drift from the contract;
//! and small parsers for the files that come out.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rampguard_attack::AttackKind;
use rampguard_design::{
    ComplexValue, DesignInputs, DesignReport, Indices, LocusPoint, ModeEntry, Verdict,
};
use rampguard_detect::{PoissonRate, Rate};
use rampguard_model::{FeedbackSign, ModeConstants, Quantity, samples};
use rampguard_schema::{
    AttackSummary, CampaignCalibration, CampaignReport, Conservation, DetectionSummary,
    Distribution, Draws, GroupStats, HourlyFalseAlarms, Impact, ModeSummary, NumericsSummary,
    OnsetRegimeRow, OperatingPoint, RegimeRate, RocPoint, SensorSummary, Summary, SwitchSummary,
    Timings, UncertaintySummary,
};

pub const L: f64 = 1000.0;
pub const T_END: usize = 400;
pub const T_MODE: f64 = 150.0; // alpha 2 -> 1 (rain)
pub const T_EFF: f64 = 150.0; // DoS effective: sigma_applied stays 2
pub const T_SWITCH: f64 = 185.0; // supervisor commands 1
pub const J: f64 = 0.04;
/// The causal bound the synthetic run "measured" against its twin [s].
pub const T_BOUND: f64 = 290.0;
/// `x_s/v*` of mode 1 (the scheduled mode at the effective time) for the outlet sensor [s].
pub const T_TRANSPORT: f64 = L / 6.0;
/// The paper's first alarm (before the bound: not causal) and the first causal alarm [s].
pub const T_FIRST_ALARM: f64 = 200.0;
pub const T_CAUSAL_ALARM: f64 = 322.0;

/// A fresh, unique directory under the system temp dir, removed with everything in it when the
/// guard is dropped (a failing test's directory goes too: the assertion message names what to
/// look at).
pub struct ScratchDir(PathBuf);

impl std::ops::Deref for ScratchDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for ScratchDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for ScratchDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A fresh, unique directory under the system temp dir ([`ScratchDir`]).
pub fn fresh_dir(tag: &str) -> ScratchDir {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    let d = std::env::temp_dir().join(format!(
        "rampguard-report-{tag}-{}-{nanos}",
        std::process::id()
    ));
    std::fs::create_dir_all(&d).unwrap();
    ScratchDir(d)
}

/// The constants of paper mode `id` (1: v* = 6, 2: v* = 7, 3: v* = 8 m/s) at the nominal v_f.
pub fn constants(id: u32) -> ModeConstants {
    let seg = samples::paper_segment();
    samples::paper_modes()[id as usize - 1]
        .constants(&seg, 0.0)
        .unwrap()
}

/// A `units` map for the fields the run page shows (the simulation writes one for every field).
pub fn units() -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    for (unit, paths) in [
        ("m", &["numerics.dx", "sensors[].position_m"][..]),
        (
            "s",
            &[
                "numerics.dt",
                "attack.onset_s",
                "attack.effective_s",
                "detection.warmup_s",
                "detection.first_alarm_s",
                "detection.delay_s",
                "detection.earliest_visible_s",
                "detection.first_causal_alarm_s",
                "detection.nominal_transport_s",
                "detection.causal_delay_s",
                "supervisor_switches[].t",
            ][..],
        ),
        ("m/s", &["modes[].v_f", "modes[].v_star"][..]),
        ("veh/m", &["modes[].rho_star"][..]),
        ("veh/s", &["modes[].q_star", "detection.threshold"][..]),
        (
            "veh",
            &[
                "conservation.inflow",
                "conservation.outflow",
                "impact.max_queue_veh",
            ][..],
        ),
        ("1", &["numerics.cfl", "conservation.relative_error"][..]),
    ] {
        for p in paths {
            m.insert((*p).to_string(), unit.to_string());
        }
    }
    m
}

/// The synthetic run's summary: a DoS effective at `T_EFF`, the causal bound measured at
/// `T_BOUND`, a first alarm at `T_FIRST_ALARM` (before the bound: a false alarm that the
/// paper's reading counts as a detection) and the first causal alarm at `T_CAUSAL_ALARM`.
pub fn summary_value(detection: bool) -> Summary {
    let mode = |id: u32, k: f64, k_crit: f64| ModeSummary {
        id,
        constants: constants(id),
        k,
        k_crit: Some(k_crit),
    };
    Summary {
        scenario: "dos-synthetic".into(),
        seed: 42,
        numerics: NumericsSummary {
            dx: 20.0,
            dt: 0.5,
            order: 2,
            cfl: 0.8,
            steps: 800,
            substepped_steps: 0,
            substeps: 0,
        },
        modes: vec![mode(1, 1.8, 3.88), mode(2, 1.64, 2.66)],
        uncertainty: UncertaintySummary {
            enabled: true,
            draws: Draws {
                rng: "ChaCha8Rng".into(),
                seed: 42,
                mainline_phase: Some(1.0),
                v_f_offsets: vec![0.5, -0.25],
                forcing_phase: None,
            },
        },
        conservation: Conservation {
            vehicles_start: 120.0,
            vehicles_end: 131.5,
            inflow: 340.2,
            demanded: 345.0,
            outflow: 328.7,
            queue_start: 0.0,
            queue_end: 0.0,
            source: 0.0,
            relative_error: 3.1e-15,
        },
        attack: AttackSummary {
            kind: AttackKind::Dos,
            onset_s: Some(140.0),
            effective_s: Some(T_EFF),
        },
        detection: detection.then(|| DetectionSummary {
            rule: "persistence(3)".into(),
            diagnosis: rampguard_schema::Diagnosis::Attack,
            faulty_sensors: Vec::new(),
            sensor_faults: Vec::new(),
            threshold: J,
            warmup_s: 60.0,
            first_alarm_s: Some(T_FIRST_ALARM),
            delay_s: Some(T_FIRST_ALARM - T_EFF),
            detected: true,
            alarms_before_effective: 0,
            alarms: vec![T_FIRST_ALARM, T_CAUSAL_ALARM, 330.0],
            earliest_visible_s: Some(T_BOUND),
            first_causal_alarm_s: Some(T_CAUSAL_ALARM),
            detector: "backstepping".into(),
            causal_bound: "measured".into(),
            nominal_transport_s: Some(T_TRANSPORT),
            causal_delay_s: Some(T_CAUSAL_ALARM - T_EFF),
            alarms_before_bound: 1,
            hypothesis: Some(rampguard_detect::Hypothesis::Mode(2)),
        }),
        impact: Impact {
            vehicle_hours_road: 10.5,
            vehicle_hours_queue: 0.4,
            vehicle_hours_total: 10.9,
            max_queue_veh: 5.0,
            min_spacing_last_cell_m: 5.8,
            vehicles_out: 328.7,
        },
        supervisor_switches: vec![SwitchSummary {
            t: T_SWITCH,
            from: 2,
            to: 1,
        }],
        fallback_steps: 0,
        source_limited_steps: 0,
        warnings: vec!["synthetic data: <not> from a simulation & only for tests".into()],
        defaulted_sections: Vec::new(),
        sensors: vec![SensorSummary {
            position_m: L,
            measures: vec![Quantity::Flow],
            noise_level: 0.02,
            stream: None,
            columns: vec!["flow_1000m".into()],
        }],
        units: units(),
        version: "rampguard test".into(),
        model: None,
        plant: None,
        meter: None,
    }
}

/// `summary.json` as the simulation writes it.
pub fn summary(detection: bool) -> String {
    serde_json::to_string_pretty(&summary_value(detection)).unwrap() + "\n"
}

pub fn timeseries(detection: bool) -> String {
    let mut s =
        String::from("t,alpha,sigma,sigma_applied,q_s,u_nominal,u_applied,q_in,y,y_meas,queue");
    if detection {
        s.push_str(",r,r_stat,zeta_1,zeta_2,best_detector,alarm");
    }
    s.push('\n');
    let t_vis = T_EFF + L / 6.0;
    for i in 0..=T_END {
        let t = i as f64;
        let alpha = if t < T_MODE { 2 } else { 1 };
        let sigma = if t < T_SWITCH { 2 } else { 1 };
        let sigma_applied = if t < T_EFF { sigma } else { 2 };
        let q_s = 0.6;
        let u_nom = if sigma == 2 { 0.24 } else { 0.12 } + 0.01 * (t / 30.0).sin();
        let u_app = if sigma_applied == 2 { 0.24 } else { 0.12 } + 0.01 * (t / 30.0).sin();
        let q_in = q_s + u_app;
        let y = 0.84 + 0.05 * ((t - T_MODE) / 40.0).tanh().max(0.0);
        let noise = 0.01 * ((t * 12.9898).sin() * 43758.5453).fract();
        let queue = 3.0 + 2.0 * (t / 50.0).sin().abs();
        write!(
            s,
            "{t},{alpha},{sigma},{sigma_applied},{q_s},{u_nom},{u_app},{q_in},{y},{},{queue}",
            y + noise
        )
        .unwrap();
        if detection {
            let z1 = 0.005 * (t / 7.0).sin() + if t > t_vis { 0.002 * (t - t_vis) } else { 0.0 };
            let z2 =
                0.08 + 0.01 * (t / 11.0).cos() + if t > t_vis { 0.001 * (t - t_vis) } else { 0.0 };
            let r = z1.abs().min(z2.abs());
            let r_stat = if t > t_vis { r * 1.1 } else { r * 0.9 };
            let best = if z1.abs() <= z2.abs() { 1 } else { 2 };
            let alarm = i32::from(r_stat > J);
            write!(s, ",{r},{r_stat},{z1},{z2},{best},{alarm}").unwrap();
        }
        s.push('\n');
    }
    s
}

/// The nonlinear bank's threshold in the synthetic nonlinear run (a log-likelihood ratio).
pub const J_GLR: f64 = 276.0;

/// The synthetic run's GLR statistic at `t`: below 2 before the causal bound (a CUSUM that keeps
/// restarting at 0), then growing by orders of magnitude (2e4 at the end), as the nonlinear bank's
/// does under an FDI it sees; `(r, S_mode1, S_mode2)`.
pub fn glr_at(t: f64) -> (f64, f64, f64) {
    let pre = (1.8 * (t / 9.0).sin()).max(0.0);
    if t < T_BOUND {
        (pre, pre, 0.5 * pre)
    } else {
        let grow = 10f64.powf(4.3 * ((t - T_BOUND) / (T_END as f64 - T_BOUND)).sqrt());
        (grow, 0.1 * grow, grow)
    }
}

/// A run of the nonlinear detector with the threshold rule: the summary names the detector
/// `nonlinear`, the threshold is `J_GLR`, the components are `llr_mode1`, `llr_mode2`,
/// `llr_previous`, and `r_stat` equals `r`.
pub fn write_nonlinear_run(dir: &Path) {
    let mut s = summary_value(true);
    let d = s.detection.as_mut().unwrap();
    d.detector = "nonlinear".into();
    d.rule = "threshold".into();
    d.threshold = J_GLR;
    std::fs::write(
        dir.join("summary.json"),
        serde_json::to_string_pretty(&s).unwrap(),
    )
    .unwrap();
    let base = timeseries(false);
    let mut lines = base.lines();
    let mut ts = String::new();
    writeln!(
        ts,
        "{},r,r_stat,llr_mode1,llr_mode2,llr_previous,best_detector,alarm",
        lines.next().unwrap()
    )
    .unwrap();
    for (i, line) in lines.enumerate() {
        let (r, s1, s2) = glr_at(i as f64);
        let best = if s1 >= s2 { 0 } else { 1 };
        let alarm = i32::from(r > J_GLR);
        writeln!(ts, "{line},{r},{r},{s1},{s2},0,{best},{alarm}").unwrap();
    }
    std::fs::write(dir.join("timeseries.csv"), ts).unwrap();
}

pub fn fields() -> String {
    let mut s = String::from("t,x,rho,q,v\n");
    for it in 0..=(T_END / 2) {
        let t = 2.0 * it as f64;
        for ix in 0..=50 {
            let x = 20.0 * ix as f64;
            // A congestion wave entering at x = 0 after the attack, travelling downstream.
            let front = (t - T_EFF) * 6.0;
            let bump = if t > T_EFF && x < front {
                0.04 * (-(x / 400.0)).exp()
            } else {
                0.0
            };
            let rho = 0.12 + bump + 0.003 * (x / 130.0 + t / 45.0).sin();
            let v = 28.0 * (1.0 - rho / 0.16) + 0.5;
            writeln!(s, "{t},{x},{rho},{},{v}", rho * v).unwrap();
        }
    }
    s
}

pub fn write_run(dir: &Path, detection: bool, with_fields: bool) {
    std::fs::write(dir.join("summary.json"), summary(detection)).unwrap();
    std::fs::write(dir.join("timeseries.csv"), timeseries(detection)).unwrap();
    if with_fields {
        std::fs::write(dir.join("fields.csv"), fields()).unwrap();
    }
}

pub fn png_size(bytes: &[u8]) -> Option<(u32, u32)> {
    const MAGIC: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];
    if bytes.len() < 24 || bytes[..8] != MAGIC || &bytes[12..16] != b"IHDR" {
        return None;
    }
    let w = u32::from_be_bytes(bytes[16..20].try_into().ok()?);
    let h = u32::from_be_bytes(bytes[20..24].try_into().ok()?);
    Some((w, h))
}

pub fn img_srcs(html: &str) -> Vec<String> {
    html.match_indices("<img src=\"")
        .map(|(i, m)| {
            let rest = &html[i + m.len()..];
            rest[..rest.find('"').unwrap()].to_string()
        })
        .collect()
}

/// Every `<polyline ... points="...">` with its stroke colour and parsed points.
pub fn polylines(svg: &str) -> Vec<(String, Vec<(f64, f64)>)> {
    let attr = |tag: &str, name: &str| -> Option<String> {
        let key = format!(" {name}=\"");
        let i = tag.find(&key)? + key.len();
        Some(tag[i..i + tag[i..].find('"')?].to_string())
    };
    svg.match_indices("<polyline")
        .filter_map(|(i, _)| {
            let tag = &svg[i..i + svg[i..].find("/>")?];
            let stroke = attr(tag, "stroke")?;
            let pts = attr(tag, "points")?
                .split_whitespace()
                .filter_map(|p| {
                    let (x, y) = p.split_once(',')?;
                    Some((x.parse().ok()?, y.parse().ok()?))
                })
                .collect();
            Some((stroke, pts))
        })
        .collect()
}

/// Every `<tag ...>` element's attributes `names` (in order), for elements that have them all.
pub fn elements(svg: &str, tag: &str, names: &[&str]) -> Vec<Vec<String>> {
    let open = format!("<{tag} ");
    svg.match_indices(&open)
        .filter_map(|(i, _)| {
            let el = &svg[i..i + svg[i..].find('>')?];
            names
                .iter()
                .map(|name| {
                    let key = format!(" {name}=\"");
                    let j = el.find(&key)? + key.len();
                    Some(el[j..j + el[j..].find('"')?].to_string())
                })
                .collect()
        })
        .collect()
}

/// Every `<polygon>` with its fill colour and parsed points.
pub fn polygons(svg: &str) -> Vec<(String, Vec<(f64, f64)>)> {
    elements(svg, "polygon", &["fill", "points"])
        .into_iter()
        .map(|a| {
            let pts = a[1]
                .split_whitespace()
                .filter_map(|p| {
                    let (x, y) = p.split_once(',')?;
                    Some((x.parse().ok()?, y.parse().ok()?))
                })
                .collect();
            (a[0].clone(), pts)
        })
        .collect()
}

/// Every `<rect>` with its fill colour and `(x, y, width, height)`.
pub fn rects(svg: &str) -> Vec<(String, [f64; 4])> {
    elements(svg, "rect", &["fill", "x", "y", "width", "height"])
        .into_iter()
        .filter_map(|a| {
            let n = |i: usize| a[i].parse::<f64>().ok();
            Some((a[0].clone(), [n(1)?, n(2)?, n(3)?, n(4)?]))
        })
        .collect()
}

/// Groups of the synthetic campaign: (name, cases, detected, delay centre [s], L/v* [s]).
pub const GROUPS: [(&str, usize, usize, f64, Option<f64>); 3] = [
    ("dos-rain", 40, 36, 210.0, Some(1000.0 / 6.0)),
    ("fdi-ramp", 40, 31, 120.0, Some(1000.0 / 7.0)),
    ("no-attack", 30, 0, 0.0, None),
];

/// A distribution around `centre`, skewed to the right.
pub fn spread(n: usize, centre: f64) -> Distribution {
    Distribution {
        n,
        min: centre - 40.0,
        p10: centre - 25.0,
        p50: centre,
        p90: centre + 30.0,
        max: centre + 55.0,
        mean: centre + 3.0,
    }
}

/// The synthetic groups: the attacked ones effective in every case, the no-attack group never;
/// only `dos-rain` has an operating point (the others show a dash).
pub fn group_stats() -> Vec<GroupStats> {
    GROUPS
        .iter()
        .enumerate()
        .map(|(i, &(name, cases, det, centre, tt))| {
            let eff = if tt.is_some() { cases } else { 0 };
            let causal = det.saturating_sub(4);
            GroupStats {
                name: name.into(),
                group: vec![("attack".into(), name.into())],
                cases,
                failed: 0,
                not_effective: cases - eff,
                detection: Rate::wilson(det as u64, eff as u64),
                misses: (eff - det) as u64,
                delay_s: (det > 0).then(|| spread(det, centre)),
                causal_delay_s: (det > 0).then(|| spread(causal, centre + 20.0)),
                false_alarm_per_run: Rate::wilson([2, 3, 4][i], cases as u64),
                false_alarm_per_sample: Rate::wilson(12, 40_000),
                attacked_early_alarm: Rate::wilson(1, cases as u64),
                extra_vehicle_hours: None,
                max_queue_veh: None,
                auc: Some([0.9, 0.85, 0.5][i]),
                transport_time_s: tt.into_iter().collect(),
                causal_bound_s: tt.map(|t| spread(eff, t + 10.0)),
                causal_detection: tt.map(|_| Rate::wilson(causal as u64, eff as u64)),
                isolation: tt.map(|_| Rate::wilson(causal as u64 - 2, causal as u64)),
                operating_point: (i == 0).then(|| OperatingPoint {
                    far_target: 0.05,
                    threshold: 0.0625,
                    false_alarm_per_run: Rate::wilson(2, 40),
                    detection: Rate::wilson(30, 40),
                    isolation: Some(Rate::wilson(27, 30)),
                    delay_s: Some(spread(30, centre + 30.0)),
                    delay_after_bound_s: Some(spread(30, 25.0)),
                    false_alarms_per_hour: None,
                }),
                // the no-attack group: 3 episodes in 24 h of twins, 2 of them in mode 1
                false_alarms_per_hour: (tt.is_none()).then(|| HourlyFalseAlarms {
                    rule: "threshold J = 0.14".into(),
                    twins: 4,
                    episode_gap_s: 60.0,
                    all: PoissonRate::garwood(3, 24.0),
                    by_mode: vec![
                        RegimeRate {
                            regime: "mode=1".into(),
                            rate: PoissonRate::garwood(2, 6.0),
                        },
                        RegimeRate {
                            regime: "mode=3".into(),
                            rate: PoissonRate::garwood(1, 18.0),
                        },
                    ],
                    by_since_switch: Vec::new(),
                }),
                detection_by_onset_regime: (i == 0)
                    .then(|| OnsetRegimeRow {
                        regime: "mode=1".into(),
                        cases: 10,
                        causal_detection: Rate::wilson(7, 10),
                        delay_after_bound_s: Some(spread(7, 20.0)),
                        op_detection: None,
                        op_delay_after_bound_s: None,
                    })
                    .into_iter()
                    .collect(),
            }
        })
        .collect()
}

/// The synthetic campaign (with or without ROC points).
pub fn campaign_value(with_roc: bool) -> CampaignReport {
    let roc = if with_roc {
        (0..=12)
            .map(|i| {
                let fpr = (i as f64 / 12.0).powf(1.6);
                RocPoint {
                    threshold: 0.2 - 0.015 * i as f64,
                    fpr,
                    tpr: 1.0 - (1.0 - fpr).powf(4.0),
                    causal_detection: (1.0 - (1.0 - fpr).powf(2.5)) * (1.0 - 0.6 * fpr),
                    early_alarm: 0.6 * fpr,
                    fpr_window: fpr.sqrt(),
                }
            })
            .collect()
    } else {
        Vec::new()
    };
    CampaignReport {
        name: "synthetic-campaign".into(),
        base: "fdi".into(),
        seed: 7,
        cases_total: 110,
        cases: 110,
        failed: 0,
        failures: Vec::new(),
        group_by: vec!["attack".into()],
        groups: group_stats(),
        roc_rule: "threshold on r".into(),
        roc,
        auc: with_roc.then_some(0.8),
        auc_window: with_roc.then_some(0.65),
        calibration: vec![CampaignCalibration {
            shape: String::new(),
            runs: 40,
            seeds: vec![1, 2, 3],
            far_target: 0.05,
            threshold: 0.0625,
            false_alarm_per_run: Rate::wilson(2, 40),
        }],
        detector: "backstepping".into(),
        timings: Timings {
            cases: 110,
            simulations: 220,
            wall_s: 12.5,
            cases_per_second: 8.8,
            threads: 2,
            ..Timings::default()
        },
        spec_hash: None,
        version: None,
        partial: false,
        bad_lines: 0,
    }
}

/// `campaign.json` as the simulation writes it.
pub fn campaign_json(with_roc: bool) -> String {
    serde_json::to_string_pretty(&campaign_value(with_roc)).unwrap()
}

/// A synthetic `cases.csv`: one row per case, `delay_s` empty for misses.
pub fn cases_csv() -> String {
    let mut s = String::from("case,group,seed,detected,delay_s\n");
    let mut id = 0;
    for (name, cases, det, centre, _) in GROUPS {
        for i in 0..cases {
            let delay = if i < det {
                // Deterministic spread around the centre, skewed to the right.
                let u = ((i as f64 * 0.618_034).fract() - 0.5) * 2.0;
                format!("{}", centre + 40.0 * u + 15.0 * u * u)
            } else {
                String::new()
            };
            writeln!(s, "{id},{name},{},{},{delay}", 100 + i, u8::from(i < det)).unwrap();
            id += 1;
        }
    }
    s
}

/// Writes `campaign.json` and (optionally) `cases.csv` into `dir`.
pub fn write_campaign(dir: &Path, with_roc: bool, with_cases: bool) {
    std::fs::write(dir.join("campaign.json"), campaign_json(with_roc)).unwrap();
    if with_cases {
        std::fs::write(dir.join("cases.csv"), cases_csv()).unwrap();
    }
}

/// Synthetic modes: (id, name, k, k_crit_negative, vf_low, vf_high, Re s* at k).
pub const MODES: [(u32, &str, f64, f64, f64, f64, f64); 3] = [
    (1, "rainy", 1.8, 3.88, 5.19, 3.04, -0.0036),
    (2, "nominal", 1.64, 2.66, 3.2, 2.3, -0.0051),
    (3, "sunny", 1.5, 2.1, 2.6, 1.8, -0.0047),
];

/// The synthetic Re s*(k): crosses zero at k_crit.
pub fn locus_re(k: f64, kc: f64, re_at: f64, k_at: f64) -> f64 {
    // Linear through (k_at, re_at) and (kc, 0).
    re_at * (kc - k) / (kc - k_at)
}

/// The synthetic design report; `root_locus` on the modes listed in `locus_for`.
pub fn design_value(locus_for: &[u32]) -> DesignReport {
    let modes = MODES
        .iter()
        .map(|&(id, name, k, kc, lo, hi, re)| ModeEntry {
            id,
            name: name.into(),
            k,
            k_crit_negative: Some(kc),
            k_crit_positive: Some(1.0),
            k_crit_negative_vf_low: Some(lo),
            k_crit_negative_vf_high: Some(hi),
            k_crit_positive_vf_low: Some(1.0),
            k_crit_positive_vf_high: Some(1.0),
            rightmost_eigenvalue: ComplexValue { re, im: 0.0105 },
            spectral_abscissa: re,
            stable: true,
            sign: FeedbackSign::Negative,
            constants: constants(id),
            root_locus: if locus_for.contains(&id) {
                (0..=40)
                    .map(|i| {
                        let kk = 5.0 * i as f64 / 40.0;
                        LocusPoint {
                            k: kk,
                            re: locus_re(kk, kc, re, k),
                        }
                    })
                    .collect()
            } else {
                Vec::new()
            },
            notes: Vec::new(),
        })
        .collect();
    let mut theorem = Vec::new();
    for alpha in 1..=3 {
        for j in 1..=3 {
            for (cond, verdict) in [
                ("es_aurs", "fails"),
                (
                    "robustness",
                    if alpha == j { "holds" } else { "inconclusive" },
                ),
                ("sensitivity", "fails"),
            ] {
                theorem.push(Verdict {
                    alpha,
                    j,
                    condition: cond.into(),
                    verdict: verdict.into(),
                    reason: format!("synthetic <reason> for {cond} & pair"),
                    margin: (verdict == "holds").then_some(0.0125),
                    mu: None,
                });
            }
        }
    }
    let indices = (1..=3)
        .map(|j| Indices {
            j,
            cells: 100,
            settling_time_s: 250.0,
            discrete_abscissa: -0.0267,
            robustness_gain: 38.4,
            robustness_peak_omega: 0.0242,
            // Not measurable for detector 3: null in design.json, a dash on the page.
            sensitivity_index: if j == 3 { f64::NAN } else { 0.152 },
            sensitivity_omega: 0.0377,
            dc_attack_gain: 0.1849,
            dc_attack_gain_expected: 0.1865,
        })
        .collect();
    DesignReport {
        inputs: DesignInputs::paper(),
        modes,
        theorem,
        indices,
        sdp_enabled: false,
        docs: "Theorem 1 as implemented: synthetic.".into(),
    }
}

/// `design.json` as `rampguard design` writes it (through `DesignReport::to_json`).
pub fn design_json(locus_for: &[u32]) -> String {
    serde_json::to_string_pretty(&design_value(locus_for).to_json()).unwrap()
}

/// Writes `design.json` (and `design.md`) into `dir` with the design crate's own writer.
pub fn write_design(dir: &Path, locus_for: &[u32]) {
    design_value(locus_for).write(dir).unwrap();
}

/// Checks that `path` is an SVG of width `w` with a closing tag; returns its text.
pub fn assert_svg(path: &Path, w: u32) -> String {
    let s = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let head = s.trim_start();
    assert!(
        head.starts_with("<svg") || head.starts_with("<?xml"),
        "{}",
        path.display()
    );
    assert!(s.trim_end().ends_with("</svg>"), "{}", path.display());
    assert!(s.contains(&format!("width=\"{w}\"")), "{}", path.display());
    s
}

/// Every `<img src>` of the page at `html` exists relative to it; returns the sources.
pub fn assert_img_refs_exist(html: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(html).unwrap();
    let srcs = img_srcs(&text);
    for s in &srcs {
        assert!(s.starts_with("plots/"), "{s}");
        assert!(html.parent().unwrap().join(s).is_file(), "missing {s}");
    }
    srcs
}

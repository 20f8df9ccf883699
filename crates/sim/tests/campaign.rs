//! Campaign engine: determinism (threads, shards + merge), twin sharing, forking, statistics,
//! ROC, failed cases, resume.

use std::path::{Path, PathBuf};

use rampguard_detect::Rate;
use rampguard_sim::campaign::{
    CampaignSpec, CaseRecord, Distribution, RocKind, RunOptions, SpecFile, auc, cases_csv,
    finalize, finalize_run, group_stats, merge, quantile, roc_kind, roc_of, run_campaign,
    statistics, write_outputs,
};
use rampguard_sim::{ResidualRecorder, Scenario, Simulation, prepare};

/// Fast numerics: dx = 10 m, first order, 350 s, onset 250 s (warm-up 200 s).
fn fast_sets() -> Vec<String> {
    [
        "numerics.t_end=350",
        "numerics.dx=10",
        "numerics.order=1",
        "attack.onset_s=250",
    ]
    .iter()
    .map(ToString::to_string)
    .collect()
}

/// Case I (DoS from 250 s while the traffic turns rainy) against an FDI to mode 3.
const CAMPAIGN: &str = r#"
base = "dos"
seed = 11
set = ["attack.target_mode=3"]
[axes]
seeds = 4
"attack.kind" = ["fdi", "dos"]
"#;

fn spec() -> CampaignSpec {
    CampaignSpec::from_toml(CAMPAIGN, None, &fast_sets()).unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rampguard-campaign-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn opts(threads: usize) -> RunOptions {
    RunOptions {
        threads: Some(threads),
        ..RunOptions::default()
    }
}

/// cases.csv without its wall column.
fn csv_without_wall(dir: &Path) -> String {
    let text = std::fs::read_to_string(dir.join("cases.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let keep: Vec<bool> = header.iter().map(|h| !h.contains("wall")).collect();
    let mut out = String::new();
    for l in text.lines() {
        // no quoted commas in these campaigns' cells
        let row: Vec<&str> = l
            .split(',')
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(c, _)| c)
            .collect();
        out.push_str(&row.join(","));
        out.push('\n');
    }
    out
}

fn json_without_timings(dir: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("campaign.json")).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("timings");
    v
}

#[test]
fn determinism_across_threads_and_shards() {
    let s = spec();
    assert_eq!(s.cases().len(), 8);
    let a = tmp("t1");
    let b = tmp("t2");
    let ra = run_campaign(&s, &a, &opts(1), None).unwrap();
    finalize(&a, ra.timings).unwrap();
    let rb = run_campaign(&s, &b, &opts(2), None).unwrap();
    finalize(&b, rb.timings).unwrap();
    // 4 twins shared by fdi and dos cases, 8 attacked runs
    assert_eq!(ra.timings.cases, 8);
    assert_eq!(ra.timings.simulations, 12);
    let csv = csv_without_wall(&a);
    assert_eq!(csv.lines().count(), 9);
    assert_eq!(csv, csv_without_wall(&b));
    assert_eq!(json_without_timings(&a), json_without_timings(&b));

    let mut shards = Vec::new();
    for i in 1..=2 {
        let d = tmp(&format!("shard{i}"));
        let o = RunOptions {
            shard: Some((i, 2)),
            ..opts(1)
        };
        let r = run_campaign(&s, &d, &o, None).unwrap();
        assert_eq!(r.timings.cases, 4);
        finalize(&d, r.timings).unwrap();
        shards.push(d);
    }
    let m = tmp("merged");
    merge(&shards, &m).unwrap();
    assert_eq!(csv, csv_without_wall(&m));
    assert_eq!(json_without_timings(&a), json_without_timings(&m));
    let rep = json_without_timings(&a);
    assert_eq!(rep["groups"].as_array().unwrap().len(), 2);
    assert!(rep["auc"].as_f64().is_some());
    for d in [a, b, m].iter().chain(&shards) {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn forked_runs_equal_unforked_runs() {
    // engine level: the whole campaign with and without forking
    let s = spec();
    let a = tmp("fork");
    let b = tmp("nofork");
    let r = run_campaign(&s, &a, &opts(2), None).unwrap();
    finalize(&a, r.timings).unwrap();
    let o = RunOptions {
        no_fork: true,
        ..opts(2)
    };
    let r = run_campaign(&s, &b, &o, None).unwrap();
    finalize(&b, r.timings).unwrap();
    assert_eq!(csv_without_wall(&a), csv_without_wall(&b));
    let _ = std::fs::remove_dir_all(a);
    let _ = std::fs::remove_dir_all(b);

    // simulation level: bit-identical summaries and residuals
    let mut sets = fast_sets();
    sets.push("seed=5".into());
    sets.push("attack.target_mode=3".into());
    for kind in ["fdi", "dos"] {
        let mut sa = sets.clone();
        sa.push(format!("attack.kind={kind}"));
        let attacked = Scenario::load_with_overrides("dos", &sa).unwrap();
        let mut nominal = attacked.clone();
        nominal.attack.kind = rampguard_sim::AttackKind::None;
        let prepared = prepare(&attacked).unwrap();
        let rec = ResidualRecorder::default();
        let mut direct = Simulation::new(&attacked, &prepared, true, rec.clone()).unwrap();
        direct.run_to_end(None).unwrap();
        let mut twin = Simulation::new(&nominal, &prepared, true, rec).unwrap();
        twin.run_until(250.0 - 2.0 * twin.dt()).unwrap();
        let mut fork = twin.clone();
        fork.set_attack(&attacked.attack).unwrap();
        fork.run_to_end(None).unwrap();
        assert_eq!(direct.recorder().r, fork.recorder().r, "{kind}");
        let (d, f) = (direct.finish().0, fork.finish().0);
        assert_eq!(d, f, "{kind}");
        assert!(d.attack.effective_s.is_some(), "{kind}");
    }
}

fn rec(index: usize, twin: &str) -> CaseRecord {
    CaseRecord {
        index,
        axes: vec![("attack.kind".into(), "\"fdi\"".into())],
        seed_index: index,
        seed: index as u64,
        twin: twin.into(),
        error: None,
        attack: "fdi".into(),
        effective_s: Some(300.0),
        detected: false,
        first_alarm_s: None,
        delay_s: None,
        first_causal_alarm_s: None,
        causal_delay_s: None,
        false_alarms: 0,
        twin_alarms: 0,
        twin_samples: 100,
        twin_samples_alarmed: 0,
        twin_max_r: Some(0.01),
        twin_max_r_window: Some(0.01),
        attacked_max_r: Some(0.05),
        attacked_max_r_causal: Some(0.05),
        extra_vehicle_hours: Some(1.0),
        max_queue_veh: Some(0.0),
        twin_max_queue_veh: Some(0.0),
        conservation_error: Some(0.0),
        wall_s: 0.0,
        ..CaseRecord::default()
    }
}

#[test]
fn statistics_match_hand_computed_values() {
    // 5 cases: delays 10, 20, 30, 40 (detected), one miss, one failure; twins: t0 shared by two
    // cases, t0 has 2 alarms, t3 has 1; per-sample hits 5 + 0 + 0 + 3 over 4 x 100 samples
    let mut r: Vec<CaseRecord> = (0..6).map(|i| rec(i, &format!("t{i}"))).collect();
    r[1].twin = "t0".into();
    for (i, d) in [(0, 10.0), (1, 20.0), (2, 30.0), (3, 40.0)] {
        r[i].detected = true;
        r[i].delay_s = Some(d);
        r[i].first_alarm_s = Some(300.0 + d);
    }
    r[0].twin_alarms = 2;
    r[1].twin_alarms = 2;
    r[0].twin_samples_alarmed = 5;
    r[1].twin_samples_alarmed = 5;
    r[3].twin_alarms = 1;
    r[3].twin_samples_alarmed = 3;
    r[2].false_alarms = 1;
    r[5].error = Some("numerical breakdown".into());
    let refs: Vec<&CaseRecord> = r.iter().collect();
    let g = group_stats(Vec::new(), &refs);
    assert_eq!(g.cases, 6);
    assert_eq!(g.failed, 1);
    assert_eq!(g.detection.count, 4);
    assert_eq!(g.detection.trials, 5);
    assert_eq!(g.misses, 1);
    let d = g.delay_s.unwrap();
    assert_eq!(d.n, 4);
    assert!((d.min - 10.0).abs() < 1e-12 && (d.max - 40.0).abs() < 1e-12);
    // type-7 quantiles of 10, 20, 30, 40: h = 3q
    assert!((d.p50 - 25.0).abs() < 1e-12);
    assert!((d.p10 - 13.0).abs() < 1e-12);
    assert!((d.p90 - 37.0).abs() < 1e-12);
    assert!((d.mean - 25.0).abs() < 1e-12);
    // twins t0, t2, t3, t4 (t0 counted once): 2 alarmed of 4
    assert_eq!(g.false_alarm_per_run.count, 2);
    assert_eq!(g.false_alarm_per_run.trials, 4);
    assert_eq!(g.false_alarm_per_sample.count, 8);
    assert_eq!(g.false_alarm_per_sample.trials, 400);
    assert_eq!(g.attacked_early_alarm.count, 1);
    assert_eq!(g.attacked_early_alarm.trials, 5);
    assert!((g.extra_vehicle_hours.unwrap().mean - 1.0).abs() < 1e-12);

    assert!((quantile(&[1.0, 2.0, 4.0], 0.25) - 1.5).abs() < 1e-12);
    assert!(Distribution::of(&[]).is_none());

    // grouping by axis in the full report
    r[4].axes = vec![("attack.kind".into(), "\"dos\"".into())];
    let sf = SpecFile {
        name: "x".into(),
        base: "fdi".into(),
        seed: 0,
        cases: 6,
        axes: vec!["attack.kind".into()],
        group_by: vec!["attack.kind".into()],
        ..SpecFile::default()
    };
    let rep = statistics(&sf, &r, Default::default(), Vec::new());
    assert_eq!(rep.groups.len(), 2);
    assert_eq!(rep.groups.iter().map(|g| g.cases).sum::<usize>(), 6);
    assert_eq!(rep.failed, 1);
}

#[test]
fn wilson_interval_matches_the_formula() {
    for (x, n) in [(0u64, 10u64), (3, 10), (10, 10), (47, 100), (1, 1000)] {
        let r = Rate::wilson(x, n);
        let (p, nf, z) = (x as f64 / n as f64, n as f64, 1.96f64);
        let c = (p + z * z / (2.0 * nf)) / (1.0 + z * z / nf);
        let h = z / (1.0 + z * z / nf) * (p * (1.0 - p) / nf + z * z / (4.0 * nf * nf)).sqrt();
        assert!((r.lo - (c - h).max(0.0)).abs() < 1e-12);
        assert!((r.hi - (c + h).min(1.0)).abs() < 1e-12);
        assert!((r.value - p).abs() < 1e-15);
    }
    // a textbook value: 3 of 10 -> [0.1078, 0.6032]
    let r = Rate::wilson(3, 10);
    assert!((r.lo - 0.1078).abs() < 1e-4 && (r.hi - 0.6032).abs() < 1e-4);
}

#[test]
fn roc_perfect_separator_and_identical_distributions() {
    let r: Vec<CaseRecord> = (0..50)
        .map(|i| {
            let mut c = rec(i, &format!("t{i}"));
            c.twin_max_r = Some(0.01 + 0.0001 * i as f64);
            c.attacked_max_r = Some(0.05 + 0.0001 * i as f64);
            c
        })
        .collect();
    let refs: Vec<&CaseRecord> = r.iter().collect();
    let (pts, a) = roc_of(&refs);
    assert!((a.unwrap() - 1.0).abs() < 1e-12);
    assert!(pts.iter().all(|p| p.fpr <= 1.0 && p.tpr <= 1.0));

    // identical distributions: the same pseudo-random values on both sides, shuffled
    let mut x: u64 = 12345;
    let mut next = || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (x >> 11) as f64 / (1u64 << 53) as f64
    };
    let r: Vec<CaseRecord> = (0..2000)
        .map(|i| {
            let mut c = rec(i, &format!("t{i}"));
            c.twin_max_r = Some(next());
            c.attacked_max_r = Some(next());
            c.twin_max_r_window = Some(next());
            c
        })
        .collect();
    let refs: Vec<&CaseRecord> = r.iter().collect();
    let a = roc_of(&refs).1.unwrap();
    assert!((a - 0.5).abs() < 0.03, "AUC {a}");
    // trapezoid on a known curve
    assert!((auc(&[(0.5, 0.5)]) - 0.5).abs() < 1e-12);
    // the window-matched AUC of the same records
    let w = roc_kind(&refs, RocKind::Window).1.unwrap();
    assert!((w - 0.5).abs() < 0.05, "window AUC {w}");
    assert!((auc(&[(0.0, 1.0)]) - 1.0).abs() < 1e-12);
}

#[test]
fn causal_operating_characteristic_counts_early_alarms_as_misses() {
    // 4 attacked runs: r peaks at 0.05 after the causal bound in all; before the bound runs 0
    // and 1 reach 0.03, run 2 reaches 0.02, run 3 stays at 0.001. Twins peak at 0.01.
    let r: Vec<CaseRecord> = (0..4)
        .map(|i| {
            let mut c = rec(i, &format!("t{i}"));
            c.attacked_max_r_pre_bound = Some([0.03, 0.03, 0.02, 0.001][i]);
            c
        })
        .collect();
    let refs: Vec<&CaseRecord> = r.iter().collect();
    let (pts, _) = roc_of(&refs);
    let at = |j: f64| {
        *pts.iter()
            .filter(|p| p.threshold <= j)
            .max_by(|a, b| a.threshold.total_cmp(&b.threshold))
            .unwrap()
    };
    // Above every pre-bound maximum: all four detected causally, none early.
    let p = at(0.04);
    assert!((p.causal_detection - 1.0).abs() < 1e-12 && p.early_alarm.abs() < 1e-12);
    // Between 0.02 and 0.03: runs 0 and 1 alarm before the bound and count as missed.
    let p = at(0.025);
    assert!((p.early_alarm - 0.5).abs() < 1e-12, "{p:?}");
    assert!((p.causal_detection - 0.5).abs() < 1e-12, "{p:?}");
    // At the twins' maximum every twin alarms and three runs alarmed early: the
    // characteristic falls as the false-positive rate rises (it is not a ROC).
    let p = at(0.01);
    assert!((p.early_alarm - 0.75).abs() < 1e-12 && (p.causal_detection - 0.25).abs() < 1e-12);
    assert!(
        (p.tpr - 1.0).abs() < 1e-12,
        "every run detected in the plain reading"
    );
    for p in &pts {
        assert!(
            (p.causal_detection + p.early_alarm - p.tpr).abs() < 1e-12,
            "each attacked run above J is either early or causal here: {p:?}"
        );
    }
}

/// `seeds` seeds x two gain vectors on the fast grid: the preset's gains run, the second (5.0 in
/// mode 3, above its critical gain) is refused by the stability check, and its cases fail.
fn failing_gains_spec(seeds: u32) -> CampaignSpec {
    let text = format!(
        r#"
base = "fdi"
seed = 3
[axes]
seeds = {seeds}
"control.gains" = [[1.8, 1.64, 1.24], [1.8, 1.64, 5.0]]
"#
    );
    CampaignSpec::from_toml(&text, None, &fast_sets()).unwrap()
}

#[test]
fn failing_case_is_recorded_and_the_campaign_completes() {
    let s = failing_gains_spec(2);
    let d = tmp("fail");
    let r = run_campaign(&s, &d, &opts(2), None).unwrap();
    let rep = finalize(&d, r.timings).unwrap();
    assert_eq!(rep.cases, 4);
    assert_eq!(rep.failed, 2, "{:?}", rep.failures);
    assert!(
        rep.failures
            .iter()
            .all(|(i, e)| *i >= 2 && e.contains("control.gains[2]") && e.contains("unstable")),
        "{:?}",
        rep.failures
    );
    let csv = std::fs::read_to_string(d.join("cases.csv")).unwrap();
    // the error text is on one line (its problems joined with "; "), one CSV row per case
    assert_eq!(csv.matches("invalid scenario: control.gains[2]").count(), 2);
    assert_eq!(csv.lines().count(), 5);
    assert!(csv.contains("is unstable"));
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn resume_completes_without_recomputing() {
    let s = spec();
    let full = tmp("full");
    let r = run_campaign(&s, &full, &opts(2), None).unwrap();
    finalize(&full, r.timings).unwrap();

    let d = tmp("resume");
    let first = RunOptions {
        limit: Some(3),
        ..opts(2)
    };
    let r1 = run_campaign(&s, &d, &first, None).unwrap();
    assert_eq!(r1.timings.cases, 3);
    // a corrupt line, a line that is not UTF-8 and the truncated line of an interrupted write
    // are counted and cut away (their cases run again), not skipped silently
    {
        use std::io::Write;
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(d.join("cases.jsonl"))
            .unwrap();
        f.write_all(b"{corrupt\n\xff\xfe\n{\"index\": 7, \"axes\"")
            .unwrap();
    }
    let again = RunOptions {
        resume: true,
        ..opts(2)
    };
    let r2 = run_campaign(&s, &d, &again, None).unwrap();
    assert_eq!(r2.skipped, 3);
    assert_eq!(r2.timings.cases, 5);
    assert_eq!(r2.bad_lines, 3);
    let rep = finalize_run(&d, &r2).unwrap();
    assert_eq!(rep.bad_lines, 3);
    let text = std::fs::read(d.join("cases.jsonl")).unwrap();
    let lines: Vec<&[u8]> = text
        .split(|&b| b == b'\n')
        .filter(|l| !l.is_empty())
        .collect();
    assert_eq!(lines.len(), 8, "only good lines are left");
    assert!(lines.iter().all(|l| l.starts_with(b"{\"index\":")));
    assert_eq!(csv_without_wall(&full), csv_without_wall(&d));
    // a resume of a finished campaign runs nothing
    let r3 = run_campaign(&s, &d, &again, None).unwrap();
    assert_eq!(r3.timings.cases, 0);
    assert_eq!(r3.timings.simulations, 0);
    let _ = std::fs::remove_dir_all(full);
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn plain_scenario_sample_and_bad_input() {
    let s = CampaignSpec::from_scenario("fdi", 5, &fast_sets()).unwrap();
    let c = s.cases();
    assert_eq!(c.len(), 5);
    assert!(c.iter().all(|c| c.combo == 0));
    let text = format!("sample = 5\n{CAMPAIGN}");
    let s = CampaignSpec::from_toml(&text, None, &fast_sets()).unwrap();
    let c = s.cases();
    assert_eq!(c.len(), 5);
    assert_eq!(c, s.cases(), "sample is seeded");
    assert!(CampaignSpec::from_toml("base = \"fdi\"\nbogus = 1", None, &[]).is_err());
    assert!(CampaignSpec::from_toml("base = \"nope\"", None, &[]).is_err());
    let bad_axis = "base = \"fdi\"\n[axes]\n\"attack.knd\" = [\"fdi\"]\n";
    assert!(CampaignSpec::from_toml(bad_axis, None, &[]).is_err());
}

/// Two records that exercise every CSV rule: quoted axis values and errors, missing floats,
/// a 64-bit seed, the fixed decimals of `wall_s`; given out of order.
fn golden_records() -> (SpecFile, Vec<CaseRecord>) {
    let mut a = rec(0, "t0");
    a.axes = vec![
        ("attack.kind".into(), "\"fdi\"".into()),
        ("control.gains".into(), "[1.8, 1.64, 1.24]".into()),
    ];
    a.seed = u64::MAX;
    a.detected = true;
    a.first_alarm_s = Some(312.5);
    a.delay_s = Some(12.5);
    a.twin_max_r = Some(0.1 + 0.2);
    a.wall_s = 0.123_456_789;
    let mut b = rec(1, "t1");
    b.axes = vec![
        ("attack.kind".into(), "\"dos\"".into()),
        ("control.gains".into(), "[1e4, 1e4, 1e4]".into()),
    ];
    b.attack = "dos".into();
    b.error = Some("numerical breakdown at t = 3 s, \"rho\" < 0".into());
    b.effective_s = None;
    b.twin_max_r = None;
    b.twin_max_r_window = None;
    b.attacked_max_r = None;
    b.attacked_max_r_causal = None;
    b.extra_vehicle_hours = None;
    b.twin_samples = 0;
    b.wall_s = 2.0;
    let sf = SpecFile {
        name: "golden".into(),
        base: "fdi".into(),
        seed: 1,
        cases: 2,
        axes: vec!["attack.kind".into(), "control.gains".into()],
        group_by: vec!["attack.kind".into()],
        ..SpecFile::default()
    };
    (sf, vec![b, a])
}

/// The text of `cases.csv` and `roc.csv` for [`golden_records`] (the columns up to
/// `conservation_error` as written before the typed table existed; then the causal and
/// operating-point columns; the table must render these bytes).
const GOLDEN_CASES: &str = r#"case,group,attack.kind,control.gains,seed_index,seed,attack,error,effective_s,detected,first_alarm_s,delay_s,first_causal_alarm_s,causal_delay_s,false_alarms,twin_alarms,twin_samples,twin_samples_alarmed,twin_max_r,twin_max_r_window,attacked_max_r,attacked_max_r_causal,extra_vehicle_hours,max_queue_veh,twin_max_queue_veh,conservation_error,earliest_visible_s,nominal_transport_s,attacked_max_r_pre_bound,alarms_before_bound,causal_detected,hypothesis,hypothesis_correct,op_detected,op_delay_s,op_delay_after_bound_s,op_twin_alarm,op_isolated,wall_s
0,"attack.kind=""fdi""","""fdi""","[1.8, 1.64, 1.24]",0,18446744073709551615,fdi,,300,true,312.5,12.5,,,0,0,100,0,0.30000000000000004,0.01,0.05,0.05,1,0,0,0,,,,0,false,,,,,,,,0.123457
1,"attack.kind=""dos""","""dos""","[1e4, 1e4, 1e4]",1,1,dos,"numerical breakdown at t = 3 s, ""rho"" < 0",,false,,,,,0,0,0,0,,,,,,0,0,0,,,,0,false,,,,,,,,2.000000
"#;
const GOLDEN_ROC: &str = r#"threshold,fpr,tpr,causal_detection,early_alarm,fpr_window
0.30000000000000004,0,0,0,0,0
0.05,1,0,0,0,0
0.01,1,1,1,0,0
"#;

#[test]
fn cases_csv_and_roc_csv_text_is_stable() {
    let (sf, r) = golden_records();
    assert_eq!(cases_csv(&sf, &r), GOLDEN_CASES);
    let d = tmp("golden");
    write_outputs(&d, &sf, &r, Default::default(), Vec::new()).unwrap();
    let read = |name: &str| std::fs::read_to_string(d.join(name)).unwrap();
    assert_eq!(read("cases.csv"), GOLDEN_CASES);
    assert_eq!(read("roc.csv"), GOLDEN_ROC);
    let _ = std::fs::remove_dir_all(d);
}

/// The Parquet outputs (feature `parquet`) hold the CSV's table: same names, rows and cells.
#[cfg(feature = "parquet")]
mod parquet_outputs {
    use std::path::Path;

    use arrow_array::cast::AsArray;
    use arrow_array::types::{Float64Type, Int64Type, UInt64Type};
    use arrow_array::{Array, RecordBatch};
    use arrow_schema::DataType;
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

    use super::*;

    /// Fields of a CSV line (`"` quoting with doubled quotes).
    fn fields(line: &str) -> Vec<String> {
        let (mut out, mut cur, mut quoted) = (Vec::new(), String::new(), false);
        let mut chars = line.chars().peekable();
        while let Some(c) = chars.next() {
            match (c, quoted) {
                ('"', true) if chars.peek() == Some(&'"') => {
                    cur.push('"');
                    chars.next();
                }
                ('"', _) => quoted = !quoted,
                (',', false) => out.push(std::mem::take(&mut cur)),
                _ => cur.push(c),
            }
        }
        out.push(cur);
        out
    }

    fn read_parquet(p: &Path) -> RecordBatch {
        let f = std::fs::File::open(p).unwrap();
        let reader = ParquetRecordBatchReaderBuilder::try_new(f)
            .unwrap()
            .build()
            .unwrap();
        let batches: Vec<RecordBatch> = reader.map(Result::unwrap).collect();
        one_batch(&batches)
    }

    /// One batch (the writer writes one row group; a reader may still split it).
    fn one_batch(batches: &[RecordBatch]) -> RecordBatch {
        assert_eq!(batches.len(), 1, "tiny tables come back as one batch");
        batches[0].clone()
    }

    /// Cell `i` as the CSV writes it (`wall_s` with 6 decimals); `None` for a null.
    fn cell(a: &dyn Array, name: &str, i: usize) -> Option<String> {
        if a.is_null(i) {
            return None;
        }
        Some(match a.data_type() {
            DataType::Int64 => a.as_primitive::<Int64Type>().value(i).to_string(),
            DataType::UInt64 => a.as_primitive::<UInt64Type>().value(i).to_string(),
            DataType::Float64 if name == "wall_s" => {
                format!("{:.6}", a.as_primitive::<Float64Type>().value(i))
            }
            DataType::Float64 => a.as_primitive::<Float64Type>().value(i).to_string(),
            DataType::Boolean => a.as_boolean().value(i).to_string(),
            DataType::Utf8 => a.as_string::<i32>().value(i).to_string(),
            t => panic!("unexpected column type {t} of {name}"),
        })
    }

    /// Checks names, row count and every cell of `dir/stem.parquet` against `dir/stem.csv`;
    /// returns the batch and the CSV rows.
    fn same_table(dir: &Path, stem: &str) -> (RecordBatch, Vec<String>, Vec<Vec<String>>) {
        let csv = std::fs::read_to_string(dir.join(format!("{stem}.csv"))).unwrap();
        let mut lines = csv.lines();
        let header = fields(lines.next().unwrap());
        let rows: Vec<Vec<String>> = lines.map(fields).collect();
        let b = read_parquet(&dir.join(format!("{stem}.parquet")));
        let schema = b.schema();
        let names: Vec<&str> = schema.fields().iter().map(|f| f.name().as_str()).collect();
        assert_eq!(names, header, "{stem}: column names are the CSV header");
        assert_eq!(b.num_rows(), rows.len(), "{stem}: rows");
        for (j, name) in header.iter().enumerate() {
            for (i, row) in rows.iter().enumerate() {
                let got = cell(b.column(j).as_ref(), name, i).unwrap_or_default();
                assert_eq!(got, row[j], "{stem}: {name} of row {i}");
            }
        }
        (b, header, rows)
    }

    #[test]
    fn parquet_outputs_hold_the_csv_tables() {
        // one seed, two gains: a case that runs and one that is refused (blank CSV fields)
        let s = failing_gains_spec(1);
        let d = tmp("parquet");
        let r = run_campaign(&s, &d, &opts(2), None).unwrap();
        let rep = finalize(&d, r.timings).unwrap();
        assert_eq!((rep.cases, rep.failed), (2, 1));

        let (b, header, rows) = same_table(&d, "cases");
        assert_eq!(b.num_rows(), 2);
        let col = |name: &str| header.iter().position(|h| h == name).unwrap();
        let schema = b.schema();
        let ty = |name: &str| schema.field(col(name)).data_type().clone();
        let nullable = |name: &str| schema.field(col(name)).is_nullable();
        assert_eq!(ty("case"), DataType::Int64);
        assert_eq!(ty("seed"), DataType::UInt64);
        assert_eq!(ty("detected"), DataType::Boolean);
        assert_eq!(ty("control.gains"), DataType::Utf8);
        assert_eq!(ty("effective_s"), DataType::Float64);
        assert!(nullable("effective_s") && nullable("error"));
        assert!(!nullable("seed") && !nullable("wall_s"));

        // seed and detected, row by row
        let seeds = b.column(col("seed")).as_primitive::<UInt64Type>();
        let detected = b.column(col("detected")).as_boolean();
        for (i, row) in rows.iter().enumerate() {
            assert_eq!(seeds.value(i).to_string(), row[col("seed")]);
            assert_eq!(detected.value(i).to_string(), row[col("detected")]);
        }
        // the case that ran: a float; the failed one: nulls where the CSV is blank
        let eff = b.column(col("effective_s")).as_primitive::<Float64Type>();
        let err = b.column(col("error")).as_string::<i32>();
        let (ok, failed) = if err.is_null(0) { (0, 1) } else { (1, 0) };
        assert!(err.value(failed).contains("unstable"));
        assert_eq!(rows[ok][col("error")], "");
        assert!(!eff.is_null(ok));
        assert_eq!(eff.value(ok).to_string(), rows[ok][col("effective_s")]);
        assert!(eff.is_null(failed));
        assert_eq!(rows[failed][col("effective_s")], "");

        let (roc, _, roc_rows) = same_table(&d, "roc");
        assert_eq!(roc.num_rows(), rep.roc.len());
        assert_eq!(roc_rows.len(), rep.roc.len());
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn progress_reports_the_calibration_twins_then_the_cases() {
    let mut s = CampaignSpec::load("fdi", Some(3), &fast_sets()).unwrap();
    s.calibration_runs = 4;
    let d = tmp("progress");
    let seen = std::sync::Mutex::new(Vec::new());
    let tick = |p: rampguard_sim::campaign::Phase, k: usize, n: usize| {
        seen.lock().unwrap().push((p, k, n));
    };
    run_campaign(&s, &d, &opts(2), Some(&tick)).unwrap();
    let seen = seen.into_inner().unwrap();
    use rampguard_sim::campaign::Phase::{Calibration, Cases};
    // the 4 calibration twins first (one shape), each reported once, then the 3 cases
    let cal: Vec<_> = seen
        .iter()
        .take_while(|(p, ..)| *p == Calibration)
        .collect();
    assert_eq!(cal.len(), 4, "{seen:?}");
    assert!(cal.iter().all(|&&(_, _, n)| n == 4));
    let mut ks: Vec<usize> = cal.iter().map(|&&(_, k, _)| k).collect();
    ks.sort_unstable();
    assert_eq!(ks, [1, 2, 3, 4]);
    let cases: Vec<_> = seen[4..].to_vec();
    assert_eq!(cases, [(Cases, 1, 3), (Cases, 2, 3), (Cases, 3, 3)]);
    let _ = std::fs::remove_dir_all(&d);
}

//! The campaign's operating point: a threshold calibrated on held-out nominal twins (seeds
//! disjoint from the evaluated ones), every attacked case judged at it against its measured
//! causal bound, and the group figures (detection, false alarms, isolation, delays) counted
//! from the cases.

use std::path::PathBuf;

use rampguard_schema::CaseRecord;
use rampguard_sim::campaign::{CampaignSpec, RunOptions, finalize, run_campaign};

/// The fdi-sensors preset (nonlinear detector, flow and speed at 100 m + outlet), fast.
const CAMPAIGN: &str = r#"
base = "fdi-sensors"
seed = 5
calibration_runs = 10
far = 0.1
set = ["numerics.t_end=420", "numerics.dx=10", "numerics.order=1"]
[axes]
seeds = 6
"#;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rampguard-op-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn cases_are_judged_at_the_held_out_operating_point() {
    let spec = CampaignSpec::from_toml(CAMPAIGN, None, &[]).unwrap();
    let dir = tmp("fdi-sensors");
    let opts = RunOptions {
        threads: Some(2),
        ..RunOptions::default()
    };
    let r = run_campaign(&spec, &dir, &opts, None).unwrap();
    let rep = finalize(&dir, r.timings).unwrap();
    let records: Vec<CaseRecord> = std::fs::read_to_string(dir.join("cases.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(records.len(), 6);

    // the calibration: 10 held-out twins, none of them an evaluated seed
    assert_eq!(rep.calibration.len(), 1);
    let cal = &rep.calibration[0];
    assert_eq!(cal.runs, 10);
    for s in &cal.seeds {
        assert!(records.iter().all(|c| c.seed != *s), "seed {s} evaluated");
    }
    let op = rep.groups[0].operating_point.as_ref().unwrap();
    assert_eq!(op.threshold.to_bits(), cal.threshold.to_bits());

    // every figure is the count of its cases
    let detected: Vec<&CaseRecord> = records
        .iter()
        .filter(|c| c.op_detected == Some(true))
        .collect();
    assert_eq!(op.detection.count, detected.len() as u64);
    assert_eq!(op.detection.trials, 6);
    let iso = op.isolation.as_ref().unwrap();
    assert_eq!(iso.trials, detected.len() as u64);
    assert_eq!(
        iso.count,
        detected
            .iter()
            .filter(|c| c.op_isolated == Some(true))
            .count() as u64
    );
    let twin_alarms = records
        .iter()
        .filter(|c| c.op_twin_alarm == Some(true))
        .count() as u64;
    assert_eq!(op.false_alarm_per_run.count, twin_alarms);
    for c in &records {
        assert_eq!(
            c.op_threshold.map(f64::to_bits),
            Some(cal.threshold.to_bits())
        );
        match c.op_detected {
            // a detection is an alarm at or after the measured causal bound
            Some(true) => {
                let after = c.op_delay_after_bound_s.unwrap();
                assert!(after >= -1e-9, "alarm {after} s before the bound");
                assert!(c.op_isolated.is_some());
            }
            _ => assert!(c.op_isolated.is_none() && c.op_delay_s.is_none()),
        }
    }
    // the FDI to mode 2 is seen by the sensor at 100 m: most runs are detected here
    assert!(op.detection.count >= 3, "{:?}", op.detection);
    let _ = std::fs::remove_dir_all(&dir);
}

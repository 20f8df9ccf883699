//! Decision rules and calibration against hand-computed values and known distributions.

use rampguard_detect::{
    Decision, DecisionSettings, Rate, RateBasis, ResidualSeries, RuleKind, calibrate,
    false_alarm_rates,
};

fn settings(rule: RuleKind) -> DecisionSettings {
    DecisionSettings {
        rule,
        threshold: 1.0,
        warmup_s: 2.0,
        window_s: 2.0,
        k: 2,
        n: 3,
        drift: 0.5,
        h: 1.0,
    }
}

/// Feeds `r` at dt = 1 s (output samples every 1 s); returns (stat, decision, alarm) per step.
fn feed(rule: RuleKind, r: &[f64]) -> Vec<(f64, bool, bool)> {
    let mut d = Decision::new(settings(rule), 1.0, 1.0).unwrap();
    r.iter()
        .enumerate()
        .map(|(i, &r)| {
            let o = d.update(i as f64, r);
            (o.stat, o.decision, o.alarm)
        })
        .collect()
}

#[test]
fn threshold_rule_alarms_on_rising_edges_after_warmup() {
    let out = feed(RuleKind::Threshold, &[5.0, 5.0, 0.0, 2.0, 2.0, 0.0, 3.0]);
    let alarms: Vec<usize> = out
        .iter()
        .enumerate()
        .filter(|(_, o)| o.2)
        .map(|(i, _)| i)
        .collect();
    assert_eq!(
        alarms,
        vec![3, 6],
        "warm-up hides t = 0, 1; edges at 3 and 6"
    );
}

#[test]
fn moving_average_over_the_window() {
    // window 2 s at dt 1 s = 2 samples
    let out = feed(RuleKind::MovingAverage, &[0.0, 0.0, 1.5, 1.5, 0.0, 0.0]);
    let stats: Vec<f64> = out.iter().map(|o| o.0).collect();
    assert_eq!(stats, vec![0.0, 0.0, 0.75, 1.5, 0.75, 0.0]);
    let alarms: Vec<usize> = out
        .iter()
        .enumerate()
        .filter(|(_, o)| o.2)
        .map(|(i, _)| i)
        .collect();
    assert_eq!(alarms, vec![3]);
}

#[test]
fn persistence_needs_k_of_n() {
    // k = 2 of n = 3
    let out = feed(
        RuleKind::Persistence,
        &[0.0, 0.0, 2.0, 0.0, 0.0, 2.0, 0.0, 2.0, 0.0],
    );
    let decisions: Vec<bool> = out.iter().map(|o| o.1).collect();
    assert_eq!(
        decisions,
        vec![false, false, false, false, false, false, false, true, false]
    );
}

#[test]
fn cusum_accumulates_excess_over_drift() {
    // drift 0.5, h 1.0, starts at warm-up t = 2
    let out = feed(RuleKind::Cusum, &[9.0, 9.0, 1.0, 1.0, 1.0, 0.0, 0.0]);
    let g: Vec<f64> = out.iter().map(|o| o.0).collect();
    assert_eq!(g, vec![0.0, 0.0, 0.5, 1.0, 1.5, 1.0, 0.5]);
    let alarms: Vec<usize> = out
        .iter()
        .enumerate()
        .filter(|(_, o)| o.2)
        .map(|(i, _)| i)
        .collect();
    assert_eq!(alarms, vec![4]);
}

#[test]
fn wilson_interval_matches_the_formula_table() {
    let r = Rate::wilson(15, 100);
    assert!(
        (r.lo - 0.0931).abs() < 5e-4 && (r.hi - 0.2328).abs() < 5e-4,
        "{r:?}"
    );
    let r = Rate::wilson(0, 20);
    assert!(r.lo == 0.0 && (r.hi - 0.1611).abs() < 5e-4, "{r:?}");
}

/// A deterministic uniform(0,1) sequence (SplitMix64), independent of the crates under test.
fn uniforms(seed: u64, n: usize) -> Vec<f64> {
    let mut s = seed;
    (0..n)
        .map(|_| {
            s = s.wrapping_add(0x9E3779B97F4A7C15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        })
        .collect()
}

#[test]
fn calibration_meets_the_rate_on_known_distributions() {
    let s = DecisionSettings {
        warmup_s: 0.0,
        ..DecisionSettings::default()
    };
    // per sample: r iid U(0,1) -> J = 1 - far
    let series: Vec<ResidualSeries> = (0..50)
        .map(|i| ResidualSeries {
            r: uniforms(i, 400),
        })
        .collect();
    let cal = calibrate(&series, &s, 1.0, 1.0, RateBasis::Sample, 0.15).unwrap();
    eprintln!("per-sample J = {} rates {:?}", cal.threshold, cal.rates);
    assert!((cal.threshold - 0.85).abs() < 0.01, "J = {}", cal.threshold);
    assert!(cal.rates.per_sample.value <= 0.15);
    // per run of m = 20 samples: P(max > J) = 1 - J^m -> J = (1 - far)^(1/m)
    let series: Vec<ResidualSeries> = (0..4000)
        .map(|i| ResidualSeries {
            r: uniforms(1000 + i, 20),
        })
        .collect();
    let cal = calibrate(&series, &s, 1.0, 1.0, RateBasis::Run, 0.15).unwrap();
    let expect = 0.85f64.powf(1.0 / 20.0);
    eprintln!("per-run J = {} expected {expect}", cal.threshold);
    assert!(
        (cal.threshold - expect).abs() < 0.002,
        "J = {}",
        cal.threshold
    );
    let rates = false_alarm_rates(&series, &s.with_threshold(cal.threshold), 1.0, 1.0).unwrap();
    assert!(rates.per_run.value <= 0.15 && rates.per_run.value > 0.13);
}

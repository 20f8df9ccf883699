//! Detection in the closed loop: the physics bound (causality), the equilibrium, calibration.

use rampguard_detect::RateBasis;
use rampguard_sim::calibrate::{calibrate_scenario, derived_seed};
use rampguard_sim::{Scenario, run};

fn load(spec: &str, sets: &[&str]) -> Scenario {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Scenario::load_with_overrides(spec, &sets).unwrap()
}

fn residual(sc: &Scenario) -> (Vec<f64>, Vec<f64>, rampguard_sim::RunResult) {
    let r = run(sc, None).unwrap();
    let t = r.timeseries.iter().map(|s| s.signals.t).collect();
    let v = r
        .timeseries
        .iter()
        .map(|s| s.detection.as_ref().unwrap().r)
        .collect();
    (t, v, r)
}

/// An attacked run and its nominal twin (same seed) see the same residual until the attack's
/// effect has travelled most of the segment: nothing reaches the outlet sensor before L/v*. Run
/// with each second-order time integration (`numerics.scheme`).
#[test]
fn attack_is_invisible_at_the_outlet_before_the_transport_time() {
    for scheme in ["rk2", "hancock"] {
        causality_twins(&format!("numerics.scheme={scheme}"));
    }
}

fn causality_twins(scheme: &str) {
    for (preset, v_star) in [("fdi", 8.0), ("dos", 6.0)] {
        let attacked = load(preset, &[scheme]);
        let twin = load(preset, &["attack.kind=none", scheme]);
        let (t, ra, res) = residual(&attacked);
        let (_, rn, _) = residual(&twin);
        let te = res
            .summary
            .attack
            .effective_s
            .expect("the attack takes effect");
        let horizon = te + 0.6 * 1000.0 / v_star;
        let worst = t
            .iter()
            .zip(ra.iter().zip(&rn))
            .filter(|(t, _)| **t <= horizon)
            .map(|(_, (a, b))| (a - b).abs())
            .fold(0.0, f64::max);
        let later = t
            .iter()
            .zip(ra.iter().zip(&rn))
            .filter(|(t, _)| **t > te + 1.1 * 1000.0 / v_star)
            .map(|(_, (a, b))| (a - b).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "{preset} ({scheme}): effective {te:.1} s; max |r - r_twin| up to +0.6 L/v* = {worst:e}; after +1.1 L/v* = {later:e}"
        );
        assert!(
            worst <= 1e-9,
            "{preset} ({scheme}): the residual moved before the attack could reach the sensor: {worst:e}"
        );
        assert!(
            later > 1e-3,
            "{preset} ({scheme}): the attack never reached the residual"
        );
    }
}

#[test]
fn equilibrium_residual_stays_at_zero() {
    let sc = load("equilibrium", &["numerics.t_end=300"]);
    let (_, r, res) = residual(&sc);
    let worst = r.iter().cloned().fold(0.0, f64::max);
    assert!(worst <= 1e-10, "max r = {worst:e}");
    let d = res.summary.detection.unwrap();
    assert_eq!(d.alarms.len(), 0);
    assert!(!d.detected);
}

#[test]
fn detection_metrics_follow_their_definitions() {
    let sc = load(
        "fdi",
        &["decision.rule=moving-average", "decision.threshold=0.03"],
    );
    let (t, r, res) = residual(&sc);
    let d = res.summary.detection.unwrap();
    let te = res.summary.attack.effective_s.unwrap();
    assert!((te - 300.0).abs() < 0.1);
    // every alarm is after the warm-up; the first at or after te defines the delay
    assert!(d.alarms.iter().all(|&a| a >= d.warmup_s));
    if let Some(first) = d.first_alarm_s {
        assert!(first + 1e-9 >= te);
        assert!((d.delay_s.unwrap() - (first - te)).abs() < 1e-9);
        assert!(d.detected);
    }
    assert_eq!(
        d.alarms_before_effective,
        d.alarms.iter().filter(|&&a| a < te).count()
    );
    // the causal bound is measured against the nominal twin: the outlet flow (the only sensor)
    // stays within 0.1 % of the twin's before it, and leaves that band at it; it lies near the
    // transport time L/v* = 125 s of mode 3 (the reference)
    let tv = d.earliest_visible_s.unwrap();
    assert_eq!(d.causal_bound, "measured");
    assert!((d.nominal_transport_s.unwrap() - 125.0).abs() < 1e-9);
    assert!(tv > te + 0.5 * 125.0 && tv < te + 1.5 * 125.0, "bound {tv}");
    let mut twin_sc = sc.clone();
    twin_sc.attack = Default::default();
    let twin = rampguard_sim::run(&twin_sc, None).unwrap();
    for (a, b) in res.timeseries.iter().zip(&twin.timeseries) {
        let (ya, yb) = (a.signals.y, b.signals.y);
        if a.signals.t < tv {
            assert!(
                (ya - yb).abs() <= 1e-3 * yb,
                "t = {}: departed before the bound",
                a.signals.t
            );
        }
    }
    let after = res
        .timeseries
        .iter()
        .zip(&twin.timeseries)
        .find(|(a, _)| a.signals.t >= tv)
        .unwrap();
    assert!(
        (after.0.signals.y - after.1.signals.y).abs() > 1e-3 * after.1.signals.y,
        "the first sample at or after the bound has departed"
    );
    assert!(d.first_causal_alarm_s.is_none_or(|a| a + 1e-9 >= tv));
    assert_eq!(
        d.alarms_before_bound,
        d.alarms.iter().filter(|&&a| a + 1e-9 < tv).count()
    );
    // the time series carries the columns and they are consistent: r = min |zeta_j|
    for s in &res.timeseries {
        let det = s.detection.as_ref().unwrap();
        let m = det
            .zeta
            .iter()
            .map(|z| z.abs())
            .fold(f64::INFINITY, f64::min);
        assert!((m - det.r).abs() < 1e-15);
    }
    assert_eq!(t.len(), r.len());
}

#[test]
fn calibration_meets_its_target_on_the_nominal_runs() {
    let sc = load(
        "fdi",
        &["numerics.t_end=400", "numerics.dx=10", "numerics.order=1"],
    );
    let rep = calibrate_scenario(&sc, 6, 0.15, RateBasis::Sample).unwrap();
    assert!(
        rep.per_sample_far.value <= 0.15 + 1e-12,
        "{:?}",
        rep.per_sample_far
    );
    assert!(
        rep.per_sample_far.value > 0.10,
        "the smallest threshold should sit near the target"
    );
    assert!(rep.threshold > 0.0);
    assert_eq!(rep.seeds.len(), 6);
    assert_eq!(rep.seeds[0], derived_seed(sc.seed, 0));
    // per-run basis: at most 1 of 6 runs may alarm for a 0.2 target
    let rep_run = calibrate_scenario(&sc, 6, 0.2, RateBasis::Run).unwrap();
    assert!(rep_run.per_run_far.value <= 0.2);
    assert!(
        rep_run.threshold >= rep.threshold,
        "a per-run rate needs a higher threshold"
    );
}

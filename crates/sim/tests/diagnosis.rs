//! The detector's diagnosis (issue 22): attack, sensor fault, or nothing.
//!
//! - A stuck, a zero and a dropped-out 100 m loop without attack are diagnosed as a fault of
//!   that sensor within seconds of the fault, and raise no alarm (their readings are left out
//!   while the test counts, then for good).
//! - An FDI with healthy loops is diagnosed as an attack, with no sensor isolated.
//! - A healthy attack-free run isolates nothing and diagnoses nothing.
//! - With a stuck loop *and* an FDI, the attack is still found by the other sensor.
//!
//! The truth is the scenario: where the fault starts (`sensors[0].fault.start_s`) and whether
//! there is an attack; the detector never sees either.

use rampguard_detect::{Diagnosis, FaultEvidence};
use rampguard_sim::{Scenario, run};

fn fdi_sensors(sets: &[&str]) -> Scenario {
    let mut all = vec!["numerics.dx=10", "numerics.order=1"];
    all.extend_from_slice(sets);
    let sets: Vec<String> = all.iter().map(ToString::to_string).collect();
    Scenario::load_with_overrides("fdi-sensors", &sets).unwrap()
}

#[test]
fn a_failed_loop_is_a_sensor_fault_not_an_attack() {
    for (kind, evidence, within) in [
        ("stuck", FaultEvidence::Stuck, 10.0),
        ("zero", FaultEvidence::Zero, 10.0),
        ("dropout", FaultEvidence::Dropout, 15.0),
    ] {
        let sc = fdi_sensors(&[
            "attack.kind=\"none\"",
            "numerics.t_end=420",
            &format!("sensors[0].fault={{kind=\"{kind}\", start_s=310.0}}"),
        ]);
        let r = run(&sc, None).unwrap();
        let d = r.summary.detection.as_ref().unwrap();
        assert_eq!(d.diagnosis, Diagnosis::SensorFault, "{kind}: {d:?}");
        assert_eq!(d.faulty_sensors, [0], "{kind}");
        let f = d.sensor_faults[0];
        assert_eq!(f.evidence, evidence, "{kind}");
        assert!(
            f.t >= 310.0 && f.t <= 310.0 + within,
            "{kind}: isolated at {}",
            f.t
        );
        assert!(d.alarms.is_empty(), "{kind}: alarms {:?}", d.alarms);
    }
}

#[test]
fn an_fdi_with_healthy_loops_is_an_attack_and_a_healthy_nominal_run_is_nothing() {
    let r = run(&fdi_sensors(&[]), None).unwrap();
    let d = r.summary.detection.as_ref().unwrap();
    assert_eq!(d.diagnosis, Diagnosis::Attack, "{d:?}");
    assert!(d.faulty_sensors.is_empty() && d.sensor_faults.is_empty());
    assert!(d.first_causal_alarm_s.is_some());
    let nominal = run(&fdi_sensors(&["attack.kind=\"none\""]), None).unwrap();
    let d = nominal.summary.detection.as_ref().unwrap();
    assert!(d.faulty_sensors.is_empty(), "{d:?}");
    assert_ne!(d.diagnosis, Diagnosis::SensorFault);
}

#[test]
fn a_stuck_loop_does_not_hide_an_fdi_seen_by_the_other_sensor() {
    let r = run(
        &fdi_sensors(&["sensors[0].fault={kind=\"stuck\", start_s=200.0}"]),
        None,
    )
    .unwrap();
    let d = r.summary.detection.as_ref().unwrap();
    assert_eq!(d.faulty_sensors, [0], "{d:?}");
    assert_eq!(d.diagnosis, Diagnosis::Attack, "{d:?}");
    let te = r.summary.attack.effective_s.unwrap();
    let first = d.first_causal_alarm_s.expect("detected by the outlet");
    assert!(first > te, "{first} after {te}");
}

/// A loop that over-counts by 20 % breaks the conservation of vehicles with the outlet loop:
/// the flow-balance test isolates it (evidence `balance`), after about
/// `h / ((beta - kappa) q) = 15 / ((0.2 - 0.04 x 1.1) 0.9) = 107 s` (bounded here by 300 s),
/// and not before the fault. The same run without the fault isolates nothing.
#[test]
fn a_biased_loop_breaks_the_flow_balance_and_is_isolated() {
    let fault = "sensors[0].fault={kind=\"bias\", start_s=300.0, value=0.2}";
    let sc = fdi_sensors(&["attack.kind=\"none\"", "numerics.t_end=900", fault]);
    let r = run(&sc, None).unwrap();
    let d = r.summary.detection.as_ref().unwrap();
    assert_eq!(d.faulty_sensors, [0], "{d:?}");
    let f = d.sensor_faults[0];
    assert_eq!(f.evidence, FaultEvidence::Balance, "{f:?}");
    assert!(f.t > 300.0 && f.t <= 600.0, "isolated at {}", f.t);
    // the fault's estimated start is after the fault began and before its isolation, and no
    // alarm is left unexplained: the run is a sensor fault
    let since = f.since_s.expect("the balance test estimates the start");
    assert!(since >= 300.0 && since < f.t, "since {since}");
    assert_eq!(d.diagnosis, Diagnosis::SensorFault, "{d:?}");
    let healthy = fdi_sensors(&["attack.kind=\"none\"", "numerics.t_end=900"]);
    let d = run(&healthy, None).unwrap().summary.detection.unwrap();
    assert!(d.sensor_faults.is_empty(), "{d:?}");
}

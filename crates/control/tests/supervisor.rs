//! Supervisor: identification delay and the average dwell-time rule.

use proptest::prelude::*;
use rampguard_control::{Supervisor, SupervisorSettings, SwitchEvent};

const DT: f64 = 0.1;

fn near(a: f64, b: f64) -> bool {
    (a - b).abs() <= 0.5 * DT
}

/// Runs the supervisor for `n` steps of `DT` with `alpha(t)` from `schedule`; returns the log.
fn run(
    settings: SupervisorSettings,
    initial: u32,
    n: usize,
    alpha: impl Fn(f64) -> u32,
) -> Vec<SwitchEvent> {
    let mut sup = Supervisor::new(settings, initial).unwrap();
    for i in 0..n {
        let t = i as f64 * DT;
        sup.step(t, alpha(t));
    }
    sup.switches().to_vec()
}

#[test]
fn defaults_are_documented_values() {
    let s = SupervisorSettings::default();
    assert!(near(s.identification_delay_s, 40.0));
    assert_eq!(s.dwell_n0, 1);
    assert!(near(s.dwell_tau_a_s, 60.0));
    assert!(s.validate("supervisor").is_empty());
}

#[test]
fn switch_happens_exactly_one_delay_after_the_change() {
    // Case I: rain at 210 s, 2 -> 1, identified (and switched) at 250 s.
    let mut sup = Supervisor::new(SupervisorSettings::default(), 2).unwrap();
    let mut first_one = None;
    for i in 0..4000 {
        let t = i as f64 * DT;
        let alpha = if t >= 210.0 - 1e-9 { 1 } else { 2 };
        let sigma = sup.step(t, alpha);
        if sigma == 1 && first_one.is_none() {
            first_one = Some(t);
        }
        if t < 250.0 - 0.5 * DT {
            assert_eq!(sigma, 2, "t = {t}");
            assert_eq!(sup.identified(), 2, "t = {t}");
        }
    }
    let t1 = first_one.expect("switch to mode 1");
    assert!(near(t1, 250.0), "switch at {t1}");
    let log = sup.switches();
    assert_eq!(log.len(), 1);
    assert!(near(log[0].t, 250.0) && log[0].from == 2 && log[0].to == 1);
}

#[test]
fn delay_is_honoured_with_accumulated_time() {
    // Time built by repeated addition (round-off differs from i * dt).
    let mut sup = Supervisor::new(SupervisorSettings::default(), 2).unwrap();
    let mut t = 0.0_f64;
    while t < 300.0 {
        let alpha = if t >= 210.0 - 0.5 * DT { 1 } else { 2 };
        sup.step(t, alpha);
        t += DT;
    }
    let log = sup.switches();
    assert_eq!(log.len(), 1);
    assert!(near(log[0].t, 250.0), "switch at {}", log[0].t);
}

#[test]
fn zero_delay_switches_in_the_same_step() {
    let settings = SupervisorSettings {
        identification_delay_s: 0.0,
        ..SupervisorSettings::default()
    };
    let log = run(settings, 1, 1000, |t| if t >= 50.0 - 1e-9 { 3 } else { 1 });
    assert_eq!(log.len(), 1);
    assert!(near(log[0].t, 50.0));
    assert_eq!((log[0].from, log[0].to), (1, 3));
}

#[test]
fn second_switch_waits_for_the_dwell_time_bucket() {
    // alpha: 1 -> 2 at 100 s, 2 -> 1 at 130 s. Identified at 140 s and 170 s. The first switch
    // (140 s) empties the bucket (N0 = 1); it refills to one token at 140 + 60 = 200 s.
    let log = run(SupervisorSettings::default(), 1, 4000, |t| {
        if (100.0 - 1e-9..130.0 - 1e-9).contains(&t) {
            2
        } else {
            1
        }
    });
    assert_eq!(log.len(), 2, "{log:?}");
    assert!(near(log[0].t, 140.0) && log[0].to == 2);
    assert!(near(log[1].t, 200.0) && log[1].to == 1, "{log:?}");
}

#[test]
fn blocked_switch_is_cancelled_when_the_mode_returns() {
    // 1 -> 2 at 100 s (switch at 140 s), 2 -> 3 at 120 s (identified 160 s, blocked until
    // 200 s), 3 -> 2 at 150 s (identified 190 s): at 200 s identified == sigma == 2, no switch.
    let log = run(SupervisorSettings::default(), 1, 4000, |t| {
        if t < 100.0 - 1e-9 {
            1
        } else if t < 120.0 - 1e-9 {
            2
        } else if t < 150.0 - 1e-9 {
            3
        } else {
            2
        }
    });
    assert_eq!(log.len(), 1, "{log:?}");
    assert!(near(log[0].t, 140.0));
}

#[test]
fn blocked_switch_goes_straight_to_the_current_mode() {
    // 1 -> 2 at 100 (switch at 140), 2 -> 3 at 120 (id 160), 3 -> 1 at 150 (id 190):
    // at 200 s the command goes 2 -> 1 directly, never visiting 3.
    let log = run(SupervisorSettings::default(), 1, 4000, |t| {
        if t < 100.0 - 1e-9 {
            1
        } else if t < 120.0 - 1e-9 {
            2
        } else if t < 150.0 - 1e-9 {
            3
        } else {
            1
        }
    });
    assert_eq!(log.len(), 2, "{log:?}");
    assert!(near(log[1].t, 200.0));
    assert_eq!((log[1].from, log[1].to), (2, 1));
}

#[test]
fn bucket_of_two_allows_a_burst_of_two() {
    let settings = SupervisorSettings {
        dwell_n0: 2,
        ..SupervisorSettings::default()
    };
    // Changes at 100, 110, 120 s -> identified at 140, 150, 160 s. Tokens: 2 (full) -> 1 at
    // 140 s; 1 + 10/60 at 150 s -> switch, 1/6 left; at 160 s 1/3 < 1, so the third switch
    // waits for a whole token: 150 + 60 (1 - 1/6) = 200 s.
    let log = run(settings, 1, 4000, |t| {
        if t < 100.0 - 1e-9 {
            1
        } else if t < 110.0 - 1e-9 {
            2
        } else if t < 120.0 - 1e-9 {
            3
        } else {
            1
        }
    });
    assert_eq!(log.len(), 3, "{log:?}");
    assert!(near(log[0].t, 140.0) && near(log[1].t, 150.0));
    assert!(near(log[2].t, 200.0), "{log:?}");
}

#[test]
fn settings_validation_names_the_field() {
    let bad = |s: SupervisorSettings| s.validate("supervisor")[0].path.clone();
    let d = SupervisorSettings::default();
    assert_eq!(
        bad(SupervisorSettings {
            identification_delay_s: -1.0,
            ..d
        }),
        "supervisor.identification_delay_s"
    );
    assert_eq!(
        bad(SupervisorSettings {
            identification_delay_s: f64::INFINITY,
            ..d
        }),
        "supervisor.identification_delay_s"
    );
    assert_eq!(
        bad(SupervisorSettings { dwell_n0: 0, ..d }),
        "supervisor.dwell_n0"
    );
    assert_eq!(
        bad(SupervisorSettings {
            dwell_tau_a_s: 0.0,
            ..d
        }),
        "supervisor.dwell_tau_a_s"
    );
    assert_eq!(
        bad(SupervisorSettings {
            dwell_tau_a_s: f64::NAN,
            ..d
        }),
        "supervisor.dwell_tau_a_s"
    );
    assert!(Supervisor::new(d, 0).is_err());
}

#[test]
fn settings_deserialize_with_defaults() {
    let s: SupervisorSettings = serde_json::from_str(r#"{"dwell_n0": 3}"#).unwrap();
    assert_eq!(s.dwell_n0, 3);
    assert!(near(s.identification_delay_s, 40.0));
    assert!(serde_json::from_str::<SupervisorSettings>(r#"{"dwell": 3}"#).is_err());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// For random alpha schedules the switch log never exceeds N0 + (t2 - t1)/tau_a switches
    /// in any interval [t1, t2] (checked on every pair of logged switches, which is the worst
    /// case), and sigma only ever takes values alpha took.
    #[test]
    fn dwell_bound_holds_on_every_interval(
        changes in prop::collection::vec((1u32..=4, 1u32..400), 0..40),
        n0 in 1u32..=3,
        tau_a in 5.0f64..120.0,
        delay in 0.0f64..60.0,
    ) {
        let settings = SupervisorSettings {
            identification_delay_s: delay,
            dwell_n0: n0,
            dwell_tau_a_s: tau_a,
        };
        // Piecewise constant alpha: each entry is (mode, duration in steps).
        let mut schedule = Vec::new();
        for &(mode, steps) in &changes {
            for _ in 0..steps {
                schedule.push(mode);
            }
        }
        schedule.extend(std::iter::repeat_n(1, 2000));
        let mut sup = Supervisor::new(settings, 1).unwrap();
        for (i, &a) in schedule.iter().enumerate() {
            let s = sup.step(i as f64 * DT, a);
            prop_assert!(s == 1 || changes.iter().any(|&(m, _)| m == s));
            prop_assert!(sup.tokens() >= 0.0 && sup.tokens() <= f64::from(n0) + 1e-12);
        }
        let log = sup.switches();
        for i in 0..log.len() {
            prop_assert!(log[i].from != log[i].to);
            for j in i..log.len() {
                let count = (j - i + 1) as f64;
                let bound = f64::from(n0) + (log[j].t - log[i].t) / tau_a;
                prop_assert!(count <= bound + 1e-6,
                    "{} switches in [{}, {}], bound {}", count, log[i].t, log[j].t, bound);
            }
        }
        // alpha ends with 200 s of mode 1: once identified (delay) and a token is back
        // (at most tau_a), sigma follows it.
        if delay + tau_a < 199.0 {
            prop_assert_eq!(sup.sigma(), 1);
        }
    }
}

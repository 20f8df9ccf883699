//! Channel: attacks on the switching command, effective time, validation.

use rampguard_attack::{AttackError, AttackKind, AttackSettings, Channel};
use rampguard_control::{Supervisor, SupervisorSettings};

const DT: f64 = 0.1;

fn near(a: f64, b: f64) -> bool {
    (a - b).abs() <= 0.5 * DT
}

/// Transmits `sigma(t)` for `n` steps; returns `(t, sigma, sigma~)` per step.
fn run(ch: &mut Channel, n: usize, sigma: impl Fn(f64) -> u32) -> Vec<(f64, u32, u32)> {
    (0..n)
        .map(|i| {
            let t = i as f64 * DT;
            let s = sigma(t);
            (t, s, ch.transmit(t, s))
        })
        .collect()
}

fn after(t: f64, event: f64) -> bool {
    t >= event - 1e-9
}

#[test]
fn no_attack_passes_sigma_through() {
    let mut ch = Channel::new(AttackSettings::none(), 3).unwrap();
    let out = run(&mut ch, 3000, |t| 1 + ((t / 37.0) as u32) % 3);
    assert!(out.iter().all(|&(_, s, r)| s == r));
    assert!(ch.effective_time().is_none());
    let mut p = Channel::passthrough();
    assert_eq!(p.transmit(0.0, 2), 2);
}

#[test]
fn dos_case_one_the_switch_at_onset_never_arrives() {
    // Case I: rain at 210 s, delay 40 s: the supervisor issues 2 -> 1 at 250 s = t_a.
    let mut sup = Supervisor::new(SupervisorSettings::default(), 2).unwrap();
    let mut ch = Channel::new(AttackSettings::dos(250.0, None), 3).unwrap();
    for i in 0..5000 {
        let t = i as f64 * DT;
        let alpha = if after(t, 210.0) { 1 } else { 2 };
        let sigma = sup.step(t, alpha);
        let applied = ch.transmit(t, sigma);
        assert_eq!(applied, 2, "t = {t}");
    }
    assert_eq!(sup.sigma(), 1);
    assert!(near(sup.switches()[0].t, 250.0));
    let te = ch.effective_time().expect("effective");
    assert!(near(te, 250.0), "effective at {te}");
}

#[test]
fn dos_holds_the_last_command_received_before_onset_and_ends() {
    let mut ch = Channel::new(AttackSettings::dos(100.0, Some(200.0)), 3).unwrap();
    // sigma: 1 until 60 s, 3 until 100 s (exclusive), 2 from 100 s (issued at t_a exactly),
    // 1 from 150 s.
    let out = run(&mut ch, 3000, |t| {
        if !after(t, 60.0) {
            1
        } else if !after(t, 100.0) {
            3
        } else if !after(t, 150.0) {
            2
        } else {
            1
        }
    });
    for &(t, s, r) in &out {
        if after(t, 100.0) && !after(t, 200.0) {
            assert_eq!(r, 3, "t = {t}: held command");
        } else {
            assert_eq!(r, s, "t = {t}: passthrough");
        }
    }
    assert!(near(ch.effective_time().unwrap(), 100.0));
}

#[test]
fn dos_from_the_first_step_holds_the_boot_command() {
    let mut ch = Channel::new(AttackSettings::dos(0.0, None), 3).unwrap();
    let out = run(&mut ch, 1000, |t| if after(t, 50.0) { 3 } else { 1 });
    assert!(out.iter().all(|&(_, _, r)| r == 1));
    assert!(near(ch.effective_time().unwrap(), 50.0));
}

#[test]
fn fdi_injects_from_onset_and_ends() {
    let mut ch = Channel::new(AttackSettings::fdi(120.0, Some(180.0), 3), 3).unwrap();
    let out = run(&mut ch, 3000, |_| 1);
    for &(t, s, r) in &out {
        let active = after(t, 120.0) && !after(t, 180.0);
        assert_eq!(r, if active { 3 } else { s }, "t = {t}");
    }
    // Exactly at the onset step the command is already replaced.
    let at_onset = out.iter().find(|&&(t, _, _)| near(t, 120.0)).unwrap();
    assert_eq!(at_onset.2, 3);
    assert!(near(ch.effective_time().unwrap(), 120.0));
}

#[test]
fn fdi_whose_target_equals_sigma_is_never_effective() {
    let mut ch = Channel::new(AttackSettings::fdi(50.0, None, 2), 3).unwrap();
    let out = run(&mut ch, 2000, |_| 2);
    assert!(out.iter().all(|&(_, s, r)| s == r));
    assert!(ch.effective_time().is_none());
}

#[test]
fn fdi_effective_time_is_the_first_difference() {
    // Target 2 equals sigma until sigma leaves 2 at 130 s.
    let mut ch = Channel::new(AttackSettings::fdi(100.0, None, 2), 3).unwrap();
    run(&mut ch, 2000, |t| if after(t, 130.0) { 1 } else { 2 });
    assert!(near(ch.effective_time().unwrap(), 130.0));
}

#[test]
fn replay_reproduces_the_recorded_sequence_shifted_and_looped() {
    // Record [20, 80): sigma = 1 on [0, 50), 2 on [50, 300). Replay from 200 s: the 60 s
    // window plays back 1 for 30 s, then 2 for 30 s, looping: 1 on [200, 230), 2 on [230, 260),
    // 1 on [260, 290), ... until the end at 320 s.
    let settings = AttackSettings::replay(20.0, 80.0, 200.0, Some(320.0));
    let mut ch = Channel::new(settings, 3).unwrap();
    let sigma = |t: f64| if after(t, 50.0) { 2 } else { 1 };
    let out = run(&mut ch, 4000, sigma);
    for &(t, s, r) in &out {
        if after(t, 200.0) && !after(t, 320.0) {
            let recorded_t = 20.0 + (t - 200.0 + 1e-9).rem_euclid(60.0);
            assert_eq!(r, sigma(recorded_t), "t = {t} (plays {recorded_t})");
        } else {
            assert_eq!(r, s, "t = {t}");
        }
    }
    let at = |time: f64| out.iter().find(|&&(t, _, _)| near(t, time)).unwrap().2;
    assert_eq!(at(200.0), 1);
    assert_eq!(at(229.9), 1);
    assert_eq!(at(230.0), 2);
    assert_eq!(at(259.9), 2);
    assert_eq!(at(260.0), 1);
    assert_eq!(at(320.0), 2);
    assert!(near(ch.effective_time().unwrap(), 200.0));
    assert_eq!(ch.recording().len(), 2);
}

#[test]
fn replay_with_accumulated_time_matches_step_for_step() {
    // A recorded pattern with a one-step blip, replayed with t built by repeated addition.
    let settings = AttackSettings::replay(10.0, 20.0, 30.0, None);
    let mut ch = Channel::new(settings, 3).unwrap();
    let pattern = |k: i64| {
        if k == 105 || (150..160).contains(&k) {
            3
        } else {
            1
        }
    };
    let mut t = 0.0_f64;
    let mut got = Vec::new();
    for k in 0..600_i64 {
        let s = if k < 300 { pattern(k) } else { 2 };
        got.push(ch.transmit(t, s));
        t += DT;
    }
    // From step 300 (t = 30 s), step k plays recorded step 100 + (k - 300) mod 100.
    for (k, &r) in got.iter().enumerate().skip(300) {
        let k = k as i64;
        assert_eq!(r, pattern(100 + (k - 300) % 100), "step {k}");
    }
}

#[test]
fn attack_settings_deserialize_lowercase() {
    let s: AttackSettings =
        serde_json::from_str(r#"{"kind": "fdi", "onset_s": 250.0, "target_mode": 3}"#).unwrap();
    assert_eq!(s.kind, AttackKind::Fdi);
    assert_eq!(s.target_mode, Some(3));
    assert!(s.end_s.is_none());
    for (text, kind) in [
        ("none", AttackKind::None),
        ("dos", AttackKind::Dos),
        ("fdi", AttackKind::Fdi),
        ("replay", AttackKind::Replay),
    ] {
        let k: AttackKind = serde_json::from_str(&format!("\"{text}\"")).unwrap();
        assert_eq!(k, kind);
        assert_eq!(serde_json::to_string(&kind).unwrap(), format!("\"{text}\""));
    }
    assert!(serde_json::from_str::<AttackSettings>(r#"{"kind": "DoS"}"#).is_err());
    assert!(serde_json::from_str::<AttackSettings>(r#"{"knd": "dos"}"#).is_err());
}

/// The first problem's path, or `Ok(())`.
fn check(e: Vec<rampguard_model::FieldError>) -> Result<(), String> {
    e.first().map_or(Ok(()), |e| Err(e.path.clone()))
}

#[test]
fn validation_names_the_field() {
    let v = |s: AttackSettings| check(s.validate("attack", 3));
    // every key given is checked, whether the kind uses it or not
    let junk = AttackSettings {
        kind: AttackKind::None,
        onset_s: Some(f64::NAN),
        end_s: Some(-5.0),
        target_mode: Some(99),
        record_start_s: Some(10.0),
        record_end_s: Some(1.0),
    };
    let paths: Vec<String> = junk
        .validate("attack", 3)
        .into_iter()
        .map(|e| e.path)
        .collect();
    assert_eq!(
        paths,
        [
            "attack.onset_s",
            "attack.end_s",
            "attack.target_mode",
            "attack.record_end_s"
        ]
    );
    assert!(Channel::new(junk, 3).is_err());
    // keys the kind does not use are checked by their own rules only: a DoS with a valid
    // target and recording window is fine (the window need not precede its onset)
    let dos_with_extras = AttackSettings {
        kind: AttackKind::Dos,
        onset_s: Some(5.0),
        end_s: None,
        target_mode: Some(2),
        record_start_s: Some(10.0),
        record_end_s: Some(20.0),
    };
    assert!(v(dos_with_extras).is_ok());
    let dos_with_nan = AttackSettings {
        record_start_s: Some(f64::NAN),
        ..dos_with_extras
    };
    assert_eq!(v(dos_with_nan).unwrap_err(), "attack.record_start_s");
    // kind = none requires nothing
    assert!(v(AttackSettings::none()).is_ok());

    assert_eq!(
        v(AttackSettings::dos(-1.0, None)).unwrap_err(),
        "attack.onset_s"
    );
    assert_eq!(
        v(AttackSettings::dos(f64::INFINITY, None)).unwrap_err(),
        "attack.onset_s"
    );
    assert_eq!(
        v(AttackSettings::dos(100.0, Some(100.0))).unwrap_err(),
        "attack.end_s"
    );
    assert_eq!(
        v(AttackSettings::dos(100.0, Some(f64::NAN))).unwrap_err(),
        "attack.end_s"
    );

    let missing = AttackSettings {
        kind: AttackKind::Fdi,
        onset_s: Some(1.0),
        ..AttackSettings::none()
    };
    let e = missing.validate("attack", 3);
    assert_eq!(e.len(), 1);
    assert_eq!(e[0].value, "(missing)");
    assert_eq!(e[0].path, "attack.target_mode");
    // a missing onset is named too, and every problem is reported at once
    let e = AttackSettings {
        kind: AttackKind::Fdi,
        ..AttackSettings::none()
    }
    .validate("attack", 3);
    let paths: Vec<&str> = e.iter().map(|e| e.path.as_str()).collect();
    assert_eq!(paths, ["attack.onset_s", "attack.target_mode"]);
    assert_eq!(
        v(AttackSettings::fdi(1.0, None, 0)).unwrap_err(),
        "attack.target_mode"
    );
    assert_eq!(
        v(AttackSettings::fdi(1.0, None, 4)).unwrap_err(),
        "attack.target_mode"
    );
    assert!(v(AttackSettings::fdi(1.0, None, 3)).is_ok());

    assert!(v(AttackSettings::replay(10.0, 20.0, 20.0, None)).is_ok());
    assert_eq!(
        v(AttackSettings::replay(20.0, 20.0, 30.0, None)).unwrap_err(),
        "attack.record_end_s"
    );
    assert_eq!(
        v(AttackSettings::replay(10.0, 40.0, 30.0, None)).unwrap_err(),
        "attack.record_end_s"
    );
    assert_eq!(
        v(AttackSettings::replay(-1.0, 20.0, 30.0, None)).unwrap_err(),
        "attack.record_start_s"
    );
    let no_start = AttackSettings {
        record_start_s: None,
        ..AttackSettings::replay(1.0, 2.0, 3.0, None)
    };
    assert_eq!(v(no_start).unwrap_err(), "attack.record_start_s");
    let no_end = AttackSettings {
        record_end_s: None,
        ..AttackSettings::replay(1.0, 2.0, 3.0, None)
    };
    assert_eq!(v(no_end).unwrap_err(), "attack.record_end_s");

    let e = Channel::new(AttackSettings::fdi(1.0, None, 4), 3).unwrap_err();
    assert!(e.to_string().contains("attack.target_mode"), "{e}");
    assert_eq!(e.field_name(), "attack.target_mode");
    let _: &AttackError = &e;
}

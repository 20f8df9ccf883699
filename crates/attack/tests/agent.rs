//! AgentChannel: the attacks on an external controller's continuous ramp command.

use rampguard_attack::{AgentChannel, AttackSettings};
use rampguard_control::{ProportionalLaw, RampMeter};

const DT: f64 = 0.5;

fn meter() -> RampMeter {
    RampMeter::new(vec![
        ProportionalLaw::new(1.0, 0.6),
        ProportionalLaw::new(2.0, 0.7),
    ])
    .unwrap()
}

/// Sends `u(t)` for `n` steps at `y_meas = 0.9`, `q_s = 0.5`; returns `(t, sent, applied)`.
fn run(ch: &mut AgentChannel, n: usize, u: impl Fn(f64) -> f64) -> Vec<(f64, f64, f64)> {
    let m = meter();
    (0..n)
        .map(|i| {
            let t = i as f64 * DT;
            ch.set_command(u(t)).unwrap();
            let out = ch.transmit(t, &m, 0.9, 0.5);
            assert_eq!(out.q_demand.to_bits(), (0.5 + out.u_applied).to_bits());
            (t, out.u_nominal, out.u_applied)
        })
        .collect()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-12
}

#[test]
fn without_attack_the_meter_applies_the_agent_command() {
    let mut ch = AgentChannel::new(AttackSettings::none(), &meter(), 0.0).unwrap();
    let out = run(&mut ch, 100, |t| (t / 10.0).sin() * 0.3);
    assert!(out.iter().all(|&(_, s, a)| close(s, a)));
    assert!(ch.effective_time().is_none());
}

#[test]
fn dos_holds_the_last_command_received_before_onset_until_the_end() {
    let attack = AttackSettings::dos(10.0, Some(20.0));
    let mut ch = AgentChannel::new(attack, &meter(), 0.0).unwrap();
    let out = run(&mut ch, 60, |t| 0.01 * t);
    for &(t, sent, applied) in &out {
        if (10.0..20.0).contains(&t) {
            // the command of the step before the onset, t = 9.5
            assert!(close(applied, 0.095), "t = {t}: {applied}");
        } else {
            assert!(close(applied, sent), "t = {t}");
        }
    }
    assert!(close(ch.effective_time().unwrap(), 10.0));
}

#[test]
fn fdi_applies_the_target_mode_law_to_the_measurement() {
    let attack = AttackSettings::fdi(5.0, None, 2);
    let mut ch = AgentChannel::new(attack, &meter(), 0.0).unwrap();
    let out = run(&mut ch, 30, |_| 0.25);
    let law2 = -2.0 * (0.9 - 0.7);
    for &(t, sent, applied) in &out {
        assert!(close(sent, 0.25));
        let want = if t >= 5.0 { law2 } else { 0.25 };
        assert!(close(applied, want), "t = {t}: {applied}");
    }
    assert!(close(ch.effective_time().unwrap(), 5.0));
}

#[test]
fn replay_plays_the_recorded_commands_back_looped() {
    // record [2, 6): commands 0.02 t, played from 10 s with period 4 s
    let attack = AttackSettings::replay(2.0, 6.0, 10.0, None);
    let mut ch = AgentChannel::new(attack, &meter(), 0.0).unwrap();
    let out = run(&mut ch, 40, |t| 0.02 * t);
    assert_eq!(ch.recording().len(), 8); // 2.0, 2.5, ..., 5.5
    for &(t, sent, applied) in &out {
        if t >= 10.0 {
            let tr = 2.0 + (t - 10.0) % 4.0;
            assert!(close(applied, 0.02 * tr), "t = {t}: {applied}");
        } else {
            assert!(close(applied, sent));
        }
    }
}

#[test]
fn bounds_clamp_and_non_finite_commands_are_refused() {
    let m = RampMeter::new(vec![
        ProportionalLaw::new(1.0, 0.6).with_bounds(Some(-0.2), Some(0.3)),
    ])
    .unwrap();
    let mut ch = AgentChannel::new(AttackSettings::none(), &m, 5.0).unwrap();
    assert!(close(ch.command(), 0.3));
    ch.set_command(-1.0).unwrap();
    assert!(close(ch.command(), -0.2));
    let e = ch.set_command(f64::NAN).unwrap_err();
    assert_eq!(e.field_name(), "u");
    assert!(
        close(ch.command(), -0.2),
        "a refused command changes nothing"
    );
    let bad = AttackSettings::fdi(1.0, None, 9);
    let e = AgentChannel::new(bad, &m, 0.0).unwrap_err();
    assert_eq!(e.field_name(), "attack.target_mode");
}

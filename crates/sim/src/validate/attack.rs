//! `[attack]`: its own rules for the chosen kind, the onset before `numerics.t_end`, and keys
//! the kind ignores (warnings).

use rampguard_attack::AttackKind;
use rampguard_model::field::num;

use super::{Facts, Problems};
use crate::scenario::Scenario;

pub(super) fn check(s: &Scenario, p: &mut Problems, f: &Facts) {
    let (t_end, n_modes) = (f.t_end, f.constants.len() as u32);
    let a = &s.attack;
    // every key given is checked (its own rules), whether the kind uses it or not
    let errors = a.validate("attack", n_modes);
    let onset_ok = !errors.iter().any(|e| e.path == "attack.onset_s");
    p.add(errors);
    if a.kind == AttackKind::None {
        return; // the rules against the run's clock and schedule concern an attack only
    }
    let onset = a.onset_s.filter(|_| onset_ok);
    if let (Some(on), Some(te)) = (onset, t_end)
        && on >= te
    {
        p.err(
            "attack.onset_s",
            num(on),
            format!("must be < numerics.t_end = {}", num(te)),
        );
    }
    match a.kind {
        AttackKind::Fdi => {
            if let (Some(j), Some(on)) = (a.target_mode, onset)
                && (1..=n_modes).contains(&j)
                && s.schedule.mode_at(on) == j
            {
                p.warn(
                    "attack.target_mode",
                    format!(
                        "mode {j} is the traffic mode at the onset ({} s): the injection only \
                     matters if the supervisor would switch away from it",
                        num(on)
                    ),
                );
            }
        }
        AttackKind::Replay => {
            if a.target_mode.is_some() {
                p.warn("attack.target_mode", "ignored unless attack.kind = fdi");
            }
        }
        AttackKind::Dos => {
            for (key, set) in [
                ("attack.target_mode", a.target_mode.is_some()),
                ("attack.record_start_s", a.record_start_s.is_some()),
                ("attack.record_end_s", a.record_end_s.is_some()),
            ] {
                if set {
                    p.warn(key, "ignored when attack.kind = dos");
                }
            }
        }
        AttackKind::None => {}
    }
}

//! `[control]` and `[supervisor]`: their own rules, then each gain against its mode's critical
//! gain at the worst `v_f` (an error, or a warning with `control.allow_unstable`); the paper's
//! sign is a warning.

use rampguard_model::field::num;

use super::{Facts, Problems};
use crate::scenario::Scenario;

pub(super) fn check(s: &Scenario, p: &mut Problems, f: &Facts, k_crit: Option<&[Option<f64>]>) {
    let (m, constants) = (f.constants.len(), &f.constants);
    let ctl = &s.control;
    let ctl_errors = ctl.validate("control", m);
    for (i, &k) in ctl.gains.iter().enumerate() {
        let path = format!("control.gains[{i}]");
        if ctl_errors.iter().any(|e| e.path == path) || constants.get(i).is_none_or(Option::is_none)
        {
            continue;
        }
        let Some(kc) = k_crit.and_then(|kc| kc.get(i).copied().flatten()) else {
            continue;
        };
        if k >= kc {
            let reason = format!("k >= k_crit = {kc:.4} at the worst v_f");
            if ctl.allow_unstable {
                p.warn(
                    &path,
                    format!(
                        "k = {} is unstable ({reason}); allowed by control.allow_unstable",
                        num(k)
                    ),
                );
            } else {
                p.err(
                    &path,
                    num(k),
                    format!(
                        "is unstable: {reason} (set control.allow_unstable = true to run anyway)"
                    ),
                );
            }
        }
    }
    p.add(ctl_errors);
    if s.control.sign == rampguard_model::FeedbackSign::Paper {
        p.warn(
            "control.sign",
            "paper: U = +k (y - q*) feeds the outflow back positively; the loop diverges for k > 1",
        );
    }
    p.add(s.supervisor.validate("supervisor"));
}

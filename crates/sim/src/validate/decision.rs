//! `[decision]`: its own rules; a warm-up not before `numerics.t_end` is a warning.

use rampguard_model::field::num;

use super::{Facts, Problems};
use crate::scenario::Scenario;

pub(super) fn check(s: &Scenario, p: &mut Problems, f: &Facts) {
    let t_end = f.t_end;
    let dc = &s.decision;
    let dc_errors = dc.validate("decision");
    let warm_ok = !dc_errors.iter().any(|e| e.path == "decision.warmup_s");
    p.add(dc_errors);
    if warm_ok
        && let Some(te) = t_end
        && dc.warmup_s >= te
    {
        p.warn(
            "decision.warmup_s",
            format!(
                "{} s is not before numerics.t_end = {} s: no alarm can be raised",
                num(dc.warmup_s),
                num(te)
            ),
        );
    }
}

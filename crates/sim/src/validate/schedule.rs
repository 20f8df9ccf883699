//! `[schedule]`: the initial mode and every change name a mode; changes strictly increasing in
//! time; a change at or after `numerics.t_end` (never reached) and a change to the active mode
//! are warnings.

use rampguard_model::field::num;

use super::{Facts, Problems};
use crate::scenario::Scenario;

pub(super) fn check(s: &Scenario, p: &mut Problems, f: &Facts) {
    let t_end = f.t_end;
    let (id_ok, id_rule) = (|id: u32| f.is_mode_id(id), f.id_rule());
    let s = &s.schedule;
    if !id_ok(s.initial_mode) {
        p.err(
            "schedule.initial_mode",
            s.initial_mode.to_string(),
            id_rule.clone(),
        );
    }
    let mut prev_t: Option<f64> = None;
    let mut prev_mode = s.initial_mode;
    for (i, ch) in s.changes.iter().enumerate() {
        let path = format!("schedule.changes[{i}].t");
        if ch.t.is_finite() && ch.t >= 0.0 {
            if let Some(pt) = prev_t
                && ch.t <= pt
            {
                p.err(
                    &path,
                    num(ch.t),
                    format!(
                        "must be > schedule.changes[{}].t = {} (strictly increasing)",
                        i - 1,
                        num(pt)
                    ),
                );
            }
            if let Some(te) = t_end
                && ch.t >= te
            {
                // a shortened run of a longer schedule (a day preset at a smaller t_end)
                p.warn(
                    &path,
                    format!(
                        "{} is at or after numerics.t_end = {}: never reached",
                        num(ch.t),
                        num(te)
                    ),
                );
            }
            prev_t = Some(ch.t);
        } else {
            p.err(&path, num(ch.t), "must be finite and >= 0");
        }
        let mpath = format!("schedule.changes[{i}].mode");
        if !id_ok(ch.mode) {
            p.err(&mpath, ch.mode.to_string(), id_rule.clone());
        } else if ch.mode == prev_mode {
            p.warn(
                &mpath,
                format!("mode {} is already active: no change", ch.mode),
            );
        }
        prev_mode = ch.mode;
    }
}

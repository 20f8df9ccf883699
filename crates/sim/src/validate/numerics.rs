//! `[numerics]`: its own rules, then the cell size against the segment.

use super::{ARZ_MIN_CELLS, Facts, Problems, check_grid};
use crate::scenario::Scenario;
use rampguard_model::field::join;

/// Fills `f.t_end` (`None` when invalid: the schedule and the attack refer to it), `f.dx_ok` and
/// `f.numerics_ok`.
pub(super) fn check(s: &Scenario, p: &mut Problems, f: &mut Facts) {
    let length = s.segment.length;
    // --- numerics (t_end first: the schedule and the attack refer to it)
    let n = &s.numerics;
    let num_errors = n.validate("numerics");
    let bad = |key: &str| num_errors.iter().any(|e| e.path == join("numerics", key));
    f.t_end = (!bad("t_end")).then_some(n.t_end);
    f.dx_ok = !bad("dx");
    f.numerics_ok = p.add(num_errors.clone());
    if f.dx_ok && f.length_ok {
        f.dx_ok = check_grid(p, "numerics.dx", n.dx, length, ARZ_MIN_CELLS);
    }
}

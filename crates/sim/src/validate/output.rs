//! `[output]`: its own rules; intervals finer than the loop or the grid are warnings.

use rampguard_model::field::num;

use super::{Facts, Problems};
use crate::scenario::Scenario;

pub(super) fn check(s: &Scenario, p: &mut Problems, f: &Facts) {
    let (clock, dx_ok, n) = (f.clock, f.dx_ok, &s.numerics);
    let o = &s.output;
    let o_errors = o.validate("output");
    let o_dt_ok = !o_errors.iter().any(|e| e.path == "output.dt");
    let o_fdx_ok = !o_errors.iter().any(|e| e.path == "output.fields_dx");
    p.add(o_errors);
    if o_dt_ok
        && let Some(c) = clock
        && o.dt < c.loop_dt
    {
        p.warn(
            "output.dt",
            format!(
                "{} s is shorter than the time step {} s: every step is recorded",
                num(o.dt),
                num(c.loop_dt)
            ),
        );
    }
    if o_fdx_ok && dx_ok && o.fields_dx < n.dx {
        p.warn(
            "output.fields_dx",
            format!(
                "{} m is finer than numerics.dx = {} m: every cell is recorded",
                num(o.fields_dx),
                num(n.dx)
            ),
        );
    }
}

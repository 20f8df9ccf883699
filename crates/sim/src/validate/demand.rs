//! `[demand]`: the profiles' own rules, and the mainline peak (with `uncertainty.mainline`'s
//! perturbation) within 150 % of the largest mode capacity; ramp arrivals with the paper's
//! meter (which has no ramp queue) are a warning.

use rampguard_model::field::num;

use super::{Facts, MAX_DEMAND_OVER_CAPACITY, Problems, capacity};
use crate::scenario::Scenario;

/// The section's rules (nothing without `[demand]`).
pub(super) fn check(s: &Scenario, p: &mut Problems, f: &Facts) {
    let Some(d) = &s.demand else { return };
    if !p.add(d.validate("demand")) || !f.mainline_ok || !f.seg_ok {
        return;
    }
    let u = &s.uncertainty;
    let peak = if u.enabled && u.mainline.enabled {
        u.mainline.peak()
    } else {
        1.0
    };
    let cap = f
        .constants
        .iter()
        .flatten()
        .map(|k| capacity(k.v_f, s.segment.rho_max, s.segment.gamma))
        .fold(0.0, f64::max);
    let demand = d.mainline_peak() / 3600.0 * peak;
    if cap > 0.0 && demand > MAX_DEMAND_OVER_CAPACITY * cap {
        p.err(
            "demand.mainline",
            format!("peak {} veh/h", num(d.mainline_peak())),
            format!(
                "with uncertainty.mainline's perturbation gives {} veh/s, more than \
                 {MAX_DEMAND_OVER_CAPACITY} x the largest mode capacity {} veh/s",
                num(demand),
                num(cap)
            ),
        );
    }
    if !d.ramp.is_empty() && s.control.meter == rampguard_control::MeterKind::Paper {
        p.warn(
            "demand.ramp",
            "the paper's meter adds U to the mainline inflow and has no ramp queue: the ramp \
             arrivals are not simulated with it",
        );
    }
}

//! `[uncertainty]`: each source's own rules, the `v_f` half-width below every mode's `v_f`, and
//! the largest mainline demand within 150 % of every mode's capacity.

use rampguard_model::field::num;

use super::{Facts, MAX_DEMAND_OVER_CAPACITY, Problems, capacity};
use crate::scenario::Scenario;

/// The sources' own rules and the half-width; fills `f.hw_in_range` and `f.mainline_ok`.
pub(super) fn check(s: &Scenario, p: &mut Problems, f: &mut Facts) {
    let u = &s.uncertainty;
    let u_errors = u.validate("uncertainty");
    let hw_ok = !u_errors
        .iter()
        .any(|e| e.path == "uncertainty.v_f.half_width");
    f.mainline_ok = !u_errors
        .iter()
        .any(|e| e.path.starts_with("uncertainty.mainline."));
    p.add(u_errors);
    f.hw_in_range = hw_ok;
    if hw_ok {
        let min_vf = s
            .modes
            .iter()
            .map(|m| m.v_f)
            .filter(|v| v.is_finite() && *v > 0.0)
            .fold(f64::INFINITY, f64::min);
        if min_vf.is_finite() && u.v_f.half_width >= min_vf {
            f.hw_in_range = false;
            p.err(
                "uncertainty.v_f.half_width",
                num(u.v_f.half_width),
                format!(
                    "must be < the smallest modes[i].v_f = {} (v_f must stay positive)",
                    num(min_vf)
                ),
            );
        }
    }
}

/// The largest demand `q*(1 + offset + amplitude)` of every mode within
/// [`MAX_DEMAND_OVER_CAPACITY`] times its capacity (`uncertainty.mainline.offset` named).
pub(super) fn check_demand(s: &Scenario, p: &mut Problems, f: &Facts) {
    let (mainline_ok, seg_ok, constants) = (f.mainline_ok, f.seg_ok, &f.constants);
    let u = &s.uncertainty;
    if mainline_ok && seg_ok {
        let peak = if u.enabled && u.mainline.enabled {
            u.mainline.peak()
        } else {
            1.0
        };
        for (i, k) in constants.iter().enumerate() {
            let Some(k) = k else { continue };
            let cap = capacity(k.v_f, s.segment.rho_max, s.segment.gamma);
            let demand = k.q_star * peak;
            if demand > MAX_DEMAND_OVER_CAPACITY * cap {
                p.err(
                    "uncertainty.mainline.offset",
                    num(u.mainline.offset),
                    format!(
                        "with amplitude {} gives a demand of {} veh/s in mode {}, more than \
                         {MAX_DEMAND_OVER_CAPACITY} x its capacity {} veh/s",
                        num(u.mainline.amplitude),
                        num(demand),
                        i + 1,
                        num(cap)
                    ),
                );
                break;
            }
        }
    }
}

//! `[segment]` and `[[modes]]`: the segment's own rules, then each mode's against it, its id
//! (sorted, exactly `1..=m`), its equilibrium and regime (warnings) and its capacity; the modes'
//! constants feed the rules of the other sections.

use rampguard_model::ModelError;
use rampguard_model::field::{join, num};

use super::{EQUILIBRIUM_TOLERANCE, Facts, Problems, capacity};
use crate::scenario::Scenario;

/// Fills `f.length_ok`, `f.rho_max_ok`, `f.seg_ok` and `f.constants` (each mode's constants at
/// its nominal `v_f`, `None` where the mode is invalid).
pub(super) fn check(s: &Scenario, p: &mut Problems, f: &mut Facts) {
    p.errors
        .extend(crate::scenario::plain_name_error("name", &s.name));
    let seg_errors = s.segment.validate("segment");
    f.length_ok = !seg_errors.iter().any(|e| e.path == "segment.length");
    f.rho_max_ok = !seg_errors.iter().any(|e| e.path == "segment.rho_max");
    f.seg_ok = p.add(seg_errors);
    let (rho_max_ok, seg_ok) = (f.rho_max_ok, f.seg_ok);
    // --- modes
    let m = s.modes.len();
    if m == 0 {
        p.err("modes", "[]", "must list at least one mode");
    }
    f.constants = vec![None; m];
    for (i, mode) in s.modes.iter().enumerate() {
        let prefix = format!("modes[{i}]");
        let expected = i as u32 + 1;
        if mode.id != expected {
            let rule = match s.modes[..i].iter().position(|o| o.id == mode.id) {
                Some(j) => format!("duplicates modes[{j}].id (mode ids must be unique)"),
                None => format!(
                    "must be {expected}: modes are listed sorted by id, with ids exactly 1..={m}"
                ),
            };
            p.err(join(&prefix, "id"), mode.id.to_string(), rule);
        }
        // the mode's own rules need only rho_max of the segment
        let mut seg = s.segment;
        if !rho_max_ok {
            seg.rho_max = f64::INFINITY;
        }
        if !p.add(mode.validate(&prefix, &seg)) || !seg_ok {
            continue;
        }
        let mut model_mode = mode.clone();
        model_mode.id = expected; // names errors by position
        match model_mode.constants(&s.segment, 0.0) {
            Ok(k) => {
                if k.equilibrium_gap.abs() > EQUILIBRIUM_TOLERANCE {
                    p.warn(
                        join(&prefix, "v_star"),
                        format!(
                            "v_star = {} is not the equilibrium V(rho_star) = {} (gap {:.3e} m/s): \
                             the uniform state (rho_star, v_star) is not a steady state of the plant",
                            num(k.v_star),
                            num(k.v_star + k.equilibrium_gap),
                            k.equilibrium_gap
                        ),
                    );
                }
                if !k.is_congested() {
                    p.warn(
                        prefix.clone(),
                        format!(
                            "not congested (lambda1 = {} >= 0): the detector design assumes \
                             lambda1 < 0 < lambda2",
                            num(k.lambda1)
                        ),
                    );
                }
                let finite = [k.v_star, k.p_star, k.h, k.l, k.c, k.lambda1]
                    .iter()
                    .all(|x| x.is_finite());
                let cap = capacity(k.v_f, s.segment.rho_max, s.segment.gamma);
                if finite && k.q_star > cap {
                    p.err(
                        join(&prefix, "v_f"),
                        num(mode.v_f),
                        format!(
                            "gives a capacity of {} veh/s, below the mode's q* = rho* v* = {} veh/s",
                            num(cap),
                            num(k.q_star)
                        ),
                    );
                } else if finite {
                    f.constants[i] = Some(k);
                } else {
                    p.err(
                        join(&prefix, "v_f"),
                        num(mode.v_f),
                        "gives non-finite linearization constants",
                    );
                }
            }
            Err(ModelError::Invalid(e)) => p.errors.push(e),
        }
    }
}

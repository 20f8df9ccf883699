//! `[detector]`: its own rules, its cell size against the segment, and the backstepping bank's
//! outlet flow sensor.

use rampguard_detect::DetectorKind;
use rampguard_model::Quantity;

use super::{ARZ_MIN_CELLS, Facts, Problems, check_grid};
use crate::scenario::Scenario;

pub(super) fn check(s: &Scenario, p: &mut Problems, f: &Facts) {
    let (length_ok, length) = (f.length_ok, s.segment.length);
    let d = &s.detector;
    let d_errors = d.validate("detector");
    let ddx_ok = !d_errors.iter().any(|e| e.path == "detector.dx");
    p.add(d_errors);
    if let Some(ddx) = d.dx
        && ddx_ok
        && length_ok
    {
        check_grid(p, "detector.dx", ddx, length, 1);
    }
    let nl_dx = d.nonlinear.dx;
    if length_ok && nl_dx.is_finite() && nl_dx > 0.0 {
        check_grid(p, "detector.nonlinear.dx", nl_dx, length, ARZ_MIN_CELLS);
    }
    if d.kind == DetectorKind::Backstepping
        && !s.sensors.is_empty()
        && !s.sensors.iter().any(|s| {
            s.measures.contains(&Quantity::Flow)
                && s.position_m.is_finite()
                && (s.position_m - length).abs() <= 1e-9 * length
        })
    {
        p.err(
            "sensors",
            format!("{} sensors", s.sensors.len()),
            "must include an outlet flow sensor (position_m = segment.length, measures \
             \"flow\") for detector.kind = \"backstepping\", which reads y",
        );
    }
}

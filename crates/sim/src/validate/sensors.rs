//! `[[sensors]]`: each sensor's own rules against the segment length; the outlet flow sensor is
//! the meter's measurement `y`, so it takes the noise level of `uncertainty.noise`.

use rampguard_model::Quantity;
use rampguard_model::field::{join, num};

use super::{Facts, Problems};
use crate::scenario::Scenario;

pub(super) fn check(s: &Scenario, p: &mut Problems, f: &Facts) {
    let (length_ok, length, u) = (f.length_ok, s.segment.length, &s.uncertainty);
    for (i, sensor) in s.sensors.iter().enumerate().filter(|_| length_ok) {
        let prefix = format!("sensors[{i}]");
        if !p.add(sensor.validate(&prefix, length)) {
            continue;
        }
        let outlet_flow = sensor.measures.contains(&Quantity::Flow)
            && (sensor.position_m - length).abs() <= 1e-9 * length;
        if outlet_flow
            && let Some(l) = sensor.noise_level
            && l.to_bits() != u.noise.level.to_bits()
        {
            p.err(
                join(&prefix, "noise_level"),
                num(l),
                format!(
                    "must be left out (or equal uncertainty.noise.level = {}): the outlet flow \
                     is the meter's own measurement y",
                    num(u.noise.level)
                ),
            );
        }
    }
}

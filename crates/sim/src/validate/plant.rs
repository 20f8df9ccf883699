//! `[plant]`: its own rules ([`crate::scenario::PlantSettings::validate`]), its lists against the
//! modes and the sensors (at most one entry each), and the road against the modes: every
//! `rho_star` below the road's jam density, a positive equilibrium speed `V(rho*)` on the road,
//! and the `v_f` half-width below the road's smallest free-flow speed.

use rampguard_model::field::num;

use super::{Facts, Problems};
use crate::road::Road;
use crate::scenario::Scenario;

/// Fills `f.plant_ok` (the road can be resolved: the clock reads it).
pub(super) fn check(s: &Scenario, p: &mut Problems, f: &mut Facts) {
    let pl = &s.plant;
    f.plant_ok = p.add(pl.validate("plant"));
    let m = s.modes.len();
    if pl.modes.len() > m {
        f.plant_ok = false;
        p.err(
            "plant.modes",
            format!("{} entries", pl.modes.len()),
            format!("must have at most one entry per mode ({m}), in mode order"),
        );
    }
    let n_sensors = s.sensor_list().len();
    if pl.sensors.len() > n_sensors {
        f.plant_ok = false;
        p.err(
            "plant.sensors",
            format!("{} entries", pl.sensors.len()),
            format!(
                "must have at most one entry per sensor of [[sensors]] ({n_sensors}, the outlet \
                 flow sensor when none is listed), in order"
            ),
        );
    }
    if !(f.plant_ok && f.seg_ok && f.modes_ok()) || pl.is_default() {
        return;
    }
    let road = Road::of(s);
    for (i, mode) in s.modes.iter().enumerate() {
        if !(mode.rho_star < road.segment.rho_max) {
            f.plant_ok = false;
            p.err(
                "plant.rho_max",
                num(road.segment.rho_max),
                format!(
                    "must be > modes[{i}].rho_star = {} (the outlet density must be below the \
                     road's jam density)",
                    num(mode.rho_star)
                ),
            );
            return;
        }
        let v_eq = road.diagram(i, 0.0).eq_speed(mode.rho_star);
        if !(v_eq > 0.0 && v_eq.is_finite()) {
            f.plant_ok = false;
            p.err(
                format!("plant.modes[{i}].v_f"),
                num(road.modes[i].v_f),
                format!(
                    "gives the road an equilibrium speed V(rho*) = {} m/s at modes[{i}].rho_star \
                     = {}: it must be > 0",
                    num(v_eq),
                    num(mode.rho_star)
                ),
            );
        }
    }
    let hw = s.uncertainty.v_f.half_width;
    let min_vf = road
        .modes
        .iter()
        .map(|m| m.v_f)
        .fold(f64::INFINITY, f64::min);
    if f.hw_in_range && hw >= min_vf {
        f.hw_in_range = false;
        p.err(
            "uncertainty.v_f.half_width",
            num(hw),
            format!(
                "must be < the road's smallest free-flow speed {} m/s (plant.modes[i].v_f): \
                 v_f must stay positive",
                num(min_vf)
            ),
        );
    }
}

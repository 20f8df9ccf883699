//! `[initial]`: its own rule, then the perturbed initial state below the jam density.

use rampguard_model::Grid;
use rampguard_model::field::num;

use super::{Facts, Problems};
use crate::scenario::Scenario;

pub(super) fn check(s: &Scenario, p: &mut Problems, f: &Facts) {
    let (dx_ok, constants, length, n) = (f.dx_ok, &f.constants, s.segment.length, &s.numerics);
    let init_ok = p.add(s.initial.validate("initial"));
    if init_ok
        && dx_ok
        && let Some(Some(k)) = s
            .schedule
            .initial_mode
            .checked_sub(1)
            .and_then(|i| constants.get(i as usize))
    {
        let a = s.initial.perturbation;
        let grid = Grid::with_dx(length, n.dx);
        let jam = s.segment.rho_max;
        let rho_max0 = grid
            .centres()
            .iter()
            .map(|x| {
                let th = std::f64::consts::TAU * x / length;
                k.q_star * (1.0 + a * th.sin()) / (k.v_star * (1.0 + a * th.cos()))
            })
            .fold(0.0, f64::max);
        if !(rho_max0 < jam) {
            p.err(
                "initial.perturbation",
                num(a),
                format!(
                    "puts the initial density q/v up to {} veh/m, not below the jam density \
                     segment.rho_max = {} veh/m (mode {} has rho* = {})",
                    num(rho_max0),
                    num(jam),
                    s.schedule.initial_mode,
                    num(k.rho_star)
                ),
            );
        }
    }
}

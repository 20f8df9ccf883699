//! State access for model copies used as estimators (`rampguard_detect::nonlinear`): cell-wise
//! corrections (nudging) without resetting the accounting, the free-flow speed of the diagram,
//! and the inlet's regime. Nothing here changes how the plant steps.

use super::{ArzPlant, StepError};
use crate::FundamentalDiagram;

impl ArzPlant {
    /// `p(rho)` of the current diagram, without `powf` when `gamma = 1` (`(v_f/rho_m) rho`, the
    /// stages' form).
    fn pressure_fast(&self, rho: f64) -> f64 {
        if self.fd.is_linear() {
            self.fd.v_f / self.fd.rho_max * rho
        } else {
            self.fd.pressure(rho)
        }
    }

    /// Changes the free-flow speed of the diagram and the outlet density like
    /// [`ArzPlant::set_diagram`] (density and speed kept, `m = rho (v + p_new(rho))`), without
    /// `powf` when `gamma = 1`.
    pub fn set_free_flow_speed(&mut self, v_f: f64, rho_out: f64) {
        let old = self.fd;
        let new = FundamentalDiagram { v_f, ..old };
        if old.is_linear() {
            let (a_old, a_new) = (old.v_f / old.rho_max, v_f / old.rho_max);
            for (r, m) in self.rho.iter().zip(self.m.iter_mut()) {
                // m = r (v + a_old r) -> r (v + a_new r) = m + (a_new - a_old) r^2
                *m += (a_new - a_old) * r * r;
            }
            self.fd = new;
            self.rho_out = rho_out;
        } else {
            self.set_diagram(new, rho_out);
        }
    }

    /// Sets cell `i` from density and velocity (`m = rho (v + p(rho))`), leaving the accounting
    /// alone (an estimator's correction is not traffic). `rho` must be in `(0, rho_m]` and `v`
    /// finite and `>= 0`.
    pub fn set_cell(&mut self, i: usize, rho: f64, v: f64) -> Result<(), StepError> {
        if i >= self.grid.n {
            return Err(StepError::Setting {
                field: "cell",
                value: i as f64,
                rule: "must be < the number of cells",
            });
        }
        if !(rho > 0.0 && rho <= self.fd.rho_max) {
            return Err(StepError::BadDensity {
                t: self.t,
                cell: i,
                value: rho,
            });
        }
        if !(v.is_finite() && v >= 0.0) {
            return Err(StepError::NegativeVelocity {
                t: self.t,
                cell: i,
                value: v,
            });
        }
        self.rho[i] = rho;
        self.m[i] = rho * (v + self.pressure_fast(rho));
        Ok(())
    }

    /// Density and velocity of cell `i` (`None` out of range): `v = m/rho - p(rho)`, or `v_f`
    /// in a vacuum cell (`rho <= 1e-12 rho_m`, as the stages see it).
    pub fn cell(&self, i: usize) -> Option<(f64, f64)> {
        let r = *self.rho.get(i)?;
        let vac = super::vacuum::VACUUM_FRACTION * self.fd.rho_max;
        let v = if r > vac {
            self.m[i] / r - self.pressure_fast(r)
        } else {
            self.fd.v_f
        };
        Some((r, v))
    }

    /// Sets the ramp queue \[veh\] (clamped at 0) leaving the accounting alone.
    pub fn correct_queue(&mut self, queue: f64) {
        self.queue = if queue > 0.0 { queue } else { 0.0 };
    }

    /// True when the first cell is in free flow (`lambda1 = v - rho p'(rho) >= 0`): the inlet branch
    /// that admits the demand at its free-flow equilibrium state.
    pub fn inlet_free(&self) -> bool {
        let Some((r, v)) = self.cell(0) else {
            return false;
        };
        v - self.fd.rho_dp(self.pressure_fast(r)) >= 0.0
    }
}

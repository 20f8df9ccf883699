//! What sensors read off the state between steps: the outlet flux `y = q(L)` and the readings of
//! a [`SensorLayout`] (see [`crate::sensor`]), computed with the traces the stages use.

use super::ArzPlant;
use super::boundaries::outlet_flux;
use super::flux::hll;
use super::pressure::{Pressure, PressureLaw};
use super::reconstruction::slope_at;
use super::settings::Order;
use super::vacuum::velocity;
use crate::limiters::{mc, minmod};
use crate::sensor::{Quantity, SensorLayout};

impl ArzPlant {
    /// Outlet flux `y = q(L, t) = rho_out (w_N - p(rho_out))` [veh/s] at the current state.
    ///
    /// `w_N` is the trace the outlet flux uses: the cell average (first order) or the limited
    /// reconstruction at the face (second order).
    pub fn outflow(&self) -> f64 {
        match PressureLaw::of(&self.fd) {
            PressureLaw::Linear(pr) => self.outflow_with(pr),
            PressureLaw::Power(pr) => self.outflow_with(pr),
            PressureLaw::Triangular(pr) => self.outflow_with(pr),
        }
    }

    /// [`ArzPlant::outflow`] with the pressure law the stages use (no allocation, no `powf` on
    /// the `gamma = 1` path).
    fn outflow_with<P: Pressure>(&self, pr: P) -> f64 {
        let n = self.grid.n;
        let (rho_vac, v_f) = (self.rho_vac(), self.fd.v_f);
        let vel = |i: usize| velocity(pr, self.rho[i], self.m[i], rho_vac, v_f);
        let (rho_end, v_end) = match self.settings.order {
            Order::First => (self.rho[n - 1], vel(n - 1)),
            Order::Second => {
                let r = &self.rho[n - 3..];
                let v = [vel(n - 3), vel(n - 2), vel(n - 1)];
                let s_rho = minmod(r[2] - r[1], mc(r[1] - r[0], r[2] - r[1]));
                let s_v = minmod(v[2] - v[1], mc(v[1] - v[0], v[2] - v[1]));
                (r[2] + 0.5 * s_rho, v[2] + 0.5 * s_v)
            }
        };
        outlet_flux(pr, rho_end, v_end, self.rho_out).0
    }

    /// The noise-free readings of `layout` at the current state, in channel order (see
    /// [`crate::sensor`]): flow at interface `j` is the outlet flux [`ArzPlant::outflow`] at
    /// `j = n` and the HLL flux `F_rho(U_{j-1/2}^-, U_{j-1/2}^+)` of the neighbouring traces
    /// elsewhere; speed and density are the cell's `v = m/rho - p(rho)` and `rho`.
    ///
    /// `out` must have `layout.len()` entries (the layout must be resolved on this grid).
    pub fn measure(&self, layout: &SensorLayout, out: &mut [f64]) {
        match PressureLaw::of(&self.fd) {
            PressureLaw::Linear(pr) => self.measure_with(pr, layout, out),
            PressureLaw::Power(pr) => self.measure_with(pr, layout, out),
            PressureLaw::Triangular(pr) => self.measure_with(pr, layout, out),
        }
    }

    fn measure_with<P: Pressure>(&self, pr: P, layout: &SensorLayout, out: &mut [f64]) {
        let n = self.grid.n;
        debug_assert_eq!(layout.cells(), n, "layout resolved on another grid");
        let (rho_vac, v_f) = (self.rho_vac(), self.fd.v_f);
        let vel = |i: usize| velocity(pr, self.rho[i], self.m[i], rho_vac, v_f);
        let rho = |i: usize| self.rho[i];
        for (o, c) in out.iter_mut().zip(layout.channels()) {
            *o = match c.quantity {
                Quantity::Density => self.rho[c.index.min(n - 1)],
                Quantity::Speed => vel(c.index.min(n - 1)),
                Quantity::Flow if c.index >= n => self.outflow_with(pr),
                Quantity::Flow => {
                    let (l, r) = (c.index.max(1) - 1, c.index.max(1));
                    let (mut rl, mut vl, mut rr, mut vr) = (rho(l), vel(l), rho(r), vel(r));
                    if self.settings.order == Order::Second {
                        rl += 0.5 * slope_at(rho, n, l);
                        vl += 0.5 * slope_at(vel, n, l);
                        rr -= 0.5 * slope_at(rho, n, r);
                        vr -= 0.5 * slope_at(vel, n, r);
                    }
                    hll(pr, rl, vl, rr, vr).0
                }
            };
        }
    }

    /// Outlet velocity `v(L) = y / rho_out` [m/s] in the congested case.
    pub fn outlet_speed(&self) -> f64 {
        self.outflow() / self.rho_out
    }
    /// Outlet density `rho(L) = rho^alpha` [veh/m].
    pub fn outlet_density(&self) -> f64 {
        self.rho_out
    }
}

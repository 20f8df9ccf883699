//! The `(W, V)` change of variables of the paper (Sec. II) and the linear hyperbolic plant of one
//! mode.
//!
//! With `q~ = q - q*`, `v~ = v - v*` (eqs. `newVariableW`, `newVariableV`):
//!
//! ```text
//! W = e^{x/(tau v*)} [ q~ - (q* h/(gamma p*)) v~ ],      V = (q*/(gamma p*)) v~,
//! ```
//!
//! the linearized ARZ system becomes (eqs. `omegaF`-`y_omegaNUF`)
//!
//! ```text
//! W_t = -v* W_x + eta_W,                 V_t = v* h V_x + beta(x) W + eta_V,
//! W(0,t) = -h V(0,t) + (q_in - q*),      V(L,t) = l W(L,t),       y = q* + c W(L,t).
//! ```
//!
//! Derivation check (done by hand and by the tests): `z = q~ - h V = e^{-x/(tau v*)} W` obeys
//! `z_t = -v* z_x - z/tau` and `V_t = v* h V_x - z/tau`; the outlet condition `rho(L) = rho*`
//! linearizes to `q~(L) = (q*/v*) v~(L)`, i.e. `V(L) = l W(L)` and `q~(L) = c W(L)`.
//!
//! [`LinearPlant`] discretizes the system by finite volumes on `n` uniform cells, `W` upwinded
//! from the left (it travels downstream at `v*`), `V` from the right (upstream at `v* h`).

use crate::ModeConstants;
use crate::limiters::minmod;

/// The change of variables `(q~, v~) <-> (W, V)` of one mode and the matching map of the
/// in-domain forcing `(eta_q, eta_v) <-> (eta_W, eta_V)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Linearization {
    /// Equilibrium flux `q*` [veh/s].
    pub q_star: f64,
    /// Linearization speed `v*` [m/s].
    pub v_star: f64,
    /// `gamma p*` [m/s].
    pub gamma_p_star: f64,
    /// `h = (gamma p* - v*)/v*`.
    pub h: f64,
    /// Relaxation time `tau` \[s\].
    pub tau: f64,
}

impl Linearization {
    /// The transformation of the mode whose constants are `consts`.
    pub fn new(consts: &ModeConstants) -> Self {
        Self {
            q_star: consts.q_star,
            v_star: consts.v_star,
            gamma_p_star: consts.gamma * consts.p_star,
            h: consts.h,
            tau: consts.tau,
        }
    }

    /// The weight `e^{x/(tau v*)}` at position `x` \[m\].
    pub fn weight(&self, x: f64) -> f64 {
        (x / (self.tau * self.v_star)).exp()
    }

    /// `q* h/(gamma p*)` [veh/m]: the coefficient of `v~` inside `W`.
    pub fn coupling(&self) -> f64 {
        self.q_star * self.h / self.gamma_p_star
    }

    /// `q*/(gamma p*)` [veh/m]: the scale of `V`.
    pub fn v_scale(&self) -> f64 {
        self.q_star / self.gamma_p_star
    }

    /// `(W, V)` at `x` from the nonlinear variables `(q, v)`:
    /// `W = e^{x/(tau v*)} [q~ - (q* h/(gamma p*)) v~]`, `V = (q*/(gamma p*)) v~`.
    pub fn to_wv(&self, x: f64, q: f64, v: f64) -> (f64, f64) {
        let qt = q - self.q_star;
        let vt = v - self.v_star;
        (
            self.weight(x) * (qt - self.coupling() * vt),
            self.v_scale() * vt,
        )
    }

    /// The inverse map: `v = v* + (gamma p*/q*) V`, `q = q* + e^{-x/(tau v*)} W + h V`.
    pub fn from_wv(&self, x: f64, w: f64, vv: f64) -> (f64, f64) {
        let vt = vv / self.v_scale();
        let qt = w / self.weight(x) + self.coupling() * vt;
        (self.q_star + qt, self.v_star + vt)
    }

    /// In-domain forcing in the new variables:
    /// `eta_W = e^{x/(tau v*)} [eta_q - (q* h/(gamma p*)) eta_v]`, `eta_V = (q*/(gamma p*)) eta_v`.
    pub fn forcing_to_wv(&self, x: f64, eta_q: f64, eta_v: f64) -> (f64, f64) {
        (
            self.weight(x) * (eta_q - self.coupling() * eta_v),
            self.v_scale() * eta_v,
        )
    }

    /// Inverse of [`Self::forcing_to_wv`]:
    /// `eta_v = (gamma p*/q*) eta_V`, `eta_q = e^{-x/(tau v*)} eta_W + (q* h/(gamma p*)) eta_v`.
    pub fn forcing_from_wv(&self, x: f64, eta_w: f64, eta_vv: f64) -> (f64, f64) {
        let ev = eta_vv / self.v_scale();
        (eta_w / self.weight(x) + self.coupling() * ev, ev)
    }
}

/// Accuracy of the [`LinearPlant`] scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum LinearOrder {
    /// Donor-cell upwind, explicit Euler. Boundary values are the adjacent cell values.
    First,
    /// MUSCL with minmod slopes, SSP-RK2 (Heun). Boundary values are the reconstructed face
    /// values.
    Second,
}

impl LinearOrder {
    /// The largest Courant number `max(v*, v* h) dt/dx` accepted by [`LinearPlant::new`]:
    /// 1 for first order, 1/2 for second order (the TVD limit of MUSCL-minmod).
    pub fn max_cfl(self) -> f64 {
        match self {
            Self::First => 1.0,
            Self::Second => 0.5,
        }
    }
}

/// Errors of the linear plant. Each variant names the numbers involved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinearError {
    /// The time step exceeds the CFL limit `cfl dx / max(v*, v* h)`.
    #[error("dt = {dt} s exceeds the CFL limit dt_max = {dt_max} s (cfl = {cfl}, dx = {dx} m)")]
    CflViolated {
        /// Requested step \[s\].
        dt: f64,
        /// Largest admissible step \[s\].
        dt_max: f64,
        /// Courant number limit used.
        cfl: f64,
        /// Cell size \[m\].
        dx: f64,
    },
    /// A state value became NaN or infinite.
    #[error("non-finite state at t = {t} s in cell {cell}")]
    NonFinite {
        /// Time of the step that produced it \[s\].
        t: f64,
        /// Index of the first offending cell (`n + i` for `V_i`).
        cell: usize,
    },
    /// A parameter out of its admissible range.
    #[error("{name} = {value} {rule}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The rule it breaks.
        rule: &'static str,
    },
    /// A profile or forcing slice of the wrong length.
    #[error("{name} has length {got}, expected {expected} (one value per cell)")]
    LengthMismatch {
        /// Which argument.
        name: &'static str,
        /// Expected length `n`.
        expected: usize,
        /// Actual length.
        got: usize,
    },
}

/// The linear hyperbolic system of one mode, discretized by upwind finite volumes.
///
/// Cells `i = 0..n`, `dx = L/n`, centres `x_i = (i + 1/2) dx`. The state holds cell values
/// `W_i`, `V_i`. Boundary data:
///
/// - inlet: `W(0) = -h V(0) + (q_in - q*)`, with `V(0)` the (reconstructed) value of cell 0 at
///   the face `x = 0`;
/// - outlet: `V(L) = l W(L)`, with `W(L)` the (reconstructed) value of cell `n-1` at `x = L`;
/// - output `y = q* + c W(L)`, the same `W(L)`.
///
/// First order: `W(L) = W_{n-1}`, `V(0) = V_0`. Second order: `W(L) = W_{n-1} + s_{n-1}/2`,
/// `V(0) = V_0 - s_0/2` with one-sided slopes at the ends.
///
/// The source `beta(x_i) W_i` and the forcing are evaluated at cell centres. `step` does not
/// allocate.
#[derive(Debug, Clone)]
pub struct LinearPlant {
    consts: ModeConstants,
    lin: Linearization,
    order: LinearOrder,
    n: usize,
    dx: f64,
    dt: f64,
    t: f64,
    w: Vec<f64>,
    v: Vec<f64>,
    // Workspace (sized n).
    w_stage: Vec<f64>,
    v_stage: Vec<f64>,
    dw: Vec<f64>,
    dv: Vec<f64>,
    eta_w: Vec<f64>,
    eta_v: Vec<f64>,
    beta: Vec<f64>,
    weight: Vec<f64>,
}

macro_rules! ctx {
    ($s:ident, $forced:expr) => {
        RhsCtx {
            order: $s.order,
            v_star: $s.consts.v_star,
            h: $s.consts.h,
            l: $s.consts.l,
            dx: $s.dx,
            beta: &$s.beta,
            eta: if $forced {
                Some((&$s.eta_w, &$s.eta_v))
            } else {
                None
            },
        }
    };
}

impl LinearPlant {
    /// A plant at rest (`W = V = 0`, `t = 0`) with `n` cells and fixed step `dt`, Courant limit
    /// [`LinearOrder::max_cfl`].
    pub fn new(
        consts: ModeConstants,
        n: usize,
        dt: f64,
        order: LinearOrder,
    ) -> Result<Self, LinearError> {
        Self::with_cfl(consts, n, dt, order, order.max_cfl())
    }

    /// As [`Self::new`] with an explicit Courant limit `cfl` (checked: `max(v*, v* h) dt/dx <=
    /// cfl`).
    pub fn with_cfl(
        consts: ModeConstants,
        n: usize,
        dt: f64,
        order: LinearOrder,
        cfl: f64,
    ) -> Result<Self, LinearError> {
        let min_cells = match order {
            LinearOrder::First => 1,
            LinearOrder::Second => 2,
        };
        if n < min_cells {
            return Err(LinearError::InvalidParameter {
                name: "n",
                value: n as f64,
                rule: "must be >= 1 (first order) or >= 2 (second order)",
            });
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(LinearError::InvalidParameter {
                name: "dt",
                value: dt,
                rule: "must be finite and > 0",
            });
        }
        if !(cfl.is_finite() && cfl > 0.0) {
            return Err(LinearError::InvalidParameter {
                name: "cfl",
                value: cfl,
                rule: "must be finite and > 0",
            });
        }
        for (name, value) in [
            ("consts.v_star", consts.v_star),
            ("consts.h", consts.h),
            ("consts.tau", consts.tau),
            ("consts.length", consts.length),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(LinearError::InvalidParameter {
                    name,
                    value,
                    rule: "must be finite and > 0 (congested regime needs h > 0)",
                });
            }
        }
        let dx = consts.length / n as f64;
        let speed = consts.v_star.max(consts.v_star * consts.h);
        let dt_max = cfl * dx / speed;
        if dt > dt_max * (1.0 + 1e-12) {
            return Err(LinearError::CflViolated {
                dt,
                dt_max,
                cfl,
                dx,
            });
        }
        let lin = Linearization::new(&consts);
        let xs = (0..n).map(|i| (i as f64 + 0.5) * dx);
        let beta = xs.clone().map(|x| consts.beta(x)).collect();
        let weight = xs.map(|x| lin.weight(x)).collect();
        Ok(Self {
            consts,
            lin,
            order,
            n,
            dx,
            dt,
            t: 0.0,
            w: vec![0.0; n],
            v: vec![0.0; n],
            w_stage: vec![0.0; n],
            v_stage: vec![0.0; n],
            dw: vec![0.0; n],
            dv: vec![0.0; n],
            eta_w: vec![0.0; n],
            eta_v: vec![0.0; n],
            beta,
            weight,
        })
    }

    /// Sets the state from cell-centre profiles of the nonlinear variables `q`, `v`.
    pub fn set_from_primitive(&mut self, q: &[f64], v: &[f64]) -> Result<(), LinearError> {
        self.check_len("q", q.len())?;
        self.check_len("v", v.len())?;
        for i in 0..self.n {
            let (w, vv) = self.lin.to_wv(self.cell_centre(i), q[i], v[i]);
            self.w[i] = w;
            self.v[i] = vv;
        }
        Ok(())
    }

    /// Sets the state directly in `(W, V)`.
    pub fn set_wv(&mut self, w: &[f64], v: &[f64]) -> Result<(), LinearError> {
        self.check_len("w", w.len())?;
        self.check_len("v", v.len())?;
        self.w.copy_from_slice(w);
        self.v.copy_from_slice(v);
        Ok(())
    }

    /// Writes the cell-centre profiles of `q`, `v` into `q`, `v` (each of length `n`).
    pub fn primitive(&self, q: &mut [f64], v: &mut [f64]) -> Result<(), LinearError> {
        self.check_len("q", q.len())?;
        self.check_len("v", v.len())?;
        for i in 0..self.n {
            let (qq, vv) = self.lin.from_wv(self.cell_centre(i), self.w[i], self.v[i]);
            q[i] = qq;
            v[i] = vv;
        }
        Ok(())
    }

    /// Sets the clock.
    pub fn set_time(&mut self, t: f64) {
        self.t = t;
    }

    fn check_len(&self, name: &'static str, got: usize) -> Result<(), LinearError> {
        if got == self.n {
            Ok(())
        } else {
            Err(LinearError::LengthMismatch {
                name,
                expected: self.n,
                got,
            })
        }
    }

    /// Advances one step `dt` with inflow `q_in` held over the step and optional forcing
    /// `(eta_q, eta_v)` at the cell centres (held over the step).
    pub fn step(
        &mut self,
        q_in: f64,
        forcing: Option<(&[f64], &[f64])>,
    ) -> Result<(), LinearError> {
        self.step_with_inflow(|_, _| q_in, forcing)
    }

    /// Advances one step with the inflow given at each Runge-Kutta stage by
    /// `inflow(t_stage, y_stage)`, where `y_stage = q* + c W(L)` of the stage state. This gives a
    /// time-dependent inflow and an output feedback (`q_in = q_s + U(y)`) without a one-step
    /// delay. The forcing is held over the step (pass its mid-step value for second order).
    pub fn step_with_inflow<F: FnMut(f64, f64) -> f64>(
        &mut self,
        mut inflow: F,
        forcing: Option<(&[f64], &[f64])>,
    ) -> Result<(), LinearError> {
        let forced = match forcing {
            Some((eq, ev)) => {
                self.check_len("eta_q", eq.len())?;
                self.check_len("eta_v", ev.len())?;
                for i in 0..self.n {
                    let (a, b) = self.lin.forcing_to_wv(self.cell_centre(i), eq[i], ev[i]);
                    self.eta_w[i] = a;
                    self.eta_v[i] = b;
                }
                true
            }
            None => false,
        };
        let dt = self.dt;
        match self.order {
            LinearOrder::First => {
                let y = self.consts.q_star + self.consts.c * Self::w_outlet(self.order, &self.w);
                let u = inflow(self.t, y) - self.consts.q_star;
                Self::rhs(
                    ctx!(self, forced),
                    u,
                    &self.w,
                    &self.v,
                    &mut self.dw,
                    &mut self.dv,
                );
                for i in 0..self.n {
                    self.w[i] += dt * self.dw[i];
                    self.v[i] += dt * self.dv[i];
                }
            }
            LinearOrder::Second => {
                // Stage 1: u1 = u + dt L(u).
                let y = self.consts.q_star + self.consts.c * Self::w_outlet(self.order, &self.w);
                let u = inflow(self.t, y) - self.consts.q_star;
                Self::rhs(
                    ctx!(self, forced),
                    u,
                    &self.w,
                    &self.v,
                    &mut self.dw,
                    &mut self.dv,
                );
                for i in 0..self.n {
                    self.w_stage[i] = self.w[i] + dt * self.dw[i];
                    self.v_stage[i] = self.v[i] + dt * self.dv[i];
                }
                // Stage 2: u_new = (u + u1 + dt L(u1)) / 2.
                let y1 =
                    self.consts.q_star + self.consts.c * Self::w_outlet(self.order, &self.w_stage);
                let u1 = inflow(self.t + dt, y1) - self.consts.q_star;
                Self::rhs(
                    ctx!(self, forced),
                    u1,
                    &self.w_stage,
                    &self.v_stage,
                    &mut self.dw,
                    &mut self.dv,
                );
                for i in 0..self.n {
                    self.w[i] = 0.5 * (self.w[i] + self.w_stage[i] + dt * self.dw[i]);
                    self.v[i] = 0.5 * (self.v[i] + self.v_stage[i] + dt * self.dv[i]);
                }
            }
        }
        self.t += dt;
        if let Some(cell) = self.w.iter().position(|x| !x.is_finite()) {
            return Err(LinearError::NonFinite { t: self.t, cell });
        }
        if let Some(cell) = self.v.iter().position(|x| !x.is_finite()) {
            return Err(LinearError::NonFinite {
                t: self.t,
                cell: self.n + cell,
            });
        }
        Ok(())
    }

    /// `W(L)` from the cell values, order-consistent.
    fn w_outlet(order: LinearOrder, w: &[f64]) -> f64 {
        let n = w.len();
        match order {
            LinearOrder::First => w[n - 1],
            LinearOrder::Second => w[n - 1] + 0.5 * (w[n - 1] - w[n - 2]),
        }
    }

    /// `V(0)` from the cell values, order-consistent.
    fn v_inlet(order: LinearOrder, v: &[f64]) -> f64 {
        match order {
            LinearOrder::First => v[0],
            LinearOrder::Second => v[0] - 0.5 * (v[1] - v[0]),
        }
    }

    /// Semi-discrete right-hand side; `u = q_in - q*`.
    fn rhs(ctx: RhsCtx<'_>, u: f64, w: &[f64], v: &[f64], dw: &mut [f64], dv: &mut [f64]) {
        let n = w.len();
        let a = ctx.v_star / ctx.dx;
        let b = ctx.v_star * ctx.h / ctx.dx;
        let w_l = Self::w_outlet(ctx.order, w);
        let v_0 = Self::v_inlet(ctx.order, v);
        let w_b = -ctx.h * v_0 + u;
        let v_b = ctx.l * w_l;
        match ctx.order {
            LinearOrder::First => {
                let mut w_left = w_b;
                for i in 0..n {
                    dw[i] = -a * (w[i] - w_left);
                    w_left = w[i];
                }
                for i in 0..n {
                    let right = if i + 1 < n { v[i + 1] } else { v_b };
                    dv[i] = b * (right - v[i]) + ctx.beta[i] * w[i];
                }
            }
            LinearOrder::Second => {
                // W: face value at i+1/2 from the left, W_i + s_i/2; ghost W_{-1} = 2 W_b - W_0,
                // one-sided slope in the last cell.
                let mut flux_left = w_b;
                for i in 0..n {
                    let wm = if i == 0 { 2.0 * w_b - w[0] } else { w[i - 1] };
                    let s = if i + 1 < n {
                        minmod(w[i] - wm, w[i + 1] - w[i])
                    } else {
                        w[i] - wm
                    };
                    let face = w[i] + 0.5 * s;
                    dw[i] = -a * (face - flux_left);
                    flux_left = face;
                }
                // V: face value at i-1/2 from the right, V_i - s_i/2; ghost V_n = 2 V_b - V_{n-1},
                // one-sided slope in the first cell.
                let mut flux_right = v_b;
                for i in (0..n).rev() {
                    let vp = if i + 1 == n {
                        2.0 * v_b - v[n - 1]
                    } else {
                        v[i + 1]
                    };
                    let s = if i > 0 {
                        minmod(v[i] - v[i - 1], vp - v[i])
                    } else {
                        vp - v[i]
                    };
                    let face = v[i] - 0.5 * s;
                    dv[i] = b * (flux_right - face) + ctx.beta[i] * w[i];
                    flux_right = face;
                }
            }
        }
        if let Some((ew, ev)) = ctx.eta {
            for i in 0..n {
                dw[i] += ew[i];
                dv[i] += ev[i];
            }
        }
    }

    /// Output `y = q* + c W(L)` of the current state (`W(L)` as in the boundary condition).
    pub fn output(&self) -> f64 {
        self.consts.q_star + self.consts.c * self.w_at_outlet()
    }

    /// `W(L)` of the current state (last cell value, or its reconstructed face value at second
    /// order).
    pub fn w_at_outlet(&self) -> f64 {
        Self::w_outlet(self.order, &self.w)
    }

    /// `V(0)` of the current state (first cell value, or its reconstructed face value).
    pub fn v_at_inlet(&self) -> f64 {
        Self::v_inlet(self.order, &self.v)
    }

    /// Cell values of `W`.
    pub fn w(&self) -> &[f64] {
        &self.w
    }

    /// Cell values of `V`.
    pub fn v(&self) -> &[f64] {
        &self.v
    }

    /// Current time \[s\].
    pub fn t(&self) -> f64 {
        self.t
    }

    /// Number of cells.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Cell size \[m\].
    pub fn dx(&self) -> f64 {
        self.dx
    }

    /// Time step \[s\].
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Scheme order.
    pub fn order(&self) -> LinearOrder {
        self.order
    }

    /// The mode constants.
    pub fn constants(&self) -> &ModeConstants {
        &self.consts
    }

    /// The change of variables.
    pub fn linearization(&self) -> &Linearization {
        &self.lin
    }

    /// Centre of cell `i` \[m\].
    pub fn cell_centre(&self, i: usize) -> f64 {
        (i as f64 + 0.5) * self.dx
    }

    /// The weight `e^{x_i/(tau v*)}` at the cell centres.
    pub fn weights(&self) -> &[f64] {
        &self.weight
    }
}

#[derive(Clone, Copy)]
struct RhsCtx<'a> {
    order: LinearOrder,
    v_star: f64,
    h: f64,
    l: f64,
    dx: f64,
    beta: &'a [f64],
    eta: Option<(&'a [f64], &'a [f64])>,
}

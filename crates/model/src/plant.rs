//! The nonlinear ARZ plant: conservative finite volume on `U = (rho, m)`, `m = rho w`,
//! `w = v + p(rho)`.
//!
//! ```text
//!   rho_t + (rho v)_x = s_rho
//!   m_t   + (m v)_x   = (rho v_f - m)/tau + s_m          [= rho (V(rho) - v)/tau + s_m]
//! ```
//! `V(rho) = v_f - p(rho)`, so the relaxation source is linear in `U`. The forcing
//! `(eta_q, eta_v)` of the paper's eqs. (flux)-(velocity) enters as
//! `s_rho = (eta_q - rho eta_v)/v` and `s_m = s_rho (w + gamma p) + rho eta_v`.
//!
//! Fluxes are HLL with wave-speed bounds `S_L = min(lambda1_L, lambda1_M)`,
//! `S_R = max(v_R, lambda1_L)` where `lambda1 = v - gamma p` and `M` is the middle state of the
//! exact Riemann solution (`w_M = w_L`, `v_M = v_R`). `S_R = v_R` is the exact contact speed, so a
//! contact is upwinded exactly (no downstream numerical precursor at the speed of the fastest
//! wave, as Rusanov would give). First order is explicit Euler on cell averages; second order is
//! MUSCL (monotonized-central limiter on `(rho, v)`, minmod in the boundary cells) with
//! SSP-RK2 (Heun).
//!
//! Boundaries (congested regime `lambda1 < 0 < lambda2`, one condition enters at each end):
//! - `x = 0`: the demand `q_in >= 0` plus the ramp queue; `v_b` is the first cell's speed
//!   (carried out along `lambda1`), the admitted mass flux `f = min(q_in + Q/dt, rho_cap v_b)`,
//!   `rho_b = f / v_b`. What the cap refuses stays in the queue `Q`; nothing is lost.
//! - `x = L`: `rho(L) = rho_out` (the mode's `rho^alpha`), `w` carried out from the last cell,
//!   `v(L) = w_N - p(rho_out)`; the measurement is `y = q(L) = rho_out v(L)`.
//!
//! One fixed `dt` per run. Every stage checks `max |S| dt/dx <= cfl`, positivity and finiteness;
//! a step whose state outruns the CFL limit (an emptying road: `|lambda| -> v_f`) is redone as
//! equal substeps ([`StepSettings::max_substeps`]), so `dt` can follow the traffic's usual wave
//! speeds instead of the worst case.

use crate::limiters::{fmax, fmin, mc, minmod};
use crate::sensor::{Quantity, SensorLayout};
use crate::{FundamentalDiagram, Segment};

/// Spatial order of the scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Order {
    /// Piecewise constant, explicit Euler.
    First,
    /// MUSCL (monotonized-central limiter) on `(rho, v)`, SSP-RK2.
    Second,
}

impl Order {
    /// `1` or `2`.
    pub fn as_u8(self) -> u8 {
        match self {
            Order::First => 1,
            Order::Second => 2,
        }
    }
    /// From `1` or `2`.
    pub fn from_u8(order: u8) -> Option<Self> {
        match order {
            1 => Some(Order::First),
            2 => Some(Order::Second),
            _ => None,
        }
    }
}

/// Settings of the time step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepSettings {
    /// Scheme order. Default: second.
    pub order: Order,
    /// CFL number checked at every stage: `max |S| dt/dx <= cfl`. Default 0.9.
    pub cfl: f64,
    /// The inlet density cap as a fraction of `rho_m`. Default 0.98.
    pub rho_cap_fraction: f64,
    /// Most substeps one step may be split into when the state outruns the CFL limit of `dt`
    /// (an emptying road, where `|lambda| -> v_f`): the step is redone as `m` equal substeps,
    /// `m = ceil(max|S| dt / (cfl dx))`, the demand interpolated over them. `1` makes a CFL
    /// violation an error. Default 32.
    pub max_substeps: u32,
}

impl Default for StepSettings {
    fn default() -> Self {
        Self {
            order: Order::Second,
            cfl: 0.9,
            rho_cap_fraction: 0.98,
            max_substeps: 32,
        }
    }
}

impl StepSettings {
    /// The fixed step `dt = cfl dx / (margin * max_speed)`.
    pub fn dt_for(&self, dx: f64, max_speed: f64, margin: f64) -> f64 {
        self.cfl * dx / (margin * max_speed)
    }
}

/// A uniform grid of `n` cells on `[0, L]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// Number of cells.
    pub n: usize,
    /// Cell width [m].
    pub dx: f64,
}

impl Grid {
    /// `n` cells on `[0, length]`.
    pub fn with_cells(length: f64, n: usize) -> Self {
        Self {
            n,
            dx: length / n as f64,
        }
    }
    /// The grid whose width is closest to `dx` that divides `length` exactly.
    pub fn with_dx(length: f64, dx: f64) -> Self {
        let n = ((length / dx).round() as usize).max(2);
        Self::with_cells(length, n)
    }
    /// Cell centres `(i + 1/2) dx`.
    pub fn centres(&self) -> Vec<f64> {
        (0..self.n).map(|i| (i as f64 + 0.5) * self.dx).collect()
    }
}

/// Numerical breakdowns of a step. Outcomes of traffic (a queue, a jam) are not errors.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// The fixed `dt` exceeds what the CFL condition allows for the current state.
    #[error(
        "CFL violated at t = {t} s: dt = {dt} s > dt_max = {dt_max} s (max wave speed {speed} m/s)"
    )]
    CflViolated {
        /// Time of the step [s].
        t: f64,
        /// The run's step [s].
        dt: f64,
        /// The largest step the CFL number allows now [s].
        dt_max: f64,
        /// The largest wave speed [m/s].
        speed: f64,
    },
    /// A non-finite value appeared.
    #[error("non-finite value at t = {t} s in cell {cell}: {value}")]
    NonFinite {
        /// Time [s].
        t: f64,
        /// Cell index (0-based).
        cell: usize,
        /// The value.
        value: f64,
    },
    /// Density left `(0, rho_m]`.
    #[error("density out of range at t = {t} s in cell {cell}: rho = {value} veh/m")]
    BadDensity {
        /// Time [s].
        t: f64,
        /// Cell index (0-based).
        cell: usize,
        /// The density [veh/m].
        value: f64,
    },
    /// The velocity `v = w - p(rho)` fell below 0: the state left the ARZ invariant region
    /// (`w >= p(rho)`), which the first-order scheme keeps under the CFL condition.
    #[error(
        "negative velocity at t = {t} s in cell {cell}: v = {value} m/s (the state left w >= p(rho))"
    )]
    NegativeVelocity {
        /// Time [s].
        t: f64,
        /// Cell index (0-based).
        cell: usize,
        /// The velocity [m/s].
        value: f64,
    },
    /// Invalid construction parameters.
    #[error("invalid plant setting {field} = {value}: {rule}")]
    Setting {
        /// Field name.
        field: &'static str,
        /// Value.
        value: f64,
        /// Rule.
        rule: &'static str,
    },
}

/// In-domain uncertainty `(eta_q, eta_v)` of eqs. (flux)-(velocity), evaluated at cell centres.
pub trait Forcing {
    /// Writes `eta_q(x_i, t)` [veh/s^2] and `eta_v(x_i, t)` [m/s^2] for every centre `x_i`.
    fn eval(&self, t: f64, x: &[f64], eta_q: &mut [f64], eta_v: &mut [f64]);
}

/// Cumulative vehicle accounting since the start of the run (all in vehicles).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct MassBalance {
    /// Vehicles on the road at the start.
    pub vehicles_start: f64,
    /// Vehicles in the ramp queue at the start.
    pub queue_start: f64,
    /// Vehicles demanded at the inlet (`integral max(q_in, 0) dt`).
    pub demanded: f64,
    /// Vehicles admitted onto the road.
    pub admitted: f64,
    /// Vehicles that left at `x = L`.
    pub outflow: f64,
    /// Vehicles added by the forcing `eta`.
    pub source: f64,
}

impl MassBalance {
    /// `|(road + queue) - (road0 + queue0) - demanded + outflow - source| / road0`.
    pub fn relative_error(&self, vehicles: f64, queue: f64) -> f64 {
        let change = (vehicles + queue) - (self.vehicles_start + self.queue_start);
        (change - self.demanded + self.outflow - self.source).abs() / self.vehicles_start
    }
}

/// What one step did at the boundaries (in vehicles over the step).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepReport {
    /// Vehicles admitted at `x = 0`.
    pub admitted: f64,
    /// Vehicles that left at `x = L`.
    pub outflow: f64,
    /// True when the inlet density cap refused part of the demand.
    pub capped: bool,
    /// True when this second-order step was redone at first order to keep positivity.
    pub fallback: bool,
}

/// Pressure law `p(rho)`; monomorphized so the `gamma = 1` path has no `powf`.
trait Pressure: Copy {
    fn p(self, rho: f64) -> f64;
    fn gamma(self) -> f64;
    /// The free-flow root of `rho (v_f - p(rho)) = q` (`q` below capacity), else `None`.
    fn free_flow_density(self, v_f: f64, q: f64) -> Option<f64>;
    /// The critical density (maximum of `rho V(rho)`) and the capacity `rho_c V(rho_c)`.
    fn critical(self, v_f: f64) -> (f64, f64);
    /// `rho` with `p(rho) = p`.
    fn density_of_pressure(self, p: f64) -> f64;
}

#[derive(Clone, Copy)]
struct LinearPressure {
    /// `v_f / rho_m`.
    a: f64,
}
impl Pressure for LinearPressure {
    #[inline(always)]
    fn p(self, rho: f64) -> f64 {
        self.a * rho
    }
    #[inline(always)]
    fn gamma(self) -> f64 {
        1.0
    }
    fn free_flow_density(self, v_f: f64, q: f64) -> Option<f64> {
        // a rho^2 - v_f rho + q = 0, smaller root, written without cancellation
        let disc = v_f * v_f - 4.0 * self.a * q;
        (disc >= 0.0).then(|| 2.0 * q / (v_f + disc.sqrt()))
    }
    fn density_of_pressure(self, p: f64) -> f64 {
        fmax(p, 0.0) / self.a
    }
    fn critical(self, v_f: f64) -> (f64, f64) {
        // rho_c = v_f/(2a) = rho_m/2, q_c = v_f^2/(4a)
        let rho_c = 0.5 * v_f / self.a;
        (rho_c, 0.25 * v_f * v_f / self.a)
    }
}

#[derive(Clone, Copy)]
struct PowerPressure {
    v_f: f64,
    inv_rho_m: f64,
    gamma: f64,
}
impl Pressure for PowerPressure {
    #[inline(always)]
    fn p(self, rho: f64) -> f64 {
        self.v_f * (rho * self.inv_rho_m).powf(self.gamma)
    }
    #[inline(always)]
    fn gamma(self) -> f64 {
        self.gamma
    }
    fn free_flow_density(self, v_f: f64, q: f64) -> Option<f64> {
        // rho V(rho) is concave with its maximum at the critical density
        let rho_m = 1.0 / self.inv_rho_m;
        let rho_c = rho_m * (1.0 + self.gamma).powf(-1.0 / self.gamma);
        let flow = |r: f64| r * (v_f - self.p(r));
        if q > flow(rho_c) {
            return None;
        }
        if q <= 0.0 {
            return Some(0.0);
        }
        let (mut lo, mut hi) = (0.0, rho_c);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if flow(mid) < q { lo = mid } else { hi = mid }
        }
        Some(0.5 * (lo + hi))
    }
    fn density_of_pressure(self, p: f64) -> f64 {
        if p <= 0.0 {
            0.0
        } else {
            (p / self.v_f).powf(1.0 / self.gamma) / self.inv_rho_m
        }
    }
    fn critical(self, v_f: f64) -> (f64, f64) {
        let rho_m = 1.0 / self.inv_rho_m;
        let rho_c = rho_m * (1.0 + self.gamma).powf(-1.0 / self.gamma);
        (rho_c, rho_c * (v_f - self.p(rho_c)))
    }
}

/// Per-stage scratch (structure of arrays).
#[derive(Debug, Clone, Default)]
struct Scratch {
    v: Vec<f64>,
    /// limited slopes (second order)
    s_rho: Vec<f64>,
    s_v: Vec<f64>,
    /// per-interface max |S|
    speed: Vec<f64>,
    f_rho: Vec<f64>,
    f_m: Vec<f64>,
    eta_q: Vec<f64>,
    eta_v: Vec<f64>,
}

/// Result of one stage evaluation of `L(U)`.
#[derive(Clone, Copy)]
struct StageFluxes {
    inflow: f64,
    outflow: f64,
    source: f64,
    capped: bool,
    /// Every interface satisfied `|S| dt/dx <= cfl`.
    cfl_ok: bool,
    /// The largest wave speed of the stage [m/s].
    max_speed: f64,
}

/// The nonlinear multimodal ARZ plant on `[0, L]`.
#[derive(Debug, Clone)]
pub struct ArzPlant {
    grid: Grid,
    tau: f64,
    fd: FundamentalDiagram,
    rho_out: f64,
    settings: StepSettings,
    dt: f64,
    t: f64,
    rho: Vec<f64>,
    m: Vec<f64>,
    rho1: Vec<f64>,
    m1: Vec<f64>,
    d_rho: Vec<f64>,
    d_m: Vec<f64>,
    x: Vec<f64>,
    queue: f64,
    balance: MassBalance,
    fallback_steps: u64,
    substepped_steps: u64,
    substeps: u64,
    /// the largest wave speed of the last stage evaluated [m/s]: a step it says would outrun
    /// `dt` goes straight to substeps (no wasted full-step attempt)
    last_speed: f64,
    scratch: Scratch,
}

impl ArzPlant {
    /// A plant at the uniform state `(rho_out, V(rho_out))` of diagram `fd`, with fixed step `dt`.
    pub fn new(
        segment: &Segment,
        fd: FundamentalDiagram,
        rho_out: f64,
        grid: Grid,
        settings: StepSettings,
        dt: f64,
    ) -> Result<Self, StepError> {
        let checks: [(&'static str, f64, bool, &'static str); 6] = [
            (
                "dt",
                dt,
                dt > 0.0 && dt.is_finite(),
                "must be finite and > 0",
            ),
            (
                "dx",
                grid.dx,
                grid.dx > 0.0 && grid.dx.is_finite(),
                "must be finite and > 0",
            ),
            (
                "cfl",
                settings.cfl,
                settings.cfl > 0.0 && settings.cfl <= 1.0,
                "must be in (0, 1]",
            ),
            (
                "rho_cap_fraction",
                settings.rho_cap_fraction,
                settings.rho_cap_fraction > 0.0 && settings.rho_cap_fraction <= 1.0,
                "must be in (0, 1]",
            ),
            (
                "rho_out",
                rho_out,
                rho_out > 0.0 && rho_out < fd.rho_max,
                "must be in (0, rho_m)",
            ),
            ("tau", segment.tau, segment.tau > 0.0, "must be > 0"),
        ];
        for (field, value, ok, rule) in checks {
            if !ok {
                return Err(StepError::Setting { field, value, rule });
            }
        }
        if grid.n < 4 {
            return Err(StepError::Setting {
                field: "n",
                value: grid.n as f64,
                rule: "at least 4 cells",
            });
        }
        let n = grid.n;
        let x = grid.centres();
        let v0 = fd.eq_speed(rho_out);
        let mut plant = Self {
            grid,
            tau: segment.tau,
            fd,
            rho_out,
            settings,
            dt,
            t: 0.0,
            rho: vec![rho_out; n],
            m: vec![0.0; n],
            rho1: vec![0.0; n],
            m1: vec![0.0; n],
            d_rho: vec![0.0; n],
            d_m: vec![0.0; n],
            x,
            queue: 0.0,
            balance: MassBalance::default(),
            fallback_steps: 0,
            substepped_steps: 0,
            substeps: 0,
            last_speed: 0.0,
            scratch: Scratch {
                v: vec![0.0; n],
                s_rho: vec![0.0; n],
                s_v: vec![0.0; n],
                speed: vec![0.0; n],
                f_rho: vec![0.0; n + 1],
                f_m: vec![0.0; n + 1],
                eta_q: vec![0.0; n],
                eta_v: vec![0.0; n],
            },
        };
        plant.set_primitive(&vec![rho_out; n], &vec![v0; n])?;
        Ok(plant)
    }

    /// Sets the state from cell-average density and velocity; resets the accounting.
    pub fn set_primitive(&mut self, rho: &[f64], v: &[f64]) -> Result<(), StepError> {
        let n = self.grid.n;
        if rho.len() != n || v.len() != n {
            return Err(StepError::Setting {
                field: "profile length",
                value: rho.len().min(v.len()) as f64,
                rule: "must equal the number of cells",
            });
        }
        for i in 0..n {
            if !(rho[i] > 0.0 && rho[i] <= self.fd.rho_max) {
                return Err(StepError::BadDensity {
                    t: self.t,
                    cell: i,
                    value: rho[i],
                });
            }
            if !v[i].is_finite() {
                return Err(StepError::NonFinite {
                    t: self.t,
                    cell: i,
                    value: v[i],
                });
            }
            self.rho[i] = rho[i];
            self.m[i] = rho[i] * (v[i] + self.fd.pressure(rho[i]));
        }
        self.reset_balance();
        Ok(())
    }

    /// Sets the state from cell-average flux `q` and velocity `v` (`rho = q/v`).
    pub fn set_flux_velocity(&mut self, q: &[f64], v: &[f64]) -> Result<(), StepError> {
        let rho: Vec<f64> = q.iter().zip(v).map(|(q, v)| q / v).collect();
        self.set_primitive(&rho, v)
    }

    /// Sets the ramp queue [veh] and resets the accounting.
    pub fn set_queue(&mut self, queue: f64) {
        self.queue = queue.max(0.0);
        self.reset_balance();
    }

    fn reset_balance(&mut self) {
        self.balance = MassBalance {
            vehicles_start: self.vehicles(),
            queue_start: self.queue,
            ..MassBalance::default()
        };
    }

    /// Changes the traffic mode: `rho` and `v` stay continuous, `m = rho (v + p_new(rho))`.
    pub fn set_diagram(&mut self, fd: FundamentalDiagram, rho_out: f64) {
        for i in 0..self.grid.n {
            let r = self.rho[i];
            let v = self.m[i] / r - self.fd.pressure(r);
            self.m[i] = r * (v + fd.pressure(r));
        }
        self.fd = fd;
        self.rho_out = rho_out;
    }

    /// The current diagram.
    pub fn diagram(&self) -> FundamentalDiagram {
        self.fd
    }
    /// The grid.
    pub fn grid(&self) -> Grid {
        self.grid
    }
    /// The fixed step [s].
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// Current time [s].
    pub fn time(&self) -> f64 {
        self.t
    }
    /// Cell-average densities [veh/m].
    pub fn rho(&self) -> &[f64] {
        &self.rho
    }
    /// Cell-average `m = rho w` [veh/s].
    pub fn momentum(&self) -> &[f64] {
        &self.m
    }
    /// Cell velocities `v = m/rho - p(rho)` [m/s].
    pub fn velocity(&self) -> Vec<f64> {
        self.rho
            .iter()
            .zip(&self.m)
            .map(|(&r, &m)| m / r - self.fd.pressure(r))
            .collect()
    }
    /// Cell-centre positions [m].
    pub fn centres(&self) -> &[f64] {
        &self.x
    }
    /// Vehicles on the road `sum rho_i dx`.
    pub fn vehicles(&self) -> f64 {
        self.rho.iter().sum::<f64>() * self.grid.dx
    }
    /// Vehicles on the road by the running account, `start + admitted - outflow + source`: O(1)
    /// per call (for per-step integrals), equal to [`ArzPlant::vehicles`] up to the balance's
    /// rounding (the conservation tests compare the two).
    pub fn vehicles_accounted(&self) -> f64 {
        let b = &self.balance;
        b.vehicles_start + b.admitted - b.outflow + b.source
    }
    /// Vehicles waiting in the ramp queue.
    pub fn queue(&self) -> f64 {
        self.queue
    }
    /// Second-order steps redone at first order to keep positivity (0 on smooth runs).
    pub fn fallback_steps(&self) -> u64 {
        self.fallback_steps
    }
    /// Steps redone as substeps because the state outran the CFL limit of `dt`.
    pub fn substepped_steps(&self) -> u64 {
        self.substepped_steps
    }
    /// Substeps taken in all by the substepped steps.
    pub fn substeps(&self) -> u64 {
        self.substeps
    }
    /// The accounting since the last reset.
    pub fn balance(&self) -> &MassBalance {
        &self.balance
    }
    /// Outlet flux `y = q(L, t) = rho_out (w_N - p(rho_out))` [veh/s] at the current state.
    ///
    /// `w_N` is the trace the outlet flux uses: the cell average (first order) or the limited
    /// reconstruction at the face (second order).
    pub fn outflow(&self) -> f64 {
        let fd = self.fd;
        if fd.is_linear() {
            let pr = LinearPressure {
                a: fd.v_f / fd.rho_max,
            };
            self.outflow_with(pr)
        } else {
            let pr = PowerPressure {
                v_f: fd.v_f,
                inv_rho_m: 1.0 / fd.rho_max,
                gamma: fd.gamma,
            };
            self.outflow_with(pr)
        }
    }

    /// [`ArzPlant::outflow`] with the pressure law the stages use (no allocation, no `powf` on
    /// the `gamma = 1` path).
    fn outflow_with<P: Pressure>(&self, pr: P) -> f64 {
        let n = self.grid.n;
        let vel = |i: usize| self.m[i] / self.rho[i] - pr.p(self.rho[i]);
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
        let fd = self.fd;
        if fd.is_linear() {
            self.measure_with(
                LinearPressure {
                    a: fd.v_f / fd.rho_max,
                },
                layout,
                out,
            );
        } else {
            self.measure_with(
                PowerPressure {
                    v_f: fd.v_f,
                    inv_rho_m: 1.0 / fd.rho_max,
                    gamma: fd.gamma,
                },
                layout,
                out,
            );
        }
    }

    fn measure_with<P: Pressure>(&self, pr: P, layout: &SensorLayout, out: &mut [f64]) {
        let n = self.grid.n;
        debug_assert_eq!(layout.cells(), n, "layout resolved on another grid");
        let vel = |i: usize| self.m[i] / self.rho[i] - pr.p(self.rho[i]);
        // limited slope of cell i, as the second-order stages compute it
        let slope = |f: &dyn Fn(usize) -> f64, i: usize| -> f64 {
            let inner = |i: usize| mc(f(i) - f(i - 1), f(i + 1) - f(i));
            if i == 0 {
                minmod(f(1) - f(0), inner(1))
            } else if i == n - 1 {
                minmod(f(n - 1) - f(n - 2), inner(n - 2))
            } else {
                inner(i)
            }
        };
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
                        rl += 0.5 * slope(&rho, l);
                        vl += 0.5 * slope(&vel, l);
                        rr -= 0.5 * slope(&rho, r);
                        vr -= 0.5 * slope(&vel, r);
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

    /// Advances one fixed step `dt` with inlet demand `demand` [veh/s] (clipped at 0) held over
    /// the step (the meter's zero-order hold), and the optional in-domain forcing.
    pub fn step(
        &mut self,
        demand: f64,
        forcing: Option<&dyn Forcing>,
    ) -> Result<StepReport, StepError> {
        self.step_ramp(demand, demand, forcing)
    }

    /// Advances one step with a demand that varies linearly from `d0` at `t` to `d1` at `t + dt`
    /// (each clipped at 0): the second-order boundary data for smooth inflows. The first RK stage
    /// sees `d0`, the second `d1` (first order uses `d0`); the demanded vehicles are
    /// `(d0 + d1) dt / 2` (`d0 dt` in first order).
    pub fn step_ramp(
        &mut self,
        d0: f64,
        d1: f64,
        forcing: Option<&dyn Forcing>,
    ) -> Result<StepReport, StepError> {
        for d in [d0, d1] {
            if !d.is_finite() {
                return Err(StepError::NonFinite {
                    t: self.t,
                    cell: 0,
                    value: d,
                });
            }
        }
        if self.settings.max_substeps > 1
            && self.last_speed * self.dt > self.settings.cfl * self.grid.dx
        {
            return self.subcycle(d0, d1, forcing, self.last_speed);
        }
        match self.try_step(d0, d1, forcing) {
            Err(StepError::CflViolated { speed, .. }) if self.settings.max_substeps > 1 => {
                self.subcycle(d0, d1, forcing, speed)
            }
            other => other,
        }
    }

    /// Substeps that cover `span` at wave speed `speed` within the CFL number (at least 2, with a
    /// 5 % margin for the speed to grow within the step).
    fn substeps_for(&self, speed: f64, span: f64) -> f64 {
        (1.05 * speed * span / (self.settings.cfl * self.grid.dx))
            .ceil()
            .max(2.0)
    }

    /// Redoes a step whose state outran the CFL limit of `dt` as `m` equal substeps (the demand
    /// interpolated linearly over the step, the queue carried between them); a substep that
    /// still violates the limit splits what remains again. More than
    /// [`StepSettings::max_substeps`] substeps in all is a [`StepError::CflViolated`].
    fn subcycle(
        &mut self,
        d0: f64,
        d1: f64,
        forcing: Option<&dyn Forcing>,
        speed: f64,
    ) -> Result<StepReport, StepError> {
        let dt = self.dt;
        let t0 = self.t;
        let max = f64::from(self.settings.max_substeps);
        let too_many = |plant: &Self, speed: f64| StepError::CflViolated {
            t: t0,
            dt,
            dt_max: plant.settings.cfl * plant.grid.dx / speed,
            speed,
        };
        let mut remaining = dt;
        let mut m = self.substeps_for(speed, remaining);
        let mut used = 0.0;
        if m > max {
            return Err(too_many(self, speed));
        }
        let mut total = StepReport::default();
        let result = 'outer: loop {
            let h = remaining / m;
            let start = dt - remaining;
            let mut j = 0.0;
            while j < m {
                let (a, b) = (start + j * h, start + (j + 1.0) * h);
                self.dt = h;
                match self.try_step(d0 + (d1 - d0) * a / dt, d0 + (d1 - d0) * b / dt, forcing) {
                    Ok(r) => {
                        total.admitted += r.admitted;
                        total.outflow += r.outflow;
                        total.capped |= r.capped;
                        total.fallback |= r.fallback;
                        j += 1.0;
                    }
                    Err(StepError::CflViolated { speed, .. }) => {
                        // faster still: split what remains more finely
                        used += j;
                        remaining -= j * h;
                        m = self.substeps_for(speed, remaining).max(2.0 * (m - j));
                        if used + m > max {
                            break 'outer Err(too_many(self, speed));
                        }
                        continue 'outer;
                    }
                    Err(e) => break 'outer Err(e),
                }
            }
            self.substeps += (used + m) as u64;
            break Ok(total);
        };
        self.dt = dt;
        if result.is_ok() {
            self.t = t0 + dt;
            self.substepped_steps += 1;
        }
        result
    }

    /// One step of `dt`; a CFL violation leaves the state untouched.
    fn try_step(
        &mut self,
        d0: f64,
        d1: f64,
        forcing: Option<&dyn Forcing>,
    ) -> Result<StepReport, StepError> {
        let (a0, a1) = (d0.max(0.0), d1.max(0.0));
        let waiting = self.queue / self.dt;
        let report = if self.fd.is_linear() {
            let pr = LinearPressure {
                a: self.fd.v_f / self.fd.rho_max,
            };
            self.advance(pr, [a0 + waiting, a1 + waiting], forcing)?
        } else {
            let pr = PowerPressure {
                v_f: self.fd.v_f,
                inv_rho_m: 1.0 / self.fd.rho_max,
                gamma: self.fd.gamma,
            };
            self.advance(pr, [a0 + waiting, a1 + waiting], forcing)?
        };
        let dt = self.dt;
        let arrived = match self.settings.order {
            Order::First => a0 * dt,
            Order::Second => 0.5 * (a0 + a1) * dt,
        };
        self.queue += arrived - report.admitted;
        self.balance.demanded += arrived;
        self.balance.admitted += report.admitted;
        self.balance.outflow += report.outflow;
        self.t += dt;
        Ok(report)
    }

    fn advance<P: Pressure>(
        &mut self,
        pr: P,
        q_total: [f64; 2],
        forcing: Option<&dyn Forcing>,
    ) -> Result<StepReport, StepError> {
        let dt = self.dt;
        let t0 = self.t;
        match self.settings.order {
            Order::First => {
                let s = stage::<P, false>(self, pr, false, q_total[0], t0, forcing)?;
                self.check_cfl(&s)?;
                self.euler_update(pr, s, dt)
            }
            Order::Second => {
                match self.second_order_step(pr, q_total, forcing)? {
                    Some(report) => Ok(report),
                    None => {
                        // positivity would be lost (MUSCL + RK2 keeps it only for CFL <= 1/2):
                        // redo this step at first order, which keeps it for CFL <= 1
                        self.fallback_steps += 1;
                        let s = stage::<P, false>(self, pr, false, q_total[0], t0, forcing)?;
                        self.check_cfl(&s)?;
                        let mut report = self.euler_update(pr, s, dt)?;
                        report.fallback = true;
                        Ok(report)
                    }
                }
            }
        }
    }

    fn euler_update<P: Pressure>(
        &mut self,
        pr: P,
        s: StageFluxes,
        dt: f64,
    ) -> Result<StepReport, StepError> {
        let n = self.grid.n;
        let ok = axpy_checked(
            pr,
            &mut self.rho[..n],
            &mut self.m[..n],
            &self.d_rho[..n],
            &self.d_m[..n],
            dt,
        );
        self.check_state(ok, false)?;
        self.balance.source += dt * s.source;
        Ok(StepReport {
            admitted: dt * s.inflow,
            outflow: dt * s.outflow,
            capped: s.capped,
            fallback: false,
        })
    }

    /// SSP-RK2 on MUSCL fluxes; `None` when a stage or the result loses positivity, nears vacuum
    /// (`rho < 1e-3 rho_m`) or has a reconstructed face state beyond the CFL limit (the state is
    /// left untouched then, and the step is redone at first order).
    fn second_order_step<P: Pressure>(
        &mut self,
        pr: P,
        q_total: [f64; 2],
        forcing: Option<&dyn Forcing>,
    ) -> Result<Option<StepReport>, StepError> {
        let dt = self.dt;
        let t0 = self.t;
        let n = self.grid.n;
        // near-vacuum (rho < 1e-3 rho_m) makes v = m/rho - p meaningless in the reconstruction:
        // such a step is redone at first order too
        let floor = 1e-3 * self.fd.rho_max;
        let s1 = stage::<P, true>(self, pr, false, q_total[0], t0, forcing)?;
        if !s1.cfl_ok {
            // the reconstruction made a face state faster than the CFL allows (a sharp jam / free
            // flow front): substeps at second order when allowed, else the first-order step
            // decides whether the violation is real
            return self.reconstruction_too_fast(&s1);
        }
        let mut ok = true;
        {
            let (r0, m0) = (&self.rho[..n], &self.m[..n]);
            let (dr, dm) = (&self.d_rho[..n], &self.d_m[..n]);
            let (r1, m1) = (&mut self.rho1[..n], &mut self.m1[..n]);
            for i in 0..n {
                let r = r0[i] + dt * dr[i];
                let mm = m0[i] + dt * dm[i];
                r1[i] = r;
                m1[i] = mm;
                ok &= admissible(pr, r, mm, floor);
            }
        }
        if !ok {
            return self.stage_rejected();
        }
        let s2 = stage::<P, true>(self, pr, true, q_total[1], t0 + dt, forcing)?;
        if !s2.cfl_ok {
            return self.reconstruction_too_fast(&s2);
        }
        {
            let (r0, m0) = (&self.rho[..n], &self.m[..n]);
            let (dr, dm) = (&self.d_rho[..n], &self.d_m[..n]);
            let (r1, m1) = (&mut self.rho1[..n], &mut self.m1[..n]);
            for i in 0..n {
                // in place: rho1[i] depends only on rho[i], rho1[i] and d_rho[i]
                let r = 0.5 * r0[i] + 0.5 * (r1[i] + dt * dr[i]);
                let mm = 0.5 * m0[i] + 0.5 * (m1[i] + dt * dm[i]);
                r1[i] = r;
                m1[i] = mm;
                ok &= admissible(pr, r, mm, floor);
            }
        }
        if !ok {
            return self.stage_rejected();
        }
        std::mem::swap(&mut self.rho, &mut self.rho1);
        std::mem::swap(&mut self.m, &mut self.m1);
        self.balance.source += 0.5 * dt * (s1.source + s2.source);
        Ok(Some(StepReport {
            admitted: 0.5 * dt * (s1.inflow + s2.inflow),
            outflow: 0.5 * dt * (s1.outflow + s2.outflow),
            capped: s1.capped || s2.capped,
            fallback: false,
        }))
    }

    /// A second-order stage outran the CFL limit: with substeps allowed, the step is redone as
    /// substeps (a [`StepError::CflViolated`], the state untouched); without, at first order.
    fn reconstruction_too_fast(&self, s: &StageFluxes) -> Result<Option<StepReport>, StepError> {
        if self.settings.max_substeps > 1 {
            self.check_cfl(s).map(|_| None)
        } else {
            Ok(None)
        }
    }

    fn check_cfl(&self, s: &StageFluxes) -> Result<(), StepError> {
        if s.cfl_ok {
            return Ok(());
        }
        Err(StepError::CflViolated {
            t: self.t,
            dt: self.dt,
            dt_max: self.settings.cfl * self.grid.dx / s.max_speed,
            speed: s.max_speed,
        })
    }

    /// A second-order stage left the admissible set: non-finite values are errors, a lost
    /// positivity (or `v < 0`) falls back to first order (`Ok(None)`).
    fn stage_rejected(&self) -> Result<Option<StepReport>, StepError> {
        if self.stage_finite() {
            Ok(None)
        } else {
            self.check_state(false, true).map(|_| None)
        }
    }

    /// True when every stage value is finite (used to tell a lost positivity from a breakdown).
    fn stage_finite(&self) -> bool {
        self.rho1.iter().chain(&self.m1).all(|x| x.is_finite())
    }

    /// `ok` from the fused loop; on failure, scan for the first bad cell.
    fn check_state(&self, ok: bool, stage: bool) -> Result<(), StepError> {
        if ok {
            return Ok(());
        }
        let (rho, m) = if stage {
            (&self.rho1, &self.m1)
        } else {
            (&self.rho, &self.m)
        };
        for i in 0..self.grid.n {
            if !rho[i].is_finite() {
                return Err(StepError::NonFinite {
                    t: self.t,
                    cell: i,
                    value: rho[i],
                });
            }
            if !m[i].is_finite() {
                return Err(StepError::NonFinite {
                    t: self.t,
                    cell: i,
                    value: m[i],
                });
            }
            if rho[i] <= 0.0 {
                return Err(StepError::BadDensity {
                    t: self.t,
                    cell: i,
                    value: rho[i],
                });
            }
            let v = m[i] / rho[i] - self.fd.pressure(rho[i]);
            if v < -VELOCITY_TOLERANCE {
                return Err(StepError::NegativeVelocity {
                    t: self.t,
                    cell: i,
                    value: v,
                });
            }
        }
        Err(StepError::NonFinite {
            t: self.t,
            cell: 0,
            value: f64::NAN,
        })
    }
}

/// `sum x_i` in a fixed order with four interleaved partial sums (one vector register, unlike
/// one serial chain of additions, and the same on every machine).
fn lane_sum(x: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let chunks = x.chunks_exact(4);
    let rest = chunks.remainder();
    for c in chunks {
        let c: &[f64; 4] = c.try_into().unwrap_or(&[0.0; 4]);
        acc = [acc[0] + c[0], acc[1] + c[1], acc[2] + c[2], acc[3] + c[3]];
    }
    let mut total = (acc[0] + acc[2]) + (acc[1] + acc[3]);
    for &r in rest {
        total += r;
    }
    total
}

/// `max x_i` of non-negative speeds with four interleaved lanes (vectorizable). Called only when
/// every speed passed the CFL test, so none is NaN.
fn lane_max(x: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let chunks = x.chunks_exact(4);
    let rest = chunks.remainder();
    for c in chunks {
        for k in 0..4 {
            acc[k] = fmax(acc[k], c[k]);
        }
    }
    let mut m = fmax(fmax(acc[0], acc[1]), fmax(acc[2], acc[3]));
    for &r in rest {
        m = fmax(m, r);
    }
    m
}

/// Velocities down to `-VELOCITY_TOLERANCE` [m/s] count as `v >= 0` (rounding near vacuum).
const VELOCITY_TOLERANCE: f64 = 1e-9;

/// The state `(rho, m)` is admissible: `rho > floor`, `m` finite and `v = m/rho - p(rho) >= 0`
/// (tested as `m >= rho p(rho)`, no division; a boolean expression, so loops vectorize).
#[inline(always)]
fn admissible<P: Pressure>(pr: P, r: f64, mm: f64, floor: f64) -> bool {
    (r > floor) & (mm.abs() < f64::INFINITY) & (mm >= r * (pr.p(r) - VELOCITY_TOLERANCE))
}

/// `rho += dt d_rho`, `m += dt d_m`; true when every `rho > 0`, every `m` is finite and every
/// `v = m/rho - p(rho) >= 0` (tested as `m >= rho p(rho)`, no division), with boolean ANDs so
/// the loop vectorizes.
fn axpy_checked<P: Pressure>(
    pr: P,
    rho: &mut [f64],
    m: &mut [f64],
    d_rho: &[f64],
    d_m: &[f64],
    dt: f64,
) -> bool {
    let n = rho.len();
    let (m, d_rho, d_m) = (&mut m[..n], &d_rho[..n], &d_m[..n]);
    let mut ok = true;
    for i in 0..n {
        let r = rho[i] + dt * d_rho[i];
        let mm = m[i] + dt * d_m[i];
        rho[i] = r;
        m[i] = mm;
        ok &= admissible(pr, r, mm, 0.0);
    }
    ok
}

/// Exact Godunov flux at the outlet: the Riemann problem between the last cell's trace
/// `(rho_n, v_n)` and the ghost `(rho_out, w_n - p(rho_out))` has the same `w` on both sides, so it
/// is a single 1-wave. Congested (the wave moves upstream): the ghost state, `y = rho_out v_out`.
/// A shock from a lighter interior that moves out, or a fan whose head is out: the interior state
/// (or the sonic state `p = w/(1 + gamma)` inside a transonic fan). Returns `(f_rho, f_m, speed)`.
#[inline(always)]
fn outlet_flux<P: Pressure>(pr: P, rho_n: f64, v_n: f64, rho_out: f64) -> (f64, f64, f64) {
    let g = pr.gamma();
    let p_n = pr.p(rho_n);
    let w = v_n + p_n;
    let p_out = pr.p(rho_out);
    let v_out = fmax(w - p_out, 0.0);
    let lam_n = v_n - g * p_n;
    let lam_out = v_out - g * p_out;
    let speed = fmax(lam_n.abs(), lam_out.abs());
    let ghost = (rho_out * v_out, rho_out * v_out * w, speed);
    let inner = (rho_n * v_n, rho_n * v_n * w, speed);
    if rho_n < rho_out {
        // shock
        let s = (rho_out * v_out - rho_n * v_n) / (rho_out - rho_n);
        if s < 0.0 { ghost } else { inner }
    } else if lam_out <= 0.0 {
        ghost
    } else if lam_n >= 0.0 {
        inner
    } else {
        // transonic rarefaction: lambda1 = w - (1 + gamma) p = 0
        let p_s = w / (1.0 + g);
        let rho_s = pr.density_of_pressure(p_s);
        let v_s = w - p_s;
        (rho_s * v_s, rho_s * v_s * w, speed)
    }
}

/// HLL flux between `(rho_l, v_l)` and `(rho_r, v_r)`; returns `(f_rho, f_m, max |S|)`.
#[inline(always)]
fn hll<P: Pressure>(pr: P, rho_l: f64, v_l: f64, rho_r: f64, v_r: f64) -> (f64, f64, f64) {
    let g = pr.gamma();
    let p_l = pr.p(rho_l);
    let p_r = pr.p(rho_r);
    let w_l = v_l + p_l;
    let w_r = v_r + p_r;
    let m_l = rho_l * w_l;
    let m_r = rho_r * w_r;
    let lam1_l = v_l - g * p_l;
    // middle state of the exact solution: w = w_L, v = v_R, p_M = w_L - v_R
    let p_m = fmax(w_l - v_r, 0.0);
    let lam1_m = v_r - g * p_m;
    let s_l = fmin(fmin(lam1_l, lam1_m), 0.0);
    let s_r = fmax(fmax(v_r, lam1_l), 0.0);
    let inv = 1.0 / fmax(s_r - s_l, 1e-300);
    let f_rho = (s_r * rho_l * v_l - s_l * rho_r * v_r + s_l * s_r * (rho_r - rho_l)) * inv;
    let f_m = (s_r * m_l * v_l - s_l * m_r * v_r + s_l * s_r * (m_r - m_l)) * inv;
    (f_rho, f_m, fmax(s_r, -s_l))
}

/// Evaluates `dU/dt = L(U)` of the state (`use_stage`: the RK stage arrays) into `d_rho`, `d_m`.
///
/// The hot loops run over equal-length slices with select-based min/max and no floating-point
/// reductions, so that they vectorize; the CFL condition is a boolean AND of `|S| <= limit` per
/// interface (the interface speeds are kept for the error message).
fn stage<P: Pressure, const MUSCL: bool>(
    plant: &mut ArzPlant,
    pr: P,
    use_stage: bool,
    q_total: f64,
    t: f64,
    forcing: Option<&dyn Forcing>,
) -> Result<StageFluxes, StepError> {
    let n = plant.grid.n;
    let dx = plant.grid.dx;
    let inv_dx = 1.0 / dx;
    let inv_tau = 1.0 / plant.tau;
    let v_f = plant.fd.v_f;
    let g = pr.gamma();
    let limit = plant.settings.cfl * dx / plant.dt;
    let (rho, m) = if use_stage {
        (&plant.rho1[..n], &plant.m1[..n])
    } else {
        (&plant.rho[..n], &plant.m[..n])
    };
    let sc = &mut plant.scratch;
    // primitive velocity: the one division per cell
    for ((v, &r), &mm) in sc.v[..n].iter_mut().zip(rho).zip(m) {
        *v = mm / r - pr.p(r);
    }
    let v = &sc.v[..n];
    let mut ok = true;
    // interior interfaces i+1/2, i = 0..n-2 -> flux index i+1
    let (v_in, rho_end, v_end);
    if MUSCL {
        // limited slopes of (rho, v); a boundary cell borrows its neighbour's slope, which keeps
        // second order for smooth data and the face value between neighbouring averages
        {
            let sr = &mut sc.s_rho[1..n - 1];
            let sv = &mut sc.s_v[1..n - 1];
            let (r0, r1, r2) = (&rho[..n - 2], &rho[1..n - 1], &rho[2..n]);
            let (v0, v1, v2) = (&v[..n - 2], &v[1..n - 1], &v[2..n]);
            for i in 0..n - 2 {
                sr[i] = mc(r1[i] - r0[i], r2[i] - r1[i]);
                sv[i] = mc(v1[i] - v0[i], v2[i] - v1[i]);
            }
        }
        sc.s_rho[0] = minmod(rho[1] - rho[0], sc.s_rho[1]);
        sc.s_v[0] = minmod(v[1] - v[0], sc.s_v[1]);
        sc.s_rho[n - 1] = minmod(rho[n - 1] - rho[n - 2], sc.s_rho[n - 2]);
        sc.s_v[n - 1] = minmod(v[n - 1] - v[n - 2], sc.s_v[n - 2]);
        let (sr_l, sr_r) = (&sc.s_rho[..n - 1], &sc.s_rho[1..n]);
        let (sv_l, sv_r) = (&sc.s_v[..n - 1], &sc.s_v[1..n]);
        let (rl, rr) = (&rho[..n - 1], &rho[1..n]);
        let (vl, vr) = (&v[..n - 1], &v[1..n]);
        let fr = &mut sc.f_rho[1..n];
        let fm = &mut sc.f_m[1..n];
        let sp = &mut sc.speed[..n - 1];
        for i in 0..n - 1 {
            let (a, b, s) = hll(
                pr,
                rl[i] + 0.5 * sr_l[i],
                vl[i] + 0.5 * sv_l[i],
                rr[i] - 0.5 * sr_r[i],
                vr[i] - 0.5 * sv_r[i],
            );
            fr[i] = a;
            fm[i] = b;
            sp[i] = s;
            ok &= s <= limit;
        }
        v_in = v[0] - 0.5 * sc.s_v[0];
        rho_end = rho[n - 1] + 0.5 * sc.s_rho[n - 1];
        v_end = v[n - 1] + 0.5 * sc.s_v[n - 1];
    } else {
        let (rl, rr) = (&rho[..n - 1], &rho[1..n]);
        let (vl, vr) = (&v[..n - 1], &v[1..n]);
        let fr = &mut sc.f_rho[1..n];
        let fm = &mut sc.f_m[1..n];
        let sp = &mut sc.speed[..n - 1];
        for i in 0..n - 1 {
            let (a, b, s) = hll(pr, rl[i], vl[i], rr[i], vr[i]);
            fr[i] = a;
            fm[i] = b;
            sp[i] = s;
            ok &= s <= limit;
        }
        v_in = v[0];
        rho_end = rho[n - 1];
        v_end = v[n - 1];
    }
    // inlet: the branch follows the first cell's 1-characteristic.
    let rho_cap = plant.settings.rho_cap_fraction * plant.fd.rho_max;
    let (mut v_b, mut rho_b, f_in, supply);
    if v[0] - g * pr.p(rho[0]) < 0.0 {
        // congested: v carried out along lambda1 < 0, the admitted flux capped by rho_cap v_b
        v_b = fmax(v_in, 1e-9);
        supply = rho_cap * v_b;
        f_in = fmin(q_total, supply);
        rho_b = f_in / v_b;
    } else {
        // free flow: both characteristics enter; the demand enters at its equilibrium state
        // rho_b V(rho_b) = q on the free branch, and above capacity the road takes its capacity
        // at the critical state (the rest waits in the queue)
        let (rho_c, q_c) = pr.critical(v_f);
        supply = q_c;
        f_in = fmin(q_total, q_c);
        rho_b = pr.free_flow_density(v_f, f_in).unwrap_or(rho_c);
        v_b = v_f - pr.p(rho_b);
        if !(v_b > 0.0) {
            v_b = 1e-9;
        }
    }
    if !(rho_b <= rho_cap) {
        rho_b = rho_cap;
    }
    let w_b = v_b + pr.p(rho_b);
    sc.f_rho[0] = f_in;
    sc.f_m[0] = f_in * w_b;
    let s_in = fmax((v_b - g * pr.p(rho_b)).abs(), v_b);
    // outlet: rho(L) = rho_out, w carried out from the last cell (exact Godunov flux)
    let (f_out, fm_out, s_out) = outlet_flux(pr, rho_end, v_end, plant.rho_out);
    sc.f_rho[n] = f_out;
    sc.f_m[n] = fm_out;
    ok &= s_in <= limit && s_out <= limit;
    let max_speed = if ok {
        fmax(lane_max(&sc.speed[..n - 1]), fmax(s_in, s_out))
    } else {
        // slow path, only to report the violation
        sc.speed[..n - 1].iter().fold(
            fmax(s_in, s_out),
            |a, &b| if b > a || b.is_nan() { b } else { a },
        )
    };

    // update with relaxation source (rho v_f - m)/tau
    {
        let (fl, frr) = (&sc.f_rho[..n], &sc.f_rho[1..n + 1]);
        let (ml, mr) = (&sc.f_m[..n], &sc.f_m[1..n + 1]);
        let d_rho = &mut plant.d_rho[..n];
        let d_m = &mut plant.d_m[..n];
        for i in 0..n {
            d_rho[i] = -(frr[i] - fl[i]) * inv_dx;
            d_m[i] = -(mr[i] - ml[i]) * inv_dx + (rho[i] * v_f - m[i]) * inv_tau;
        }
    }
    let mut source = 0.0;
    if let Some(f) = forcing {
        f.eval(t, &plant.x, &mut sc.eta_q, &mut sc.eta_v);
        {
            let (vv, eq, ev) = (&sc.v[..n], &mut sc.eta_q[..n], &sc.eta_v[..n]);
            let (d_rho, d_m) = (&mut plant.d_rho[..n], &mut plant.d_m[..n]);
            for i in 0..n {
                let r = rho[i];
                let vi = vv[i];
                let p = pr.p(r);
                let s_rho = (eq[i] - r * ev[i]) / vi;
                let s_m = s_rho * (vi + p + g * p) + r * ev[i];
                d_rho[i] += s_rho;
                d_m[i] += s_m;
                // eta_q[i] is spent: keep s_rho for the total
                eq[i] = s_rho;
            }
        }
        source = lane_sum(&sc.eta_q[..n]) * dx;
    }
    plant.last_speed = max_speed;
    Ok(StageFluxes {
        inflow: f_in,
        outflow: f_out,
        source,
        capped: q_total > supply,
        cfl_ok: ok,
        max_speed,
    })
}

// ---- estimator support ----
// State access for model copies used as estimators (crates/detect/src/nonlinear): cell-wise
// corrections (nudging) without resetting the accounting, and the inlet's regime. Nothing here
// changes how the plant steps.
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

    /// Density and velocity of cell `i` (`None` out of range).
    pub fn cell(&self, i: usize) -> Option<(f64, f64)> {
        let r = *self.rho.get(i)?;
        Some((r, self.m[i] / r - self.pressure_fast(r)))
    }

    /// Sets the ramp queue [veh] (clamped at 0) leaving the accounting alone.
    pub fn correct_queue(&mut self, queue: f64) {
        self.queue = if queue > 0.0 { queue } else { 0.0 };
    }

    /// True when the first cell is in free flow (`lambda1 = v - gamma p >= 0`): the inlet branch
    /// that admits the demand at its free-flow equilibrium state.
    pub fn inlet_free(&self) -> bool {
        let r = self.rho[0];
        let p = self.pressure_fast(r);
        self.m[0] / r - p - self.fd.gamma * p >= 0.0
    }
}

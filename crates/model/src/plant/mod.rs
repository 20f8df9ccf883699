//! The nonlinear ARZ plant: conservative finite volume on `U = (rho, m)`, `m = rho w`,
//! `w = v + p(rho)`.
//!
//! ```text
//!   rho_t + (rho v)_x = s_rho
//!   m_t   + (m v)_x   = rho (V+(rho) - v)/tau + s_m      [= (rho v_f - m)/tau for rho <= rho_m]
//! ```
//! `V+(rho) = max(v_f - p(rho), 0)` (the paper's `V = v_f - p` on `rho <= rho_m`, standing
//! still above, where the characteristic inlet and the forcing can push a jam; `source.rs`),
//! so the relaxation source is linear in `U` on the paper's domain. It is explicit, with steps
//! of at most `tau/2` (`relaxation_dt_limit`; a longer `dt` is taken as substeps). The forcing
//! `(eta_q, eta_v)` of the paper's eqs. (flux)-(velocity) enters as
//! `s_rho = (eta_q - rho eta_v)/v` and `s_m = s_rho (w + gamma p) + rho eta_v`.
//!
//! Fluxes are HLL with wave-speed bounds `S_L = min(lambda1_L, lambda1_M)`,
//! `S_R = max(v_R, lambda1_L)` where `lambda1 = v - gamma p` and `M` is the middle state of the
//! exact Riemann solution (`w_M = w_L`, `v_M = v_R`). `S_R = v_R` is the exact contact speed, so a
//! contact is upwinded exactly (no downstream numerical precursor at the speed of the fastest
//! wave, as Rusanov would give). First order is explicit Euler on cell averages; second order is
//! MUSCL (monotonized-central limiter on `(rho, v)`, minmod in the boundary cells) advanced in
//! time by SSP-RK2 (Heun; two flux evaluations per step) or MUSCL-Hancock (a half-step
//! predictor of the primitive traces with the quasi-linear system, then one flux evaluation;
//! [`StepSettings::scheme`], [`SecondOrderScheme`]):
//! ```text
//!   RK2:      U^(1) = U^n + dt L(U^n),   U^{n+1} = U^n/2 + (U^(1) + dt L(U^(1)))/2
//!   Hancock:  W_h = W^n - dt/(2 dx) A(W^n) s + dt/2 S_W(W^n),
//!             U^{n+1} = U^n - dt/dx (F(W_h +- s/2)_{i+1/2} - F_{i-1/2}) + dt S(W_h)
//! ```
//! `A(W)` the Jacobian of the system in `W = (rho, v)`, `s` the limited slopes.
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
//!
//! The module is split along the scheme's jobs: [`settings`](StepSettings) and errors,
//! `pressure` (the pressure laws), `flux` (HLL), `reconstruction` (MUSCL slopes and traces),
//! `boundaries` (inlet branches, outlet), `source` (relaxation, forcing), `hancock` (the
//! MUSCL-Hancock predictor), `stage` (one evaluation of `L(U)`), `update` (the Euler and RK
//! updates, admissibility), `step` (the step driver, substeps, the queue's account), `readings`
//! (outlet flux and sensor readings) and `vacuum` (an empty cell is a valid state: its
//! velocity).

mod balance;
mod boundaries;
mod error;
mod estimation;
mod flux;
mod hancock;
mod pressure;
mod readings;
mod reconstruction;
mod settings;
mod source;
mod stage;
mod step;
mod update;
mod vacuum;

pub use crate::grid::Grid;
pub use balance::{MassBalance, StepReport};
pub use error::StepError;
pub use settings::{
    InletKind, Order, RELAXATION_DT_FRACTION, SecondOrderScheme, StepSettings, relaxation_dt_limit,
};
pub use source::Forcing;

use crate::dispatch::Isa;
use crate::{FundamentalDiagram, Segment};
use stage::Scratch;

/// The nonlinear multimodal ARZ plant on `[0, L]`.
#[derive(Debug)]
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
    source_limited_steps: u64,
    substepped_steps: u64,
    substeps: u64,
    /// the largest wave speed of the last stage evaluated [m/s]: a step it says would outrun
    /// `dt` goes straight to substeps (no wasted full-step attempt)
    last_speed: f64,
    scratch: Scratch,
    /// the instruction set the step kernels run on
    isa: Isa,
    /// cells whose forcing the a-posteriori source limiter drops for one retried step
    source_off: Vec<bool>,
}

/// `clone_from` reuses the buffers: the nonlinear detector copies plants into its snapshots and
/// forks thousands of times per run, and a copy into a plant of the same grid allocates nothing.
impl Clone for ArzPlant {
    fn clone(&self) -> Self {
        Self {
            grid: self.grid,
            tau: self.tau,
            fd: self.fd,
            rho_out: self.rho_out,
            settings: self.settings,
            dt: self.dt,
            t: self.t,
            rho: self.rho.clone(),
            m: self.m.clone(),
            rho1: self.rho1.clone(),
            m1: self.m1.clone(),
            d_rho: self.d_rho.clone(),
            d_m: self.d_m.clone(),
            x: self.x.clone(),
            queue: self.queue,
            balance: self.balance,
            fallback_steps: self.fallback_steps,
            source_limited_steps: self.source_limited_steps,
            substepped_steps: self.substepped_steps,
            substeps: self.substeps,
            last_speed: self.last_speed,
            scratch: self.scratch.clone(),
            isa: self.isa,
            source_off: self.source_off.clone(),
        }
    }

    fn clone_from(&mut self, src: &Self) {
        // every field named: a new field that is not copied here does not compile
        let Self {
            grid,
            tau,
            fd,
            rho_out,
            settings,
            dt,
            t,
            rho,
            m,
            rho1,
            m1,
            d_rho,
            d_m,
            x,
            queue,
            balance,
            fallback_steps,
            source_limited_steps,
            substepped_steps,
            substeps,
            last_speed,
            scratch,
            isa,
            source_off,
        } = src;
        self.grid = *grid;
        self.tau = *tau;
        self.fd = *fd;
        self.rho_out = *rho_out;
        self.settings = *settings;
        self.dt = *dt;
        self.t = *t;
        self.queue = *queue;
        self.balance = *balance;
        self.fallback_steps = *fallback_steps;
        self.source_limited_steps = *source_limited_steps;
        self.substepped_steps = *substepped_steps;
        self.substeps = *substeps;
        self.last_speed = *last_speed;
        self.isa = *isa;
        self.rho.clone_from(rho);
        self.m.clone_from(m);
        self.rho1.clone_from(rho1);
        self.m1.clone_from(m1);
        self.d_rho.clone_from(d_rho);
        self.d_m.clone_from(d_m);
        self.x.clone_from(x);
        self.scratch.clone_from(scratch);
        self.source_off.clone_from(source_off);
    }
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
        let checks: [(&'static str, f64, bool, &'static str); 7] = [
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
            (
                "dt",
                dt,
                dt <= relaxation_dt_limit(segment.tau) * f64::from(settings.max_substeps),
                "must be <= max_substeps * tau/2: the explicit relaxation takes steps of at most \
                 tau/2 (RELAXATION_DT_FRACTION), as substeps of a longer dt",
            ),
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
            source_limited_steps: 0,
            substepped_steps: 0,
            substeps: 0,
            last_speed: 0.0,
            scratch: Scratch::new(n),
            isa: Isa::detected(),
            source_off: vec![false; n],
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
            if !(rho[i] >= 0.0 && rho[i] <= self.fd.rho_max) {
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

    /// Sets the ramp queue \[veh\] and resets the accounting.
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
        let rho_vac = self.rho_vac();
        for i in 0..self.grid.n {
            let r = self.rho[i];
            let v = if r > rho_vac {
                self.m[i] / r - self.fd.pressure(r)
            } else {
                self.fd.v_f
            };
            self.m[i] = r * (v + fd.pressure(r));
        }
        self.fd = fd;
        self.rho_out = rho_out;
    }

    /// The instruction set the step kernels run on (default: [`Isa::detected`]).
    pub fn isa(&self) -> Isa {
        self.isa
    }

    /// Runs the step kernels on `isa` (both give bit-identical results; see
    /// [`crate::dispatch`]); an instruction set this CPU lacks is a [`StepError::Setting`].
    pub fn set_isa(&mut self, isa: Isa) -> Result<(), StepError> {
        if !isa.is_available() {
            return Err(StepError::Setting {
                field: "isa",
                value: f64::NAN,
                rule: "this CPU lacks the instruction set (AVX2 and FMA)",
            });
        }
        self.isa = isa;
        Ok(())
    }

    /// The current diagram.
    pub fn diagram(&self) -> FundamentalDiagram {
        self.fd
    }
    /// The grid.
    pub fn grid(&self) -> Grid {
        self.grid
    }
    /// The fixed step \[s\].
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// Current time \[s\].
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
    /// Cell velocities `v = m/rho - p(rho)` [m/s] (`v_f` in a vacuum cell, `rho <= 1e-12 rho_m`).
    pub fn velocity(&self) -> Vec<f64> {
        let rho_vac = self.rho_vac();
        self.rho
            .iter()
            .zip(&self.m)
            .map(|(&r, &m)| {
                if r > rho_vac {
                    m / r - self.fd.pressure(r)
                } else {
                    self.fd.v_f
                }
            })
            .collect()
    }

    /// The vacuum density `rho_vac = 1e-12 rho_m` [veh/m]: a cell at or below it is empty.
    pub fn rho_vac(&self) -> f64 {
        vacuum::VACUUM_FRACTION * self.fd.rho_max
    }
    /// Cell-centre positions \[m\].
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
    /// First-order steps redone without the forcing, or with the relaxation implicit, in the
    /// cells their sources would have emptied or reversed (the a-posteriori source limiter; 0
    /// on ordinary runs).
    pub fn source_limited_steps(&self) -> u64 {
        self.source_limited_steps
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
}

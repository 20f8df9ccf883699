//! One mode observer, eqs. (omegaHat)-(y_Hat) of the paper:
//! ```text
//!   What_t = -v What_x + k1(x) zeta,            Vhat_t = v h Vhat_x + beta(x) What + k2(x) zeta,
//!   What(0) = -h Vhat(0) + q_s + U_sigma - q*,  Vhat(L) = l What(L) + k3 zeta,
//!   zeta = (y_meas - q*) - c What(L).
//! ```
//! Discretized along the characteristics: `W` upwinded from the left (downstream at `v*`), `V`
//! from the right (upstream at `v* h`), MUSCL with the minmod limiter, SSP-RK2 on the
//! plant's clock. When the sample at `t_n` arrives, the observer first advances over
//! `[t_{n-1}, t_n]`: the inflow `q_s + U_sigma` of `t_{n-1}` is held (exactly as the meter held
//! it), the first stage's `zeta` uses `y(t_{n-1})`, the second `y(t_n)` with the stage state; then
//! `zeta(t_n)` is read from the updated state. This is causal, has no lag, and keeps the injection
//! consistent to second order (holding `y` over the step would leave an O(dt) error forcing).
//!
//! First order ([`Order::First`], the default when the plant runs first order): upwind cell
//! values and one explicit Euler step with `zeta(t_{n-1})`; `What(L) = What_{n-1}` and
//! `Vhat(0) = Vhat_0` (the upwind face values). It costs about a quarter of the second-order
//! step.

use rampguard_model::dispatch::{self, Isa, Kernel};
use rampguard_model::limiters::minmod;
use rampguard_model::{Grid, ModeConstants, Order};

use crate::{BacksteppingGains, DetectError, GainKind};

/// Settings of one observer (and of every observer of a bank): the gains, the target boundary
/// coefficient, the grid and the scheme order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverSettings {
    /// Gains of every observer. Default: derived.
    pub gains: GainKind,
    /// Target boundary coefficient `lambda` (0: finite-time convergence). Default 0.
    pub lambda: f64,
    /// Observer grid width \[m\].
    pub dx: f64,
    /// The observers' scheme order. Default: second.
    pub order: rampguard_model::Order,
}

/// What the supervisor has at one instant, and all an observer is fed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverInput {
    /// Measured outlet flux `y_meas` [veh/s].
    pub y_meas: f64,
    /// Measured mainline flow `q_s` [veh/s].
    pub q_s: f64,
    /// The ramp command the supervisor expects the meter to apply, `U_sigma` [veh/s].
    pub u_nominal: f64,
}

// The observer uses the linear plant's limiter (minmod): one discretization of the (W, V)
// system; with the monotonized-central limiter here and minmod in the plant the matched error
// plateaus near 2e-3 of its initial size instead of vanishing (docs/VALIDATION.md).

/// The observer of one admissible mode `j`.
#[derive(Debug, Clone)]
pub struct ModeObserver {
    mode: u32,
    c: ModeConstants,
    gains: BacksteppingGains,
    /// the observer's grid: `n = max(round(L/dx), MIN_CELLS)` cells of `L/n`
    grid: Grid,
    dt: f64,
    order: Order,
    beta: Vec<f64>,
    /// `dt k1`, `dt k2`, `dt beta` (first order: the Euler step's coefficients)
    dt_k1: Vec<f64>,
    dt_k2: Vec<f64>,
    dt_beta: Vec<f64>,
    w: Vec<f64>,
    v: Vec<f64>,
    w1: Vec<f64>,
    v1: Vec<f64>,
    dw: Vec<f64>,
    dv: Vec<f64>,
    /// internal steps of `dt` per sample (see [`ModeObserver::sampled`])
    substeps: usize,
    pending: Option<ObserverInput>,
    /// the instruction set the step kernels run on
    isa: Isa,
}

/// One internal step ([`ModeObserver::advance`]) as a kernel, compiled per instruction set.
struct InternalStep<'a> {
    observer: &'a mut ModeObserver,
    y0: f64,
    y1: f64,
    u_in: f64,
}

impl Kernel for InternalStep<'_> {
    type Output = Result<(), DetectError>;
    #[inline(always)]
    fn run(self) -> Self::Output {
        self.observer.advance(self.y0, self.y1, self.u_in)
    }
}

impl ModeObserver {
    /// Largest Courant number `max(v*, v* h) dt/dx` accepted.
    pub const MAX_CFL: f64 = 1.0;

    /// Fewest cells of an observer grid (the boundary closures use two cells at each end).
    pub const MIN_CELLS: usize = 4;

    /// The observer grid of a segment of length `length` with a width close to `dx`:
    /// `n = max(round(length/dx), MIN_CELLS)` cells of `length/n` ([`Grid::with_dx_at_least`]).
    pub fn grid_for(length: f64, dx: f64) -> Grid {
        Grid::with_dx_at_least(length, dx, Self::MIN_CELLS)
    }

    /// An observer of mode `mode` (constants `c` at the nominal `v_f`) on a grid of width close to
    /// `dx` dividing `L`, with the plant's fixed step `dt`, discretized at `order`; starts at
    /// `What = Vhat = 0`.
    pub fn new(
        mode: u32,
        c: ModeConstants,
        settings: &ObserverSettings,
        dt: f64,
    ) -> Result<Self, DetectError> {
        let ObserverSettings {
            gains: kind,
            lambda,
            dx,
            order,
        } = *settings;
        if !(c.h > 0.0 && c.h.is_finite()) {
            return Err(DetectError::Setting {
                field: "modes[].rho_star",
                value: c.h,
                rule: "gives h = (gamma p* - v*)/v* <= 0: the mode is not congested, and the \
                       backstepping observer's V would travel downstream (use a congested \
                       rho_star or another detector)",
            });
        }
        if !(dx > 0.0 && dx.is_finite()) {
            return Err(DetectError::Setting {
                field: "detector.dx",
                value: dx,
                rule: "must be finite and > 0",
            });
        }
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(DetectError::Setting {
                field: "dt",
                value: dt,
                rule: "must be finite and > 0",
            });
        }
        let grid = Self::grid_for(c.length, dx);
        let (n, dx) = (grid.n, grid.dx);
        let speed = c.v_star.max(c.v_star * c.h);
        let cfl = speed * dt / dx;
        if cfl > Self::MAX_CFL {
            return Err(DetectError::CflViolated {
                mode,
                cfl,
                dt,
                dt_max: Self::MAX_CFL * dx / speed,
            });
        }
        let x = grid.centres();
        let gains = BacksteppingGains::new(kind, &c, lambda, &x);
        let beta: Vec<f64> = x.iter().map(|&x| c.beta(x)).collect();
        let scaled = |v: &[f64]| v.iter().map(|k| dt * k).collect::<Vec<f64>>();
        let (dt_k1, dt_k2, dt_beta) = (scaled(&gains.k1), scaled(&gains.k2), scaled(&beta));
        Ok(Self {
            mode,
            c,
            gains,
            grid,
            dt,
            order,
            beta,
            dt_k1,
            dt_k2,
            dt_beta,
            w: vec![0.0; n],
            v: vec![0.0; n],
            w1: vec![0.0; n],
            v1: vec![0.0; n],
            dw: vec![0.0; n],
            dv: vec![0.0; n],
            substeps: 1,
            pending: None,
            isa: Isa::detected(),
        })
    }

    /// An observer fed one sample every `sample_dt` (a sensor's period, possibly longer than its
    /// CFL limit allows in one step): it takes `m = ceil(Courant(sample_dt) / MAX_CFL)` internal
    /// steps of `sample_dt / m` per sample, the inflow of `t_{n-1}` held over them (as the meter
    /// held it) and `y_meas` interpolated linearly between the two samples. `m = 1` is
    /// [`ModeObserver::new`] with `dt = sample_dt`.
    pub fn sampled(
        mode: u32,
        c: ModeConstants,
        settings: &ObserverSettings,
        sample_dt: f64,
    ) -> Result<Self, DetectError> {
        let grid = Self::grid_for(c.length, settings.dx);
        let speed = c.v_star.max(c.v_star * c.h);
        let cfl = speed * sample_dt / grid.dx;
        let m = if cfl.is_finite() && cfl > Self::MAX_CFL {
            (cfl / Self::MAX_CFL).ceil() as usize
        } else {
            1
        };
        let mut o = Self::new(mode, c, settings, sample_dt / m as f64)?;
        o.substeps = m;
        Ok(o)
    }

    /// Internal steps per sample.
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// The mode this observer assumes.
    pub fn mode(&self) -> u32 {
        self.mode
    }
    /// Its constants.
    pub fn constants(&self) -> &ModeConstants {
        &self.c
    }
    /// Its gains.
    pub fn gains(&self) -> &BacksteppingGains {
        &self.gains
    }
    /// Its grid.
    pub fn grid(&self) -> Grid {
        self.grid
    }
    /// Cells.
    pub fn cells(&self) -> usize {
        self.grid.n
    }
    /// Cell width \[m\].
    pub fn dx(&self) -> f64 {
        self.grid.dx
    }
    /// The estimate `What` at the centres.
    pub fn w(&self) -> &[f64] {
        &self.w
    }
    /// The estimate `Vhat` at the centres.
    pub fn v(&self) -> &[f64] {
        &self.v
    }
    /// Sets the estimates (e.g. to start from a known state); lengths must match.
    pub fn set_state(&mut self, w: &[f64], v: &[f64]) -> Result<(), DetectError> {
        if w.len() != self.grid.n || v.len() != self.grid.n {
            return Err(DetectError::Setting {
                field: "observer state length",
                value: w.len().min(v.len()) as f64,
                rule: "must equal the observer's cell count",
            });
        }
        self.w.copy_from_slice(w);
        self.v.copy_from_slice(v);
        Ok(())
    }

    /// The instruction set the step kernels run on (default: [`Isa::detected`]).
    pub fn isa(&self) -> Isa {
        self.isa
    }

    /// Runs the step kernels on `isa` (bit-identical results either way, see
    /// [`rampguard_model::dispatch`]); an instruction set this CPU lacks is refused.
    pub fn set_isa(&mut self, isa: Isa) -> Result<(), DetectError> {
        if !isa.is_available() {
            return Err(DetectError::Setting {
                field: "isa",
                value: f64::NAN,
                rule: "this CPU lacks the instruction set (AVX2 and FMA)",
            });
        }
        self.isa = isa;
        Ok(())
    }

    /// The scheme's order.
    pub fn order(&self) -> Order {
        self.order
    }

    /// `What(L)`: second order extrapolates from the last two cells, first order takes the last
    /// cell (its upwind face value).
    fn w_outlet(order: Order, w: &[f64]) -> f64 {
        let n = w.len();
        match order {
            Order::Second => w[n - 1] + 0.5 * (w[n - 1] - w[n - 2]),
            Order::First => w[n - 1],
        }
    }

    /// `Vhat(0)` (second-order extrapolation from the first two cells).
    fn v_inlet(v: &[f64]) -> f64 {
        v[0] - 0.5 * (v[1] - v[0])
    }

    /// The output `zeta = (y_meas - q*) - c What(L)` of the current estimate.
    pub fn zeta(&self, y_meas: f64) -> f64 {
        (y_meas - self.c.q_star) - self.c.c * Self::w_outlet(self.order, &self.w)
    }

    /// Takes the sample at `t_n`: advances the estimate from `t_{n-1}` (if there was a previous
    /// sample) and returns `zeta(t_n)`. A non-finite input is refused; with finite inputs the
    /// first-order scheme (a stable linear recursion: the Courant number is checked at
    /// construction) stays finite, and `zeta` is checked in both orders.
    pub fn step(&mut self, input: &ObserverInput) -> Result<f64, DetectError> {
        for value in [input.y_meas, input.q_s, input.u_nominal] {
            if !value.is_finite() {
                return Err(DetectError::NonFinite {
                    mode: self.mode,
                    value,
                });
            }
        }
        if let Some(prev) = self.pending {
            let u_in = prev.q_s + prev.u_nominal - self.c.q_star;
            let m = self.substeps;
            let dy = input.y_meas - prev.y_meas;
            for j in 0..m {
                // y_meas at the internal step's ends (the samples themselves when m = 1)
                let y0 = if j == 0 {
                    prev.y_meas
                } else {
                    prev.y_meas + dy * (j as f64 / m as f64)
                };
                let y1 = if j + 1 == m {
                    input.y_meas
                } else {
                    prev.y_meas + dy * ((j + 1) as f64 / m as f64)
                };
                dispatch::run_on(
                    self.isa,
                    InternalStep {
                        observer: self,
                        y0,
                        y1,
                        u_in,
                    },
                )?;
            }
        }
        self.pending = Some(*input);
        let z = self.zeta(input.y_meas);
        if !z.is_finite() {
            return Err(DetectError::NonFinite {
                mode: self.mode,
                value: z,
            });
        }
        Ok(z)
    }

    /// One internal step of `dt` from `y_meas = y0` to `y1` with the inflow `u_in` held.
    #[inline(always)]
    fn advance(&mut self, y0: f64, y1: f64, u_in: f64) -> Result<(), DetectError> {
        let zeta0 = self.zeta(y0);
        if self.order == Order::First {
            // explicit Euler on the upwind scheme, zeta and the inflow of the step's start
            upwind_euler(self, zeta0, u_in);
            return Ok(());
        }
        let dt = self.dt;
        rhs(self, false, zeta0, u_in);
        {
            let n = self.grid.n;
            let (w, v, dw, dv) = (&self.w[..n], &self.v[..n], &self.dw[..n], &self.dv[..n]);
            let (w1, v1) = (&mut self.w1[..n], &mut self.v1[..n]);
            for i in 0..n {
                w1[i] = w[i] + dt * dw[i];
                v1[i] = v[i] + dt * dv[i];
            }
        }
        let zeta1 = (y1 - self.c.q_star) - self.c.c * Self::w_outlet(self.order, &self.w1);
        rhs(self, true, zeta1, u_in);
        // a boolean AND (not a floating-point sum) keeps the loop vectorizable
        let mut ok = true;
        {
            let n = self.grid.n;
            let (w1, v1, dw, dv) = (&self.w1[..n], &self.v1[..n], &self.dw[..n], &self.dv[..n]);
            let (w, v) = (&mut self.w[..n], &mut self.v[..n]);
            for i in 0..n {
                let a = 0.5 * (w[i] + w1[i] + dt * dw[i]);
                let b = 0.5 * (v[i] + v1[i] + dt * dv[i]);
                w[i] = a;
                v[i] = b;
                ok &= (a.abs() < f64::INFINITY) & (b.abs() < f64::INFINITY);
            }
        }
        if ok {
            Ok(())
        } else {
            Err(DetectError::NonFinite {
                mode: self.mode,
                value: f64::NAN,
            })
        }
    }
}

/// Semi-discrete right-hand side of the observer into `dw`, `dv`.
///
/// `W`: face `i+1/2` from the left, `W_i + s_i/2` (ghost `W_{-1} = 2 W_b - W_0`, one-sided slope
/// in the last cell); `V`: face `i-1/2` from the right, `V_i - s_i/2` (ghost `V_n = 2 V_b -
/// V_{n-1}`, one-sided slope in the first cell). The boundary cells are handled outside the loops,
/// which run over equal-length slices without branches (they vectorize).
#[inline(always)]
fn rhs(o: &mut ModeObserver, stage: bool, zeta: f64, u_in: f64) {
    let n = o.grid.n;
    let (w, v) = if stage {
        (&o.w1[..n], &o.v1[..n])
    } else {
        (&o.w[..n], &o.v[..n])
    };
    let a = o.c.v_star / o.grid.dx;
    let b = o.c.v_star * o.c.h / o.grid.dx;
    let w_b = -o.c.h * ModeObserver::v_inlet(v) + u_in;
    let v_b = o.c.l * ModeObserver::w_outlet(Order::Second, w) + o.gains.k3 * zeta;
    let (k1, k2, beta) = (&o.gains.k1[..n], &o.gains.k2[..n], &o.beta[..n]);
    let (dw, dv) = (&mut o.dw[..n], &mut o.dv[..n]);
    // faces of W: fw[i] = face i+1/2 (i = 0..n-1); the inflow face is w_b
    // use dv as scratch for the W faces, then overwrite it
    {
        let fw = &mut *dv;
        fw[0] = w[0] + 0.5 * minmod(w[0] - (2.0 * w_b - w[0]), w[1] - w[0]);
        let (wl, wc, wr) = (&w[..n - 2], &w[1..n - 1], &w[2..n]);
        let f = &mut fw[1..n - 1];
        for i in 0..n - 2 {
            f[i] = wc[i] + 0.5 * minmod(wc[i] - wl[i], wr[i] - wc[i]);
        }
        fw[n - 1] = w[n - 1] + 0.5 * (w[n - 1] - w[n - 2]);
        dw[0] = -a * (fw[0] - w_b) + k1[0] * zeta;
        let (fl, fr) = (&fw[..n - 1], &fw[1..n]);
        let (d, kk) = (&mut dw[1..n], &k1[1..n]);
        for i in 0..n - 1 {
            d[i] = -a * (fr[i] - fl[i]) + kk[i] * zeta;
        }
    }
    // faces of V: gv[i] = face i-1/2 (i = 0..n-1), built in a local stack-free pass: reuse the
    // order of evaluation so that dv can be written after its faces are known
    let g0 = v[0] - 0.5 * (v[1] - v[0]);
    let gl = v[n - 1] - 0.5 * minmod(v[n - 1] - v[n - 2], (2.0 * v_b - v[n - 1]) - v[n - 1]);
    // interior faces i = 1..n-2
    // dv[i] = b (g[i+1] - g[i]) + beta_i w_i + k2_i zeta, with g[n] = v_b
    // compute g into dv first (shifted), then difference in place from left to right
    {
        let g = &mut *dv;
        let (vl, vc, vr) = (&v[..n - 2], &v[1..n - 1], &v[2..n]);
        let gi = &mut g[1..n - 1];
        for i in 0..n - 2 {
            gi[i] = vc[i] - 0.5 * minmod(vc[i] - vl[i], vr[i] - vc[i]);
        }
        g[0] = g0;
        g[n - 1] = gl;
        // difference: dv[i] = b (g[i+1] - g[i]) + ..., left to right keeps g[i+1] unread-after-write
        for i in 0..n - 1 {
            g[i] = b * (g[i + 1] - g[i]) + beta[i] * w[i] + k2[i] * zeta;
        }
        g[n - 1] = b * (v_b - g[n - 1]) + beta[n - 1] * w[n - 1] + k2[n - 1] * zeta;
    }
}

/// One explicit Euler step of the first-order upwind scheme:
/// `W_i += -(v* dt/dx) (W_i - W_{i-1}) + dt k1_i zeta` with `W_{-1} = -h Vhat_0 + u_in`, and
/// `V_i += (v* h dt/dx) (V_{i+1} - V_i) + dt (beta_i W_i + k2_i zeta)` with
/// `V_n = l What_{n-1} + k3 zeta` (all from the old state).
#[inline(always)]
fn upwind_euler(o: &mut ModeObserver, zeta: f64, u_in: f64) {
    let n = o.grid.n;
    let a = o.dt * o.c.v_star / o.grid.dx;
    let b = o.dt * o.c.v_star * o.c.h / o.grid.dx;
    // the old state in w, v; the new one into w1, v1, then swapped
    let (w_old, v_old) = (&o.w[..n], &o.v[..n]);
    let w_b = -o.c.h * v_old[0] + u_in;
    let v_b = o.c.l * w_old[n - 1] + o.gains.k3 * zeta;
    let (k1, k2, beta) = (&o.dt_k1[..n], &o.dt_k2[..n], &o.dt_beta[..n]);
    let (w, v) = (&mut o.w1[..n], &mut o.v1[..n]);
    w[0] = w_old[0] - a * (w_old[0] - w_b) + k1[0] * zeta;
    v[n - 1] =
        v_old[n - 1] + b * (v_b - v_old[n - 1]) + (beta[n - 1] * w_old[n - 1] + k2[n - 1] * zeta);
    {
        let (wl, wc) = (&w_old[..n - 1], &w_old[1..n]);
        let (kk, out) = (&k1[1..n], &mut w[1..n]);
        for i in 0..n - 1 {
            out[i] = wc[i] - a * (wc[i] - wl[i]) + kk[i] * zeta;
        }
    }
    {
        let (vc, vr) = (&v_old[..n - 1], &v_old[1..n]);
        let (wc, bb, kk) = (&w_old[..n - 1], &beta[..n - 1], &k2[..n - 1]);
        let out = &mut v[..n - 1];
        for i in 0..n - 1 {
            out[i] = vc[i] + b * (vr[i] - vc[i]) + (bb[i] * wc[i] + kk[i] * zeta);
        }
    }
    std::mem::swap(&mut o.w, &mut o.w1);
    std::mem::swap(&mut o.v, &mut o.v1);
}

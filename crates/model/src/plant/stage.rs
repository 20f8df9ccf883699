//! One evaluation of the semi-discrete operator `dU/dt = L(U)`:
//!
//! ```text
//!   L(U)_i = -(F_{i+1/2} - F_{i-1/2}) / dx + S(U_i)
//! ```
//! with the interior fluxes of [`super::flux`] (on cell averages, on the MUSCL traces of
//! [`super::reconstruction`], or on those traces advanced half a step by the MUSCL-Hancock
//! predictor of [`super::hancock`], whose sources are then taken at the half-step state), the
//! boundary fluxes of [`super::boundaries`] and the sources of [`super::source`]. It also checks
//! the CFL condition `max |S| dt/dx <= cfl` of every interface.

use super::ArzPlant;
use super::boundaries::{characteristic_inlet, demand_supply_inlet, outlet_flux};
use super::error::StepError;
use super::flux::first_order_fluxes;
use super::hancock::predict;
use super::pressure::Pressure;
use super::reconstruction::{limited_slopes, muscl_fluxes};
use super::settings::InletKind;
use super::source::{Forcing, add_forcing, relaxation};
use super::update::{lane_max, lane_sum};
use super::vacuum::{VACUUM_FRACTION, velocity};
use crate::limiters::fmax;

/// [`stage`] on first-order fluxes of the cell averages (an Euler step).
pub(super) const EULER: u8 = 0;
/// [`stage`] on the MUSCL traces (a stage of SSP-RK2).
pub(super) const MUSCL: u8 = 1;
/// [`stage`] on the MUSCL-Hancock traces at `t + dt/2`, sources at the half-step state.
pub(super) const HANCOCK: u8 = 2;

/// Per-stage scratch (structure of arrays).
#[derive(Debug, Default)]
pub(super) struct Scratch {
    v: Vec<f64>,
    /// limited slopes (second order)
    s_rho: Vec<f64>,
    s_v: Vec<f64>,
    /// MUSCL-Hancock: the half-step centre states
    rho_h: Vec<f64>,
    v_h: Vec<f64>,
    m_h: Vec<f64>,
    /// per-interface max |S|
    speed: Vec<f64>,
    f_rho: Vec<f64>,
    f_m: Vec<f64>,
    eta_q: Vec<f64>,
    eta_v: Vec<f64>,
}

/// `clone_from` reuses the buffers (no allocation when the sizes match): the detector's
/// snapshots and forks copy plants thousands of times per run.
impl Clone for Scratch {
    fn clone(&self) -> Self {
        Self {
            v: self.v.clone(),
            s_rho: self.s_rho.clone(),
            s_v: self.s_v.clone(),
            rho_h: self.rho_h.clone(),
            v_h: self.v_h.clone(),
            m_h: self.m_h.clone(),
            speed: self.speed.clone(),
            f_rho: self.f_rho.clone(),
            f_m: self.f_m.clone(),
            eta_q: self.eta_q.clone(),
            eta_v: self.eta_v.clone(),
        }
    }

    fn clone_from(&mut self, src: &Self) {
        let Self {
            v,
            s_rho,
            s_v,
            rho_h,
            v_h,
            m_h,
            speed,
            f_rho,
            f_m,
            eta_q,
            eta_v,
        } = src;
        self.v.clone_from(v);
        self.s_rho.clone_from(s_rho);
        self.s_v.clone_from(s_v);
        self.rho_h.clone_from(rho_h);
        self.v_h.clone_from(v_h);
        self.m_h.clone_from(m_h);
        self.speed.clone_from(speed);
        self.f_rho.clone_from(f_rho);
        self.f_m.clone_from(f_m);
        self.eta_q.clone_from(eta_q);
        self.eta_v.clone_from(eta_v);
    }
}

impl Scratch {
    /// Scratch for `n` cells.
    pub(super) fn new(n: usize) -> Self {
        Self {
            v: vec![0.0; n],
            s_rho: vec![0.0; n],
            s_v: vec![0.0; n],
            rho_h: vec![0.0; n],
            v_h: vec![0.0; n],
            m_h: vec![0.0; n],
            speed: vec![0.0; n],
            f_rho: vec![0.0; n + 1],
            f_m: vec![0.0; n + 1],
            eta_q: vec![0.0; n],
            eta_v: vec![0.0; n],
        }
    }
}

/// Result of one stage evaluation of `L(U)`.
#[derive(Clone, Copy)]
pub(super) struct StageFluxes {
    pub inflow: f64,
    pub outflow: f64,
    pub source: f64,
    pub capped: bool,
    /// Every interface satisfied `|S| dt/dx <= cfl`.
    pub cfl_ok: bool,
    /// The largest wave speed of the stage [m/s].
    pub max_speed: f64,
    /// Every reconstructed trace has `rho >= 0` and `v >= 0` (always true but for
    /// [`HANCOCK`], whose predicted traces can leave the invariant region).
    pub traces_ok: bool,
}

/// Evaluates `dU/dt = L(U)` of the state (`use_stage`: the RK stage arrays) into `d_rho`, `d_m`
/// (`source_off`: without the forcing in the cells `ArzPlant::source_off` marks), with the
/// fluxes of `KIND` ([`EULER`], [`MUSCL`] or [`HANCOCK`]; with `HANCOCK`, `t` is the half-step
/// time `t^n + dt/2` and the boundary data are those of the half step).
///
/// The hot loops run over equal-length slices with select-based min/max and no floating-point
/// reductions, so that they vectorize; the CFL condition is a boolean AND of `|S| <= limit` per
/// interface (the interface speeds are kept for the error message).
#[inline(always)]
pub(super) fn stage<P: Pressure, const KIND: u8>(
    plant: &mut ArzPlant,
    pr: P,
    use_stage: bool,
    q_total: f64,
    t: f64,
    forcing: Option<&dyn Forcing>,
    source_off: bool,
) -> Result<StageFluxes, StepError> {
    let n = plant.grid.n;
    let dx = plant.grid.dx;
    let inv_dx = 1.0 / dx;
    let inv_tau = 1.0 / plant.tau;
    let v_f = plant.fd.v_f;
    let limit = plant.settings.cfl * dx / plant.dt;
    let (rho, m) = if use_stage {
        (&plant.rho1[..n], &plant.m1[..n])
    } else {
        (&plant.rho[..n], &plant.m[..n])
    };
    let rho_vac = VACUUM_FRACTION * plant.fd.rho_max;
    let sc = &mut plant.scratch;
    // primitive velocity: the one division per cell (v_f in a vacuum cell)
    for ((v, &r), &mm) in sc.v[..n].iter_mut().zip(rho).zip(m) {
        *v = velocity(pr, r, mm, rho_vac, v_f);
    }
    let v = &sc.v[..n];
    // interior interfaces i+1/2, i = 0..n-2 -> flux index i+1
    let (ok, v_in, rho_end, v_end, rho_0, v_0);
    let mut traces_ok = true;
    if KIND == EULER {
        ok = first_order_fluxes(
            pr,
            rho,
            v,
            &mut sc.f_rho[1..n],
            &mut sc.f_m[1..n],
            &mut sc.speed[..n - 1],
            limit,
        );
        v_in = v[0];
        rho_end = rho[n - 1];
        v_end = v[n - 1];
        (rho_0, v_0) = (rho[0], v[0]);
    } else {
        limited_slopes(rho, &mut sc.s_rho[..n]);
        limited_slopes(v, &mut sc.s_v[..n]);
        // the traces are W +- s/2 about the cell states: the averages (MUSCL), or the half-step
        // states of the Hancock predictor
        let (rho_c, v_c): (&[f64], &[f64]) = if KIND == HANCOCK {
            traces_ok = predict(
                pr,
                0.5 * plant.dt * inv_dx,
                0.5 * plant.dt * inv_tau,
                v_f,
                rho,
                v,
                &sc.s_rho[..n],
                &sc.s_v[..n],
                &mut sc.rho_h[..n],
                &mut sc.v_h[..n],
                &mut sc.m_h[..n],
            );
            (&sc.rho_h[..n], &sc.v_h[..n])
        } else {
            (rho, v)
        };
        ok = muscl_fluxes(
            pr,
            rho_c,
            v_c,
            &sc.s_rho[..n],
            &sc.s_v[..n],
            &mut sc.f_rho[1..n],
            &mut sc.f_m[1..n],
            &mut sc.speed[..n - 1],
            limit,
        );
        v_in = v_c[0] - 0.5 * sc.s_v[0];
        rho_end = rho_c[n - 1] + 0.5 * sc.s_rho[n - 1];
        v_end = v_c[n - 1] + 0.5 * sc.s_v[n - 1];
        (rho_0, v_0) = (rho_c[0], v_c[0]);
    }
    let rho_cap = plant.settings.rho_cap_fraction * plant.fd.rho_max;
    let inlet = match plant.settings.inlet {
        InletKind::Characteristic => {
            characteristic_inlet(pr, v_f, rho_cap, rho_0, v_0, v_in, q_total)
        }
        InletKind::Lebacque => demand_supply_inlet(pr, v_f, v_in, q_total),
    };
    sc.f_rho[0] = inlet.f_rho;
    sc.f_m[0] = inlet.f_m;
    let s_in = inlet.speed;
    let (f_out, fm_out, s_out) = outlet_flux(pr, rho_end, v_end, plant.rho_out);
    sc.f_rho[n] = f_out;
    sc.f_m[n] = fm_out;
    let ok = ok && s_in <= limit && s_out <= limit;
    let max_speed = if ok {
        fmax(lane_max(&sc.speed[..n - 1]), fmax(s_in, s_out))
    } else {
        // slow path, only to report the violation
        sc.speed[..n - 1].iter().fold(
            fmax(s_in, s_out),
            |a, &b| if b > a || b.is_nan() { b } else { a },
        )
    };

    // flux divergence with the relaxation source (at the half-step state for HANCOCK)
    let (rho_s, m_s, v_s): (&[f64], &[f64], &[f64]) = if KIND == HANCOCK {
        (&sc.rho_h[..n], &sc.m_h[..n], &sc.v_h[..n])
    } else {
        (rho, m, &sc.v[..n])
    };
    {
        let (fl, frr) = (&sc.f_rho[..n], &sc.f_rho[1..n + 1]);
        let (ml, mr) = (&sc.f_m[..n], &sc.f_m[1..n + 1]);
        let d_rho = &mut plant.d_rho[..n];
        let d_m = &mut plant.d_m[..n];
        for i in 0..n {
            d_rho[i] = -(frr[i] - fl[i]) * inv_dx;
            d_m[i] = -(mr[i] - ml[i]) * inv_dx + relaxation(rho_s[i], m_s[i], v_s[i], v_f, inv_tau);
        }
    }
    let mut source = 0.0;
    if let Some(f) = forcing {
        f.eval(t, &plant.x, &mut sc.eta_q, &mut sc.eta_v);
        let off = if source_off {
            Some(&plant.source_off[..n])
        } else {
            None
        };
        add_forcing(
            pr,
            plant.dt,
            off,
            (rho, m),
            (rho_s, v_s),
            &mut sc.eta_q[..n],
            &sc.eta_v[..n],
            &mut plant.d_rho[..n],
            &mut plant.d_m[..n],
        );
        source = lane_sum(&sc.eta_q[..n]) * dx;
    }
    plant.last_speed = max_speed;
    Ok(StageFluxes {
        inflow: inlet.f_rho,
        outflow: f_out,
        source,
        capped: q_total > inlet.supply,
        cfl_ok: ok,
        max_speed,
        traces_ok,
    })
}

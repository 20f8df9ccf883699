//! The step driver: one step of `dt` (Euler, or SSP-RK2 or MUSCL-Hancock with their first-order
//! fallback), the substeps of a step whose state outruns the CFL limit, the ramp queue's account
//! and the rejected-state checks.

use super::ArzPlant;
use super::balance::StepReport;
use super::error::StepError;
use super::pressure::{Pressure, PressureLaw};
use super::settings::{Order, SecondOrderScheme, relaxation_dt_limit};
use super::source::{Forcing, relaxation};
use super::stage::{EULER, HANCOCK, MUSCL, StageFluxes, stage};
use super::update::{
    VELOCITY_TOLERANCE, admissible_or_vacuum, euler_checked, rk_average, rk_predict,
};
use super::vacuum::velocity;
use crate::dispatch::{self, Kernel};

/// One step's arithmetic ([`ArzPlant::advance`]) as a kernel, compiled per instruction set.
struct Advance<'a, P> {
    plant: &'a mut ArzPlant,
    pr: P,
    q_total: [f64; 2],
    forcing: Option<&'a dyn Forcing>,
}

impl<P: Pressure> Kernel for Advance<'_, P> {
    type Output = Result<StepReport, StepError>;
    #[inline(always)]
    fn run(self) -> Self::Output {
        self.plant.advance(self.pr, self.q_total, self.forcing)
    }
}

impl ArzPlant {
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
    /// sees `d0`, the second `d1`, MUSCL-Hancock's one flux `(d0 + d1)/2` (first order uses
    /// `d0`); the demanded vehicles are `(d0 + d1) dt / 2` (`d0 dt` in first order).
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
            && (self.last_speed * self.dt > self.settings.cfl * self.grid.dx
                || self.dt > relaxation_dt_limit(self.tau))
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
    /// 5 % margin for the speed to grow within the step), each at most `tau/2`
    /// ([`super::relaxation_dt_limit`]).
    fn substeps_for(&self, speed: f64, span: f64) -> f64 {
        (1.05 * speed * span / (self.settings.cfl * self.grid.dx))
            .ceil()
            .max((span / relaxation_dt_limit(self.tau)).ceil())
            .max(2.0)
    }

    /// Redoes a step whose state outran the CFL limit of `dt` as `m` equal substeps (the demand
    /// interpolated linearly over the step, the queue carried between them); a substep that
    /// still violates the limit splits what remains again. More than
    /// [`super::StepSettings::max_substeps`] substeps in all is a [`StepError::CflViolated`].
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

    /// One step of `dt`; a CFL violation leaves the state untouched. The ramp queue's account:
    /// `Q += q_in dt - f dt` (the demand that arrived minus what the inlet admitted).
    fn try_step(
        &mut self,
        d0: f64,
        d1: f64,
        forcing: Option<&dyn Forcing>,
    ) -> Result<StepReport, StepError> {
        let (a0, a1) = (d0.max(0.0), d1.max(0.0));
        let waiting = self.queue / self.dt;
        let q_total = [a0 + waiting, a1 + waiting];
        let isa = self.isa;
        let report = match PressureLaw::of(&self.fd) {
            PressureLaw::Linear(pr) => dispatch::run_on(
                isa,
                Advance {
                    plant: self,
                    pr,
                    q_total,
                    forcing,
                },
            )?,
            PressureLaw::Power(pr) => dispatch::run_on(
                isa,
                Advance {
                    plant: self,
                    pr,
                    q_total,
                    forcing,
                },
            )?,
            PressureLaw::Triangular(pr) => dispatch::run_on(
                isa,
                Advance {
                    plant: self,
                    pr,
                    q_total,
                    forcing,
                },
            )?,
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

    #[inline(always)]
    fn advance<P: Pressure>(
        &mut self,
        pr: P,
        q_total: [f64; 2],
        forcing: Option<&dyn Forcing>,
    ) -> Result<StepReport, StepError> {
        match self.settings.order {
            Order::First => self.first_order_step(pr, q_total[0], forcing),
            Order::Second => {
                let step = match self.settings.scheme {
                    SecondOrderScheme::Rk2 => self.second_order_step(pr, q_total, forcing)?,
                    SecondOrderScheme::Hancock => self.hancock_step(pr, q_total, forcing)?,
                };
                match step {
                    Some(report) => Ok(report),
                    None => {
                        // positivity or v >= 0 would be lost (MUSCL + RK2 keeps positivity only
                        // for CFL <= 1/2, MUSCL-Hancock's traces can leave the invariant region):
                        // redo this step at first order, which keeps both for CFL <= 1
                        self.fallback_steps += 1;
                        let mut report = self.first_order_step(pr, q_total[0], forcing)?;
                        report.fallback = true;
                        Ok(report)
                    }
                }
            }
        }
    }

    /// One explicit Euler step on first-order fluxes into the stage arrays, swapped in when
    /// every cell is admissible (vacuum included). A step whose sources would make a cell
    /// inadmissible is redone in the offending cells only (an a-posteriori source limiter; the
    /// fluxes are the same, and the flux update alone keeps `rho >= 0` and `v >= 0` under the
    /// CFL condition):
    /// 1. without the forcing there (it removes vehicles or speed a nearly empty cell does not
    ///    have);
    /// 2. if still inadmissible, with the relaxation taken point-implicitly on the flux update
    ///    there ([`Self::implicit_relaxation`]: a jam front that stops the cell within the step
    ///    while the explicit relaxation, evaluated on the old state, still brakes it).
    ///
    /// The source total counts what was applied, so vehicles stay conserved (the relaxation
    /// moves `m` only).
    #[inline(always)]
    fn first_order_step<P: Pressure>(
        &mut self,
        pr: P,
        q_total: f64,
        forcing: Option<&dyn Forcing>,
    ) -> Result<StepReport, StepError> {
        let (dt, t0) = (self.dt, self.t);
        let s = stage::<P, EULER>(self, pr, false, q_total, t0, forcing, false)?;
        self.check_cfl(&s)?;
        if self.euler_into_stage(pr, dt) {
            return Ok(self.accept_euler(s, dt));
        }
        self.limited_first_order_step(pr, q_total, forcing, s)
    }

    /// Steps 1 and 2 of [`Self::first_order_step`], after its Euler update left the admissible
    /// set (`s`: that update's stage).
    #[cold]
    fn limited_first_order_step<P: Pressure>(
        &mut self,
        pr: P,
        q_total: f64,
        forcing: Option<&dyn Forcing>,
        mut s: StageFluxes,
    ) -> Result<StepReport, StepError> {
        let (dt, t0) = (self.dt, self.t);
        if !(self.stage_finite() && self.mark_source_off(pr)) {
            return Err(self.state_error(true));
        }
        if forcing.is_some() {
            s = stage::<P, EULER>(self, pr, false, q_total, t0, forcing, true)?;
            if self.euler_into_stage(pr, dt) {
                self.source_off.fill(false);
                self.source_limited_steps += 1;
                return Ok(self.accept_euler(s, dt));
            }
            // mark the cells still inadmissible (their forcing, when they were marked before,
            // is off in this stage)
            if !(self.stage_finite() && self.mark_source_off(pr)) {
                self.source_off.fill(false);
                return Err(self.state_error(true));
            }
        }
        let ok = self.implicit_relaxation(pr);
        self.source_off.fill(false);
        if ok {
            self.source_limited_steps += 1;
            return Ok(self.accept_euler(s, dt));
        }
        Err(self.state_error(true))
    }

    /// In each cell `source_off` marks (whose `d_rho`, `d_m` hold the flux divergence, the
    /// explicit relaxation `r(U^n)` and whatever forcing the stage kept there), replaces the
    /// stage state by that update without the relaxation, `U* = U^n + dt (D - (0, r(U^n)))`,
    /// relaxed point-implicitly:
    /// ```text
    ///   v^{n+1} = (v* + k V+(rho*)) / (1 + k),   k = dt/tau,   rho^{n+1} = rho*
    /// ```
    /// a convex combination of `v* >= 0` and `V+ >= 0`, so admissible for any `k` (backward
    /// Euler of `v_t = (V+ - v)/tau` on the flux update). True when every cell is admissible.
    fn implicit_relaxation<P: Pressure>(&mut self, pr: P) -> bool {
        let (dt, rho_vac, v_f) = (self.dt, self.rho_vac(), self.fd.v_f);
        let inv_tau = 1.0 / self.tau;
        let k = dt * inv_tau;
        for i in 0..self.grid.n {
            if !self.source_off[i] {
                continue;
            }
            let (r, mm) = (self.rho[i], self.m[i]);
            let v = velocity(pr, r, mm, rho_vac, v_f);
            let rs = self.rho1[i];
            if rs <= rho_vac {
                continue;
            }
            let ms = mm + dt * (self.d_m[i] - relaxation(r, mm, v, v_f, inv_tau));
            let p = pr.p(rs);
            let vs = ms / rs - p;
            let vn = (vs + k * (v_f - p).max(0.0)) / (1.0 + k);
            self.m1[i] = rs * (vn + p);
        }
        (0..self.grid.n).all(|i| admissible_or_vacuum(pr, self.rho1[i], self.m1[i], rho_vac))
    }

    /// `U^(1) = U + dt L(U)` into the stage arrays; true when every cell is admissible.
    #[inline(always)]
    fn euler_into_stage<P: Pressure>(&mut self, pr: P, dt: f64) -> bool {
        let n = self.grid.n;
        let rho_vac = self.rho_vac();
        euler_checked(
            pr,
            rho_vac,
            &self.rho[..n],
            &self.m[..n],
            &self.d_rho[..n],
            &self.d_m[..n],
            &mut self.rho1[..n],
            &mut self.m1[..n],
            dt,
        )
    }

    /// Takes the stage arrays as the new state and books the stage's boundary fluxes.
    #[inline(always)]
    fn accept_euler(&mut self, s: StageFluxes, dt: f64) -> StepReport {
        std::mem::swap(&mut self.rho, &mut self.rho1);
        std::mem::swap(&mut self.m, &mut self.m1);
        self.balance.source += dt * s.source;
        StepReport {
            admitted: dt * s.inflow,
            outflow: dt * s.outflow,
            capped: s.capped,
            fallback: false,
        }
    }

    /// Marks the cells whose Euler update is inadmissible; true when there is one.
    #[cold]
    fn mark_source_off<P: Pressure>(&mut self, pr: P) -> bool {
        let rho_vac = self.rho_vac();
        let mut any = false;
        for i in 0..self.grid.n {
            let bad = !admissible_or_vacuum(pr, self.rho1[i], self.m1[i], rho_vac);
            self.source_off[i] = bad;
            any |= bad;
        }
        any
    }

    /// SSP-RK2 on MUSCL fluxes; `None` when a stage or the result loses positivity, nears vacuum
    /// (`rho < 1e-3 rho_m`) or has a reconstructed face state beyond the CFL limit (the state is
    /// left untouched then, and the step is redone at first order).
    #[inline(always)]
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
        let s1 = stage::<P, MUSCL>(self, pr, false, q_total[0], t0, forcing, false)?;
        if !s1.cfl_ok {
            // the reconstruction made a face state faster than the CFL allows (a sharp jam / free
            // flow front): substeps at second order when allowed, else the first-order step
            // decides whether the violation is real
            return self.reconstruction_too_fast(&s1);
        }
        let ok = rk_predict(
            pr,
            &self.rho[..n],
            &self.m[..n],
            &self.d_rho[..n],
            &self.d_m[..n],
            &mut self.rho1[..n],
            &mut self.m1[..n],
            dt,
            floor,
        );
        if !ok {
            return self.stage_rejected();
        }
        let s2 = stage::<P, MUSCL>(self, pr, true, q_total[1], t0 + dt, forcing, false)?;
        if !s2.cfl_ok {
            return self.reconstruction_too_fast(&s2);
        }
        let ok = rk_average(
            pr,
            &self.rho[..n],
            &self.m[..n],
            &self.d_rho[..n],
            &self.d_m[..n],
            &mut self.rho1[..n],
            &mut self.m1[..n],
            dt,
            floor,
        );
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

    /// MUSCL-Hancock (`super::hancock`): one stage at `t + dt/2` with the demand
    /// `(q_0 + q_1)/2`, then `U^{n+1} = U^n + dt L_h(U^n)`. `None` when a predicted trace leaves
    /// the invariant region (`rho >= 0`, `v >= 0`), the result loses positivity, nears vacuum
    /// (`rho < 1e-3 rho_m`) or has `v < 0`, or a trace is beyond the CFL limit without
    /// substeps (the state is left untouched then, and the step is redone at first order).
    #[inline(always)]
    fn hancock_step<P: Pressure>(
        &mut self,
        pr: P,
        q_total: [f64; 2],
        forcing: Option<&dyn Forcing>,
    ) -> Result<Option<StepReport>, StepError> {
        let dt = self.dt;
        let t_half = self.t + 0.5 * dt;
        let n = self.grid.n;
        let floor = 1e-3 * self.fd.rho_max;
        let q_half = 0.5 * (q_total[0] + q_total[1]);
        let s = stage::<P, HANCOCK>(self, pr, false, q_half, t_half, forcing, false)?;
        if !s.traces_ok {
            // checked before the CFL: a trace outside the invariant region has meaningless
            // wave speeds
            return Ok(None);
        }
        if !s.cfl_ok {
            return self.reconstruction_too_fast(&s);
        }
        let ok = rk_predict(
            pr,
            &self.rho[..n],
            &self.m[..n],
            &self.d_rho[..n],
            &self.d_m[..n],
            &mut self.rho1[..n],
            &mut self.m1[..n],
            dt,
            floor,
        );
        if !ok {
            return self.stage_rejected();
        }
        std::mem::swap(&mut self.rho, &mut self.rho1);
        std::mem::swap(&mut self.m, &mut self.m1);
        self.balance.source += dt * s.source;
        Ok(Some(StepReport {
            admitted: dt * s.inflow,
            outflow: dt * s.outflow,
            capped: s.capped,
            fallback: false,
        }))
    }

    /// A second-order stage outran the CFL limit: with substeps allowed, the step is redone as
    /// substeps (a [`StepError::CflViolated`], the state untouched); without, at first order.
    #[cold]
    fn reconstruction_too_fast(&self, s: &StageFluxes) -> Result<Option<StepReport>, StepError> {
        if self.settings.max_substeps > 1 {
            self.check_cfl(s).map(|_| None)
        } else {
            Ok(None)
        }
    }

    #[inline(always)]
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

    /// A second-order stage left the admissible set: a lost positivity, `v < 0`, or a
    /// non-finite value, which `(rho/rho_m)^gamma` of a negative reconstructed trace gives for a
    /// non-integer `gamma` (measured: `paper-table` with `segment.gamma = 2.5`, a diverging
    /// loop, at the outlet cell). The step is redone at first order from the admissible state
    /// (`Ok(None)`); only a first-order step that cannot be made admissible is a breakdown.
    #[cold]
    fn stage_rejected(&self) -> Result<Option<StepReport>, StepError> {
        Ok(None)
    }

    /// True when every stage value is finite (used to tell a lost positivity from a breakdown).
    fn stage_finite(&self) -> bool {
        self.rho1.iter().chain(&self.m1).all(|x| x.is_finite())
    }

    /// The first bad cell of the state (`stage`: the stage arrays) as an error: a non-finite
    /// value, `rho < 0`, or `v < 0` outside vacuum.
    #[cold]
    fn state_error(&self, stage: bool) -> StepError {
        let (rho, m) = if stage {
            (&self.rho1, &self.m1)
        } else {
            (&self.rho, &self.m)
        };
        let rho_vac = self.rho_vac();
        for i in 0..self.grid.n {
            if !rho[i].is_finite() {
                return StepError::NonFinite {
                    t: self.t,
                    cell: i,
                    value: rho[i],
                };
            }
            if !m[i].is_finite() {
                return StepError::NonFinite {
                    t: self.t,
                    cell: i,
                    value: m[i],
                };
            }
            if rho[i] < 0.0 {
                return StepError::BadDensity {
                    t: self.t,
                    cell: i,
                    value: rho[i],
                };
            }
            let v = m[i] / rho[i] - self.fd.pressure(rho[i]);
            if rho[i] > rho_vac && v < -VELOCITY_TOLERANCE {
                return StepError::NegativeVelocity {
                    t: self.t,
                    cell: i,
                    value: v,
                };
            }
        }
        StepError::NonFinite {
            t: self.t,
            cell: 0,
            value: f64::NAN,
        }
    }
}

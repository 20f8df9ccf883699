//! The tracker of the intended-law hypothesis `H0`: one main filter (a nudged ARZ copy at the
//! fitted free-flow speed) and a grid of open-loop copies over the `v_f` range whose one-block
//! predictions fit that speed (joint state-parameter estimation on a `v_f` grid).
//!
//! Every copy is an [`ArzPlant`] on the estimator grid with the diagram of the current mode: the
//! plant's own boundaries (the inlet demand with the ramp queue and the density cap,
//! `rho(L) = rho*`), driven by the block-mean intended demand `max(0, q_s + U_sigma)`.
//!
//! **`v_f` fit (multiple shooting).** Grid copy `g` runs at `v_f,g = v_f,nominal + o_g`, `o_g`
//! evenly spaced in `[-w, w]`, open loop, and is restarted from the main filter's state (with its
//! own diagram) every `vf_window_s`; its block predictions `yhat_g` over the window are what
//! `v_f,g` does from a synchronised state. The fit minimizes, over the segment between neighbours
//! `g, g+1` and `a in [0, 1]`,
//! ```text
//!   J_g(a) = sum_b || z_b - yhat_g,b - a (yhat_g+1,b - yhat_g,b) ||^2_{S_b}
//!          = A_g - 2 a B_g + a^2 C_g,
//! ```
//! (sums over past blocks, `S_b = diag(s_c^2)`, optionally discounted by
//! `exp(-block/vf_memory_s)`): three running sums per segment, and the estimate is
//! `vhat_f = v_f,g + a (v_f,g+1 - v_f,g)`.
//!
//! **Main filter.** The copy whose predictions are `H0`'s runs at `vhat_f` (its diagram is reset,
//! density and speed kept, whenever the estimate moves) and is nudged by its own innovations
//! ([`crate::nonlinear::ObservationMap::nudge`]). Forks are clones of it and follow the same
//! `vhat_f`, so a fork and the main filter are bit-identical until the fork's law changes
//! something.

use rampguard_model::{ArzPlant, FundamentalDiagram, Grid, Segment, StepSettings};

use crate::DetectError;
use crate::nonlinear::ModeModel;

/// The `H0` filter and its `v_f` grid.
#[derive(Debug, Clone)]
pub(crate) struct Tracker {
    /// index of the mode whose diagram the copies use
    pub mode: usize,
    /// the main filter
    pub main: ArzPlant,
    /// the `v_f` the main filter (and every fork) runs at
    pub main_v_f: f64,
    /// open-loop grid copies
    pub copies: Vec<ArzPlant>,
    pub v_f: Vec<f64>,
    /// `A_g` (one per copy), `B_g`, `C_g` (one per segment)
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    /// the current fit: segment and position
    seg: usize,
    pos: f64,
    /// the ensemble (EnKF method)
    pub ensemble: Option<crate::nonlinear::ensemble::Ensemble>,
}

/// What builds a copy.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CopyFactory {
    pub segment: Segment,
    pub grid: Grid,
    pub step: StepSettings,
    pub dt: f64,
    pub half_width: f64,
    pub points: usize,
}

impl CopyFactory {
    pub fn diagram(&self, v_f: f64) -> FundamentalDiagram {
        FundamentalDiagram {
            v_f,
            rho_max: self.segment.rho_max,
            gamma: self.segment.gamma,
        }
    }

    /// The grid of free-flow speeds about `v_nominal`.
    pub fn speeds(&self, v_nominal: f64) -> Vec<f64> {
        let g = self.points.max(1);
        if g == 1 || self.half_width <= 0.0 {
            return vec![v_nominal; g];
        }
        (0..g)
            .map(|i| {
                v_nominal - self.half_width + 2.0 * self.half_width * i as f64 / (g - 1) as f64
            })
            .collect()
    }

    /// A copy at the uniform equilibrium `(rho*, V(rho*))` of `v_f`.
    pub fn at_equilibrium(&self, v_f: f64, rho_star: f64) -> Result<ArzPlant, DetectError> {
        ArzPlant::new(
            &self.segment,
            self.diagram(v_f),
            rho_star,
            self.grid,
            self.step,
            self.dt,
        )
        .map_err(|e| DetectError::Estimator { t: 0.0, source: e })
    }
}

impl Tracker {
    /// Every copy at the equilibrium of `mode` at the nominal `v_f`, the grid copies at theirs.
    pub fn new(f: &CopyFactory, modes: &[ModeModel], mode: usize) -> Result<Self, DetectError> {
        let m = &modes[mode];
        let v_f = f.speeds(m.v_f);
        let copies = v_f
            .iter()
            .map(|&v| f.at_equilibrium(v, m.rho_star))
            .collect::<Result<Vec<_>, _>>()?;
        let main = f.at_equilibrium(m.v_f, m.rho_star)?;
        Ok(Self::with(mode, main, m.v_f, copies, v_f))
    }

    fn with(
        mode: usize,
        main: ArzPlant,
        main_v_f: f64,
        copies: Vec<ArzPlant>,
        v_f: Vec<f64>,
    ) -> Self {
        let g = copies.len();
        let centre = (g - 1) / 2;
        Self {
            mode,
            main,
            main_v_f,
            copies,
            v_f,
            a: vec![0.0; g],
            b: vec![0.0; g.saturating_sub(1)],
            c: vec![0.0; g.saturating_sub(1)],
            seg: centre.min(g.saturating_sub(2)),
            pos: if g >= 2 && centre >= g - 1 { 1.0 } else { 0.0 },
            ensemble: None,
        }
    }

    /// The traffic mode changed to `mode`: the main filter keeps its density and speed and takes
    /// the new mode's diagram at its nominal `v_f`; the grid restarts from it and the fit
    /// restarts.
    pub fn change_mode(&mut self, f: &CopyFactory, modes: &[ModeModel], mode: usize) {
        let m = &modes[mode];
        let mut main = self.main.clone();
        main.set_diagram(f.diagram(m.v_f), m.rho_star);
        let v_f = f.speeds(m.v_f);
        let copies = v_f
            .iter()
            .map(|&v| {
                let mut c = main.clone();
                c.set_diagram(f.diagram(v), m.rho_star);
                c
            })
            .collect();
        let mut ens = self.ensemble.take();
        if let Some(e) = ens.as_mut() {
            e.change_mode(f, &modes[self.mode], m);
        }
        *self = Self::with(mode, main, m.v_f, copies, v_f);
        self.ensemble = ens;
    }

    /// Restarts every grid copy from the main filter's state, each with its own diagram.
    pub fn resync(&mut self, f: &CopyFactory, rho_out: f64) {
        for (c, &v) in self.copies.iter_mut().zip(&self.v_f) {
            let mut s = self.main.clone();
            s.set_diagram(f.diagram(v), rho_out);
            *c = s;
        }
    }

    /// The fitted `v_f`.
    pub fn v_f_estimate(&self) -> f64 {
        if self.v_f.len() < 2 {
            self.v_f[0]
        } else {
            self.v_f[self.seg] + self.pos * (self.v_f[self.seg + 1] - self.v_f[self.seg])
        }
    }

    /// Adds one block of the grid copies' predictions (`pred`, row `g` for copy `g`) to the fit
    /// (`z` observed, `inv_var = 1/s_c^2`), discounted by `forget`, and moves the fit to the new
    /// minimum.
    pub fn update_fit(
        &mut self,
        pred: &[f64],
        channels: usize,
        z: &[f64],
        inv_var: &[f64],
        forget: f64,
    ) {
        let gs = self.copies.len();
        for g in 0..gs {
            let mut a = 0.0;
            for c in 0..channels {
                let e = z[c] - pred[g * channels + c];
                a += e * e * inv_var[c];
            }
            self.a[g] = forget * self.a[g] + a;
        }
        for g in 0..gs.saturating_sub(1) {
            let (mut b, mut cc) = (0.0, 0.0);
            for c in 0..channels {
                let e = z[c] - pred[g * channels + c];
                let d = pred[(g + 1) * channels + c] - pred[g * channels + c];
                b += e * d * inv_var[c];
                cc += d * d * inv_var[c];
            }
            self.b[g] = forget * self.b[g] + b;
            self.c[g] = forget * self.c[g] + cc;
        }
        if gs < 2 {
            return;
        }
        let mut best = (f64::INFINITY, self.seg, self.pos);
        for g in 0..gs - 1 {
            let pos = if self.c[g] > 0.0 {
                (self.b[g] / self.c[g]).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let j = self.a[g] - 2.0 * pos * self.b[g] + pos * pos * self.c[g];
            // a NaN cost never wins (the comparison is false)
            if j < best.0 {
                best = (j, g, pos);
            }
        }
        self.seg = best.1;
        self.pos = best.2;
    }
}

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
//! **Main filters.** `K` variants run at `vhat_f + d_k` (`d_k = 0, -delta, +delta, ...`; their
//! diagrams are reset, density and speed kept, whenever the estimate moves) and are nudged by their
//! own innovations ([`crate::nonlinear::ObservationMap::nudge`]). A higher free-flow speed empties
//! the inlet region sooner, so the variants bracket when the plant's inlet turns free (the two
//! branches carry the same flux, and a flow sensor cannot tell them apart in steady state).
//! `H0`'s prediction of a block is the variant with the lowest recent Huber score before the block
//! (discounted by `exp(-block/select_memory_s)`, switching only when another beats it by
//! `select_margin`), and every `adopt_every_s` the worst variant restarts from the best one's
//! state. Forks are clones of the selected variant and follow `vhat_f` plus its offset, so a fork
//! and its parent are bit-identical until the fork's law changes something.

use rampguard_model::{ArzPlant, FundamentalDiagram, Grid, Segment, StepSettings};

use crate::DetectError;
use crate::nonlinear::ModeModel;

/// The `H0` filter and its `v_f` grid.
#[derive(Debug)]
pub(crate) struct Tracker {
    /// index of the mode whose diagram the copies use
    pub mode: usize,
    /// the main filters (variants) and their offsets from the fitted `v_f`
    pub main: Vec<ArzPlant>,
    pub offsets: Vec<f64>,
    /// the fitted `v_f` the variants (and the forks) currently run at, plus their offsets
    pub main_v_f: f64,
    /// the variants' recent scores and the selected one
    pub score: Vec<f64>,
    pub best: usize,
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
}

/// `clone_from` reuses every buffer (the plants' included): snapshots are recycled.
impl Clone for Tracker {
    fn clone(&self) -> Self {
        Self {
            mode: self.mode,
            main: self.main.clone(),
            offsets: self.offsets.clone(),
            main_v_f: self.main_v_f,
            score: self.score.clone(),
            best: self.best,
            copies: self.copies.clone(),
            v_f: self.v_f.clone(),
            a: self.a.clone(),
            b: self.b.clone(),
            c: self.c.clone(),
            seg: self.seg,
            pos: self.pos,
        }
    }

    fn clone_from(&mut self, src: &Self) {
        let Self {
            mode,
            main,
            offsets,
            main_v_f,
            score,
            best,
            copies,
            v_f,
            a,
            b,
            c,
            seg,
            pos,
        } = src;
        self.mode = *mode;
        self.main_v_f = *main_v_f;
        self.best = *best;
        self.seg = *seg;
        self.pos = *pos;
        self.main.clone_from(main);
        self.offsets.clone_from(offsets);
        self.score.clone_from(score);
        self.copies.clone_from(copies);
        self.v_f.clone_from(v_f);
        self.a.clone_from(a);
        self.b.clone_from(b);
        self.c.clone_from(c);
    }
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
    /// offsets of the main-filter variants from the fitted `v_f`
    pub offsets: [f64; 8],
    pub variants: usize,
}

impl CopyFactory {
    pub fn diagram(&self, v_f: f64) -> FundamentalDiagram {
        FundamentalDiagram::power(v_f, self.segment.rho_max, self.segment.gamma)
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
        let main = (0..f.variants)
            .map(|k| f.at_equilibrium(m.v_f + f.offsets[k], m.rho_star))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self::with(f, mode, main, m.v_f, copies, v_f))
    }

    fn with(
        f: &CopyFactory,
        mode: usize,
        main: Vec<ArzPlant>,
        main_v_f: f64,
        copies: Vec<ArzPlant>,
        v_f: Vec<f64>,
    ) -> Self {
        let g = copies.len();
        let centre = (g - 1) / 2;
        let k = main.len();
        Self {
            mode,
            main,
            offsets: f.offsets[..k].to_vec(),
            main_v_f,
            score: vec![0.0; k],
            best: 0,
            copies,
            v_f,
            a: vec![0.0; g],
            b: vec![0.0; g.saturating_sub(1)],
            c: vec![0.0; g.saturating_sub(1)],
            seg: centre.min(g.saturating_sub(2)),
            pos: if g >= 2 && centre >= g - 1 { 1.0 } else { 0.0 },
        }
    }

    /// The selected variant (`H0`'s filter).
    pub fn selected(&self) -> &ArzPlant {
        &self.main[self.best]
    }

    /// The traffic mode changed to `mode`: every variant restarts from the selected one's
    /// density and speed with the new mode's diagram at its nominal `v_f` plus its offset; the
    /// grid restarts from it and the fit restarts.
    pub fn change_mode(&mut self, f: &CopyFactory, modes: &[ModeModel], mode: usize) {
        let m = &modes[mode];
        let base = self.selected().clone();
        let main = (0..self.main.len())
            .map(|k| {
                let mut c = base.clone();
                c.set_diagram(f.diagram(m.v_f + f.offsets[k]), m.rho_star);
                c
            })
            .collect();
        let v_f = f.speeds(m.v_f);
        let copies = v_f
            .iter()
            .map(|&v| {
                let mut c = base.clone();
                c.set_diagram(f.diagram(v), m.rho_star);
                c
            })
            .collect();
        *self = Self::with(f, mode, main, m.v_f, copies, v_f);
    }

    /// Restarts every grid copy from the selected variant's state, each with its own diagram.
    pub fn resync(&mut self, f: &CopyFactory, rho_out: f64) {
        for (c, &v) in self.copies.iter_mut().zip(&self.v_f) {
            c.clone_from(&self.main[self.best]);
            c.set_diagram(f.diagram(v), rho_out);
        }
    }

    /// Moves every variant to the fitted `v_f` plus its offset (density and speed kept).
    pub fn follow(&mut self, rho_out: f64, v_hat: f64) {
        for (c, d) in self.main.iter_mut().zip(&self.offsets) {
            c.set_free_flow_speed(v_hat + d, rho_out);
        }
        self.main_v_f = v_hat;
    }

    /// Adds this block's Huber scores to the variants' discounted recent scores and selects the
    /// one `H0` uses for the next block: the current one unless another is lower by `margin`.
    pub fn score(&mut self, scores: &[f64], forget: f64, margin: f64) {
        for (r, s) in self.score.iter_mut().zip(scores) {
            *r = forget * *r + s;
        }
        let mut lowest = self.best;
        for k in 0..self.score.len() {
            if self.score[k] < self.score[lowest] {
                lowest = k;
            }
        }
        if self.score[lowest] + margin < self.score[self.best] {
            self.best = lowest;
        }
    }

    /// The variant with the highest recent score restarts from the selected one's state (its own
    /// diagram kept) and takes its score.
    ///
    /// With `flip > 0`, when the adopted state's inlet is within `flip` [m/s] of the branch switch
    /// (`|lambda1| < flip` in the first cell), the restarted variant's first cell takes the other
    /// branch's equilibrium state at the current `demand` (`rho V(rho) = demand` on the free or
    /// the congested branch): a variant that crosses the switch when the selected one does not.
    pub fn adopt(&mut self, rho_out: f64, demand: f64, flip: f64) {
        let Some(worst) = (0..self.main.len())
            .filter(|&k| k != self.best)
            .max_by(|&a, &b| self.score[a].total_cmp(&self.score[b]))
        else {
            return;
        };
        let (src, c) = pair_mut(&mut self.main, self.best, worst);
        c.clone_from(src);
        c.set_free_flow_speed(self.main_v_f + self.offsets[worst], rho_out);
        if flip > 0.0
            && let Some((r, v)) = c.cell(0)
        {
            let fd = c.diagram();
            let lambda = v - fd.gamma * fd.pressure(r);
            if lambda.abs() < flip
                && let Some(rho) = branch_density(fd, demand, lambda < 0.0)
            {
                let _ = c.set_cell(0, rho, fd.eq_speed(rho));
            }
        }
        self.score[worst] = self.score[self.best];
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

/// `(&v[a], &mut v[b])` for `a != b`.
fn pair_mut<T>(v: &mut [T], a: usize, b: usize) -> (&T, &mut T) {
    debug_assert_ne!(a, b);
    if a < b {
        let (lo, hi) = v.split_at_mut(b);
        (&lo[a], &mut hi[0])
    } else {
        let (lo, hi) = v.split_at_mut(a);
        (&hi[0], &mut lo[b])
    }
}

/// The density on the free (`free`) or congested branch of `rho V(rho) = q` (bisection; `None`
/// above capacity or for `q <= 0`).
pub(crate) fn branch_density(fd: FundamentalDiagram, q: f64, free: bool) -> Option<f64> {
    let flow = |r: f64| r * fd.eq_speed(r);
    let rho_c = fd.rho_max * (1.0 + fd.gamma).powf(-1.0 / fd.gamma);
    if !(q > 0.0) || q >= flow(rho_c) {
        return None;
    }
    // flow rises on [0, rho_c] and falls on [rho_c, rho_m]
    let (mut lo, mut hi) = if free {
        (0.0, rho_c)
    } else {
        (rho_c, fd.rho_max)
    };
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        let above = flow(mid) > q;
        if above == free {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn branch_densities_carry_the_flow() {
        let fd = FundamentalDiagram::power(32.0, 0.16, 1.0);
        let f = branch_density(fd, 0.9, true).unwrap();
        let c = branch_density(fd, 0.9, false).unwrap();
        assert!(f < 0.08 && c > 0.08);
        assert!((f * fd.eq_speed(f) - 0.9).abs() < 1e-12);
        assert!((c * fd.eq_speed(c) - 0.9).abs() < 1e-12);
        assert!(branch_density(fd, 1.5, true).is_none());
    }
}

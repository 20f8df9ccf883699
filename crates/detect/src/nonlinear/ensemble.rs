//! The ensemble Kalman filter of the intended-law hypothesis: `N` ARZ copies with their own
//! free-flow speeds, a deterministic analysis of the joint state `(rho_i, v_i, v_f, Q)` at every
//! block, and the gain `K` that also corrects the central `H0` filter and every fork.
//!
//! **Forecast.** Member `j` advances over the block with the intended demand times
//! `1 + sigma_d xi_j` (`xi_j` standard normal, drawn per block and member from a seeded
//! `ChaCha8Rng`): the process noise that keeps spread in the inflow, the queue and the inlet
//! regime. Its block-mean readings are `y_j`.
//!
//! **Analysis** (deterministic EnKF, Sakov & Oke 2008). With `x_j` the member's state vector
//! (every cell's density and speed, its `v_f`, its ramp queue), anomalies
//! `A = [x_j - xbar] / sqrt(N - 1)`, `Y = [y_j - ybar] / sqrt(N - 1)`, the stated noise
//! `R = diag(s_c^2)` ([`crate::nonlinear::observe`]):
//! ```text
//!   S = Y Y^T + R,   K = A Y^T S^{-1},
//!   xbar_a = xbar + K (z - ybar),   A_a = lambda (A - K Y / 2),
//! ```
//! members rebuilt as `xbar_a + sqrt(N - 1) A_a[:, j]`, densities clamped to
//! `[1e-3 rho_m, rho_cap]`, speeds to `>= 0`, `v_f` to the prior range widened by half, queues to
//! `>= 0`. `lambda` is the multiplicative inflation. The members are deterministic given the
//! seed, the data and the settings.
//!
//! **Central filter and forks.** The central copy (whose predictions are `H0`'s) and every fork
//! are single deterministic copies at the ensemble-mean `v_f`, corrected with the same gain from
//! their own innovation: `x <- x + K (z - yhat)`. So every hypothesis is filtered alike, and a
//! fork and the central copy stay bit-identical until the fork's law changes something.

use rampguard_model::ArzPlant;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::DetectError;
use crate::nonlinear::ModeModel;
use crate::nonlinear::tracker::CopyFactory;

/// The ensemble and its last gain.
#[derive(Debug, Clone)]
pub(crate) struct Ensemble {
    pub members: Vec<ArzPlant>,
    rng: ChaCha8Rng,
    /// the gain of the last analysis, `d x m` row-major (`d = 2 n + 2`)
    pub gain: Vec<f64>,
    /// the ensemble-mean `v_f` after the last analysis
    pub v_f: f64,
    /// the prior range of `v_f`
    v_lo: f64,
    v_hi: f64,
    /// the innovation variance of the last analysis, `diag(S)`
    pub s_diag: Vec<f64>,
    // scratch
    x: Vec<f64>,
    y: Vec<f64>,
}

impl Ensemble {
    /// `n` members at the equilibrium of `mode` with `v_f` at the midpoints of `n` equal slices
    /// of the prior range.
    pub fn new(
        f: &CopyFactory,
        modes: &[ModeModel],
        mode: usize,
        n: usize,
        seed: u64,
        stream: u64,
    ) -> Result<Self, DetectError> {
        let m = &modes[mode];
        let (lo, hi) = (m.v_f - f.half_width, m.v_f + f.half_width);
        let members = (0..n)
            .map(|j| f.at_equilibrium(lo + (hi - lo) * (j as f64 + 0.5) / n as f64, m.rho_star))
            .collect::<Result<Vec<_>, _>>()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Ok(Self {
            members,
            rng,
            gain: Vec::new(),
            v_f: m.v_f,
            v_lo: lo - 0.5 * f.half_width,
            v_hi: hi + 0.5 * f.half_width,
            s_diag: Vec::new(),
            x: Vec::new(),
            y: Vec::new(),
        })
    }

    /// The traffic mode changed: every member keeps its density and speed and takes the new
    /// mode's diagram with its offset from the old mode's nominal `v_f` kept.
    pub fn change_mode(&mut self, f: &CopyFactory, old: &ModeModel, new: &ModeModel) {
        let dv = new.v_f - old.v_f;
        for p in &mut self.members {
            let v = p.diagram().v_f + dv;
            p.set_diagram(f.diagram(v), new.rho_star);
        }
        self.v_f += dv;
        self.v_lo += dv;
        self.v_hi += dv;
    }

    /// One standard normal draw (Box-Muller).
    fn normal(&mut self) -> f64 {
        let u1: f64 = self.rng.random_range(f64::MIN_POSITIVE..1.0);
        let u2: f64 = self.rng.random_range(0.0..1.0);
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// The demand of each member for this block: `demand (1 + sigma xi_j)`, clipped at 0.
    pub fn demands(&mut self, demand: f64, sigma: f64) -> Vec<f64> {
        (0..self.members.len())
            .map(|_| (demand * (1.0 + sigma * self.normal())).max(0.0))
            .collect()
    }

    /// The analysis with the members' predictions `pred` (row `j`, `m` channels), the readings
    /// `z` and the stated variances `r`; sets the gain. `rho_cap` clamps densities.
    pub fn analyse(
        &mut self,
        pred: &[f64],
        m: usize,
        z: &[f64],
        r: &[f64],
        inflation: f64,
        rho_cap: f64,
    ) {
        let nm = self.members.len();
        let n = self.members[0].grid().n;
        let d = 2 * n + 2;
        // state vectors
        self.x.resize(nm * d, 0.0);
        for (j, p) in self.members.iter().enumerate() {
            let row = &mut self.x[j * d..(j + 1) * d];
            let v = p.velocity();
            row[..n].copy_from_slice(p.rho());
            row[n..2 * n].copy_from_slice(&v);
            row[2 * n] = p.diagram().v_f;
            row[2 * n + 1] = p.queue();
        }
        let scale = 1.0 / ((nm.max(2) - 1) as f64).sqrt();
        // means and anomalies (in place)
        let mut xbar = vec![0.0; d];
        for j in 0..nm {
            for k in 0..d {
                xbar[k] += self.x[j * d + k];
            }
        }
        xbar.iter_mut().for_each(|v| *v /= nm as f64);
        let mut ybar = vec![0.0; m];
        for j in 0..nm {
            for c in 0..m {
                ybar[c] += pred[j * m + c];
            }
        }
        ybar.iter_mut().for_each(|v| *v /= nm as f64);
        self.y.resize(nm * m, 0.0);
        for j in 0..nm {
            for k in 0..d {
                self.x[j * d + k] = (self.x[j * d + k] - xbar[k]) * scale;
            }
            for c in 0..m {
                self.y[j * m + c] = (pred[j * m + c] - ybar[c]) * scale;
            }
        }
        // S = Y Y^T + R
        let mut s = vec![0.0; m * m];
        for a in 0..m {
            for b in 0..m {
                let mut acc = 0.0;
                for j in 0..nm {
                    acc += self.y[j * m + a] * self.y[j * m + b];
                }
                s[a * m + b] = acc + if a == b { r[a] } else { 0.0 };
            }
        }
        self.s_diag = (0..m).map(|a| s[a * m + a]).collect();
        // A Y^T (d x m), then K = (A Y^T) S^{-1}: solve S K^T = (A Y^T)^T column by column
        let mut ayt = vec![0.0; d * m];
        for j in 0..nm {
            for k in 0..d {
                let a = self.x[j * d + k];
                for c in 0..m {
                    ayt[k * m + c] += a * self.y[j * m + c];
                }
            }
        }
        let Some(l) = cholesky(&s, m) else {
            self.gain = vec![0.0; d * m];
            return;
        };
        let mut gain = vec![0.0; d * m];
        let mut rhs = vec![0.0; m];
        for k in 0..d {
            rhs.copy_from_slice(&ayt[k * m..(k + 1) * m]);
            solve(&l, m, &mut rhs);
            gain[k * m..(k + 1) * m].copy_from_slice(&rhs);
        }
        // the queue is not analysed (its correlations with the readings are spurious at this
        // ensemble size): its gain row is zero, members keep their own queue
        for c in 0..m {
            gain[(2 * n + 1) * m + c] = 0.0;
        }
        // mean update
        let innov: Vec<f64> = (0..m).map(|c| z[c] - ybar[c]).collect();
        for k in 0..d {
            let mut acc = 0.0;
            for c in 0..m {
                acc += gain[k * m + c] * innov[c];
            }
            xbar[k] += acc;
        }
        // anomalies: A_a = lambda (A - K Y / 2), members rebuilt
        let back = 1.0 / scale;
        for j in 0..nm {
            for k in 0..d {
                let mut ky = 0.0;
                for c in 0..m {
                    ky += gain[k * m + c] * self.y[j * m + c];
                }
                let a = inflation * (self.x[j * d + k] - 0.5 * ky);
                self.x[j * d + k] = xbar[k] + back * a;
            }
        }
        let (lo, hi) = (self.v_lo, self.v_hi);
        let mut vsum = 0.0;
        for (j, p) in self.members.iter_mut().enumerate() {
            let row = &self.x[j * d..(j + 1) * d];
            let v_f = row[2 * n].clamp(lo, hi);
            vsum += v_f;
            write_state(p, &row[..n], &row[n..2 * n], v_f, row[2 * n + 1], rho_cap);
        }
        self.v_f = vsum / nm as f64;
        self.gain = gain;
    }

    /// `x <- x + K e` on a single copy (its density, speed and queue; its `v_f` is set to the
    /// ensemble mean), with the innovation `e = z - yhat`.
    pub fn correct(&self, p: &mut ArzPlant, e: &[f64], rho_cap: f64, f: &CopyFactory) {
        let n = p.grid().n;
        let m = e.len();
        if self.gain.len() != (2 * n + 2) * m {
            return;
        }
        let k = |row: usize| -> f64 {
            let g = &self.gain[row * m..(row + 1) * m];
            g.iter().zip(e).map(|(a, b)| a * b).sum()
        };
        let v = p.velocity();
        let rho: Vec<f64> = (0..n).map(|i| p.rho()[i] + k(i)).collect();
        let vel: Vec<f64> = (0..n).map(|i| v[i] + k(n + i)).collect();
        let q = p.queue() + k(2 * n + 1);
        let rho_out = p.outlet_density();
        if (p.diagram().v_f - self.v_f).abs() > 0.0 {
            p.set_diagram(f.diagram(self.v_f), rho_out);
        }
        write_state(p, &rho, &vel, self.v_f, q, rho_cap);
    }
}

/// Writes a state into a copy (diagram first, then every cell, clamped; the queue at `>= 0`).
fn write_state(p: &mut ArzPlant, rho: &[f64], v: &[f64], v_f: f64, queue: f64, rho_cap: f64) {
    let fd = p.diagram();
    if (fd.v_f - v_f).abs() > 0.0 {
        let rho_out = p.outlet_density();
        p.set_diagram(rampguard_model::FundamentalDiagram { v_f, ..fd }, rho_out);
    }
    let rho_min = 1e-3 * fd.rho_max;
    for i in 0..rho.len() {
        let r = if rho[i].is_finite() {
            rho[i].clamp(rho_min, rho_cap)
        } else {
            continue;
        };
        let vi = if v[i].is_finite() {
            v[i].max(0.0)
        } else {
            continue;
        };
        let _ = p.set_cell(i, r, vi);
    }
    if queue.is_finite() {
        p.correct_queue(queue);
    }
}

/// Lower Cholesky factor of the `m x m` symmetric positive-definite `s` (`None` if it is not).
fn cholesky(s: &[f64], m: usize) -> Option<Vec<f64>> {
    let mut l = vec![0.0; m * m];
    for i in 0..m {
        for j in 0..=i {
            let mut acc = s[i * m + j];
            for k in 0..j {
                acc -= l[i * m + k] * l[j * m + k];
            }
            if i == j {
                if !(acc > 0.0) {
                    return None;
                }
                l[i * m + i] = acc.sqrt();
            } else {
                l[i * m + j] = acc / l[j * m + j];
            }
        }
    }
    Some(l)
}

/// Solves `L L^T x = b` in place.
fn solve(l: &[f64], m: usize, b: &mut [f64]) {
    for i in 0..m {
        let mut acc = b[i];
        for k in 0..i {
            acc -= l[i * m + k] * b[k];
        }
        b[i] = acc / l[i * m + i];
    }
    for i in (0..m).rev() {
        let mut acc = b[i];
        for k in i + 1..m {
            acc -= l[k * m + i] * b[k];
        }
        b[i] = acc / l[i * m + i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves() {
        let s = [4.0, 2.0, 2.0, 3.0];
        let l = cholesky(&s, 2).unwrap();
        let mut b = [2.0, 1.0];
        solve(&l, 2, &mut b);
        // S x = b
        assert!((4.0 * b[0] + 2.0 * b[1] - 2.0).abs() < 1e-12);
        assert!((2.0 * b[0] + 3.0 * b[1] - 1.0).abs() < 1e-12);
        assert!(cholesky(&[1.0, 2.0, 2.0, 1.0], 2).is_none());
    }
}

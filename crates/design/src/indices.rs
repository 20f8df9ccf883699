//! Measured indices of a detector as built: the semi-discrete matched error system.
//!
//! State `[omega_0..omega_{n-1}, theta_0..theta_{n-1}]` at the cell centres `x_i = (i + 1/2) dx`,
//! first-order upwind (`W` downstream at `v*`, `V` upstream at `v* h`):
//! ```text
//! omega_i' = -(v/dx)(omega_i - omega_{i-1}) - k1(x_i) zeta + eta_W,i,   omega_{-1} = -h theta_0 + delta,
//! theta_i' = (v h/dx)(theta_{i+1} - theta_i) + beta(x_i) omega_i - k2(x_i) zeta + eta_V,i,
//! theta_n  = l omega_{n-1} - k3 zeta,   zeta = c omega_{n-1}.
//! ```
//! `B_delta = (v/dx) e_0`; `B_eta = sqrt(n) I`: the in-domain forcing measured in `L2` over
//! `x~ = x/L` (`||eta||^2 = int_0^1 eta^2 dx~ = sum eta_i^2 / n`), so the robustness gain is the
//! induced norm `L2(t; L2(x~)) -> L2(t)` \[s\].
//!
//! Frequency responses use a Hessenberg form of `A^T` (`A^T = Q H Q^T`): each frequency costs one
//! `O(n^2)` Hessenberg solve, `y(w) = (i w - A^T)^{-1} C^T`, `G_delta = y . b_delta`,
//! `|G_eta| = sqrt(n) |y|`.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use rampguard_detect::{BacksteppingGains, GainKind};
use rampguard_model::ModeConstants;
use serde::{Deserialize, Serialize};

/// The discretized matched error system of one detector.
#[derive(Debug, Clone)]
pub struct ErrorSystem {
    /// Number of cells.
    pub n: usize,
    /// Cell width \[m\].
    pub dx: f64,
    /// `A` (2n x 2n) [1/s].
    pub a: DMatrix<f64>,
    /// Inlet attack input `B_delta`.
    pub b_delta: DVector<f64>,
    /// Output row `C` (`zeta = C x = c omega_{n-1}`).
    pub c_out: DVector<f64>,
    /// Mode constants.
    pub consts: ModeConstants,
    /// Target `lambda`.
    pub lambda: f64,
    /// `k3`.
    pub k3: f64,
    q: DMatrix<f64>,
    hess: DMatrix<f64>,
    sparse: Vec<Vec<(usize, f64)>>,
}

impl ErrorSystem {
    /// The error system of the detector matched to `consts`, gains `kind` with target `lambda`,
    /// on a grid of width close to `dx` dividing `L` (at least 4 cells).
    pub fn new(consts: &ModeConstants, kind: GainKind, lambda: f64, dx: f64) -> Self {
        let n = ((consts.length / dx).round() as usize).max(4);
        let dx = consts.length / n as f64;
        let x: Vec<f64> = (0..n).map(|i| (i as f64 + 0.5) * dx).collect();
        let g = BacksteppingGains::new(kind, consts, lambda, &x);
        let (v, h, c, l) = (consts.v_star, consts.h, consts.c, consts.l);
        let aw = v / dx;
        let av = v * h / dx;
        let mut a = DMatrix::<f64>::zeros(2 * n, 2 * n);
        let mut b_delta = DVector::<f64>::zeros(2 * n);
        for i in 0..n {
            a[(i, i)] -= aw;
            if i > 0 {
                a[(i, i - 1)] += aw;
            } else {
                a[(0, n)] += -aw * h;
                b_delta[0] = aw;
            }
            a[(i, n - 1)] -= g.k1[i] * c;
            let r = n + i;
            a[(r, r)] -= av;
            if i + 1 < n {
                a[(r, r + 1)] += av;
            } else {
                a[(r, n - 1)] += av * (l - g.k3 * c);
            }
            a[(r, i)] += consts.beta(x[i]);
            a[(r, n - 1)] -= g.k2[i] * c;
        }
        let mut c_out = DVector::<f64>::zeros(2 * n);
        c_out[n - 1] = c;
        let (q, hess) = nalgebra::linalg::Hessenberg::new(a.transpose()).unpack();
        let sparse = (0..2 * n)
            .map(|r| {
                (0..2 * n)
                    .filter(|&k| a[(r, k)] != 0.0)
                    .map(|k| (k, a[(r, k)]))
                    .collect()
            })
            .collect();
        Self {
            n,
            dx,
            a,
            b_delta,
            c_out,
            consts: *consts,
            lambda,
            k3: g.k3,
            q,
            hess,
            sparse,
        }
    }

    /// `B_eta` scale: the input `u` enters as `sqrt(n) u` (see the module docs).
    pub fn eta_scale(&self) -> f64 {
        (self.n as f64).sqrt()
    }

    /// `y(w) = (i w I - A^T)^{-1} C^T`, i.e. `y^T = C (i w I - A)^{-1}`.
    pub fn response_row(&self, omega: f64) -> Vec<Complex64> {
        let m = 2 * self.n;
        let rhs: Vec<Complex64> = (self.q.transpose() * &self.c_out)
            .iter()
            .map(|&x| Complex64::new(x, 0.0))
            .collect();
        // M = i w I - H (upper Hessenberg), solve M z = rhs by Gaussian elimination with
        // partial pivoting between adjacent rows.
        let mut mm: Vec<Complex64> = self.hess.iter().map(|&x| Complex64::new(-x, 0.0)).collect(); // column-major
        let idx = |r: usize, c: usize| c * m + r;
        for k in 0..m {
            mm[idx(k, k)] += Complex64::new(0.0, omega);
        }
        let mut z = rhs;
        for k in 0..m.saturating_sub(1) {
            if mm[idx(k + 1, k)].norm() > mm[idx(k, k)].norm() {
                for c in k..m {
                    mm.swap(idx(k, c), idx(k + 1, c));
                }
                z.swap(k, k + 1);
            }
            let piv = mm[idx(k, k)];
            if piv.norm() == 0.0 {
                continue;
            }
            let f = mm[idx(k + 1, k)] / piv;
            if f.norm() != 0.0 {
                for c in k..m {
                    let t = mm[idx(k, c)];
                    mm[idx(k + 1, c)] -= f * t;
                }
                let t = z[k];
                z[k + 1] -= f * t;
            }
        }
        for k in (0..m).rev() {
            let mut s = z[k];
            for c in k + 1..m {
                s -= mm[idx(k, c)] * z[c];
            }
            z[k] = s / mm[idx(k, k)];
        }
        // y = Q z
        (0..m)
            .map(|r| (0..m).map(|c| z[c] * self.q[(r, c)]).sum())
            .collect()
    }

    /// `G_delta(i w) = C (i w I - A)^{-1} B_delta`.
    pub fn g_delta(&self, omega: f64) -> Complex64 {
        let y = self.response_row(omega);
        y.iter().zip(self.b_delta.iter()).map(|(a, &b)| a * b).sum()
    }

    /// `||G_eta(i w)||` (largest singular value of the `1 x 2n` row) \[s\].
    pub fn g_eta_norm(&self, omega: f64) -> f64 {
        let y = self.response_row(omega);
        self.eta_scale() * y.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt()
    }

    /// The worst-case unit input direction `u` (complex, `|u| = 1`) of `G_eta(i w)`.
    pub fn g_eta_direction(&self, omega: f64) -> Vec<Complex64> {
        let y = self.response_row(omega);
        let nrm = y.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt();
        y.iter().map(|z| z / nrm).collect()
    }

    /// Largest real part of the eigenvalues of `A`.
    pub fn discrete_abscissa(&self) -> f64 {
        self.a
            .complex_eigenvalues()
            .iter()
            .map(|z| z.re)
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// `x' = A x` (sparse).
    fn apply(&self, x: &[f64], out: &mut [f64]) {
        for (r, row) in self.sparse.iter().enumerate() {
            out[r] = row.iter().map(|&(k, v)| v * x[k]).sum();
        }
    }

    fn rk4_dt(&self, cap: f64) -> f64 {
        let rho: f64 = self
            .sparse
            .iter()
            .map(|r| r.iter().map(|&(_, v)| v.abs()).sum::<f64>())
            .fold(0.0, f64::max);
        (1.0 / rho).min(cap)
    }

    /// RK4 of `x' = A x + f` with a constant input `f`, from `x0`, calling `obs(t, x)` after
    /// every step up to `t_end`.
    pub fn simulate_constant<F: FnMut(f64, &[f64])>(
        &self,
        x0: &[f64],
        f: &[f64],
        t_end: f64,
        mut obs: F,
    ) {
        let m = 2 * self.n;
        let dt0 = self.rk4_dt(1.0);
        let steps = (t_end / dt0).ceil() as usize;
        let dt = t_end / steps as f64;
        let mut x = x0.to_vec();
        let (mut k1, mut k2, mut k3, mut k4, mut tmp) = (
            vec![0.0; m],
            vec![0.0; m],
            vec![0.0; m],
            vec![0.0; m],
            vec![0.0; m],
        );
        let add = |o: &mut [f64]| {
            for (o, fi) in o.iter_mut().zip(f) {
                *o += fi;
            }
        };
        for s in 0..steps {
            self.apply(&x, &mut k1);
            add(&mut k1);
            for i in 0..m {
                tmp[i] = x[i] + 0.5 * dt * k1[i];
            }
            self.apply(&tmp, &mut k2);
            add(&mut k2);
            for i in 0..m {
                tmp[i] = x[i] + 0.5 * dt * k2[i];
            }
            self.apply(&tmp, &mut k3);
            add(&mut k3);
            for i in 0..m {
                tmp[i] = x[i] + dt * k3[i];
            }
            self.apply(&tmp, &mut k4);
            add(&mut k4);
            for i in 0..m {
                x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            obs((s + 1) as f64 * dt, &x);
        }
    }

    /// Time-step `x' = A x + Re(b e^{i w t})` from `x = 0` by RK4 and return the amplitude of
    /// `zeta(t)` fitted (`a cos + b sin + d`) over the last `periods` periods after `t_settle`.
    pub fn simulate_amplitude(
        &self,
        b: &[Complex64],
        omega: f64,
        t_settle: f64,
        periods: f64,
    ) -> f64 {
        let m = 2 * self.n;
        let rho: f64 = self
            .sparse
            .iter()
            .map(|r| r.iter().map(|&(_, v)| v.abs()).sum::<f64>())
            .fold(0.0, f64::max);
        let period = 2.0 * std::f64::consts::PI / omega;
        let dt = (1.0 / rho).min(period / 400.0);
        let t_end = t_settle + periods * period;
        let steps = (t_end / dt).ceil() as usize;
        let dt = t_end / steps as f64;
        let forcing = |t: f64, out: &mut [f64]| {
            let e = Complex64::new(0.0, omega * t).exp();
            for (o, bi) in out.iter_mut().zip(b) {
                *o += (bi * e).re;
            }
        };
        let mut x = vec![0.0; m];
        let (mut k1, mut k2, mut k3, mut k4, mut tmp) = (
            vec![0.0; m],
            vec![0.0; m],
            vec![0.0; m],
            vec![0.0; m],
            vec![0.0; m],
        );
        // normal equations for [cos, sin, 1]
        let mut ata = [[0.0f64; 3]; 3];
        let mut atb = [0.0f64; 3];
        let cidx = self.n - 1;
        let cc = self.consts.c;
        for s in 0..steps {
            let t = s as f64 * dt;
            self.apply(&x, &mut k1);
            forcing(t, &mut k1);
            for i in 0..m {
                tmp[i] = x[i] + 0.5 * dt * k1[i];
            }
            self.apply(&tmp, &mut k2);
            forcing(t + 0.5 * dt, &mut k2);
            for i in 0..m {
                tmp[i] = x[i] + 0.5 * dt * k2[i];
            }
            self.apply(&tmp, &mut k3);
            forcing(t + 0.5 * dt, &mut k3);
            for i in 0..m {
                tmp[i] = x[i] + dt * k3[i];
            }
            self.apply(&tmp, &mut k4);
            forcing(t + dt, &mut k4);
            for i in 0..m {
                x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            let tn = t + dt;
            if tn >= t_settle {
                let phi = [(omega * tn).cos(), (omega * tn).sin(), 1.0];
                let zeta = cc * x[cidx];
                for r in 0..3 {
                    for c in 0..3 {
                        ata[r][c] += phi[r] * phi[c];
                    }
                    atb[r] += phi[r] * zeta;
                }
            }
        }
        let ma = nalgebra::Matrix3::from_fn(|r, c| ata[r][c]);
        let vb = nalgebra::Vector3::new(atb[0], atb[1], atb[2]);
        let sol = ma.lu().solve(&vb).unwrap_or_else(nalgebra::Vector3::zeros);
        sol[0].hypot(sol[1])
    }
}

/// Measured indices of the matched detector `j`. A number that could not be measured (non-finite)
/// is `null` in `design.json` and NaN when read back ([`crate::nullable`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Indices {
    /// Detector (= plant mode) id.
    pub j: u32,
    /// Cells of the grid.
    pub cells: usize,
    /// `L/v* + L/(v* h)` \[s\]: finite settling time of the continuous matched error (lambda = 0).
    #[serde(with = "crate::nullable")]
    pub settling_time_s: f64,
    /// Largest real part of the eigenvalues of `A` [1/s] (a grid property: the continuous
    /// matched system with lambda = 0 is nilpotent).
    #[serde(with = "crate::nullable")]
    pub discrete_abscissa: f64,
    /// `sup_w ||C (i w - A)^{-1} B_eta||` \[s\] (space in `x/L`).
    #[serde(with = "crate::nullable")]
    pub robustness_gain: f64,
    /// Frequency of the peak [rad/s].
    #[serde(with = "crate::nullable")]
    pub robustness_peak_omega: f64,
    /// `min |G_delta(i w)|` over `2 pi/600 <= w <= 2 pi v*/L` [-].
    #[serde(with = "crate::nullable")]
    pub sensitivity_index: f64,
    /// Frequency of that minimum [rad/s].
    #[serde(with = "crate::nullable")]
    pub sensitivity_omega: f64,
    /// `G_delta(0)` [-].
    #[serde(with = "crate::nullable")]
    pub dc_attack_gain: f64,
    /// The continuous prediction `c/(1 + h lambda)` (`= c` for lambda = 0).
    #[serde(with = "crate::nullable")]
    pub dc_attack_gain_expected: f64,
}

fn golden_max<F: Fn(f64) -> f64>(f: &F, mut a: f64, mut b: f64, iters: usize) -> (f64, f64) {
    // maximize f on [a, b] in log space
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut la, mut lb) = (a.ln(), b.ln());
    let mut x1 = lb - g * (lb - la);
    let mut x2 = la + g * (lb - la);
    let (mut f1, mut f2) = (f(x1.exp()), f(x2.exp()));
    for _ in 0..iters {
        if f1 > f2 {
            lb = x2;
            x2 = x1;
            f2 = f1;
            x1 = lb - g * (lb - la);
            f1 = f(x1.exp());
        } else {
            la = x1;
            x1 = x2;
            f1 = f2;
            x2 = la + g * (lb - la);
            f2 = f(x2.exp());
        }
    }
    a = la.exp();
    b = lb.exp();
    let w = (a * b).sqrt();
    (w, f(w))
}

/// Sweep `f` on `npts` log-spaced points of `[lo, hi]`, refine the maximum by golden section.
pub fn sweep_max<F: Fn(f64) -> f64>(f: F, lo: f64, hi: f64, npts: usize) -> (f64, f64) {
    let ws: Vec<f64> = (0..npts)
        .map(|i| lo * (hi / lo).powf(i as f64 / (npts - 1) as f64))
        .collect();
    let vals: Vec<f64> = ws.iter().map(|&w| f(w)).collect();
    let (ib, _) =
        vals.iter().enumerate().fold(
            (0, f64::NEG_INFINITY),
            |acc, (i, &v)| if v > acc.1 { (i, v) } else { acc },
        );
    let a = ws[ib.saturating_sub(1)];
    let b = ws[(ib + 1).min(npts - 1)];
    let (w, v) = if ib > 0 && ib + 1 < npts {
        golden_max(&f, a, b, 40)
    } else {
        (ws[ib], vals[ib])
    };
    if v >= vals[ib] {
        (w, v)
    } else {
        (ws[ib], vals[ib])
    }
}

/// The indices of the matched detector on a grid of width `dx`.
pub fn measure(j: u32, consts: &ModeConstants, kind: GainKind, lambda: f64, dx: f64) -> Indices {
    let sys = ErrorSystem::new(consts, kind, lambda, dx);
    let speed = consts.v_star.max(consts.v_star * consts.h);
    let hi = 4.0 * speed / sys.dx;
    let lo = 1e-5;
    let (w_peak, mut peak) = sweep_max(|w| sys.g_eta_norm(w), lo, hi, 200);
    let g0 = sys.g_eta_norm(0.0);
    let w_peak = if g0 > peak {
        peak = g0;
        0.0
    } else {
        w_peak
    };
    let s_lo = 2.0 * std::f64::consts::PI / 600.0;
    let s_hi = 2.0 * std::f64::consts::PI * consts.v_star / consts.length;
    let (w_min, neg_min) = sweep_max(
        |w| -sys.g_delta(w).norm(),
        s_lo,
        s_hi.max(s_lo * 1.0001),
        200,
    );
    Indices {
        j,
        cells: sys.n,
        settling_time_s: consts.round_trip_time(),
        discrete_abscissa: sys.discrete_abscissa(),
        robustness_gain: peak,
        robustness_peak_omega: w_peak,
        sensitivity_index: -neg_min,
        sensitivity_omega: w_min,
        dc_attack_gain: sys.g_delta(0.0).re,
        dc_attack_gain_expected: consts.c / (1.0 + consts.h * lambda),
    }
}

//! A small LMI front end to clarabel (feature `sdp`) and the Theorem 1 searches.
//!
//! Problem: minimize `c' x` subject to `g0_k + g_k' x >= 0` and `F0 + sum_i x_i F_i >= 0` (PSD).
//! clarabel's form is `A x + s = b`, `s` in a product cone; for a PSD block the slack is the
//! upper triangle of the matrix column by column with off-diagonals scaled by `sqrt(2)`.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::DMatrix;

use crate::theorem::{PairConstants, XI, upsilon8_bar};

/// One linear matrix inequality `F0 + sum_i x_i F_i >= 0` (symmetric `n x n` blocks).
#[derive(Debug, Clone)]
pub struct Lmi {
    /// Constant term.
    pub f0: DMatrix<f64>,
    /// Coefficient of each variable (all the same size as `f0`; zero matrices allowed).
    pub fi: Vec<DMatrix<f64>>,
}

/// An SDP in the LMI form above.
#[derive(Debug, Clone, Default)]
pub struct LmiProblem {
    /// Number of variables.
    pub nvars: usize,
    /// Objective `c` (minimized).
    pub objective: Vec<f64>,
    /// Scalar constraints `(g, g0)`: `g' x + g0 >= 0`.
    pub linear: Vec<(Vec<f64>, f64)>,
    /// PSD constraints.
    pub lmis: Vec<Lmi>,
}

/// What the solver said.
#[derive(Debug, Clone, PartialEq)]
pub enum SdpOutcome {
    /// Solved (or almost): the minimizer and the objective.
    Solved {
        /// Minimizer.
        x: Vec<f64>,
        /// Objective value.
        objective: f64,
    },
    /// Primal infeasible (clarabel's certificate).
    Infeasible,
    /// Anything else (numerical trouble, iteration limit, dual infeasible, setup error).
    Failed(String),
}

fn svec(m: &DMatrix<f64>) -> Vec<f64> {
    let n = m.nrows();
    let r2 = std::f64::consts::SQRT_2;
    let mut out = Vec::with_capacity(n * (n + 1) / 2);
    for j in 0..n {
        for i in 0..=j {
            let s = 0.5 * (m[(i, j)] + m[(j, i)]);
            out.push(if i == j { s } else { r2 * s });
        }
    }
    out
}

/// Solve `p` with clarabel.
pub fn solve(p: &LmiProblem) -> SdpOutcome {
    let n = p.nvars;
    let (mut ri, mut ci, mut vals) = (Vec::new(), Vec::new(), Vec::new());
    let mut b = Vec::new();
    let mut cones = Vec::new();
    let mut row = 0usize;
    for (g, g0) in &p.linear {
        for (i, &gi) in g.iter().enumerate() {
            if gi != 0.0 {
                ri.push(row);
                ci.push(i);
                vals.push(-gi);
            }
        }
        b.push(*g0);
        row += 1;
    }
    if !p.linear.is_empty() {
        cones.push(SupportedConeT::NonnegativeConeT(p.linear.len()));
    }
    for lmi in &p.lmis {
        let d = lmi.f0.nrows();
        b.extend(svec(&lmi.f0));
        for (i, fi) in lmi.fi.iter().enumerate() {
            for (k, v) in svec(fi).into_iter().enumerate() {
                if v != 0.0 {
                    ri.push(row + k);
                    ci.push(i);
                    vals.push(-v);
                }
            }
        }
        row += d * (d + 1) / 2;
        cones.push(SupportedConeT::PSDTriangleConeT(d));
    }
    let a = CscMatrix::new_from_triplets(row, n, ri, ci, vals);
    let pm = CscMatrix::new_from_triplets(n, n, vec![], vec![], vec![]);
    let settings = DefaultSettings::<f64> {
        verbose: false,
        max_iter: 500,
        ..DefaultSettings::default()
    };
    let mut solver = match DefaultSolver::new(&pm, &p.objective, &a, &b, &cones, settings) {
        Ok(s) => s,
        Err(e) => return SdpOutcome::Failed(format!("setup: {e}")),
    };
    solver.solve();
    let s = &solver.solution;
    match s.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => SdpOutcome::Solved {
            x: s.x.clone(),
            objective: s.obj_val,
        },
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            SdpOutcome::Infeasible
        }
        other => SdpOutcome::Failed(format!("{other:?}")),
    }
}

fn diag_lmi(f0: &[f64], fi: &[Vec<f64>]) -> Lmi {
    Lmi {
        f0: DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(f0)),
        fi: fi
            .iter()
            .map(|d| DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(d)))
            .collect(),
    }
}

fn unit(n: usize, i: usize, s: f64) -> Vec<f64> {
    let mut v = vec![0.0; n];
    v[i] = s;
    v
}

/// Variables of the robustness SDP, in order.
pub const ROBUST_VARS: [&str; 11] = [
    "upsilon5", "mu4", "mu5", "mu6", "mu7", "mu8", "mu10", "mu11", "mu13", "mu14", "t",
];

/// Robustness `Lambda_1 <= 0` for fixed `mu2, mu3`, all other `mu_i >= floor`, minimizing
/// `Upsilon_5`; `Upsilon_theta` is replaced by an epigraph variable `t >=` each of its terms
/// (exact: a larger `t` only makes `-Lambda_1` smaller). Returns the outcome over
/// [`ROBUST_VARS`].
pub fn robustness_sdp(p: &PairConstants, mu2: f64, mu3: f64, floor: f64) -> SdpOutcome {
    let n = ROBUST_VARS.len();
    let (u5, m4, m5, m6, m7, m8, m10, m11, m13, m14, t) = (0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10);
    let mut mu = crate::theorem::Mu::uniform(1.0);
    mu.mu[2] = mu2;
    mu.mu[3] = mu3;
    let u8b = upsilon8_bar(p, &mu);
    let g2 = p.tgp * p.tgp;
    let a14 = 1.0 + p.h * p.h / g2;
    let Some(ratio) = p.theta_ratio() else {
        return SdpOutcome::Failed("theta_k^2/theta_c^2 infinite".into());
    };
    // -Lambda_1 (diagonal) = f0 + sum x_i f_i.
    let f0 = vec![u8b, 0.0, 0.0, 0.0, 0.0];
    let mut fi = vec![vec![0.0; 5]; n];
    fi[m4][0] = -1.0;
    fi[u5] = vec![0.0, 1.0, 1.0, 1.0, 1.0];
    fi[m5][1] = -1.0;
    fi[m7][2] = -a14;
    fi[m5][2] = -1.0 / g2;
    fi[m6][3] = -XI * XI / 2.0;
    fi[m4][4] = -1.0;
    fi[t][4] = -1.0;
    let mut linear = Vec::new();
    let tminus = |terms: &[(usize, f64)], c0: f64| {
        let mut g = unit(n, t, 1.0);
        for &(i, c) in terms {
            g[i] -= c;
        }
        (g, -c0)
    };
    let ups14 = [(m8, a14), (m13, 1.0 / g2)];
    let ups15 = [
        (m8, a14 * p.k1_sq),
        (m13, p.k1_sq / g2 + p.k2_sq),
        (m14, 1.0),
    ];
    linear.push(tminus(&[(m10, p.v)], 0.0));
    linear.push(tminus(&[(m11, p.v)], 0.0));
    linear.push(tminus(&[(m13, 1.0)], 0.0));
    linear.push(tminus(&[(m14, 1.0)], 0.0));
    linear.push(tminus(&ups14, 0.0));
    linear.push(tminus(
        &ups15,
        mu3 * p.v * p.h * std::f64::consts::E * ratio,
    ));
    for i in [m4, m5, m6, m7, m8, m10, m11, m13, m14] {
        linear.push((unit(n, i, 1.0), -floor));
    }
    let prob = LmiProblem {
        nvars: n,
        objective: unit(n, u5, 1.0),
        linear,
        lmis: vec![diag_lmi(&f0, &fi)],
    };
    solve(&prob)
}

/// Variables of the sensitivity SDP, in order.
pub const SENS_VARS: [&str; 8] = [
    "upsilon6", "mu12", "mu8", "mu10", "mu11", "mu13", "mu14", "t",
];

/// Sensitivity `Lambda_2 <= 0` for fixed `mu2, mu3, mu15, mu16, mu20` (they enter through
/// reciprocals), the others `>= floor`, `0 <= Upsilon_6 <= cap`, maximizing `Upsilon_6`.
#[allow(clippy::too_many_arguments)]
pub fn sensitivity_sdp(
    p: &PairConstants,
    mu2: f64,
    mu3: f64,
    mu15: f64,
    mu16: f64,
    mu20: f64,
    floor: f64,
    cap: f64,
) -> SdpOutcome {
    let n = SENS_VARS.len();
    let (u6, m12, m8, m10, m11, m13, m14, t) = (0, 1, 2, 3, 4, 5, 6, 7);
    let mut mu = crate::theorem::Mu::uniform(1.0);
    mu.mu[2] = mu2;
    mu.mu[3] = mu3;
    mu.mu[15] = mu15;
    mu.mu[16] = mu16;
    mu.mu[20] = mu20;
    let u8b = upsilon8_bar(p, &mu);
    let u16 = crate::theorem::upsilon16(p, &mu);
    let Some(ratio) = p.theta_ratio() else {
        return SdpOutcome::Failed("theta_k^2/theta_c^2 infinite".into());
    };
    let g2 = p.tgp * p.tgp;
    let a14 = 1.0 + p.h * p.h / g2;
    // -Lambda_2 = [[u16 - u8b, 1, 1], [1, -(mu12 v + u6 + mu15), 0], [1, 0, -(t + u6 + mu16 + 1)]].
    let f0 = DMatrix::from_row_slice(
        3,
        3,
        &[
            u16 - u8b,
            1.0,
            1.0,
            1.0,
            -mu15,
            0.0,
            1.0,
            0.0,
            -(mu16 + 1.0),
        ],
    );
    let mut fi = vec![DMatrix::<f64>::zeros(3, 3); n];
    fi[u6][(1, 1)] = -1.0;
    fi[u6][(2, 2)] = -1.0;
    fi[m12][(1, 1)] = -p.v;
    fi[t][(2, 2)] = -1.0;
    let mut linear = Vec::new();
    let tminus = |terms: &[(usize, f64)], c0: f64| {
        let mut g = unit(n, t, 1.0);
        for &(i, c) in terms {
            g[i] -= c;
        }
        (g, -c0)
    };
    linear.push(tminus(&[(m10, p.v)], 0.0));
    linear.push(tminus(&[(m11, p.v)], 0.0));
    linear.push(tminus(&[(m13, 1.0)], 0.0));
    linear.push(tminus(&[(m14, 1.0)], 0.0));
    linear.push(tminus(&[(m8, a14), (m13, 1.0 / g2)], 0.0));
    linear.push(tminus(
        &[
            (m8, a14 * p.k1_sq),
            (m13, p.k1_sq / g2 + p.k2_sq),
            (m14, 1.0),
        ],
        mu3 * p.v * p.h * std::f64::consts::E * ratio,
    ));
    for i in [m12, m8, m10, m11, m13, m14] {
        linear.push((unit(n, i, 1.0), -floor));
    }
    linear.push((unit(n, u6, 1.0), 0.0));
    linear.push((unit(n, u6, -1.0), cap));
    let prob = LmiProblem {
        nvars: n,
        objective: unit(n, u6, -1.0),
        linear,
        lmis: vec![Lmi { f0, fi }],
    };
    solve(&prob)
}

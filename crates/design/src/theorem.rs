//! Theorem 1 of the paper, literally, for a pair `(alpha, j)` of plant mode and detector.
//!
//! Space is nondimensionalized, `x~ = x/L`: `L~ = 1`, speeds become `v~ = v*/L` [1/s], the
//! pressure speed `gamma p~ = gamma p*/L` [1/s]; time stays in seconds; `h`, `l`, `c`, `k3` and
//! `tau v*/L` (hence `e^{-2L/(tau v*)}`) are unchanged, and `L^2/(tau gamma p*)^2` stays the same
//! number. The Lyapunov weights `e^{+-x}` then live on `[0, 1]` and nothing overflows.
//!
//! The conditions (Table I; `xi = e^{L~} - 1 = e - 1`):
//! ```text
//! ES & AURS:    0 <= mu1 k3^j <= Ups7^alpha,
//!               Ups7 = sqrt((v - mu2 e^{-1} - c^2 e)/(mu3 v h e^2) - mu1 e^{-2/(tau v)})
//! Robustness:   Lambda1 = diag{mu4 - Ups8bar, -Ups9, -Ups10, -Ups11, -Ups12} <= 0
//! Sensitivity:  Lambda2 = [[Ups8bar - Ups16, -1, -1], [-1, Ups17, 0], [-1, 0, Ups18]] <= 0
//! ```
//! with `Ups16 = c^2/mu20 - 1/mu15 - 1/mu16` (appendix) and the Table I definitions below.

use nalgebra::{Matrix3, SymmetricEigen};
use rampguard_detect::{BacksteppingGains, GainKind};
use rampguard_model::ModeConstants;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// `xi = e^{L~} - 1` with `L~ = 1`.
pub const XI: f64 = std::f64::consts::E - 1.0;

/// The constants of one pair (plant mode `alpha`, detector `j`) in nondimensional space.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PairConstants {
    /// Plant mode id.
    pub alpha: u32,
    /// Detector id.
    pub j: u32,
    /// `v~ = v*^alpha / L` [1/s].
    pub v: f64,
    /// `h^alpha`.
    pub h: f64,
    /// `c^alpha`.
    pub c: f64,
    /// `l^alpha`.
    pub l: f64,
    /// `tau gamma p*^alpha / L` [-] (the `tau gamma p*` of Table I, nondimensional).
    pub tgp: f64,
    /// `tau v*^alpha / L` [-].
    pub tv: f64,
    /// Boundary gain `k3^j` of detector `j`.
    pub k3: f64,
    /// `lambda^{alpha,j} = l^alpha - c^alpha k3^j`: the backstepped boundary coefficient the plant
    /// `alpha` sees with detector `j` (equals the design `lambda` when `alpha = j`).
    pub lambda: f64,
    /// `theta_c = c^alpha - c^j`.
    pub theta_c: f64,
    /// `theta_l = l^alpha - l^j`.
    pub theta_l: f64,
    /// `theta_k = theta_l - k3^j theta_c` (boundary-gain mismatch: `psi(L) = lambda phi(L) +
    /// theta_k What(L)` from (BC_omegaErr2) with `zeta = c^alpha omega(L) + theta_c What(L)`).
    pub theta_k: f64,
    /// `||k1^j||^2 = int_0^1 k1^2 dx~` [1/s^2].
    pub k1_sq: f64,
    /// `||k2^j||^2` [1/s^2].
    pub k2_sq: f64,
}

impl PairConstants {
    /// Every (plant mode, detector mode) pair of `modes` (`(id, constants)`), plant-mode major:
    /// `(1,1), (1,2), ..., (m,m)`.
    pub fn all_pairs(modes: &[(u32, ModeConstants)], kind: GainKind, lambda: f64) -> Vec<Self> {
        let mut out = Vec::with_capacity(modes.len() * modes.len());
        for (a, ca) in modes {
            for (j, cj) in modes {
                out.push(Self::new(*a, ca, *j, cj, kind, lambda));
            }
        }
        out
    }

    /// Constants of plant mode `pa` (id `alpha`) and detector `pj` (id `j`), detector gains of
    /// `kind` with target `lambda`.
    pub fn new(
        alpha: u32,
        pa: &ModeConstants,
        j: u32,
        pj: &ModeConstants,
        kind: GainKind,
        lambda: f64,
    ) -> Self {
        // L2 norms of the gains on x~ in [0, 1]: midpoint rule on 2000 cells.
        let nq = 2000;
        let x: Vec<f64> = (0..nq)
            .map(|i| (i as f64 + 0.5) / nq as f64 * pj.length)
            .collect();
        let g = BacksteppingGains::new(kind, pj, lambda, &x);
        let k1_sq = g.k1.iter().map(|k| k * k).sum::<f64>() / nq as f64;
        let k2_sq = g.k2.iter().map(|k| k * k).sum::<f64>() / nq as f64;
        let theta_c = pa.c - pj.c;
        let theta_l = pa.l - pj.l;
        Self {
            alpha,
            j,
            v: pa.v_star / pa.length,
            h: pa.h,
            c: pa.c,
            l: pa.l,
            tgp: pa.tau * pa.gamma * pa.p_star / pa.length,
            tv: pa.tau * pa.v_star / pa.length,
            k3: g.k3,
            lambda: pa.l - pa.c * g.k3,
            theta_c,
            theta_l,
            theta_k: theta_l - g.k3 * theta_c,
            k1_sq,
            k2_sq,
        }
    }

    /// `theta_k^2 / theta_c^2`, with `0/0 := 0` (matched pair); `None` if `theta_c = 0 != theta_k`.
    pub fn theta_ratio(&self) -> Option<f64> {
        if self.theta_k == 0.0 {
            Some(0.0)
        } else if self.theta_c == 0.0 {
            None
        } else {
            Some(self.theta_k * self.theta_k / (self.theta_c * self.theta_c))
        }
    }
}

/// The free tuning parameters `mu_i` (index = `i`; 0 unused) and the design parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Mu {
    /// `mu[i]` for `i = 1..=20`.
    pub mu: [f64; 21],
    /// `Upsilon_5` (robustness bound, decision variable).
    pub ups5: f64,
    /// `Upsilon_6` (sensitivity bound, decision variable).
    pub ups6: f64,
}

impl Mu {
    /// All `mu_i = value`, `Upsilon_5 = Upsilon_6 = 0`.
    pub fn uniform(value: f64) -> Self {
        Self {
            mu: [value; 21],
            ups5: 0.0,
            ups6: 0.0,
        }
    }

    /// The named parameters in `which` (e.g. `[2, 3, 4]`) plus `Upsilon_5/6` as a map for reports.
    pub fn to_map(&self, which: &[usize], ups5: bool, ups6: bool) -> BTreeMap<String, f64> {
        let mut m: BTreeMap<String, f64> = which
            .iter()
            .map(|&i| (format!("mu{i}"), self.mu[i]))
            .collect();
        if ups5 {
            m.insert("upsilon5".into(), self.ups5);
        }
        if ups6 {
            m.insert("upsilon6".into(), self.ups6);
        }
        m
    }
}

/// Radicand of `Upsilon_7`: `(v - mu2 e^{-1} - c^2 e)/(mu3 v h e^2) - mu1 e^{-2/(tau v)}`.
pub fn upsilon7_radicand(p: &PairConstants, mu1: f64, mu2: f64, mu3: f64) -> f64 {
    let e = std::f64::consts::E;
    (p.v - mu2 / e - p.c * p.c * e) / (mu3 * p.v * p.h * e * e) - mu1 * (-2.0 / p.tv).exp()
}

/// `Upsilon_7` (`None` when the radicand is negative: not real).
pub fn upsilon7(p: &PairConstants, mu1: f64, mu2: f64, mu3: f64) -> Option<f64> {
    let r = upsilon7_radicand(p, mu1, mu2, mu3);
    (r >= 0.0).then(|| r.sqrt())
}

/// `Upsilon_8^{alpha,j} = v/xi - mu3 v h lambda^2/(e^{-2} xi) - mu2/(e xi)`.
pub fn upsilon8(p: &PairConstants, mu: &Mu) -> f64 {
    let e = std::f64::consts::E;
    p.v / XI - mu.mu[3] * p.v * p.h * p.lambda * p.lambda * e * e / XI - mu.mu[2] / (e * XI)
}

/// `Upsilon8bar = Upsilon_8 xi/(2 e)`.
pub fn upsilon8_bar(p: &PairConstants, mu: &Mu) -> f64 {
    upsilon8(p, mu) * XI / (2.0 * std::f64::consts::E)
}

/// `Upsilon_13 = mu7 + (mu7 h^2 + mu5)/(tau gamma p~)^2` (with `L~ = 1`).
pub fn upsilon13(p: &PairConstants, mu: &Mu) -> f64 {
    mu.mu[7] + (mu.mu[7] * p.h * p.h + mu.mu[5]) / (p.tgp * p.tgp)
}

/// `Upsilon_14 = mu8 + (mu8 h^2 + mu13)/(tau gamma p~)^2`.
pub fn upsilon14(p: &PairConstants, mu: &Mu) -> f64 {
    mu.mu[8] + (mu.mu[8] * p.h * p.h + mu.mu[13]) / (p.tgp * p.tgp)
}

/// `Upsilon_15 = Ups14 ||k1||^2 + mu13 ||k2||^2 + mu3 v h e theta_k^2/theta_c^2 + mu14`
/// (`None` if `theta_c = 0 != theta_k`).
pub fn upsilon15(p: &PairConstants, mu: &Mu) -> Option<f64> {
    let r = p.theta_ratio()?;
    Some(
        upsilon14(p, mu) * p.k1_sq
            + mu.mu[13] * p.k2_sq
            + mu.mu[3] * p.v * p.h * std::f64::consts::E * r
            + mu.mu[14],
    )
}

/// `Upsilon_theta = max(mu10 v, mu11 v, mu13, mu14, Ups14, Ups15)`.
pub fn upsilon_theta(p: &PairConstants, mu: &Mu) -> Option<f64> {
    let u15 = upsilon15(p, mu)?;
    Some(
        [
            mu.mu[10] * p.v,
            mu.mu[11] * p.v,
            mu.mu[13],
            mu.mu[14],
            upsilon14(p, mu),
            u15,
        ]
        .into_iter()
        .fold(f64::NEG_INFINITY, f64::max),
    )
}

/// `Upsilon_16 = c^2/mu20 - 1/mu15 - 1/mu16` (appendix: `mu15^-1 + mu16^-1 = c^2/mu20 - Ups16`).
pub fn upsilon16(p: &PairConstants, mu: &Mu) -> f64 {
    p.c * p.c / mu.mu[20] - 1.0 / mu.mu[15] - 1.0 / mu.mu[16]
}

/// `Upsilon_17 = mu12 v + Ups6 + mu15`.
pub fn upsilon17(p: &PairConstants, mu: &Mu) -> f64 {
    mu.mu[12] * p.v + mu.ups6 + mu.mu[15]
}

/// `Upsilon_18 = Ups_theta + Ups6 + mu16 + 1`.
pub fn upsilon18(p: &PairConstants, mu: &Mu) -> Option<f64> {
    Some(upsilon_theta(p, mu)? + mu.ups6 + mu.mu[16] + 1.0)
}

/// Diagonal of `Lambda_1` (robustness).
pub fn lambda1_diag(p: &PairConstants, mu: &Mu) -> Option<[f64; 5]> {
    let ut = upsilon_theta(p, mu)?;
    let u5 = mu.ups5;
    Some([
        mu.mu[4] - upsilon8_bar(p, mu),
        -(u5 - mu.mu[5]),
        -(u5 - upsilon13(p, mu)),
        -(u5 - mu.mu[6] * XI * XI / 2.0),
        -(u5 - mu.mu[4] - ut),
    ])
}

/// `Lambda_2` (sensitivity).
pub fn lambda2(p: &PairConstants, mu: &Mu) -> Option<Matrix3<f64>> {
    let u18 = upsilon18(p, mu)?;
    Some(Matrix3::new(
        upsilon8_bar(p, mu) - upsilon16(p, mu),
        -1.0,
        -1.0,
        -1.0,
        upsilon17(p, mu),
        0.0,
        -1.0,
        0.0,
        u18,
    ))
}

/// Largest eigenvalue of a symmetric 3x3 matrix.
pub fn max_eig3(m: &Matrix3<f64>) -> f64 {
    SymmetricEigen::new(*m)
        .eigenvalues
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max)
}

/// The condition names of the report.
pub const CONDITIONS: [&str; 3] = ["es_aurs", "robustness", "sensitivity"];

/// Outcome of one condition for one pair.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    /// Plant mode id.
    pub alpha: u32,
    /// Detector id.
    pub j: u32,
    /// `"es_aurs"`, `"robustness"` or `"sensitivity"`.
    pub condition: String,
    /// `"holds"`, `"fails"` or `"inconclusive"`.
    pub verdict: String,
    /// Why (which entry/bound; how it was decided).
    pub reason: String,
    /// Margin of the certificate (`Ups7 - mu1 k3`, or `-lambda_max(Lambda)`), when it holds.
    pub margin: Option<f64>,
    /// The parameters of the certificate (or of the failing example), when there are any.
    pub mu: Option<BTreeMap<String, f64>>,
}

impl Verdict {
    fn new(p: &PairConstants, condition: &str, verdict: &str, reason: String) -> Self {
        Self {
            alpha: p.alpha,
            j: p.j,
            condition: condition.into(),
            verdict: verdict.into(),
            reason,
            margin: None,
            mu: None,
        }
    }
}

/// ES & AURS, decided without a solver.
///
/// The radicand of `Ups7` is `A/mu3 - mu1 e^{-2/(tau v)}` with `A = (v - mu2/e - c^2 e)/(v h e^2)`.
/// With `mu1, mu2 > 0` both subtractions are strict, so a real `Ups7` exists for some admissible
/// `mu` iff `v - c^2 e > 0` (then `mu2 < e (v - c^2 e)`, `mu1` small). Given a real `Ups7 > 0`,
/// `mu1 k3 <= Ups7` holds for small enough `mu1` iff `k3 >= 0` (and `0 <= mu1 k3` needs `k3 >= 0`).
pub fn es_aurs(p: &PairConstants) -> Verdict {
    let e = std::f64::consts::E;
    let cond = "es_aurs";
    let gap = p.v - p.c * p.c * e;
    if !(p.h > 0.0) {
        return Verdict::new(
            p,
            cond,
            "fails",
            format!(
                "h = {:.6} <= 0: the Ups7 denominator mu3 v h e^2 is not positive",
                p.h
            ),
        );
    }
    if gap <= 0.0 {
        // Independent of the length scale: with x/ell, the numerator is (v*/L) u - c^2 e^u,
        // u = L/ell; max_u u e^{-u} = 1/e, so it is positive for some ell iff c^2 L/v* < 1/e.
        let scale_free = p.c * p.c / p.v; // = c^2 L / v* [-]
        let mut v = Verdict::new(
            p,
            cond,
            "fails",
            format!(
                "Ups7 is not real for any admissible mu: its radicand is (v~ - mu2/e - c^2 e)/(mu3 v~ h e^2) - mu1 e^(-2/(tau v~)) \
                 and v~ - c^2 e = {:.6e} - {:.6e} = {:.6e} <= 0 [1/s], so with mu1, mu2, mu3 > 0 it is < 0. \
                 Not an artefact of the length scale: for x/ell the numerator is (v*/L) u - c^2 e^u (u = L/ell), \
                 positive for some ell iff c^2 L/v* < 1/e, and here c^2 L/v* = {:.4}",
                p.v,
                p.c * p.c * e,
                gap,
                scale_free
            ),
        );
        v.mu = None;
        return v;
    }
    if p.k3 < 0.0 {
        return Verdict::new(
            p,
            cond,
            "fails",
            format!(
                "k3^j = {:.6e} < 0: 0 <= mu1 k3 is impossible for mu1 > 0 (choose lambda <= l^j)",
                p.k3
            ),
        );
    }
    // Witness: mu2 = e gap / 2, mu3 = 1, mu1 chosen so that mu1 k3 <= Ups7 / 2.
    let mu2 = 0.5 * e * gap;
    let mu3 = 1.0;
    let a = (p.v - mu2 / e - p.c * p.c * e) / (mu3 * p.v * p.h * e * e);
    let b = (-2.0 / p.tv).exp();
    let mut mu1 = (0.5 * a / b).min(1.0);
    for _ in 0..200 {
        let u7 = upsilon7(p, mu1, mu2, mu3).unwrap_or(0.0);
        if mu1 * p.k3 <= 0.5 * u7 {
            break;
        }
        mu1 *= 0.5;
    }
    let u7 = upsilon7(p, mu1, mu2, mu3).unwrap_or(0.0);
    let mut v = Verdict::new(
        p,
        cond,
        "holds",
        format!(
            "v~ - c^2 e = {gap:.6e} > 0 and k3 = {:.6e} >= 0: witness mu gives Ups7 = {u7:.6e} >= mu1 k3 = {:.6e}",
            p.k3,
            mu1 * p.k3
        ),
    );
    v.margin = Some(u7 - mu1 * p.k3);
    let mut m = BTreeMap::new();
    m.insert("mu1".into(), mu1);
    m.insert("mu2".into(), mu2);
    m.insert("mu3".into(), mu3);
    v.mu = Some(m);
    v
}

/// Robustness without a solver: structural failures only, otherwise inconclusive.
pub fn robustness_structural(p: &PairConstants) -> Option<Verdict> {
    if p.theta_ratio().is_none() {
        return Some(Verdict::new(
            p,
            "robustness",
            "fails",
            format!(
                "theta_c = 0 but theta_k = {:.3e}: theta_k^2/theta_c^2 in Ups15 is infinite, so Ups12 = Ups5 - mu4 - Ups_theta cannot be >= 0",
                p.theta_k
            ),
        ));
    }
    None
}

/// Sensitivity, decided structurally: `Lambda_2 <= 0` needs every diagonal entry `<= 0`, but
/// `Ups17 = mu12 v + Ups6 + mu15 > 0` (and `Ups18 >= 1`) for every `mu12, mu15 > 0`, `Ups6 >= 0`:
/// `e2^T Lambda_2 e2 = Ups17 > 0`.
pub fn sensitivity_structural(p: &PairConstants) -> Verdict {
    let mu = Mu::uniform(1.0);
    let mut v = Verdict::new(
        p,
        "sensitivity",
        "fails",
        format!(
            "Lambda_2 <= 0 is impossible: its (2,2) entry Ups17 = mu12 v~ + Ups6 + mu15 is a sum of positive terms \
             (mu12, mu15 > 0, v~ = {:.3e} > 0, Ups6 >= 0), so e2' Lambda_2 e2 = Ups17 > 0 for every admissible mu; \
             likewise (3,3) Ups18 = Ups_theta + Ups6 + mu16 + 1 >= 1. Example with all mu = 1, Ups6 = 0: Ups17 = {:.6}",
            p.v,
            upsilon17(p, &mu)
        ),
    );
    let mut m = BTreeMap::new();
    m.insert("mu12".into(), 1.0);
    m.insert("mu15".into(), 1.0);
    m.insert("upsilon6".into(), 0.0);
    m.insert("upsilon17".into(), upsilon17(p, &mu));
    v.mu = Some(m);
    v
}

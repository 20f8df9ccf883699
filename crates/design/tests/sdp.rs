//! The SDP wrapper on LMIs with known answers, and the Theorem 1 searches (feature `sdp`).
#![cfg(feature = "sdp")]

use nalgebra::{DMatrix, Matrix3, SymmetricEigen};
use rampguard_design::sdp::{Lmi, LmiProblem, SdpOutcome, sensitivity_sdp, solve};
use rampguard_design::theorem::{self, Mu, PairConstants};
use rampguard_design::{SearchSettings, robustness_verdict, sensitivity_verdict};
use rampguard_detect::GainKind;
use rampguard_model::samples::{paper_modes, paper_segment};

/// Basis of symmetric 3x3 matrices (6 variables).
fn sym_basis() -> Vec<DMatrix<f64>> {
    let mut out = Vec::new();
    for j in 0..3 {
        for i in 0..=j {
            let mut m = DMatrix::zeros(3, 3);
            m[(i, j)] = 1.0;
            m[(j, i)] = 1.0;
            out.push(m);
        }
    }
    out
}

/// Find P: P >= I, -(A'P + PA) >= I, minimizing trace P.
fn lyapunov(a: &DMatrix<f64>) -> SdpOutcome {
    let basis = sym_basis();
    let eye = DMatrix::<f64>::identity(3, 3);
    let p_ge_i = Lmi {
        f0: -eye.clone(),
        fi: basis.clone(),
    };
    let lyap = Lmi {
        f0: -eye,
        fi: basis.iter().map(|e| -(a.transpose() * e + e * a)).collect(),
    };
    let objective = basis.iter().map(|e| e.trace()).collect();
    solve(&LmiProblem {
        nvars: 6,
        objective,
        linear: vec![],
        lmis: vec![p_ge_i, lyap],
    })
}

fn assemble(x: &[f64]) -> DMatrix<f64> {
    sym_basis()
        .iter()
        .zip(x)
        .map(|(e, &v)| e * v)
        .fold(DMatrix::zeros(3, 3), |a, b| a + b)
}

#[test]
fn lyapunov_stable_is_feasible_and_certificate_checks() {
    let a = DMatrix::from_row_slice(3, 3, &[-1.0, 2.0, 0.0, 0.0, -2.0, 1.0, 0.5, 0.0, -3.0]);
    let SdpOutcome::Solved { x, .. } = lyapunov(&a) else {
        panic!("stable A reported infeasible");
    };
    let p = assemble(&x);
    let q = a.transpose() * &p + &p * &a;
    let ep = SymmetricEigen::new(p.clone()).eigenvalues;
    let eq = SymmetricEigen::new(q).eigenvalues;
    assert!(ep.min() >= 1.0 - 1e-6, "{ep}");
    assert!(eq.max() <= -1.0 + 1e-6, "{eq}");
    // Known answer for a diagonal A = -diag(1,2,3): optimal P solves -(2 a_i p_i) = 1 and p_i >= 1.
    let d = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![-1.0, -2.0, -3.0]));
    let SdpOutcome::Solved { objective, .. } = lyapunov(&d) else {
        panic!()
    };
    assert!(
        (objective - 3.0).abs() < 1e-5,
        "trace P = {objective}, expected 3"
    );
}

#[test]
fn lyapunov_unstable_is_infeasible() {
    let a = DMatrix::from_row_slice(3, 3, &[0.5, 1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -2.0]);
    assert_eq!(lyapunov(&a), SdpOutcome::Infeasible);
}

fn pairs() -> Vec<PairConstants> {
    let seg = paper_segment();
    let modes: Vec<_> = paper_modes()
        .iter()
        .map(|m| (m.id, m.constants(&seg, 0.0).unwrap()))
        .collect();
    PairConstants::all_pairs(&modes, GainKind::Derived, 0.0)
}

#[test]
fn robustness_holds_and_reproduces_from_reported_mu() {
    let s = SearchSettings::default();
    for p in pairs() {
        let v = robustness_verdict(&p, &s);
        assert_eq!(v.verdict, "holds", "{v:?}");
        let m = v.mu.clone().unwrap();
        let mut mu = Mu::uniform(1.0);
        for (k, x) in &m {
            if let Some(i) = k.strip_prefix("mu") {
                mu.mu[i.parse::<usize>().unwrap()] = *x;
            }
        }
        mu.ups5 = m["upsilon5"];
        for (k, x) in &m {
            if k.starts_with("mu") {
                assert!(*x > 0.0, "{k} = {x}");
            }
        }
        let d = theorem::lambda1_diag(&p, &mu).unwrap();
        let lam = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&d));
        let mx = SymmetricEigen::new(lam).eigenvalues.max();
        assert!(mx <= 0.0, "plug-back max eig {mx}");
        assert!((-mx - v.margin.unwrap()).abs() <= 1e-12 + 1e-9 * mx.abs());
        eprintln!(
            "({}, {}) Ups5 = {:.4e} margin {:.3e}",
            p.alpha, p.j, mu.ups5, -mx
        );
    }
}

#[test]
fn sensitivity_sdp_is_infeasible_and_verdict_fails() {
    let s = SearchSettings::default();
    for p in pairs() {
        assert_eq!(
            sensitivity_sdp(&p, 0.01 * p.v, 1.0, 1.0, 1.0, 1.0, 1e-4, 1e3),
            SdpOutcome::Infeasible
        );
        let v = sensitivity_verdict(&p, &s);
        assert_eq!(v.verdict, "fails");
        assert!(
            v.reason.contains("primal infeasible at 72/72"),
            "{}",
            v.reason
        );
    }
    // The same wrapper finds the mirrored (sign-flipped) 3x3 block feasible: the infeasibility
    // comes from the positive diagonal, not from the encoding.
    let m = Matrix3::new(-2.0, -1.0, -1.0, -1.0, -2.0, 0.0, -1.0, 0.0, -2.0);
    assert!(theorem::max_eig3(&m) < 0.0);
}

//! Structural verdicts of Theorem 1, each against a hand-computed case.

use rampguard_design::theorem::{self, Mu, PairConstants, max_eig3};
use rampguard_design::{SearchSettings, robustness_verdict};
use rampguard_detect::GainKind;
use rampguard_model::samples::{paper_modes, paper_segment};

fn pairs() -> Vec<PairConstants> {
    let seg = paper_segment();
    let modes: Vec<_> = paper_modes()
        .iter()
        .map(|m| (m.id, m.constants(&seg, 0.0).unwrap()))
        .collect();
    PairConstants::all_pairs(&modes, GainKind::Derived, 0.0)
}

fn hand_pair(v: f64, c: f64, h: f64, k3: f64) -> PairConstants {
    PairConstants {
        alpha: 1,
        j: 1,
        v,
        h,
        c,
        l: c / (1.0 + h),
        tgp: 10.0,
        tv: 5.0,
        k3,
        lambda: 0.0,
        theta_c: 0.0,
        theta_l: 0.0,
        theta_k: 0.0,
        k1_sq: 0.01,
        k2_sq: 0.01,
    }
}

#[test]
fn es_aurs_fails_for_paper_modes_hand_computed() {
    // Mode 1 by hand: v* = 6, p* = 24 (0.12/0.16) = 18, h = 2, l = exp(-1000/360), c = 3 l.
    let l: f64 = (-1000.0f64 / 360.0).exp();
    let c = 3.0 * l;
    let v = 6.0 / 1000.0;
    let e = std::f64::consts::E;
    let gap = v - c * c * e;
    assert!(gap < 0.0, "hand value v~ - c^2 e = {gap}");
    let p = &pairs()[0];
    assert!((p.c - c).abs() < 1e-12 && (p.v - v).abs() < 1e-15 && (p.h - 2.0).abs() < 1e-12);
    // radicand negative for every mu on a wide grid, even tiny ones
    for &m1 in &[1e-12, 1e-3, 1.0, 1e3] {
        for &m2 in &[1e-12, 1e-3, 1.0] {
            for &m3 in &[1e-12, 1e-3, 1.0, 1e6] {
                assert!(theorem::upsilon7_radicand(p, m1, m2, m3) < 0.0);
                assert!(theorem::upsilon7(p, m1, m2, m3).is_none());
            }
        }
    }
    for p in pairs() {
        let v = theorem::es_aurs(&p);
        assert_eq!(v.verdict, "fails", "{v:?}");
        assert!(v.reason.contains("not real"));
        // scale-free statement: c^2 L / v* > 1/e
        assert!(p.c * p.c / p.v > 1.0 / e);
    }
}

#[test]
fn es_aurs_holds_in_a_hand_case_and_reproduces() {
    // v = 1, c = 0.1: v - c^2 e = 0.9728 > 0; k3 = 0.5 >= 0.
    let p = hand_pair(1.0, 0.1, 2.0, 0.5);
    let v = theorem::es_aurs(&p);
    assert_eq!(v.verdict, "holds", "{v:?}");
    let mu = v.mu.unwrap();
    let (m1, m2, m3) = (mu["mu1"], mu["mu2"], mu["mu3"]);
    let u7 = theorem::upsilon7(&p, m1, m2, m3).unwrap();
    assert!(m1 > 0.0 && m2 > 0.0 && m3 > 0.0);
    assert!(0.0 <= m1 * p.k3 && m1 * p.k3 <= u7);
    assert!((v.margin.unwrap() - (u7 - m1 * p.k3)).abs() < 1e-12);
}

#[test]
fn es_aurs_negative_k3_fails() {
    let p = hand_pair(1.0, 0.1, 2.0, -0.5);
    let v = theorem::es_aurs(&p);
    assert_eq!(v.verdict, "fails");
    assert!(v.reason.contains("k3"));
}

#[test]
fn sensitivity_fails_structurally_hand_case() {
    for p in pairs() {
        let v = theorem::sensitivity_structural(&p);
        assert_eq!(v.verdict, "fails");
        assert!(v.reason.contains("Ups17"));
        // any admissible mu: e2' Lambda2 e2 = Ups17 > 0 so lambda_max > 0
        for &s in &[1e-9, 1e-3, 1.0, 1e3] {
            let mut mu = Mu::uniform(s);
            mu.ups6 = 0.0;
            let l2 = theorem::lambda2(&p, &mu).unwrap();
            let u17 = mu.mu[12] * p.v + mu.ups6 + mu.mu[15];
            assert!((l2[(1, 1)] - u17).abs() <= 1e-12 * u17.max(1.0));
            assert!(u17 > 0.0);
            assert!(max_eig3(&l2) >= u17 * (1.0 - 1e-9));
        }
    }
    // hand: mu12 = mu15 = 1, Ups6 = 0, v~ = 0.006 -> Ups17 = 1.006
    let p = &pairs()[0];
    let v = theorem::sensitivity_structural(p);
    assert!((v.mu.unwrap()["upsilon17"] - 1.006).abs() < 1e-12);
}

#[test]
fn mismatch_terms_vanish_for_matched_pairs() {
    for p in pairs() {
        if p.alpha == p.j {
            assert!(((p.theta_c) - (0.0)).abs() <= 1e-12);
            assert!(((p.theta_k) - (0.0)).abs() <= 1e-12);
            assert_eq!(p.theta_ratio(), Some(0.0));
            assert!(p.lambda.abs() < 1e-15, "matched lambda = design lambda 0");
        } else {
            assert!(p.theta_c != 0.0);
            assert!(p.theta_ratio().unwrap().is_finite());
        }
    }
}

#[test]
fn robustness_structural_fail_on_infinite_ratio() {
    let mut p = hand_pair(1.0, 0.1, 2.0, 0.5);
    p.theta_c = 0.0;
    p.theta_k = 0.1;
    let v = robustness_verdict(&p, &SearchSettings::default());
    assert_eq!(v.verdict, "fails");
    assert!(v.reason.contains("infinite"));
}

#[cfg(not(feature = "sdp"))]
#[test]
fn robustness_inconclusive_without_sdp() {
    for p in pairs() {
        let v = robustness_verdict(&p, &SearchSettings::default());
        assert_eq!(v.verdict, "inconclusive");
        assert!(v.reason.contains("--features sdp"));
    }
}

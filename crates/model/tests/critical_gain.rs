//! The fast critical gain (imaginary-axis crossings, `critical_gain`) against its test truth, the
//! root-tracking search (`critical_gain_with`: a Newton search of the whole window for every `k`
//! tried), over the paper's modes at `v_f - 2.5, v_f, v_f + 2.5`, both signs, and seeded random
//! valid modes; and the gain found is truly critical: the spectral abscissa is negative at
//! `0.999 k_crit` and positive at `1.001 k_crit`.

use rampguard_model::samples::{PAPER_VF_UNCERTAINTY, paper_modes, paper_segment};
use rampguard_model::stability::{
    critical_gain, critical_gain_uncached, critical_gain_with, spectral_abscissa,
};
use rampguard_model::{
    FeedbackSign, GainSearch, ModeConstants, RootSearch, Segment, StabilityError, TrafficMode,
};

const SIGNS: [FeedbackSign; 2] = [FeedbackSign::Negative, FeedbackSign::Paper];

/// Largest relative difference allowed between the two methods. The root-tracking search is
/// run with `k_tol = 1e-12`; its spectral abscissa carries Newton's ~1e-13 error, which moves
/// its zero by ~1e-11 in `k`.
const REL_TOL: f64 = 1e-10;

/// The root search for constants `c`: the default window, with the starting frequencies at
/// least 3 per root spacing `2 pi / T` (the default 0.008 rad/s is that for `T = 250 s`).
fn root_search(c: &ModeConstants) -> RootSearch {
    let d = RootSearch::default();
    let spacing = 2.0 * std::f64::consts::PI / c.round_trip_time();
    RootSearch {
        omega_step: d.omega_step.min(spacing / 3.0),
        ..d
    }
}

/// The root-tracking critical gain, bracketing tolerance `1e-12`.
fn reference(c: &ModeConstants, sign: FeedbackSign) -> Option<f64> {
    let gains = GainSearch {
        k_tol: 1e-12,
        ..GainSearch::default()
    };
    critical_gain_with(c, sign, &gains, &root_search(c)).unwrap()
}

/// What one comparison found.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Outcome {
    /// A critical gain in `(0, k_max]`, with the relative difference from the reference.
    Gain(f64, f64),
    /// Unstable at `k = 0` for both.
    UnstableAtZero,
    /// Stable up to `k_max` for both.
    None,
}

/// Compares the fast and the reference critical gains of `c` and checks criticality; panics
/// with `label` on any disagreement.
fn compare(label: &str, c: &ModeConstants, sign: FeedbackSign) -> Outcome {
    let fast = critical_gain_uncached(c, sign).unwrap();
    let slow = reference(c, sign);
    // The cached entry point returns the same bits.
    assert_eq!(
        critical_gain(c, sign).unwrap().map(f64::to_bits),
        fast.map(f64::to_bits),
        "{label}: cached"
    );
    match (fast, slow) {
        (Some(f), Some(0.0)) => {
            assert!(
                f == 0.0,
                "{label} {sign:?}: fast {f}, reference 0 (unstable at k = 0)"
            );
            Outcome::UnstableAtZero
        }
        (Some(f), Some(s)) => {
            let rel = (f - s).abs() / s;
            assert!(
                rel < REL_TOL,
                "{label} {sign:?}: fast {f:.15}, reference {s:.15} (rel {rel:.2e})"
            );
            let search = root_search(c);
            let below = spectral_abscissa(c, 0.999 * f, sign, &search).unwrap();
            let above = spectral_abscissa(c, 1.001 * f, sign, &search).unwrap();
            assert!(
                below < 0.0 && above > 0.0,
                "{label} {sign:?}: k_crit {f}: abscissa {below:e} at 0.999 k, {above:e} at 1.001 k"
            );
            Outcome::Gain(f, rel)
        }
        (None, None) => Outcome::None,
        (f, s) => panic!("{label} {sign:?}: fast {f:?}, reference {s:?}"),
    }
}

/// Runs `compare` over `cases` on two threads (the reference costs ~0.3 s per call).
fn compare_all(cases: &[(String, ModeConstants, FeedbackSign)]) -> Vec<Outcome> {
    let half = cases.len().div_ceil(2);
    std::thread::scope(|scope| {
        let handles: Vec<_> = cases
            .chunks(half.max(1))
            .map(|chunk| {
                scope.spawn(move || {
                    chunk
                        .iter()
                        .map(|(label, c, sign)| compare(label, c, *sign))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    })
}

#[test]
fn fast_critical_gain_equals_root_tracking_on_the_paper_modes() {
    let seg = paper_segment();
    let mut cases = Vec::new();
    for m in paper_modes() {
        for dv in [-PAPER_VF_UNCERTAINTY, 0.0, PAPER_VF_UNCERTAINTY] {
            let c = m.constants(&seg, dv).unwrap();
            for sign in SIGNS {
                cases.push((format!("mode {} dv_f {dv:+}", m.id), c, sign));
            }
        }
    }
    let out = compare_all(&cases);
    let mut worst: f64 = 0.0;
    for ((label, _, sign), o) in cases.iter().zip(&out) {
        let Outcome::Gain(k, rel) = *o else {
            panic!("{label} {sign:?}: {o:?}");
        };
        worst = worst.max(rel);
        if *sign == FeedbackSign::Paper {
            // The real root through s = 0 at k = 1 (unit DC gain).
            assert!((k - 1.0).abs() < 1e-12, "{label}: paper-sign k_crit {k}");
        }
    }
    println!("paper modes: worst relative difference {worst:.2e}");
    // docs/DEVIATIONS.md section 3, nominal v_f: 3.880, 2.664, 1.962 (negative sign).
    for (i, expect) in [3.880, 2.664, 1.962].into_iter().enumerate() {
        let Outcome::Gain(k, _) = out[6 * i + 2] else {
            unreachable!()
        };
        assert!((k - expect).abs() < 5e-4, "mode {}: {k} vs {expect}", i + 1);
    }
}

/// splitmix64: a seeded stream of uniform numbers in [0, 1).
struct Draws(u64);

impl Draws {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

#[test]
fn fast_critical_gain_equals_root_tracking_on_random_modes() {
    // v_f in [15, 40] m/s, rho*/rho_m in [0.55, 0.9], tau in [10, 120] s, L in [300, 3000] m,
    // gamma in [1, 2]; congested draws only (h > 0), round trips T <= 1000 s (the reference's
    // cost grows with T: its starting frequencies are 2 pi/(3 T) apart), and at most 2 draws with
    // l < 0.02 (c ~ l, so those are stable to k_max = 10 with negative feedback, and the
    // reference then tries all 40 gains).
    let mut d = Draws(20_240_611);
    let mut cases = Vec::new();
    let mut small_l = 0;
    while cases.len() < 32 {
        let seg = Segment {
            length: d.uniform(300.0, 3000.0),
            rho_max: 0.16,
            gamma: d.uniform(1.0, 2.0),
            tau: d.uniform(10.0, 120.0),
        };
        let mode = TrafficMode {
            id: 1,
            name: "random".into(),
            v_f: d.uniform(15.0, 40.0),
            rho_star: 0.16 * d.uniform(0.55, 0.9),
            v_star: None,
        };
        let Ok(c) = mode.constants(&seg, 0.0) else {
            continue;
        };
        if !(c.h > 0.0) || c.round_trip_time() > 1000.0 {
            continue;
        }
        if c.l < 0.02 {
            if small_l == 2 {
                continue;
            }
            small_l += 1;
        }
        let label = format!(
            "L {:.0} tau {:.1} gamma {:.2} v_f {:.2} rho* {:.4} (T {:.0} s, h {:.2}, l {:.3})",
            seg.length,
            seg.tau,
            seg.gamma,
            mode.v_f,
            mode.rho_star,
            c.round_trip_time(),
            c.h,
            c.l
        );
        cases.push((label.clone(), c, FeedbackSign::Negative));
        cases.push((label, c, FeedbackSign::Paper));
    }
    let out = compare_all(&cases);
    let gains = out
        .iter()
        .filter(|o| matches!(o, Outcome::Gain(..)))
        .count();
    // Negative feedback: crossings away from s = 0 (the paper's sign mostly crosses at s = 0).
    let negative_gains = cases
        .iter()
        .zip(&out)
        .filter(|((_, _, sign), o)| {
            *sign == FeedbackSign::Negative && matches!(o, Outcome::Gain(..))
        })
        .count();
    let zero = out
        .iter()
        .filter(|o| **o == Outcome::UnstableAtZero)
        .count();
    let worst = out
        .iter()
        .filter_map(|o| match o {
            Outcome::Gain(_, r) => Some(*r),
            _ => None,
        })
        .fold(0.0, f64::max);
    println!(
        "{} cases: {gains} critical gains (worst relative difference {worst:.2e}), {zero} unstable \
         at k = 0, {} stable to k_max",
        out.len(),
        out.len() - gains - zero
    );
    for ((label, _, sign), o) in cases.iter().zip(&out) {
        println!("{label} {sign:?}: {o:?}");
    }
    // The draws must exercise the crossing search, not only the k = 0 test and s = 0.
    assert!(
        negative_gains >= 10,
        "only {negative_gains} negative-sign draws with a critical gain"
    );
    assert!(zero >= 1 && out.len() - gains - zero >= 1);
}

/// Constants with `h`, `mu = L/(tau v*)` chosen freely (`v* = 10 m/s`, `l = e^{-mu}`,
/// `c = (1+h) l`), the other fields consistent.
fn constants(h: f64, mu: f64, tau: f64) -> ModeConstants {
    let v_star = 10.0;
    let length = mu * tau * v_star;
    let l = (-mu).exp();
    let p_star = (1.0 + h) * v_star; // gamma = 1
    ModeConstants {
        length,
        tau,
        gamma: 1.0,
        v_f: v_star + p_star,
        rho_star: 0.1,
        v_star,
        q_star: 0.1 * v_star,
        p_star,
        h,
        l,
        c: (1.0 + h) * l,
        lambda1: v_star - p_star,
        lambda2: v_star,
        equilibrium_gap: 0.0,
    }
}

#[test]
fn stability_at_zero_gain_matches_the_root_search() {
    // At k = 0 the loop is stable iff h l < 1 and l (1+h) mu < arccos(-h l) sqrt(1 - (h l)^2).
    // On both sides of that boundary (1 % away) and of h l = 1, the fast search's verdict
    // (Some(0.0) = unstable at k = 0) must equal the sign of the root search's abscissa at k = 0.
    let tau = 30.0;
    let mut checked = 0;
    for h in [3.0, 5.0, 8.0, 12.0] {
        // Bisect the zero-gain boundary in mu on [ln h, 20] (h l = 1 at mu = ln h).
        let margin = |mu: f64| {
            let l = (-mu).exp();
            let hl = h * l;
            (-hl).acos() * (1.0 - hl * hl).sqrt() - l * (1.0 + h) * mu
        };
        let (mut lo, mut hi) = (h.ln() + 1e-9, 20.0);
        assert!(margin(lo) < 0.0 && margin(hi) > 0.0, "h = {h}");
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if margin(mid) > 0.0 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let mu_b = 0.5 * (lo + hi);
        for mu in [
            0.97 * h.ln(),
            1.01 * h.ln(),
            0.99 * mu_b,
            1.01 * mu_b,
            1.5 * mu_b,
        ] {
            let c = constants(h, mu, tau);
            for sign in SIGNS {
                let fast = critical_gain_uncached(&c, sign).unwrap();
                let abscissa = spectral_abscissa(&c, 0.0, sign, &root_search(&c)).unwrap();
                let unstable = abscissa >= 0.0;
                assert_eq!(
                    fast == Some(0.0),
                    unstable,
                    "h {h} mu {mu} (boundary {mu_b}) {sign:?}: fast {fast:?}, abscissa {abscissa}"
                );
                assert_eq!(unstable, mu < mu_b, "h {h} mu {mu}: abscissa {abscissa}");
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 40);
}

#[test]
fn bad_constants_are_refused_without_hanging() {
    let good = paper_modes()[0].constants(&paper_segment(), 0.0).unwrap();
    type Field = fn(&mut ModeConstants) -> &mut f64;
    let fields: [(&str, Field); 6] = [
        ("length", |c| &mut c.length),
        ("tau", |c| &mut c.tau),
        ("v_star", |c| &mut c.v_star),
        ("h", |c| &mut c.h),
        ("l", |c| &mut c.l),
        ("c", |c| &mut c.c),
    ];
    for (name, field) in fields {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, -1.0] {
            let mut c = good;
            *field(&mut c) = bad;
            for sign in SIGNS {
                for r in [critical_gain(&c, sign), critical_gain_uncached(&c, sign)] {
                    assert!(
                        matches!(r, Err(StabilityError::InvalidParameter { .. })),
                        "{name} = {bad}: {r:?}"
                    );
                }
            }
        }
    }
    // Subnormal speed: T overflows.
    let mut c = good;
    c.v_star = 1e-310;
    assert!(critical_gain(&c, FeedbackSign::Negative).is_err());
    // A round trip far beyond the scan's limit is refused at once.
    let mut c = good;
    c.length = 1e9;
    let t0 = std::time::Instant::now();
    assert!(matches!(
        critical_gain(&c, FeedbackSign::Negative),
        Err(StabilityError::InvalidParameter {
            name: "round trip time T [s]",
            ..
        })
    ));
    assert!(t0.elapsed().as_secs_f64() < 1.0);
}

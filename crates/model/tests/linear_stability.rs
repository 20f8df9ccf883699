//! Linear plant and closed-loop stability: each test compares against an independent truth
//! (the nonlinear ARZ right-hand side, a manufactured solution, the characteristic equation vs
//! the discretized operator, and time simulation vs predicted growth rates).

use num_complex::Complex64;
use rampguard_model::samples::{PAPER_GAINS, PAPER_VF_UNCERTAINTY, paper_modes, paper_segment};
use rampguard_model::stability::{
    characteristic, characteristic_with_derivative, critical_gain, discrete_spectrum,
    mode_stability, neutral_abscissa, neutral_bound, rightmost_root, roots,
};
use rampguard_model::{
    FeedbackSign, LinearError, LinearOrder, LinearPlant, Linearization, ModeConstants, RootSearch,
};

fn paper_constants() -> Vec<ModeConstants> {
    let seg = paper_segment();
    paper_modes()
        .iter()
        .map(|m| m.constants(&seg, 0.0).unwrap())
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Change of variables

#[test]
fn transform_round_trip_and_forcing_map() {
    for c in paper_constants() {
        let lin = Linearization::new(&c);
        for &(x, dq, dv) in &[(0.0, 0.01, -0.3), (250.0, -0.02, 0.7), (999.0, 0.005, 1.5)] {
            let (w, v) = lin.to_wv(x, c.q_star + dq, c.v_star + dv);
            let (q2, v2) = lin.from_wv(x, w, v);
            assert!((q2 - c.q_star - dq).abs() < 1e-14, "q round trip");
            assert!((v2 - c.v_star - dv).abs() < 1e-13, "v round trip");
            // Definition, written out independently.
            let gp = c.gamma * c.p_star;
            let w_def = (x / (c.tau * c.v_star)).exp() * (dq - c.q_star * c.h / gp * dv);
            assert!((w - w_def).abs() < 1e-14);
            assert!((v - c.q_star / gp * dv).abs() < 1e-15);
            let (ew, ev) = lin.forcing_to_wv(x, dq, dv);
            let (eq2, ev2) = lin.forcing_from_wv(x, ew, ev);
            assert!((eq2 - dq).abs() < 1e-14 && (ev2 - dv).abs() < 1e-13);
        }
    }
}

/// Nonlinear ARZ right-hand side (paper eqs. `flux`, `velocity`) at one point, from the values
/// and space derivatives of `q`, `v`.
fn arz_rhs(c: &ModeConstants, rho_max: f64, q: f64, qx: f64, v: f64, vx: f64) -> (f64, f64) {
    let p = c.v_f * (q / v / rho_max).powf(c.gamma);
    let relax = c.v_f - p - v;
    let qt = -v * qx + q * (c.gamma * p - v) / v * vx + q * relax / (c.tau * v);
    let vt = (c.gamma * p - v) * vx + relax / c.tau;
    (qt, vt)
}

#[test]
fn linear_system_is_the_linearization_of_arz() {
    // Independent truth: the nonlinear ARZ right-hand side for a small smooth perturbation,
    // mapped to (W_t, V_t), must equal the linear right-hand side up to O(eps^2).
    let seg = paper_segment();
    for c in paper_constants() {
        let lin = Linearization::new(&c);
        let kx = 2.0 * std::f64::consts::PI / 700.0;
        let mut errs = Vec::new();
        let mut scale = 0.0_f64;
        for eps in [1e-4, 5e-5] {
            let mut err_eps = 0.0_f64;
            for j in 0..=20 {
                let x = 50.0 * j as f64;
                let (f, fx) = ((kx * x).sin(), kx * (kx * x).cos());
                let (g, gx) = ((1.3 * kx * x).cos(), -1.3 * kx * (1.3 * kx * x).sin());
                let dq = eps * c.q_star * f;
                let dqx = eps * c.q_star * fx;
                let dv = eps * c.v_star * g;
                let dvx = eps * c.v_star * gx;
                let (qt, vt) = arz_rhs(&c, seg.rho_max, c.q_star + dq, dqx, c.v_star + dv, dvx);
                let (wt_nl, vvt_nl) = lin.forcing_to_wv(x, qt, vt);
                let (w, _vv) = lin.to_wv(x, c.q_star + dq, c.v_star + dv);
                let wx = w / (c.tau * c.v_star) + lin.weight(x) * (dqx - lin.coupling() * dvx);
                let vvx = lin.v_scale() * dvx;
                let wt = -c.v_star * wx;
                let vvt = c.v_star * c.h * vvx + c.beta(x) * w;
                err_eps = err_eps.max((wt - wt_nl).abs()).max((vvt - vvt_nl).abs());
                scale = scale.max(wt.abs()).max(vvt.abs());
            }
            errs.push(err_eps);
        }
        // The residual is O(eps^2): it drops 4x when eps halves, and is tiny against the
        // linear terms (O(eps)).
        let ratio = errs[0] / errs[1];
        assert!(
            (3.5..4.5).contains(&ratio),
            "residual ratio {ratio} (expected 4: second order in eps)"
        );
        assert!(
            errs[0] < 1e-3 * scale,
            "residual {} vs scale {scale}",
            errs[0]
        );

        // Outlet: rho(L) = rho* (v = q/rho*) gives V(L) = l W(L) and q~(L) = c W(L), exactly
        // in the linear variables (the outlet relation is linear in q~, v~ once v = q/rho*).
        let dq = 1e-3 * c.q_star;
        let dv = dq / c.rho_star;
        let (w, vv) = lin.to_wv(c.length, c.q_star + dq, c.v_star + dv);
        assert!((vv - c.l * w).abs() < 1e-12 * vv.abs().max(1e-30));
        assert!((dq - c.c * w).abs() < 1e-12 * dq.abs());
        // Inlet: W(0) + h V(0) = q~(0).
        let (w0, v0) = lin.to_wv(0.0, c.q_star + dq, c.v_star + 0.3);
        assert!((w0 + c.h * v0 - dq).abs() < 1e-15);
    }
}

// ---------------------------------------------------------------------------------------------
// LinearPlant

#[test]
fn steady_state_stays_at_rest() {
    for c in paper_constants() {
        for order in [LinearOrder::First, LinearOrder::Second] {
            let n = 100;
            let dt = 0.4 * c.length / n as f64 / (c.v_star * c.h);
            let mut p = LinearPlant::new(c, n, dt, order).unwrap();
            let q = vec![c.q_star; n];
            let v = vec![c.v_star; n];
            p.set_from_primitive(&q, &v).unwrap();
            let zero = vec![0.0; n];
            for _ in 0..2000 {
                p.step(c.q_star, Some((&zero, &zero))).unwrap();
            }
            assert!(p.w().iter().chain(p.v()).all(|&x| x.abs() < 1e-15));
            assert!((p.output() - c.q_star).abs() < 1e-12);
        }
    }
}

#[test]
fn plant_rejects_bad_parameters() {
    let c = paper_constants()[0];
    let n = 100;
    let dt_max = 0.5 * c.length / n as f64 / (c.v_star * c.h);
    match LinearPlant::new(c, n, 1.5 * dt_max, LinearOrder::Second) {
        Err(LinearError::CflViolated { dt, dt_max: m, .. }) => {
            assert!((dt - 1.5 * dt_max).abs() < 1e-12 && (m - dt_max).abs() < 1e-12);
        }
        other => panic!("expected CflViolated, got {other:?}"),
    }
    assert!(LinearPlant::new(c, n, 1.5 * dt_max, LinearOrder::First).is_ok());
    assert!(matches!(
        LinearPlant::new(c, 0, 0.1, LinearOrder::First),
        Err(LinearError::InvalidParameter { name: "n", .. })
    ));
    let mut p = LinearPlant::new(c, n, dt_max, LinearOrder::First).unwrap();
    assert!(matches!(
        p.set_from_primitive(&[0.0; 3], &[0.0; 100]),
        Err(LinearError::LengthMismatch {
            expected: 100,
            got: 3,
            ..
        })
    ));
}

/// Manufactured solution: `W = A sin(om t - kx x)`, `V = l W(L,t) + C ((x - L)/L) cos(om2 t)`
/// (so that `V(L) = l W(L)` holds), with the matching forcing and inflow.
struct Manufactured {
    c: ModeConstants,
}

impl Manufactured {
    const A: f64 = 1e-3;
    const C: f64 = 4e-4;
    const OM: f64 = 2.0 * std::f64::consts::PI / 100.0;
    const KX: f64 = 2.0 * std::f64::consts::PI / 400.0;
    const OM2: f64 = 2.0 * std::f64::consts::PI / 150.0;

    fn w(&self, x: f64, t: f64) -> f64 {
        Self::A * (Self::OM * t - Self::KX * x).sin()
    }
    fn w_t(&self, x: f64, t: f64) -> f64 {
        Self::A * Self::OM * (Self::OM * t - Self::KX * x).cos()
    }
    fn w_x(&self, x: f64, t: f64) -> f64 {
        -Self::A * Self::KX * (Self::OM * t - Self::KX * x).cos()
    }
    fn v(&self, x: f64, t: f64) -> f64 {
        let l = self.c.length;
        self.c.l * self.w(l, t) + Self::C * (x - l) / l * (Self::OM2 * t).cos()
    }
    fn v_t(&self, x: f64, t: f64) -> f64 {
        let l = self.c.length;
        self.c.l * self.w_t(l, t) - Self::C * Self::OM2 * (x - l) / l * (Self::OM2 * t).sin()
    }
    fn v_x(&self, t: f64) -> f64 {
        Self::C / self.c.length * (Self::OM2 * t).cos()
    }
    fn inflow(&self, t: f64) -> f64 {
        self.c.q_star + self.w(0.0, t) + self.c.h * self.v(0.0, t)
    }
    /// `(eta_W, eta_V)` at `(x, t)`.
    fn forcing(&self, x: f64, t: f64) -> (f64, f64) {
        let c = &self.c;
        (
            self.w_t(x, t) + c.v_star * self.w_x(x, t),
            self.v_t(x, t) - c.v_star * c.h * self.v_x(t) - c.beta(x) * self.w(x, t),
        )
    }
}

/// L1 errors `(W, V)` at `t_end` and the max output error over time.
fn manufactured_errors(c: ModeConstants, n: usize, order: LinearOrder, t_end: f64) -> (f64, f64) {
    let m = Manufactured { c };
    let dx = c.length / n as f64;
    let steps = (t_end / (0.4 * dx / (c.v_star * c.h))).ceil() as usize;
    let dt = t_end / steps as f64;
    let mut p = LinearPlant::new(c, n, dt, order).unwrap();
    let lin = *p.linearization();
    let xs: Vec<f64> = (0..n).map(|i| p.cell_centre(i)).collect();
    let w0: Vec<f64> = xs.iter().map(|&x| m.w(x, 0.0)).collect();
    let v0: Vec<f64> = xs.iter().map(|&x| m.v(x, 0.0)).collect();
    p.set_wv(&w0, &v0).unwrap();
    let mut eq = vec![0.0; n];
    let mut ev = vec![0.0; n];
    let mut out_err = 0.0_f64;
    for _ in 0..steps {
        let tm = p.t() + 0.5 * dt;
        for i in 0..n {
            let (a, b) = m.forcing(xs[i], tm);
            let (fq, fv) = lin.forcing_from_wv(xs[i], a, b);
            eq[i] = fq;
            ev[i] = fv;
        }
        p.step_with_inflow(|t, _| m.inflow(t), Some((&eq, &ev)))
            .unwrap();
        let y_exact = c.q_star + c.c * m.w(c.length, p.t());
        out_err = out_err.max((p.output() - y_exact).abs());
    }
    let t = p.t();
    let ew: f64 = xs
        .iter()
        .zip(p.w())
        .map(|(&x, &w)| (w - m.w(x, t)).abs() * dx)
        .sum();
    let evv: f64 = xs
        .iter()
        .zip(p.v())
        .map(|(&x, &v)| (v - m.v(x, t)).abs() * dx)
        .sum();
    (ew + evv, out_err)
}

#[test]
fn plant_converges_to_manufactured_solution_at_design_order() {
    let c = paper_constants()[1];
    for (order, lo, hi) in [
        (LinearOrder::First, 0.8, 1.25),
        (LinearOrder::Second, 1.7, 2.4),
    ] {
        let errs: Vec<(f64, f64)> = [50, 100, 200, 400, 800]
            .iter()
            .map(|&n| manufactured_errors(c, n, order, 150.0))
            .collect();
        let orders: Vec<f64> = errs.windows(2).map(|e| (e[0].0 / e[1].0).log2()).collect();
        let out_orders: Vec<f64> = errs.windows(2).map(|e| (e[0].1 / e[1].1).log2()).collect();
        println!(
            "{order:?}: L1 errors {errs:?}\n  orders {orders:?}\n  output orders {out_orders:?}"
        );
        let last = *orders.last().unwrap();
        assert!(
            (lo..hi).contains(&last),
            "{order:?}: observed L1 order {last} not in [{lo}, {hi}]"
        );
        let last_out = *out_orders.last().unwrap();
        assert!(
            last_out > lo - 0.3,
            "{order:?}: observed output order {last_out}"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Characteristic function

/// `Delta` written naively (valid away from the removable pole `s = -h/(tau (1+h))`).
fn delta_naive(c: &ModeConstants, k: f64, sign: FeedbackSign, s: Complex64) -> Complex64 {
    let t1 = c.length / c.v_star;
    let t = t1 + c.length / (c.v_star * c.h);
    1.0 + sign.s_k() * k * c.c * (-s * t1).exp() + c.h * c.l * (-s * t).exp()
        - (1.0 - c.l * (-s * t).exp()) / (1.0 + s * c.tau * (1.0 + c.h) / c.h)
}

#[test]
fn characteristic_function_identities() {
    for c in paper_constants() {
        for sign in [FeedbackSign::Negative, FeedbackSign::Paper] {
            for k in [0.0, 0.7, 1.0, 2.5] {
                // Delta(0) = l (1+h) (1 + s_k k).
                let d0 = characteristic(&c, k, sign, Complex64::new(0.0, 0.0));
                let expect = c.l * (1.0 + c.h) * (1.0 + sign.s_k() * k);
                assert!((d0.re - expect).abs() < 1e-14 && d0.im.abs() < 1e-15);
                // Against the naive formula and a finite-difference derivative.
                for s in [
                    Complex64::new(0.003, 0.02),
                    Complex64::new(-0.01, 0.5),
                    Complex64::new(0.0, 3.0),
                ] {
                    let (d, dd) = characteristic_with_derivative(&c, k, sign, s);
                    assert!((d - delta_naive(&c, k, sign, s)).norm() < 1e-13);
                    let hh = 1e-6;
                    let fd = (characteristic(&c, k, sign, s + hh)
                        - characteristic(&c, k, sign, s - hh))
                        / (2.0 * hh);
                    assert!((dd - fd).norm() < 1e-6 * (1.0 + dd.norm()), "{dd} vs {fd}");
                }
                // Removable pole: continuous through s0 (series branch vs naive nearby).
                let s0 = -c.h / (c.tau * (1.0 + c.h));
                let at = characteristic(&c, k, sign, Complex64::new(s0, 0.0));
                // Mean of the naive form at s0 +- i 1e-6 (first-order terms cancel).
                let e = Complex64::new(0.0, 1e-6);
                let near =
                    0.5 * (delta_naive(&c, k, sign, s0 + e) + delta_naive(&c, k, sign, s0 - e));
                assert!(
                    at.is_finite() && (at - near).norm() < 1e-7,
                    "{at} vs {near}"
                );
                let (_, d_at) =
                    characteristic_with_derivative(&c, k, sign, Complex64::new(s0, 0.0));
                let hh = 1e-6;
                let fd = (characteristic(&c, k, sign, Complex64::new(s0 + hh, 0.0))
                    - characteristic(&c, k, sign, Complex64::new(s0 - hh, 0.0)))
                    / (2.0 * hh);
                assert!(
                    (d_at - fd).norm() < 1e-6 * (1.0 + d_at.norm()),
                    "{d_at} vs {fd}"
                );
            }
        }
    }
}

#[test]
fn every_reported_root_is_a_root() {
    let search = RootSearch::default();
    for (i, c) in paper_constants().iter().enumerate() {
        for sign in [FeedbackSign::Negative, FeedbackSign::Paper] {
            for k in [0.0, 0.5, 1.5, PAPER_GAINS[i]] {
                let rs = roots(c, k, sign, &search);
                assert!(rs.len() > 100, "found only {} roots", rs.len());
                for r in &rs {
                    assert!(characteristic(c, k, sign, r.s).norm() < 1e-10);
                    assert!(r.s.im >= 0.0 && r.s.im <= search.omega_max);
                }
                let top = rightmost_root(c, k, sign, &search).unwrap();
                assert!(rs.iter().all(|r| r.s.re <= top.s.re));
                let nb = neutral_abscissa(c, k, sign, &search).unwrap();
                assert!(nb.s.re <= neutral_bound(c, k) + 1e-12);
            }
        }
    }
}

#[test]
fn discrete_spectrum_converges_to_characteristic_roots() {
    let search = RootSearch::default();
    for (i, c) in paper_constants().iter().enumerate() {
        let kc = critical_gain(c, FeedbackSign::Negative).unwrap().unwrap();
        for k in [PAPER_GAINS[i], 0.5 * kc] {
            let exact = rightmost_root(c, k, FeedbackSign::Negative, &search)
                .unwrap()
                .s;
            let mut errs = Vec::new();
            for n in [50, 100, 200, 400] {
                let ev = discrete_spectrum(c, k, FeedbackSign::Negative, n);
                let top = Complex64::new(ev[0].re, ev[0].im.abs());
                errs.push((top - exact).norm());
            }
            let ratios: Vec<f64> = errs.windows(2).map(|e| e[0] / e[1]).collect();
            println!(
                "mode {} k = {k:.4}: exact {exact:.6}, errors {errs:?}, ratios {ratios:?}",
                i + 1
            );
            for r in &ratios {
                assert!(
                    (1.6..2.5).contains(r),
                    "error ratio {r} (expected ~2, first order)"
                );
            }
            assert!(errs[3] < 0.02 * exact.norm());
        }
    }
}

#[test]
fn paper_sign_critical_gain_is_one() {
    let search = RootSearch::default();
    for c in paper_constants() {
        let kc = critical_gain(&c, FeedbackSign::Paper).unwrap().unwrap();
        assert!((kc - 1.0).abs() < 1e-12, "k_crit(paper) = {kc}");
        let r = rightmost_root(&c, 1.5, FeedbackSign::Paper, &search).unwrap();
        assert!(r.s.im == 0.0 && r.s.re > 0.0, "rightmost root {}", r.s);
    }
}

// ---------------------------------------------------------------------------------------------
// Closed-loop simulations against the predicted growth rates

/// Simulates the closed loop `q_in = q* + U(y)` with a smooth bump in `W` as initial state;
/// returns samples `(t, y - q*)` every `every` steps.
fn closed_loop(
    c: ModeConstants,
    k: f64,
    sign: FeedbackSign,
    n: usize,
    t_end: f64,
) -> Vec<(f64, f64)> {
    let dx = c.length / n as f64;
    let dt = 0.45 * dx / (c.v_star * c.h.max(1.0));
    let mut p = LinearPlant::new(c, n, dt, LinearOrder::Second).unwrap();
    let w0: Vec<f64> = (0..n)
        .map(|i| {
            let x = p.cell_centre(i) / c.length;
            1e-3 * (std::f64::consts::PI * x).sin().powi(2)
        })
        .collect();
    p.set_wv(&w0, &vec![0.0; n]).unwrap();
    let q_star = c.q_star;
    let mut out = Vec::new();
    while p.t() < t_end {
        p.step_with_inflow(|_, y| q_star + sign.command(k, y, q_star), None)
            .unwrap();
        out.push((p.t(), p.output() - q_star));
    }
    out
}

/// Least-squares slope of `ln|e|` against `t`.
fn log_slope(pts: &[(f64, f64)]) -> f64 {
    let m = pts.len() as f64;
    let (st, sl) = pts
        .iter()
        .fold((0.0, 0.0), |(a, b), &(t, e)| (a + t, b + e.abs().ln()));
    let (tm, lm) = (st / m, sl / m);
    let (num, den) = pts.iter().fold((0.0, 0.0), |(a, b), &(t, e)| {
        (a + (t - tm) * (e.abs().ln() - lm), b + (t - tm) * (t - tm))
    });
    num / den
}

/// Local maxima of `|e|` in `[t_a, t_b]`.
fn peaks(s: &[(f64, f64)], t_a: f64, t_b: f64) -> Vec<(f64, f64)> {
    s.windows(3)
        .filter(|w| {
            w[1].0 >= t_a
                && w[1].0 <= t_b
                && w[1].1.abs() > w[0].1.abs()
                && w[1].1.abs() >= w[2].1.abs()
        })
        .map(|w| w[1])
        .collect()
}

#[test]
fn paper_sign_simulation_grows_at_the_predicted_rate() {
    let search = RootSearch::default();
    for c in paper_constants() {
        let k = 1.5;
        let r = rightmost_root(&c, k, FeedbackSign::Paper, &search).unwrap();
        let sim = closed_loop(c, k, FeedbackSign::Paper, 200, 2500.0);
        let window: Vec<(f64, f64)> = sim.iter().copied().filter(|&(t, _)| t >= 1000.0).collect();
        // A real dominant root: no sign change of y - q* in the window.
        let positive = window[0].1 > 0.0;
        assert!(window.iter().all(|&(_, e)| (e > 0.0) == positive));
        let rate = log_slope(&window);
        println!(
            "paper sign, mode k = {k}: predicted {:.6e}, simulated {rate:.6e}",
            r.s.re
        );
        assert!(
            (rate - r.s.re).abs() < 0.1 * r.s.re,
            "simulated growth {rate}, predicted {}",
            r.s.re
        );
    }
}

#[test]
fn negative_sign_simulation_decays_below_and_grows_above_critical_gain() {
    // Second order, n = 200 (dx = 5 m): the dominant root (period 330-490 s) is resolved by
    // hundreds of cells per wavelength. The envelope is fitted on the peaks of |y - q*| after
    // the faster modes have died out (t in [2000, 6000] s).
    let search = RootSearch::default();
    for (i, c) in paper_constants().iter().enumerate() {
        let kc = critical_gain(c, FeedbackSign::Negative).unwrap().unwrap();
        for f in [0.8, 1.2] {
            let k = f * kc;
            let r = rightmost_root(c, k, FeedbackSign::Negative, &search).unwrap();
            let sim = closed_loop(*c, k, FeedbackSign::Negative, 200, 6000.0);
            let pk = peaks(&sim, 2000.0, 6000.0);
            assert!(pk.len() >= 10, "only {} peaks", pk.len());
            let rate = log_slope(&pk);
            println!(
                "mode {} k = {k:.4} ({f} k_crit): predicted {:.6e} (omega {:.5}), simulated {rate:.6e}",
                i + 1,
                r.s.re,
                r.s.im
            );
            assert_eq!(rate > 0.0, f > 1.0);
            assert!(
                (rate - r.s.re).abs() < 0.2 * r.s.re.abs(),
                "simulated {rate}, predicted {}",
                r.s.re
            );
        }
    }
}

#[test]
fn mode_summaries() {
    let seg = paper_segment();
    for (i, m) in paper_modes().iter().enumerate() {
        let s = mode_stability(&seg, m, PAPER_GAINS[i], PAPER_VF_UNCERTAINTY).unwrap();
        println!("{s:?}");
        let kp = s.k_crit_paper.unwrap();
        assert!((kp - 1.0).abs() < 1e-6);
        for k in s.k_crit_paper_vf {
            assert!((k.unwrap() - 1.0).abs() < 1e-6);
        }
        let kn = s.k_crit_negative.unwrap();
        assert_eq!(s.stable_negative, PAPER_GAINS[i] < kn);
        // A faster mode (larger v_f) tolerates a smaller gain.
        let [km, kp2] = s.k_crit_negative_vf.map(Option::unwrap);
        assert!(km > kn && kn > kp2, "{km} {kn} {kp2}");
    }
}

//! The nonlinear ARZ plant against its linearization and the closed-loop characteristic roots.
//!
//! Independent truths: the linear plant (a different scheme on the `(W, V)` variables) for the
//! odd part of the small-signal response, the `eps^2` scaling for its even part, and the
//! rightmost roots of the characteristic equation for the growth rates of the nonlinear closed
//! loop `q_in = q* + U(y)` (one-step delay: `U` from `y` at the start of the step).

use rampguard_model::samples::{paper_modes, paper_segment};
use rampguard_model::stability::{critical_gain, rightmost_root};
use rampguard_model::{
    ArzPlant, FeedbackSign, FundamentalDiagram, Grid, LinearOrder, LinearPlant, ModeConstants,
    Order, RootSearch, Segment, StepSettings,
};
use std::f64::consts::PI;

fn mode(i: usize) -> (Segment, FundamentalDiagram, ModeConstants) {
    let seg = paper_segment();
    let m = &paper_modes()[i];
    (seg, m.diagram(&seg, 0.0), m.constants(&seg, 0.0).unwrap())
}

fn settings() -> StepSettings {
    StepSettings {
        order: Order::Second,
        ..StepSettings::default()
    }
}

/// Nonlinear plant of mode `i` on `n` cells, second order, `dt` from CFL 0.9 and a speed bound,
/// initial state `q = q* (1 + a sin 2 pi x/L)`, `v = v* (1 + b cos 2 pi x/L)`.
fn plant(i: usize, n: usize, speed_bound: f64, a: f64, b: f64) -> (ArzPlant, ModeConstants) {
    let (seg, fd, c) = mode(i);
    let grid = Grid::with_cells(seg.length, n);
    let s = settings();
    let dt = s.dt_for(grid.dx, speed_bound, 1.0);
    let mut p = ArzPlant::new(&seg, fd, c.rho_star, grid, s, dt).unwrap();
    let (q, v) = profiles(&c, &grid.centres(), a, b);
    p.set_flux_velocity(&q, &v).unwrap();
    (p, c)
}

fn profiles(c: &ModeConstants, x: &[f64], a: f64, b: f64) -> (Vec<f64>, Vec<f64>) {
    let k = 2.0 * PI / c.length;
    let q = x
        .iter()
        .map(|&x| c.q_star * (1.0 + a * (k * x).sin()))
        .collect();
    let v = x
        .iter()
        .map(|&x| c.v_star * (1.0 + b * (k * x).cos()))
        .collect();
    (q, v)
}

/// Open loop (`q_in = q*`): `y(t_n) - q*` after each step.
fn open_loop_nonlinear(n: usize, eps: f64, t_end: f64) -> (Vec<f64>, f64) {
    let (mut p, c) = plant(1, n, 35.0, eps, eps);
    let steps = (t_end / p.dt()).round() as usize;
    let mut out = Vec::with_capacity(steps);
    for _ in 0..steps {
        p.step(c.q_star, None).unwrap();
        out.push(p.outflow() - c.q_star);
    }
    assert_eq!(p.fallback_steps(), 0);
    (out, p.dt())
}

/// Linear plant (second order) from the same initial state, same `dt`: `(y - q*)/eps`.
fn open_loop_linear(n: usize, eps: f64, dt: f64, steps: usize) -> Vec<f64> {
    let (_, _, c) = mode(1);
    let mut p = LinearPlant::new(c, n, dt, LinearOrder::Second).unwrap();
    let x: Vec<f64> = (0..n).map(|i| p.cell_centre(i)).collect();
    let (q, v) = profiles(&c, &x, eps, eps);
    p.set_from_primitive(&q, &v).unwrap();
    (0..steps)
        .map(|_| {
            p.step(c.q_star, None).unwrap();
            (p.output() - c.q_star) / eps
        })
        .collect()
}

fn max_abs(v: impl IntoIterator<Item = f64>) -> f64 {
    v.into_iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// `(max |odd - linear| / max |linear|, max |even|)` at `eps`.
fn odd_even(n: usize, eps: f64, t_end: f64) -> (f64, f64) {
    let (yp, dt) = open_loop_nonlinear(n, eps, t_end);
    let (ym, _) = open_loop_nonlinear(n, -eps, t_end);
    let lin = open_loop_linear(n, eps, dt, yp.len());
    let odd = yp.iter().zip(&ym).map(|(a, b)| (a - b) / (2.0 * eps));
    let err = max_abs(odd.zip(&lin).map(|(o, l)| o - l));
    let even = max_abs(yp.iter().zip(&ym).map(|(a, b)| 0.5 * (a + b)));
    (err / max_abs(lin.iter().copied()), even)
}

#[test]
fn odd_part_matches_linear_plant_and_even_part_is_quadratic() {
    let e = 0.01;
    let t_end = 300.0;
    let (err400, even_e) = odd_even(400, e, t_end);
    let (err400_half, even_half) = odd_even(400, 0.5 * e, t_end);
    let (err800, _) = odd_even(800, e, t_end);
    let ratio = even_e / even_half;
    println!(
        "odd part vs linear plant (relative max error): n=400 eps=e {err400:.4e}, \
         eps=e/2 {err400_half:.4e}, n=800 eps=e {err800:.4e}; even part max {even_e:.4e} \
         (eps=e), {even_half:.4e} (eps=e/2), ratio {ratio:.4}"
    );
    assert!(
        err400.max(err400_half) < 0.04,
        "odd-part error {err400}, {err400_half} at n = 400"
    );
    assert!(
        err800 < err400,
        "odd-part error does not drop: {err400} -> {err800}"
    );
    assert!((3.5..4.5).contains(&ratio), "even-part ratio {ratio}");
}

// ---------------------------------------------------------------------------------------------
// Closed loop

/// Nonlinear closed loop `q_in = q* + U(y)`, `U` from `y` at the start of the step; returns
/// samples `(t, y - q*)` until `t_end` or until `|y - q*| > stop`.
fn closed_loop(
    i: usize,
    k: f64,
    sign: FeedbackSign,
    n: usize,
    amp: f64,
    t_end: f64,
    stop: f64,
) -> Vec<(f64, f64)> {
    let (mut p, c) = plant(i, n, 20.0, amp, amp);
    let mut out = Vec::new();
    while p.time() < t_end {
        let y = p.outflow();
        let e = y - c.q_star;
        if e.abs() > stop {
            break;
        }
        out.push((p.time(), e));
        p.step(c.q_star + sign.command(k, y, c.q_star), None)
            .unwrap();
    }
    assert_eq!(p.fallback_steps(), 0);
    out
}

/// The linear plant's closed loop on the same grid (no delay), as the discrete reference.
fn closed_loop_linear(
    i: usize,
    k: f64,
    sign: FeedbackSign,
    n: usize,
    amp: f64,
    t_end: f64,
) -> Vec<(f64, f64)> {
    let (_, _, c) = mode(i);
    let dx = c.length / n as f64;
    let dt = 0.45 * dx / (c.v_star * c.h.max(1.0));
    let mut p = LinearPlant::new(c, n, dt, LinearOrder::Second).unwrap();
    let x: Vec<f64> = (0..n).map(|i| p.cell_centre(i)).collect();
    let (q, v) = profiles(&c, &x, amp, amp);
    p.set_from_primitive(&q, &v).unwrap();
    let q_star = c.q_star;
    let mut out = Vec::new();
    while p.t() < t_end {
        out.push((p.t(), p.output() - q_star));
        p.step_with_inflow(|_, y| q_star + sign.command(k, y, q_star), None)
            .unwrap();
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

/// The maximum of `|e|` on each lobe (run of one sign) lying entirely in `[t_a, end]` and
/// lasting at least `min_len` (drops sign flickers near the zero crossings).
fn lobe_peaks(s: &[(f64, f64)], t_a: f64, min_len: f64) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut start = 0;
    for j in 1..=s.len() {
        let end_of_lobe = j == s.len() || (s[j].1 > 0.0) != (s[start].1 > 0.0);
        if !end_of_lobe {
            continue;
        }
        // only complete lobes: bounded by sign changes on both sides
        if start > 0 && j < s.len() && s[start].0 >= t_a && s[j - 1].0 - s[start].0 >= min_len {
            let pk = s[start..j]
                .iter()
                .copied()
                .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
                .unwrap();
            out.push(pk);
        }
        start = j;
    }
    out
}

#[test]
fn nonlinear_closed_loop_rates_match_the_characteristic_root() {
    // n = 200 second order (dx = 5 m), dt = 0.9 dx / 20 m/s = 0.225 s. The envelope of
    // |y - q*| is fitted on lobe maxima after the faster roots have died out (t >= 2000 s);
    // the growing case stops before |y - q*| reaches 2% of q*.
    let search = RootSearch::default();
    let n = 200;
    let t_end = 6000.0;
    for i in 0..3 {
        let (_, _, c) = mode(i);
        let kc = critical_gain(&c, FeedbackSign::Negative).unwrap().unwrap();
        for (f, amp) in [(0.8, 5e-3), (1.2, 2e-5)] {
            let k = f * kc;
            let r = rightmost_root(&c, k, FeedbackSign::Negative, &search)
                .unwrap()
                .s;
            let min_len = 0.25 * PI / r.im;
            let sim = closed_loop(i, k, FeedbackSign::Negative, n, amp, t_end, 0.02 * c.q_star);
            let t_stop = sim.last().unwrap().0;
            let pk = lobe_peaks(&sim, 2000.0, min_len);
            let lin = closed_loop_linear(i, k, FeedbackSign::Negative, n, amp, t_stop);
            let pk_lin = lobe_peaks(&lin, 2000.0, min_len);
            assert!(pk.len() >= 8, "only {} peaks (t_stop {t_stop})", pk.len());
            let rate = log_slope(&pk);
            let rate_lin = log_slope(&pk_lin);
            let amp_max = max_abs(sim.iter().map(|s| s.1)) / c.q_star;
            println!(
                "mode {} k = {k:.4} ({f} k_crit = {kc:.4}): root {:.5e} (omega {:.5}), \
                 nonlinear {rate:.5e}, linear plant n={n} {rate_lin:.5e}, {} peaks in \
                 [2000, {t_stop:.0}] s, max |y-q*|/q* {amp_max:.2e}",
                i + 1,
                r.re,
                r.im,
                pk.len()
            );
            assert_eq!(rate > 0.0, f > 1.0, "rate {rate}");
            // discrete vs continuous (same grid, linear scheme): well inside the tolerance
            assert!(
                (rate_lin - r.re).abs() < 0.1 * r.re.abs(),
                "linear plant {rate_lin} vs root {}",
                r.re
            );
            assert!(
                (rate - r.re).abs() < 0.2 * r.re.abs(),
                "nonlinear {rate} vs root {}",
                r.re
            );
        }
    }
}

#[test]
fn paper_sign_nonlinear_growth_matches_real_root() {
    // U = +k (y - q*): k_crit = 1. k = 1.5 grows at the real rightmost root's rate; k = 0.8
    // decays.
    let search = RootSearch::default();
    let n = 200;
    for i in 0..3 {
        let (_, _, c) = mode(i);
        for (k, amp) in [(1.5, 1e-4), (0.8, 5e-3)] {
            let r = rightmost_root(&c, k, FeedbackSign::Paper, &search)
                .unwrap()
                .s;
            let sim = closed_loop(i, k, FeedbackSign::Paper, n, amp, 2500.0, 0.02 * c.q_star);
            let t_stop = sim.last().unwrap().0;
            let window: Vec<(f64, f64)> =
                sim.iter().copied().filter(|&(t, _)| t >= 1000.0).collect();
            assert!(window.len() > 1000, "window too short (t_stop {t_stop})");
            let rate = log_slope(&window);
            let positive = window[0].1 > 0.0;
            let one_sign = window.iter().all(|&(_, e)| (e > 0.0) == positive);
            let (e0, e1) = (window[0].1.abs(), window.last().unwrap().1.abs());
            println!(
                "paper sign mode {} k = {k}: root {:.5e} + {:.5}i, nonlinear {rate:.5e} on \
                 [1000, {t_stop:.0}] s, one sign {one_sign}, |e| {e0:.3e} -> {e1:.3e}",
                i + 1,
                r.re,
                r.im
            );
            if k > 1.0 {
                assert!(r.im == 0.0 && r.re > 0.0, "root {r}");
                assert!(one_sign, "a real dominant root: no sign change");
                assert!(
                    (rate - r.re).abs() < 0.2 * r.re,
                    "nonlinear {rate} vs root {}",
                    r.re
                );
            } else {
                assert!(r.re < 0.0, "root {r}");
                assert!(e1 < 0.5 * e0 && rate < 0.0, "no decay: {e0} -> {e1}");
            }
        }
    }
}

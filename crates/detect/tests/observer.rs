//! Observers against independent truths: the kernel equations, the finite-time convergence of the
//! matched error system (L/v* + L/(v* h)), the linear plant as the truth.

use rampguard_detect::{
    DetectorBank, GainKind, Kernels, ModeObserver, ObserverInput, ObserverSettings,
    kernel_residuals,
};
use rampguard_model::Order;
use rampguard_model::samples::{paper_modes, paper_segment};
use rampguard_model::{LinearOrder, LinearPlant, ModeConstants};
use std::f64::consts::PI;

fn consts() -> Vec<ModeConstants> {
    let seg = paper_segment();
    paper_modes()
        .iter()
        .map(|m| m.constants(&seg, 0.0).unwrap())
        .collect()
}

/// The bank of the three paper modes (ids 1-3), `lambda = 0`.
fn paper_bank(gains: GainKind, dx: f64, order: Order, dt: f64) -> DetectorBank {
    let modes: Vec<(u32, ModeConstants)> = consts()
        .iter()
        .enumerate()
        .map(|(i, c)| (i as u32 + 1, *c))
        .collect();
    let settings = ObserverSettings {
        gains,
        lambda: 0.0,
        dx,
        order,
    };
    DetectorBank::new(&modes, settings, dt).unwrap()
}

#[test]
fn derived_kernels_solve_the_kernel_equations_and_the_paper_kernels_do_not() {
    for c in consts() {
        let derived = Kernels::new(GainKind::Derived, c);
        let paper = Kernels::new(GainKind::Paper, c);
        let mut worst_derived: f64 = 0.0;
        let mut worst_paper: f64 = 0.0;
        let scale = c.h / (c.tau * c.gamma * c.p_star) / c.length; // size of R_x-type terms
        for &(x, z) in &[(100.0, 400.0), (250.0, 900.0), (10.0, 20.0), (600.0, 700.0)] {
            for r in kernel_residuals(&derived, &c, x, z, 1e-3) {
                worst_derived = worst_derived.max(r.abs());
            }
            for r in kernel_residuals(&paper, &c, x, z, 1e-3) {
                worst_paper = worst_paper.max(r.abs());
            }
        }
        eprintln!(
            "v* = {}: derived residual {worst_derived:e}, paper residual {worst_paper:e}",
            c.v_star
        );
        assert!(
            worst_derived < 1e-9 * scale.max(1e-6) + 1e-12,
            "derived kernels: {worst_derived:e}"
        );
        assert!(
            worst_paper > 1e3 * (worst_derived + 1e-15),
            "paper kernels unexpectedly solve the equations"
        );
    }
}

/// Runs the linear plant of `plant_mode` (0-based) and the observers; returns (t, zeta per mode).
fn run_linear(plant_mode: usize, kind: GainKind, dx: f64, t_end: f64) -> (Vec<f64>, Vec<Vec<f64>>) {
    run_linear_at(plant_mode, kind, dx, t_end, Order::Second)
}

fn run_linear_at(
    plant_mode: usize,
    kind: GainKind,
    dx: f64,
    t_end: f64,
    order: Order,
) -> (Vec<f64>, Vec<Vec<f64>>) {
    let cs = consts();
    let c = cs[plant_mode];
    let n = (1000.0 / dx).round() as usize;
    let dt = 0.45 * dx / (c.v_star * c.h).max(16.0); // CFL <= 0.5 for the linear plant's MUSCL
    let plant_order = match order {
        Order::First => LinearOrder::First,
        Order::Second => LinearOrder::Second,
    };
    let mut plant = LinearPlant::new(c, n, dt, plant_order).unwrap();
    let x: Vec<f64> = (0..n).map(|i| (i as f64 + 0.5) * dx).collect();
    let q: Vec<f64> = x
        .iter()
        .map(|x| c.q_star * (1.0 + 0.02 * (2.0 * PI * x / 1000.0).sin()))
        .collect();
    let v: Vec<f64> = x
        .iter()
        .map(|x| c.v_star * (1.0 + 0.02 * (2.0 * PI * x / 1000.0).cos()))
        .collect();
    plant.set_from_primitive(&q, &v).unwrap();
    let mut bank = paper_bank(kind, dx, order, dt);
    let k = 1.0;
    let (mut ts, mut zs) = (Vec::new(), vec![Vec::new(); 3]);
    while plant.t() < t_end {
        let t = plant.t();
        let y = plant.output();
        let q_s = c.q_star * (1.0 + 0.05 * (2.0 * PI * t / 300.0).sin());
        let u = -k * (y - c.q_star);
        let s = bank
            .step(&ObserverInput {
                y_meas: y,
                q_s,
                u_nominal: u,
            })
            .unwrap();
        ts.push(t);
        for (z, &zeta) in zs.iter_mut().zip(&s.zeta) {
            z.push(zeta);
        }
        plant.step(q_s + u, None).unwrap();
    }
    (ts, zs)
}

fn max_abs_after(ts: &[f64], z: &[f64], t0: f64) -> f64 {
    ts.iter()
        .zip(z)
        .filter(|(t, _)| **t >= t0)
        .map(|(_, z)| z.abs())
        .fold(0.0, f64::max)
}

#[test]
fn matched_observer_converges_in_finite_time_and_shrinks_under_refinement() {
    for plant_mode in 0..3 {
        let c = consts()[plant_mode];
        let t_settle = c.round_trip_time();
        let mut prev = f64::INFINITY;
        for dx in [5.0, 2.5, 1.25] {
            let (ts, zs) = run_linear(plant_mode, GainKind::Derived, dx, 1.6 * t_settle);
            let z = &zs[plant_mode];
            let z0 = z.iter().take(20).map(|z| z.abs()).fold(0.0, f64::max);
            let late = max_abs_after(&ts, z, 1.1 * t_settle);
            let ratio = late / z0;
            eprintln!(
                "mode {}: dx {dx}: max|zeta| after 1.1 T = {late:e} ({ratio:e} of initial {z0:e}), T = {t_settle:.1} s",
                plant_mode + 1
            );
            // the bound holds on the case-study grid and finer; at 5 m the O(dx^2) mismatch between
            // the plant's and the observer's discretizations is above it
            if dx <= 2.5 {
                assert!(
                    ratio <= 1e-3,
                    "mode {}: dx {dx}: late/initial {ratio:e}",
                    plant_mode + 1
                );
            }
            assert!(late < prev, "no improvement under refinement");
            prev = late;
        }
    }
}

/// First-order observers on the first-order linear plant: the matched error decays (finite-time
/// convergence blurred by the upwind scheme's diffusion) and shrinks under refinement.
#[test]
fn first_order_matched_observer_converges_and_shrinks_under_refinement() {
    for plant_mode in 0..3 {
        let c = consts()[plant_mode];
        let t_settle = c.round_trip_time();
        let mut prev = f64::INFINITY;
        for dx in [10.0, 5.0, 2.5] {
            let (ts, zs) = run_linear_at(
                plant_mode,
                GainKind::Derived,
                dx,
                1.6 * t_settle,
                Order::First,
            );
            let z = &zs[plant_mode];
            let z0 = z.iter().take(20).map(|z| z.abs()).fold(0.0, f64::max);
            let late = max_abs_after(&ts, z, 1.1 * t_settle);
            let ratio = late / z0;
            eprintln!(
                "first order, mode {}: dx {dx}: max|zeta| after 1.1 T = {late:e} ({ratio:e} of initial)",
                plant_mode + 1
            );
            assert!(ratio <= 5e-3, "mode {}: dx {dx}: {ratio:e}", plant_mode + 1);
            assert!(late < prev, "no improvement under refinement");
            prev = late;
        }
    }
}

#[test]
fn without_injection_or_with_the_paper_gains_the_error_does_not_vanish_in_finite_time() {
    let c = consts()[1];
    let t_settle = c.round_trip_time();
    let (ts, zd) = run_linear(1, GainKind::Derived, 5.0, 1.6 * t_settle);
    let (_, zp) = run_linear(1, GainKind::Paper, 5.0, 1.6 * t_settle);
    let (_, zn) = run_linear(1, GainKind::None, 5.0, 1.6 * t_settle);
    let d = max_abs_after(&ts, &zd[1], 1.1 * t_settle);
    let p = max_abs_after(&ts, &zp[1], 1.1 * t_settle);
    let n = max_abs_after(&ts, &zn[1], 1.1 * t_settle);
    eprintln!("max|zeta_2| after 1.1 T: derived {d:e}, paper {p:e}, none {n:e}");
    assert!(
        p > 10.0 * d,
        "paper gains as good as derived: {p:e} vs {d:e}"
    );
    assert!(
        n > 10.0 * d,
        "no injection as good as derived: {n:e} vs {d:e}"
    );
}

#[test]
fn mismatched_observers_do_not_converge_and_the_bank_picks_the_matched_mode() {
    for plant_mode in 0..3 {
        let c = consts()[plant_mode];
        let t_settle = c.round_trip_time();
        let (ts, zs) = run_linear(plant_mode, GainKind::Derived, 5.0, 1.6 * t_settle);
        let matched = max_abs_after(&ts, &zs[plant_mode], 1.1 * t_settle);
        for (j, zj) in zs.iter().enumerate() {
            if j == plant_mode {
                continue;
            }
            let late: Vec<f64> = ts
                .iter()
                .zip(zj)
                .filter(|(t, _)| **t >= 1.1 * t_settle)
                .map(|(_, z)| *z)
                .collect();
            let rms = (late.iter().map(|z| z * z).sum::<f64>() / late.len() as f64).sqrt();
            eprintln!(
                "plant mode {}: observer {} rms zeta late = {rms:e} (matched max {matched:e})",
                plant_mode + 1,
                j + 1
            );
            assert!(
                rms > 30.0 * matched,
                "mismatched observer {} converged",
                j + 1
            );
        }
        // the bank's residual is the matched observer's (a mismatched zeta may cross zero)
        let late_best: Vec<usize> = (0..ts.len())
            .filter(|&i| ts[i] >= 1.1 * t_settle)
            .map(|i| {
                (0..3)
                    .min_by(|&a, &b| zs[a][i].abs().total_cmp(&zs[b][i].abs()))
                    .unwrap()
            })
            .collect();
        let share =
            late_best.iter().filter(|&&b| b == plant_mode).count() as f64 / late_best.len() as f64;
        eprintln!(
            "plant mode {}: bank picks the matched observer in {:.1} % of late samples",
            plant_mode + 1,
            100.0 * share
        );
        assert!(share >= 0.95, "matched observer chosen in only {share}");
    }
}

#[test]
fn bank_reports_min_abs_zeta_and_its_mode() {
    let mut bank = paper_bank(GainKind::Derived, 10.0, Order::Second, 0.2);
    // observers start at zero: zeta_j = y - q*_j; y = 0.83 is closest to q*_2 = 0.84
    let s = bank
        .step(&ObserverInput {
            y_meas: 0.83,
            q_s: 0.84,
            u_nominal: 0.0,
        })
        .unwrap();
    assert!((s.zeta[0] - (0.83 - 0.72)).abs() < 1e-12);
    assert!((s.zeta[1] - (0.83 - 0.84)).abs() < 1e-12);
    assert!((s.r - 0.01).abs() < 1e-12);
    assert_eq!(s.best, 2);
}

#[test]
fn observer_refuses_a_step_beyond_its_cfl_limit() {
    let c = consts()[2]; // v* h = 16 m/s
    let err = ModeObserver::new(3, c, &settings(1.0, Order::Second), 0.1).unwrap_err();
    assert!(err.to_string().contains("Courant"), "{err}");
}

#[test]
fn observer_refuses_a_mode_that_is_not_congested() {
    // rho* = 0.01: free flow, h = (gamma p* - v*)/v* < 0 (V would travel downstream)
    let seg = paper_segment();
    let mut m = paper_modes()[2].clone();
    m.rho_star = 0.01;
    let c = m.constants(&seg, 0.0).unwrap();
    assert!(c.h < 0.0);
    let err = ModeObserver::new(3, c, &settings(10.0, Order::First), 0.1).unwrap_err();
    assert!(err.to_string().contains("not congested"), "{err}");
}

fn settings(dx: f64, order: Order) -> ObserverSettings {
    ObserverSettings {
        gains: GainKind::Derived,
        lambda: 0.0,
        dx,
        order,
    }
}

/// A sample period beyond the CFL limit: `sampled` takes m internal steps with y interpolated
/// linearly, which must equal `new` at `dt/m` fed the interpolated samples (same arithmetic).
#[test]
fn sampled_observer_equals_internal_steps_fed_interpolated_samples() {
    for order in [Order::First, Order::Second] {
        let c = consts()[2]; // v* h = 16 m/s: at dx 10 m, 1.5 s is Courant 2.4 -> 3 steps
        let (dx, big) = (10.0, 1.5);
        let mut s = ModeObserver::sampled(3, c, &settings(dx, order), big).unwrap();
        assert_eq!(s.substeps(), 3);
        let mut f = ModeObserver::new(3, c, &settings(dx, order), big / 3.0).unwrap();
        let y = |t: f64| c.q_star * (1.0 + 0.05 * (t / 40.0).sin());
        let input = |t: f64, y: f64| ObserverInput {
            y_meas: y,
            q_s: c.q_star * (1.0 + 0.03 * (t / 70.0).cos()),
            u_nominal: -0.5 * (y - c.q_star),
        };
        for k in 0..200 {
            let t = k as f64 * big;
            if k > 0 {
                // the fine observer gets the interpolated samples in between, with the inflow of
                // the previous sample (the one the sampled observer holds)
                let tp = t - big;
                let (y0, y1) = (y(tp), y(t));
                for j in 1..3 {
                    let mut inp = input(tp, y0);
                    inp.y_meas = y0 + (y1 - y0) * (j as f64 / 3.0);
                    f.step(&inp).unwrap();
                }
            }
            let zs = s.step(&input(t, y(t))).unwrap();
            let zf = f.step(&input(t, y(t))).unwrap();
            assert!((zs - zf).abs() < 1e-12, "{order:?}: step {k}: {zs} vs {zf}");
        }
        let e: f64 = s
            .w()
            .iter()
            .zip(f.w())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(e < 1e-12, "{order:?}: states differ by {e}");
    }
}

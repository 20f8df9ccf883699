//! Each measured index against a time-domain simulation of the same discretized system.

use num_complex::Complex64;
use rampguard_design::{ErrorSystem, measure};
use rampguard_detect::GainKind;
use rampguard_model::samples::{paper_modes, paper_segment};

const DX: f64 = 20.0;

fn consts(i: usize) -> rampguard_model::ModeConstants {
    paper_modes()[i].constants(&paper_segment(), 0.0).unwrap()
}

#[test]
fn dc_attack_gain_tends_to_c_and_matches_simulation() {
    for i in 0..3 {
        let c = consts(i);
        let ind = measure(i as u32 + 1, &c, GainKind::Derived, 0.0, DX);
        let rel = (ind.dc_attack_gain - c.c).abs() / c.c;
        assert!(
            rel < 0.02,
            "mode {i}: dc {} vs c {}",
            ind.dc_attack_gain,
            c.c
        );
        // finer grid: closer to c
        let fine = measure(i as u32 + 1, &c, GainKind::Derived, 0.0, DX / 2.0);
        assert!((fine.dc_attack_gain - c.c).abs() <= (ind.dc_attack_gain - c.c).abs() + 1e-12);
        // simulation: constant delta = 1
        let sys = ErrorSystem::new(&c, GainKind::Derived, 0.0, DX);
        let f: Vec<f64> = sys.b_delta.iter().copied().collect();
        let mut last = 0.0;
        sys.simulate_constant(
            &vec![0.0; 2 * sys.n],
            &f,
            8.0 * c.round_trip_time(),
            |_, x| {
                last = c.c * x[sys.n - 1];
            },
        );
        assert!(
            (last - ind.dc_attack_gain).abs() < 0.01 * ind.dc_attack_gain,
            "sim {last} vs {}",
            ind.dc_attack_gain
        );
    }
}

#[test]
fn dc_gain_with_nonzero_lambda() {
    let c = consts(1);
    let lam = 0.3;
    let ind = measure(2, &c, GainKind::Derived, lam, 10.0);
    let exp = c.c / (1.0 + c.h * lam);
    assert!(
        (ind.dc_attack_gain - exp).abs() < 0.02 * exp,
        "{} vs {exp}",
        ind.dc_attack_gain
    );
}

#[test]
fn sensitivity_index_matches_simulation() {
    for i in 0..3 {
        let c = consts(i);
        let ind = measure(i as u32 + 1, &c, GainKind::Derived, 0.0, DX);
        let sys = ErrorSystem::new(&c, GainKind::Derived, 0.0, DX);
        let w = ind.sensitivity_omega;
        assert!(w >= 2.0 * std::f64::consts::PI / 600.0 - 1e-12);
        assert!(w <= 2.0 * std::f64::consts::PI * c.v_star / c.length + 1e-12);
        let g = sys.g_delta(w).norm();
        assert!((g - ind.sensitivity_index).abs() < 1e-9 * g.max(1e-12));
        let b: Vec<Complex64> = sys
            .b_delta
            .iter()
            .map(|&x| Complex64::new(x, 0.0))
            .collect();
        let amp = sys.simulate_amplitude(&b, w, 6.0 * c.round_trip_time(), 3.0);
        assert!(
            (amp - g).abs() < 0.03 * g,
            "mode {i}: simulated amplitude {amp} vs |G_delta| {g} at w = {w}"
        );
        // it is the minimum of the sweep band: a few probes are not below it
        for k in 0..=10 {
            let wl = 2.0 * std::f64::consts::PI / 600.0;
            let wh = 2.0 * std::f64::consts::PI * c.v_star / c.length;
            let wp = wl * (wh / wl).powf(k as f64 / 10.0);
            assert!(sys.g_delta(wp).norm() >= ind.sensitivity_index * (1.0 - 1e-6));
        }
    }
}

#[test]
fn robustness_gain_matches_simulation() {
    for i in 0..3 {
        let c = consts(i);
        let ind = measure(i as u32 + 1, &c, GainKind::Derived, 0.0, DX);
        let sys = ErrorSystem::new(&c, GainKind::Derived, 0.0, DX);
        let w = ind.robustness_peak_omega;
        assert!(w > 0.0, "peak at DC: {ind:?}");
        let u = sys.g_eta_direction(w);
        let s = sys.eta_scale();
        let b: Vec<Complex64> = u.iter().map(|z| z.conj() * s).collect();
        let amp = sys.simulate_amplitude(&b, w, 6.0 * c.round_trip_time(), 3.0);
        let g = ind.robustness_gain;
        assert!(
            (amp - g).abs() < 0.03 * g,
            "mode {i}: sim {amp} vs H-inf {g} at w = {w}"
        );
        // the peak is a maximum: neighbours are not larger
        for f in [0.5, 0.9, 1.1, 2.0] {
            assert!(sys.g_eta_norm(w * f) <= g * (1.0 + 1e-6));
        }
    }
}

#[test]
fn discrete_abscissa_matches_free_decay() {
    for i in 0..3 {
        let c = consts(i);
        let sys = ErrorSystem::new(&c, GainKind::Derived, 0.0, DX);
        let sigma = sys.discrete_abscissa();
        assert!(sigma < 0.0, "mode {i}: {sigma}");
        let m = 2 * sys.n;
        let x0: Vec<f64> = (0..m)
            .map(|k| ((k * 7919) % 13) as f64 / 13.0 - 0.4)
            .collect();
        let t1 = 10.0 * c.round_trip_time();
        let t2 = 20.0 * c.round_trip_time();
        let win = c.round_trip_time();
        let (mut n1, mut n2) = (0.0f64, 0.0f64);
        sys.simulate_constant(&x0, &vec![0.0; m], t2 + win, |t, x| {
            let nn = x.iter().map(|v| v * v).sum::<f64>().sqrt();
            if t >= t1 && t < t1 + win {
                n1 = n1.max(nn);
            }
            if t >= t2 {
                n2 = n2.max(nn);
            }
        });
        let rate = (n2 / n1).ln() / (t2 - t1);
        assert!(
            (rate - sigma).abs() < 0.1 * sigma.abs(),
            "mode {i}: decay rate {rate} vs abscissa {sigma}"
        );
    }
}

#[test]
fn settling_time_is_the_round_trip_and_the_error_is_small_after_it() {
    for i in 0..3 {
        let c = consts(i);
        let ind = measure(i as u32 + 1, &c, GainKind::Derived, 0.0, 10.0);
        let t = c.length / c.v_star + c.length / (c.v_star * c.h);
        assert!((ind.settling_time_s - t).abs() < 1e-9);
        let sys = ErrorSystem::new(&c, GainKind::Derived, 0.0, 10.0);
        let m = 2 * sys.n;
        let x0: Vec<f64> = (0..m).map(|k| if k < sys.n { 1.0 } else { 0.5 }).collect();
        let n0 = x0.iter().map(|v| v * v).sum::<f64>().sqrt();
        let mut at = Vec::new();
        sys.simulate_constant(&x0, &vec![0.0; m], 2.0 * t, |tt, x| {
            at.push((tt, x.iter().map(|v| v * v).sum::<f64>().sqrt()));
        });
        let after = at
            .iter()
            .filter(|(tt, _)| *tt >= 1.5 * t)
            .map(|p| p.1)
            .fold(0.0, f64::max);
        eprintln!("mode {i}: |x(1.5 T..2T)|/|x0| = {}", after / n0);
        assert!(after < 0.1 * n0, "mode {i}: {after} vs {n0}");
    }
}

#[test]
fn discrete_abscissa_is_a_grid_property() {
    // The continuous matched error system with lambda = 0 is nilpotent (finite settling time):
    // its spectrum is empty, so the discrete abscissa must move left as the grid is refined.
    for i in 0..3 {
        let c = consts(i);
        let s: Vec<f64> = [40.0, 20.0, 10.0]
            .iter()
            .map(|&dx| ErrorSystem::new(&c, GainKind::Derived, 0.0, dx).discrete_abscissa())
            .collect();
        eprintln!("mode {i}: abscissa at dx = 40, 20, 10: {s:?}");
        assert!(s[0] > s[1] && s[1] > s[2], "{s:?}");
    }
}

//! The demand-supply (Lebacque) inlet against independent truths: the exact Riemann solver's
//! flux at x = 0 (the Godunov flux of an upstream state with invariant w = v_f), a supply
//! computed by hand, the balance law with the queue acting, the free-flow equilibrium inflow
//! state, and the same state at the same demand after a ramp up and down (no hysteresis).

use rampguard_model::riemann::{RiemannSolution, State};
use rampguard_model::samples::{paper_modes, paper_segment};
use rampguard_model::{
    ArzPlant, FundamentalDiagram, Grid, InletKind, Order, SecondOrderScheme, StepSettings,
};

/// A scheme: the order and the second order's time integration.
type Method = (Order, SecondOrderScheme);

/// First order, MUSCL + SSP-RK2, MUSCL-Hancock.
const METHODS: [Method; 3] = [
    (Order::First, SecondOrderScheme::Rk2),
    (Order::Second, SecondOrderScheme::Rk2),
    (Order::Second, SecondOrderScheme::Hancock),
];

fn settings((order, scheme): Method, inlet: InletKind) -> StepSettings {
    StepSettings {
        order,
        scheme,
        inlet,
        ..StepSettings::default()
    }
}

fn mode2() -> FundamentalDiagram {
    paper_modes()[1].diagram(&paper_segment(), 0.0)
}

/// A plant of mode 2 in the uniform state `(rho, v)` (`tau` = 1e12 for the Riemann cases).
fn uniform(order: Method, inlet: InletKind, rho: f64, v: f64, tau: f64, n: usize) -> ArzPlant {
    let mut seg = paper_segment();
    seg.tau = tau;
    let grid = Grid::with_cells(seg.length, n);
    let s = settings(order, inlet);
    let mut p = ArzPlant::new(&seg, mode2(), rho, grid, s, s.dt_for(grid.dx, 40.0, 1.0)).unwrap();
    p.set_primitive(&vec![rho; n], &vec![v; n]).unwrap();
    p
}

/// The free-flow root of `rho V(rho) = q` (linear pressure), by hand.
fn free_density(fd: FundamentalDiagram, q: f64) -> f64 {
    let a = fd.v_f / fd.rho_max;
    (fd.v_f - (fd.v_f * fd.v_f - 4.0 * a * q).sqrt()) / (2.0 * a)
}

#[test]
fn lebacque_flux_is_the_exact_godunov_flux_at_the_inlet() {
    let fd = mode2();
    let mut cases = 0;
    for &(rho0, v0) in &[
        (0.12, 5.0),
        (0.12, 7.0),
        (0.10, 9.0),
        (0.14, 2.0),
        (0.02, 26.0),
    ] {
        for &d in &[0.2, 0.5, 0.84, 1.0] {
            let rho_up = free_density(fd, d);
            let left = State {
                rho: rho_up,
                v: fd.eq_speed(rho_up),
            };
            let exact = RiemannSolution::new(fd, left, State { rho: rho0, v: v0 }).unwrap();
            let s0 = exact.sample(0.0);
            let godunov = s0.rho * s0.v;
            let mut p = uniform(METHODS[0], InletKind::Lebacque, rho0, v0, 1e12, 50);
            let r = p.step(d, None).unwrap();
            let admitted = r.admitted / p.dt();
            assert!(
                (admitted - godunov).abs() <= 1e-12 * godunov,
                "U0 = ({rho0}, {v0}), d = {d}: admitted {admitted} vs Godunov {godunov}"
            );
            cases += 1;
        }
    }
    assert_eq!(cases, 20);
}

#[test]
fn lebacque_queue_grows_when_demand_exceeds_the_supply_and_vehicles_are_conserved() {
    let fd = mode2();
    for order in METHODS {
        // congested equilibrium (0.12, 7): the supply at w = v_f is rho_M v_0 with
        // p(rho_M) = v_f - v_0, i.e. rho_M = 0.12 and Sigma = 0.84 veh/s
        let (rho0, v0) = (0.12, fd.eq_speed(0.12));
        let supply = rho0 * v0;
        let mut p = uniform(
            order,
            InletKind::Lebacque,
            rho0,
            v0,
            paper_segment().tau,
            400,
        );
        let r = p.step(1.0, None).unwrap();
        assert!(r.capped);
        let first = r.admitted / p.dt();
        assert!(
            (first - supply).abs() <= 1e-12,
            "{order:?}: {first} vs {supply}"
        );
        while p.time() < 300.0 {
            p.step(1.0, None).unwrap();
        }
        let queued = p.queue();
        while p.time() < 900.0 {
            p.step(0.5, None).unwrap();
        }
        let err = p.balance().relative_error(p.vehicles(), p.queue());
        eprintln!(
            "{order:?}: queue at 300 s {queued:.2} veh, at 900 s {:.2e}, balance {err:e}",
            p.queue()
        );
        assert!(
            queued > 0.1 * 300.0 * (1.0 - supply),
            "{order:?}: queue {queued}"
        );
        assert!(p.queue() < 1e-9, "{order:?}: the queue did not drain");
        assert!(err <= 1e-10, "{order:?}: balance {err:e}");
        let rho_max = p.rho().iter().copied().fold(0.0, f64::max);
        assert!(rho_max <= fd.rho_max, "{order:?}: rho = {rho_max}");
    }
}

#[test]
fn lebacque_admits_a_low_demand_at_its_free_flow_equilibrium() {
    let fd = mode2();
    let rho_ff = free_density(fd, 0.3);
    for order in METHODS {
        let mut p = uniform(
            order,
            InletKind::Lebacque,
            0.12,
            fd.eq_speed(0.12),
            30.0,
            400,
        );
        while p.time() < 600.0 {
            p.step(0.3, None).unwrap();
        }
        let (r0, m0) = (p.rho()[0], p.momentum()[0]);
        eprintln!(
            "{order:?}: rho(0) = {r0}, free-flow {rho_ff}, w(0) = {}",
            m0 / r0
        );
        assert!(
            (r0 - rho_ff).abs() < 1e-6 * fd.rho_max,
            "{order:?}: rho(0) = {r0}"
        );
        assert!(
            (m0 / r0 - fd.v_f).abs() < 1e-9 * fd.v_f,
            "{order:?}: w(0) = {}",
            m0 / r0
        );
    }
}

/// From the free-flow equilibrium of demand 0.3 (held 900 s), the demand ramps to 1.0 (more than
/// the outlet passes at rho* = 0.12: congestion grows from the outlet), is held, ramps back to 0.3 and is held 900 s: the inlet cell
/// (sampled at 850 s, before the ramp)
/// and the outflow return to the state before the ramp.
#[test]
fn lebacque_inlet_has_no_hysteresis() {
    let fd = mode2();
    let demand = |t: f64| {
        let ramp = |t: f64| (t / 300.0).clamp(0.0, 1.0);
        0.3 + 0.7 * (ramp(t - 900.0) - ramp(t - 1500.0))
    };
    let rho_ff = free_density(fd, 0.3);
    for (inlet, method) in [
        (InletKind::Characteristic, METHODS[1]),
        (InletKind::Lebacque, METHODS[1]),
        (InletKind::Characteristic, METHODS[2]),
        (InletKind::Lebacque, METHODS[2]),
    ] {
        let mut p = uniform(method, inlet, rho_ff, fd.eq_speed(rho_ff), 30.0, 200);
        let mut before = None;
        while p.time() < 2700.0 {
            let t = p.time();
            if before.is_none() && t >= 850.0 {
                before = Some((p.rho()[0], p.velocity()[0], p.outflow()));
            }
            p.step_ramp(demand(t), demand(t + p.dt()), None).unwrap();
        }
        let (r_b, v_b, y_b) = before.unwrap();
        let (r_a, v_a, y_a) = (p.rho()[0], p.velocity()[0], p.outflow());
        let diff = ((r_a - r_b) / fd.rho_max)
            .abs()
            .max(((v_a - v_b) / fd.v_f).abs());
        eprintln!(
            "{inlet:?} {:?}: before (rho, v, y) = ({r_b:.6}, {v_b:.4}, {y_b:.5}), after ({r_a:.6}, \
             {v_a:.4}, {y_a:.5}), relative difference {diff:e}, queue {:.2e}",
            method.1,
            p.queue()
        );
        if inlet == InletKind::Lebacque {
            assert!(diff < 1e-6, "{method:?}: hysteresis: {diff:e}");
            assert!((y_a - y_b).abs() < 1e-6, "outflow {y_a} vs {y_b}");
        }
    }
}

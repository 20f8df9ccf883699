//! The triangular (Newell-Daganzo) diagram written as an ARZ pressure, against exact solutions.
//!
//! With `p(rho) = max(0, v_f + w - w rho_m/rho)` every equilibrium state `(rho, V(rho))` has
//! the same Lagrangian invariant `w_ARZ = v + p = v_f`, and on the congested branch the
//! 1-characteristic `lambda1 = v - rho p'(rho) = w_ARZ - v_f - w = -w` is the same for every
//! density. So between two congested equilibria the exact solution is the initial step
//! translated at `-w` (a contact of the 1-family, no relaxation: both states are equilibria),
//! and between two free-flow equilibria (`p = 0`, `v = v_f`) it is the step translated at
//! `v_f`. The plant must put both fronts within one cell (2.5 m) of the exact ones and conserve
//! vehicles.

use rampguard_model::samples::paper_segment;
use rampguard_model::{
    ArzPlant, DiagramShape, FundamentalDiagram, Grid, InletKind, Order, SecondOrderScheme,
    StepSettings,
};

const W: f64 = 6.0;
const V_F: f64 = 30.0;
const RHO_M: f64 = 0.16;

fn triangular() -> FundamentalDiagram {
    FundamentalDiagram {
        v_f: V_F,
        rho_max: RHO_M,
        gamma: 1.0,
        shape: DiagramShape::Triangular { wave_speed: W },
    }
}

/// A plant on `n` cells of 1 km (no relaxation) holding `rho_left` on `x < x0` and `rho_right`
/// beyond, each at its equilibrium speed; the outlet holds `rho_right`.
fn step_plant(order: Order, rho_left: f64, rho_right: f64, x0: f64, n: usize) -> ArzPlant {
    let mut seg = paper_segment();
    seg.tau = 1e12;
    let fd = triangular();
    let grid = Grid::with_cells(seg.length, n);
    let settings = StepSettings {
        order,
        scheme: SecondOrderScheme::Hancock,
        inlet: InletKind::Lebacque,
        ..StepSettings::default()
    };
    // the fastest wave: v_f in free flow, w + v in congestion
    let dt = settings.dt_for(grid.dx, V_F + W, 1.0);
    let mut p = ArzPlant::new(&seg, fd, rho_right, grid, settings, dt).unwrap();
    let rho: Vec<f64> = grid
        .centres()
        .iter()
        .map(|&x| if x < x0 { rho_left } else { rho_right })
        .collect();
    let v: Vec<f64> = rho.iter().map(|&r| fd.eq_speed(r)).collect();
    p.set_primitive(&rho, &v).unwrap();
    p
}

/// Where the density crosses the middle of the two states, by linear interpolation between
/// cell centres.
fn front(p: &ArzPlant, rho_left: f64, rho_right: f64) -> f64 {
    let mid = 0.5 * (rho_left + rho_right);
    let (rho, x) = (p.rho(), p.centres());
    let up = rho_right > rho_left;
    for i in 0..rho.len() - 1 {
        let (a, b) = (rho[i] - mid, rho[i + 1] - mid);
        if (up && a < 0.0 && b >= 0.0) || (!up && a > 0.0 && b <= 0.0) {
            return x[i] + (x[i + 1] - x[i]) * a / (a - b);
        }
    }
    f64::NAN
}

#[test]
fn the_diagram_is_newell_daganzo() {
    let fd = triangular();
    let rho_c = W * RHO_M / (V_F + W);
    assert!((fd.critical_density() - rho_c).abs() < 1e-15);
    // free flow at v_f up to rho_c, then w (rho_m/rho - 1), zero at jam
    for rho in [0.001, 0.5 * rho_c, rho_c] {
        assert!((fd.eq_speed(rho) - V_F).abs() < 1e-12, "{rho}");
    }
    for rho in [0.05, 0.1, 0.15] {
        let v = W * (RHO_M / rho - 1.0);
        assert!((fd.eq_speed(rho) - v).abs() < 1e-12, "{rho}");
        // rho p'(rho) = w rho_m / rho, as the central difference says
        let h = 1e-7;
        let dp = rho * (fd.pressure(rho + h) - fd.pressure(rho - h)) / (2.0 * h);
        assert!((fd.rho_dp(fd.pressure(rho)) - dp).abs() < 1e-6, "{rho}");
        assert!((fd.density_of_pressure(fd.pressure(rho)) - rho).abs() < 1e-12);
    }
    assert!(fd.eq_speed(RHO_M).abs() < 1e-12);
    assert_eq!(fd.rho_dp(0.0).to_bits(), 0.0f64.to_bits());
    assert_eq!(DiagramShape::default(), DiagramShape::Power);
}

#[test]
fn a_congested_front_travels_upstream_at_the_wave_speed() {
    let (rho_l, rho_r, x0, t) = (0.08, 0.12, 700.0, 50.0);
    for (order, tol) in [(Order::First, 2.5), (Order::Second, 2.5)] {
        let mut p = step_plant(order, rho_l, rho_r, x0, 400);
        let q_in = rho_l * triangular().eq_speed(rho_l);
        while p.time() < t - 1e-9 {
            p.step(q_in, None).unwrap();
        }
        let exact = x0 - W * p.time();
        let x = front(&p, rho_l, rho_r);
        assert!(
            (x - exact).abs() < tol,
            "{order:?}: front at {x:.2} m, exact {exact:.2} m"
        );
        // the states on either side are untouched (both are equilibria)
        assert!((p.rho()[10] - rho_l).abs() < 1e-9);
        assert!((p.rho()[390] - rho_r).abs() < 1e-9);
        let b = p.balance();
        let change = p.vehicles() + p.queue() - b.vehicles_start - b.queue_start;
        assert!((change - (b.admitted - b.outflow)).abs() < 1e-9 * b.vehicles_start);
    }
}

#[test]
fn a_free_flow_front_travels_downstream_at_the_free_flow_speed() {
    let fd = triangular();
    let rho_c = fd.critical_density();
    let (rho_l, rho_r, x0, t) = (0.6 * rho_c, 0.3 * rho_c, 200.0, 15.0);
    for (order, tol) in [(Order::First, 2.5), (Order::Second, 2.5)] {
        let mut p = step_plant(order, rho_l, rho_r, x0, 400);
        let q_in = rho_l * V_F;
        while p.time() < t - 1e-9 {
            p.step(q_in, None).unwrap();
        }
        let exact = x0 + V_F * p.time();
        let x = front(&p, rho_l, rho_r);
        assert!(
            (x - exact).abs() < tol,
            "{order:?}: front at {x:.2} m, exact {exact:.2} m"
        );
        // every cell moves at v_f (p = 0 in free flow)
        assert!(p.velocity().iter().all(|v| (v - V_F).abs() < 1e-9));
    }
}

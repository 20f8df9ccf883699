//! The sensor model against the plant state (noise-free readings are exact) and against the
//! conservation law (a first-order step moves exactly the measured interface fluxes).

use rampguard_model::samples::{paper_modes, paper_segment};
use rampguard_model::{
    ArzPlant, Grid, Order, Quantity, SensorLayout, SensorSettings, StepSettings,
};
use std::f64::consts::PI;

fn plant(order: Order, n: usize) -> ArzPlant {
    let seg = paper_segment();
    let m = &paper_modes()[1];
    let c = m.constants(&seg, 0.0).unwrap();
    let grid = Grid::with_cells(seg.length, n);
    let s = StepSettings {
        order,
        ..StepSettings::default()
    };
    let dt = s.dt_for(grid.dx, 35.0, 1.0);
    let mut p = ArzPlant::new(&seg, m.diagram(&seg, 0.0), c.rho_star, grid, s, dt).unwrap();
    let x = grid.centres();
    // a strong, non-smooth perturbation: a slow, dense stretch in the middle
    let rho: Vec<f64> = x
        .iter()
        .map(|&x| {
            c.rho_star * (1.0 + 0.2 * (2.0 * PI * x / seg.length).sin())
                + if (400.0..500.0).contains(&x) {
                    0.02
                } else {
                    0.0
                }
        })
        .collect();
    let v: Vec<f64> = x
        .iter()
        .map(|&x| c.v_star * (1.0 + 0.3 * (2.0 * PI * x / seg.length).cos()))
        .collect();
    p.set_primitive(&rho, &v).unwrap();
    p
}

fn everywhere() -> Vec<SensorSettings> {
    [50.0, 75.0, 333.3, 500.0, 999.0, 1000.0]
        .iter()
        .map(|&x| SensorSettings {
            position_m: x,
            measures: vec![Quantity::Flow, Quantity::Speed, Quantity::Density],
            noise_level: None,
            fault: None,
        })
        .collect()
}

#[test]
fn speed_density_and_outlet_flow_readings_are_the_plant_state_exactly() {
    for order in [Order::First, Order::Second] {
        let p = plant(order, 200);
        let layout = SensorLayout::new(&everywhere(), p.grid());
        let mut out = vec![0.0; layout.len()];
        p.measure(&layout, &mut out);
        let v = p.velocity();
        for (c, &r) in layout.channels().iter().zip(&out) {
            let want = match c.quantity {
                Quantity::Density => p.rho()[c.index],
                Quantity::Speed => v[c.index],
                Quantity::Flow if c.index == p.grid().n => p.outflow(),
                Quantity::Flow => continue,
            };
            assert_eq!(r.to_bits(), want.to_bits(), "{} at {order:?}", c.column());
        }
        // the cell containing x: 333.3 m is in cell floor(333.3 / 5) = 66
        let c = &layout.channels()[7];
        assert_eq!((c.quantity, c.index), (Quantity::Speed, 66));
    }
}

#[test]
fn a_first_order_step_moves_exactly_the_measured_interface_fluxes() {
    // conservation between two flow sensors: the vehicles between interfaces a < b change by
    // dt (F_a - F_b) over one explicit Euler step (no forcing: the relaxation acts on m only)
    let mut p = plant(Order::First, 200);
    let dx = p.grid().dx;
    let dt = p.dt();
    let sensors: Vec<SensorSettings> = [100.0, 610.0]
        .iter()
        .map(|&x| SensorSettings {
            position_m: x,
            measures: vec![Quantity::Flow],
            noise_level: None,
            fault: None,
        })
        .collect();
    let layout = SensorLayout::new(&sensors, p.grid());
    let (a, b) = (layout.channels()[0].index, layout.channels()[1].index);
    assert_eq!((a, b), (20, 122));
    let mut f = [0.0; 2];
    p.measure(&layout, &mut f);
    let before: f64 = p.rho()[a..b].iter().sum::<f64>() * dx;
    p.step(0.8, None).unwrap();
    let after: f64 = p.rho()[a..b].iter().sum::<f64>() * dx;
    let moved = dt * (f[0] - f[1]);
    assert!(
        ((after - before) - moved).abs() <= 1e-12 * before,
        "change {} vs dt (F_a - F_b) = {moved}",
        after - before
    );
    assert!(
        moved.abs() > 1e-4,
        "the test state must move vehicles: {moved}"
    );
}

#[test]
fn every_flow_reading_of_an_equilibrium_is_q_star() {
    for order in [Order::First, Order::Second] {
        let seg = paper_segment();
        let m = &paper_modes()[2];
        let c = m.constants(&seg, 0.0).unwrap();
        let grid = Grid::with_cells(seg.length, 100);
        let s = StepSettings {
            order,
            ..StepSettings::default()
        };
        let p = ArzPlant::new(&seg, m.diagram(&seg, 0.0), c.rho_star, grid, s, 0.1).unwrap();
        let layout = SensorLayout::new(&everywhere(), grid);
        let mut out = vec![0.0; layout.len()];
        p.measure(&layout, &mut out);
        for (ch, r) in layout.channels().iter().zip(&out) {
            let want = match ch.quantity {
                Quantity::Flow => c.q_star,
                Quantity::Speed => c.v_star,
                Quantity::Density => c.rho_star,
            };
            assert!(
                (r - want).abs() <= 1e-14 * want,
                "{}: {r} vs {want}",
                ch.column()
            );
        }
    }
}

//! Nonlinear ARZ plant against independent truths: conservation, the exact equilibrium, exact
//! Riemann solutions (with their expected L1 rates), grid self-convergence.

use rampguard_model::riemann::{FirstWave, RiemannSolution, State};
use rampguard_model::samples::{paper_modes, paper_segment};
use rampguard_model::{
    ArzPlant, Forcing, FundamentalDiagram, Grid, Order, SecondOrderScheme, Segment, StepError,
    StepSettings,
};
use std::f64::consts::PI;

fn mode2() -> (Segment, FundamentalDiagram, f64, f64) {
    let seg = paper_segment();
    let m = &paper_modes()[1];
    let c = m.constants(&seg, 0.0).unwrap();
    (seg, m.diagram(&seg, 0.0), c.rho_star, c.v_star)
}

/// The plant's schemes: first order, MUSCL + SSP-RK2, MUSCL-Hancock.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Method {
    First,
    Rk2,
    Hancock,
}

const METHODS: [Method; 3] = [Method::First, Method::Rk2, Method::Hancock];

fn settings(method: Method) -> StepSettings {
    let (order, scheme) = match method {
        Method::First => (Order::First, SecondOrderScheme::Rk2),
        Method::Rk2 => (Order::Second, SecondOrderScheme::Rk2),
        Method::Hancock => (Order::Second, SecondOrderScheme::Hancock),
    };
    StepSettings {
        order,
        scheme,
        ..StepSettings::default()
    }
}

/// dt from a generous wave-speed bound: 35 m/s covers gamma p(rho_cap) (the queue case).
fn dt_for(grid: Grid, s: StepSettings) -> f64 {
    s.dt_for(grid.dx, 35.0, 1.0)
}

fn perturbed_plant(order: Method, n: usize, amp: f64) -> ArzPlant {
    let grid = Grid::with_cells(paper_segment().length, n);
    perturbed_plant_dt(order, n, amp, dt_for(grid, settings(order)))
}

fn perturbed_plant_dt(order: Method, n: usize, amp: f64, dt: f64) -> ArzPlant {
    let (seg, fd, rho_s, v_s) = mode2();
    let grid = Grid::with_cells(seg.length, n);
    let s = settings(order);
    let mut plant = ArzPlant::new(&seg, fd, rho_s, grid, s, dt).unwrap();
    let x = grid.centres();
    let q: Vec<f64> = x
        .iter()
        .map(|x| rho_s * v_s * (1.0 + amp * (2.0 * PI * x / seg.length).sin()))
        .collect();
    let v: Vec<f64> = x
        .iter()
        .map(|x| v_s * (1.0 + amp * (2.0 * PI * x / seg.length).cos()))
        .collect();
    plant.set_flux_velocity(&q, &v).unwrap();
    plant
}

/// The paper's in-domain uncertainty shape: eta_q = A q* w sin(2 pi x/L) cos(w t),
/// eta_v = A v* w cos(2 pi x/L) cos(w t).
struct SineForcing {
    amp: f64,
    q_star: f64,
    v_star: f64,
    omega: f64,
    length: f64,
}
impl Forcing for SineForcing {
    fn eval(&self, t: f64, x: &[f64], eta_q: &mut [f64], eta_v: &mut [f64]) {
        let ct = (self.omega * t).cos();
        for i in 0..x.len() {
            let k = 2.0 * PI * x[i] / self.length;
            eta_q[i] = self.amp * self.q_star * self.omega * k.sin() * ct;
            eta_v[i] = self.amp * self.v_star * self.omega * k.cos() * ct;
        }
    }
}

/// 600 s of the perturbed mode-2 plant (n = 400) under `demand(t)`; `each(plant, t)` sees the
/// state after every step.
fn run_600(
    order: Method,
    demand: impl Fn(f64) -> f64,
    forcing: Option<&dyn Forcing>,
    mut each: impl FnMut(&ArzPlant, f64),
) -> ArzPlant {
    // 50 m/s: a jammed inlet (rho near rho_cap) has |lambda1| up to about 40 m/s
    let grid = Grid::with_cells(1000.0, 400);
    let mut plant =
        perturbed_plant_dt(order, 400, 0.02, settings(order).dt_for(grid.dx, 50.0, 1.0));
    let steps = (600.0 / plant.dt()).ceil() as usize;
    for _ in 0..steps {
        let t = plant.time();
        if let Err(e) = plant.step(demand(t), forcing) {
            panic!("{order:?}: {e}");
        }
        each(&plant, t);
    }
    plant
}

fn run_balance(
    order: Method,
    demand: impl Fn(f64) -> f64,
    forcing: Option<&dyn Forcing>,
) -> (f64, f64) {
    let plant = run_600(order, demand, forcing, |_, _| {});
    let b = *plant.balance();
    let (summed, accounted) = (plant.vehicles(), plant.vehicles_accounted());
    assert!(
        (summed - accounted).abs() <= 1e-10 * summed,
        "{order:?}: running account {accounted} vs cell sum {summed}"
    );
    (
        b.relative_error(plant.vehicles(), plant.queue()),
        plant.queue(),
    )
}

#[test]
fn vehicles_are_conserved_without_queue_or_forcing() {
    for order in METHODS {
        let (err, queue) = run_balance(
            order,
            |t| 0.84 * (1.0 + 0.1 * (2.0 * PI * t / 300.0).sin()),
            None,
        );
        assert!(
            err <= 1e-10,
            "{order:?}: relative mass-balance error {err:e}"
        );
        assert!(queue.abs() < 1e-9, "no queue expected, got {queue}");
    }
}

#[test]
fn vehicles_are_conserved_when_the_queue_acts() {
    for order in METHODS {
        // 1.6 veh/s exceeds the inlet supply rho_cap v_b (about 1.1 veh/s) for the first 200 s,
        // then the queue drains into congested traffic at q* (a drain into free flow can empty
        // the inlet cell to near-vacuum: a known limitation, see docs/VALIDATION.md)
        let (err, queue) = run_balance(order, |t| if t < 200.0 { 1.6 } else { 0.84 }, None);
        eprintln!(
            "{order:?} queue: relative mass-balance error {err:e}, queue at 600 s {queue:.2} veh"
        );
        assert!(
            err <= 1e-10,
            "{order:?}: relative mass-balance error {err:e}"
        );
        // the queue really acted: check it on a run stopped at 200 s
        let mut plant = perturbed_plant(order, 400, 0.02);
        let mut capped = false;
        while plant.time() < 200.0 {
            capped |= plant.step(1.6, None).unwrap().capped;
        }
        assert!(capped && plant.queue() > 10.0, "queue {}", plant.queue());
        eprintln!(
            "{order:?}: queue at 200 s {:.1} veh, fallback steps {}",
            plant.queue(),
            plant.fallback_steps()
        );
        let rho_max = plant.rho().iter().cloned().fold(0.0, f64::max);
        assert!(rho_max <= 0.16, "density above jam: {rho_max}");
    }
}

#[test]
fn vehicles_are_conserved_with_forcing_source_accounted() {
    let f = SineForcing {
        amp: 0.05, // larger than the paper's 0.0012 so the source is far above round-off
        q_star: 0.84,
        v_star: 7.0,
        omega: 2.0 * PI / 60.0,
        length: 1000.0,
    };
    for order in METHODS {
        let mut plant = perturbed_plant(order, 400, 0.02);
        let steps = (600.0 / plant.dt()).ceil() as usize;
        let mut max_source: f64 = 0.0;
        for _ in 0..steps {
            plant.step(0.84, Some(&f)).unwrap();
            max_source = max_source.max(plant.balance().source.abs());
        }
        let b = *plant.balance();
        let err = b.relative_error(plant.vehicles(), plant.queue());
        assert!(
            err <= 1e-10,
            "{order:?}: relative mass-balance error {err:e}"
        );
        assert!(
            max_source > 1e-3,
            "the forcing added no vehicles: {max_source}"
        );
        // without the source term the balance would be off by far more than the tolerance
        let unaccounted =
            ((plant.vehicles() + plant.queue()) - (b.vehicles_start + b.queue_start) - b.demanded
                + b.outflow)
                .abs()
                / b.vehicles_start;
        assert!(
            unaccounted > 1e3 * err.max(1e-13),
            "source not visible: {unaccounted:e}"
        );
    }
}

#[test]
fn exact_equilibrium_stays_put() {
    let (seg, fd, rho_s, v_s) = mode2();
    for order in METHODS {
        let grid = Grid::with_cells(seg.length, 400);
        let s = settings(order);
        let mut plant = ArzPlant::new(&seg, fd, rho_s, grid, s, dt_for(grid, s)).unwrap();
        let q_star = rho_s * v_s;
        let mut worst: f64 = 0.0;
        while plant.time() < 600.0 {
            plant.step(q_star, None).unwrap();
            worst = worst.max((plant.outflow() - q_star).abs());
        }
        eprintln!("{order:?} equilibrium: max |y - q*| = {worst:e}");
        assert!(worst <= 1e-10, "{order:?}: max |y - q*| = {worst:e}");
    }
}

#[test]
fn mode_change_keeps_rho_and_v_continuous_and_conserves() {
    let seg = paper_segment();
    let modes = paper_modes();
    for method in [Method::Rk2, Method::Hancock] {
        mode_change_case(&seg, &modes, method);
    }
}

fn mode_change_case(seg: &Segment, modes: &[rampguard_model::TrafficMode], method: Method) {
    let mut plant = perturbed_plant(method, 400, 0.02);
    while plant.time() < 100.0 {
        plant.step(0.84, None).unwrap();
    }
    let rho_before = plant.rho().to_vec();
    let v_before = plant.velocity();
    plant.set_diagram(modes[0].diagram(seg, 0.0), 0.12);
    let v_after = plant.velocity();
    for i in 0..rho_before.len() {
        assert_eq!(
            plant.rho()[i].to_bits(),
            rho_before[i].to_bits(),
            "rho changed in cell {i}"
        );
        assert!(
            (v_after[i] - v_before[i]).abs() < 1e-12,
            "v jumped in cell {i}"
        );
    }
    while plant.time() < 400.0 {
        plant.step(0.72, None).unwrap();
    }
    let b = *plant.balance();
    assert!(b.relative_error(plant.vehicles(), plant.queue()) < 1e-10);
}

#[test]
fn typed_errors_for_cfl_and_non_finite_input() {
    let (seg, fd, rho_s, _) = mode2();
    let grid = Grid::with_cells(seg.length, 100);
    let s = StepSettings {
        max_substeps: 1,
        ..settings(Method::First)
    };
    // 14 m/s waves: dt = dx/7 gives CFL 2, and substeps are not allowed
    let mut plant = ArzPlant::new(&seg, fd, rho_s, grid, s, grid.dx / 7.0).unwrap();
    match plant.step(0.84, None) {
        Err(StepError::CflViolated { dt, dt_max, .. }) => assert!(dt > dt_max),
        other => panic!("expected a CFL violation, got {other:?}"),
    }
    let mut plant = ArzPlant::new(&seg, fd, rho_s, grid, s, dt_for(grid, s)).unwrap();
    assert!(matches!(
        plant.step(f64::NAN, None),
        Err(StepError::NonFinite { .. })
    ));
    assert!(matches!(
        ArzPlant::new(&seg, fd, 0.2, grid, s, 0.1),
        Err(StepError::Setting {
            field: "rho_out",
            ..
        })
    ));
}

/// A step that outruns the CFL limit is redone as `m` equal substeps: it must equal `m` steps of
/// `dt/m` taken by a plant without substeps (the same arithmetic), conserve vehicles, and a
/// limit too small for the state is a typed error.
#[test]
fn substeps_equal_smaller_steps_and_conserve() {
    for order in METHODS {
        let (seg, fd, rho_s, _) = mode2();
        let n = 100;
        let grid = Grid::with_cells(seg.length, n);
        // 14 m/s waves: dt = dx/7 is CFL 2 (at CFL 0.9: 3 substeps of dt/3 with the 5 % margin)
        let dt = grid.dx / 7.0;
        let mut big = perturbed_plant_dt(order, n, 0.05, dt);
        let rho0 = big.rho().to_vec();
        let v0 = big.velocity();
        let mut steps = 0;
        while big.time() < 100.0 {
            big.step(0.80, None).unwrap();
            steps += 1;
        }
        assert_eq!(
            big.substepped_steps(),
            steps,
            "{order:?}: every step outran dt"
        );
        let m = big.substeps() / steps;
        assert_eq!(big.substeps() % steps, 0, "{order:?}: uniform split");
        assert!((2..=8).contains(&m), "{order:?}: m = {m}");
        let s1 = StepSettings {
            max_substeps: 1,
            ..settings(order)
        };
        let mut small = ArzPlant::new(&seg, fd, rho_s, grid, s1, dt / m as f64).unwrap();
        small.set_primitive(&rho0, &v0).unwrap();
        for _ in 0..steps * m {
            small.step(0.80, None).unwrap();
        }
        for i in 0..n {
            let e = (big.rho()[i] - small.rho()[i]).abs();
            assert!(e < 1e-12, "{order:?}: cell {i} differs by {e}");
        }
        let b = *big.balance();
        let err = b.relative_error(big.vehicles(), big.queue());
        assert!(err < 1e-12, "{order:?}: balance {err}");
        // a limit of 2 substeps cannot cover CFL 2 at CFL 0.9
        let s2 = StepSettings {
            max_substeps: 2,
            ..settings(order)
        };
        let mut tight = ArzPlant::new(&seg, fd, rho_s, grid, s2, dt).unwrap();
        match tight.step(0.80, None) {
            Err(StepError::CflViolated { dt: d, dt_max, .. }) => assert!(d > 2.0 * dt_max),
            other => panic!("{order:?}: expected a CFL violation, got {other:?}"),
        }
    }
}

/// A step longer than `tau/2` (the explicit relaxation's limit) is taken as substeps of at most
/// `tau/2`, like one that outruns the CFL limit: with `tau = 1 s` and `dt = 2 s` (within the CFL
/// limit at dx = 100 m), each step is 4 substeps and equals 4 steps of 0.5 s taken by a plant
/// without substeps; without substeps such a `dt` is refused, naming it.
#[test]
fn a_step_longer_than_half_the_relaxation_time_is_substepped() {
    for order in METHODS {
        let (mut seg, fd, rho_s, _) = mode2();
        seg.tau = 1.0;
        let n = 10;
        let grid = Grid::with_cells(seg.length, n);
        let dt = 2.0;
        assert!(dt * 35.0 < 0.9 * grid.dx, "CFL-admissible");
        let mut big = ArzPlant::new(&seg, fd, rho_s, grid, settings(order), dt).unwrap();
        let (rho0, v0): (Vec<f64>, Vec<f64>) = (0..n)
            .map(|i| {
                (
                    rho_s * (1.0 + 0.1 * (i as f64).sin()),
                    10.0 + (i as f64).cos(),
                )
            })
            .unzip();
        big.set_primitive(&rho0, &v0).unwrap();
        let s1 = StepSettings {
            max_substeps: 1,
            ..settings(order)
        };
        let mut small = ArzPlant::new(&seg, fd, rho_s, grid, s1, 0.5).unwrap();
        small.set_primitive(&rho0, &v0).unwrap();
        for _ in 0..30 {
            big.step(0.80, None).unwrap();
            for _ in 0..4 {
                small.step(0.80, None).unwrap();
            }
        }
        assert_eq!(big.substepped_steps(), 30, "{order:?}");
        assert_eq!(big.substeps(), 120, "{order:?}");
        for i in 0..n {
            let e = (big.rho()[i] - small.rho()[i]).abs()
                + (big.momentum()[i] - small.momentum()[i]).abs();
            assert!(e < 1e-12, "{order:?}: cell {i} differs by {e}");
        }
        match ArzPlant::new(&seg, fd, rho_s, grid, s1, dt) {
            Err(StepError::Setting { field, value, .. }) => {
                assert_eq!((field, value), ("dt", dt), "{order:?}")
            }
            other => panic!("{order:?}: expected the dt to be refused, got {other:?}"),
        }
    }
}

/// An emptying road: from the congested equilibrium with a demand of 0.1 veh/s, the density falls and the
/// wave speeds rise towards `v_f` (28 m/s), twice the equilibrium's 14 m/s that set `dt`. The
/// run completes through substeps and conserves vehicles.
#[test]
fn emptying_road_runs_through_substeps() {
    for order in METHODS {
        let (seg, fd, rho_s, _) = mode2();
        let grid = Grid::with_cells(seg.length, 200);
        let s = settings(order);
        let dt = s.dt_for(grid.dx, 14.0, 1.25);
        let mut plant = ArzPlant::new(&seg, fd, rho_s, grid, s, dt).unwrap();
        while plant.time() < 300.0 {
            plant.step(0.1, None).unwrap();
        }
        assert!(plant.substepped_steps() > 0, "{order:?}: no substeps");
        let min_rho = plant.rho().iter().copied().fold(f64::INFINITY, f64::min);
        assert!(
            min_rho < 0.5 * rho_s,
            "{order:?}: the road did not empty ({min_rho})"
        );
        let b = *plant.balance();
        let err = b.relative_error(plant.vehicles(), plant.queue());
        assert!(err < 1e-12, "{order:?}: balance {err}");
    }
}

// ---------------------------------------------------------------------------------------------
// Riemann problems of the homogeneous system (tau -> infinity)

fn riemann_l1(order: Method, n: usize, left: State, right: State, t_end: f64) -> f64 {
    let mut seg = paper_segment();
    seg.tau = 1e12;
    let fd = paper_modes()[1].diagram(&seg, 0.0);
    let exact = RiemannSolution::new(fd, left, right).expect("no vacuum");
    let grid = Grid::with_cells(seg.length, n);
    let s = settings(order);
    let mut plant =
        ArzPlant::new(&seg, fd, right.rho, grid, s, s.dt_for(grid.dx, 20.0, 1.0)).unwrap();
    let x0 = 0.5 * seg.length;
    let x = grid.centres();
    let rho: Vec<f64> = x
        .iter()
        .map(|&x| if x < x0 { left.rho } else { right.rho })
        .collect();
    let v: Vec<f64> = x
        .iter()
        .map(|&x| if x < x0 { left.v } else { right.v })
        .collect();
    plant.set_primitive(&rho, &v).unwrap();
    let steps = (t_end / plant.dt()).round() as usize;
    for _ in 0..steps {
        plant.step(left.rho * left.v, None).unwrap();
    }
    let t = plant.time();
    (0..n)
        .map(|i| {
            let a = i as f64 * grid.dx;
            (plant.rho()[i] - exact.cell_average_rho(a, a + grid.dx, x0, t)).abs() * grid.dx
        })
        .sum()
}

fn rates(errors: &[f64]) -> Vec<f64> {
    errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect()
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn riemann_rate(order: Method, left: State, right: State) -> (Vec<f64>, f64) {
    let errs: Vec<f64> = [200, 400, 800, 1600]
        .into_iter()
        .map(|n| riemann_l1(order, n, left, right, 15.0))
        .collect();
    let r = rates(&errs);
    let m = mean(&r);
    (errs, m)
}

fn pure_wave(left: State, v_r: f64) -> State {
    let fd = paper_modes()[1].diagram(&paper_segment(), 0.0);
    RiemannSolution::new(fd, left, State { rho: 0.1, v: v_r })
        .unwrap()
        .middle()
}

#[test]
fn riemann_shock_converges_at_rate_one() {
    let left = State { rho: 0.08, v: 10.0 };
    let right = pure_wave(left, 5.0);
    let fd = paper_modes()[1].diagram(&paper_segment(), 0.0);
    assert!(matches!(
        RiemannSolution::new(fd, left, right).unwrap().first_wave(),
        FirstWave::Shock { .. }
    ));
    for order in METHODS {
        let (errs, m) = riemann_rate(order, left, right);
        eprintln!("shock {order:?}: L1 {errs:?}, mean rate {m:.3}");
        assert!((0.8..=1.25).contains(&m), "{order:?}: shock rate {m}");
    }
}

#[test]
fn riemann_rarefaction_converges_at_expected_rates() {
    let left = State { rho: 0.12, v: 5.0 };
    let right = pure_wave(left, 9.0);
    let fd = paper_modes()[1].diagram(&paper_segment(), 0.0);
    assert!(matches!(
        RiemannSolution::new(fd, left, right).unwrap().first_wave(),
        FirstWave::Rarefaction { .. }
    ));
    let (e1, m1) = riemann_rate(Method::First, left, right);
    eprintln!("rarefaction first: L1 {e1:?}, rate {m1:.3}");
    assert!(
        (0.7..=1.2).contains(&m1),
        "first-order rarefaction rate {m1}"
    );
    for second in [Method::Rk2, Method::Hancock] {
        let (e2, m2) = riemann_rate(second, left, right);
        eprintln!("rarefaction {second:?}: L1 {e2:?}, rate {m2:.3}");
        assert!(
            (0.95..=2.1).contains(&m2),
            "{second:?}: second-order rarefaction rate {m2}"
        );
        assert!(e2[3] < e1[3], "{second:?} must beat first order");
    }
}

#[test]
fn riemann_contact_converges_at_expected_rates() {
    let left = State { rho: 0.08, v: 7.0 };
    let right = State { rho: 0.12, v: 7.0 };
    let (e1, m1) = riemann_rate(Method::First, left, right);
    eprintln!("contact first: L1 {e1:?}, rate {m1:.3}");
    assert!((0.4..=0.62).contains(&m1), "first-order contact rate {m1}");
    for second in [Method::Rk2, Method::Hancock] {
        let (e2, m2) = riemann_rate(second, left, right);
        eprintln!("contact {second:?}: L1 {e2:?}, rate {m2:.3}");
        assert!(
            (0.58..=0.8).contains(&m2),
            "{second:?}: second-order contact rate {m2}"
        );
        assert!(e2[3] < e1[3], "{second:?} must beat first order");
    }
}

// ---------------------------------------------------------------------------------------------
// smooth problem: self-convergence against a fine reference

fn smooth_run(order: Method, n: usize, t_end: f64) -> Vec<f64> {
    // dt proportional to dx (fixed CFL, 0.9 dx/dt = 30 m/s) and dividing t_end exactly
    let steps = (2.0 * n as f64 * t_end / 60.0).round() as usize;
    let mut plant = perturbed_plant_dt(order, n, 0.0, t_end / steps as f64);
    // smooth data compatible with both boundary conditions: rho(L) = rho*, q(0) = q*
    let x = Grid::with_cells(1000.0, n).centres();
    let rho: Vec<f64> = x
        .iter()
        .map(|x| 0.12 * (1.0 + 0.05 * (2.0 * PI * x / 1000.0).sin()))
        .collect();
    let v: Vec<f64> = x
        .iter()
        .map(|x| 7.0 * (1.0 + 0.05 * (PI * x / 1000.0).sin()))
        .collect();
    plant.set_primitive(&rho, &v).unwrap();
    let demand = |t: f64| 0.84 * (1.0 + 0.02 * (2.0 * PI * t / 100.0).sin());
    for _ in 0..steps {
        let t = plant.time();
        plant
            .step_ramp(demand(t), demand(t + plant.dt()), None)
            .unwrap();
    }
    plant.rho().to_vec()
}

fn restrict(fine: &[f64], n: usize) -> Vec<f64> {
    let r = fine.len() / n;
    (0..n)
        .map(|i| fine[i * r..(i + 1) * r].iter().sum::<f64>() / r as f64)
        .collect()
}

/// L1 error against a 3200-cell reference over the cells whose centres lie in `[a, b]`.
fn smooth_errors(order: Method, t_end: f64, a: f64, b: f64) -> Vec<f64> {
    let reference = smooth_run(order, 3200, t_end);
    [100, 200, 400, 800]
        .into_iter()
        .map(|n| {
            let u = smooth_run(order, n, t_end);
            let r = restrict(&reference, n);
            let dx = 1000.0 / n as f64;
            (0..n)
                .filter(|&i| (a..=b).contains(&((i as f64 + 0.5) * dx)))
                .map(|i| (u[i] - r[i]).abs() * dx)
                .sum()
        })
        .collect()
}

#[test]
fn smooth_interior_converges_at_the_scheme_order() {
    // at t = 20 s no boundary signal has reached [300, 600] m (v t = 140 m, |lambda1| t < 400 m)
    for (order, lo) in [
        (Method::First, 0.85),
        (Method::Rk2, 1.8),
        (Method::Hancock, 1.8),
    ] {
        let errs = smooth_errors(order, 20.0, 300.0, 600.0);
        let r = rates(&errs);
        eprintln!("smooth interior {order:?}: L1 {errs:?}, rates {r:?}");
        let m = mean(&r[1..]);
        assert!(m >= lo, "{order:?}: smooth interior rate {m}");
    }
}

/// Whole domain, boundaries included: the one-sided boundary closure (and the kink that the
/// outlet condition rho(L) = rho* makes at t = 0+) limit second order to about 1.35 globally;
/// documented in docs/VALIDATION.md.
#[test]
fn smooth_problem_converges_at_the_scheme_order() {
    for (order, lo) in [
        (Method::First, 0.85),
        (Method::Rk2, 1.3),
        (Method::Hancock, 1.3),
    ] {
        let errs = smooth_errors(order, 60.0, 0.0, 1000.0);
        let r = rates(&errs);
        eprintln!("smooth {order:?}: L1 {errs:?}, rates {r:?}");
        let m = mean(&r[1..]);
        assert!(m >= lo, "{order:?}: smooth rate {m}");
    }
}

/// A long queue that drains into a low demand: the inlet goes from jam to free flow. Both orders
/// run through, keep v >= 0, drain the queue and conserve vehicles.
#[test]
fn queue_draining_into_free_flow_runs_through() {
    // at second order the inlet cell used to drain to near-vacuum with a negative velocity; the
    // invariant-region check (v >= 0) now redoes such steps at first order
    let mut finals = Vec::new();
    for order in METHODS {
        let demand = |t: f64| if t < 200.0 { 1.6 } else { 0.3 };
        let plant = run_600(order, demand, None, |plant, t| {
            let v_min = plant
                .velocity()
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min);
            assert!(v_min >= -1e-9, "{order:?}: v = {v_min} at t = {t}");
        });
        let b = *plant.balance();
        let err = b.relative_error(plant.vehicles(), plant.queue());
        eprintln!(
            "{order:?} drain into free flow: error {err:e}, queue at 600 s {:.2}, rho(0) {:.5}, \
             fallbacks {}",
            plant.queue(),
            plant.rho()[0],
            plant.fallback_steps()
        );
        assert!(err <= 1e-10);
        assert!(plant.queue() < 1e-9, "{order:?}: the queue did not drain");
        finals.push(plant.rho()[0]);
    }
    // the free-flow state that enters: rho V(rho) = 0.3 on the free branch (rho ~ 0.0115)
    let (_, fd, _, _) = mode2();
    let rho_ff = fd.rho_max * 0.5 * (1.0 - (1.0 - 4.0 * 0.3 / (fd.v_f * fd.rho_max)).sqrt());
    for r in finals {
        assert!(
            (r - rho_ff).abs() < 1e-6 * fd.rho_max,
            "rho(0) = {r}, free-flow {rho_ff}"
        );
    }
}

/// `clone_from` (the detector's recycled snapshots and forks) is a copy: a plant of another
/// grid and state copied into, then stepped, stays bit-identical to a fresh clone stepped alike,
/// for every method; and it reuses the destination's buffers when the grids match.
#[test]
fn clone_from_is_a_bit_identical_copy() {
    for order in METHODS {
        let mut src = perturbed_plant(order, 200, 0.05);
        for _ in 0..50 {
            src.step(0.9, None).unwrap();
        }
        // a destination of another size and state, and one of the same grid
        for n in [37, 200] {
            let mut dst = perturbed_plant(Method::Hancock, n, 0.2);
            dst.step(0.3, None).unwrap();
            let ptr = dst.rho().as_ptr();
            dst.clone_from(&src);
            if n == 200 {
                assert_eq!(
                    dst.rho().as_ptr(),
                    ptr,
                    "{order:?}: the buffer was reallocated"
                );
            }
            let mut fresh = src.clone();
            for k in 0..100 {
                let d = 0.8 + 0.002 * k as f64;
                dst.step(d, None).unwrap();
                fresh.step(d, None).unwrap();
            }
            let bits = |p: &ArzPlant| {
                (p.rho().iter().chain(p.momentum().iter()))
                    .map(|x| x.to_bits())
                    .collect::<Vec<_>>()
            };
            assert_eq!(bits(&dst), bits(&fresh), "{order:?}, from {n} cells");
            assert_eq!(
                dst.vehicles_accounted().to_bits(),
                fresh.vehicles_accounted().to_bits()
            );
            assert_eq!(dst.queue().to_bits(), fresh.queue().to_bits());
        }
    }
}

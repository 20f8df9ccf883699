//! Throughput of one full plant step (all stages) on `samples::paper_modes()` mode 2, reported by
//! criterion as cell-updates per second (`Throughput::Elements(n)`), for first order (`order1`),
//! MUSCL + SSP-RK2 (`order2`) and MUSCL-Hancock (`hancock`): `plant_step` on the kernels' best
//! instruction set for this CPU, `plant_step_baseline` on the x86-64 baseline path (SSE2) that a
//! CPU without AVX2 takes.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use rampguard_model::dispatch::Isa;
use rampguard_model::samples::{paper_modes, paper_segment};
use rampguard_model::{ArzPlant, Grid, Order, SecondOrderScheme, StepSettings};
use std::hint::black_box;

/// The benchmarked schemes: name, order, second-order time integration.
const SCHEMES: [(&str, Order, SecondOrderScheme); 3] = [
    ("order1", Order::First, SecondOrderScheme::Rk2),
    ("order2", Order::Second, SecondOrderScheme::Rk2),
    ("hancock", Order::Second, SecondOrderScheme::Hancock),
];

fn plant(order: Order, scheme: SecondOrderScheme, n: usize) -> ArzPlant {
    let seg = paper_segment();
    let mode = &paper_modes()[1];
    let c = mode.constants(&seg, 0.0).expect("paper mode");
    let grid = Grid::with_cells(seg.length, n);
    let s = StepSettings {
        order,
        scheme,
        ..StepSettings::default()
    };
    let dt = s.dt_for(grid.dx, 35.0, 1.0);
    let mut p =
        ArzPlant::new(&seg, mode.diagram(&seg, 0.0), c.rho_star, grid, s, dt).expect("plant");
    let x = grid.centres();
    let tau = std::f64::consts::TAU;
    let q: Vec<f64> = x
        .iter()
        .map(|x| c.q_star * (1.0 + 0.02 * (tau * x / seg.length).sin()))
        .collect();
    let v: Vec<f64> = x
        .iter()
        .map(|x| c.v_star * (1.0 + 0.02 * (tau * x / seg.length).cos()))
        .collect();
    p.set_flux_velocity(&q, &v).expect("state");
    p
}

fn bench_step(c: &mut Criterion) {
    bench_group(c, "plant_step", Isa::detected(), &[400, 1000]);
    bench_group(c, "plant_step_baseline", Isa::Baseline, &[400]);
}

fn bench_group(c: &mut Criterion, name: &str, isa: Isa, sizes: &[usize]) {
    let mut g = c.benchmark_group(name);
    for (label, order, scheme) in SCHEMES {
        for &n in sizes {
            g.throughput(Throughput::Elements(n as u64));
            g.bench_with_input(BenchmarkId::new(label, n), &n, |b, &n| {
                let mut p = plant(order, scheme, n);
                p.set_isa(isa).expect("instruction set");
                b.iter(|| {
                    let r = p.step(black_box(0.84), None).expect("step");
                    black_box(r.outflow)
                });
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench_step);
criterion_main!(benches);

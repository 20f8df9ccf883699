//! The run-time kernel dispatch: the baseline (SSE2) and the AVX2 + FMA variants of the plant's
//! step kernels give bit-identical states (IEEE 754 rounds each operation the same at any vector
//! width; Rust does not contract `a * b + c` into an FMA). The second method here is the other
//! instruction set itself, run on the same state.

use rampguard_model::dispatch::Isa;
use rampguard_model::samples::{paper_modes, paper_segment};
use rampguard_model::{ArzPlant, Forcing, Grid, Order, SecondOrderScheme, StepError, StepSettings};
use std::f64::consts::PI;

struct SineForcing;
impl Forcing for SineForcing {
    fn eval(&self, t: f64, x: &[f64], eta_q: &mut [f64], eta_v: &mut [f64]) {
        for i in 0..x.len() {
            let k = 2.0 * PI * x[i] / 1000.0;
            eta_q[i] = 0.004 * k.sin() * (0.1 * t).cos();
            eta_v[i] = 0.03 * k.cos() * (0.1 * t).cos();
        }
    }
}

/// A perturbed plant of mode 2 with pressure exponent `gamma` (1: the linear fast path).
fn plant((order, scheme): (Order, SecondOrderScheme), gamma: f64, n: usize) -> ArzPlant {
    let mut seg = paper_segment();
    seg.gamma = gamma;
    let mode = &paper_modes()[1];
    let fd = mode.diagram(&seg, 0.0);
    let rho_out = 0.12;
    let grid = Grid::with_cells(seg.length, n);
    let s = StepSettings {
        order,
        scheme,
        ..StepSettings::default()
    };
    // dt for 20 m/s: a queue or an emptying road outruns it, so substeps and fallbacks occur
    let mut p = ArzPlant::new(&seg, fd, rho_out, grid, s, s.dt_for(grid.dx, 20.0, 1.0)).unwrap();
    let x = grid.centres();
    let rho: Vec<f64> = x
        .iter()
        .map(|x| rho_out * (1.0 + 0.1 * (2.0 * PI * x / seg.length).sin()))
        .collect();
    let v: Vec<f64> = rho.iter().map(|&r| 0.9 * fd.eq_speed(r)).collect();
    p.set_primitive(&rho, &v).unwrap();
    p
}

fn bits(x: &[f64]) -> Vec<u64> {
    x.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn kernel_paths_are_bit_identical() {
    if !Isa::Avx2Fma.is_available() {
        // a CPU without AVX2 must refuse the AVX2 kernels with a typed error, not run them
        let mut p = plant((Order::Second, SecondOrderScheme::Rk2), 1.0, 64);
        assert!(matches!(
            p.set_isa(Isa::Avx2Fma),
            Err(StepError::Setting { field: "isa", .. })
        ));
        assert_eq!(p.isa(), Isa::Baseline);
        return;
    }
    let mut compared = 0;
    for order in [
        (Order::First, SecondOrderScheme::Rk2),
        (Order::Second, SecondOrderScheme::Rk2),
        (Order::Second, SecondOrderScheme::Hancock),
    ] {
        for gamma in [1.0, 2.0] {
            for forcing in [None, Some(&SineForcing as &dyn Forcing)] {
                let mut base = plant(order, gamma, 203); // not a multiple of the vector widths
                let mut avx = base.clone();
                base.set_isa(Isa::Baseline).unwrap();
                avx.set_isa(Isa::Avx2Fma).unwrap();
                assert_eq!(avx.isa(), Isa::Avx2Fma);
                // demand above the supply (queue), then low (the road empties: substeps)
                let demand = |t: f64| if t < 100.0 { 1.5 } else { 0.2 };
                while base.time() < 250.0 {
                    let d = demand(base.time());
                    let (a, b) = (base.step(d, forcing), avx.step(d, forcing));
                    assert_eq!(a, b, "{order:?} gamma {gamma}: reports differ");
                    a.unwrap();
                    assert_eq!(bits(base.rho()), bits(avx.rho()), "{order:?} gamma {gamma}");
                    assert_eq!(bits(base.momentum()), bits(avx.momentum()));
                    assert_eq!(base.outflow().to_bits(), avx.outflow().to_bits());
                    assert_eq!(base.queue().to_bits(), avx.queue().to_bits());
                    compared += 1;
                }
                assert!(
                    base.substepped_steps() > 0,
                    "{order:?} gamma {gamma}: no substeps"
                );
                assert_eq!(base.substepped_steps(), avx.substepped_steps());
                assert_eq!(base.fallback_steps(), avx.fallback_steps());
            }
        }
    }
    eprintln!("{compared} steps compared bit for bit");
}

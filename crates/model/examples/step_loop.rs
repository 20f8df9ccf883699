//! Runs 2000 plant steps at n = 1000 for instruction counts: `valgrind --tool=callgrind
//! target/release/examples/step_loop [1|2|hancock] [baseline|avx2]` (first order, MUSCL +
//! SSP-RK2 or MUSCL-Hancock; the kernels' instruction set, default: the best this CPU has).
//! Counts are reproducible under load.
use rampguard_model::dispatch::Isa;
use rampguard_model::samples::{paper_modes, paper_segment};
use rampguard_model::{ArzPlant, Grid, Order, SecondOrderScheme, StepSettings};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (order, scheme) = match args.get(1).map(String::as_str) {
        Some("1") => (Order::First, SecondOrderScheme::Rk2),
        Some("hancock") => (Order::Second, SecondOrderScheme::Hancock),
        _ => (Order::Second, SecondOrderScheme::Rk2),
    };
    let isa = match args.get(2).map(String::as_str) {
        Some("baseline") => Isa::Baseline,
        Some("avx2") => Isa::Avx2Fma,
        _ => Isa::detected(),
    };
    let seg = paper_segment();
    let m = &paper_modes()[1];
    let grid = Grid::with_cells(1000.0, 1000);
    let s = StepSettings {
        order,
        scheme,
        ..StepSettings::default()
    };
    let mut p = ArzPlant::new(
        &seg,
        m.diagram(&seg, 0.0),
        0.12,
        grid,
        s,
        s.dt_for(grid.dx, 35.0, 1.0),
    )
    .unwrap();
    p.set_isa(isa).unwrap();
    let mut acc = 0.0;
    for i in 0..2000 {
        acc += p
            .step(0.84 * (1.0 + 0.05 * (i as f64 * 0.01).sin()), None)
            .unwrap()
            .outflow;
    }
    println!("{acc} ({})", p.isa().name());
}

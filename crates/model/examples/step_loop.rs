//! Runs 2000 plant steps at n = 1000 for instruction counts: `valgrind --tool=callgrind
//! target/release/examples/step_loop [1|2]` (the order). Counts are reproducible under load.
use rampguard_model::samples::{paper_modes, paper_segment};
use rampguard_model::{ArzPlant, Grid, Order, StepSettings};
fn main() {
    let order = if std::env::args().nth(1).as_deref() == Some("1") {
        Order::First
    } else {
        Order::Second
    };
    let seg = paper_segment();
    let m = &paper_modes()[1];
    let grid = Grid::with_cells(1000.0, 1000);
    let s = StepSettings {
        order,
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
    let mut acc = 0.0;
    for i in 0..2000 {
        acc += p
            .step(0.84 * (1.0 + 0.05 * (i as f64 * 0.01).sin()), None)
            .unwrap()
            .outflow;
    }
    println!("{acc}");
}

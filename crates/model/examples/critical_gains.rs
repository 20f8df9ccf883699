//! The critical-gain work of one scenario validation: `critical_gain` of the paper's three modes
//! at `v_f -+ 2.5 m/s` (six searches, negative feedback), on one thread. Instruction counts,
//! reproducible under load:
//! `cargo build --release -p rampguard-model --example critical_gains &&
//! valgrind --tool=callgrind target/release/examples/critical_gains`.
//! `critical_gains paper` uses the paper's sign instead.
use std::time::Instant;

use rampguard_model::samples::{PAPER_VF_UNCERTAINTY, paper_modes, paper_segment};
use rampguard_model::stability::{FeedbackSign, critical_gain};

fn main() {
    let sign = if std::env::args().nth(1).as_deref() == Some("paper") {
        FeedbackSign::Paper
    } else {
        FeedbackSign::Negative
    };
    let seg = paper_segment();
    let t0 = Instant::now();
    for m in paper_modes() {
        for dv in [-PAPER_VF_UNCERTAINTY, PAPER_VF_UNCERTAINTY] {
            let c = m.constants(&seg, dv).expect("valid paper mode");
            let k = critical_gain(&c, sign).expect("search succeeds");
            println!("mode {} v_f {:+}: k_crit = {k:?}", m.id, dv);
        }
    }
    eprintln!(
        "six critical gains: {:.3} ms",
        t0.elapsed().as_secs_f64() * 1e3
    );
}

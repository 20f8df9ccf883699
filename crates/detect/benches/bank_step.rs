//! Throughput of one detector-bank step (three mode observers) on the paper's modes, in observer
//! cell-updates per second (`Throughput::Elements(3 n)`): second order (MUSCL, both RK stages)
//! and first order (upwind, Euler).

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use rampguard_detect::{DetectorBank, GainKind, ObserverInput, ObserverSettings};
use rampguard_model::samples::{paper_modes, paper_segment};
use std::hint::black_box;

fn bench_bank(c: &mut Criterion) {
    let seg = paper_segment();
    let modes: Vec<_> = paper_modes()
        .iter()
        .map(|m| (m.id, m.constants(&seg, 0.0).expect("paper mode")))
        .collect();
    let mut g = c.benchmark_group("bank_step");
    use rampguard_model::Order;
    for (order, dx) in [
        (Order::Second, 2.5f64),
        (Order::Second, 10.0),
        (Order::First, 10.0),
    ] {
        let n = (seg.length / dx).round() as u64;
        g.throughput(Throughput::Elements(3 * n));
        let id = format!("order{}/dx", order.as_u8());
        g.bench_with_input(BenchmarkId::new(id, dx), &dx, |b, &dx| {
            let settings = ObserverSettings {
                gains: GainKind::Derived,
                lambda: 0.0,
                dx,
                order,
            };
            let mut bank = DetectorBank::new(&modes, settings, 0.0652 * dx / 2.5).expect("bank");
            let mut k = 0u64;
            b.iter(|| {
                k += 1;
                let y = 0.96 + 0.01 * ((k % 97) as f64 / 97.0);
                let s = bank
                    .step(black_box(&ObserverInput {
                        y_meas: y,
                        q_s: 0.96,
                        u_nominal: -1.24 * (y - 0.96),
                    }))
                    .expect("step");
                black_box(s.r)
            });
        });
    }
    g.finish();
}

criterion_group!(benches, bench_bank);
criterion_main!(benches);

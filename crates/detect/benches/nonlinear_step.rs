//! Cost per loop sample of the nonlinear hypothesis bank on the paper's modes, at the case-study
//! loop period (0.0652 s: the plant's CFL step at dx 2.5 m), for the outlet-only layout and a
//! 100 m flow sensor plus the outlet. The input is a smooth nominal mode-3 signal with 2 % noise,
//! so the forks live as long as under `H0` (refuted when their signature reaches a sensor). A
//! 600 s run is 9 200 samples: multiply the time per sample by 9 200 for the cost per run.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use rampguard_detect::nonlinear::{ChannelNoise, ModeModel, NonlinearSettings, RampLaw};
use rampguard_detect::{MonitorSample, NonlinearBank};
use rampguard_model::samples::{paper_modes, paper_segment};
use rampguard_model::{Grid, Quantity, SensorLayout, SensorSettings};
use std::hint::black_box;

fn bench_nonlinear(c: &mut Criterion) {
    let seg = paper_segment();
    let gains = [1.8, 1.64, 1.24];
    let modes: Vec<ModeModel> = paper_modes()
        .iter()
        .zip(gains)
        .map(|(m, k)| {
            let q = m.constants(&seg, 0.0).expect("paper mode").q_star;
            ModeModel {
                id: m.id,
                v_f: m.v_f,
                rho_star: m.rho_star,
                law: RampLaw::negative(k, q),
                release: None,
            }
        })
        .collect();
    let flow = |x: f64| SensorSettings {
        position_m: x,
        measures: vec![Quantity::Flow],
        noise_level: None,
        fault: None,
    };
    let grid = Grid::with_dx(seg.length, 2.5);
    let dt = 0.0652;
    let mut g = c.benchmark_group("nonlinear_step");
    g.throughput(Throughput::Elements(1));
    for (name, sensors) in [
        ("outlet", vec![flow(seg.length)]),
        ("100m+outlet", vec![flow(100.0), flow(seg.length)]),
    ] {
        let layout = SensorLayout::new(&sensors, grid);
        let noise = vec![ChannelNoise::uniform(0.02); layout.len()];
        g.bench_with_input(BenchmarkId::new("sample", name), &layout, |b, layout| {
            let mut bank = NonlinearBank::new(
                seg,
                &modes,
                layout,
                &noise,
                40.0,
                dt,
                NonlinearSettings::default(),
            )
            .expect("bank");
            let mut readings = vec![0.0; layout.len()];
            let mut k = 0u64;
            let mut x = 0x9E37_79B9_7F4A_7C15u64;
            b.iter(|| {
                k += 1;
                let t = k as f64 * dt;
                for r in &mut readings {
                    x ^= x << 13;
                    x ^= x >> 7;
                    x ^= x << 17;
                    let e = (x >> 11) as f64 / (1u64 << 52) as f64 - 1.0;
                    *r = 0.96 * (1.0 + 0.01 * (t / 50.0).sin()) * (1.0 + 0.02 * e);
                }
                let y = readings[layout.len() - 1];
                let s = bank
                    .step(black_box(&MonitorSample {
                        t,
                        sigma: 3,
                        u_intended: -1.24 * (y - 0.96),
                        q_s: 0.96,
                        readings: &readings,
                        fresh: None,
                        ramp_cap: None,
                    }))
                    .expect("step");
                black_box(s.r)
            });
        });
    }
    g.finish();
}

criterion_group!(benches, bench_nonlinear);
criterion_main!(benches);

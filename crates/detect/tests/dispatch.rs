//! The observers' kernels on the baseline (SSE2) and the AVX2 + FMA paths give bit-identical
//! estimates and outputs for the same inputs (see `rampguard_model::dispatch`).

use rampguard_detect::{GainKind, ModeObserver, ObserverInput, ObserverSettings};
use rampguard_model::Order;
use rampguard_model::dispatch::Isa;
use rampguard_model::samples::{paper_modes, paper_segment};

#[test]
fn observer_kernel_paths_are_bit_identical() {
    let seg = paper_segment();
    let c = paper_modes()[2].constants(&seg, 0.0).unwrap();
    for order in [Order::First, Order::Second] {
        let mut base = ModeObserver::new(
            3,
            c,
            &ObserverSettings {
                gains: GainKind::Derived,
                lambda: 0.0,
                dx: 7.0,
                order,
            },
            0.2,
        )
        .unwrap();
        if !Isa::Avx2Fma.is_available() {
            assert!(base.set_isa(Isa::Avx2Fma).is_err());
            assert_eq!(base.isa(), Isa::Baseline);
            continue;
        }
        let mut avx = base.clone();
        base.set_isa(Isa::Baseline).unwrap();
        avx.set_isa(Isa::Avx2Fma).unwrap();
        for k in 0..3000 {
            let t = k as f64 * 0.2;
            let y = c.q_star * (1.0 + 0.05 * (t / 40.0).sin() + 0.01 * (t / 3.0).cos());
            let input = ObserverInput {
                y_meas: y,
                q_s: c.q_star * (1.0 + 0.03 * (t / 70.0).cos()),
                u_nominal: -0.5 * (y - c.q_star),
            };
            let (za, zb) = (base.step(&input).unwrap(), avx.step(&input).unwrap());
            assert_eq!(za.to_bits(), zb.to_bits(), "{order:?} step {k}");
        }
        let bits = |x: &[f64]| x.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(base.w()), bits(avx.w()), "{order:?}");
        assert_eq!(bits(base.v()), bits(avx.v()), "{order:?}");
        // the estimate moved: the comparison is not between two zero states
        assert!(base.w().iter().any(|w| w.abs() > 1e-6), "{order:?}");
    }
}

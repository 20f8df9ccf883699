//! The backstepping bank behind the `ResidualGenerator` seam gives exactly the bank's own
//! residuals, reading the outlet flow from its channel of the monitor's readings.

use rampguard_detect::{
    DetectorBank, GainKind, MonitorSample, ObserverInput, ObserverSettings, ResidualGenerator,
};
use rampguard_model::Order;
use rampguard_model::samples::{paper_modes, paper_segment};

fn bank() -> DetectorBank {
    let seg = paper_segment();
    let modes: Vec<_> = paper_modes()
        .iter()
        .map(|m| (m.id, m.constants(&seg, 0.0).unwrap()))
        .collect();
    let s = ObserverSettings {
        gains: GainKind::Derived,
        lambda: 0.0,
        dx: 10.0,
        order: Order::Second,
    };
    DetectorBank::new(&modes, s, 0.1).unwrap()
}

#[test]
fn generator_view_equals_the_bank_bit_for_bit() {
    let mut plain = bank();
    let mut seam: Box<dyn ResidualGenerator> = Box::new(bank().reading_outlet(1));
    assert_eq!(seam.labels(), ["zeta_1", "zeta_2", "zeta_3"]);
    for k in 0..3000 {
        let t = k as f64 * 0.1;
        let y = 0.84 + 0.05 * (t / 30.0).sin();
        let (q_s, u) = (0.84 * (1.0 + 0.1 * (t / 50.0).cos()), -1.64 * (y - 0.84));
        let a = plain
            .step(&ObserverInput {
                y_meas: y,
                q_s,
                u_nominal: u,
            })
            .unwrap()
            .clone();
        let readings = [7.0, y];
        let b = seam
            .step(&MonitorSample {
                t,
                sigma: 2,
                u_intended: u,
                q_s,
                readings: &readings,
                fresh: None,
                ramp_cap: None,
            })
            .unwrap();
        assert_eq!(a.r.to_bits(), b.r.to_bits(), "r at t = {t}");
        assert_eq!(a.zeta, b.components);
        assert_eq!(
            rampguard_detect::Hypothesis::Mode(a.best),
            seam.hypothesis(seam.last().best)
        );
    }
    // a layout without the channel is an error, not a panic
    let mut short = bank().reading_outlet(5);
    let e = ResidualGenerator::step(
        &mut short,
        &MonitorSample {
            t: 0.0,
            sigma: 1,
            u_intended: 0.0,
            q_s: 0.7,
            readings: &[0.7],
            fresh: None,
            ramp_cap: None,
        },
    );
    assert!(e.is_err());
}

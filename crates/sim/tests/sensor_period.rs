//! `[[sensors]] period_s`: the road's loop detectors deliver interval averages at the end of
//! each period and hold between (not fresh).

use rampguard_sim::simulation::{Recorder, StepView};
use rampguard_sim::{Scenario, Simulation, prepare};

fn scenario(preset: &str, sets: &[&str]) -> Scenario {
    let base = ["numerics.dx=10", "numerics.order=1"];
    let sets: Vec<String> = base.iter().chain(sets).map(ToString::to_string).collect();
    Scenario::load_with_overrides(preset, &sets).unwrap()
}

#[test]
fn a_sensor_period_delivers_interval_averages_and_holds_between() {
    // noise off: a delivered reading is exactly the mean of the noise-free values of the loop
    // steps since the last delivery (hand-computed from the recorded clean values)
    /// `(t, clean, measured, fresh)` of every step.
    type Row = (f64, Vec<f64>, Vec<f64>, Vec<bool>);
    #[derive(Debug, Clone, Default)]
    struct Clean(Vec<Row>);
    impl Recorder for Clean {
        fn record(&mut self, s: &StepView<'_>) {
            self.0.push((
                s.signals.t,
                s.clean.to_vec(),
                s.readings.to_vec(),
                s.fresh.to_vec(),
            ));
        }
    }
    let sc = scenario(
        "fdi-sensors",
        &[
            "numerics.t_end=200",
            "attack.kind=none",
            "uncertainty.enabled=false",
            "sensors[0].period_s=20",
        ],
    );
    let prepared = prepare(&sc).unwrap();
    let mut sim = Simulation::new(&sc, &prepared, true, Clean::default()).unwrap();
    sim.run_to_end(None).unwrap();
    let rows = &sim.recorder().0;
    let dt = sim.dt();
    let delivered: Vec<usize> = (0..rows.len()).filter(|&k| rows[k].3[0]).collect();
    assert_eq!(delivered[0], 0);
    // one delivery per period, at the first step with t + dt/2 >= 20 j
    assert_eq!(delivered.len(), 11);
    for (j, &k) in delivered.iter().enumerate().skip(1) {
        let t = rows[k].0;
        assert!(
            t + 0.5 * dt >= 20.0 * j as f64 && t - 0.5 * dt < 20.0 * j as f64,
            "{t}"
        );
        let from = delivered[j - 1] + 1;
        for c in 0..2 {
            let mean = rows[from..=k].iter().map(|r| r.1[c]).sum::<f64>() / (k + 1 - from) as f64;
            assert!(
                (rows[k].2[c] - mean).abs() <= 1e-12 * mean.abs(),
                "channel {c} at {t}"
            );
        }
        // held, not fresh, in between; the outlet channel is fresh every step
        for r in &rows[from..k] {
            assert!(!r.3[0] && !r.3[1] && r.3[2]);
            assert_eq!(r.2[0].to_bits(), rows[from - 1].2[0].to_bits());
        }
    }
}

#[test]
fn a_bad_period_is_refused_naming_the_field() {
    for bad in ["0", "-5", "7200"] {
        let sets = vec![format!("sensors[0].period_s={bad}")];
        let e = Scenario::load_with_overrides("fdi-sensors", &sets)
            .and_then(|sc| sc.validate().map_err(rampguard_sim::ScenarioError::Invalid))
            .unwrap_err()
            .to_string();
        assert!(e.contains("sensors[0].period_s"), "{bad}: {e}");
    }
}

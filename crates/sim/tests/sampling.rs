//! `numerics.sample_dt`: the loop's sample period, independent of the grid.

use rampguard_sim::Clock;
use rampguard_sim::{RunResult, Scenario, run};

fn load(sets: &[&str]) -> Scenario {
    let sets: Vec<String> = sets.iter().map(ToString::to_string).collect();
    Scenario::load_with_overrides("fdi", &sets).expect("preset loads")
}

fn run_sets(sets: &[&str]) -> RunResult {
    run(&load(sets), None).unwrap_or_else(|e| panic!("{sets:?}: {e}"))
}

const FAST: [&str; 3] = ["numerics.t_end=200", "numerics.dx=10", "attack.onset_s=100"];

/// A sample period equal to the plant's CFL step is the default loop, bit for bit.
#[test]
fn sample_period_equal_to_the_cfl_step_is_the_default_loop() {
    let base = run_sets(&FAST);
    let dt = Clock::of(&load(&FAST)).unwrap().plant_dt;
    let set = format!("numerics.sample_dt={dt:?}");
    let sampled = run_sets(&[FAST[0], FAST[1], FAST[2], &set]);
    assert_eq!(sampled.summary.numerics.substepped_steps, 0);
    assert_eq!(base.timeseries.len(), sampled.timeseries.len());
    for (a, b) in base.timeseries.iter().zip(&sampled.timeseries) {
        assert_eq!(
            a.signals.y.to_bits(),
            b.signals.y.to_bits(),
            "t = {}",
            a.signals.t
        );
        let (ra, rb) = (a.detection.as_ref().unwrap(), b.detection.as_ref().unwrap());
        assert_eq!(ra.r.to_bits(), rb.r.to_bits(), "t = {}", a.signals.t);
    }
}

/// With a fixed sample period the sensor noise is one draw per sample whatever the grid: the
/// relative errors `y_meas / y - 1` at the shared samples are the same on two grids (with the
/// default loop, a draw per CFL step, they are not). The plant substeps at the current wave
/// speeds and still conserves vehicles.
#[test]
fn a_fixed_sample_period_makes_the_noise_independent_of_the_grid() {
    let noise_gap = |sets: &[&str]| -> f64 {
        let coarse = run_sets(&[&["numerics.dx=10"], sets].concat());
        let fine = run_sets(&[&["numerics.dx=5"], sets].concat());
        for r in [&coarse, &fine] {
            let c = r.summary.conservation.relative_error;
            assert!(c <= 1e-10, "balance {c:e}");
        }
        let mut worst = 0.0f64;
        let mut shared = 0;
        for a in &coarse.timeseries {
            if let Some(b) = fine
                .timeseries
                .iter()
                .find(|b| (b.signals.t - a.signals.t).abs() < 1e-9)
            {
                worst = worst
                    .max((a.signals.y_meas / a.signals.y - b.signals.y_meas / b.signals.y).abs());
                shared += 1;
            }
        }
        assert!(shared > 100, "only {shared} shared samples");
        worst
    };
    let t = ["numerics.t_end=200", "attack.kind=none"];
    let fixed = noise_gap(&[t[0], t[1], "numerics.sample_dt=0.5"]);
    let default = noise_gap(&t);
    eprintln!(
        "max relative-noise gap dx 10 vs 5: sample_dt 0.5 s {fixed:e}, default loop {default:e}"
    );
    assert!(fixed < 1e-12, "fixed {fixed:e}");
    assert!(default > 1e-3, "default {default:e}");
    let r = run_sets(&[FAST[0], FAST[2], "numerics.sample_dt=0.5"]);
    assert!(r.summary.numerics.substepped_steps > 0);
}

#[test]
fn sample_period_is_validated() {
    let bad = |sets: &[&str], path: &str| {
        let errs = load(sets).validate().expect_err("must be refused");
        assert!(
            errs.iter().any(|e| e.path == path),
            "{sets:?}: expected an error at {path}, got {errs:?}"
        );
    };
    bad(&["numerics.sample_dt=0.0"], "numerics.sample_dt");
    bad(
        &["numerics.sample_dt=0.5", "numerics.dt=0.01"],
        "numerics.sample_dt",
    );
    // 10 s at dx 2.5 m needs about 160 plant steps at 34.5 m/s
    bad(&["numerics.sample_dt=10.0"], "numerics.max_substeps");
    assert!(
        load(&["numerics.sample_dt=10.0", "numerics.max_substeps=256"])
            .validate()
            .is_ok()
    );
}

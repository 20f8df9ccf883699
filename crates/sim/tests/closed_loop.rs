//! Closed-loop runs of the presets: conservation, equilibrium, reproducibility, settling.

use rampguard_sim::SimError;
use rampguard_sim::{RunResult, Scenario, run};

fn run_preset(name: &str, sets: &[&str]) -> RunResult {
    let sets: Vec<String> = sets.iter().map(ToString::to_string).collect();
    let scenario = Scenario::load_with_overrides(name, &sets).expect("preset loads");
    run(&scenario, None).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn assert_conserved(name: &str) {
    let r = run_preset(name, &["numerics.t_end=600"]);
    let c = r.summary.conservation;
    println!("{name}: relative_error = {:e}", c.relative_error);
    assert!(c.relative_error <= 1e-10, "{name}: {c:?}");
}

#[test]
fn conservation_nominal() {
    assert_conserved("nominal");
}

#[test]
fn conservation_rain() {
    assert_conserved("rain");
}

#[test]
fn equilibrium_stays_at_q_star() {
    let r = run_preset("equilibrium", &[]);
    let i = (r.scenario.schedule.initial_mode - 1) as usize;
    let q_star = r.summary.modes[i].constants.q_star;
    let worst = r
        .timeseries
        .iter()
        .map(|s| (s.signals.y - q_star).abs())
        .fold(0.0, f64::max);
    println!("equilibrium: max |y - q*| = {worst:e}");
    assert!(worst <= 1e-10, "max |y - q*| = {worst:e}");
    assert!(r.timeseries.last().unwrap().signals.t >= 600.0 - 1e-6);
}

fn ts_bits(r: &RunResult) -> Vec<u64> {
    r.timeseries
        .iter()
        .flat_map(|s| {
            [
                s.signals.t,
                s.signals.q_s,
                s.signals.u_applied,
                s.signals.y,
                s.signals.y_meas,
                s.queue,
            ]
        })
        .map(f64::to_bits)
        .collect()
}

#[test]
fn same_seed_is_bit_identical_other_seed_differs() {
    let fast = ["numerics.t_end=120", "numerics.dx=10", "attack.onset_s=60"];
    let a = run_preset("fdi", &fast);
    let b = run_preset("fdi", &fast);
    assert_eq!(ts_bits(&a), ts_bits(&b));
    let c = run_preset("fdi", &[fast[0], fast[1], fast[2], "seed=2"]);
    assert_ne!(ts_bits(&a), ts_bits(&c));
    assert_ne!(a.summary.uncertainty.draws, c.summary.uncertainty.draws);
}

#[test]
fn noise_off_keeps_other_draws() {
    let fast = ["numerics.t_end=10", "numerics.dx=20", "attack.onset_s=5"];
    let on = run_preset("fdi", &fast);
    let off = run_preset(
        "fdi",
        &[fast[0], fast[1], fast[2], "uncertainty.noise.enabled=false"],
    );
    let (d_on, d_off) = (
        &on.summary.uncertainty.draws,
        &off.summary.uncertainty.draws,
    );
    assert!(d_on.mainline_phase.is_some());
    assert_eq!(d_on.mainline_phase, d_off.mainline_phase);
    assert_eq!(d_on.v_f_offsets, d_off.v_f_offsets);
    assert_eq!(d_on.forcing_phase, d_off.forcing_phase);
    assert!(d_on.v_f_offsets.iter().all(|v| v.abs() <= 2.5 && *v != 0.0));
}

fn assert_settles(name: &str) {
    let r = run_preset(name, &["uncertainty.enabled=false", "numerics.t_end=600"]);
    let i = (r.scenario.schedule.initial_mode - 1) as usize;
    let q_star = r.summary.modes[i].constants.q_star;
    let worst = r
        .timeseries
        .iter()
        .filter(|s| s.signals.t >= 500.0)
        .map(|s| (s.signals.y - q_star).abs())
        .fold(0.0, f64::max);
    println!("{name}: max |y - q*| over [500, 600] s = {worst:e}");
    assert!(worst <= 0.015, "{name}: {worst}");
}

#[test]
fn mode1_settles() {
    assert_settles("mode1");
}

#[test]
fn mode2_settles() {
    assert_settles("mode2");
}

#[test]
fn mode3_settles() {
    assert_settles("mode3");
}

#[test]
fn critical_gains_at_the_worst_v_f_bound_the_preset_gains() {
    let s = Scenario::load("nominal").unwrap();
    let k_crit = rampguard_sim::simulation::critical_gains(&s);
    let expected = [3.037, 2.187, 1.658];
    for (i, (k, e)) in k_crit.iter().zip(expected).enumerate() {
        let k = k.expect("a critical gain");
        assert!((k - e).abs() < 1e-3, "mode {}: k_crit = {k}", i + 1);
        assert!(s.control.gains[i] <= 0.75 * k + 1e-9, "mode {}", i + 1);
    }
    // Table II's gains are refused for modes 2 and 3, naming the fields.
    let bad = Scenario::load_with_overrides("nominal", &["control.gains=[1.8, 2.4, 3.5]".into()])
        .unwrap();
    // the cheap rules pass; the stability check refuses them
    assert!(bad.validate().is_ok());
    let Err(SimError::Invalid(errs)) = rampguard_sim::prepare(&bad) else {
        panic!("Table II's gains must be refused");
    };
    let paths: Vec<&str> = errs.iter().map(|e| e.path.as_str()).collect();
    assert_eq!(paths, ["control.gains[1]", "control.gains[2]"]);
    // paper-table runs them with a warning.
    let w = rampguard_sim::prepare(&Scenario::load("paper-table").unwrap())
        .unwrap()
        .warnings;
    assert!(w.iter().any(|w| w.path == "control.gains[2]"), "{w:?}");
}

//! Valid inputs that once stopped the plant with a "numerical breakdown" (exit 1): low demand
//! and a near-empty road are ordinary traffic. Each case runs to the end and conserves vehicles
//! (the balance law: change on road and in queue = demanded - outflow + source).

use rampguard_sim::{Scenario, run_with};

fn run_case(sets: &[&str], detect: bool) -> rampguard_sim::RunResult {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let sc = Scenario::load_with_overrides("fdi", &sets).unwrap();
    match run_with(&sc, detect, None) {
        Ok(r) => r,
        Err(e) => panic!("{sets:?}: {e}"),
    }
}

fn check(sets: &[&str]) {
    check_with(sets, true)
}

fn check_with(sets: &[&str], detect: bool) {
    let r = run_case(sets, detect);
    let c = &r.summary.conservation;
    let last = r.timeseries.last().expect("a time series").signals.t;
    eprintln!(
        "{sets:?}: ran to {last} s, balance {:e}, queue end {:.3}",
        c.relative_error, c.queue_end
    );
    assert!(last >= 599.0, "{sets:?}: stopped at {last} s");
    assert!(
        c.relative_error <= 1e-10,
        "{sets:?}: balance {:e}",
        c.relative_error
    );
}

#[test]
fn low_mainline_demand_runs_through() {
    // was: "rho = -1.5e-12 in cell 0" at t = 322 s
    check(&["uncertainty.mainline.offset=-0.85"]);
}

#[test]
fn light_mode_density_runs_through() {
    // a light mode: its equilibrium gains are unstable (k_crit = 0), so validation needs the
    // opt-in; the plant must run it all the same. The closed loop without the detectors
    // (`simulate`): the backstepping observer of a free-flow mode (h < 0: V would travel
    // downstream) is not defined, and that observer's NaN is the detector's, not the plant's.
    check_with(
        &["modes[2].rho_star=0.01", "control.allow_unstable=true"],
        false,
    );
}

#[test]
fn strong_forcing_runs_through() {
    check(&["uncertainty.forcing.amplitude=0.05"]);
}

#[test]
fn mainline_swinging_to_nearly_zero_runs_through() {
    check(&["uncertainty.mainline.amplitude=0.835"]);
}

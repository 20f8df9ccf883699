//! `control.meter = "physical"`: the ramp queue's account, the whole vehicle balance (road,
//! upstream queue, ramp queue) to round-off, the mainline never metered, and a constant
//! `U = -1` that holds the ramp instead of deleting mainline vehicles.

// exact zeros and clamped bounds are compared exactly on purpose
#![allow(clippy::float_cmp)]

use rampguard_sim::demand::Profile;
use rampguard_sim::{Scenario, Simulation, prepare, presets, run_with};

const MAINLINE: [[f64; 2]; 3] = [[0.0, 2000.0], [150.0, 3400.0], [300.0, 2400.0]];

/// `nominal` (mode 2) for 300 s on the physical meter with a mainline and a ramp profile.
fn physical(sets: &[&str]) -> Scenario {
    let text = format!(
        "{}\n[demand]\nmainline = [[0.0, 2000.0], [150.0, 3400.0], [300.0, 2400.0]]\n\
         ramp = [[0.0, 300.0], [150.0, 900.0], [300.0, 600.0]]\n",
        presets::get("nominal").unwrap()
    );
    let mut sets: Vec<String> = sets.iter().map(ToString::to_string).collect();
    sets.extend([
        "numerics.t_end=300".into(),
        "control.meter=\"physical\"".into(),
    ]);
    Scenario::parse_with_overrides(&text, "test", &sets).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn every_vehicle_is_counted() {
    let s = physical(&["uncertainty.mainline.enabled=false"]);
    let r = run_with(&s, false, None).unwrap();
    let c = &r.summary.conservation;
    let m = r.summary.meter.as_ref().unwrap();
    assert_eq!(m.kind, "physical");
    let ramp = m.ramp.unwrap();
    // the ramp's account
    let ramp_err = (ramp.arrived - ramp.released) - (ramp.queue_end - ramp.queue_start);
    assert!(ramp_err.abs() < 1e-9 * ramp.arrived, "{ramp:?}");
    assert!(
        ramp.released > 0.0 && ramp.released <= ramp.arrived + 1e-9,
        "{ramp:?}"
    );
    // the whole balance: inflow - outflow - queues = change of mass
    let mainline = c.demanded - ramp.released;
    let change = (c.vehicles_end + c.queue_end + ramp.queue_end)
        - (c.vehicles_start + c.queue_start + ramp.queue_start);
    let balance = mainline + ramp.arrived - c.outflow + c.source - change;
    assert!(
        balance.abs() < 1e-9 * c.vehicles_start,
        "balance {balance}: {c:?} {ramp:?}"
    );
    // the mainline is never metered: it brought the profile's integral (zero-order hold)
    let dt = r.summary.numerics.dt;
    let t_end = r.summary.numerics.steps as f64 * dt;
    let exact = Profile::new(&MAINLINE).integral(0.0, t_end);
    let slope = 1400.0 / 3600.0 / 150.0;
    assert!(
        (mainline - exact).abs() <= slope * dt * t_end,
        "mainline {mainline} against the profile's {exact}"
    );
    // the ramp queue is part of the delay
    let im = &r.summary.impact;
    assert!(
        im.vehicle_hours_queue >= ramp.vehicle_hours - 1e-12,
        "{im:?} {ramp:?}"
    );
}

/// The run of `s` with an external controller holding `u` from the first step.
fn constant_command(s: &Scenario, u: f64) -> rampguard_sim::RunResult {
    let prepared = prepare(s).unwrap();
    let rec = rampguard_sim::simulation::RunRecorder::new(s);
    let mut sim = Simulation::new(s, &prepared, false, rec).unwrap();
    sim.set_ramp_rate(u).unwrap();
    sim.run_to_end(None).unwrap();
    sim.into_result(None, |r| r)
}

#[test]
fn a_closed_meter_holds_the_ramp_and_not_the_mainline() {
    let s = physical(&["uncertainty.mainline.enabled=false"]);
    let r = constant_command(&s, -1.0);
    let ramp = r.summary.meter.as_ref().unwrap().ramp.unwrap();
    // r = clip(r* - 1, 0, r_max) = 0: nothing released, every arrival waits
    assert_eq!(ramp.released, 0.0);
    let metered = r.summary.meter.as_ref().unwrap().metered_s;
    assert!((ramp.at_ramp_min_s - metered).abs() < 1e-9, "{ramp:?}");
    assert_eq!(ramp.at_ramp_max_s, 0.0);
    assert!((ramp.queue_end - ramp.arrived).abs() < 1e-9, "{ramp:?}");
    let exact = Profile::new(&MAINLINE).integral(0.0, 300.0);
    let demanded = r.summary.conservation.demanded;
    assert!(
        (demanded - exact).abs() < 0.02 * exact,
        "{demanded} vs {exact}"
    );
    // the paper's meter with the same command deletes mainline vehicles instead
    let mut paper = s.clone();
    paper.control.meter = rampguard_sim::MeterKind::Paper;
    let p = constant_command(&paper, -1.0);
    assert!(
        p.summary.conservation.demanded < 0.5 * demanded,
        "paper {} physical {demanded}",
        p.summary.conservation.demanded
    );
}

#[test]
fn without_demand_the_ramp_gets_its_share_of_q_s() {
    let mut sets: Vec<String> = ["numerics.t_end=120", "control.meter=\"physical\""]
        .iter()
        .map(ToString::to_string)
        .collect();
    sets.push("uncertainty.mainline.enabled=false".into());
    let s = Scenario::load_with_overrides("nominal", &sets).unwrap();
    let r = run_with(&s, false, None).unwrap();
    let ramp = r.summary.meter.as_ref().unwrap().ramp.unwrap();
    // q* = 0.84 veh/s in mode 2, 20 % of it on the ramp, over the metered time
    let metered = r.summary.meter.as_ref().unwrap().metered_s;
    assert!(
        (ramp.arrived - 0.2 * 0.84 * metered).abs() < 1e-9,
        "{ramp:?}"
    );
}

/// Total vehicle-hours (road and both queues) of `s` driven by `policy(readings)` each step.
fn driven(s: &Scenario, policy: impl Fn(&[f64]) -> f64) -> f64 {
    let prepared = prepare(s).unwrap();
    let rec = rampguard_sim::simulation::RunRecorder::new(s);
    let mut sim = Simulation::new(s, &prepared, false, rec).unwrap();
    while !sim.done() {
        let u = policy(sim.sense());
        sim.set_ramp_rate(u).unwrap();
        sim.step().unwrap();
    }
    sim.finish().0.impact.vehicle_hours_total
}

#[test]
fn blocking_the_ramp_no_longer_wins() {
    // the Gymnasium env's comparison (python/tests/test_env.py), on the default preset's
    // sensors without its attack: the documented proportional baseline against a constant
    // U = -1 over 1200 s (the ramp queue's cost grows with the square of the time)
    let sets: Vec<String> = [
        "numerics.t_end=1200",
        "attack.kind=\"none\"",
        "control.meter=\"physical\"",
    ]
    .iter()
    .map(ToString::to_string)
    .collect();
    let s = Scenario::load_with_overrides("fdi-sensors", &sets).unwrap();
    let baseline = driven(&s, |y| -1.24 * (y[0] - 0.96));
    let closed = driven(&s, |_| -1.0);
    assert!(
        closed > baseline,
        "U = -1: {closed} veh h, baseline: {baseline} veh h"
    );
    // on the paper's meter it was the other way round (the measurement)
    let mut paper = s.clone();
    paper.control.meter = rampguard_sim::MeterKind::Paper;
    let (pb, pc) = (
        driven(&paper, |y| -1.24 * (y[0] - 0.96)),
        driven(&paper, |_| -1.0),
    );
    assert!(pc < pb, "paper: U = -1 {pc} veh h, baseline {pb} veh h");
    eprintln!(
        "physical: U=-1 {closed:.3} baseline {baseline:.3}; paper: U=-1 {pc:.3} baseline {pb:.3}"
    );
}

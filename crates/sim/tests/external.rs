//! The loop driven from outside (`Simulation::sense`, `set_ramp_rate`) and the detector's
//! recorded inputs (`InputsRecorder`).

use rampguard_sim::causal::{CleanRecorder, first_departure, twin_readings};
use rampguard_sim::simulation::{InputsRecorder, RunRecorder};
use rampguard_sim::{Scenario, SimError, Simulation, build, prepare, run};

fn scenario(attack: &str) -> Scenario {
    // a threshold below the calibrated one, so that the case raises alarms to compare
    let sets: Vec<String> = [
        "numerics.dx=10",
        "numerics.order=1",
        "numerics.t_end=450",
        "decision.threshold=0.05",
    ]
    .iter()
    .map(ToString::to_string)
    .chain([format!("attack.kind={attack}")])
    .collect();
    Scenario::load_with_overrides("fdi", &sets).unwrap()
}

/// The result of a loop driven step by step, with the causal bound measured against the nominal
/// twin as [`run`] does for an attacked scenario.
fn finish_as_run(
    sc: &Scenario,
    sim: Simulation<(RunRecorder, CleanRecorder)>,
) -> rampguard_sim::RunResult {
    if sc.attack.kind == rampguard_sim::AttackKind::None {
        return sim.into_result(None, |(r, _)| r);
    }
    let (twin, dt) = twin_readings(sc, &prepare(sc).unwrap()).unwrap();
    let bound = first_departure(&twin, &sim.recorder().1, dt);
    sim.into_result(Some(bound), |(r, _)| r)
}

fn recorders(sc: &Scenario) -> (RunRecorder, CleanRecorder) {
    (RunRecorder::new(sc), CleanRecorder::default())
}

fn json(s: &impl serde::Serialize) -> serde_json::Value {
    serde_json::to_value(s).unwrap()
}

#[test]
fn sensing_ahead_of_the_step_changes_nothing() {
    let sc = scenario("fdi");
    let plain = run(&sc, None).unwrap();
    let prepared = prepare(&sc).unwrap();
    let mut sim = Simulation::new(&sc, &prepared, true, recorders(&sc)).unwrap();
    let mut first = Vec::new();
    while !sim.done() {
        let r = sim.sense().to_vec();
        assert_eq!(
            sim.sense(),
            r.as_slice(),
            "a second sense reads nothing new"
        );
        first.push(r[0]);
        sim.step().unwrap();
    }
    let sensed = finish_as_run(&sc, sim);
    assert_eq!(json(&plain.summary), json(&sensed.summary));
    assert_eq!(plain.timeseries, sensed.timeseries);
    // the reading handed out ahead is the one the step used
    assert_eq!(
        sensed.timeseries[0].signals.y_meas.to_bits(),
        first[0].to_bits()
    );
}

/// Runs `sc` with an external controller that sends mode 3's proportional law of the reading it
/// sensed ahead of each step (the law the meter would apply on its own: the supervisor keeps
/// sigma = 3 throughout the fdi preset).
fn law_as_agent(sc: &Scenario) -> rampguard_sim::RunResult {
    let prepared = prepare(sc).unwrap();
    let q_stars: Vec<f64> = build::mode_constants(sc)
        .unwrap()
        .iter()
        .map(|c| c.q_star)
        .collect();
    let law = sc.control.laws(&q_stars)[2];
    let mut sim = Simulation::new(sc, &prepared, true, recorders(sc)).unwrap();
    assert!(sim.ramp_rate().is_none());
    while !sim.done() {
        let y_meas = sim.sense()[0];
        sim.set_ramp_rate(law.u(y_meas)).unwrap();
        sim.step().unwrap();
    }
    finish_as_run(sc, sim)
}

#[test]
fn an_agent_sending_the_law_reproduces_the_run_bit_for_bit() {
    for attack in ["none", "fdi"] {
        let sc = scenario(attack);
        let batch = run(&sc, None).unwrap();
        let agent = law_as_agent(&sc);
        // FDI on the agent's channel applies the target mode's law: the batch run's command
        assert_eq!(json(&batch.summary), json(&agent.summary), "{attack}");
        for (a, b) in batch.timeseries.iter().zip(&agent.timeseries) {
            assert_eq!(a.signals.u_applied.to_bits(), b.signals.u_applied.to_bits());
            assert_eq!(a.signals.u_nominal.to_bits(), b.signals.u_nominal.to_bits());
            assert_eq!(a.detection, b.detection);
        }
    }
    let fdi = run(&scenario("fdi"), None).unwrap();
    assert!(fdi.summary.attack.effective_s.is_some());
    assert!(fdi.summary.detection.unwrap().first_alarm_s.is_some());
}

#[test]
fn dos_on_the_agent_channel_holds_the_last_command_received() {
    let sc = scenario("dos");
    let onset = sc.attack.onset();
    let prepared = prepare(&sc).unwrap();
    let mut sim = Simulation::new(&sc, &prepared, true, RunRecorder::new(&sc)).unwrap();
    let mut k = 0;
    let mut before = f64::NAN; // the command sent at the last step before the onset
    while !sim.done() {
        let u = 0.001 * (k % 100) as f64;
        sim.set_ramp_rate(u).unwrap();
        if sim.time() < onset - 1e-9 {
            before = u;
        }
        sim.step().unwrap();
        k += 1;
    }
    let r = sim.into_result(None, |r| r);
    let mut during = r.timeseries.iter().filter(|s| s.signals.t >= onset);
    assert!(during.all(|s| s.signals.u_applied.to_bits() == before.to_bits()));
    let effective = r
        .summary
        .attack
        .effective_s
        .expect("the held command differs");
    assert!(effective >= onset - 1e-9);
}

#[test]
fn a_bad_ramp_rate_is_refused_naming_u() {
    let sc = scenario("none");
    let prepared = prepare(&sc).unwrap();
    let mut sim = Simulation::new(&sc, &prepared, true, ()).unwrap();
    match sim.set_ramp_rate(f64::INFINITY) {
        Err(SimError::Invalid(e)) => assert_eq!(e[0].path, "u"),
        other => panic!("{other:?}"),
    }
    assert!(sim.ramp_rate().is_none(), "nothing was installed");
}

#[test]
fn recorded_inputs_replayed_into_a_fresh_detector_give_the_run_alarms() {
    let sc = scenario("fdi");
    let prepared = prepare(&sc).unwrap();
    let mut sim = Simulation::new(&sc, &prepared, true, InputsRecorder::default()).unwrap();
    sim.run_to_end(None).unwrap();
    let alarms = sim.alarms().to_vec();
    let dt = sim.dt();
    let (_, inputs, _) = sim.finish();
    assert!(alarms.len() > 3, "the case raises alarms: {alarms:?}");
    let operator = rampguard_sim::Operator::new(rampguard_sim::knowledge(&sc).unwrap()).unwrap();
    assert_eq!(operator.knowledge().loop_dt.to_bits(), dt.to_bits());
    let mut g = operator.generator().unwrap();
    let mut d = operator.decision().unwrap();
    let mut replayed = Vec::new();
    for i in 0..inputs.len() {
        let r = g
            .step(&rampguard_detect::MonitorSample {
                t: inputs.t[i],
                sigma: inputs.sigma[i],
                u_intended: inputs.u_nominal[i],
                q_s: inputs.q_s[i],
                readings: inputs.readings_at(i),
                fresh: None,
                ramp_cap: None,
            })
            .unwrap()
            .r;
        if d.update(inputs.t[i], r).alarm {
            replayed.push(inputs.t[i]);
        }
    }
    assert_eq!(replayed, alarms);
}

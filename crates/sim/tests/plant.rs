//! `[plant]`: the road as it really is, apart from the model the operator's side uses.
//!
//! - Absent `[plant]` the road is the model (the goldens check bit-identity); with it, the run
//!   records both (`summary.plant`, `summary.model`) and differs from the matched run.
//! - The operator's side is built from the same knowledge with or without `[plant]`.
//! - The nominal twin runs the same road: an attacked run's measured causal bound is not before
//!   the attack's effective time.
//! - A sensor's true noise (`plant.sensors`) stays on the road's side: its readings follow the
//!   true level while the knowledge keeps the stated one.
//! - The triangular road conserves vehicles; `--set plant.modes[i].v_f` needs no list; bad
//!   entries are refused naming their path.

use rampguard_sim::simulation::prepare;
use rampguard_sim::{Scenario, ScenarioError, Simulation, knowledge, run};

fn fdi(sets: &[&str]) -> Result<Scenario, ScenarioError> {
    let mut all = vec!["numerics.dx=10", "numerics.order=1"];
    all.extend_from_slice(sets);
    let sets: Vec<String> = all.iter().map(ToString::to_string).collect();
    Scenario::load_with_overrides("fdi-sensors", &sets)
}

#[test]
fn the_run_records_the_road_beside_the_model_and_differs_from_the_matched_run() {
    let matched = run(&fdi(&[]).unwrap(), None).unwrap();
    let slow = run(&fdi(&["plant.tau=90"]).unwrap(), None).unwrap();
    let (p, m) = (
        slow.summary.plant.as_ref().unwrap(),
        slow.summary.model.as_ref().unwrap(),
    );
    assert_eq!((p.tau, m.tau), (90.0, 60.0));
    let mp = matched.summary.plant.as_ref().unwrap();
    assert_eq!(
        mp,
        matched.summary.model.as_ref().unwrap(),
        "no [plant]: road = model"
    );
    // the plant's outflow differs, the operator's set points do not
    let y =
        |r: &rampguard_sim::RunResult| r.timeseries.iter().map(|s| s.signals.y).collect::<Vec<_>>();
    assert_ne!(y(&matched), y(&slow));
    assert_eq!(matched.summary.modes, slow.summary.modes);
    // the nominal twin ran the same road: nothing departed before the attack took effect
    let d = slow.summary.detection.as_ref().unwrap();
    assert_eq!(d.causal_bound, "measured");
    let (bound, eff) = (
        d.earliest_visible_s.unwrap(),
        slow.summary.attack.effective_s.unwrap(),
    );
    assert!(
        bound >= eff,
        "bound {bound} before the effective time {eff}"
    );
}

#[test]
fn the_operator_side_knows_the_model_not_the_road() {
    // the loop's period is the operator's too: fixed here (by default it is the plant's CFL
    // step, which follows the road's wave speeds)
    let model = knowledge(&fdi(&["numerics.sample_dt=0.25"]).unwrap()).unwrap();
    let road = fdi(&[
        "numerics.sample_dt=0.25",
        "plant.tau=90",
        "plant.gamma=1.1",
        "plant.rho_max=0.17",
        "plant.inlet=\"lebacque\"",
        "plant.modes[2].v_f=29",
        "plant.sensors[0].noise_level=0.05",
    ])
    .unwrap();
    assert_eq!(road.plant.modes.len(), 3, "padded with empty entries");
    assert_eq!(knowledge(&road).unwrap(), model);
}

#[test]
fn a_sensors_true_noise_stays_on_the_road() {
    // the 100 m loop is noise-free in truth, stated at 2 %
    let sc = fdi(&[
        "plant.sensors[0].noise_level=0",
        "numerics.t_end=60",
        "attack.kind=none",
    ])
    .unwrap();
    assert_eq!(
        knowledge(&sc).unwrap().sensors[0].noise.level.to_bits(),
        0.02f64.to_bits()
    );
    let prepared = prepare(&sc).unwrap();
    #[derive(Debug, Clone, Default)]
    struct Gap(f64, f64, usize);
    impl rampguard_sim::Recorder for Gap {
        fn record(&mut self, s: &rampguard_sim::simulation::StepView<'_>) {
            // channels: flow_100m, speed_100m, flow_1000m
            for c in 0..2 {
                self.0 = self.0.max((s.readings[c] - s.clean[c]).abs());
            }
            self.1 = self.1.max((s.readings[2] / s.clean[2] - 1.0).abs());
            self.2 += 1;
        }
    }
    let mut sim = Simulation::new(&sc, &prepared, false, Gap::default()).unwrap();
    sim.run_to_end(None).unwrap();
    let gap = sim.recorder();
    assert!(gap.2 > 100);
    assert_eq!(gap.0.to_bits(), 0.0f64.to_bits(), "the loop reads exactly");
    assert!(
        gap.1 > 0.01 && gap.1 <= 0.02 + 1e-12,
        "the outlet keeps its 2 %: {}",
        gap.1
    );
}

#[test]
fn a_triangular_road_conserves_vehicles_and_runs_with_its_own_clock() {
    let sc = fdi(&["plant.pressure={ kind = \"triangular\", wave_speed = 24.0 }"]).unwrap();
    let r = run(&sc, None).unwrap();
    assert!(r.summary.conservation.relative_error < 1e-10);
    let p = r.summary.plant.as_ref().unwrap();
    assert_eq!(p.pressure.name(), "triangular");
    // the clock bounds the triangular waves (v_f + w), so the loop period is shorter
    let power = run(&fdi(&[]).unwrap(), None).unwrap();
    assert!(r.summary.numerics.dt < power.summary.numerics.dt);
}

#[test]
fn bad_plant_entries_are_refused_naming_their_path() {
    let paths = |sets: &[&str]| -> Vec<String> {
        let sc = fdi(sets).unwrap();
        match prepare(&sc) {
            Err(rampguard_sim::SimError::Invalid(e)) => e.into_iter().map(|e| e.path).collect(),
            other => panic!("{sets:?}: {other:?}"),
        }
    };
    assert_eq!(paths(&["plant.tau=0.5"]), ["plant.tau"]);
    assert_eq!(paths(&["plant.modes[1].v_f=nan"]), ["plant.modes[1].v_f"]);
    assert_eq!(paths(&["plant.modes=[{}, {}, {}, {}]"]), ["plant.modes"]);
    assert_eq!(
        paths(&["plant.sensors[4].noise_level=0.1"]),
        ["plant.sensors"]
    );
    assert_eq!(paths(&["plant.rho_max=0.1"]), ["plant.rho_max"]);
    assert_eq!(
        paths(&["plant.pressure={ kind = \"triangular\", wave_speed = -1.0 }"]),
        ["plant.pressure.wave_speed"]
    );
    // a road slower than the drawn offsets
    assert_eq!(
        paths(&["plant.modes[0].v_f=2"]),
        ["uncertainty.v_f.half_width"]
    );
    assert!(
        fdi(&["plant.modes[2000].v_f=2"]).is_err(),
        "padding is bounded"
    );
}

#[test]
fn campaign_axes_sweep_the_road() {
    use rampguard_sim::campaign::CampaignSpec;
    let spec = CampaignSpec::from_toml(
        r#"
base = "fdi-sensors"
seed = 3
[axes]
seeds = 2
"plant.tau" = [60.0, 90.0]
"plant.modes[2].v_f" = [29.0, 35.0]
"#,
        None,
        &["numerics.dx=10".to_string(), "numerics.order=1".to_string()],
    )
    .unwrap();
    assert_eq!(spec.combos(), 4);
    let taus: Vec<(f64, f64)> = (0..4)
        .map(|c| {
            let sc = spec.scenario(c, false).unwrap();
            let road = rampguard_sim::road::Road::of(&sc);
            (road.segment.tau, road.modes[2].v_f)
        })
        .collect();
    for want in [(60.0, 29.0), (60.0, 35.0), (90.0, 29.0), (90.0, 35.0)] {
        assert!(taus.contains(&want), "{want:?} in {taus:?}");
    }
    // the operator's side is the same in every case
    let k0 = knowledge(&spec.scenario(0, false).unwrap()).unwrap();
    for c in 1..4 {
        let k = knowledge(&spec.scenario(c, false).unwrap()).unwrap();
        assert_eq!(k.modes, k0.modes);
        assert_eq!(k.segment, k0.segment);
    }
}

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

/// A sensor's fault acts on the road's measurement only, with the documented semantics.
#[test]
fn sensor_faults_act_on_the_measured_readings_only() {
    type Row = (f64, Vec<f64>, Vec<f64>, Vec<bool>);
    #[derive(Debug, Clone, Default)]
    struct Rows(Vec<Row>);
    impl rampguard_sim::Recorder for Rows {
        fn record(&mut self, s: &rampguard_sim::simulation::StepView<'_>) {
            self.0.push((
                s.signals.t,
                s.readings.to_vec(),
                s.clean.to_vec(),
                s.fresh.to_vec(),
            ));
        }
    }
    let run_with = |fault: &str| {
        let sc = fdi(&[
            "attack.kind=none",
            "numerics.t_end=40",
            &format!("sensors[0].fault={fault}"),
        ])
        .unwrap();
        let prepared = prepare(&sc).unwrap();
        let mut sim = Simulation::new(&sc, &prepared, false, Rows::default()).unwrap();
        sim.run_to_end(None).unwrap();
        sim.recorder().0.clone()
    };
    let healthy = run_with("{ kind = \"bias\", start_s = 1000.0, value = 0.5 }");
    let at = |rows: &[Row], t: f64| rows.iter().position(|r| r.0 >= t - 1e-9).unwrap();
    let k20 = at(&healthy, 20.0);
    // stuck: from 20 s, the readings of the last sample before it
    let stuck = run_with("{ kind = \"stuck\", start_s = 20.0 }");
    for r in &stuck[k20..] {
        assert_eq!(r.1[..2], stuck[k20 - 1].1[..2]);
    }
    assert_ne!(
        stuck[k20 - 1].1[0].to_bits(),
        stuck[k20 - 2].1[0].to_bits(),
        "noisy before"
    );
    // the physics and the other sensors do not change
    for (a, b) in stuck.iter().zip(&healthy) {
        assert_eq!(a.2, b.2);
        assert_eq!(a.1[2].to_bits(), b.1[2].to_bits());
    }
    // zero, bias and drift, against the healthy run's readings, for 20 s <= t < 30 s
    let zero = run_with("{ kind = \"zero\", start_s = 20.0, end_s = 30.0 }");
    let bias = run_with("{ kind = \"bias\", start_s = 20.0, value = 0.1 }");
    let drift = run_with("{ kind = \"drift\", start_s = 20.0, value = 3.6 }");
    let k30 = at(&healthy, 30.0);
    for k in k20..k30 {
        let t = healthy[k].0;
        for c in 0..2 {
            let h = healthy[k].1[c];
            assert_eq!(zero[k].1[c].to_bits(), 0f64.to_bits());
            assert!((bias[k].1[c] - 1.1 * h).abs() <= 1e-12 * h.abs());
            let d = 1.0 + 3.6 * (t - 20.0) / 3600.0;
            assert!((drift[k].1[c] - d * h).abs() <= 1e-12 * h.abs());
        }
    }
    assert_eq!(
        zero[k30].1[0].to_bits(),
        healthy[k30].1[0].to_bits(),
        "ended"
    );
    // dropout: nothing delivered (not fresh), the last reading held; the others deliver
    let dropout = run_with("{ kind = \"dropout\", start_s = 20.0, end_s = 30.0 }");
    for row in &dropout[k20..k30] {
        assert_eq!(row.3, [false, false, true]);
        assert_eq!(row.1[..2], healthy[k20 - 1].1[..2]);
    }
    assert!(dropout[k30].3.iter().all(|&f| f) && healthy.iter().all(|r| r.3.iter().all(|&f| f)));
    // extra noise: a 20 % noise fault spreads the readings far beyond the stated 2 %
    let noisy = run_with("{ kind = \"noise\", start_s = 20.0, value = 0.2 }");
    let spread = noisy[k20..]
        .iter()
        .map(|r| (r.1[0] / r.2[0] - 1.0).abs())
        .fold(0.0, f64::max);
    assert!(spread > 0.1, "{spread}");
    // a value where the kind takes none, or none where it needs one, is refused by its path
    for bad in [
        "{ kind = \"stuck\", start_s = 20.0, value = 1.0 }",
        "{ kind = \"bias\", start_s = 20.0 }",
        "{ kind = \"bias\", start_s = 20.0, end_s = 10.0, value = 0.1 }",
    ] {
        let sc = fdi(&[&format!("sensors[0].fault={bad}")]).unwrap();
        let e = prepare(&sc).unwrap_err().to_string();
        assert!(e.contains("sensors[0].fault."), "{bad}: {e}");
    }
}

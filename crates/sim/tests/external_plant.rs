//! The operator's loop around an external road (`ExternalPlantLoop`), checked against a second
//! method: a rampguard run of the same scenario. Fed the readings, the demand and the true mode
//! the run recorded at every loop step, it must decide exactly as the run did: the same
//! intended and applied modes, the same commands, residuals and alarms, bit for bit.

use rampguard_sim::external_plant::{ExternalPlantLoop, Measurements};
use rampguard_sim::simulation::{Recorder, StepView};
use rampguard_sim::{Scenario, Simulation, prepare};

/// What the run's loop saw and decided at one step.
#[derive(Debug, Clone, PartialEq)]
struct Row {
    t: f64,
    alpha: u32,
    y_meas: f64,
    q_s: f64,
    readings: Vec<f64>,
    fresh: Vec<bool>,
    sigma: u32,
    sigma_applied: u32,
    u_nominal: f64,
    u_applied: f64,
    q_in: f64,
    r: Option<f64>,
    decision: bool,
}

#[derive(Debug, Clone, Default)]
struct Rows(Vec<Row>);

impl Recorder for Rows {
    fn record(&mut self, s: &StepView<'_>) {
        let g = &s.signals;
        self.0.push(Row {
            t: g.t,
            alpha: g.alpha,
            y_meas: g.y_meas,
            q_s: g.q_s,
            readings: s.readings.to_vec(),
            fresh: s.fresh.to_vec(),
            sigma: g.sigma,
            sigma_applied: g.sigma_applied,
            u_nominal: g.u_nominal,
            u_applied: g.u_applied,
            q_in: g.q_in,
            r: s.detection.map(|d| d.r),
            decision: s.detection.is_some_and(|d| d.decision),
        });
    }
}

fn scenario(preset: &str, sets: &[&str]) -> Scenario {
    let base = ["numerics.dx=10", "numerics.order=1"];
    let sets: Vec<String> = base.iter().chain(sets).map(ToString::to_string).collect();
    Scenario::load_with_overrides(preset, &sets).unwrap()
}

/// The run's rows and alarms.
fn run_rows(sc: &Scenario) -> (Vec<Row>, Vec<f64>) {
    let prepared = prepare(sc).unwrap();
    let mut sim = Simulation::new(sc, &prepared, true, Rows::default()).unwrap();
    sim.run_to_end(None).unwrap();
    let alarms = sim.alarms().to_vec();
    (sim.recorder().0.clone(), alarms)
}

/// The external loop fed the run's rows (an undelivered reading as `None`); its own rows.
fn external_rows(sc: &Scenario, rows: &[Row]) -> (Vec<Row>, ExternalPlantLoop) {
    let mut ext = ExternalPlantLoop::new(sc, true).unwrap();
    assert_eq!(ext.steps() + 1, rows.len());
    let mut out = Vec::with_capacity(rows.len());
    for row in rows {
        let readings: Vec<Option<f64>> = row
            .readings
            .iter()
            .zip(&row.fresh)
            .map(|(&v, &f)| f.then_some(v))
            .collect();
        let s = ext
            .step(&Measurements {
                y: Some(row.y_meas),
                q_s: Some(row.q_s),
                readings: &readings,
                mode: row.alpha,
            })
            .unwrap();
        out.push(Row {
            t: s.t,
            sigma: s.sigma,
            sigma_applied: s.sigma_applied,
            u_nominal: s.u_nominal,
            u_applied: s.u_applied,
            q_in: s.q_in,
            r: s.r,
            decision: s.alarm,
            ..row.clone()
        });
    }
    assert!(ext.done());
    (out, ext)
}

fn assert_same(sc: &Scenario) {
    let (rows, alarms) = run_rows(sc);
    let (ext_rows, ext) = external_rows(sc, &rows);
    for (a, b) in rows.iter().zip(&ext_rows) {
        assert_eq!(a, b, "{} at t = {}", sc.name, a.t);
    }
    assert_eq!(alarms, ext.alarms(), "{}", sc.name);
    // the attack acted, and was detected (the comparison is not of two idle loops)
    assert!(
        rows.iter().any(|r| r.sigma_applied != r.sigma),
        "{}",
        sc.name
    );
    assert!(!alarms.is_empty(), "{}", sc.name);
}

#[test]
fn reproduces_a_backstepping_run() {
    // a low threshold, so that the run raises alarms to compare
    assert_same(&scenario(
        "fdi",
        &["numerics.t_end=450", "decision.threshold=0.05"],
    ));
}

#[test]
fn reproduces_a_nonlinear_run_with_two_sensors_and_a_dropout() {
    let sc = scenario(
        "fdi-sensors",
        &[
            "numerics.t_end=400",
            "decision.threshold=20",
            "sensors[0].fault={ kind = \"dropout\", start_s = 150.0, end_s = 155.0 }",
        ],
    );
    // the dropout's steps are fed as `None` (5 s: shorter than the health test's 10 s, so the
    // loop stays trusted and the attack is found by both)
    let (rows, _) = run_rows(&sc);
    assert!(rows.iter().any(|r| r.fresh.iter().any(|f| !f)));
    assert_same(&sc);
}

#[test]
fn writes_a_run_directory_that_replays() {
    let sc = scenario("fdi", &["numerics.t_end=450", "decision.threshold=0.05"]);
    let (rows, _) = run_rows(&sc);
    let (_, ext) = external_rows(&sc, &rows);
    let effective = ext.effective_time().unwrap();
    let dir = std::env::temp_dir().join(format!("rampguard-ext-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let summary = ext
        .finish(&dir, Some(Some(effective + 12.5)), false)
        .unwrap();
    let det = summary.detection.as_ref().unwrap();
    assert_eq!(det.causal_bound, "measured");
    assert_eq!(det.earliest_visible_s, Some(effective + 12.5));
    let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    let back: rampguard_sim::schema::Summary = serde_json::from_str(&text).unwrap();
    assert_eq!(back.attack.effective_s, Some(effective));
    // inputs.jsonl: a header and one record per loop step, with the run's values
    let inputs = std::fs::read_to_string(dir.join("inputs.jsonl")).unwrap();
    let lines: Vec<&str> = inputs.lines().collect();
    assert_eq!(lines.len(), rows.len() + 1);
    let rec: serde_json::Value = serde_json::from_str(lines[10]).unwrap();
    assert_eq!(rec["u_nominal"].as_f64(), Some(rows[9].u_nominal));
    assert_eq!(rec["q_s"].as_f64(), Some(rows[9].q_s));
    for f in ["timeseries.csv", "scenario.toml"] {
        assert!(dir.join(f).exists(), "{f}");
    }
    // no space-time fields: the road is the other program's
    assert!(!dir.join("fields.csv").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn refuses_bad_measurements_naming_the_field() {
    let sc = scenario("fdi-sensors", &["numerics.t_end=400"]);
    let mut ext = ExternalPlantLoop::new(&sc, true).unwrap();
    let n = ext.channels().len();
    let ok = vec![Some(0.9); n];
    let mut bad = |y: Option<f64>, readings: &[Option<f64>], mode: u32| {
        ext.step(&Measurements {
            y,
            q_s: Some(0.9),
            readings,
            mode,
        })
        .unwrap_err()
        .to_string()
    };
    assert!(bad(Some(f64::NAN), &ok, 1).contains("y"));
    assert!(bad(Some(-1.0), &ok, 1).contains("y"));
    assert!(bad(Some(0.9), &ok[..1], 1).contains("readings"));
    assert!(bad(Some(0.9), &ok, 9).contains("mode"));
    let mut neg = ok.clone();
    neg[1] = Some(f64::INFINITY);
    assert!(bad(Some(0.9), &neg, 1).contains("readings[1]"));
    // nothing was taken: the loop is still at its first step
    assert!(ext.time() == 0.0 && !ext.done());
}

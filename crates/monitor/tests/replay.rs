//! A monitor fed a run's recorded inputs raises exactly the run's alarms, for every detector
//! kind and every decision rule.

use rampguard_monitor::{Monitor, MonitorSettings, stream};
use rampguard_sim::schema::InputsHeader;
use rampguard_sim::simulation::{InputsLog, InputsRecorder};
use rampguard_sim::{DetectorKind, RuleKind, Scenario, Simulation, prepare};

fn scenario(kind: DetectorKind, rule: RuleKind) -> Scenario {
    let sets: Vec<String> = [
        "numerics.dx=10",
        "numerics.order=1",
        "numerics.t_end=500",
        "decision.warmup_s=100",
    ]
    .iter()
    .map(ToString::to_string)
    .collect();
    let mut sc = Scenario::load_with_overrides("fdi", &sets).unwrap();
    sc.detector.kind = kind;
    sc.decision.rule = rule;
    // below the preset's calibrated threshold, so that the run raises alarms to compare
    sc.decision.threshold = match kind {
        DetectorKind::Backstepping => 0.05,
        DetectorKind::Nonlinear => 2.0,
    };
    if rule == RuleKind::Cusum {
        sc.decision.drift = 0.03;
        sc.decision.h = 0.05;
    }
    sc
}

/// Runs `sc`; returns its alarms and its inputs.jsonl text.
fn run(sc: &Scenario) -> (Vec<f64>, Vec<f64>, String) {
    let prepared = prepare(sc).unwrap();
    let mut sim = Simulation::new(sc, &prepared, true, InputsRecorder::default()).unwrap();
    sim.run_to_end(None).unwrap();
    let alarms = sim.alarms().to_vec();
    let header = InputsHeader::new(&sc.name, sc.seed, sim.dt(), sim.sensor_columns())
        .with_periods(rampguard_sim::build::channel_periods(sc));
    let (summary, inputs, _) = sim.finish();
    let mut text = Vec::new();
    InputsLog { header, inputs }.write_jsonl(&mut text).unwrap();
    let summary_alarms = summary.detection.unwrap().alarms;
    (alarms, summary_alarms, String::from_utf8(text).unwrap())
}

/// A line's `t` read from its text with `str::parse` (correctly rounded, as the monitor reads
/// numbers; serde_json's default parser may be 1 ulp off).
fn exact_t(line: &str) -> f64 {
    let m: std::collections::HashMap<String, Box<serde_json::value::RawValue>> =
        serde_json::from_str(line).unwrap();
    m["t"].get().parse().unwrap()
}

fn raised(out: &[u8]) -> (Vec<f64>, serde_json::Value) {
    let lines: Vec<serde_json::Value> = std::str::from_utf8(out)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let end = lines.last().cloned().unwrap();
    let raised = std::str::from_utf8(out)
        .unwrap()
        .lines()
        .filter(|l| l.contains("\"event\":\"raised\""))
        .map(exact_t)
        .collect();
    (raised, end)
}

#[test]
fn the_monitor_raises_the_run_alarms_for_every_kind_and_rule() {
    for kind in DetectorKind::all() {
        for rule in [
            RuleKind::Threshold,
            RuleKind::MovingAverage,
            RuleKind::Persistence,
            RuleKind::Cusum,
        ] {
            let sc = scenario(kind, rule);
            let (alarms, summary_alarms, text) = run(&sc);
            assert!(
                !alarms.is_empty(),
                "{kind:?} {rule:?}: the case raises alarms"
            );
            assert_eq!(
                alarms, summary_alarms,
                "{kind:?} {rule:?}: all after the warm-up"
            );
            let mut m = Monitor::new(
                rampguard_sim::knowledge(&sc).unwrap(),
                MonitorSettings::default(),
            )
            .unwrap();
            let mut out = Vec::new();
            assert!(stream::run(&mut m, text.as_bytes(), &mut out, false).unwrap());
            let (raised, end) = raised(&out);
            // bit for bit: the same doubles
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&raised), bits(&alarms), "{kind:?} {rule:?}");
            assert_eq!(m.alarms(), alarms.as_slice());
            assert_eq!(end["refused"], 0);
            assert_eq!(end["alarms"], alarms.len());
            assert_eq!(end["records"], text.lines().count() - 1);
        }
    }
}

#[test]
fn every_sample_gets_a_line_with_every_and_the_alarm_state_follows_the_rule() {
    let sc = scenario(DetectorKind::Backstepping, RuleKind::MovingAverage);
    let (alarms, _, text) = run(&sc);
    let mut m = Monitor::new(
        rampguard_sim::knowledge(&sc).unwrap(),
        MonitorSettings {
            residuals: true,
            ..MonitorSettings::default()
        },
    )
    .unwrap();
    let mut out = Vec::new();
    stream::run(&mut m, text.as_bytes(), &mut out, true).unwrap();
    let text_lines: Vec<&str> = std::str::from_utf8(&out).unwrap().lines().collect();
    let lines: Vec<serde_json::Value> = text_lines
        .iter()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let records = text.lines().count() - 1;
    assert_eq!(
        lines.len(),
        records + 1,
        "one line per record, then the end line"
    );
    let mut state = false;
    let mut raises = Vec::new();
    for (l, text) in lines[..records].iter().zip(&text_lines) {
        let alarm = l["alarm"].as_bool().unwrap();
        if alarm && !state {
            raises.push(exact_t(text));
            assert_eq!(l["event"], "raised");
        }
        state = alarm;
        assert_eq!(l["residuals"].as_object().unwrap().len(), 3);
        assert!(l["hypothesis"].as_str().unwrap().parse::<u32>().is_ok());
    }
    assert_eq!(raises, alarms);
}

/// A dropped-out 100 m loop (its readings `null` in the feed) and a stuck one: the monitor's
/// lines say `sensor_fault` naming sensor 0 from the isolation on, with one `sensor_fault`
/// event, and raise no alarm; the batch run's summary says the same.
#[test]
fn the_monitor_diagnoses_a_failed_loop_as_the_run_does() {
    for kind in ["dropout", "stuck"] {
        let sets: Vec<String> = [
            "numerics.dx=10",
            "numerics.order=1",
            "numerics.t_end=420",
            "attack.kind=\"none\"",
            &format!("sensors[0].fault={{kind=\"{kind}\", start_s=310.0}}"),
        ]
        .iter()
        .map(ToString::to_string)
        .collect();
        let sc = Scenario::load_with_overrides("fdi-sensors", &sets).unwrap();
        let prepared = prepare(&sc).unwrap();
        let mut sim = Simulation::new(&sc, &prepared, true, InputsRecorder::default()).unwrap();
        sim.run_to_end(None).unwrap();
        let header = InputsHeader::new(&sc.name, sc.seed, sim.dt(), sim.sensor_columns());
        let (summary, inputs, _) = sim.finish();
        let d = summary.detection.unwrap();
        assert_eq!(d.faulty_sensors, [0], "{kind}");
        let mut text = Vec::new();
        InputsLog { header, inputs }.write_jsonl(&mut text).unwrap();
        let text = String::from_utf8(text).unwrap();
        if kind == "dropout" {
            assert!(text.contains("null"), "the dropout is null in the feed");
        }
        let mut m = Monitor::new(
            rampguard_sim::knowledge(&sc).unwrap(),
            MonitorSettings::default(),
        )
        .unwrap();
        let mut out = Vec::new();
        stream::run(&mut m, text.as_bytes(), &mut out, false).unwrap();
        let lines: Vec<serde_json::Value> = std::str::from_utf8(&out)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        let events: Vec<&serde_json::Value> = lines
            .iter()
            .filter(|l| l["event"] == "sensor_fault")
            .collect();
        assert_eq!(events.len(), 1, "{kind}");
        let t = events[0]["t"].as_f64().unwrap();
        assert!((t - d.sensor_faults[0].t).abs() < 1.0, "{kind}: {t}");
        assert_eq!(events[0]["diagnosis"], "sensor_fault");
        assert_eq!(events[0]["faulty_sensors"], serde_json::json!([0]));
        assert!(lines.iter().all(|l| l["event"] != "raised"), "{kind}");
    }
}

#[test]
fn a_feed_with_sensor_periods_carries_nulls_and_the_monitor_raises_the_run_alarms() {
    // the loop at 100 m delivers 30 s interval averages; the outlet every loop step
    let sets: Vec<String> = [
        "numerics.dx=10",
        "numerics.order=1",
        "numerics.t_end=500",
        "decision.warmup_s=100",
        "decision.threshold=2",
        "sensors[0].period_s=30",
    ]
    .iter()
    .map(ToString::to_string)
    .collect();
    let sc = Scenario::load_with_overrides("fdi-sensors", &sets).unwrap();
    let (alarms, _, text) = run(&sc);
    assert!(!alarms.is_empty());
    let header: serde_json::Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    assert_eq!(header["periods"], serde_json::json!([30.0, 30.0, null]));
    let nulls = text
        .lines()
        .skip(1)
        .filter(|l| l.contains("\"flow_100m\":null"))
        .count();
    let records = text.lines().count() - 1;
    // deliveries at t = 0 and about every 30 s: all other records carry null for the loop
    assert!(
        nulls > records - records / 20 && nulls < records,
        "{nulls} of {records}"
    );
    let mut m = Monitor::new(
        rampguard_sim::knowledge(&sc).unwrap(),
        MonitorSettings::default(),
    )
    .unwrap();
    let mut out = Vec::new();
    assert!(stream::run(&mut m, text.as_bytes(), &mut out, false).unwrap());
    let (raised, end) = raised(&out);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&raised), bits(&alarms));
    assert_eq!(end["refused"], 0);
    assert_eq!(end["resets"], 0);
}

/// The physical meter: the feed carries what the ramp could release (`ramp_cap`) and the demand
/// the intended command is added to; the monitor fed it raises the run's alarms bit for bit.
/// The 4 h of night and morning of `day-sensors` (an empty ramp queue at night, then a queue),
/// at a low threshold so that there are alarms to compare.
#[test]
fn a_physical_meter_feed_carries_the_ramp_cap_and_the_monitor_raises_the_run_alarms() {
    let sets: Vec<String> = [
        "numerics.dx=10",
        "numerics.order=1",
        "numerics.t_end=23000",
        "decision.threshold=40",
        "attack.kind=fdi",
        "attack.onset_s=22000",
        "attack.target_mode=1",
    ]
    .iter()
    .map(ToString::to_string)
    .collect();
    let sc = Scenario::load_with_overrides("day-sensors", &sets).unwrap();
    let (alarms, _, text) = run(&sc);
    assert!(!alarms.is_empty(), "the case raises alarms");
    let second = text.lines().nth(1).unwrap();
    assert!(second.contains("\"ramp_cap\":"), "{second}");
    let mut m = Monitor::new(
        rampguard_sim::knowledge(&sc).unwrap(),
        MonitorSettings::default(),
    )
    .unwrap();
    let mut out = Vec::new();
    assert!(stream::run(&mut m, text.as_bytes(), &mut out, false).unwrap());
    let (raised, end) = raised(&out);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&raised), bits(&alarms));
    assert_eq!(end["refused"], 0);
    // without the cap the monitor expects releases an empty ramp cannot give: other alarms
    let stripped: String = text
        .lines()
        .map(|l| {
            let mut v: serde_json::Map<String, serde_json::Value> =
                serde_json::from_str(l).unwrap();
            v.remove("ramp_cap");
            serde_json::to_string(&v).unwrap() + "\n"
        })
        .collect();
    let mut m2 = Monitor::new(
        rampguard_sim::knowledge(&sc).unwrap(),
        MonitorSettings::default(),
    )
    .unwrap();
    let mut out2 = Vec::new();
    assert!(stream::run(&mut m2, stripped.as_bytes(), &mut out2, false).unwrap());
    assert!(
        m2.alarms().len() > alarms.len(),
        "{} vs {}",
        m2.alarms().len(),
        alarms.len()
    );
}

//! Bad input: every kind is answered as documented (refuse, hold, reset, stop), with a JSON
//! error line naming the line and the field, and the monitor goes on; garbage never panics.

use rampguard_monitor::{Monitor, MonitorSettings, stream};
use rampguard_sim::Scenario;
use serde_json::{Value, json};

fn scenario() -> Scenario {
    let sets: Vec<String> = [
        "numerics.dx=10",
        "numerics.order=1",
        "numerics.sample_dt=0.25",
    ]
    .iter()
    .map(ToString::to_string)
    .collect();
    Scenario::load_with_overrides("fdi", &sets).unwrap()
}

const DT: f64 = 0.25;

fn record(t: f64) -> Value {
    json!({"t": t, "sigma": 3, "u_nominal": 0.01, "q_s": 0.96, "flow_1000m": 0.95})
}

/// Runs the monitor over `lines`; returns every output line (the end line last).
fn feed(lines: &[String]) -> Vec<Value> {
    feed_with(lines, MonitorSettings::default(), true)
}

fn feed_with(lines: &[String], settings: MonitorSettings, every: bool) -> Vec<Value> {
    let mut m = Monitor::new(rampguard_sim::knowledge(&scenario()).unwrap(), settings).unwrap();
    let input = lines.join("\n");
    let mut out = Vec::new();
    stream::run(&mut m, input.as_bytes(), &mut out, every).unwrap();
    std::str::from_utf8(&out)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).expect("every output line is JSON"))
        .collect()
}

fn errors(out: &[Value]) -> Vec<&Value> {
    out.iter().filter(|l| l.get("error").is_some()).collect()
}

fn decisions(out: &[Value]) -> Vec<&Value> {
    out.iter()
        .filter(|l| l.get("alarm").is_some() && l.get("end").is_none())
        .collect()
}

#[test]
fn a_bad_line_gets_an_error_line_with_its_number_and_field_and_the_monitor_goes_on() {
    let good = |t| record(t).to_string();
    let cases: Vec<(String, &str, Option<&str>)> = vec![
        ("not json".into(), "json", None),
        ("[1, 2]".into(), "json", None),
        (
            r#"{"t": 0.5, "sigma": 3}"#.into(),
            "field",
            Some("u_nominal"),
        ),
        (
            json!({"t": "x", "sigma": 3, "u_nominal": 0.0, "q_s": 1.0}).to_string(),
            "field",
            Some("t"),
        ),
        (
            json!({"t": 0.5, "sigma": 7, "u_nominal": 0.0, "q_s": 1.0}).to_string(),
            "field",
            Some("sigma"),
        ),
        (
            json!({"t": 0.5, "sigma": 2.5, "u_nominal": 0.0, "q_s": 1.0}).to_string(),
            "field",
            Some("sigma"),
        ),
        (
            json!({"t": 0.5, "sigma": 3, "u_nominal": null, "q_s": 1.0}).to_string(),
            "field",
            Some("u_nominal"),
        ),
        (
            json!({"t": 0.5, "sigma": 3, "u_nominal": 0.0, "q_s": 1.0, "flow_1000m": "high"})
                .to_string(),
            "field",
            Some("flow_1000m"),
        ),
        (
            r#"{"t": 0.5, "t": 0.75, "sigma": 3, "u_nominal": 0.0, "q_s": 1.0}"#.into(),
            "field",
            Some("t"),
        ),
        (
            r#"{"t": 1e999, "sigma": 3, "u_nominal": 0.0, "q_s": 1.0}"#.into(),
            "field",
            Some("t"),
        ),
        (format!("{} trailing", good(0.5)), "json", None),
    ];
    for (bad, kind, field) in &cases {
        let lines = vec![good(0.0), good(DT), bad.clone(), good(2.0 * DT)];
        let out = feed(&lines);
        let e = errors(&out);
        assert_eq!(e.len(), 1, "{bad}: {out:?}");
        assert_eq!(e[0]["line"], 3, "{bad}");
        assert_eq!(e[0]["kind"], *kind, "{bad}: {}", e[0]);
        assert_eq!(e[0]["field"].as_str(), *field, "{bad}: {}", e[0]);
        assert!(!e[0]["error"].as_str().unwrap().is_empty());
        // the records around it were all taken, and nothing was held
        assert_eq!(decisions(&out).len(), 3, "{bad}");
        let end = out.last().unwrap();
        assert_eq!(end["end"], true);
        assert_eq!(
            (end["records"].clone(), end["refused"].clone()),
            (json!(3), json!(1))
        );
        assert_eq!(end["errors"][*kind], 1);
        assert_eq!(end["held_samples"], 0);
    }
}

#[test]
fn time_that_goes_backwards_or_too_little_is_refused_and_changes_nothing() {
    let lines: Vec<String> = [0.0, DT, 0.1, DT, 1.3 * DT, 2.0 * DT]
        .iter()
        .map(|&t| record(t).to_string())
        .collect();
    let out = feed(&lines);
    let e = errors(&out);
    let kinds: Vec<&str> = e.iter().map(|l| l["kind"].as_str().unwrap()).collect();
    assert_eq!(kinds, ["backwards", "backwards", "early"]);
    assert!(e.iter().all(|l| l["field"] == "t"));
    assert_eq!(
        e.iter()
            .map(|l| l["line"].as_u64().unwrap())
            .collect::<Vec<_>>(),
        [3, 4, 5]
    );
    let d = decisions(&out);
    assert_eq!(
        d.iter()
            .map(|l| l["t"].as_f64().unwrap())
            .collect::<Vec<_>>(),
        [0.0, DT, 2.0 * DT]
    );
}

#[test]
fn a_short_gap_is_held_and_a_long_gap_resets() {
    // 0, 0.25, then 1.0 (two held samples at 0.5, 0.75), then 100 and two more records on its
    // clock (a reset, confirmed by the third)
    let lines: Vec<String> = [0.0, DT, 4.0 * DT, 100.0, 100.0 + DT, 100.0 + 2.0 * DT]
        .iter()
        .map(|&t| record(t).to_string())
        .collect();
    let out = feed(&lines);
    assert!(errors(&out).is_empty(), "{out:?}");
    let d = decisions(&out);
    let ts: Vec<f64> = d.iter().map(|l| l["t"].as_f64().unwrap()).collect();
    assert_eq!(ts, [0.0, 0.25, 0.5, 0.75, 1.0, 100.0, 100.25, 100.5]);
    assert_eq!(d[2]["held"], true);
    assert_eq!(d[3]["held"], true);
    assert!(d[4].get("held").is_none());
    assert_eq!(d[0]["event"], "start");
    assert_eq!(d[5]["event"], "reset");
    assert_eq!(d[5]["gap_s"], 99.0);
    assert_eq!(d[5]["alarm"], false);
    let end = out.last().unwrap();
    assert_eq!(end["held_samples"], 2);
    assert_eq!(end["resets"], 1);
    assert_eq!(end["samples"], 8);
    assert_eq!(end["records"], 6);
}

/// The decision lines of `out` (every sample), without the line numbers.
fn samples(out: &[Value]) -> Vec<Value> {
    decisions(out)
        .into_iter()
        .map(|l| {
            let mut l = l.clone();
            l.as_object_mut().unwrap().remove("line");
            l
        })
        .collect()
}

/// 300 records every loop period, with a reading that moves (a wave on the outlet flow).
fn genuine(n: usize) -> Vec<Value> {
    (0..n)
        .map(|k| {
            let t = k as f64 * DT;
            let y = 0.95 + 0.05 * (t / 7.0).sin();
            json!({"t": t, "sigma": 3, "u_nominal": -1.24 * (y - 0.96), "q_s": 0.96, "flow_1000m": y})
        })
        .collect()
}

#[test]
fn one_record_cannot_blind_the_monitor() {
    let clean: Vec<String> = genuine(300).iter().map(ToString::to_string).collect();
    let base = feed(&clean);
    assert!(errors(&base).is_empty());
    // single records off the clock, or with impossible readings, among the genuine ones
    let hostile = [
        json!({"t": 1e9, "sigma": 3, "u_nominal": 0.0, "q_s": 0.96, "flow_1000m": 0.95}),
        json!({"t": -5.0, "sigma": 3, "u_nominal": 0.0, "q_s": 0.96, "flow_1000m": 0.95}),
        json!({"t": 1e300, "sigma": 3, "u_nominal": 0.0, "q_s": 0.96, "flow_1000m": 0.95}),
        json!({"t": 40.05, "sigma": 3, "u_nominal": 0.0, "q_s": 0.96, "flow_1000m": 1e300}),
        json!({"t": 40.05, "sigma": 3, "u_nominal": 0.0, "q_s": -1e9, "flow_1000m": 0.95}),
        json!({"t": 40.05, "sigma": 3, "u_nominal": 1e12, "q_s": 0.96, "flow_1000m": 0.95}),
        json!({"t": 40.05, "sigma": 3, "u_nominal": 0.0, "q_s": 0.96, "flow_1000m": -3.0}),
    ];
    let kinds = [
        "jump",
        "backwards",
        "jump",
        "implausible",
        "implausible",
        "implausible",
        "implausible",
    ];
    for (h, kind) in hostile.iter().zip(kinds) {
        let mut lines = clean.clone();
        lines.insert(160, h.to_string());
        let out = feed(&lines);
        let e = errors(&out);
        assert_eq!(e.len(), 1, "{h}: {e:?}");
        assert_eq!(
            (e[0]["kind"].as_str(), e[0]["line"].as_u64()),
            (Some(kind), Some(161)),
            "{h}"
        );
        assert_eq!(
            samples(&out),
            samples(&base),
            "{h}: the genuine records decide as before"
        );
        let end = out.last().unwrap();
        assert_eq!(
            (end["records"].clone(), end["resets"].clone()),
            (json!(300), json!(0)),
            "{h}"
        );
    }
    // two such records in a row cannot either
    let mut lines = clean.clone();
    lines.insert(160, hostile[0].to_string());
    let mut next = hostile[0].clone();
    next["t"] = json!(1e9 + DT);
    lines.insert(161, next.to_string());
    let out = feed(&lines);
    assert_eq!(errors(&out).len(), 2);
    assert_eq!(samples(&out), samples(&base));
}

#[test]
fn a_new_clock_is_taken_only_when_records_confirm_it() {
    // an outage of 10 s, then the feed goes on: three records confirm it (a reset at the first)
    let ts: Vec<f64> = (0..20)
        .map(|k| k as f64 * DT)
        .chain((0..5).map(|k| 15.0 + k as f64 * DT))
        .collect();
    let lines: Vec<String> = ts.iter().map(|&t| record(t).to_string()).collect();
    let out = feed(&lines);
    assert!(errors(&out).is_empty(), "{out:?}");
    let d = decisions(&out);
    assert_eq!(d.len(), 25);
    assert_eq!(
        (d[20]["event"].as_str(), d[20]["t"].as_f64()),
        (Some("reset"), Some(15.0))
    );
    // a feed that restarts at 0 (its source restarted): the same
    let ts: Vec<f64> = (0..20)
        .map(|k| 100.0 + k as f64 * DT)
        .chain((0..4).map(|k| k as f64 * DT))
        .collect();
    let lines: Vec<String> = ts.iter().map(|&t| record(t).to_string()).collect();
    let out = feed(&lines);
    assert!(errors(&out).is_empty(), "{out:?}");
    let d = decisions(&out);
    assert_eq!(
        (d[20]["event"].as_str(), d[20]["gap_s"].as_f64()),
        (Some("reset"), Some(-104.75))
    );
    // two records after the outage and the end: nothing confirmed them, both refused
    let ts = [0.0, DT, 2.0 * DT, 15.0, 15.0 + DT];
    let lines: Vec<String> = ts.iter().map(|&t| record(t).to_string()).collect();
    let out = feed(&lines);
    let e = errors(&out);
    let lines_refused: Vec<u64> = e.iter().map(|l| l["line"].as_u64().unwrap()).collect();
    assert_eq!(lines_refused, [4, 5]);
    assert!(e.iter().all(|l| l["kind"] == "jump"));
    let end = out.last().unwrap();
    assert_eq!(
        (end["records"].clone(), end["resets"].clone()),
        (json!(3), json!(0))
    );
}

#[test]
fn a_header_that_cannot_be_read_stops_the_monitor() {
    let header = json!({"rampguard": "inputs", "version": 1, "seed": 1, "dt": null,
                        "channels": ["flow_1000m"]});
    let mut m = Monitor::new(
        rampguard_sim::knowledge(&scenario()).unwrap(),
        MonitorSettings::default(),
    )
    .unwrap();
    let input = format!("{header}\n{}\n", record(0.0));
    let mut out = Vec::new();
    assert!(!stream::run(&mut m, input.as_bytes(), &mut out, true).unwrap());
    let text = String::from_utf8(out).unwrap();
    let lines: Vec<Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2, "{text}");
    assert_eq!(lines[0]["kind"], "header");
    assert!(lines[1]["stopped"].is_string());
    assert_eq!(lines[1]["records"], 0);
}

#[test]
fn a_missing_sensor_is_held_unless_it_never_had_a_value() {
    let no_sensor = |t: f64| json!({"t": t, "sigma": 3, "u_nominal": 0.0, "q_s": 0.96});
    let null_sensor =
        |t: f64| json!({"t": t, "sigma": 3, "u_nominal": 0.0, "q_s": 0.96, "flow_1000m": null});
    let lines = vec![
        no_sensor(0.0).to_string(),
        record(DT).to_string(),
        no_sensor(2.0 * DT).to_string(),
        null_sensor(3.0 * DT).to_string(),
        json!({"t": 4.0 * DT, "sigma": 3, "u_nominal": 0.0, "q_s": 0.96, "flow_1000m": 0.9,
               "extra": [1, 2], "alpha": 3})
        .to_string(),
    ];
    let out = feed(&lines);
    let e = errors(&out);
    assert_eq!(e.len(), 1);
    assert_eq!(
        (e[0]["line"].clone(), e[0]["field"].clone()),
        (json!(1), json!("flow_1000m"))
    );
    let end = out.last().unwrap();
    assert_eq!(end["held_sensors"]["flow_1000m"], 2);
    assert_eq!(end["records"], 4, "unknown keys are ignored");
}

#[test]
fn headers_apply_once_and_a_header_that_does_not_fit_stops_the_monitor() {
    let header = |dt: f64, channels: &[&str]| {
        json!({"rampguard": "inputs", "version": 1, "scenario": "fdi", "seed": 5, "dt": dt,
               "channels": channels})
        .to_string()
    };
    // a fitting header, then a second one: refused
    let lines = vec![
        header(DT, &["flow_1000m"]),
        record(0.0).to_string(),
        header(DT, &["flow_1000m"]),
        record(DT).to_string(),
    ];
    let out = feed(&lines);
    let e = errors(&out);
    assert_eq!(e.len(), 1);
    assert_eq!(
        (e[0]["line"].clone(), e[0]["kind"].clone()),
        (json!(3), json!("header"))
    );
    assert_eq!(out.last().unwrap()["records"], 2);
    // another loop period, other sensors, another format: stop at once
    for (bad, field, stops) in [
        (header(0.5, &["flow_1000m"]), "dt", true),
        (header(DT, &["flow_1000m", "speed_500m"]), "channels", true),
        (
            json!({"rampguard": "inputs", "version": 9, "dt": DT, "channels": []}).to_string(),
            "version",
            true,
        ),
        // a header that cannot be read: the feed's dt and sensors cannot be checked, so the
        // monitor stops too (it read the feed without a dt check before)
        (
            json!({"rampguard": "inputs", "dt": DT}).to_string(),
            "rampguard",
            true,
        ),
    ] {
        let out = feed(&[bad.clone(), record(0.0).to_string()]);
        let e = errors(&out);
        assert_eq!(e.len(), 1, "{bad}: {out:?}");
        assert_eq!(e[0]["field"], field, "{bad}: {}", e[0]);
        assert_eq!(e[0]["kind"], "header", "{bad}");
        let end = out.last().unwrap();
        assert_eq!(
            end["records"],
            u64::from(!stops),
            "{bad}: nothing is read after a stop"
        );
        assert_eq!(end["stopped"].is_string(), stops, "{bad}");
    }
}

#[test]
fn too_long_lines_invalid_utf8_and_blank_lines() {
    let mut m = Monitor::new(
        rampguard_sim::knowledge(&scenario()).unwrap(),
        MonitorSettings::default(),
    )
    .unwrap();
    let mut input = Vec::new();
    input.extend_from_slice(record(0.0).to_string().as_bytes());
    input.extend_from_slice(b"\n\n   \r\n");
    input.extend_from_slice(&vec![b'x'; stream::MAX_LINE_BYTES + 10]);
    input.extend_from_slice(b"\n\xff\xfe{}\n");
    input.extend_from_slice(record(DT).to_string().as_bytes());
    input.extend_from_slice(b"\r\n");
    let mut out = Vec::new();
    assert!(stream::run(&mut m, input.as_slice(), &mut out, false).unwrap());
    let lines: Vec<Value> = std::str::from_utf8(&out)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let e = errors(&lines);
    assert_eq!(e.len(), 2);
    assert_eq!(
        (e[0]["kind"].clone(), e[0]["line"].clone()),
        (json!("too_long"), json!(4))
    );
    assert_eq!(
        (e[1]["kind"].clone(), e[1]["line"].clone()),
        (json!("json"), json!(5))
    );
    let end = lines.last().unwrap();
    assert_eq!(end["lines"], 6);
    assert_eq!(end["records"], 2);
}

#[test]
fn garbage_never_panics_and_every_line_is_answered() {
    // a deterministic generator of nasty lines: random bytes, truncated and mutated records
    let mut x: u64 = 0x2545_F491_4F6C_DD1D;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    let template = record(0.0).to_string().into_bytes();
    let mut input = Vec::new();
    for i in 0..3000 {
        let mut line = match next() % 4 {
            0 => (0..next() % 80).map(|_| (next() % 256) as u8).collect(),
            1 => template[..(next() as usize % template.len())].to_vec(),
            2 => {
                let mut l = template.clone();
                let j = next() as usize % l.len();
                l[j] = b" {}[]\",:0-9e.tnx"[(next() % 16) as usize];
                l
            }
            _ => record(i as f64 * DT).to_string().into_bytes(),
        };
        line.retain(|&b| b != b'\n');
        input.extend_from_slice(&line);
        input.push(b'\n');
    }
    let mut m = Monitor::new(
        rampguard_sim::knowledge(&scenario()).unwrap(),
        MonitorSettings::default(),
    )
    .unwrap();
    let mut out = Vec::new();
    assert!(stream::run(&mut m, input.as_slice(), &mut out, true).unwrap());
    let lines: Vec<Value> = std::str::from_utf8(&out)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let end = lines.last().unwrap();
    assert_eq!(end["lines"], 3000);
    let refused = end["refused"].as_u64().unwrap();
    let records = end["records"].as_u64().unwrap();
    assert!(records > 500 && refused > 1000, "{end}");
    assert_eq!(errors(&lines).len() as u64, refused);
}

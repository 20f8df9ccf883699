//! `rampguard replay RUN_DIR | rampguard monitor ...` raises exactly the batch run's alarms
//! (summary.json's `detection.alarms`), for every detector kind, with a calibration; the
//! monitor's exit codes and its end line.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use rampguard_sim::DetectorKind;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rampguard"))
}

fn tmp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rampguard-mon-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn ok(out: Output, what: &str) -> Output {
    assert!(
        out.status.success(),
        "{what}: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// A threshold below the preset's calibrated one, so that the runs raise alarms to compare.
/// A threshold at which `kind`'s residual on the fast fdi case crosses often (backstepping:
/// veh/s; nonlinear: a log-likelihood ratio).
fn low_threshold(kind: DetectorKind) -> f64 {
    match kind {
        DetectorKind::Backstepping => 0.05,
        DetectorKind::Nonlinear => 2.0,
    }
}

const SETS: [&str; 5] = [
    "decision.threshold=0.05",
    "numerics.dx=10",
    "numerics.t_end=450",
    "decision.warmup_s=100",
    "decision.rule=moving-average",
];

fn with_sets(args: &[&str], extra: &[String]) -> Vec<String> {
    let mut v: Vec<String> = args.iter().map(ToString::to_string).collect();
    for s in SETS
        .iter()
        .map(ToString::to_string)
        .chain(extra.iter().cloned())
    {
        v.push("--set".into());
        v.push(s);
    }
    v
}

/// `replay dir | monitor <args>`: the monitor's output lines, parsed.
fn replay_into_monitor(dir: &Path, monitor_args: &[String]) -> Vec<serde_json::Value> {
    let mut replay = bin()
        .args(["replay", &dir.display().to_string()])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let monitor = bin()
        .arg("monitor")
        .args(monitor_args)
        .stdin(replay.stdout.take().unwrap())
        .output()
        .unwrap();
    assert!(replay.wait().unwrap().success());
    let monitor = ok(monitor, "monitor");
    String::from_utf8(monitor.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn summary_alarms(dir: &Path) -> Vec<f64> {
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    s["detection"]["alarms"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

fn raised(lines: &[serde_json::Value]) -> Vec<f64> {
    let mut state = false;
    let mut raised = Vec::new();
    for l in lines.iter().filter(|l| l.get("end").is_none()) {
        let alarm = l["alarm"].as_bool().expect("every decision line has alarm");
        assert!(l["t"].is_f64(), "{l}");
        if alarm && !state {
            raised.push(l["t"].as_f64().unwrap());
        }
        state = alarm;
    }
    raised
}

#[test]
fn replay_into_monitor_gives_the_batch_alarms_for_every_detector_kind() {
    for kind in DetectorKind::all() {
        let name = kind.name();
        let dir = tmp_dir(name);
        // the threshold rule: many alarms (noise after the warm-up, then the attack)
        let kind_sets = [
            format!("detector.kind={name}"),
            "decision.rule=threshold".into(),
            format!("decision.threshold={}", low_threshold(kind)),
        ];
        let args = with_sets(
            &[
                "run",
                "fdi",
                "--no-plots",
                "--out",
                &dir.display().to_string(),
            ],
            &kind_sets,
        );
        ok(bin().args(&args).output().unwrap(), "run");
        let alarms = summary_alarms(&dir);
        // (the nonlinear bank's GLR-CUSUM stays raised once it crosses: one rising edge)
        assert!(
            !alarms.is_empty(),
            "{name}: the case raises alarms: {alarms:?}"
        );
        let lines = replay_into_monitor(&dir, &with_sets(&["fdi"], &kind_sets));
        assert_eq!(raised(&lines), alarms, "{name}");
        let end = lines.last().unwrap();
        assert_eq!(end["end"], true);
        assert_eq!(end["alarms"], alarms.len());
        assert_eq!(end["refused"], 0);
        // the run's own scenario.toml names the same run
        let again = replay_into_monitor(&dir, &[dir.join("scenario.toml").display().to_string()]);
        assert_eq!(raised(&again), alarms, "{name}: from scenario.toml");
    }
}

#[test]
fn replay_into_monitor_with_a_calibration_gives_the_calibrated_alarms() {
    let dir = tmp_dir("cal");
    let cal_dir = dir.join("cal");
    let cal_out = cal_dir.display().to_string();
    let args = with_sets(
        &[
            "calibrate",
            "fdi",
            "--runs",
            "4",
            "--far",
            "0.3",
            "--basis",
            "run",
            "--out",
            &cal_out,
        ],
        &[],
    );
    ok(bin().args(&args).output().unwrap(), "calibrate");
    let cal = cal_dir.join("calibration.json");
    let run_dir = dir.join("run");
    let args = with_sets(
        &[
            "run",
            "fdi",
            "--no-plots",
            "--calibration",
            &cal.display().to_string(),
            "--out",
            &run_dir.display().to_string(),
        ],
        &["attack.onset_s=250".into()],
    );
    ok(bin().args(&args).output().unwrap(), "run");
    let alarms = summary_alarms(&run_dir);
    let monitor_args = with_sets(
        &["fdi", "--calibration", &cal.display().to_string()],
        &["attack.onset_s=250".into()],
    );
    let lines = replay_into_monitor(&run_dir, &monitor_args);
    assert_eq!(raised(&lines), alarms);
    assert_eq!(lines.last().unwrap()["alarms"], alarms.len());
    // the uncalibrated rule decides otherwise on this feed
    let plain = replay_into_monitor(
        &run_dir,
        &with_sets(&["fdi"], &["attack.onset_s=250".into()]),
    );
    assert_ne!(
        raised(&plain),
        alarms,
        "the calibration matters for this test"
    );
}

#[test]
fn the_monitor_reads_a_file_refuses_a_mismatched_feed_and_bad_options() {
    let dir = tmp_dir("opts");
    let args = with_sets(
        &[
            "run",
            "fdi",
            "--no-plots",
            "--out",
            &dir.display().to_string(),
        ],
        &[],
    );
    ok(bin().args(&args).output().unwrap(), "run");
    let inputs = dir.join("inputs.jsonl");
    // --input FILE with --every: a line per record
    let out = bin()
        .args(with_sets(
            &[
                "monitor",
                "fdi",
                "--every",
                "--input",
                &inputs.display().to_string(),
            ],
            &[],
        ))
        .output()
        .unwrap();
    let out = ok(out, "monitor --input");
    let n_records = std::fs::read_to_string(&inputs).unwrap().lines().count() - 1;
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).lines().count(),
        n_records + 1
    );
    // a feed recorded on another grid: the header stops the monitor, exit 2
    let out = bin()
        .args(["monitor", "fdi", "--input", &inputs.display().to_string()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<serde_json::Value> = stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2, "{stdout}");
    assert_eq!(lines[0]["field"], "dt");
    assert!(lines[1]["stopped"].is_string());
    assert!(String::from_utf8_lossy(&out.stderr).contains("does not fit"));
    // bad options and scenarios: exit 2 before reading
    for (args, needle) in [
        (vec!["monitor", "fdi", "--max-gap", "0"], "--max-gap"),
        (
            vec!["monitor", "fdi", "--set", "numerics.dx=-1"],
            "numerics.dx",
        ),
    ] {
        let out = bin().args(&args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(needle),
            "{args:?}"
        );
    }
    // files that cannot be read: exit 3 (the table's I/O row)
    for (args, needle) in [
        (
            vec!["monitor", "fdi", "--input", "/nonexistent/feed.jsonl"],
            "--input",
        ),
        (vec!["replay", "/nonexistent/run"], "inputs.jsonl"),
    ] {
        let out = bin().args(&args).output().unwrap();
        assert_eq!(out.status.code(), Some(3), "{args:?}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(needle),
            "{args:?}"
        );
    }
    // stdin by default, a bad line answered with its line number
    let mut child = bin()
        .args(with_sets(&["monitor", "fdi"], &[]))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(b"{\"t\": 0, \"sigma\": 3, \"u_nominal\": 0, \"q_s\": 1, \"flow_1000m\": 1}\nnot json\n")
        .unwrap();
    let out = ok(child.wait_with_output().unwrap(), "monitor stdin");
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines[0]["event"], "start");
    assert_eq!(
        (lines[1]["line"].clone(), lines[1]["kind"].clone()),
        (2.into(), "json".into())
    );
    assert_eq!(lines[2]["records"], 1);
}

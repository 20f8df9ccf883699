//! End-to-end tests of the `rampguard` binary.

use std::path::PathBuf;
use std::process::{Command, Output};

fn rampguard(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rampguard"))
        .args(args)
        .output()
        .expect("binary runs")
}

fn tmp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rampguard-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Overrides that make a preset short and coarse (events moved inside 60 s).
fn fast(preset: &str) -> Vec<&'static str> {
    let mut sets = vec![
        "numerics.t_end=60",
        "numerics.dx=10",
        "decision.warmup_s=10",
    ];
    match preset {
        "fdi" => sets.push("attack.onset_s=30"),
        "dos" => sets.extend(["schedule.changes[0].t=20", "attack.onset_s=30"]),
        "rain" => sets.push("schedule.changes[0].t=20"),
        _ => {}
    }
    sets
}

fn with_sets(mut args: Vec<String>, sets: &[&str]) -> Vec<String> {
    for s in sets {
        args.push("--set".into());
        args.push((*s).into());
    }
    args
}

fn run_ok(args: &[String]) -> Output {
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let out = rampguard(&refs);
    assert!(
        out.status.success(),
        "{args:?}: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

const PRESETS: [&str; 9] = [
    "fdi",
    "dos",
    "nominal",
    "rain",
    "equilibrium",
    "mode1",
    "mode2",
    "mode3",
    "paper-table",
];

#[test]
fn simulate_each_preset_writes_the_four_files() {
    for preset in PRESETS {
        let dir = tmp_dir(preset);
        let args = vec![
            "simulate".to_string(),
            preset.to_string(),
            "--out".into(),
            dir.display().to_string(),
        ];
        run_ok(&with_sets(args, &fast(preset)));
        for f in [
            "summary.json",
            "timeseries.csv",
            "fields.csv",
            "scenario.toml",
        ] {
            let text = std::fs::read_to_string(dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
            assert!(!text.is_empty(), "{preset}/{f}");
            if f.ends_with(".csv") {
                for line in text.lines().skip(1) {
                    for cell in line.split(',') {
                        let v: f64 = cell
                            .parse()
                            .unwrap_or_else(|_| panic!("{preset}/{f}: {line}"));
                        assert!(v.is_finite(), "{preset}/{f}: {line}");
                    }
                }
            }
        }
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["scenario"], preset);
        assert_eq!(summary["uncertainty"]["draws"]["rng"], "ChaCha8Rng");
        let err = summary["conservation"]["relative_error"].as_f64().unwrap();
        assert!(err <= 1e-10, "{preset}: {err}");
        // The resolved scenario reruns identically.
        let dir2 = tmp_dir(&format!("{preset}-rerun"));
        run_ok(&[
            "simulate".into(),
            dir.join("scenario.toml").display().to_string(),
            "--out".into(),
            dir2.display().to_string(),
        ]);
        assert_eq!(
            std::fs::read(dir.join("timeseries.csv")).unwrap(),
            std::fs::read(dir2.join("timeseries.csv")).unwrap(),
            "{preset}: rerun of scenario.toml differs"
        );
        let _ = std::fs::remove_dir_all(&dir);
        let _ = std::fs::remove_dir_all(&dir2);
    }
}

#[test]
fn presets_lists_and_prints_a_runnable_preset() {
    let out = run_ok(&["presets".into()]);
    let list = String::from_utf8(out.stdout).unwrap();
    for p in PRESETS {
        assert!(list.contains(p), "{list}");
    }
    let out = run_ok(&["presets".into(), "mode2".into()]);
    let text = String::from_utf8(out.stdout).unwrap();
    let parsed: toml::Table = toml::from_str(&text).expect("printed preset parses");
    assert_eq!(parsed["name"].as_str(), Some("mode2"));
    let dir = tmp_dir("printed");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("mode2.toml");
    std::fs::write(&file, text).unwrap();
    let args = vec![
        "simulate".to_string(),
        file.display().to_string(),
        "--out".into(),
        dir.join("out").display().to_string(),
    ];
    run_ok(&with_sets(args, &fast("mode2")));
    assert!(dir.join("out/summary.json").is_file());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_input_exits_2_naming_the_field() {
    let dir = tmp_dir("bad");
    let out = rampguard(&[
        "simulate",
        "nominal",
        "--out",
        &dir.display().to_string(),
        "--set",
        "modes[1].rho_star=0.2",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.lines().any(|l| l.contains("modes[1].rho_star")),
        "{err}"
    );
    assert!(!dir.exists());

    let out = rampguard(&["simulate", "no-such-preset"]);
    assert_eq!(out.status.code(), Some(2));

    let out = rampguard(&["simulate", "nominal", "--set", "numerics.plant=linear"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("numerics.plant"));

    let out = rampguard(&[
        "simulate",
        "nominal",
        "--set",
        "control.gains=[1.8, 2.4, 3.5]",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("control.gains[1]") && err.contains("control.gains[2]"),
        "{err}"
    );
}

#[test]
fn numerical_breakdown_exits_1() {
    // The paper's positive-feedback sign with a large gain diverges until the CFL check fails.
    let dir = tmp_dir("breakdown");
    let out = rampguard(&[
        "simulate",
        "nominal",
        "--out",
        &dir.display().to_string(),
        "--set",
        "numerics.dx=10",
        "--set",
        "control.sign=paper",
        "--set",
        "control.allow_unstable=true",
        "--set",
        "control.gains=[9.0, 9.0, 9.0]",
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("numerical breakdown"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn run_prints_the_summary() {
    let dir = tmp_dir("run");
    let mut args = vec![
        "run".to_string(),
        "--out".into(),
        dir.display().to_string(),
        "--seed".into(),
        "7".into(),
    ];
    args = with_sets(args, &fast("fdi"));
    let out = run_ok(&args);
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("fdi (seed 7)"), "{text}");
    assert!(text.contains("effective at 30.00 s"), "{text}");
    assert!(text.contains("detectors     not yet implemented"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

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
        "fdi" | "fdi-sensors" => sets.push("attack.onset_s=30"),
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
    // One default: marked once, on the default preset's line, the one `run --help` names.
    let marked: Vec<&str> = list.lines().filter(|l| l.contains("default")).collect();
    assert_eq!(marked.len(), 1, "{list}");
    assert!(marked[0].starts_with(&format!("{} ", rampguard_sim::DEFAULT_PRESET)));
    assert!(marked[0].ends_with("(default)"));
    for args in [&["--help"][..], &["run", "--help"]] {
        let help = String::from_utf8(
            run_ok(&args.iter().map(|a| a.to_string()).collect::<Vec<_>>()).stdout,
        )
        .unwrap();
        for line in help
            .lines()
            .filter(|l| l.contains("[default:") || l.contains("default preset"))
        {
            assert!(
                !line.contains("preset") || line.contains(rampguard_sim::DEFAULT_PRESET),
                "{args:?} names another default: {line}"
            );
        }
    }
    let help = String::from_utf8(run_ok(&["run".into(), "--help".into()]).stdout).unwrap();
    assert!(
        help.contains(&format!("[default: {}]", rampguard_sim::DEFAULT_PRESET)),
        "{help}"
    );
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

    // the schema offers one plant, the nonlinear ARZ one
    let out = rampguard(&["simulate", "nominal", "--set", "numerics.plant=linear"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("numerics.plant") && err.contains("arz"),
        "{err}"
    );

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
fn a_diverging_loop_is_traffic_not_a_breakdown() {
    // The paper's positive-feedback sign with a large gain diverges: the road fills to the
    // cap and empties to vacuum in turns. Vacuum is a valid ARZ state, so the run completes
    // (exit 0) and conserves vehicles; exit 1 is kept for a numerical breakdown, which no valid
    // scenario reaches (the mapping is unit-tested in src/failure.rs).
    let dir = tmp_dir("diverging");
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
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let err = summary["conservation"]["relative_error"].as_f64().unwrap();
    assert!(err <= 1e-10, "balance {err}");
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
    // the default scenario (fdi-sensors: a loop detector at 100 m, the nonlinear detector)
    args = with_sets(args, &fast("fdi-sensors"));
    let out = run_ok(&args);
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("fdi-sensors (seed 7)"), "{text}");
    assert!(text.contains("effective at 30.00 s"), "{text}");
    assert!(
        text.contains("detection     nonlinear detector, rule threshold"),
        "{text}"
    );
    assert!(text.contains("causal bound"), "{text}");
    // the main job writes the plots and the page, and the detector columns
    assert!(dir.join("report.html").is_file());
    assert!(dir.join("plots/residual.svg").is_file());
    let ts = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let header = ts.lines().next().unwrap();
    for col in [
        "r",
        "r_stat",
        "llr_mode1",
        "llr_mode2",
        "llr_mode3",
        "llr_previous",
        "best_detector",
        "alarm",
        "flow_100m",
        "speed_100m",
        "flow_1000m",
    ] {
        assert!(
            header.split(',').any(|c| c == col),
            "missing column {col}: {header}"
        );
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    for key in [
        "rule",
        "threshold",
        "first_alarm_s",
        "delay_s",
        "alarms_before_effective",
        "detected",
    ] {
        assert!(
            summary["detection"].get(key).is_some(),
            "summary.detection.{key} missing"
        );
    }
    assert!(summary["impact"]["vehicle_hours_total"].as_f64().unwrap() > 0.0);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn calibrate_writes_calibration_json_and_run_uses_it() {
    let dir = tmp_dir("calibrate");
    let args = with_sets(
        vec![
            "calibrate".to_string(),
            "fdi".into(),
            "--runs".into(),
            "4".into(),
            "--far".into(),
            "0.2".into(),
            "--rule".into(),
            "moving-average".into(),
            "--out".into(),
            dir.display().to_string(),
        ],
        &["numerics.t_end=300", "numerics.dx=10", "numerics.order=1"],
    );
    let out = run_ok(&args);
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("per sample"), "{text}");
    let cal: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("calibration.json")).unwrap())
            .unwrap();
    for key in [
        "threshold",
        "rule",
        "warmup_s",
        "basis",
        "far_target",
        "per_sample_far",
        "per_run_far",
        "runs",
        "seeds",
    ] {
        assert!(cal.get(key).is_some(), "calibration.{key} missing");
    }
    assert_eq!(cal["rule"], "moving-average");
    assert!(cal["per_sample_far"]["value"].as_f64().unwrap() <= 0.2);
    let j = cal["threshold"].as_f64().unwrap();
    // run with it: the summary reports the calibrated rule and threshold
    let run_dir = tmp_dir("run-calibrated");
    let args = with_sets(
        vec![
            "run".to_string(),
            "fdi".into(),
            "--no-plots".into(),
            "--calibration".into(),
            dir.join("calibration.json").display().to_string(),
            "--out".into(),
            run_dir.display().to_string(),
        ],
        &["numerics.t_end=400", "numerics.dx=10", "numerics.order=1"],
    );
    run_ok(&args);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run_dir.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["detection"]["rule"], "moving-average");
    assert!((summary["detection"]["threshold"].as_f64().unwrap() - j).abs() < 1e-12);
    assert!(
        !run_dir.join("report.html").exists(),
        "--no-plots draws nothing"
    );
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&run_dir);
}

#[test]
fn design_writes_both_files_for_every_preset() {
    for preset in [
        "fdi",
        "dos",
        "nominal",
        "rain",
        "equilibrium",
        "mode1",
        "mode2",
        "mode3",
        "paper-table",
    ] {
        let dir = tmp_dir(&format!("design-{preset}"));
        run_ok(&[
            "design".to_string(),
            preset.into(),
            "--out".into(),
            dir.display().to_string(),
        ]);
        let json = std::fs::read_to_string(dir.join("design.json")).unwrap();
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        assert_eq!(v["modes"].as_array().unwrap().len(), 3, "{preset}");
        // the contract's numbers are numbers (serde_json cannot write NaN or infinity)
        for m in v["modes"].as_array().unwrap() {
            assert!(m["k_crit_positive"].is_number(), "{preset}: {m}");
        }
        for i in v["indices"].as_array().unwrap() {
            for key in [
                "settling_time_s",
                "discrete_abscissa",
                "robustness_gain",
                "sensitivity_index",
                "dc_attack_gain",
            ] {
                assert!(i[key].is_number(), "{preset}: indices.{key} = {}", i[key]);
            }
        }
        let conditions = v["theorem"].as_array().unwrap().len();
        assert_eq!(conditions, 27, "{preset}: 9 pairs x 3 conditions");
        assert!(dir.join("design.md").is_file());
        assert!(
            dir.join("plots/root_locus.svg").is_file(),
            "{preset}: root locus plot"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn report_redraws_a_saved_run() {
    let dir = tmp_dir("report");
    let args = with_sets(
        vec![
            "run".to_string(),
            "--no-plots".into(),
            "--out".into(),
            dir.display().to_string(),
        ],
        &fast("fdi-sensors"),
    );
    run_ok(&args);
    assert!(!dir.join("report.html").exists());
    run_ok(&["report".to_string(), dir.display().to_string()]);
    assert!(dir.join("report.html").is_file() && dir.join("plots/control.svg").is_file());
    // a directory that is not a run is bad input
    let empty = tmp_dir("report-empty");
    std::fs::create_dir_all(&empty).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_rampguard"))
        .args(["report", &empty.display().to_string()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("summary.json"));
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&empty);
}

/// Every request for unbounded work is refused with exit 2 before any simulation, naming the
/// field that drives the count and the limit that bounds it.
#[test]
fn requests_for_unbounded_work_are_refused_before_any_work() {
    let dir = tmp_dir("work");
    let out = dir.display().to_string();
    for (args, path, limit) in [
        (
            &["simulate", "fdi", "--set", "output.fields_dt=1e-9"][..],
            "output.fields_dt",
            "limits.field_values",
        ),
        (
            &["simulate", "fdi", "--set", "numerics.dx=0.01"],
            "numerics.dx",
            "limits.cell_updates",
        ),
        (
            &["run", "fdi", "--set", "detector.dx=0.01"],
            "detector.dx",
            "limits.cell_updates",
        ),
        (
            &["simulate", "fdi", "--set", "output.dt=1e-9"],
            "output.dt",
            "limits.samples",
        ),
        (
            &["simulate", "fdi", "--set", "numerics.sample_dt=1e-6"],
            "numerics.t_end",
            "time steps",
        ),
    ] {
        let start = std::time::Instant::now();
        let mut a: Vec<&str> = args.to_vec();
        a.extend(["--out", &out]);
        let o = rampguard(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(path) && err.contains(limit), "{args:?}: {err}");
        // refused by validation: nothing was simulated nor written
        assert!(!dir.join("summary.json").exists(), "{args:?}");
        assert!(
            start.elapsed().as_secs() < 30,
            "{args:?} took {:?}",
            start.elapsed()
        );
    }
    // a limit is raised explicitly (and a bad limit is named)
    let o = rampguard(&[
        "simulate",
        "fdi",
        "--set",
        "limits.samples=0",
        "--out",
        &out,
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("limits.samples"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--out` is checked before simulating: unwritable is exit 3; a rerun of the same scenario name
/// replaces its run and says so; another scenario's outputs are refused (exit 2) unless
/// `--force`, which clears what a run writes.
#[test]
fn the_output_directory_is_checked_before_simulating() {
    let o = rampguard(&["simulate", "fdi", "--out", "/proc/rampguard-x"]);
    assert_eq!(
        o.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("/proc/rampguard-x"));

    let dir = tmp_dir("force");
    let out = dir.display().to_string();
    let fast = ["--set", "numerics.dx=20", "--set", "numerics.t_end=30"];
    let sim = |preset: &str, extra: &[&str]| {
        let mut a = vec!["simulate", preset, "--out", &out];
        a.extend(fast);
        a.extend(extra);
        rampguard(&a)
    };
    assert_eq!(sim("nominal", &[]).status.code(), Some(0));
    // the same scenario again: fine, and a stale file of a run is cleared
    std::fs::write(dir.join("report.html"), "stale").unwrap();
    assert_eq!(sim("nominal", &[]).status.code(), Some(0));
    assert!(!dir.join("report.html").exists(), "stale report cleared");
    // the same scenario name with another seed: replaced, and said so
    let before = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    let o = sim("nominal", &["--seed", "8"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(
        err.contains("earlier run of `nominal` (seed: 1 there, 8 here)")
            && err.contains("replaced"),
        "{err}"
    );
    assert_ne!(
        std::fs::read_to_string(dir.join("summary.json")).unwrap(),
        before
    );
    // another scenario: refused, named, nothing touched
    let before = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    let o = sim("mode1", &[]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--force") && err.contains("another scenario (`nominal`, not `mode1`)"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("summary.json")).unwrap(),
        before
    );
    // --force replaces it
    assert_eq!(sim("mode1", &["--force"]).status.code(), Some(0));
    assert_ne!(
        std::fs::read_to_string(dir.join("summary.json")).unwrap(),
        before
    );
    // a directory of other files is not a run's
    let other = tmp_dir("force-other");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("notes.txt"), "mine").unwrap();
    let o = rampguard(&["simulate", "nominal", "--out", &other.display().to_string()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(other.join("notes.txt").exists());
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&other);
}

/// `--threads` is bounded and negative counts name their flag.
#[test]
fn counts_on_the_command_line_are_bounded_and_named() {
    for (args, flag) in [
        (
            &[
                "campaign",
                "fdi",
                "--runs",
                "2",
                "--threads",
                "10000",
                "--out",
                "/tmp/x",
            ][..],
            "--threads",
        ),
        (
            &["campaign", "fdi", "--runs", "-1", "--out", "/tmp/x"],
            "--runs",
        ),
        (&["run", "--seed", "-1"], "--seed"),
    ] {
        let o = rampguard(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(
            String::from_utf8_lossy(&o.stderr).contains(flag),
            "{args:?}"
        );
    }
}

/// A preset's threshold was calibrated on that preset's nominal twins: `run` says so when
/// `--set` changes what the nominal statistic depends on (the sensors, the grid, ...), and not
/// when it changes only the attack or the seed (the twins are attack-free).
#[test]
fn run_flags_a_preset_threshold_that_the_overrides_outdate() {
    let dir = tmp_dir("stale-threshold");
    let d = dir.display().to_string();
    let warned = |sets: &[&str]| {
        let mut a = vec!["run", "fdi", "--no-plots", "--force", "--out", &d];
        for s in sets {
            a.extend(["--set", s]);
        }
        let o = rampguard(&a);
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert_eq!(o.status.code(), Some(0), "{sets:?}: {err}");
        err.lines()
            .find(|l| l.starts_with("warning: decision.threshold"))
            .map(str::to_string)
    };
    let w = warned(&[r#"sensors=[{position_m = 1000, measures = ["flow", "speed"]}]"#])
        .expect("a sensor change outdates the threshold");
    assert!(
        w.contains("changed its sensors") && w.contains("rampguard calibrate"),
        "{w}"
    );
    let w = warned(&["uncertainty.noise.level=0.05"]).expect("so does the noise");
    assert!(w.contains("changed its uncertainty"), "{w}");
    assert_eq!(warned(&["attack.onset_s=250", "seed=9"]), None);
    assert_eq!(warned(&["numerics.dx=10", "decision.threshold=0.2"]), None);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn version_names_the_crate_version_and_the_commit() {
    let out = run_ok(&["--version".into()]);
    let v = String::from_utf8(out.stdout).unwrap();
    let want = format!("rampguard {} (commit ", env!("CARGO_PKG_VERSION"));
    assert!(v.starts_with(&want), "{v}");
    // The commit campaigns record (`code_version`), a full hash from this checkout.
    let commit = v[want.len()..].trim_end().trim_end_matches(')');
    assert_eq!(
        format!("{}+{commit}", env!("CARGO_PKG_VERSION")),
        rampguard_sim::campaign::code_version()
    );
    // a build from a tree with uncommitted changes says so: `<commit>-dirty.<16 hex digits>`
    let (commit, dirty) = commit.split_once("-dirty.").unwrap_or((commit, ""));
    let hex = |s: &str, n: usize| s.len() == n && s.chars().all(|c| c.is_ascii_hexdigit());
    assert!(commit == "unknown" || hex(commit, 40), "{commit}");
    assert!(dirty.is_empty() || hex(dirty, 16), "{dirty}");
}

#[test]
fn completions_print_a_script_for_each_shell() {
    for (shell, marker) in [
        ("bash", "complete -F"),
        ("zsh", "#compdef rampguard"),
        ("fish", "complete -c rampguard"),
        ("elvish", "rampguard"),
        ("powershell", "Register-ArgumentCompleter"),
    ] {
        let out = run_ok(&["completions".into(), shell.into()]);
        let script = String::from_utf8(out.stdout).unwrap();
        assert!(script.contains(marker), "{shell}: no {marker}");
        for sub in ["campaign", "monitor", "presets", "completions"] {
            assert!(script.contains(sub), "{shell} script lacks {sub}");
        }
    }
    let out = rampguard(&["completions", "tcsh"]);
    assert_eq!(out.status.code(), Some(2), "an unknown shell is bad input");
}

#[test]
fn run_says_why_an_attack_never_took_effect_and_lists_what_it_wrote() {
    let dir = tmp_dir("never");
    // the DoS starts after the supervisor's last switch (none within these 60 s): nothing to
    // hold back
    let mut sets = fast("dos");
    sets.retain(|s| !s.starts_with("attack.onset_s"));
    sets.push("attack.onset_s=50");
    let args = vec![
        "run".to_string(),
        "dos".into(),
        "--out".into(),
        dir.display().to_string(),
    ];
    let out = run_ok(&with_sets(args, &sets));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains(
            "attack        dos, never effective: a DoS holds the last command received, which \
             stays the intended one until the supervisor switches, and it made no switch after \
             the onset at 50.0 s"
        ),
        "{text}"
    );
    let line = text.lines().find(|l| l.starts_with("outputs")).unwrap();
    for f in [
        "summary.json",
        "timeseries.csv",
        "fields.csv",
        "scenario.toml",
        "inputs.jsonl",
        "report.html",
        "plots/",
    ] {
        assert!(line.contains(f), "{line}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

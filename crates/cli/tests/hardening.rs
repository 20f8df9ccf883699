//! The command line's answers to hostile use (issue 19): standard output closed or full, the
//! exit-code table, shared output directories (one writer, no half-written run), names that
//! would write elsewhere, truncated files, and `rampguard check`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rampguard"))
}

fn tmp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rampguard-hard-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Coarse numerics: milliseconds per run.
const FAST: [&str; 6] = [
    "--set",
    "numerics.dx=20",
    "--set",
    "numerics.t_end=360",
    "--set",
    "numerics.order=1",
];

fn run_into(dir: &Path, extra: &[&str]) -> Output {
    bin()
        .args([
            "run",
            "fdi",
            "--no-plots",
            "--out",
            &dir.display().to_string(),
        ])
        .args(FAST)
        .args(extra)
        .output()
        .unwrap()
}

/// A closed pipe ends quietly with 141 (as a process killed by SIGPIPE); a full disk is exit 3
/// with a message, for every command that prints.
#[test]
fn a_closed_pipe_is_quiet_and_a_full_stdout_is_exit_3() {
    let closed = || {
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        writer
    };
    let dir = tmp_dir("pipe");
    let out = dir.display().to_string();
    let commands: Vec<Vec<&str>> = vec![
        vec!["presets"],
        vec!["presets", "fdi"],
        vec!["check", "fdi"],
        vec!["run", "fdi", "--no-plots", "--force", "--out", &out],
    ];
    for args in &commands {
        let args: Vec<&str> = args.iter().copied().chain(FAST).collect();
        let args = if args[0] == "presets" {
            &args[..args.len() - FAST.len()]
        } else {
            &args[..]
        };
        let o = bin().args(args).stdout(closed()).output().unwrap();
        assert_eq!(o.status.code(), Some(141), "{args:?}: {}", stderr(&o));
        assert!(
            !stderr(&o).contains("panicked") && !stderr(&o).contains("error"),
            "{args:?}: {}",
            stderr(&o)
        );
        let full = std::fs::File::create("/dev/full").unwrap();
        let o = bin().args(args).stdout(full).output().unwrap();
        assert_eq!(o.status.code(), Some(3), "{args:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("cannot write to standard output"),
            "{args:?}: {}",
            stderr(&o)
        );
    }
    // the monitor and the replay: the same
    assert_eq!(run_into(&dir, &["--force"]).status.code(), Some(0));
    let feed = dir.join("inputs.jsonl").display().to_string();
    let mut monitor = vec!["monitor", "fdi", "--every", "--input", &feed];
    monitor.extend(FAST);
    for args in [monitor, vec!["replay", &out]] {
        let o = bin().args(&args).stdout(closed()).output().unwrap();
        assert_eq!(o.status.code(), Some(141), "{args:?}: {}", stderr(&o));
        assert!(
            !stderr(&o).contains("error") && !stderr(&o).contains("panicked"),
            "{args:?}: {}",
            stderr(&o)
        );
        let full = std::fs::File::create("/dev/full").unwrap();
        let o = bin().args(&args).stdout(full).output().unwrap();
        assert_eq!(o.status.code(), Some(3), "{args:?}: {}", stderr(&o));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Files that cannot be read are exit 3 (missing, a directory), their content exit 2; the
/// monitor's output that cannot be written is exit 3.
#[test]
fn exit_codes_follow_the_table() {
    let dir = tmp_dir("codes");
    std::fs::create_dir_all(&dir).unwrap();
    let d = dir.display().to_string();
    let missing = dir.join("missing.json").display().to_string();
    let garbage = dir.join("garbage.json");
    std::fs::write(&garbage, "{\"threshold\": ").unwrap();
    let garbage = garbage.display().to_string();
    for (args, code, needle) in [
        (
            vec!["run", "fdi", "--calibration", &missing],
            3,
            "--calibration",
        ),
        (vec!["run", "fdi", "--calibration", &d], 3, "--calibration"),
        (
            vec!["run", "fdi", "--calibration", &garbage],
            2,
            "garbage.json",
        ),
        (vec!["monitor", "fdi", "--input", &missing], 3, "--input"),
        (vec!["monitor", "fdi", "--input", &d], 3, "directory"),
        (vec!["replay", &missing], 3, "inputs.jsonl"),
        (
            vec!["run", "no/such/scenario.toml"],
            3,
            "no/such/scenario.toml",
        ),
        (vec!["check", &d], 3, "cannot read"),
        (
            vec!["campaign", "no/such/campaign.toml", "--out", &d],
            3,
            "no/such",
        ),
        (vec!["run", "no-such-preset"], 2, "neither a preset"),
    ] {
        let o = bin().args(&args).output().unwrap();
        assert_eq!(o.status.code(), Some(code), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
    }
    // the monitor's decisions cannot be written: exit 3
    let mut child = bin()
        .args(["monitor", "fdi"])
        .stdin(Stdio::piped())
        .stdout(std::fs::File::create("/dev/full").unwrap())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    {
        use std::io::Write;
        let mut stdin = child.stdin.take().unwrap();
        let _ = stdin.write_all(
            b"{\"t\": 0, \"sigma\": 3, \"u_nominal\": 0, \"q_s\": 0.96, \"flow_1000m\": 0.95}\n",
        );
    }
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A second writer into a directory that is being written is refused (exit 2), whatever the
/// command; the first is not disturbed.
#[test]
fn a_second_writer_is_refused() {
    let dir = tmp_dir("lock");
    let lock = rampguard_sim::DirLock::acquire(&dir).unwrap();
    let out = dir.display().to_string();
    for args in [
        vec!["run", "fdi", "--no-plots", "--out", &out],
        vec!["simulate", "fdi", "--out", &out],
        vec!["campaign", "fdi", "--runs", "2", "--out", &out],
        vec!["campaign", "fdi", "--runs", "2", "--resume", "--out", &out],
        vec!["calibrate", "fdi", "--runs", "2", "--out", &out],
        vec!["design", "fdi", "--out", &out],
    ] {
        let o = bin().args(&args).args(FAST).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("being written by another rampguard process"),
            "{args:?}: {}",
            stderr(&o)
        );
    }
    let names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [".rampguard.lock"],
        "nothing written beside the lock"
    );
    drop(lock);
    assert_eq!(run_into(&dir, &[]).status.code(), Some(0));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Two runs started together on one new directory: one writes it, the other is refused; the
/// directory holds one complete run.
#[test]
fn two_runs_on_one_new_directory_never_mix() {
    for trial in 0..4 {
        let dir = tmp_dir(&format!("race-{trial}"));
        let spawn = |seed: &str| {
            bin()
                .args([
                    "run",
                    "fdi",
                    "--no-plots",
                    "--out",
                    &dir.display().to_string(),
                ])
                .args(FAST)
                .args(["--seed", seed])
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        };
        let (a, b) = (spawn("1"), spawn("2"));
        let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
        let codes = [a.status.code(), b.status.code()];
        assert!(codes.contains(&Some(0)), "{codes:?}");
        for (o, code) in [(&a, codes[0]), (&b, codes[1])] {
            assert!(
                code == Some(0) || code == Some(2),
                "{code:?}: {}",
                stderr(o)
            );
        }
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        let seed = summary["seed"].as_u64().unwrap();
        let toml = std::fs::read_to_string(dir.join("scenario.toml")).unwrap();
        assert!(
            toml.contains(&format!("seed = {seed}\n")),
            "one run's files only"
        );
        let inputs = std::fs::read_to_string(dir.join("inputs.jsonl")).unwrap();
        assert!(
            inputs
                .lines()
                .next()
                .unwrap()
                .contains(&format!("\"seed\":{seed}"))
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// A run that cannot write its files (a file-size limit stands in for a full disk) is exit 3
/// and leaves the directory's earlier run complete and untouched.
#[test]
fn a_failed_write_leaves_no_half_written_run() {
    let dir = tmp_dir("full");
    assert_eq!(run_into(&dir, &[]).status.code(), Some(0));
    let before = listing(&dir);
    // fields.csv is the largest file: a 64 KiB limit fails it after the small ones
    let script = format!(
        "trap '' XFSZ; ulimit -f 64; exec {} run fdi --no-plots --seed 9 --out {} {}",
        env!("CARGO_BIN_EXE_rampguard"),
        dir.display(),
        FAST.join(" ")
    );
    let o = Command::new("sh").args(["-c", &script]).output().unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("left as it was"), "{}", stderr(&o));
    assert_eq!(
        listing(&dir),
        before,
        "the earlier run, byte for byte, and nothing else"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every entry of `dir` with its bytes (a directory's: none), sorted.
fn listing(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap())
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap_or_default(),
            )
        })
        .collect();
    v.sort();
    v
}

/// A scenario name decides where a run without `--out` writes: it must be a plain file name.
#[test]
fn a_name_that_is_not_a_plain_file_name_is_refused() {
    let dir = tmp_dir("names");
    std::fs::create_dir_all(&dir).unwrap();
    for name in ["../../etc/x", "/tmp/abs", "..", "a\\b", "tab\there"] {
        let value = format!("name={}", toml::Value::String(name.to_string()));
        for cmd in ["run", "simulate", "calibrate", "design", "check"] {
            let o = bin()
                .current_dir(&dir)
                .args([cmd, "fdi", "--set", &value])
                .args(FAST)
                .output()
                .unwrap();
            assert_eq!(o.status.code(), Some(2), "{cmd} {name:?}: {}", stderr(&o));
            assert!(
                stderr(&o).contains("name = ") && stderr(&o).contains("plain file name"),
                "{cmd} {name:?}: {}",
                stderr(&o)
            );
        }
    }
    let left: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
    assert!(left.is_empty(), "nothing written: {left:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A truncated scenario file says which sections took their defaults (stderr and
/// summary.json); `check` prints the resolved scenario, which runs unchanged, and refuses an
/// invalid one.
#[test]
fn a_truncated_file_says_what_took_defaults_and_check_resolves_it() {
    let dir = tmp_dir("truncated");
    std::fs::create_dir_all(&dir).unwrap();
    let full = bin().args(["presets", "fdi"]).output().unwrap().stdout;
    let text = String::from_utf8(full).unwrap();
    let cut: String = text.lines().take(63).map(|l| format!("{l}\n")).collect();
    let file = dir.join("cut.toml");
    std::fs::write(&file, &cut).unwrap();
    let file = file.display().to_string();
    let o = bin().args(["check", &file]).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("gives no [") && err.contains("[attack]") && err.contains("took the defaults"),
        "{err}"
    );
    assert_eq!(err.lines().filter(|l| l.contains("gives no")).count(), 1);
    // the resolved scenario parses to the scenario that runs
    let resolved = String::from_utf8(o.stdout).unwrap();
    assert!(resolved.contains("[detector.nonlinear]") && resolved.contains("[limits]"));
    let a = rampguard_sim::Scenario::from_toml_str(&resolved).unwrap();
    let b = rampguard_sim::Scenario::load(&file).unwrap();
    assert_eq!(a, b);
    // a run records the defaulted sections in summary.json
    let out = dir.join("run");
    let o = bin()
        .args([
            "run",
            &file,
            "--no-plots",
            "--out",
            &out.display().to_string(),
        ])
        .args(FAST)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let defaulted: Vec<&str> = s["defaulted_sections"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert!(
        defaulted.contains(&"attack") && defaulted.contains(&"decision"),
        "{defaulted:?}"
    );
    // a complete preset: nothing defaulted, nothing said
    let o = bin().args(["check", "fdi"]).output().unwrap();
    assert!(!stderr(&o).contains("gives no"), "{}", stderr(&o));
    // invalid: exit 2 naming the field, nothing on stdout
    let o = bin()
        .args(["check", "fdi", "--set", "numerics.dx=-1"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("numerics.dx") && o.stdout.is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Small ones: the outputs line lists what was written; an invalid scenario is reported before
/// any threshold warning; a truncated or garbage inputs.jsonl is not replayed.
#[test]
fn the_printouts_and_the_replay_say_what_is_true() {
    let dir = tmp_dir("small");
    let o = run_into(&dir, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    let line = out.lines().find(|l| l.starts_with("outputs")).unwrap();
    assert!(
        !line.contains("report.html") && !line.contains("plots") && line.contains("inputs.jsonl"),
        "{line}"
    );
    let o = bin()
        .args([
            "run",
            "fdi",
            "--set",
            "numerics.dx=20",
            "--set",
            "numerics.cfl=7",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(err.starts_with("error: invalid scenario"), "{err}");
    assert!(!err.contains("warning"), "{err}");
    // replay: a truncated last line, then garbage in the middle
    let feed = dir.join("inputs.jsonl");
    let text = std::fs::read_to_string(&feed).unwrap();
    let good_len = text.len();
    std::fs::write(&feed, &text[..good_len - 10]).unwrap();
    let replay = || {
        bin()
            .args(["replay", &dir.display().to_string()])
            .output()
            .unwrap()
    };
    let o = replay();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("truncated") && o.stdout.is_empty(),
        "{}",
        stderr(&o)
    );
    let mut lines: Vec<&str> = text.lines().collect();
    lines[5] = "garbage";
    std::fs::write(&feed, lines.join("\n") + "\n").unwrap();
    let o = replay();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("line 6"), "{}", stderr(&o));
    std::fs::write(&feed, &text).unwrap();
    let o = replay();
    assert_eq!(o.status.code(), Some(0));
    assert_eq!(o.stdout, text.as_bytes());
    let _ = std::fs::remove_dir_all(&dir);
}

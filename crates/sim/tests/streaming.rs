//! A streamed run ([`rampguard_sim::run_streamed`], what `rampguard run` and `simulate` do)
//! writes the same bytes as the in-memory run written at the end ([`write_outputs`] and
//! `inputs.jsonl`): every file, for runs with and without detection, with an attack (the twin
//! stepped along for the causal bound) and without, over many drains of the recorders.

use std::path::{Path, PathBuf};

use rampguard_sim::output::{write_scenario, write_summary};
use rampguard_sim::{Scenario, run_streamed, run_with_inputs, write_outputs};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rampguard-stream-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const FILES: [&str; 5] = [
    "summary.json",
    "timeseries.csv",
    "fields.csv",
    "scenario.toml",
    "inputs.jsonl",
];

fn same_files(a: &Path, b: &Path, what: &str) {
    for f in FILES {
        let x = std::fs::read(a.join(f)).unwrap_or_else(|e| panic!("{what}: {f}: {e}"));
        let y = std::fs::read(b.join(f)).unwrap_or_else(|e| panic!("{what}: {f}: {e}"));
        assert!(!x.is_empty(), "{what}: {f} is empty");
        assert!(
            x == y,
            "{what}: {f} differs ({} against {} bytes)",
            y.len(),
            x.len()
        );
    }
}

fn check(name: &str, sets: &[&str], detect: bool) {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let sc = Scenario::load_with_overrides(name, &sets).unwrap();
    let what = format!("{name} {sets:?} detect {detect}");
    let memory = tmp(&format!("{name}-mem-{detect}"));
    let (result, inputs) = run_with_inputs(&sc, detect, None).unwrap();
    write_outputs(&memory, &result).unwrap();
    inputs.write_file(&memory.join("inputs.jsonl")).unwrap();
    let streamed = tmp(&format!("{name}-stream-{detect}"));
    let prepared = rampguard_sim::prepare(&sc).unwrap();
    let s = run_streamed(&sc, &prepared, detect, &streamed, None).unwrap();
    write_summary(&streamed, &s.summary).unwrap();
    write_scenario(&streamed, &s.scenario).unwrap();
    same_files(&memory, &streamed, &what);
    assert_eq!(s.stats.timeseries_rows, result.timeseries.len(), "{what}");
    assert_eq!(s.stats.field_rows, result.fields.len(), "{what}");
    let (lo, hi) = result
        .timeseries
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
            (lo.min(x.signals.y), hi.max(x.signals.y))
        });
    assert_eq!(s.stats.outflow_range, (lo, hi), "{what}");
    assert_eq!(
        (s.components, s.channels),
        (result.components, result.channels)
    );
    let _ = std::fs::remove_dir_all(&memory);
    let _ = std::fs::remove_dir_all(&streamed);
}

#[test]
fn a_streamed_nominal_run_writes_the_bytes_of_the_in_memory_run() {
    check("nominal", &[], false);
    check("nominal", &["output.dt=0.05"], true);
}

#[test]
fn a_streamed_attacked_run_measures_the_same_causal_bound() {
    // an attack: the twin is stepped along; the bound is in summary.json
    check("fdi-sensors", &[], true);
    check("dos-sensors", &[], true);
    // no departure at all before the end: the bound is "never"
    check("fdi-sensors", &["attack.onset_s=590"], true);
}

#[test]
fn a_streamed_day_writes_the_bytes_of_the_in_memory_day() {
    check(
        "day-sensors",
        &[
            "numerics.t_end=1800",
            "attack.kind=\"fdi\"",
            "attack.onset_s=900",
            "attack.target_mode=2",
        ],
        true,
    );
}

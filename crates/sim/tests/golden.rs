//! Golden outputs: `summary.json` and the first and last rows of `timeseries.csv` of every preset
//! at seed 1 (the day presets' first 1800 s), and `campaign.json` of `campaign fdi --runs 20`, compared with the files under
//! `tests/golden/`.
//!
//! The comparison is by key: every key (and every column) of a golden file must be present in
//! today's output with exactly the same value (numbers bit for bit, as printed by serde_json or
//! the CSV writer); keys and columns added later are allowed. Timings and provenance
//! (`spec_hash`, `version`) are left out. A golden value
//! may change only in a commit of its own that says why; regenerate with
//! `RAMPGUARD_BLESS=1 cargo test -p rampguard-sim --test golden`.

use std::path::{Path, PathBuf};

use rampguard_sim::campaign::{CampaignSpec, RunOptions, finalize, run_campaign};
use rampguard_sim::{Scenario, presets, run, write_outputs};
use serde_json::{Map, Value};

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rampguard-golden-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn bless() -> bool {
    std::env::var_os("RAMPGUARD_BLESS").is_some()
}

/// Every difference of `actual` from `golden` at `path`: a missing key, another value, another
/// length. Keys that only `actual` has are allowed.
fn diff(path: &str, golden: &Value, actual: &Value, out: &mut Vec<String>) {
    match (golden, actual) {
        (Value::Object(g), Value::Object(a)) => {
            for (k, gv) in g {
                let p = format!("{path}.{k}");
                match a.get(k) {
                    Some(av) => diff(&p, gv, av, out),
                    None => out.push(format!("{p}: missing (golden {gv})")),
                }
            }
        }
        (Value::Array(g), Value::Array(a)) => {
            if g.len() != a.len() {
                out.push(format!("{path}: length {} (golden {})", a.len(), g.len()));
                return;
            }
            for (i, (gv, av)) in g.iter().zip(a).enumerate() {
                diff(&format!("{path}[{i}]"), gv, av, out);
            }
        }
        (Value::Number(g), Value::Number(a)) => {
            let same = match (g.as_f64(), a.as_f64()) {
                (Some(x), Some(y)) => x.to_bits() == y.to_bits() || g == a,
                _ => g == a,
            };
            if !same {
                out.push(format!("{path}: {a} (golden {g})"));
            }
        }
        (g, a) => {
            if g != a {
                out.push(format!("{path}: {a} (golden {g})"));
            }
        }
    }
}

/// Compares `actual` with the golden file `name` (or writes it when blessing).
fn check(name: &str, actual: &Value) -> Vec<String> {
    let p = golden_dir().join(name);
    if bless() {
        std::fs::create_dir_all(golden_dir()).unwrap();
        std::fs::write(&p, serde_json::to_string_pretty(actual).unwrap() + "\n").unwrap();
        return Vec::new();
    }
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| {
        panic!(
            "golden file {} is missing ({e}); bless it with RAMPGUARD_BLESS=1",
            p.display()
        )
    });
    let golden: Value = serde_json::from_str(&text).unwrap();
    // today's values go through the same text -> parse path as the golden file's: serde_json's
    // default float parser may be 1 ulp off a number's text (and a dependency's
    // `float_roundtrip` feature, as the parquet build pulls in, changes it), so comparing a parsed
    // golden with an unparsed value depended on the build; the printed shortest texts are what
    // must agree
    let actual: Value = serde_json::from_str(&serde_json::to_string(actual).unwrap()).unwrap();
    let mut out = Vec::new();
    diff(name, &golden, &actual, &mut out);
    out
}

/// The first and last data rows of a CSV as `{column: text}` objects.
fn first_and_last_rows(csv: &str) -> Value {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let rows: Vec<&str> = lines.filter(|l| !l.is_empty()).collect();
    let row = |line: &str| -> Value {
        let cells: Vec<&str> = line.split(',').collect();
        assert_eq!(cells.len(), header.len(), "row width: {line}");
        Value::Object(
            header
                .iter()
                .zip(cells)
                .map(|(h, c)| (h.to_string(), Value::String(c.to_string())))
                .collect::<Map<_, _>>(),
        )
    };
    let mut m = Map::new();
    m.insert("first".into(), row(rows.first().expect("a first row")));
    m.insert("last".into(), row(rows.last().expect("a last row")));
    m.insert("rows".into(), Value::from(rows.len()));
    Value::Object(m)
}

#[test]
fn every_preset_at_seed_1_matches_its_golden_summary_and_timeseries_rows() {
    let mut problems = Vec::new();
    for name in presets::names() {
        let mut sc = Scenario::load(name).unwrap();
        sc.seed = 1;
        if presets::DAY_PRESETS.contains(&name) {
            // a day is never run in full by the default tests: its first half hour
            sc.numerics.t_end = 1800.0;
        }
        let result = run(&sc, None).unwrap_or_else(|e| panic!("preset {name}: {e}"));
        let dir = tmp(name);
        write_outputs(&dir, &result).unwrap();
        let summary: Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        problems.extend(check(&format!("{name}.summary.json"), &summary));
        let ts = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
        problems.extend(check(
            &format!("{name}.timeseries-rows.json"),
            &first_and_last_rows(&ts),
        ));
        let _ = std::fs::remove_dir_all(&dir);
    }
    assert!(
        problems.is_empty(),
        "{} golden differences:\n  {}",
        problems.len(),
        problems.join("\n  ")
    );
}

#[test]
fn campaign_fdi_20_runs_matches_its_golden_campaign_json() {
    let spec = CampaignSpec::load("fdi", Some(20), &[]).unwrap();
    let dir = tmp("campaign-fdi");
    let opts = RunOptions {
        threads: Some(2),
        ..RunOptions::default()
    };
    let run = run_campaign(&spec, &dir, &opts, None).unwrap();
    finalize(&dir, run.timings).unwrap();
    let mut rep: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("campaign.json")).unwrap()).unwrap();
    // timings and provenance (the spec hash and version change with every commit) are left out
    for k in ["timings", "spec_hash", "version"] {
        rep.as_object_mut().unwrap().remove(k);
    }
    let problems = check("campaign-fdi-20.campaign.json", &rep);
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        problems.is_empty(),
        "{} golden differences:\n  {}",
        problems.len(),
        problems.join("\n  ")
    );
}

/// The comparison itself: a changed number, a missing key and another length are caught; an added
/// key is not a difference.
#[test]
fn the_comparison_catches_changes_and_allows_new_keys() {
    let golden: Value = serde_json::json!({"a": 1.5, "b": [1, 2], "c": {"d": "x"}});
    let same_plus: Value =
        serde_json::json!({"a": 1.5, "b": [1, 2], "c": {"d": "x", "e": 3}, "f": null});
    let mut out = Vec::new();
    diff("g", &golden, &same_plus, &mut out);
    assert!(out.is_empty(), "{out:?}");
    let changed: Value = serde_json::json!({"a": 1.5000000000000002, "b": [1], "c": {}});
    diff("g", &golden, &changed, &mut out);
    assert_eq!(out.len(), 3, "{out:?}");
}

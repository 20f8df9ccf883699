//! The operator's side is built from what the operator knows, never from the road's truth (the
//! plant, the attack, the seeds, the draws): the crates that make it up cannot even name those.
//!
//! - Their manifests: no operator-side crate depends, directly or through another workspace
//!   crate, on `rampguard-sim` (the scenario, `[plant]`, the draws, the loop) or
//!   `rampguard-attack` (the adversary), nor on the output contract `rampguard-schema` (which
//!   carries the attack's outcome).
//! - Their sources: none names `Scenario`, `rampguard_sim` or `rampguard_attack`.
//!
//! So `Knowledge` is the whole input of the generators, the monitor and calibration, and the
//! compiler refuses any other.

use std::collections::BTreeMap;
use std::path::Path;

/// The operator's side: the knowledge and its builders, the detectors, the control laws and
/// the supervisor, the online monitor.
const OPERATOR_SIDE: [&str; 4] = [
    "rampguard-operator",
    "rampguard-detect",
    "rampguard-control",
    "rampguard-monitor",
];

/// What they must not reach.
const ROAD_SIDE: [&str; 3] = ["rampguard-sim", "rampguard-attack", "rampguard-schema"];

/// Every workspace crate's manifest, by package name.
fn manifests() -> BTreeMap<String, String> {
    let crates = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut out = BTreeMap::new();
    for entry in std::fs::read_dir(&crates).expect("crates/") {
        let dir = entry.expect("entry").path();
        let Ok(text) = std::fs::read_to_string(dir.join("Cargo.toml")) else {
            continue;
        };
        let name = text
            .lines()
            .find_map(|l| l.trim().strip_prefix("name = "))
            .map(|n| n.trim_matches('"').to_string())
            .expect("a package name");
        out.insert(name, text);
    }
    out
}

/// The `rampguard-*` names under `[dependencies]` (not dev- or build-dependencies).
fn dependencies(manifest: &str) -> Vec<String> {
    let mut deps = Vec::new();
    let mut in_deps = false;
    for line in manifest.lines() {
        let l = line.trim();
        if l.starts_with('[') {
            in_deps = l == "[dependencies]";
            continue;
        }
        if in_deps && let Some((name, _)) = l.split_once('=') {
            let name = name.trim().split('.').next().unwrap_or("");
            if name.starts_with("rampguard-") {
                deps.push(name.to_string());
            }
        }
    }
    deps
}

/// Every workspace crate `name` reaches through `[dependencies]`.
fn reachable(name: &str, all: &BTreeMap<String, String>) -> Vec<String> {
    let mut seen: Vec<String> = Vec::new();
    let mut todo = vec![name.to_string()];
    while let Some(n) = todo.pop() {
        for d in all.get(&n).map(|m| dependencies(m)).unwrap_or_default() {
            if !seen.contains(&d) {
                seen.push(d.clone());
                todo.push(d);
            }
        }
    }
    seen
}

#[test]
fn no_operator_side_crate_reaches_the_road_side() {
    let all = manifests();
    for name in OPERATOR_SIDE {
        assert!(all.contains_key(name), "{name} is a workspace crate");
        let reach = reachable(name, &all);
        for road in ROAD_SIDE {
            assert!(
                !reach.iter().any(|d| d == road),
                "{name} reaches {road} through [dependencies]: {reach:?}"
            );
        }
    }
    // and the road side does depend on the operator side (the check is not vacuous)
    assert!(reachable("rampguard-sim", &all).contains(&"rampguard-operator".to_string()));
    assert!(dependencies(&all["rampguard-attack"]).contains(&"rampguard-control".to_string()));
}

fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("a source directory") {
        let p = entry.expect("entry").path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// True when `word` occurs in `text` as a whole identifier.
fn names(text: &str, word: &str) -> bool {
    let ident = |c: char| c.is_alphanumeric() || c == '_';
    text.match_indices(word).any(|(i, _)| {
        let before = text[..i].chars().next_back();
        let after = text[i + word.len()..].chars().next();
        !before.is_some_and(ident) && !after.is_some_and(ident)
    })
}

#[test]
fn no_operator_side_source_names_a_scenario_the_simulation_or_an_attack() {
    let crates = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut checked = 0;
    for dir in ["operator", "detect", "control", "monitor"] {
        let mut files = Vec::new();
        rust_files(&crates.join(dir).join("src"), &mut files);
        for f in files {
            let text = std::fs::read_to_string(&f).expect("a source file");
            for word in ["Scenario", "rampguard_sim", "rampguard_attack"] {
                assert!(!names(&text, word), "{} names {word}", f.display());
            }
            checked += 1;
        }
    }
    assert!(checked > 20, "only {checked} files read");
    // the check finds what it looks for
    assert!(names("fn f(s: &Scenario)", "Scenario"));
    assert!(!names("ScenarioError", "Scenario"));
}

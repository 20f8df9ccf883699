//! The simulation crate's modules form no import cycle: one run (`run`) sits above the loop
//! (`simulation`), and the builder (`build`) and the causal bound (`causal`) use the loop
//! without the loop using them; validation sits above the scenario, its clock and its road. A
//! module `a` depends on `b` when a source file of `a` names `crate::b`, or a name the crate
//! root re-exports from `b` (`crate::Scenario` is `scenario`'s), outside a comment.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("a source directory") {
        let p = entry.expect("entry").path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The names `lib.rs` re-exports (`pub use m::{A, B}` or `pub use m::A`) -> their module `m`.
fn reexports(lib: &str) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    let flat = lib.replace('\n', " ");
    for stmt in flat.split(';') {
        let Some(rest) = stmt.trim().strip_prefix("pub use ") else {
            continue;
        };
        let Some((module, names)) = rest.split_once("::") else {
            continue;
        };
        let names = names.trim().trim_start_matches('{').trim_end_matches('}');
        for n in names.split(',') {
            let n = n.trim().rsplit("::").next().unwrap_or("").trim();
            if !n.is_empty() {
                out.insert(n.to_string(), module.trim().to_string());
            }
        }
    }
    out
}

/// Top-level module -> the top-level modules it names as `crate::x` (re-exports resolved).
fn graph() -> BTreeMap<String, BTreeSet<String>> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let alias = reexports(&std::fs::read_to_string(src.join("lib.rs")).expect("lib.rs"));
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let module = |p: &Path| {
        let rel = p.strip_prefix(&src).expect("under src");
        let first = rel.components().next().expect("a component");
        first
            .as_os_str()
            .to_string_lossy()
            .trim_end_matches(".rs")
            .to_string()
    };
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in &files {
        let m = module(f);
        if m == "lib" {
            continue;
        }
        let text = std::fs::read_to_string(f).expect("a source file");
        let deps = g.entry(m.clone()).or_default();
        for line in text.lines() {
            let code = line.split("//").next().unwrap_or("");
            for (i, _) in code.match_indices("crate::") {
                let rest = &code[i + 7..];
                // `crate::a::...`, or a group `crate::{a, b::C}` (on one line)
                let group = rest
                    .strip_prefix('{')
                    .map(|g| g.split('}').next().unwrap_or(""));
                let heads: Vec<&str> = match group {
                    Some(g) => g.split(',').collect(),
                    None => vec![rest],
                };
                for head in heads {
                    let name: String = head
                        .trim()
                        .chars()
                        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                        .collect();
                    let name = alias.get(&name).cloned().unwrap_or(name);
                    if !name.is_empty() && name != m {
                        deps.insert(name);
                    }
                }
            }
        }
    }
    let names: BTreeSet<String> = g.keys().cloned().collect();
    for deps in g.values_mut() {
        deps.retain(|d| names.contains(d));
    }
    g
}

/// A cycle through `start`, if any (depth-first search).
fn cycle(g: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        g: &BTreeMap<String, BTreeSet<String>>,
        m: &str,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(i) = path.iter().position(|p| p == m) {
            return Some(path[i..].to_vec());
        }
        if done.contains(m) {
            return None;
        }
        path.push(m.to_string());
        for d in &g[m] {
            if let Some(c) = visit(g, d, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(m.to_string());
        None
    }
    let mut done = BTreeSet::new();
    for m in g.keys() {
        if let Some(c) = visit(g, m, &mut Vec::new(), &mut done) {
            return Some(c);
        }
    }
    None
}

#[test]
fn the_simulation_crate_has_no_import_cycle() {
    let g = graph();
    assert!(g.len() > 10, "modules: {:?}", g.keys());
    assert!(g["run"].contains("simulation") && g["build"].contains("simulation"));
    assert!(!g["simulation"].contains("build") && !g["simulation"].contains("causal"));
    // re-exports are resolved: the clock reads the scenario through `crate::Scenario`
    assert!(g["clock"].contains("scenario"), "{:?}", g["clock"]);
    assert_eq!(cycle(&g), None, "{g:#?}");
    // the search finds a cycle when there is one
    let mut bad = g.clone();
    bad.get_mut("simulation").unwrap().insert("run".to_string());
    assert!(cycle(&bad).is_some());
}

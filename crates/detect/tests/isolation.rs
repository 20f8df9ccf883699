//! The detector must not see the attacks: `rampguard-detect` depends on the model only, and the
//! model does not depend on the control crate (where the attacks live).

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
            // `name = ...` or `name.workspace = true`
            let name = name.trim().split('.').next().unwrap_or("");
            deps.push(name.to_string());
        }
    }
    deps
}

#[test]
fn detect_cannot_import_the_attacks() {
    let detect = dependencies(include_str!("../Cargo.toml"));
    let model = dependencies(include_str!("../../model/Cargo.toml"));
    assert!(detect.contains(&"rampguard-model".to_string()));
    for d in detect.iter().chain(&model) {
        assert!(
            !d.starts_with("rampguard-control") && !d.starts_with("rampguard-sim"),
            "forbidden dependency {d}"
        );
    }
}

//! The report reads saved files, so it must not depend on the simulation: `rampguard report DIR`
//! redraws any saved run. Its inputs are the output contract (`rampguard-schema`) and the design
//! report (`rampguard-design`); neither may pull the simulation in.

/// The `[dependencies]` names of a manifest (`name = ...` or `name.workspace = true`).
fn dependencies(manifest: &str) -> Vec<String> {
    let mut deps = Vec::new();
    let mut in_deps = false;
    for line in manifest.lines() {
        let l = line.trim();
        if l.starts_with('[') {
            in_deps = l == "[dependencies]";
            continue;
        }
        if in_deps
            && !l.starts_with('#')
            && let Some((name, _)) = l.split_once('=')
        {
            deps.push(name.trim().split('.').next().unwrap_or("").to_string());
        }
    }
    deps
}

#[test]
fn report_reads_the_contract_without_the_simulation() {
    let report = dependencies(include_str!("../Cargo.toml"));
    for needed in ["rampguard-schema", "rampguard-design"] {
        assert!(report.contains(&needed.to_string()), "{needed}");
    }
    for (name, manifest) in [
        ("report", include_str!("../Cargo.toml")),
        ("schema", include_str!("../../schema/Cargo.toml")),
        ("design", include_str!("../../design/Cargo.toml")),
    ] {
        for d in dependencies(manifest) {
            assert!(
                d != "rampguard-sim" && d != "rampguard",
                "{name} depends on {d}"
            );
        }
    }
}

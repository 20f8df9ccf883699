//! The report builds for the paper modes and its JSON has the contract's keys and no NaN.

use rampguard_design::{DesignInputs, design_report};

#[test]
fn report_builds_for_paper_modes_and_json_has_no_nan() {
    let mut inp = DesignInputs::paper();
    inp.detector_dx = 20.0;
    let r = design_report(&inp).unwrap();
    let dir = std::env::temp_dir().join(format!("rampguard-design-test-{}", std::process::id()));
    r.write(&dir).unwrap();
    let text = std::fs::read_to_string(dir.join("design.json")).unwrap();
    let md = std::fs::read_to_string(dir.join("design.md")).unwrap();
    assert!(md.contains("# Design report"));
    for bad in ["NaN", "nan", "inf", "Infinity"] {
        assert!(!text.contains(&format!(": {bad}")), "{bad} in JSON");
    }
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let modes = v["modes"].as_array().unwrap();
    assert_eq!(modes.len(), 3);
    for m in modes {
        for k in [
            "id",
            "k",
            "k_crit_negative",
            "k_crit_positive",
            "k_crit_negative_vf_low",
            "k_crit_negative_vf_high",
            "rightmost_eigenvalue",
            "stable",
        ] {
            assert!(m.get(k).is_some(), "mode key {k}");
        }
        assert!(m["rightmost_eigenvalue"]["re"].is_f64());
    }
    let th = v["theorem"].as_array().unwrap();
    assert_eq!(th.len(), 27);
    for t in th {
        for k in [
            "alpha",
            "j",
            "condition",
            "verdict",
            "reason",
            "margin",
            "mu",
        ] {
            assert!(t.get(k).is_some(), "theorem key {k}");
        }
        assert!(["holds", "fails", "inconclusive"].contains(&t["verdict"].as_str().unwrap()));
        assert!(
            ["es_aurs", "robustness", "sensitivity"].contains(&t["condition"].as_str().unwrap())
        );
    }
    let ind = v["indices"].as_array().unwrap();
    assert_eq!(ind.len(), 3);
    for i in ind {
        for k in [
            "j",
            "settling_time_s",
            "discrete_abscissa",
            "robustness_gain",
            "sensitivity_index",
            "dc_attack_gain",
        ] {
            assert!(i[k].is_number(), "index key {k} = {}", i[k]);
        }
    }
    assert!(v["docs"].as_str().unwrap().contains("nondimensionalized"));
    println!("{md}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The root locus is negative below k_crit and positive above it (the crossing is k_crit).
#[test]
fn root_locus_changes_sign_at_the_critical_gain() {
    let mut inp = rampguard_design::DesignInputs::paper();
    inp.modes.truncate(1);
    inp.gains.truncate(1);
    let rep = rampguard_design::design_report(&inp).unwrap();
    let m = &rep.modes[0];
    let kc = m.k_crit_negative.unwrap();
    assert_eq!(m.root_locus.len(), 13);
    for p in &m.root_locus {
        if p.k < 0.95 * kc {
            assert!(p.re < 0.0, "k = {} below k_crit = {kc}: re = {}", p.k, p.re);
        }
        if p.k > 1.05 * kc {
            assert!(p.re > 0.0, "k = {} above k_crit = {kc}: re = {}", p.k, p.re);
        }
    }
}

//! The report builds for the paper modes and its JSON has the contract's keys and no NaN.

use rampguard_design::{DesignInputs, DesignReport, design_report};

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

/// `a` and `b` are the same report up to the last bit of a float (serde_json's default parser
/// may read a printed float back one ulp off; its `float_roundtrip` feature is not enabled).
fn assert_same(a: &DesignReport, b: &DesignReport) {
    fn walk(a: &serde_json::Value, b: &serde_json::Value, at: &str) {
        use serde_json::Value::{Array, Number, Object};
        match (a, b) {
            (Number(x), Number(y)) => {
                let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
                assert!(
                    (x - y).abs() <= 1e-14 * x.abs().max(y.abs()),
                    "{at}: {x} != {y}"
                );
            }
            (Array(x), Array(y)) => {
                assert_eq!(x.len(), y.len(), "{at}: lengths");
                for (i, (x, y)) in x.iter().zip(y).enumerate() {
                    walk(x, y, &format!("{at}[{i}]"));
                }
            }
            (Object(x), Object(y)) => {
                assert_eq!(
                    x.keys().collect::<Vec<_>>(),
                    y.keys().collect::<Vec<_>>(),
                    "{at}: keys"
                );
                for (k, x) in x {
                    walk(x, &y[k], &format!("{at}.{k}"));
                }
            }
            _ => assert_eq!(a, b, "{at}"),
        }
    }
    walk(
        &serde_json::to_value(a).unwrap(),
        &serde_json::to_value(b).unwrap(),
        "",
    );
}

/// What `write` wrote deserializes back into the same `DesignReport`; a non-finite index is
/// `null` in the file and NaN when read back (the file stays valid JSON and still typed).
#[test]
fn design_json_round_trips_into_design_report_with_non_finite_values_as_null() {
    let mut inp = DesignInputs::paper();
    inp.detector_dx = 20.0;
    let r = design_report(&inp).unwrap();
    let dir =
        std::env::temp_dir().join(format!("rampguard-design-roundtrip-{}", std::process::id()));
    r.write(&dir).unwrap();
    let text = std::fs::read_to_string(dir.join("design.json")).unwrap();
    let back: DesignReport = serde_json::from_str(&text)
        .unwrap_or_else(|e| panic!("design.json does not deserialize: {e}"));
    assert_same(&back, &r);

    // The same with numbers that could not be measured.
    let mut odd = r.clone();
    odd.indices[0].sensitivity_index = f64::NAN;
    odd.indices[1].robustness_gain = f64::INFINITY;
    odd.modes[2].spectral_abscissa = f64::NEG_INFINITY;
    odd.write(&dir).unwrap();
    let text = std::fs::read_to_string(dir.join("design.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert!(
        v["indices"][0]["sensitivity_index"].is_null(),
        "NaN as null"
    );
    assert!(v["indices"][1]["robustness_gain"].is_null(), "inf as null");
    assert!(v["modes"][2]["spectral_abscissa"].is_null(), "-inf as null");
    let back: DesignReport = serde_json::from_str(&text)
        .unwrap_or_else(|e| panic!("design.json with nulls does not deserialize: {e}"));
    assert!(back.indices[0].sensitivity_index.is_nan());
    assert!(back.indices[1].robustness_gain.is_nan());
    assert!(back.modes[2].spectral_abscissa.is_nan());
    // Everything else is unchanged.
    let mut restored = back.clone();
    restored.indices[0].sensitivity_index = r.indices[0].sensitivity_index;
    restored.indices[1].robustness_gain = r.indices[1].robustness_gain;
    restored.modes[2].spectral_abscissa = r.modes[2].spectral_abscissa;
    assert_same(&restored, &r);

    // design.md names the sign and the gain kind as the files do, not as Rust types.
    let md = std::fs::read_to_string(dir.join("design.md")).unwrap();
    assert!(
        md.contains("sign negative, gain kind derived,"),
        "{}",
        md.lines().nth(2).unwrap_or("")
    );
    assert!(!md.contains("Negative") && !md.contains("Derived"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `GainKind::name` and `FeedbackSign::name` are the names serde writes.
#[test]
fn gain_kind_and_sign_names_are_their_file_names() {
    use rampguard_detect::GainKind;
    use rampguard_model::FeedbackSign;
    for k in [GainKind::Derived, GainKind::Paper, GainKind::None] {
        assert_eq!(
            serde_json::to_value(k).unwrap(),
            serde_json::Value::from(k.name())
        );
    }
    for s in [FeedbackSign::Negative, FeedbackSign::Paper] {
        assert_eq!(
            serde_json::to_value(s).unwrap(),
            serde_json::Value::from(s.name())
        );
    }
}

//! Scenario schema: presets, round trip, validation rules (path + value), `--set` overrides.

use proptest::prelude::*;
use rampguard_model::samples;
use rampguard_sim::overrides::{PathSegment, parse_path, parse_value};
use rampguard_sim::presets;
use rampguard_sim::{
    AttackKind, Clock, DEFAULT_PRESET, FeedbackSign, FieldError, Scenario, ScenarioError,
    TrafficMode, apply_override,
};

fn preset(name: &str) -> Scenario {
    Scenario::load(name).unwrap_or_else(|e| panic!("{e}"))
}

fn with(name: &str, sets: &[&str]) -> Scenario {
    let sets: Vec<String> = sets.iter().map(ToString::to_string).collect();
    Scenario::load_with_overrides(name, &sets).unwrap_or_else(|e| panic!("{e}"))
}

fn errors(s: &Scenario) -> Vec<FieldError> {
    s.validate().expect_err("expected validation errors")
}

/// Asserts an error on `path` whose value text is `value`, and that the message shows both.
#[track_caller]
fn assert_field_error(s: &Scenario, path: &str, value: &str) -> FieldError {
    let errs = errors(s);
    let e = errs
        .iter()
        .find(|e| e.path == path)
        .unwrap_or_else(|| panic!("no error on {path}; got {errs:#?}"));
    assert_eq!(e.value, value, "value text of {path}");
    let msg = e.to_string();
    assert!(
        msg.starts_with(&format!("{path} = {value} ")),
        "message `{msg}` must name {path} and {value}"
    );
    e.clone()
}

/// `nominal` with overrides, expected to fail exactly on `path` with `value`.
#[track_caller]
fn rule(sets: &[&str], path: &str, value: &str) -> FieldError {
    assert_field_error(&with("nominal", sets), path, value)
}

// --------------------------------------------------------------------------------- presets

#[test]
fn every_preset_parses_and_validates() {
    assert!(presets::names().len() >= 9);
    for name in presets::names() {
        let s = preset(name);
        assert_eq!(s.name, name);
        assert!(!s.description.is_empty(), "{name} has a description");
        let warnings = s
            .validate()
            .unwrap_or_else(|e| panic!("{name}: {}", ScenarioError::Invalid(e)));
        if name == "paper-table" {
            assert_eq!(warnings.len(), 3, "{warnings:?}");
            for (i, w) in warnings.iter().enumerate() {
                assert_eq!(w.path, format!("modes[{i}].v_star"));
                assert!(w.message.contains("not the equilibrium"), "{w}");
            }
        } else {
            assert!(warnings.is_empty(), "{name}: {warnings:?}");
        }
    }
}

#[test]
fn presets_carry_the_paper_segment_modes_and_gains() {
    let paper: Vec<TrafficMode> = samples::paper_modes();
    for name in presets::names() {
        let s = preset(name);
        assert_eq!(s.segment, samples::paper_segment(), "{name}");
        // Table II's gains only in paper-table; elsewhere <= 0.75 k_crit at the worst v_f.
        let gains = if name == "paper-table" {
            samples::PAPER_GAINS.to_vec()
        } else {
            vec![1.8, 1.64, 1.24]
        };
        assert_eq!(s.control.gains, gains, "{name}");
        assert_eq!(s.control.allow_unstable, name == "paper-table", "{name}");
        assert_eq!(s.control.sign, FeedbackSign::Negative, "{name}");
        let t_end = if presets::DAY_PRESETS.contains(&name) {
            86400.0
        } else {
            600.0
        };
        assert!((s.numerics.t_end - t_end).abs() < 1e-12, "{name}");
        if name == "paper-table" {
            let table: Vec<TrafficMode> = samples::paper_table_modes();
            assert_eq!(s.modes, table);
        } else {
            assert_eq!(s.modes, paper, "{name}");
        }
    }
}

#[test]
fn preset_case_studies_are_as_specified() {
    assert_eq!(DEFAULT_PRESET, "fdi-sensors");
    assert_eq!(presets::names()[0], DEFAULT_PRESET);
    assert!(presets::get("no-such").is_none());

    let fdi = preset("fdi");
    assert_eq!(fdi.schedule.initial_mode, 3);
    assert!(fdi.schedule.changes.is_empty());
    assert_eq!(fdi.attack.kind, AttackKind::Fdi);
    assert_eq!(fdi.attack.onset_s, Some(300.0));
    assert_eq!(fdi.attack.target_mode, Some(2));
    assert_eq!((fdi.numerics.dx, fdi.numerics.order), (2.5, 2));

    let dos = preset("dos");
    assert_eq!(dos.schedule.initial_mode, 2);
    assert_eq!(dos.schedule.changes.len(), 1);
    assert_eq!(
        (dos.schedule.changes[0].t, dos.schedule.changes[0].mode),
        (210.0, 1)
    );
    assert_eq!(dos.attack.kind, AttackKind::Dos);
    assert_eq!(dos.attack.onset_s, Some(250.0));
    assert!(((dos.supervisor.identification_delay_s) - (40.0)).abs() <= 1e-12);
    assert!(((dos.numerics.dx) - (2.5)).abs() <= 1e-12);

    let rain = preset("rain");
    assert_eq!(rain.schedule.changes, dos.schedule.changes);
    assert_eq!(rain.attack.kind, AttackKind::None);

    let nominal = preset("nominal");
    assert_eq!(
        (nominal.schedule.initial_mode, nominal.numerics.dx),
        (2, 5.0)
    );
    assert!(nominal.uncertainty.enabled && nominal.attack.kind == AttackKind::None);

    // a day: 24 h, two rain episodes (mode 1), at least six changes, the physical meter, peaks
    // near capacity (mode 2's 0.04 v_f = 1.12 veh/s = 4032 veh/h), night at 10-20 % of it
    for name in presets::DAY_PRESETS {
        let d = preset(name);
        assert_eq!(
            d.control.meter,
            rampguard_sim::MeterKind::Physical,
            "{name}"
        );
        assert!(d.schedule.changes.len() >= 6, "{name}");
        let rains = d.schedule.changes.iter().filter(|c| c.mode == 1).count();
        assert!(rains >= 2, "{name}: {rains} rain episodes");
        assert_eq!(d.attack.kind, AttackKind::None, "{name}");
        let demand = d.demand.as_ref().expect("a day has a [demand]");
        let total = |t: f64| {
            let at = |p: &[[f64; 2]]| rampguard_sim::demand::Profile::new(p).at(t) * 3600.0;
            at(&demand.mainline) + at(&demand.ramp)
        };
        let cap = 4032.0;
        let peak = (0..=86400)
            .step_by(600)
            .map(|t| total(t as f64))
            .fold(0.0, f64::max);
        assert!(
            (0.9 * cap..=1.05 * cap).contains(&peak),
            "{name}: peak {peak} veh/h"
        );
        for t in [7200.0, 10800.0, 14400.0] {
            let night = demand.mainline_profile().at(t) * 3600.0 / cap;
            assert!(
                (0.1..=0.2).contains(&night),
                "{name}: night {night} at {t} s"
            );
        }
    }

    let eq = preset("equilibrium");
    assert!(!eq.uncertainty.enabled);
    assert!(((eq.initial.perturbation) - (0.0)).abs() <= 1e-12);

    for k in 1..=3u32 {
        let s = preset(&format!("mode{k}"));
        assert_eq!(s.schedule.initial_mode, k);
        assert!(s.schedule.changes.is_empty() && s.uncertainty.enabled);
    }
}

#[test]
fn round_trip_every_preset() {
    for name in presets::names() {
        let s = preset(name);
        let text = s.to_toml_string().unwrap();
        let back = Scenario::from_toml_str(&text).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(back, s, "{name}:\n{text}");
    }
}

#[test]
fn round_trip_default_and_optional_keys() {
    let s = Scenario::default();
    assert_eq!(
        Scenario::from_toml_str(&s.to_toml_string().unwrap()).unwrap(),
        s
    );
    assert_eq!(
        Scenario::from_toml_str("").unwrap(),
        s,
        "empty document = defaults"
    );
    s.validate().unwrap();
    let s = with(
        "fdi",
        &[
            "numerics.dt=0.05",
            "control.u_min=-1.0",
            "control.u_max=2.0",
            "detector.dx=5.0",
            "attack.end_s=400.0",
            "attack.kind=replay",
            "attack.record_start_s=100.0",
            "attack.record_end_s=200.0",
            "uncertainty.noise.kind=gaussian",
            "decision.rule=moving-average",
            "numerics.inlet=lebacque",
        ],
    );
    assert_eq!(
        Scenario::from_toml_str(&s.to_toml_string().unwrap()).unwrap(),
        s
    );
}

#[test]
fn load_accepts_a_file_path_and_lists_presets_otherwise() {
    let dir = std::env::temp_dir().join(format!("rampguard-sim-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("mine.toml");
    std::fs::write(&file, presets::get("rain").unwrap()).unwrap();
    let s = Scenario::load(file.to_str().unwrap()).unwrap();
    assert_eq!(s, preset("rain"));

    std::fs::write(&file, "seed = 1\n[segment]\nlenght = 3.0\n").unwrap();
    let e = Scenario::load(file.to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("mine.toml") && e.contains("lenght") && e.contains("line 3"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).ok();

    let e = Scenario::load("no-such-preset").unwrap_err();
    let msg = e.to_string();
    for name in presets::names() {
        assert!(msg.contains(name), "{msg}");
    }
    assert!(matches!(e, ScenarioError::UnknownSpec { .. }));
    // a path that cannot be read is an I/O failure, not a bad name
    for path in ["no/such/file.toml", "missing.toml", "/"] {
        let e = Scenario::load(path).unwrap_err();
        assert!(matches!(e, ScenarioError::Io { .. }), "{path}: {e:?}");
    }
    assert!(
        !msg.contains("did you mean"),
        "nothing near `no-such-preset`: {msg}"
    );
}

#[test]
fn unknown_preset_names_get_the_near_misses() {
    for (typo, want) in [
        ("fdii", &["fdi"][..]),
        ("FDI", &["fdi"]),
        ("fdi-sensor", &["fdi-sensors"]),
        ("dos_sensors", &["dos-sensors"]),
        ("rian", &["rain"]),
        ("mode", &["mode1", "mode2", "mode3"]),
    ] {
        assert_eq!(presets::suggest(typo), want, "{typo}");
    }
    for far in ["fdi", "x", "", "no-such-preset", "equilibriumXYZ"] {
        assert!(
            presets::suggest(far).is_empty(),
            "{far}: {:?}",
            presets::suggest(far)
        );
    }
    let msg = Scenario::load("fdii").unwrap_err().to_string();
    assert!(
        msg.contains(
            "`fdii` is neither a preset nor a scenario file (did you mean `fdi`?); presets: "
        ),
        "{msg}"
    );
    let msg = ScenarioError::unknown_preset("mode").to_string();
    assert!(
        msg.starts_with(
            "unknown preset `mode` (did you mean `mode1`, `mode2` or `mode3`?); presets: "
        ),
        "{msg}"
    );
}

#[test]
fn mode_paths_take_the_id_form_and_messages_say_which_id_an_index_is() {
    // modes[id=2] is modes[1]: the same scenario either way.
    let by_id = Scenario::load_with_overrides("fdi", &["modes[id=2].v_f=30".into()]).unwrap();
    let by_index = Scenario::load_with_overrides("fdi", &["modes[1].v_f=30".into()]).unwrap();
    assert_eq!(by_id, by_index);
    assert!((by_id.modes[1].v_f - 30.0).abs() < 1e-12);
    assert_eq!(by_id.modes[1].id, 2);
    // A whole-mode replacement and a string key work too.
    let mut tree = toml::Value::Table(toml::from_str(presets::get("fdi").unwrap()).unwrap());
    apply_override(&mut tree, "modes[id=3].name=\"busy\"").unwrap();
    assert_eq!(tree["modes"][2]["name"].as_str(), Some("busy"));
    apply_override(&mut tree, "modes[name=busy].v_f=33").unwrap();
    assert_eq!(tree["modes"][2]["v_f"].as_integer(), Some(33));
    assert_eq!(
        parse_path("modes[id=2].v_f").unwrap(),
        vec![
            PathSegment::Key("modes".into()),
            PathSegment::Select {
                key: "id".into(),
                value: "2".into()
            },
            PathSegment::Key("v_f".into()),
        ]
    );
    // No such id: the error names the ids there are.
    let e = Scenario::load_with_overrides("fdi", &["modes[id=4].v_f=30".into()])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("no element of `modes` has id = 4 (its id values: 1, 2, 3)"),
        "{e}"
    );
    // An index past the end says indices are 0-based and lists the ids.
    let e = Scenario::load_with_overrides("fdi", &["modes[3].v_f=30".into()])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("(0-based; their ids: 1, 2, 3; `modes[id=N]` selects by id)"),
        "{e}"
    );
    for bad in ["modes[id=].v_f=1", "modes[=2].v_f=1", "modes[x y=2].v_f=1"] {
        let e = Scenario::load_with_overrides("fdi", &[bad.into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad selector"), "{bad}: {e}");
    }
    // A validation problem in modes[i] says which mode id that is.
    let e = ScenarioError::Invalid(vec![rampguard_sim::FieldError {
        path: "modes[1].v_f".into(),
        value: "-3".into(),
        rule: "must be > 0".into(),
    }])
    .to_string();
    assert!(
        e.contains("modes[1].v_f = -3 must be > 0 (modes[1] is the mode with id 2: indices are 0-based, modes[id=2] selects by id)"),
        "{e}"
    );
}

#[test]
fn parse_errors_carry_line_column_and_key() {
    let e = Scenario::from_toml_str("seed = 1\n\n[numerics]\nt_end = 600.0\ndxx = 2.5\n")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("line 5") && e.contains("column 1") && e.contains("dxx"),
        "{e}"
    );
    let e = Scenario::from_toml_str("[segment\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("line 1"), "{e}");
    let e = Scenario::from_toml_str("[attack]\nkind = \"ddos\"\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("ddos") && e.contains("line 2"), "{e}");
    let e = Scenario::from_toml_str("[[modes]]\nid = 1\nv_f = 20.0\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("rho_star"), "missing required key named: {e}");
}

// ------------------------------------------------------------------------------ validation

#[test]
fn rule_segment_parameters_finite_positive() {
    rule(&["segment.length=-1.0"], "segment.length", "-1.0");
    rule(&["segment.rho_max=0.0"], "segment.rho_max", "0.0");
    rule(&["segment.gamma=nan"], "segment.gamma", "NaN");
    let e = rule(&["segment.tau=inf"], "segment.tau", "inf");
    assert!(e.rule.contains("finite"), "{e}");
    // physically meaningful ranges
    rule(&["segment.rho_max=1e308"], "segment.rho_max", "1e308");
    rule(&["segment.gamma=1e6"], "segment.gamma", "1000000.0");
    rule(&["segment.tau=1e-300"], "segment.tau", "1e-300");
}

#[test]
fn rule_mode_parameters() {
    rule(&["modes[0].v_f=-24.0"], "modes[0].v_f", "-24.0");
    rule(&["modes[2].rho_star=0.0"], "modes[2].rho_star", "0.0");
    rule(&["modes[1].v_star=-7.0"], "modes[1].v_star", "-7.0");
    let e = rule(&["modes[1].rho_star=0.2"], "modes[1].rho_star", "0.2");
    assert_eq!(
        e.to_string(),
        "modes[1].rho_star = 0.2 must be < segment.rho_max = 0.16"
    );
    // rho_star == rho_max is not allowed either
    rule(&["modes[0].rho_star=0.16"], "modes[0].rho_star", "0.16");
}

#[test]
fn rule_mode_ids_sorted_unique_one_based() {
    let e = rule(&["modes[1].id=1"], "modes[1].id", "1");
    assert!(e.rule.contains("duplicates modes[0].id"), "{e}");
    let e = rule(&["modes[2].id=7"], "modes[2].id", "7");
    assert!(e.rule.contains("1..=3"), "{e}");
    // swapped ids: both positions reported
    let s = with("nominal", &["modes[0].id=2", "modes[1].id=1"]);
    assert_field_error(&s, "modes[0].id", "2");
    assert_field_error(&s, "modes[1].id", "1");
    rule(&["modes[0].id=0"], "modes[0].id", "0");
    let s = with("nominal", &["modes=[]", "control.gains=[]"]);
    assert_field_error(&s, "modes", "[]");
}

#[test]
fn rule_schedule() {
    let e = assert_field_error(
        &with("rain", &["schedule.changes[0].mode=4"]),
        "schedule.changes[0].mode",
        "4",
    );
    assert_eq!(
        e.to_string(),
        "schedule.changes[0].mode = 4 must be a mode id (1..=3)"
    );
    // `rain` has one change; here the schedule is replaced through overrides.
    rule(&["schedule.initial_mode=0"], "schedule.initial_mode", "0");
    rule(
        &["schedule.changes=[{t = -1.0, mode = 1}]"],
        "schedule.changes[0].t",
        "-1.0",
    );
    rule(
        &["schedule.changes=[{t = nan, mode = 1}]"],
        "schedule.changes[0].t",
        "NaN",
    );
    // a change at or after t_end is never reached: a warning (a day preset run shortened)
    let w = with("nominal", &["schedule.changes=[{t = 600.0, mode = 1}]"])
        .validate()
        .expect("valid, with a warning");
    assert!(
        w.iter().any(|w| w.path == "schedule.changes[0].t"
            && w.message.contains("numerics.t_end")
            && w.message.contains("never reached")),
        "{w:?}"
    );
    let e = rule(
        &["schedule.changes=[{t = 100.0, mode = 1}, {t = 100.0, mode = 2}]"],
        "schedule.changes[1].t",
        "100.0",
    );
    assert!(e.rule.contains("strictly increasing"), "{e}");
}

#[test]
fn rule_control_gains() {
    rule(&["control.gains[1]=-2.4"], "control.gains[1]", "-2.4");
    rule(&["control.gains[2]=inf"], "control.gains[2]", "inf");
    let e = rule(&["control.gains=[1.8, 2.4]"], "control.gains", "[1.8, 2.4]");
    assert!(e.rule.contains("one gain per mode (3)"), "{e}");
    rule(&["control.u_min=nan"], "control.u_min", "NaN");
    let e = rule(
        &["control.u_min=1.0", "control.u_max=0.5"],
        "control.u_max",
        "0.5",
    );
    assert!(e.rule.contains("control.u_min"), "{e}");
    // zero gain is allowed (open loop)
    with("nominal", &["control.gains=[0.0, 0.0, 0.0]"])
        .validate()
        .unwrap();
}

#[test]
fn gain_check_errors_unless_allow_unstable() {
    // critical gains given: 2.0 for modes 2 and 3, none found for mode 1
    let k_crit = [None, Some(2.0), Some(2.0)];
    let paper_gains = "control.gains=[1.8, 2.4, 3.5]";
    let s = with("nominal", &[paper_gains]);
    let errs = s.validate_with(Some(&k_crit)).unwrap_err();
    let paths: Vec<&str> = errs.iter().map(|e| e.path.as_str()).collect();
    assert_eq!(paths, ["control.gains[1]", "control.gains[2]"]);
    assert_eq!(errs[0].value, "2.4");
    assert!(errs[0].rule.contains("k_crit = 2.0000") && errs[0].rule.contains("allow_unstable"));

    let s = with("nominal", &[paper_gains, "control.allow_unstable=true"]);
    let warnings = s.validate_with(Some(&k_crit)).unwrap();
    assert_eq!(warnings.len(), 2);
    assert_eq!(warnings[1].path, "control.gains[2]");
    // validate() (no critical gains) accepts every gain
    s.validate().unwrap();
    with("nominal", &[paper_gains]).validate().unwrap();
}

#[test]
fn the_plant_step_is_the_cfl_step_of_the_fastest_possible_wave() {
    let s = preset("nominal");
    let dx = s.numerics.dx;
    // the modes' equilibria: mode 3 has gamma p* = 24, v* = 8 -> max |lambda| = 16 m/s, margin
    // 1.25; every ARZ wave is bounded by max(1, gamma) (v_f + half-width) = 32 + 2.5 m/s
    let eq = 0.9 * dx / (1.25 * 16.0);
    let bound = 0.9 * dx / 34.5;
    let c = Clock::of(&s).unwrap();
    assert!((c.plant_dt - eq.min(bound)).abs() < 1e-15, "{}", c.plant_dt);
    assert!((c.loop_dt - c.plant_dt).abs() < 1e-15);
    assert_eq!(c.steps, (600.0 / c.plant_dt - 1e-9).ceil() as usize);
}

#[test]
fn rule_output() {
    rule(&["output.dt=0.0"], "output.dt", "0.0");
    rule(&["output.fields_dt=-5.0"], "output.fields_dt", "-5.0");
    rule(&["output.fields_dx=nan"], "output.fields_dx", "NaN");
    let w = with("nominal", &["output.dt=0.001"]).validate().unwrap();
    assert_eq!(w[0].path, "output.dt");
}

#[test]
fn rule_uncertainty_levels() {
    rule(
        &["uncertainty.mainline.amplitude=-0.1"],
        "uncertainty.mainline.amplitude",
        "-0.1",
    );
    let e = rule(
        &[
            "uncertainty.mainline.amplitude=0.8",
            "uncertainty.mainline.offset=-0.3",
        ],
        "uncertainty.mainline.amplitude",
        "0.8",
    );
    assert!(
        e.rule.contains("offset") && e.rule.contains("below 0"),
        "{e}"
    );
    // demand from 0 to 150 % of capacity is allowed (mode 3: q* = 0.96, capacity 1.28 veh/s)
    assert!(
        with(
            "fdi",
            &[
                "uncertainty.mainline.amplitude=0.5",
                "uncertainty.mainline.offset=0.5"
            ]
        )
        .validate()
        .is_ok()
    );
    let e = rule(
        &[
            "uncertainty.mainline.amplitude=0.5",
            "uncertainty.mainline.offset=0.6",
        ],
        "uncertainty.mainline.offset",
        "0.6",
    );
    assert!(e.rule.contains("capacity"), "{e}");
    rule(
        &["uncertainty.mainline.offset=inf"],
        "uncertainty.mainline.offset",
        "inf",
    );
    rule(
        &["uncertainty.mainline.period_s=0.0"],
        "uncertainty.mainline.period_s",
        "0.0",
    );
    rule(
        &["uncertainty.v_f.half_width=-2.5"],
        "uncertainty.v_f.half_width",
        "-2.5",
    );
    rule(
        &["uncertainty.v_f.half_width=24.0"],
        "uncertainty.v_f.half_width",
        "24.0",
    );
    let e = rule(
        &["modes[0].v_f=15.0", "uncertainty.v_f.half_width=16.0"],
        "uncertainty.v_f.half_width",
        "16.0",
    );
    assert!(e.rule.contains("modes[i].v_f = 15.0"), "{e}");
    rule(
        &["uncertainty.forcing.amplitude=nan"],
        "uncertainty.forcing.amplitude",
        "NaN",
    );
    rule(
        &["uncertainty.forcing.period_s=-60.0"],
        "uncertainty.forcing.period_s",
        "-60.0",
    );
    rule(
        &["uncertainty.noise.level=1.0"],
        "uncertainty.noise.level",
        "1.0",
    );
    rule(
        &["uncertainty.noise.level=-0.02"],
        "uncertainty.noise.level",
        "-0.02",
    );
    // levels are checked even when the source is off
    rule(
        &["uncertainty.enabled=false", "uncertainty.noise.level=2.0"],
        "uncertainty.noise.level",
        "2.0",
    );
}

#[test]
fn rule_initial_perturbation() {
    rule(&["initial.perturbation=1.0"], "initial.perturbation", "1.0");
    rule(
        &["initial.perturbation=-0.02"],
        "initial.perturbation",
        "-0.02",
    );
}

#[test]
fn rule_attack() {
    let e = rule(&["attack.kind=dos"], "attack.onset_s", "(missing)");
    assert!(e.rule.contains("attack.kind = dos"), "{e}");
    rule(
        &["attack.kind=dos", "attack.onset_s=-1.0"],
        "attack.onset_s",
        "-1.0",
    );
    let e = rule(
        &["attack.kind=dos", "attack.onset_s=600.0"],
        "attack.onset_s",
        "600.0",
    );
    assert!(e.rule.contains("numerics.t_end"), "{e}");
    let e = rule(
        &[
            "attack.kind=dos",
            "attack.onset_s=250.0",
            "attack.end_s=250.0",
        ],
        "attack.end_s",
        "250.0",
    );
    assert!(e.rule.contains("attack.onset_s = 250.0"), "{e}");
    rule(
        &["attack.kind=fdi", "attack.onset_s=300.0"],
        "attack.target_mode",
        "(missing)",
    );
    // nominal has kind = none: a target_mode given is still checked (a campaign axis or a
    // later --set attack.kind makes it active)
    let s = with("nominal", &["attack.target_mode=4"]);
    assert_field_error(&s, "attack.target_mode", "4");
}

#[test]
fn rule_attack_fdi_target_and_replay_window() {
    let s = with("fdi", &["attack.target_mode=4"]);
    assert_field_error(&s, "attack.target_mode", "4");
    let s = with("fdi", &["attack.target_mode=0"]);
    assert_field_error(&s, "attack.target_mode", "0");
    let s = with("fdi", &["attack.kind=replay"]);
    assert_field_error(&s, "attack.record_start_s", "(missing)");
    assert_field_error(&s, "attack.record_end_s", "(missing)");
    let s = with(
        "fdi",
        &[
            "attack.kind=replay",
            "attack.record_start_s=200.0",
            "attack.record_end_s=100.0",
        ],
    );
    let e = assert_field_error(&s, "attack.record_end_s", "100.0");
    assert!(e.rule.contains("record_start_s"), "{e}");
    let s = with(
        "fdi",
        &[
            "attack.kind=replay",
            "attack.record_start_s=100.0",
            "attack.record_end_s=350.0",
        ],
    );
    let e = assert_field_error(&s, "attack.record_end_s", "350.0");
    assert!(e.rule.contains("attack.onset_s = 300.0"), "{e}");
    // a legal replay validates
    with(
        "fdi",
        &[
            "attack.kind=replay",
            "attack.record_start_s=100.0",
            "attack.record_end_s=300.0",
        ],
    )
    .validate()
    .unwrap();
}

#[test]
fn attack_none_checks_the_keys_given_but_not_against_the_clock() {
    for name in ["dos", "fdi"] {
        let s = with(name, &["attack.kind=none"]);
        assert_eq!(s.attack.kind, AttackKind::None);
        assert_eq!(s.validate().unwrap(), vec![], "{name}");
    }
    // a key given is checked by its own rules, used or not (it was ignored: NaN ran)
    let s = with(
        "fdi",
        &[
            "attack.kind=none",
            "attack.onset_s=-5.0",
            "attack.target_mode=9",
            "attack.end_s=nan",
        ],
    );
    let paths: Vec<String> = errors(&s).into_iter().map(|e| e.path).collect();
    assert_eq!(
        paths,
        ["attack.onset_s", "attack.end_s", "attack.target_mode"]
    );
    // the rules against the run's clock concern an attack only: a nominal twin of an attack at
    // the very end (or a calibration with a shorter run) keeps its onset
    with("fdi", &["attack.kind=none", "numerics.t_end=300"])
        .validate()
        .unwrap();
}

#[test]
fn rule_detector() {
    rule(&["detector.dx=0.0"], "detector.dx", "0.0");
    rule(&["detector.dx=0.001"], "detector.dx", "0.001");
    rule(&["detector.lambda=1.0"], "detector.lambda", "1.0");
    rule(&["detector.order=3"], "detector.order", "3");
    assert_eq!(preset("fdi").detector_order(), 2);
    assert_eq!(with("fdi", &["numerics.order=1"]).detector_order(), 1);
    assert_eq!(
        with("fdi", &["numerics.order=1", "detector.order=2"]).detector_order(),
        2
    );
    rule(&["detector.lambda=nan"], "detector.lambda", "NaN");
    assert!((with("nominal", &["detector.dx=2.5"]).detector_dx() - 2.5).abs() < 1e-12);
    // absent: max(numerics.dx, 10 m)
    assert!((preset("nominal").detector_dx() - 10.0).abs() < 1e-12);
    assert!((with("nominal", &["numerics.dx=20.0"]).detector_dx() - 20.0).abs() < 1e-12);
}

#[test]
fn rule_decision() {
    // J = 0 is a valid threshold (the rule is stat > J); a negative one is not
    assert!(with("fdi", &["decision.threshold=0.0"]).validate().is_ok());
    rule(&["decision.threshold=-0.1"], "decision.threshold", "-0.1");
    rule(
        &["decision.window_s=1e9"],
        "decision.window_s",
        "1000000000.0",
    );
    rule(&["decision.warmup_s=-1.0"], "decision.warmup_s", "-1.0");
    rule(&["decision.window_s=0.0"], "decision.window_s", "0.0");
    rule(&["decision.k=0"], "decision.k", "0");
    rule(&["decision.n=0"], "decision.n", "0");
    let e = rule(&["decision.k=6"], "decision.k", "6");
    assert!(e.rule.contains("decision.n = 5"), "{e}");
    rule(&["decision.drift=-0.1"], "decision.drift", "-0.1");
    rule(&["decision.h=0.0"], "decision.h", "0.0");
}

#[test]
fn every_problem_is_reported_at_once() {
    let s = with(
        "fdi",
        &[
            "segment.tau=-60.0",
            "modes[1].rho_star=0.2",
            "schedule.changes=[{t = 10.0, mode = 4}]",
            "control.gains[0]=nan",
            "numerics.order=3",
            "uncertainty.noise.level=1.5",
            "attack.target_mode=7",
            "decision.k=9",
        ],
    );
    let errs = errors(&s);
    let paths: Vec<&str> = errs.iter().map(|e| e.path.as_str()).collect();
    for p in [
        "segment.tau",
        "modes[1].rho_star",
        "schedule.changes[0].mode",
        "control.gains[0]",
        "numerics.order",
        "uncertainty.noise.level",
        "attack.target_mode",
        "decision.k",
    ] {
        assert!(paths.contains(&p), "{p} missing from {paths:?}");
    }
    let all = ScenarioError::Invalid(errs).to_string();
    assert!(all.contains("numerics.order = 3 must be 1 or 2"), "{all}");
}

// ------------------------------------------------------------------------------- overrides

#[test]
fn set_number_bool_string_and_index() {
    let s = with(
        "fdi",
        &[
            "modes[1].v_f=30",
            "uncertainty.enabled=false",
            "name=\"custom run\"",
            "description=bare words here",
            "attack.kind=dos",
            "control.gains[2]=3.0",
            "seed=42",
            "control.gains=[1.0, 2.0, 3.0]",
            "schedule.changes=[{ t = 100.0, mode = 2 }]",
        ],
    );
    assert!((s.modes[1].v_f - 30.0).abs() < 1e-12);
    assert!(!s.uncertainty.enabled);
    assert_eq!(s.name, "custom run");
    assert_eq!(s.description, "bare words here");
    assert_eq!(s.attack.kind, AttackKind::Dos);
    assert_eq!(s.seed, 42);
    assert_eq!(s.control.gains, vec![1.0, 2.0, 3.0]);
    assert_eq!(s.schedule.changes[0].mode, 2);
}

#[test]
fn set_creates_missing_tables() {
    let text = "name = \"bare\"\n";
    let s = Scenario::parse_with_overrides(
        text,
        "inline",
        &[
            "attack.kind=fdi".into(),
            "uncertainty.noise.level=0.05".into(),
        ],
    )
    .unwrap();
    assert_eq!(s.attack.kind, AttackKind::Fdi);
    assert!((s.uncertainty.noise.level - 0.05).abs() < 1e-15);
    assert!(
        (s.uncertainty.mainline.amplitude - 0.10).abs() < 1e-15,
        "defaults kept"
    );
}

#[test]
fn set_unknown_key_names_the_path() {
    for (set, key) in [
        ("modes[1].vf=30", "vf"),
        ("numerics.dxx=1.0", "dxx"),
        ("bogus=1", "bogus"),
        ("uncertainty.noise.levle=0.1", "levle"),
    ] {
        let e = Scenario::load_with_overrides("fdi", &[set.to_string()]).unwrap_err();
        let path = set.split('=').next().unwrap();
        let ScenarioError::Override {
            path: p, message, ..
        } = &e
        else {
            panic!("{e:?}")
        };
        assert_eq!(p, path);
        let msg = e.to_string();
        assert!(msg.contains(path) && msg.contains(key), "{msg}");
        assert!(message.contains("unknown field"), "{message}");
    }
}

#[test]
fn set_wrong_type_names_the_path() {
    let e = Scenario::load_with_overrides("fdi", &["numerics.order=two".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("numerics.order") && e.contains("two"), "{e}");
    let e = Scenario::load_with_overrides("fdi", &["seed=-1".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("seed") && e.contains("-1"), "{e}");
    let e = Scenario::load_with_overrides("fdi", &["attack.kind=ddos".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("attack.kind") && e.contains("ddos"), "{e}");
}

#[test]
fn set_bad_index_is_an_error_naming_the_path() {
    let cases = [
        ("modes[3].v_f=30", "modes[3]"),
        ("control.gains[5]=1.0", "control.gains[5]"),
        ("schedule.changes[0].t=1.0", "schedule.changes[0]"), // fdi has no change
        ("segment[0]=1.0", "segment"),                        // not an array
        ("segment.length.x=1.0", "segment.length"),           // not a table
        ("nosuch[0]=1", "nosuch"),                            // arrays are not created
        ("modes[x].v_f=1", "modes[x]"),
        ("modes[1.v_f=1", "modes[1.v_f"),
    ];
    for (set, named) in cases {
        let e = Scenario::load_with_overrides("fdi", &[set.to_string()]).unwrap_err();
        assert!(matches!(e, ScenarioError::Override { .. }), "{set}: {e:?}");
        let msg = e.to_string();
        let detail = msg.split_once(": ").unwrap().1;
        assert!(detail.contains(named), "{set}: {msg}");
    }
    let e = Scenario::load_with_overrides("fdi", &["novalue".into()]).unwrap_err();
    assert!(e.to_string().contains("path=value"), "{e}");
}

#[test]
fn apply_override_on_a_tree_and_path_parsing() {
    let mut tree = toml::Value::Table(toml::from_str(presets::get("fdi").unwrap()).unwrap());
    assert_eq!(
        apply_override(&mut tree, " modes[2].v_f = 33.5 ").unwrap(),
        "modes[2].v_f"
    );
    assert_eq!(tree["modes"][2]["v_f"].as_float(), Some(33.5));
    assert_eq!(
        parse_path("schedule.changes[0].t").unwrap(),
        vec![
            PathSegment::Key("schedule".into()),
            PathSegment::Key("changes".into()),
            PathSegment::Index(0),
            PathSegment::Key("t".into()),
        ]
    );
    assert!(parse_path("a..b").is_err());
    assert!(parse_path("").is_err());
    assert_eq!(parse_value("30").as_integer(), Some(30));
    assert_eq!(parse_value("true").as_bool(), Some(true));
    assert_eq!(parse_value("\"x\"").as_str(), Some("x"));
    assert_eq!(parse_value("none").as_str(), Some("none"));
    assert!(parse_value("nan").as_float().unwrap().is_nan());
    assert_eq!(parse_value("[1, 2]").as_array().unwrap().len(), 2);
    // something that would smuggle a second key stays a string
    assert_eq!(parse_value("1\nseed = 3").as_str(), Some("1\nseed = 3"));
}

// -------------------------------------------------------------------------------- property

/// Paths that a failure of `edited` may legitimately be reported on besides `edited` itself.
/// `modes[*]` matches any mode position.
fn dependents(edited: &str) -> Vec<&'static str> {
    let mut d: Vec<&'static str> = match edited {
        // rho_star < rho_max; the wave speeds (time-step estimate) depend on p* = v_f rho*/rho_m
        "segment.rho_max" | "segment.gamma" | "segment.tau" | "segment.length" => vec![
            "modes[*].rho_star",
            "modes[*].v_star",
            "modes[*].v_f",
            "numerics.dx",
            "numerics.t_end",
            "numerics.dt",
        ],
        "numerics.t_end" => vec!["schedule.changes[*].t", "attack.onset_s"],
        "numerics.dx" | "numerics.cfl" => vec!["numerics.t_end", "numerics.dt"],
        // the step count t_end/dt is reported on numerics.t_end
        "numerics.dt" => vec!["numerics.t_end"],
        "uncertainty.mainline.offset" => vec!["uncertainty.mainline.amplitude"],
        "attack.onset_s" => vec!["attack.end_s", "attack.record_end_s"],
        _ => vec![],
    };
    if edited.starts_with("modes[") {
        // a mode's speed sets the time step and bounds the v_f uncertainty
        d.extend([
            "modes[*].v_star",
            "modes[*].v_f",
            "numerics.t_end",
            "numerics.dt",
            "uncertainty.v_f.half_width",
        ]);
    }
    d
}

fn matches_path(pattern: &str, path: &str) -> bool {
    match pattern.split_once("[*]") {
        None => pattern == path,
        Some((head, tail)) => {
            path.starts_with(head)
                && path.ends_with(tail)
                && path[head.len()..path.len() - tail.len()].starts_with('[')
        }
    }
}

fn toml_float(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf".into() } else { "-inf".into() }
    } else {
        format!("{v:?}")
    }
}

const FLOAT_FIELDS: &[&str] = &[
    "segment.length",
    "segment.rho_max",
    "segment.gamma",
    "segment.tau",
    "modes[0].v_f",
    "modes[1].v_f",
    "modes[2].rho_star",
    "control.gains[1]",
    "supervisor.identification_delay_s",
    "supervisor.dwell_tau_a_s",
    "uncertainty.mainline.amplitude",
    "uncertainty.mainline.period_s",
    "uncertainty.mainline.offset",
    "uncertainty.v_f.half_width",
    "uncertainty.forcing.amplitude",
    "uncertainty.forcing.period_s",
    "uncertainty.noise.level",
    "initial.perturbation",
    "numerics.t_end",
    "numerics.dx",
    "numerics.cfl",
    "numerics.dt",
    "numerics.rho_cap_fraction",
    "output.dt",
    "output.fields_dt",
    "output.fields_dx",
    "detector.dx",
    "detector.lambda",
    "decision.threshold",
    "decision.warmup_s",
    "decision.window_s",
    "decision.drift",
    "decision.h",
    "control.u_min",
];

/// Extra float fields present only in some presets.
fn extra_float_fields(preset: &str) -> &'static [&'static str] {
    match preset {
        "dos" => &["attack.onset_s", "attack.end_s", "schedule.changes[0].t"],
        "fdi" => &["attack.onset_s", "attack.end_s"],
        "rain" => &["schedule.changes[0].t"],
        "paper-table" => &["modes[1].v_star"],
        _ => &[],
    }
}

fn nasty_float() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(0.0),
        Just(-0.0),
        Just(1e300),
        Just(-1e300),
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(1e-300),
        Just(f64::MIN_POSITIVE),
        Just(5e-324),
        Just(-1e-300),
        -10.0..10.0f64,
        -1e4..1e4f64,
        any::<f64>(),
    ]
}

fn check_edit(preset: &str, path: &str, text: &str) -> Result<(), TestCaseError> {
    let set = format!("{path}={text}");
    let s = match Scenario::load_with_overrides(preset, std::slice::from_ref(&set)) {
        Ok(s) => s,
        Err(e) => {
            // only a type mismatch may fail here, and it names the path
            let msg = e.to_string();
            prop_assert!(msg.contains(path), "{set}: {msg}");
            return Ok(());
        }
    };
    if let Err(errs) = s.validate() {
        let allowed = dependents(path);
        for e in &errs {
            prop_assert!(
                e.path == path || allowed.iter().any(|p| matches_path(p, &e.path)),
                "{preset}: --set {set} gave an error on an unrelated path: {e}\nall: {errs:#?}"
            );
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 600, ..ProptestConfig::default() })]

    #[test]
    fn editing_a_float_field_fails_only_on_that_path(
        preset_ix in 0usize..9,
        field_ix in 0usize..64,
        v in nasty_float(),
    ) {
        let names = presets::names();
        let preset = names[preset_ix % names.len()];
        let extra = extra_float_fields(preset);
        let fields: Vec<&str> = FLOAT_FIELDS.iter().chain(extra).copied().collect();
        let path = fields[field_ix % fields.len()];
        check_edit(preset, path, &toml_float(v))?;
    }

    #[test]
    fn editing_an_integer_field_fails_only_on_that_path(
        preset_ix in 0usize..9,
        field_ix in 0usize..8,
        v in prop_oneof![
            -5i64..10,
            Just(i64::MIN),
            Just(i64::MAX),
            Just(u32::MAX as i64),
            Just(u32::MAX as i64 + 1),
        ],
        as_float in any::<bool>(),
    ) {
        let names = presets::names();
        let preset = names[preset_ix % names.len()];
        let fields = [
            "seed",
            "numerics.order",
            "decision.k",
            "decision.n",
            "supervisor.dwell_n0",
            "schedule.initial_mode",
            "modes[1].id",
            "attack.target_mode",
        ];
        let path = fields[field_ix % fields.len()];
        let text = if as_float { format!("{}.5", v) } else { v.to_string() };
        let set = format!("{path}={text}");
        let s = match Scenario::load_with_overrides(preset, std::slice::from_ref(&set)) {
            Ok(s) => s,
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(msg.contains(path), "{set}: {msg}");
                return Ok(());
            }
        };
        if let Err(errs) = s.validate() {
            let allowed: &[&str] = match path {
                "decision.n" => &["decision.k"],
                // a duplicate / misplaced id also fails the position it duplicates
                "modes[1].id" => &["modes[*].id"],
                _ => &[],
            };
            for e in &errs {
                prop_assert!(
                    e.path == path || allowed.iter().any(|p| matches_path(p, &e.path)),
                    "{preset}: --set {set}: unrelated error {e}"
                );
            }
        }
    }
}

/// Values the validator once accepted and the code could not run (a panic, a plant that
/// refused its grid as a "numerical breakdown", a late refusal naming `detector`), and values of
/// keys the attack kind does not use: each is refused before any work, naming its own field.
#[test]
fn what_the_code_cannot_run_is_refused_by_name() {
    for (preset, sets, path) in [
        (
            "fdi-sensors",
            &["numerics.dx=10", "detector.nonlinear.rho_cap_fraction=1e-4"][..],
            "detector.nonlinear.rho_cap_fraction",
        ),
        (
            "fdi-sensors",
            &["numerics.dx=10", "detector.nonlinear.dx=300"],
            "detector.nonlinear.dx",
        ),
        (
            "fdi-sensors",
            &["numerics.dx=10", "detector.nonlinear.dx=1e300"],
            "detector.nonlinear.dx",
        ),
        (
            "fdi-sensors",
            &["numerics.dx=10", "detector.nonlinear.cfl=1e-300"],
            "detector.nonlinear.cfl",
        ),
        (
            "fdi-sensors",
            &["numerics.dx=10", "detector.nonlinear.fork_every_s=1e-9"],
            "detector.nonlinear.fork_every_s",
        ),
        ("fdi", &["numerics.dx=300"], "numerics.dx"),
        (
            "fdi",
            &["attack.record_start_s=nan"],
            "attack.record_start_s",
        ),
        ("fdi", &["attack.record_end_s=inf"], "attack.record_end_s"),
        ("nominal", &["attack.onset_s=inf"], "attack.onset_s"),
        ("nominal", &["attack.target_mode=9"], "attack.target_mode"),
        ("dos", &["attack.end_s=nan"], "attack.end_s"),
        ("fdi", &["name=\"../../etc/x\""], "name"),
        ("fdi", &["name=\"/tmp/x\""], "name"),
    ] {
        let sc = with(preset, sets);
        let e = match rampguard_sim::prepare(&sc) {
            Err(rampguard_sim::SimError::Invalid(e)) => e,
            other => panic!("{preset} {sets:?}: {other:?}"),
        };
        assert_eq!(e.len(), 1, "{preset} {sets:?}: {e:?}");
        assert_eq!(e[0].path, path, "{preset} {sets:?}: {}", e[0]);
    }
}

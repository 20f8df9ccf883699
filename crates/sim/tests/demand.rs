//! `[demand]`: a profile replaces the constant mainline flow; a constant profile at `q*`
//! reproduces the run without it; the demanded vehicles are the profile's integral; profile
//! files are read relative to the scenario and refused naming the line and column; the meter's
//! saturated time.

// exact zeros and clamped bounds are compared exactly on purpose
#![allow(clippy::float_cmp)]

use rampguard_sim::demand::Profile;
use rampguard_sim::{Scenario, ScenarioError, presets, run_with};

/// The `nominal` preset (mode 2, `q* = 0.84 veh/s`) for 120 s with `extra` TOML appended.
fn nominal_with(extra: &str, sets: &[&str]) -> Scenario {
    let text = format!("{}\n{extra}\n", presets::get("nominal").unwrap());
    let mut sets: Vec<String> = sets.iter().map(ToString::to_string).collect();
    sets.push("numerics.t_end=120".into());
    Scenario::parse_with_overrides(&text, "test", &sets)
        .and_then(|s| s.with_demand_file(std::path::Path::new(".")))
        .unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn a_constant_profile_at_q_star_reproduces_the_constant_demand() {
    let base = run_with(&nominal_with("", &[]), false, None).unwrap();
    // mode 2's q* = 0.84 veh/s = 3024 veh/h
    let prof = run_with(
        &nominal_with("[demand]\nmainline = [[0.0, 3024.0]]", &[]),
        false,
        None,
    )
    .unwrap();
    let (a, b) = (&base.summary.conservation, &prof.summary.conservation);
    assert!(
        (a.demanded - b.demanded).abs() < 1e-9 * a.demanded,
        "{a:?} {b:?}"
    );
    assert!(
        (a.outflow - b.outflow).abs() < 1e-9 * a.outflow,
        "{a:?} {b:?}"
    );
    let (ta, tb) = (
        base.timeseries.last().unwrap(),
        prof.timeseries.last().unwrap(),
    );
    assert!(
        (ta.signals.q_s - tb.signals.q_s).abs() < 1e-12,
        "{} {}",
        ta.signals.q_s,
        tb.signals.q_s
    );
}

#[test]
fn demanded_vehicles_are_the_profiles_integral() {
    // no feedback (k = 0: U = 0) and no mainline perturbation: q_in = D(t_k), held over the step
    let points = [[0.0, 1800.0], [60.0, 900.0], [90.0, 2700.0]];
    let toml = "[demand]\nmainline = [[0.0, 1800.0], [60.0, 900.0], [90.0, 2700.0]]";
    let s = nominal_with(
        toml,
        &[
            "control.gains=[0.0, 0.0, 0.0]",
            "uncertainty.mainline.enabled=false",
        ],
    );
    let r = run_with(&s, false, None).unwrap();
    let dt = r.summary.numerics.dt;
    let t_end = r.summary.numerics.steps as f64 * dt;
    let exact = Profile::new(&points).integral(0.0, t_end);
    // hand-computed: (0.5 + 0.25)/2 * 60 + (0.25 + 0.75)/2 * 30 + 0.75 * 30 = 22.5 + 15 + 22.5
    assert!((exact - 60.0).abs() < 1e-9, "{exact}");
    let demanded = r.summary.conservation.demanded;
    // the zero-order hold's error: at most |slope| dt per unit time, |slope| <= 0.5/30 veh/s^2
    let bound = 0.5 / 30.0 * dt * t_end;
    assert!(
        (demanded - exact).abs() <= bound,
        "demanded {demanded} against the integral {exact} (bound {bound})"
    );
    // q_s follows the profile at every sample
    for row in &r.timeseries {
        let want = Profile::new(&points).at(row.signals.t);
        assert!(
            (row.signals.q_s - want).abs() < 1e-12,
            "t {}: {} vs {want}",
            row.signals.t,
            row.signals.q_s
        );
    }
}

#[test]
fn a_profile_file_is_read_relative_to_the_scenario() {
    let dir = std::env::temp_dir().join(format!("rampguard-demand-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("day.csv"),
        "t_s,mainline_veh_h,ramp_veh_h\n0,1000,100\n60,2000,200\n",
    )
    .unwrap();
    std::fs::write(dir.join("bad.csv"), "t_s,mainline_veh_h\n0,1000\n60,lots\n").unwrap();
    let scen = |file: &str| {
        format!(
            "{}\n[demand]\nfile = \"{file}\"\n",
            presets::get("nominal").unwrap()
        )
    };
    std::fs::write(dir.join("good.toml"), scen("day.csv")).unwrap();
    std::fs::write(dir.join("bad.toml"), scen("bad.csv")).unwrap();
    std::fs::write(dir.join("missing.toml"), scen("nowhere.csv")).unwrap();

    let good = Scenario::load(dir.join("good.toml").to_str().unwrap()).unwrap();
    let d = good.demand.as_ref().unwrap();
    assert_eq!(d.mainline, vec![[0.0, 1000.0], [60.0, 2000.0]]);
    assert_eq!(d.ramp, vec![[0.0, 100.0], [60.0, 200.0]]);
    assert_eq!(d.file, None, "a resolved scenario holds its points");
    // the resolved scenario round-trips through its TOML
    let back = Scenario::from_toml_str(&good.to_toml_string().unwrap()).unwrap();
    assert_eq!(back, good);

    for (name, needle) in [
        ("bad.toml", "line 3, column 2"),
        ("missing.toml", "cannot read"),
    ] {
        match Scenario::load(dir.join(name).to_str().unwrap()) {
            Err(ScenarioError::Invalid(e)) => {
                assert_eq!(e[0].path, "demand.file", "{e:?}");
                assert!(e[0].rule.contains(needle), "{name}: {}", e[0]);
            }
            other => panic!("{name}: expected demand.file refused, got {other:?}"),
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_points_are_refused_naming_the_point() {
    let s = nominal_with("[demand]\nmainline = [[0.0, 1000.0], [0.0, 2000.0]]", &[]);
    let e = s.validate().unwrap_err();
    assert!(e.iter().any(|e| e.path == "demand.mainline[1]"), "{e:?}");
    let s = nominal_with("[demand]\nmainline = [[0.0, 9000.0]]", &[]);
    let e = s.validate().unwrap_err();
    assert!(
        e.iter()
            .any(|e| e.path == "demand.mainline" && e.rule.contains("capacity")),
        "{e:?}"
    );
}

#[test]
fn the_meter_records_its_saturated_time() {
    // light demand: the outflow stays below q*, U = -k (y - q*) > 0 runs into u_max
    let light = "[demand]\nmainline = [[0.0, 1000.0]]";
    let r = run_with(&nominal_with(light, &["control.u_max=0.05"]), false, None).unwrap();
    let m = r.summary.meter.unwrap();
    assert_eq!(m.u_max, Some(0.05));
    assert!(m.at_u_max_s > 0.5 * m.metered_s, "{m:?}");
    assert!(
        m.at_u_max_s <= m.metered_s + 1e-9 && m.at_u_min_s == 0.0,
        "{m:?}"
    );
    let dt = r.summary.numerics.dt;
    assert!((m.metered_s - r.summary.numerics.steps as f64 * dt).abs() < 1e-9);
    // the samples agree: the time with U = u_max, counted from the time series
    let counted = r
        .timeseries
        .iter()
        .filter(|s| s.signals.u_applied == 0.05)
        .count() as f64;
    // (the samples are the loop steps nearest the output times: compare shares of time)
    let n = r.timeseries.len() as f64;
    assert!(
        (counted / n - m.at_u_max_s / m.metered_s).abs() <= 2.0 / n,
        "{counted} of {n} samples, {m:?}"
    );
    // unbounded: never saturated
    let r = run_with(&nominal_with(light, &[]), false, None).unwrap();
    let m = r.summary.meter.unwrap();
    assert_eq!((m.at_u_min_s, m.at_u_max_s), (0.0, 0.0));
}

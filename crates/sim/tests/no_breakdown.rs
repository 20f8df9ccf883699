//! Valid inputs that once stopped the plant with a "numerical breakdown" (exit 1): low demand
//! and a near-empty road are ordinary traffic. Each case runs to the end and conserves vehicles
//! (the balance law: change on road and in queue = demanded - outflow + source).

use rampguard_sim::{Scenario, run_with};

fn run_case(sets: &[&str], detect: bool) -> rampguard_sim::RunResult {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let sc = Scenario::load_with_overrides("fdi", &sets).unwrap();
    match run_with(&sc, detect, None) {
        Ok(r) => r,
        Err(e) => panic!("{sets:?}: {e}"),
    }
}

fn check(sets: &[&str]) {
    check_with(sets, true)
}

fn check_with(sets: &[&str], detect: bool) {
    let r = run_case(sets, detect);
    let c = &r.summary.conservation;
    let last = r.timeseries.last().expect("a time series").signals.t;
    eprintln!(
        "{sets:?}: ran to {last} s, balance {:e}, queue end {:.3}",
        c.relative_error, c.queue_end
    );
    assert!(last >= 599.0, "{sets:?}: stopped at {last} s");
    assert!(
        c.relative_error <= 1e-10,
        "{sets:?}: balance {:e}",
        c.relative_error
    );
}

#[test]
fn low_mainline_demand_runs_through() {
    // was: "rho = -1.5e-12 in cell 0" at t = 322 s
    check(&["uncertainty.mainline.offset=-0.85"]);
}

#[test]
fn light_mode_density_runs_through() {
    // a light mode: its equilibrium gains are unstable (k_crit = 0), so validation needs the
    // opt-in; the plant must run it all the same. The closed loop without the detectors
    // (`simulate`): the backstepping observer of a free-flow mode (h < 0: V would travel
    // downstream) is not defined, and that observer's NaN is the detector's, not the plant's.
    check_with(
        &["modes[2].rho_star=0.01", "control.allow_unstable=true"],
        false,
    );
}

#[test]
fn strong_forcing_runs_through() {
    check(&["uncertainty.forcing.amplitude=0.05"]);
}

#[test]
fn mainline_swinging_to_nearly_zero_runs_through() {
    check(&["uncertainty.mainline.amplitude=0.835"]);
}

#[test]
fn a_relaxation_time_shorter_than_the_cfl_step_runs_through() {
    // was: "v = -4.6 m/s in cell 0" at t = 10 s (CFL step 1.3 s > tau = 1 s); the clock now
    // caps the plant step at tau/2
    let r = run_case(&["segment.tau=1", "numerics.dx=100"], true);
    assert!(r.summary.numerics.dt <= 0.5, "dt {}", r.summary.numerics.dt);
    check(&["segment.tau=1", "numerics.dx=100"]);
    check(&[
        "segment.tau=1",
        "numerics.dx=250",
        "uncertainty.mainline.offset=0.9",
    ]);
}

#[test]
fn a_jam_front_with_strong_forcing_and_a_short_relaxation_runs_through() {
    // was: "v = -0.013 m/s in cell 6" at t = 47.5 s (the physics proptest): the first-order
    // fallback without the forcing still braked a cell the jam front had stopped; the limiter
    // now takes the relaxation implicitly there, and says so
    let sets = [
        "numerics.dx=25",
        "segment.tau=1",
        "uncertainty.forcing.amplitude=0.04942673819773146",
        "control.allow_unstable=true",
        "control.gains=[0.1, 0.1, 0.1]",
        "seed=1200977144976150707",
    ];
    check(&sets);
    let r = run_case(&sets, false);
    assert!(r.summary.source_limited_steps > 0);
    assert!(
        r.summary
            .warnings
            .iter()
            .any(|w| w.contains("limited their sources"))
    );
}

mod envelope {
    //! The documented envelope (docs/USER_GUIDE.md): mainline demand from 0 to 150 % of the
    //! capacity of the active mode's diagram, any mode schedule, any attack, any gains that pass
    //! the stability check, either scheme and inlet. Every such scenario validates, runs to its
    //! end without a breakdown and conserves vehicles to 1e-10.

    use proptest::prelude::*;

    /// The paper's modes have q* = 0.75 of their capacity (gamma = 1: q_c = rho_m v_f / 4 and
    /// q* = rho* v_f / 4 with rho* = 0.12, rho_m = 0.16), so `q_s = q*(1 + offset)` spans 0 to
    /// 150 % of capacity for offset in [-1, 1].
    fn sets() -> impl Strategy<Value = Vec<String>> {
        (
            -1.0f64..=1.0, // mainline offset: 0-150 % of capacity
            0.0f64..0.2,   // mainline amplitude (cut to keep demand >= 0)
            prop::collection::vec((20.0f64..280.0, 1u32..=3), 0..3),
            prop::sample::select(vec!["none", "dos", "fdi", "replay"]),
            1u32..=3,     // fdi target
            0.2f64..0.95, // gains as a fraction of k_crit
            prop::sample::select(vec!["1", "2"]),
            prop::sample::select(vec!["rk2", "hancock"]),
            prop::sample::select(vec!["characteristic", "lebacque"]),
            0u64..u64::MAX,
        )
            .prop_map(
                |(off, amp, changes, attack, target, frac, order, scheme, inlet, seed)| {
                    // the peak q*(1 + off + amp) stays within 150 % of capacity, the trough >= 0
                    let amp = amp.min(1.0 + off).min((0.999 - off).max(0.0));
                    let mut changes = changes;
                    changes.sort_by(|a, b| a.0.total_cmp(&b.0));
                    changes.dedup_by(|a, b| (a.0 - b.0).abs() < 1.0);
                    let changes: Vec<String> = changes
                        .iter()
                        .map(|(t, m)| format!("{{t = {t:.1}, mode = {m}}}"))
                        .collect();
                    // k_crit at the worst v_f of the fdi preset's modes (summary.json)
                    let k: Vec<String> = [3.0367, 2.1868, 1.6582]
                        .iter()
                        .map(|kc| format!("{:.4}", frac * kc))
                        .collect();
                    vec![
                        "numerics.t_end=300".into(),
                        "numerics.dx=20".into(),
                        format!("numerics.order={order}"),
                        format!("numerics.scheme={scheme}"),
                        format!("numerics.inlet={inlet}"),
                        format!("uncertainty.mainline.offset={off}"),
                        format!("uncertainty.mainline.amplitude={amp}"),
                        format!("schedule.changes=[{}]", changes.join(", ")),
                        format!("attack.kind={attack}"),
                        "attack.onset_s=150".into(),
                        format!("attack.target_mode={target}"),
                        "attack.record_start_s=20".into(),
                        "attack.record_end_s=120".into(),
                        "decision.warmup_s=50".into(),
                        format!("control.gains=[{}]", k.join(", ")),
                        format!("seed={seed}"),
                    ]
                },
            )
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: super::cases_or(32), ..ProptestConfig::default() })]
        #[test]
        fn scenarios_in_the_envelope_never_break_down_and_conserve(sets in sets()) {
            super::runs_through_and_conserves(&sets, &[])?;
        }
    }
}

mod physics {
    //! The physical envelope around the presets: any relaxation time and pressure exponent the
    //! schema accepts, grids from 5 to 250 m (plant steps from 0.1 s to beyond `tau`), forcing
    //! up to 25 times the paper's amplitude, demand 0-150 % of capacity, the loop at the plant
    //! step or at its own period (`numerics.sample_dt` 0.25-2 s), random sensor layouts,
    //! either detector, and gains that need not be stable (`control.allow_unstable`: an unstable
    //! loop is the user's choice, never a reason for the plant to break). Every such scenario
    //! validates, runs to its end and conserves vehicles to 1e-10. Found with it: `tau = 1 s` at
    //! `dx = 100 m` broke down with `v = -4.6 m/s` (the plant step exceeded `tau`; now capped at
    //! `tau/2`, `rampguard_model::RELAXATION_DT_FRACTION`).

    use proptest::prelude::*;

    fn sensors() -> impl Strategy<Value = String> {
        let one = (
            0.001f64..=1.0,
            prop::sample::select(vec![
                "\"flow\"",
                "\"speed\"",
                "\"density\"",
                "\"flow\", \"speed\"",
                "\"flow\", \"speed\", \"density\"",
            ]),
        )
            .prop_map(|(at, q)| format!("{{position_m = {:.3}, measures = [{q}]}}", 1000.0 * at));
        // the outlet's flow (the paper's y) is always there: the backstepping bank reads it
        prop::collection::vec(one, 0..4).prop_map(|mut v| {
            v.push("{position_m = 1000, measures = [\"flow\"]}".into());
            format!("sensors=[{}]", v.join(", "))
        })
    }

    fn sets() -> impl Strategy<Value = Vec<String>> {
        (
            (0.0f64..=1.0).prop_map(|u| 3600f64.powf(u)), // tau 1-3600 s, log-uniform
            prop::sample::select(vec![0.5f64, 1.0, 1.5, 2.0, 3.0]),
            prop::sample::select(vec![5.0f64, 10.0, 25.0, 50.0, 100.0, 250.0]),
            prop_oneof![Just(0.0), 0.0f64..0.05],
            -1.0f64..=1.0,
            prop::sample::select(vec!["none", "dos", "fdi", "replay"]),
            prop::sample::select(vec!["backstepping", "nonlinear"]),
            prop::sample::select(vec!["1", "2"]),
            sensors(),
            0.1f64..2.0,
            0u64..u64::MAX,
            prop::option::of(prop::sample::select(vec![0.25f64, 0.5, 1.0, 2.0])),
        )
            .prop_map(
                |(
                    tau,
                    gamma,
                    dx,
                    forcing,
                    off,
                    attack,
                    detector,
                    order,
                    sensors,
                    gain,
                    seed,
                    sample_dt,
                )| {
                    let mut sets = vec![
                        "numerics.t_end=300".into(),
                        format!("numerics.dx={dx}"),
                        format!("numerics.order={order}"),
                        format!("segment.tau={tau}"),
                        format!("segment.gamma={gamma}"),
                        format!("uncertainty.forcing.amplitude={forcing}"),
                        format!("uncertainty.mainline.offset={off}"),
                        "uncertainty.mainline.amplitude=0".into(),
                        format!("attack.kind={attack}"),
                        "attack.onset_s=150".into(),
                        "attack.record_start_s=20".into(),
                        "attack.record_end_s=120".into(),
                        "decision.warmup_s=50".into(),
                        format!("detector.kind={detector}"),
                        "control.allow_unstable=true".into(),
                        format!("control.gains=[{gain}, {gain}, {gain}]"),
                        format!("seed={seed}"),
                    ];
                    sets.push(sensors);
                    if let Some(ts) = sample_dt {
                        // a loop period of its own: the plant substeps it (CFL and tau/2)
                        sets.push(format!("numerics.sample_dt={ts}"));
                        sets.push("numerics.max_substeps=64".into());
                    }
                    if detector == "nonlinear" {
                        // the estimators on the plant's grid (the detector's default is finer)
                        sets.push(format!("detector.dx={}", dx.max(20.0)));
                    }
                    sets
                },
            )
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: super::cases_or(24), ..ProptestConfig::default() })]
        #[test]
        fn physical_envelope_never_breaks_down_and_conserves(sets in sets()) {
            // demand beyond 150 % of a mode's capacity (which gamma moves) is outside the
            // envelope, and refused as such; any other refusal is a failure
            super::runs_through_and_conserves(&sets, &["uncertainty.mainline.offset"])?;
        }
    }
}

mod nonlinear_settings {
    //! The nonlinear detector's settings, the way the plant's envelope is tested: any value of
    //! one to three `[detector.nonlinear]` fields at once (around the default by up to six
    //! orders of magnitude either way, or an extreme: 0, -1, 1e-300, 1e300, NaN), on the
    //! `fdi-sensors` preset. Either validation refuses it, naming only fields that were drawn
    //! (a work-limit refusal included), or the run with its nominal twin goes to its end with a
    //! finite statistic: never a panic, a breakdown, or a late refusal from the detector's
    //! builder. Found with it: `rho_cap_fraction = 1e-4` passed validation and panicked in
    //! `ObservationMap::nudge` (a density cap below the estimators' density floor).

    use proptest::prelude::*;
    use rampguard_sim::{Scenario, SimError};
    use serde_json::Value;

    /// Every key of `[detector.nonlinear]` with its default (the schema's own list).
    fn keys() -> Vec<(String, Value)> {
        match serde_json::to_value(rampguard_sim::DetectorSettings::default().nonlinear) {
            Ok(Value::Object(m)) => m.into_iter().collect(),
            _ => Vec::new(),
        }
    }

    /// The TOML text of a drawn value of a key whose default is `default`.
    fn value(default: &Value, u: f64, extreme: usize) -> Option<String> {
        const EXTREMES: [&str; 6] = ["0.0", "-1.0", "1e-300", "1e300", "nan", "-1e-9"];
        match default {
            Value::Bool(_) => Some((u < 0.5).to_string()),
            Value::Number(n) if n.is_u64() => Some(((u * 50.0) as i64 - 2).to_string()),
            Value::Number(n) => {
                if extreme == 0 {
                    return Some(EXTREMES[(u * 6.0) as usize % 6].to_string());
                }
                let d = n.as_f64().filter(|d| *d != 0.0).unwrap_or(1.0);
                Some(format!("{:?}", d * 10f64.powf(12.0 * u - 6.0)))
            }
            _ => None,
        }
    }

    fn sets() -> impl Strategy<Value = Vec<String>> {
        prop::collection::vec((0usize..64, 0.0f64..1.0, 0usize..8), 1..=3).prop_map(|draws| {
            let keys = keys();
            let mut sets: Vec<String> = [
                "numerics.t_end=300",
                "numerics.dx=20",
                "numerics.order=1",
                "attack.onset_s=150",
                "decision.warmup_s=50",
                // a bounded cost per case: more work is refused, naming a drawn field
                "limits.cell_updates=3e8",
            ]
            .iter()
            .map(ToString::to_string)
            .collect();
            for (i, u, extreme) in draws {
                let (key, default) = &keys[i % keys.len()];
                if let Some(v) = value(default, u, extreme) {
                    sets.push(format!("detector.nonlinear.{key}={v}"));
                }
            }
            sets
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: super::cases_or(48), ..ProptestConfig::default() })]
        #[test]
        fn any_setting_is_refused_by_name_or_runs(sets in sets()) {
            let drawn: Vec<String> = sets[6..]
                .iter()
                .filter_map(|s| s.split_once('=').map(|(p, _)| p.to_string()))
                .collect();
            let sc = match Scenario::load_with_overrides("fdi-sensors", &sets) {
                Ok(s) => s,
                // a value of the wrong type (a negative count): refused by its path
                Err(rampguard_sim::ScenarioError::Override { path, .. }) if drawn.contains(&path) => {
                    return Ok(());
                }
                Err(e) => return Err(TestCaseError::fail(format!("{sets:?}: {e}"))),
            };
            match rampguard_sim::prepare(&sc) {
                Err(SimError::Invalid(e)) => {
                    prop_assert!(
                        e.iter().all(|f| drawn.contains(&f.path)),
                        "{sets:?}: refused naming another field: {e:?}"
                    );
                    return Ok(());
                }
                Err(e) => prop_assert!(false, "{sets:?}: {e}"),
                Ok(_) => {}
            }
            let run = std::panic::catch_unwind(|| rampguard_sim::run(&sc, None));
            match run {
                Ok(Ok(r)) => {
                    prop_assert!(r.timeseries.last().unwrap().signals.t >= 299.0);
                    let finite = r
                        .timeseries
                        .iter()
                        .filter_map(|s| s.detection.as_ref())
                        .all(|d| d.r.is_finite() && d.r_stat.is_finite());
                    prop_assert!(finite, "{sets:?}: a non-finite statistic");
                }
                Ok(Err(e)) => prop_assert!(false, "{sets:?}: accepted, then {e}"),
                Err(_) => prop_assert!(false, "{sets:?}: accepted, then a panic"),
            }
        }
    }
}

/// The `fdi` preset with `sets` validates, runs to its end (300 s) and conserves vehicles to
/// 1e-10. A refusal that names only paths in `outside` (the envelope's edge) is skipped; any
/// other refusal or error fails.
fn runs_through_and_conserves(
    sets: &[String],
    outside: &[&str],
) -> Result<(), proptest::test_runner::TestCaseError> {
    use proptest::prelude::*;
    use rampguard_sim::SimError;
    let sc = match Scenario::load_with_overrides("fdi", sets) {
        Ok(s) => s,
        Err(e) => return Err(TestCaseError::fail(format!("{sets:?}: refused: {e}"))),
    };
    match rampguard_sim::run(&sc, None) {
        Ok(r) => {
            let c = &r.summary.conservation;
            prop_assert!(
                c.relative_error <= 1e-10,
                "{sets:?}: balance {:e}",
                c.relative_error
            );
            prop_assert!(r.timeseries.last().unwrap().signals.t >= 299.0);
        }
        Err(SimError::Invalid(e)) => {
            let edge = e.iter().all(|f| outside.contains(&f.path.as_str()));
            prop_assert!(edge, "{sets:?}: refused: {e:?}");
            prop_assume!(false, "outside the envelope");
        }
        Err(e) => prop_assert!(false, "{sets:?}: {e}"),
    }
    Ok(())
}

/// The case count: `PROPTEST_CASES` when set (to explore, with a fresh `PROPTEST_RNG_SEED`),
/// else `default`.
fn cases_or(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|c| c.parse().ok())
        .unwrap_or(default)
}

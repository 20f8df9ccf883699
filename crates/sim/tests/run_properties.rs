//! Property: editing numbers of a valid scenario at random either validates and runs, or is
//! refused naming a field; a run never panics and never writes a non-finite number (a numerical
//! breakdown is a typed error).

use proptest::prelude::*;
use rampguard_sim::{Scenario, SimError, run};

const FIELDS: [&str; 10] = [
    "numerics.t_end",
    "numerics.cfl",
    "initial.perturbation",
    "uncertainty.noise.level",
    "uncertainty.mainline.amplitude",
    "uncertainty.v_f.half_width",
    "modes[1].v_f",
    "modes[2].rho_star",
    "control.gains[2]",
    "decision.threshold",
];

fn value() -> impl Strategy<Value = String> {
    prop_oneof![
        (-2.0f64..3.0).prop_map(|x| format!("{x}")),
        (0.0f64..0.2).prop_map(|x| format!("{x}")),
        (1.0f64..60.0).prop_map(|x| format!("{x}")),
        Just("0.0".to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-1e300".to_string()),
        Just("1e-300".to_string()),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]
    #[test]
    fn a_run_never_panics_and_never_writes_non_finite_numbers(
        field in prop::sample::select(FIELDS.to_vec()),
        v in value(),
        seed in 0u64..1000,
    ) {
        let mut sets: Vec<String> = ["numerics.t_end=40", "numerics.dx=20", "numerics.order=1",
            "attack.onset_s=10", "decision.warmup_s=5", "output.fields_dx=100", "output.fields_dt=10"]
            .iter().map(|s| s.to_string()).collect();
        sets.push(format!("seed={seed}"));
        sets.push(format!("{field}={v}"));
        let scenario = match Scenario::load_with_overrides("fdi", &sets) {
            Ok(s) => s,
            Err(e) => {
                // refused while parsing: the message names the path
                prop_assert!(e.to_string().contains(field.split('[').next().unwrap_or(field)), "{e}");
                return Ok(());
            }
        };
        match run(&scenario, None) {
            Ok(r) => {
                prop_assert!(r.summary.conservation.relative_error.is_finite());
                for s in &r.timeseries {
                    let d = s.detection.as_ref().map(|d| d.r).unwrap_or(0.0);
                    for x in [s.signals.t, s.signals.q_s, s.signals.u_nominal, s.signals.u_applied, s.signals.q_in, s.signals.y, s.signals.y_meas, s.queue, d] {
                        prop_assert!(x.is_finite(), "non-finite sample at t = {}", s.signals.t);
                    }
                }
                for f in &r.fields {
                    prop_assert!(f.rho.is_finite() && f.q.is_finite() && f.v.is_finite());
                }
            }
            Err(SimError::Invalid(errors)) => {
                prop_assert!(!errors.is_empty());
                for e in &errors {
                    prop_assert!(!e.path.is_empty(), "an error without a path: {e}");
                }
            }
            // a numerical breakdown is a typed error, not a panic
            Err(SimError::Step(_)) | Err(SimError::Detect(_)) => {}
        }
    }
}

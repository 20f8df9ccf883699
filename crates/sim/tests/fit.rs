//! `rampguard fit`: recovers a known diagram from synthetic loop data (the truth is the
//! diagram the data were drawn from).

use rampguard_sim::fit::{FitError, fit, fragment, read_csv};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Loop rows of `V(rho) = 30 (1 - (rho/0.25)^1.5)` at densities spread over [0.01, 0.2] veh/m,
/// speeds with 2 % relative noise (a seeded ChaCha stream), two sensors, and two empty
/// intervals.
fn synthetic() -> String {
    let (v_f, rho_m, gamma) = (30.0, 0.25, 1.5);
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut csv = String::from("t,sensor,flow,speed,occupancy\n");
    for i in 0..400 {
        let rho = 0.01 + 0.19 * f64::from(i) / 399.0;
        let v =
            v_f * (1.0 - (rho / rho_m).powf(gamma)) * (1.0 + 0.02 * rng.random_range(-1.0..1.0));
        let sensor = if i % 2 == 0 { "loop_100m" } else { "loop_990m" };
        csv.push_str(&format!("{},{sensor},{},{},0.1\n", 30 * i, rho * v, v));
    }
    csv.push_str("12030,loop_100m,0,-1,0\n12060,loop_990m,0,0,0\n");
    csv
}

#[test]
fn recovers_a_known_free_flow_speed_within_half_a_percent() {
    let (points, skipped, sensors) = read_csv(&synthetic(), None).unwrap();
    assert_eq!((points.len(), skipped), (400, 2));
    assert_eq!(sensors, ["loop_100m", "loop_990m"]);
    let f = fit(&points).unwrap();
    // stated tolerance: v_f within 0.5 %, rho_max within 5 %, gamma within 10 %
    assert!((f.v_f.value - 30.0).abs() < 0.005 * 30.0, "{f:?}");
    assert!((f.rho_max.value - 0.25).abs() < 0.05 * 0.25, "{f:?}");
    assert!((f.gamma.value - 1.5).abs() < 0.15, "{f:?}");
    // the 95 % interval of v_f holds the truth; residuals are the noise's size (2 % of <= 30 m/s)
    let (a, b) = f.v_f.interval().unwrap();
    assert!(a < 30.0 && 30.0 < b, "{a} {b}");
    assert!(f.rms_residual < 0.02 * 30.0 && f.r_squared > 0.95, "{f:?}");
    let text = fragment(&f, 1, "synthetic");
    let toml: toml::Value = toml::from_str(&text).unwrap();
    assert_eq!(toml["modes"][0]["id"].as_integer(), Some(1));
    assert_eq!(toml["modes"][0]["v_f"].as_float(), Some(f.v_f.value));
    assert_eq!(toml["segment"]["rho_max"].as_float(), Some(f.rho_max.value));
}

#[test]
fn one_sensor_and_bad_files() {
    let (points, _, _) = read_csv(&synthetic(), Some("loop_990m")).unwrap();
    assert_eq!(points.len(), 200);
    let e = read_csv("t,flow,speed\n1,2,3\n", None).unwrap_err();
    assert!(
        matches!(e, FitError::Format { ref field, .. } if field == "header"),
        "{e}"
    );
    let e = read_csv("t,sensor,flow,speed\n1,a,x,3\n", None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("line 2") && e.contains("flow"), "{e}");
    let e = read_csv("t,sensor,flow,speed\n1,a,-1,3\n", None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("flow") && e.contains("< 0"), "{e}");
    let (p, _, _) = read_csv("t,sensor,flow,speed\n1,a,1,30\n", None).unwrap();
    assert!(matches!(fit(&p), Err(FitError::TooFew { points: 1, .. })));
}

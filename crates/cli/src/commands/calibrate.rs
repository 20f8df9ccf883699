//! `rampguard calibrate`: a threshold from a false-alarm rate on nominal twins.

use std::time::Instant;

use rampguard_detect::RateBasis;
use rampguard_sim::calibrate::calibrate_scenario;

use crate::args::{Basis, CalibrateArgs};
use crate::commands::{load, out_dir};
use crate::failure::Failure;
use crate::print;

pub fn calibrate(a: CalibrateArgs) -> Result<(), Failure> {
    let mut scenario = load(&a.scenario)?;
    if let Some(rule) = a.rule {
        scenario.decision.rule = rule.kind();
    }
    if a.runs == 0 {
        return Err(Failure::input("--runs must be >= 1"));
    }
    if !(0.0..1.0).contains(&a.far) {
        return Err(Failure::input(format!(
            "--far = {} must be in [0, 1)",
            a.far
        )));
    }
    let basis = match a.basis {
        Basis::Run => RateBasis::Run,
        Basis::Sample => RateBasis::Sample,
    };
    let start = Instant::now();
    let rep = calibrate_scenario(&scenario, a.runs, a.far, basis)?;
    let out = out_dir(
        a.out.as_deref(),
        &scenario,
        &a.scenario.scenario,
        "-calibration",
    );
    std::fs::create_dir_all(&out)
        .map_err(|e| Failure::io(format!("cannot create {}: {e}", out.display())))?;
    let json = serde_json::to_string_pretty(&rep).map_err(|e| Failure::io(e.to_string()))?;
    let path = out.join("calibration.json");
    std::fs::write(&path, json + "\n")
        .map_err(|e| Failure::io(format!("cannot write {}: {e}", path.display())))?;
    print::calibration(&rep, start.elapsed().as_secs_f64(), &path);
    Ok(())
}

//! `rampguard calibrate`: a threshold from a false-alarm rate on nominal twins.

use std::time::Instant;

use rampguard_detect::RateBasis;
use rampguard_sim::calibrate::calibrate_scenario;
use rampguard_sim::fsio::write_atomic;

use crate::args::{Basis, CalibrateArgs};
use crate::commands::{load, out_dir};
use crate::failure::Failure;
use crate::print::{self, Out};

pub fn calibrate(a: CalibrateArgs) -> Result<(), Failure> {
    let mut scenario = load(&a.scenario)?.scenario;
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
    // the twins run without the attack: the scenario is checked as they run it
    let mut nominal = scenario.clone();
    nominal.attack.kind = rampguard_sim::AttackKind::None;
    nominal
        .validate()
        .map_err(rampguard_sim::ScenarioError::Invalid)?;
    let out = out_dir(
        a.out.as_deref(),
        &scenario,
        &a.scenario.scenario,
        "-calibration",
    )?;
    // locked before the work: a second calibration into the same directory is refused at once
    let _lock = rampguard_sim::DirLock::acquire(&out)?;
    let start = Instant::now();
    let rep = calibrate_scenario(&scenario, a.runs, a.far, basis)?;
    let json = serde_json::to_string_pretty(&rep).map_err(|e| Failure::io(e.to_string()))?;
    let path = out.join("calibration.json");
    write_atomic(&path, json + "\n").map_err(|e| Failure::file("write", &path, &e))?;
    let mut o = Out::stdout();
    print::calibration(&mut o, &rep, start.elapsed().as_secs_f64(), &path);
    o.finish()
}

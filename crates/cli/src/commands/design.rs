//! `rampguard design`: stability, Theorem 1 and the measured detector indices of a scenario.

use rampguard_sim::build;

use crate::args::DesignArgs;
use crate::commands::{load, out_dir};
use crate::failure::Failure;
use crate::print::{self, Out, say};

pub fn design(a: DesignArgs) -> Result<(), Failure> {
    let scenario = load(&a.scenario)?.scenario;
    scenario
        .validate()
        .map_err(rampguard_sim::ScenarioError::Invalid)?;
    let rep = rampguard_design::design_report(&build::design_inputs(&scenario))
        .map_err(|e| Failure::input(e.to_string()))?;
    let out = out_dir(a.out.as_deref(), &scenario, &a.scenario.scenario, "-design")?;
    let _lock = rampguard_sim::DirLock::acquire(&out)?;
    rep.write(&out).map_err(|e| {
        Failure::io(format!(
            "cannot write the design report into {}: {e}",
            out.display()
        ))
    })?;
    if let Err(e) = rampguard_report::render_design(&out) {
        print::warn(&format!("warning: design plots not drawn: {e}"));
    }
    let mut o = Out::stdout();
    say!(
        o,
        "design report for {} written to {} (design.json, design.md, report.html)",
        scenario.name,
        out.display()
    );
    o.finish()
}

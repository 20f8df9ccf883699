//! `rampguard design`: stability, Theorem 1 and the measured detector indices of a scenario.

use rampguard_sim::build;
use rampguard_sim::fsio::{DirLock, Staging};

use crate::args::DesignArgs;
use crate::commands::{load, out_dir};
use crate::failure::Failure;
use crate::print::{self, Out, say};

/// What `design` writes into its directory (what an earlier design report there is replaced
/// by).
const DESIGN_ENTRIES: [&str; 4] = ["design.json", "design.md", "report.html", "plots"];

pub fn design(a: DesignArgs) -> Result<(), Failure> {
    let scenario = load(&a.scenario)?.scenario;
    scenario
        .validate()
        .map_err(rampguard_sim::ScenarioError::Invalid)?;
    let rep = rampguard_design::design_report(&build::design_inputs(&scenario))
        .map_err(|e| Failure::input(e.to_string()))?;
    let out = out_dir(a.out.as_deref(), &scenario, &a.scenario.scenario, "-design")?;
    // locked and staged: the files move into place only once all of them are written
    let mut staging =
        Staging::new(DirLock::acquire(&out)?).map_err(|e| Failure::file("write into", &out, &e))?;
    rep.write(staging.path()).map_err(|e| {
        Failure::io(format!(
            "cannot write the design report into {}: {e} (the directory is left as it was)",
            out.display()
        ))
    })?;
    if let Err(e) = rampguard_report::render_design(staging.path()) {
        print::warn(&format!("warning: design plots not drawn: {e}"));
    }
    staging
        .commit(&DESIGN_ENTRIES, "design.json")
        .map_err(|e| Failure::file("move the design report into", &out, &e))?;
    let mut o = Out::stdout();
    say!(
        o,
        "design report for {} written to {} (design.json, design.md, report.html)",
        scenario.name,
        out.display()
    );
    o.finish()
}

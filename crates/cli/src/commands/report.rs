//! `rampguard report DIR`: redraw the plots and report.html of a saved directory.

use std::path::Path;

use rampguard_report::ReportError;

use crate::failure::Failure;
use crate::print::{Out, say};

pub fn report(dir: &Path) -> Result<(), Failure> {
    if !dir.is_dir() {
        return Err(Failure::io(format!(
            "cannot read {}: not a directory",
            dir.display()
        )));
    }
    let _lock = rampguard_sim::DirLock::acquire(dir)?;
    let r = rampguard_report::render_dir(dir).map_err(|e| match e {
        // what it could not write is exit 3; a directory or file that is not a saved run's is
        // bad input
        e @ (ReportError::Write { .. } | ReportError::Draw { .. }) => Failure::io(e.to_string()),
        e => Failure::input(e.to_string()),
    })?;
    let mut o = Out::stdout();
    say!(o, "{} plots and {}", r.plots.len(), r.html.display());
    o.finish()
}

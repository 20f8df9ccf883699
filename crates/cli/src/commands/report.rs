//! `rampguard report DIR`: redraw the plots and report.html of a saved directory.

use std::path::Path;

use crate::failure::Failure;

pub fn report(dir: &Path) -> Result<(), Failure> {
    let r = rampguard_report::render_dir(dir).map_err(|e| Failure::input(e.to_string()))?;
    println!("{} plots and {}", r.plots.len(), r.html.display());
    Ok(())
}

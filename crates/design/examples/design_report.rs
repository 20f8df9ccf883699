//! Write `design.json` and `design.md` for the paper's modes into the directory given as the
//! first argument (default `out/design`).

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "out/design".into());
    let report = rampguard_design::design_report(&rampguard_design::DesignInputs::paper())?;
    report.write(std::path::Path::new(&dir))?;
    println!("{}", report.to_markdown());
    Ok(())
}

//! `rampguard fit CSV`: a mode's fundamental diagram from nominal loop data
//! ([`rampguard_sim::fit`]); the TOML fragment on standard output or in `--out`.

use std::path::PathBuf;

use clap::Args;
use rampguard_sim::fit::{FitError, fit as fit_points, fragment, read_csv};

use crate::failure::Failure;
use crate::print::Out;

#[derive(Args)]
pub struct FitArgs {
    /// The CSV: header `t,sensor,flow,speed` (optionally `,occupancy`), one row per sensor and
    /// interval; flow over all lanes in veh/s, mean speed in m/s.
    pub csv: PathBuf,
    /// Fit only this sensor's rows (default: every sensor's, pooled).
    #[arg(long)]
    pub sensor: Option<String>,
    /// The mode id the fragment's `[[modes]]` entry is for.
    #[arg(long, default_value_t = 1)]
    pub mode: u32,
    /// Write the fragment to this file instead of standard output.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub fn fit(a: FitArgs) -> Result<(), Failure> {
    let text = std::fs::read_to_string(&a.csv).map_err(|e| Failure::file("read", &a.csv, &e))?;
    let path = a.csv.display().to_string();
    let input = |e: FitError| Failure::input(format!("{path}: {e}"));
    let (points, skipped, sensors) = read_csv(&text, a.sensor.as_deref()).map_err(input)?;
    if let Some(s) = &a.sensor
        && !sensors.iter().any(|x| x == s)
    {
        return Err(Failure::input(format!(
            "{path}: --sensor {s}: no such sensor (the file has: {})",
            sensors.join(", ")
        )));
    }
    let f = fit_points(&points).map_err(|e| match e {
        FitError::TooFew { points, min, .. } => input(FitError::TooFew {
            points,
            min,
            filter: a
                .sensor
                .as_ref()
                .map_or_else(String::new, |s| format!(" of sensor {s}")),
        }),
        e => input(e),
    })?;
    let source = format!(
        "{path}, {} ({} rows without vehicles skipped)",
        a.sensor.as_ref().map_or_else(
            || format!("sensors {}", sensors.join(", ")),
            |s| format!("sensor {s}")
        ),
        skipped
    );
    let text = fragment(&f, a.mode, &source);
    match &a.out {
        Some(out) => std::fs::write(out, &text).map_err(|e| Failure::file("write", out, &e)),
        None => {
            let mut o = Out::stdout();
            o.text(format_args!("{text}"));
            o.finish()
        }
    }
}

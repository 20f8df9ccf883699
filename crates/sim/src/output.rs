//! Writing a run to a directory: `summary.json`, `timeseries.csv`, `fields.csv`, `scenario.toml`.

use std::fmt::Write as _;
use std::io;
use std::path::Path;

use crate::simulation::RunResult;

/// The files [`write_outputs`] writes (and only these are overwritten).
pub const FILES: [&str; 4] = [
    "summary.json",
    "timeseries.csv",
    "fields.csv",
    "scenario.toml",
];

/// A number for CSV: shortest round-trip text; non-finite values (never expected) as empty.
fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v}")
    } else {
        String::new()
    }
}

/// Writes the four files of `result` into `dir` (created if needed).
pub fn write_outputs(dir: &Path, result: &RunResult) -> io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let summary = serde_json::to_string_pretty(&result.summary).map_err(io::Error::other)?;
    std::fs::write(dir.join("summary.json"), summary + "\n")?;

    std::fs::write(dir.join("timeseries.csv"), timeseries_csv(result))?;

    let mut f = String::from("t,x,rho,q,v\n");
    for s in &result.fields {
        let _ = writeln!(
            f,
            "{},{},{},{},{}",
            num(s.t),
            num(s.x),
            num(s.rho),
            num(s.q),
            num(s.v)
        );
    }
    std::fs::write(dir.join("fields.csv"), f)?;

    let toml = result.scenario.to_toml_string().map_err(io::Error::other)?;
    std::fs::write(
        dir.join("scenario.toml"),
        format!(
            "# Resolved scenario of this run; `rampguard simulate scenario.toml` reruns it.\n{toml}"
        ),
    )?;
    Ok(())
}

/// `timeseries.csv`: the loop's signals, and with detection `r, r_stat, zeta_1..zeta_m,
/// best_detector, alarm`.
pub fn timeseries_csv(result: &RunResult) -> String {
    let m = result
        .timeseries
        .iter()
        .find_map(|s| s.detection.as_ref().map(|d| d.zeta.len()))
        .unwrap_or(0);
    let mut ts =
        String::from("t,alpha,sigma,sigma_applied,q_s,u_nominal,u_applied,q_in,y,y_meas,queue");
    if m > 0 {
        ts.push_str(",r,r_stat");
        for j in 1..=m {
            let _ = write!(ts, ",zeta_{j}");
        }
        ts.push_str(",best_detector,alarm");
    }
    ts.push('\n');
    for s in &result.timeseries {
        let _ = write!(
            ts,
            "{},{},{},{},{},{},{},{},{},{},{}",
            num(s.t),
            s.alpha,
            s.sigma,
            s.sigma_applied,
            num(s.q_s),
            num(s.u_nominal),
            num(s.u_applied),
            num(s.q_in),
            num(s.y),
            num(s.y_meas),
            num(s.queue)
        );
        if let Some(d) = &s.detection {
            let _ = write!(ts, ",{},{}", num(d.r), num(d.r_stat));
            for z in &d.zeta {
                let _ = write!(ts, ",{}", num(*z));
            }
            let _ = write!(ts, ",{},{}", d.best_detector, u8::from(d.alarm));
        }
        ts.push('\n');
    }
    ts
}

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

/// `timeseries.csv`: the loop's signals, then with detection `r, r_stat`, the generator's
/// components (`zeta_1..zeta_m` for the backstepping bank), `best_detector, alarm`, then one
/// column per sensor channel (`flow_1000m`, ...: measured values).
pub fn timeseries_csv(result: &RunResult) -> String {
    let detect = result.timeseries.iter().any(|s| s.detection.is_some());
    let mut ts =
        String::from("t,alpha,sigma,sigma_applied,q_s,u_nominal,u_applied,q_in,y,y_meas,queue");
    if detect {
        ts.push_str(",r,r_stat");
        for c in &result.components {
            let _ = write!(ts, ",{c}");
        }
        ts.push_str(",best_detector,alarm");
    }
    for c in &result.channels {
        let _ = write!(ts, ",{c}");
    }
    ts.push('\n');
    for s in &result.timeseries {
        let _ = write!(
            ts,
            "{},{},{},{},{},{},{},{},{},{},{}",
            num(s.signals.t),
            s.signals.alpha,
            s.signals.sigma,
            s.signals.sigma_applied,
            num(s.signals.q_s),
            num(s.signals.u_nominal),
            num(s.signals.u_applied),
            num(s.signals.q_in),
            num(s.signals.y),
            num(s.signals.y_meas),
            num(s.queue)
        );
        if let Some(d) = &s.detection {
            let _ = write!(ts, ",{},{}", num(d.r), num(d.r_stat));
            for z in &d.zeta {
                let _ = write!(ts, ",{}", num(*z));
            }
            let _ = write!(ts, ",{},{}", d.best_detector, u8::from(d.alarm));
        }
        for v in &s.readings {
            let _ = write!(ts, ",{}", num(*v));
        }
        ts.push('\n');
    }
    ts
}

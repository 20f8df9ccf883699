//! Writing a run to a directory: `summary.json`, `timeseries.csv`, `fields.csv`, `scenario.toml`.

use std::fmt::Write as _;
use std::io;
use std::path::Path;

use crate::Scenario;
use crate::simulation::RunResult;

/// Everything `rampguard run` and `simulate` write into a run directory ([`FILES`], the
/// detector's feed, the figures); what [`prepare_run_dir`] clears.
pub const RUN_ENTRIES: [&str; 7] = [
    "summary.json",
    "timeseries.csv",
    "fields.csv",
    "scenario.toml",
    "inputs.jsonl",
    "report.html",
    "plots",
];

/// Why a run directory cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    /// It holds the outputs of another scenario (or files that are not a run's).
    #[error(
        "{dir} holds {found}; pass --force to replace what a run writes there, or choose \
         another --out"
    )]
    Other {
        /// The directory.
        dir: String,
        /// What it holds.
        found: String,
    },
    /// It cannot be created or written.
    #[error("cannot {what} {path}: {source}")]
    Io {
        /// What was being done.
        what: &'static str,
        /// The path.
        path: String,
        /// The cause.
        source: io::Error,
    },
}

/// Readies `dir` for a run of `scenario` before any simulation: a directory that is not empty
/// must hold a run of the same resolved scenario (its `scenario.toml`) unless `force`; then
/// what a run writes ([`RUN_ENTRIES`]) is removed, so no stale file (plots of an earlier run)
/// stays beside the new ones, and a probe file checks that `dir` is writable.
pub fn prepare_run_dir(dir: &Path, scenario: &Scenario, force: bool) -> Result<(), RunDirError> {
    let io = |what, path: &Path, source| RunDirError::Io {
        what,
        path: path.display().to_string(),
        source,
    };
    let non_empty = std::fs::read_dir(dir).is_ok_and(|mut d| d.next().is_some());
    if non_empty && !force {
        let toml = scenario.to_toml_string().map_err(io::Error::other);
        let existing = std::fs::read_to_string(dir.join("scenario.toml")).ok();
        let same = match (existing, toml) {
            (Some(e), Ok(t)) => e.lines().filter(|l| !l.starts_with('#')).eq(t.lines()),
            _ => false,
        };
        if !same {
            let found = if dir.join("scenario.toml").is_file() {
                "the outputs of another scenario (its scenario.toml differs)"
            } else {
                "files that are not a run's outputs (no scenario.toml)"
            };
            return Err(RunDirError::Other {
                dir: dir.display().to_string(),
                found: found.to_string(),
            });
        }
    }
    for name in RUN_ENTRIES {
        let p = dir.join(name);
        let r = if p.is_dir() {
            std::fs::remove_dir_all(&p)
        } else if p.exists() {
            std::fs::remove_file(&p)
        } else {
            Ok(())
        };
        r.map_err(|e| io("remove", &p, e))?;
    }
    std::fs::create_dir_all(dir).map_err(|e| io("create", dir, e))?;
    let probe = dir.join(".rampguard-write-probe");
    std::fs::write(&probe, b"").map_err(|e| io("write into", dir, e))?;
    std::fs::remove_file(&probe).map_err(|e| io("remove", &probe, e))?;
    Ok(())
}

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
            "# Resolved scenario of this run: `rampguard run scenario.toml` reruns it;\n\
             # `rampguard simulate scenario.toml` runs its closed loop without the detectors.\n\
             {toml}"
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

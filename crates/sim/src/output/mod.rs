//! Writing a run to a directory: `summary.json`, `timeseries.csv`, `fields.csv`, `scenario.toml`.
//!
//! Two ways, same bytes: [`write_outputs`] writes a finished in-memory [`RunResult`];
//! [`RunStream`] appends the rows to the files as the run goes (what `rampguard run` and
//! `simulate` do, so that memory does not grow with `t_end`). Both format the rows with
//! the same row functions (`output/rows.rs`: [`timeseries_csv`], [`fields_csv`]).

use std::io;
use std::path::Path;

use crate::Scenario;
use crate::fsio::{DirLock, LockError, Staging, is_bookkeeping};
use crate::simulation::RunResult;

pub mod num;
mod rows;
mod stream;

pub use rows::{FIELDS_HEADER, fields_csv, timeseries_csv};
pub use stream::{RunStream, StreamError, StreamStats};

/// Everything `rampguard run` and `simulate` write into a run directory ([`FILES`], the
/// detector's feed, the figures); what [`RunDir::commit`] replaces.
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
    /// It holds something else than a run of this scenario's name: another scenario's outputs,
    /// or files that are not a run's.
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
    /// Another process is writing into it.
    #[error(transparent)]
    Locked(#[from] LockError),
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

/// A run directory, locked and staged ([`crate::fsio`]): the run writes its files into
/// [`RunDir::staging`], and [`RunDir::commit`] moves them into place, replacing what an earlier
/// run wrote ([`RUN_ENTRIES`]). Dropped without a commit (a failed run, a full disk), it leaves
/// the directory as it was.
#[derive(Debug)]
pub struct RunDir {
    staging: Staging,
    replaces: Option<String>,
}

impl RunDir {
    /// Readies `dir` for a run of `scenario` before any simulation: locks it (a second writer
    /// is refused), then checks what it holds. Empty (or new): fine. A run of a scenario of the
    /// same `name` (its `scenario.toml`): it is replaced, and [`RunDir::replaces`] says how the
    /// earlier run differs. Anything else (another scenario's run, files that are not a run's):
    /// refused unless `force`. Then a staging directory is created inside, which is also the
    /// check that `dir` is writable.
    pub fn open(dir: &Path, scenario: &Scenario, force: bool) -> Result<RunDir, RunDirError> {
        let io = |what, path: &Path, source| RunDirError::Io {
            what,
            path: path.display().to_string(),
            source,
        };
        let lock = DirLock::acquire(dir)?;
        let non_empty = std::fs::read_dir(dir)
            .map_err(|e| io("read", dir, e))?
            .flatten()
            .any(|e| !is_bookkeeping(&e.file_name().to_string_lossy()));
        let mut replaces = None;
        if non_empty {
            let existing = std::fs::read_to_string(dir.join("scenario.toml"))
                .ok()
                .and_then(|t| Scenario::from_toml_str(&t).ok());
            match existing {
                Some(e) if e.name == scenario.name => replaces = earlier_run(&e, scenario),
                found if !force => {
                    let found = match found {
                        Some(e) => format!(
                            "the outputs of another scenario (`{}`, not `{}`)",
                            e.name, scenario.name
                        ),
                        None => "files that are not a run's outputs (no scenario.toml of a \
                                 run)"
                            .to_string(),
                    };
                    return Err(RunDirError::Other {
                        dir: dir.display().to_string(),
                        found,
                    });
                }
                _ => {}
            }
        }
        let staging = Staging::new(lock).map_err(|e| io("write into", dir, e))?;
        Ok(RunDir { staging, replaces })
    }

    /// Where the run writes its files.
    pub fn staging(&self) -> &Path {
        self.staging.path()
    }

    /// The directory.
    pub fn dir(&self) -> &Path {
        self.staging.dir()
    }

    /// When the directory held an earlier run of the same scenario name that differs: how
    /// (`seed: 1 there, 8 here`).
    pub fn replaces(&self) -> Option<&str> {
        self.replaces.as_deref()
    }

    /// Moves the staged files into the directory, replacing what an earlier run wrote
    /// ([`RUN_ENTRIES`]; `summary.json` last), and returns the names written.
    pub fn commit(&mut self) -> Result<Vec<String>, RunDirError> {
        let mut names: Vec<String> = std::fs::read_dir(self.staging.path())
            .and_then(|d| {
                d.map(|e| e.map(|e| e.file_name().to_string_lossy().into_owned()))
                    .collect()
            })
            .map_err(|e| RunDirError::Io {
                what: "read",
                path: self.staging.path().display().to_string(),
                source: e,
            })?;
        names.sort_by_key(|n| RUN_ENTRIES.iter().position(|e| e == n));
        self.staging
            .commit(&RUN_ENTRIES, "summary.json")
            .map_err(|e| RunDirError::Io {
                what: "move the outputs into",
                path: self.dir().display().to_string(),
                source: e,
            })?;
        Ok(names)
    }
}

/// How the earlier run `there` differs from `here`: the first differing key of their TOML
/// (`None` when they are the same scenario).
fn earlier_run(there: &Scenario, here: &Scenario) -> Option<String> {
    let (Ok(a), Ok(b)) = (toml::Value::try_from(there), toml::Value::try_from(here)) else {
        return Some("its scenario.toml differs".into());
    };
    first_difference("", &a, &b).map(|(path, x, y)| format!("{path}: {x} there, {y} here"))
}

/// The first path at which `a` and `b` differ, with both values as TOML text (`(absent)`).
fn first_difference(
    path: &str,
    a: &toml::Value,
    b: &toml::Value,
) -> Option<(String, String, String)> {
    use toml::Value as V;
    let key = |k: &str| {
        if path.is_empty() {
            k.to_string()
        } else {
            format!("{path}.{k}")
        }
    };
    match (a, b) {
        (V::Table(x), V::Table(y)) => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            keys.into_iter().find_map(|k| match (x.get(k), y.get(k)) {
                (Some(u), Some(v)) => first_difference(&key(k), u, v),
                (u, v) => Some((
                    key(k),
                    u.map_or("(absent)".into(), ToString::to_string),
                    v.map_or("(absent)".into(), ToString::to_string),
                )),
            })
        }
        (V::Array(x), V::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (u, v))| first_difference(&format!("{path}[{i}]"), u, v)),
        _ if a == b => None,
        _ => Some((path.to_string(), a.to_string(), b.to_string())),
    }
}

/// The files [`write_outputs`] writes (and only these are overwritten).
pub const FILES: [&str; 4] = [
    "summary.json",
    "timeseries.csv",
    "fields.csv",
    "scenario.toml",
];

/// Writes the four files of `result` into `dir` (created if needed).
pub fn write_outputs(dir: &Path, result: &RunResult) -> io::Result<()> {
    std::fs::create_dir_all(dir)?;
    write_summary(dir, &result.summary)?;

    std::fs::write(dir.join("timeseries.csv"), timeseries_csv(result))?;
    std::fs::write(dir.join("fields.csv"), fields_csv(&result.fields))?;
    write_scenario(dir, &result.scenario)
}

/// Writes `summary.json` into `dir`.
pub fn write_summary(dir: &Path, summary: &rampguard_schema::Summary) -> io::Result<()> {
    let text = serde_json::to_string_pretty(summary).map_err(io::Error::other)?;
    std::fs::write(dir.join("summary.json"), text + "\n")
}

/// Writes `scenario.toml` (the resolved scenario, with a comment saying how to rerun it) into
/// `dir`.
pub fn write_scenario(dir: &Path, scenario: &Scenario) -> io::Result<()> {
    let toml = scenario.to_toml_string().map_err(io::Error::other)?;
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

//! The exit-code table of README.md ("Exit codes": 0 ran, 1 numerical breakdown, 2 bad input,
//! 3 a file or directory that cannot be read or written, 141 standard output closed by its
//! reader) and the one function that applies it, [`exit`]. Every failure is a [`Failure`] of
//! one [`Code`]; the commands never choose a number.

use std::io;
use std::process::ExitCode;

use rampguard_sim::campaign::CampaignError;
use rampguard_sim::{ScenarioError, SimError};

/// The rows of the exit-code table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Code {
    /// 1: numerical breakdown.
    Breakdown,
    /// 2: bad input.
    Input,
    /// 3: a file or directory that cannot be read or written.
    Io,
    /// 141: standard output closed by its reader.
    ClosedPipe,
}

impl Code {
    /// The process exit status of the row.
    pub fn status(self) -> u8 {
        match self {
            Code::Breakdown => 1,
            Code::Input => 2,
            Code::Io => 3,
            Code::ClosedPipe => 141,
        }
    }
}

/// A failure with its row of the table and the lines to print on stderr.
#[derive(Debug)]
pub struct Failure {
    pub code: Code,
    pub lines: Vec<String>,
}

impl Failure {
    fn of(code: Code, line: impl Into<String>) -> Self {
        Self {
            code,
            lines: vec![format!("error: {}", line.into())],
        }
    }

    /// Bad input (exit 2).
    pub fn input(line: impl Into<String>) -> Self {
        Self::of(Code::Input, line)
    }

    /// A file or directory could not be read or written (exit 3).
    pub fn io(line: impl Into<String>) -> Self {
        Self::of(Code::Io, line)
    }

    /// Writing standard output failed: a closed pipe ends quietly (141), anything else (a full
    /// disk) is exit 3.
    pub fn stdout(e: &io::Error) -> Self {
        if e.kind() == io::ErrorKind::BrokenPipe {
            Self {
                code: Code::ClosedPipe,
                lines: Vec::new(),
            }
        } else {
            Self::io(format!("cannot write to standard output: {e}"))
        }
    }

    /// Reading or writing `what` failed with `e` (exit 3), named with the path.
    pub fn file(what: &str, path: &std::path::Path, e: &io::Error) -> Self {
        Self::io(format!("cannot {what} {}: {e}", path.display()))
    }
}

/// Applies the table: prints the failure's lines on stderr (a closed stderr is ignored) and
/// returns its status; `Ok` is 0.
pub fn exit(result: Result<(), Failure>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            for l in &f.lines {
                crate::print::warn(l);
            }
            ExitCode::from(f.code.status())
        }
    }
}

impl From<ScenarioError> for Failure {
    fn from(e: ScenarioError) -> Self {
        match e {
            ScenarioError::Invalid(errors) => invalid(&errors),
            e @ ScenarioError::Io { .. } => Failure::io(e.to_string()),
            e => Failure::input(e.to_string()),
        }
    }
}

fn invalid(errors: &[rampguard_sim::FieldError]) -> Failure {
    let mut lines = vec!["error: invalid scenario:".to_string()];
    lines.extend(
        errors
            .iter()
            .map(|e| format!("  {}", rampguard_sim::scenario::problem_line(e))),
    );
    Failure {
        code: Code::Input,
        lines,
    }
}

impl From<SimError> for Failure {
    fn from(e: SimError) -> Self {
        match e {
            SimError::Invalid(errors) => invalid(&errors),
            e => Failure::of(Code::Breakdown, e.to_string()),
        }
    }
}

impl From<CampaignError> for Failure {
    fn from(e: CampaignError) -> Self {
        match e {
            CampaignError::Io { .. } => Failure::io(e.to_string()),
            CampaignError::Scenario(e) => e.into(),
            CampaignError::Sim(e) => e.into(),
            e => Failure::input(e.to_string()),
        }
    }
}

impl From<rampguard_sim::LockError> for Failure {
    fn from(e: rampguard_sim::LockError) -> Self {
        match e {
            e @ rampguard_sim::LockError::Held { .. } => Failure::input(e.to_string()),
            e @ rampguard_sim::LockError::Io { .. } => Failure::io(e.to_string()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rampguard_model::StepError;

    #[test]
    fn breakdown_is_exit_1_bad_input_exit_2() {
        let f: Failure = SimError::Step(StepError::NonFinite {
            t: 3.0,
            cell: 7,
            value: f64::NAN,
        })
        .into();
        assert_eq!(f.code.status(), 1);
        assert!(f.lines[0].contains("numerical breakdown") && f.lines[0].contains("cell 7"));
        let f: Failure = SimError::Invalid(vec![rampguard_sim::FieldError::new(
            "numerics.dx",
            "0.0",
            "must be finite and > 0",
        )])
        .into();
        assert_eq!(f.code.status(), 2);
        assert!(f.lines.iter().any(|l| l.contains("numerics.dx = 0.0")));
    }

    #[test]
    fn a_closed_pipe_is_quiet_and_a_full_disk_is_exit_3() {
        let f = Failure::stdout(&io::Error::from(io::ErrorKind::BrokenPipe));
        assert_eq!((f.code.status(), f.lines.len()), (141, 0));
        let f = Failure::stdout(&io::Error::from(io::ErrorKind::StorageFull));
        assert_eq!(f.code.status(), 3);
        assert!(f.lines[0].contains("standard output"), "{:?}", f.lines);
        let f: Failure = ScenarioError::Io {
            path: "a.toml".into(),
            message: "permission denied".into(),
        }
        .into();
        assert_eq!(f.code.status(), 3);
    }
}

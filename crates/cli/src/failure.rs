//! Failures and their exit codes: 0 ran (whatever the traffic or the detector did), 1 numerical
//! breakdown, 2 bad input (each problem on its own line, naming the field), 3 an input or output
//! file or directory that cannot be read or written.

use rampguard_sim::campaign::CampaignError;
use rampguard_sim::{ScenarioError, SimError};

/// A failure with its exit code and the lines to print on stderr.
pub struct Failure {
    pub code: u8,
    pub lines: Vec<String>,
}

impl Failure {
    /// Bad input (exit 2).
    pub fn input(line: impl Into<String>) -> Self {
        Self {
            code: 2,
            lines: vec![format!("error: {}", line.into())],
        }
    }

    /// A file or directory could not be read or written (exit 3).
    pub fn io(line: impl Into<String>) -> Self {
        Self {
            code: 3,
            lines: vec![format!("error: {}", line.into())],
        }
    }
}

impl From<ScenarioError> for Failure {
    fn from(e: ScenarioError) -> Self {
        match e {
            ScenarioError::Invalid(errors) => invalid(&errors),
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
    Failure { code: 2, lines }
}

impl From<SimError> for Failure {
    fn from(e: SimError) -> Self {
        match e {
            SimError::Invalid(errors) => invalid(&errors),
            e => Failure {
                code: 1,
                lines: vec![format!("error: {e}")],
            },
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
        assert_eq!(f.code, 1);
        assert!(f.lines[0].contains("numerical breakdown") && f.lines[0].contains("cell 7"));
        let f: Failure = SimError::Invalid(vec![rampguard_sim::FieldError::new(
            "numerics.dx",
            "0.0",
            "must be finite and > 0",
        )])
        .into();
        assert_eq!(f.code, 2);
        assert!(f.lines.iter().any(|l| l.contains("numerics.dx = 0.0")));
    }
}

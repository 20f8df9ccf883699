//! What a residual generator's most likely component says about the law the meter applies.
//!
//! A bank's components are hypotheses about the command the meter acts on: the law of a mode
//! (the backstepping bank's observer that matches best; the nonlinear bank's "mode `m`'s law
//! since `s`"), or "the previous mode's law is still applied since the supervisor's last switch"
//! (a blocked switch, DoS). Files spell them as today: a mode as its id (`"3"`), the previous law
//! as `"previous"`.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// The law a hypothesis says the meter applies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Hypothesis {
    /// The law of mode `id` (1-based).
    Mode(u32),
    /// The law of the command before the supervisor's last switch (a blocked switch).
    Previous,
}

impl Hypothesis {
    /// The mode whose law the hypothesis names, given the command `before_last_switch` that the
    /// supervisor sent before its last switch (its current command when it never switched):
    /// `Mode(m) -> m`, `Previous -> before_last_switch`.
    pub fn law(self, before_last_switch: u32) -> u32 {
        match self {
            Hypothesis::Mode(m) => m,
            Hypothesis::Previous => before_last_switch,
        }
    }
}

impl fmt::Display for Hypothesis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Hypothesis::Mode(m) => write!(f, "{m}"),
            Hypothesis::Previous => f.write_str("previous"),
        }
    }
}

/// A text that is neither a mode id nor `previous`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{0}` is not a hypothesis: a mode id (1, 2, ...) or `previous`")]
pub struct ParseHypothesisError(pub String);

impl FromStr for Hypothesis {
    type Err = ParseHypothesisError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "previous" {
            return Ok(Hypothesis::Previous);
        }
        match s.parse::<u32>() {
            Ok(m) if m >= 1 => Ok(Hypothesis::Mode(m)),
            _ => Err(ParseHypothesisError(s.to_string())),
        }
    }
}

impl Serialize for Hypothesis {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for Hypothesis {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn files_spell_a_mode_by_its_id_and_the_blocked_switch_as_previous() {
        for (h, text) in [
            (Hypothesis::Mode(3), "\"3\""),
            (Hypothesis::Previous, "\"previous\""),
        ] {
            assert_eq!(serde_json::to_string(&h).unwrap(), text);
            assert_eq!(serde_json::from_str::<Hypothesis>(text).unwrap(), h);
        }
        for bad in ["\"0\"", "\"\"", "\"prev\"", "\"-1\""] {
            assert!(serde_json::from_str::<Hypothesis>(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn the_previous_law_is_the_command_before_the_last_switch() {
        assert_eq!(Hypothesis::Previous.law(2), 2);
        assert_eq!(Hypothesis::Mode(3).law(2), 3);
    }
}

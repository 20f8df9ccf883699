//! Validation problems of settings, shared by every crate: one [`FieldError`] per violated rule,
//! naming the TOML path, the value and the rule, and the small [`Checks`] collector that the
//! settings types' `validate(prefix)` methods feed.
//!
//! Displays as `modes[1].rho_star = 0.2 must be < segment.rho_max = 0.16`.

use std::fmt;

use serde::{Deserialize, Serialize};

/// One violated rule: the TOML path (0-based array positions), the value as text and the rule.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FieldError {
    /// TOML path of the offending key, e.g. `schedule.changes[0].mode`.
    pub path: String,
    /// The offending value as text (`NaN`, `inf`, `1e300`, `(missing)`, `[1.8, 2.4]`).
    pub value: String,
    /// The rule it breaks, e.g. `must be finite and > 0`.
    pub rule: String,
}

impl FieldError {
    /// A problem at `path`.
    pub fn new(path: impl Into<String>, value: impl Into<String>, rule: impl Into<String>) -> Self {
        Self {
            path: path.into(),
            value: value.into(),
            rule: rule.into(),
        }
    }
}

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} = {} {}", self.path, self.value, self.rule)
    }
}

/// Formats a number for messages: shortest round-trip text (`0.1`, `1e300`, `NaN`, `inf`).
pub fn num(v: f64) -> String {
    format!("{v:?}")
}

/// Joins a settings prefix and a key: `join("detector", "dx") = "detector.dx"`,
/// `join("", "seed") = "seed"`.
pub fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_string()
    } else {
        format!("{prefix}.{key}")
    }
}

/// Collects the problems of one or more settings; every `check` returns whether the value passed,
/// so dependent rules can skip a value that already failed (one bad value, one error).
#[derive(Debug, Default)]
pub struct Checks<'a> {
    prefix: &'a str,
    errors: Vec<FieldError>,
}

impl<'a> Checks<'a> {
    /// Problems of the settings at `prefix` (`""` for the root).
    pub fn new(prefix: &'a str) -> Self {
        Self {
            prefix,
            errors: Vec::new(),
        }
    }

    /// The full path of `key`.
    pub fn path(&self, key: &str) -> String {
        join(self.prefix, key)
    }

    /// Records a problem at `key` (relative to the prefix).
    pub fn err(&mut self, key: &str, value: impl Into<String>, rule: impl Into<String>) {
        let p = self.path(key);
        self.errors.push(FieldError::new(p, value, rule));
    }

    /// `rule(v)` must hold; otherwise records `v` with `text`.
    pub fn require(&mut self, key: &str, v: f64, ok: bool, text: impl Into<String>) -> bool {
        if !ok {
            self.err(key, num(v), text);
        }
        ok
    }

    /// `lo <= v <= hi`, finite.
    pub fn within(&mut self, key: &str, v: f64, lo: f64, hi: f64) -> bool {
        let ok = v.is_finite() && v >= lo && v <= hi;
        self.require(
            key,
            v,
            ok,
            format!("must be finite and in [{}, {}]", num(lo), num(hi)),
        )
    }

    /// `lo < v <= hi`, finite.
    pub fn above_within(&mut self, key: &str, v: f64, lo: f64, hi: f64) -> bool {
        let ok = v.is_finite() && v > lo && v <= hi;
        self.require(
            key,
            v,
            ok,
            format!("must be finite and in ({}, {}]", num(lo), num(hi)),
        )
    }

    /// Finite and `> 0`.
    pub fn positive(&mut self, key: &str, v: f64) -> bool {
        self.require(key, v, v.is_finite() && v > 0.0, "must be finite and > 0")
    }

    /// Finite and `>= 0`.
    pub fn non_negative(&mut self, key: &str, v: f64) -> bool {
        self.require(key, v, v.is_finite() && v >= 0.0, "must be finite and >= 0")
    }

    /// Finite.
    pub fn finite(&mut self, key: &str, v: f64) -> bool {
        self.require(key, v, v.is_finite(), "must be finite")
    }

    /// Finite, `>= 0` and `< 1`.
    pub fn fraction(&mut self, key: &str, v: f64) -> bool {
        let ok = v.is_finite() && (0.0..1.0).contains(&v);
        self.require(key, v, ok, "must be finite, >= 0 and < 1")
    }

    /// Adds problems found elsewhere (already carrying full paths).
    pub fn extend(&mut self, errors: impl IntoIterator<Item = FieldError>) {
        self.errors.extend(errors);
    }

    /// True when nothing was recorded.
    pub fn is_ok(&self) -> bool {
        self.errors.is_empty()
    }

    /// The problems recorded.
    pub fn into_errors(self) -> Vec<FieldError> {
        self.errors
    }

    /// `Ok(())` or every problem.
    pub fn finish(self) -> Result<(), Vec<FieldError>> {
        if self.errors.is_empty() {
            Ok(())
        } else {
            Err(self.errors)
        }
    }
}

/// An error type that is a list of [`FieldError`]s: `$name::Invalid(Vec<FieldError>)`,
/// displayed as its problems joined by "; ", with `field(path, value, rule)` and
/// `check(errors)` (crate-private constructors), `field_name()` (the first path),
/// `problems()` and `From<$name> for Vec<FieldError>`. The invoking crate depends on
/// `thiserror`. One definition for every component's settings error (attack, control).
#[macro_export]
macro_rules! field_errors {
    ($(#[$doc:meta])* $name:ident) => {
        $(#[$doc])*
        #[derive(Debug, Clone, PartialEq, thiserror::Error)]
        pub enum $name {
            /// One or more parameters outside their admissible range.
            #[error("{}", .0.iter().map(ToString::to_string).collect::<Vec<_>>().join("; "))]
            Invalid(Vec<$crate::FieldError>),
        }

        impl $name {
            #[allow(dead_code)]
            pub(crate) fn field(field: &str, value: f64, rule: impl Into<String>) -> Self {
                Self::Invalid(vec![$crate::FieldError::new(
                    field,
                    $crate::field::num(value),
                    rule,
                )])
            }

            /// `Ok(())` when `errors` is empty.
            #[allow(dead_code)]
            pub(crate) fn check(errors: Vec<$crate::FieldError>) -> Result<(), Self> {
                if errors.is_empty() {
                    Ok(())
                } else {
                    Err(Self::Invalid(errors))
                }
            }

            /// The path of the first offending field.
            pub fn field_name(&self) -> &str {
                match self {
                    Self::Invalid(e) => e.first().map_or("", |e| e.path.as_str()),
                }
            }

            /// Every problem.
            pub fn problems(&self) -> &[$crate::FieldError] {
                match self {
                    Self::Invalid(e) => e,
                }
            }
        }

        impl From<$name> for Vec<$crate::FieldError> {
            fn from(e: $name) -> Self {
                match e {
                    $name::Invalid(v) => v,
                }
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checks_name_the_full_path_value_and_rule() {
        let mut c = Checks::new("detector");
        assert!(c.positive("dx", 10.0));
        assert!(!c.positive("dx", f64::NAN));
        assert!(!c.within("lambda", 2.0, -1.0, 1.0));
        let e = c.into_errors();
        assert_eq!(e.len(), 2);
        assert_eq!(e[0].to_string(), "detector.dx = NaN must be finite and > 0");
        assert_eq!(
            e[1].to_string(),
            "detector.lambda = 2.0 must be finite and in [-1.0, 1.0]"
        );
        assert_eq!(join("", "seed"), "seed");
    }
}

//! `[limits]`: the largest work a run may ask for, checked before any work starts
//! ([`crate::clock::Work`] estimates it).

use rampguard_model::field::{Checks, FieldError};
use serde::{Deserialize, Serialize};

/// `[limits]`: the largest work a run may ask for.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LimitsSettings {
    /// Largest number of cell updates (plant and estimators). Default 2e10, about a minute of
    /// one core.
    pub cell_updates: f64,
    /// Largest number of time-series rows asked for. Default 2e6.
    pub samples: f64,
    /// Largest number of field values (rows of fields.csv). Default 5e7.
    pub field_values: f64,
    /// Largest number of samples a decision window holds. Default 1e7.
    pub window_samples: f64,
}

/// Upper end of every limit (what `--set limits.X=...` may raise it to).
pub const MAX_LIMIT: f64 = 1e15;

impl Default for LimitsSettings {
    fn default() -> Self {
        Self {
            cell_updates: 2e10,
            samples: 2e6,
            field_values: 5e7,
            window_samples: 1e7,
        }
    }
}

impl LimitsSettings {
    /// True at the defaults (the table is then left out of written scenarios).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// Every limit finite and in `[1, 1e15]`, named `{prefix}.cell_updates`, ...
    pub fn validate(&self, prefix: &str) -> Vec<FieldError> {
        let mut c = Checks::new(prefix);
        c.within("cell_updates", self.cell_updates, 1.0, MAX_LIMIT);
        c.within("samples", self.samples, 1.0, MAX_LIMIT);
        c.within("field_values", self.field_values, 1.0, MAX_LIMIT);
        c.within("window_samples", self.window_samples, 1.0, MAX_LIMIT);
        c.into_errors()
    }
}

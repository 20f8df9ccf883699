//! The sign convention of the proportional ramp law, shared by the stability analysis, the
//! control crate and the scenario (`control.sign`).
//!
//! The paper prints `U = +k (y - q*)`; vehicles are conserved, so the inflow-to-outflow DC gain is
//! 1 and that sign feeds the outflow back positively: the loop diverges for every `k > 1`
//! (erratum 3). The working sign is `U = -k (y - q*)`.

use serde::{Deserialize, Serialize};

/// The sign of the ramp feedback (`"negative"` or `"paper"` in files).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FeedbackSign {
    /// `U = -k (y - q*)`: negative feedback (`s_k = +1`), the working sign (default).
    #[default]
    Negative,
    /// `U = +k (y - q*)`: the paper's printed sign (`s_k = -1`), unstable for `k > 1`.
    Paper,
}

impl FeedbackSign {
    /// `s_k` in `W(0) = -h V(0) - s_k k c W(L)`.
    pub fn s_k(self) -> f64 {
        match self {
            Self::Negative => 1.0,
            Self::Paper => -1.0,
        }
    }

    /// The ramp command `U` for output `y`: `-s_k k (y - q*)`.
    pub fn command(self, k: f64, y: f64, q_star: f64) -> f64 {
        -self.s_k() * k * (y - q_star)
    }

    /// `negative` or `paper`, as in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Negative => "negative",
            Self::Paper => "paper",
        }
    }
}

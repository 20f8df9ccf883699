//! One mode's stability summary ([`ModeStability`]).

use serde::{Deserialize, Serialize};

use super::StabilityError;
use super::gain::critical_gain;
use super::roots::{Root, RootSearch, neutral_abscissa, rightmost_root};
use crate::sign::FeedbackSign;
use crate::{Segment, TrafficMode};

/// A root as plain numbers (serializable).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RootSummary {
    /// `Re s` [1/s].
    pub re: f64,
    /// `Im s` [rad/s] (>= 0).
    pub im: f64,
    /// `|Delta(s)|`.
    pub residual: f64,
}

impl From<Root> for RootSummary {
    fn from(r: Root) -> Self {
        Self {
            re: r.s.re,
            im: r.s.im,
            residual: r.residual,
        }
    }
}

/// Stability summary of one mode at ramp gain `k`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModeStability {
    /// Mode id.
    pub mode_id: u32,
    /// The gain examined.
    pub k: f64,
    /// Critical gain with negative feedback (`None`: none below the search cap).
    pub k_crit_negative: Option<f64>,
    /// Critical gain with the paper's sign.
    pub k_crit_paper: Option<f64>,
    /// Rightmost root of `Delta` at `k`, negative feedback.
    pub rightmost_negative: RootSummary,
    /// Rightmost root of the neutral part at `k`, negative feedback.
    pub neutral_negative: RootSummary,
    /// Rightmost root of `Delta` at `k`, paper's sign.
    pub rightmost_paper: RootSummary,
    /// `k c + h l` (neutral chain strictly stable iff `< 1`).
    pub neutral_gain: f64,
    /// Whether the closed loop is stable at `k` with negative feedback.
    pub stable_negative: bool,
    /// The free-flow speed shift examined [m/s].
    pub dv_f: f64,
    /// Critical gains (negative feedback) about the equilibria of `v_f - dv_f`, `v_f + dv_f`.
    pub k_crit_negative_vf: [Option<f64>; 2],
    /// Critical gains (paper's sign) about the equilibria of `v_f - dv_f`, `v_f + dv_f`.
    pub k_crit_paper_vf: [Option<f64>; 2],
}

/// The [`ModeStability`] of `mode` on `segment` at gain `k`, with the critical gains also about
/// the equilibria of `v_f -+ dv_f` (default searches).
pub fn mode_stability(
    segment: &Segment,
    mode: &TrafficMode,
    k: f64,
    dv_f: f64,
) -> Result<ModeStability, StabilityError> {
    let c0 = mode.constants(segment, 0.0)?;
    let cm = mode.constants(segment, -dv_f)?;
    let cp = mode.constants(segment, dv_f)?;
    let search = RootSearch::default();
    let neg = FeedbackSign::Negative;
    let pap = FeedbackSign::Paper;
    let rn = rightmost_root(&c0, k, neg, &search)?;
    let nn = neutral_abscissa(&c0, k, neg, &search)?;
    Ok(ModeStability {
        mode_id: mode.id,
        k,
        k_crit_negative: critical_gain(&c0, neg)?,
        k_crit_paper: critical_gain(&c0, pap)?,
        rightmost_negative: rn.into(),
        neutral_negative: nn.into(),
        rightmost_paper: rightmost_root(&c0, k, pap, &search)?.into(),
        neutral_gain: k * c0.c + c0.h * c0.l,
        stable_negative: rn.s.re.max(nn.s.re) < 0.0,
        dv_f,
        k_crit_negative_vf: [critical_gain(&cm, neg)?, critical_gain(&cp, neg)?],
        k_crit_paper_vf: [critical_gain(&cm, pap)?, critical_gain(&cp, pap)?],
    })
}

//! The critical ramp gain: the cached search of the imaginary-axis crossings
//! ([`critical_gain`]) and the root-tracking reference it is tested against
//! ([`critical_gain_with`]).

use serde::{Deserialize, Serialize};

use super::StabilityError;
use super::bracket::{Bracketed, illinois};
use super::cache::{CacheKey, cache_get, cache_put};
use super::crossing::critical_gain_uncached;
use super::roots::{RootSearch, spectral_abscissa};
use crate::ModeConstants;
use crate::sign::FeedbackSign;

/// Settings of the critical-gain search.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GainSearch {
    /// Largest gain examined.
    pub k_max: f64,
    /// Scan step in `k` (a sign change of the spectral abscissa is bracketed on this grid, then
    /// refined by bisection).
    pub k_step: f64,
    /// Bisection tolerance on `k`.
    pub k_tol: f64,
}

impl Default for GainSearch {
    fn default() -> Self {
        Self {
            k_max: 10.0,
            k_step: 0.25,
            k_tol: 1e-9,
        }
    }
}

/// The critical gain: the smallest `k > 0` at which the spectral abscissa
/// ([`spectral_abscissa`], roots in the default window `0 <= Im s <= 2 pi rad/s`) reaches 0,
/// searched up to `k_max = 10` ([`GainSearch::default`]).
///
/// Computed by [`critical_gain_uncached`] (the imaginary-axis crossings, about 0.1 ms for the
/// paper's modes) and kept in a bounded process-wide cache keyed by the bits of the constants the
/// result depends on (`L`, `tau`, `v*`, `h`, `l`, `c`) and the sign, so repeated validation of
/// the same scenario shape costs a hash look-up. It equals the root-tracking search
/// [`critical_gain_reference`] to its tolerance (tested over the paper's modes and random
/// valid constants).
///
/// `Ok(None)`: stable for every `k <= k_max`. `Ok(Some(0.0))`: already unstable at `k = 0`.
pub fn critical_gain(
    consts: &ModeConstants,
    sign: FeedbackSign,
) -> Result<Option<f64>, StabilityError> {
    let key = CacheKey::new(consts, sign);
    if let Some(hit) = cache_get(&key) {
        return Ok(hit);
    }
    let k = critical_gain_uncached(consts, sign)?;
    cache_put(key, k);
    Ok(k)
}

/// The root-tracking critical-gain search with the default settings:
/// [`critical_gain_with`]`(consts, sign, &GainSearch::default(), &RootSearch::default())`.
/// About 0.35 s per call (a root search of the whole window for every `k` tried); it is the
/// test truth for [`critical_gain`].
pub fn critical_gain_reference(
    consts: &ModeConstants,
    sign: FeedbackSign,
) -> Result<Option<f64>, StabilityError> {
    critical_gain_with(consts, sign, &GainSearch::default(), &RootSearch::default())
}

/// The root-tracking search for the smallest `k > 0` at which [`spectral_abscissa`] crosses 0:
/// scan `k = k_step, 2 k_step, ..., k_max`, then Illinois false position (bisection safeguard)
/// on the first bracket `f(lo) < 0 <= f(hi)` to `k_tol`.
///
/// `Ok(None)`: stable for every scanned `k <= k_max`. `Ok(Some(0.0))`: already unstable at
/// `k = 0`. Stability windows narrower than the scan step could be missed. Slow (every `k` costs
/// a Newton search of the whole window); [`critical_gain`] gives the same gain from the
/// imaginary-axis crossings.
pub fn critical_gain_with(
    consts: &ModeConstants,
    sign: FeedbackSign,
    gains: &GainSearch,
    search: &RootSearch,
) -> Result<Option<f64>, StabilityError> {
    if !(gains.k_step > 0.0 && gains.k_max > 0.0 && gains.k_tol > 0.0) {
        return Err(StabilityError::InvalidParameter {
            name: "gains.k_step",
            value: gains.k_step,
            rule: "k_step, k_max, k_tol must all be > 0",
        });
    }
    let f = |k: f64| spectral_abscissa(consts, k, sign, search);
    if f(0.0)? >= 0.0 {
        return Ok(Some(0.0));
    }
    let mut lo = 0.0;
    let mut hi = None;
    let mut k = 0.0;
    while k < gains.k_max {
        k = (k + gains.k_step).min(gains.k_max);
        if f(k)? >= 0.0 {
            hi = Some(k);
            break;
        }
        lo = k;
    }
    let Some(hi) = hi else {
        return Ok(None);
    };
    // Illinois false position on the bracket [lo, hi] (f(lo) < 0 <= f(hi))
    let r = illinois(
        f,
        (lo, hi),
        (f(lo)?, f(hi)?),
        200,
        |a, b| b - a <= gains.k_tol,
        |v| v >= 0.0,
        |v| v.abs() < 1e-16,
    )?;
    Ok(Some(match r {
        Bracketed::Exact(x) => x,
        Bracketed::Bracket { lo, hi, .. } => 0.5 * (lo + hi),
    }))
}

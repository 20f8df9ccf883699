//! Thresholds from nominal residual series under the knowledge's decision rule, eq.
//! (threshold): the smallest threshold whose false-alarm rate on attack-free series meets the
//! target, per output sample or per run ([`rampguard_detect::calibrate()`]).
//!
//! The series come from wherever the operator has attack-free traffic: simulated nominal twins
//! (the simulation crate `rampguard-sim`), or its own road's recorded feeds run through the generator
//! ([`residuals_of_feed`]).

use rampguard_detect::{Calibration, MonitorSample, RateBasis, ResidualSeries};

use crate::{Knowledge, Operator, OperatorError};

/// The threshold of `knowledge`'s decision rule that gives the false-alarm rate `far` (on
/// `basis`) on the nominal `series`, each sampled every loop period.
pub fn threshold(
    knowledge: &Knowledge,
    series: &[ResidualSeries],
    basis: RateBasis,
    far: f64,
) -> Result<Calibration, OperatorError> {
    rampguard_detect::calibrate(
        series,
        &knowledge.decision,
        knowledge.loop_dt,
        knowledge.decision_dt,
        basis,
        far,
    )
    .map_err(|e| OperatorError::field("calibration", "", e.to_string()))
}

/// The residual `r` of every sample of a recorded feed, from a fresh generator of `operator`
/// (the series [`threshold`] takes).
pub fn residuals_of_feed<'a>(
    operator: &Operator,
    feed: impl IntoIterator<Item = MonitorSample<'a>>,
) -> Result<ResidualSeries, OperatorError> {
    let mut generator = operator.generator()?;
    let mut r = Vec::new();
    for sample in feed {
        let res = generator
            .step(&sample)
            .map_err(|e| OperatorError::field("feed", "", e.to_string()))?;
        r.push(res.r);
    }
    Ok(ResidualSeries { r })
}

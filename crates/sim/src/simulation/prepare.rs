//! Preparing a scenario: the cheap rules first ([`Scenario::validate`]), then the critical ramp
//! gains of every mode at its worst `v_f` (a root search of the closed loop's characteristic
//! function, [`rampguard_model::stability::critical_gain`]), then the gains against them. The
//! result serves every seed of the scenario.

use rampguard_model::stability;

use crate::Scenario;
use crate::scenario::Warning;
use crate::simulation::SimError;

/// A validated scenario: the stability check (critical gains) done once, reusable for every
/// seed of the same scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Prepared {
    /// Critical gain of each mode at its worst `v_f`.
    pub k_crit: Vec<Option<f64>>,
    /// Validation warnings.
    pub warnings: Vec<Warning>,
}

/// The `v_f` offsets the stability check covers: `+-half_width` when that source is on (the
/// worst case is at an end of the range), else 0.
fn worst_offsets(scenario: &Scenario) -> Vec<f64> {
    let hw = scenario.uncertainty.v_f_half_width();
    if hw > 0.0 { vec![-hw, hw] } else { vec![0.0] }
}

/// Critical gain of each mode at its worst `v_f` (`None` where none is found or the mode is
/// invalid): the smallest over the offsets of `worst_offsets`.
pub fn critical_gains(scenario: &Scenario) -> Vec<Option<f64>> {
    let seg = &scenario.segment;
    let sign = scenario.control.sign;
    let offsets = worst_offsets(scenario);
    scenario
        .modes
        .iter()
        .map(|mode| {
            let mut worst: Option<f64> = None;
            for &dv in &offsets {
                let c = mode.constants(seg, dv).ok()?;
                if let Some(k) = stability::critical_gain(&c, sign).ok().flatten() {
                    worst = Some(worst.map_or(k, |w: f64| w.min(k)));
                }
            }
            worst
        })
        .collect()
}

/// Validates `scenario` (cheap rules first, then the stability of the gains) and computes its
/// critical gains.
pub fn prepare(scenario: &Scenario) -> Result<Prepared, SimError> {
    scenario.validate().map_err(SimError::Invalid)?;
    prepare_with(scenario, &critical_gains(scenario))
}

/// [`prepare`] with the critical gains already computed (a campaign computes them once per
/// scenario shape): gains `>= k_crit` at the worst `v_f` are refused unless
/// `control.allow_unstable`.
pub fn prepare_with(scenario: &Scenario, k_crit: &[Option<f64>]) -> Result<Prepared, SimError> {
    let warnings = scenario
        .validate_with(Some(k_crit))
        .map_err(SimError::Invalid)?;
    Ok(Prepared {
        k_crit: k_crit.to_vec(),
        warnings,
    })
}
